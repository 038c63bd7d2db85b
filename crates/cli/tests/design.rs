//! The design model end to end on the twin's design lining (a 5-centre
//! arch placed at (+12, -8) mm, turned 1.5 mrad, +80 mm of over-break over
//! 2 m of the right wall, -30 mm of under-break over 3 m of the left),
//! against the truth: the placement of every section, the areas, every cell
//! of the developed deviation map against the true deviation at its design
//! arc (0.1 m around a break's edges left out: the smoothing scale), each
//! section's break depths; and a template that does not close. Seed 1
//! runs with the tests; seeds 2 and 3, the same checks, with `--ignored`
//! (`cargo test --release -p tunnelrecon --test design -- --ignored
//! --nocapture`): the bounds are not tuned to one seed.

// test helpers outside #[test] functions: a panic is a failed test
#![allow(clippy::unwrap_used)]

mod common;

use common::{assert_bad, run};
use std::fmt::Write;
use tunnelrecon_geometry::design::{deviation, DesignProfile, DesignTemplate, DeviationParams, Element, PlaceParams};
use tunnelrecon_geometry::profile::Profile;
use tunnelrecon_geometry::stats::percentile;
use tunnelrecon_geometry::BlockFrame;
use tunnelrecon_sim::linings::{arch_chain, Polycentric};
use tunnelrecon_survey::records::RunDir;
use tunnelrecon_twin_check::load_truth;

/// The twin's 5-centre design as the template's elements (counter-clockwise
/// from the right corner): from the sim's own arcs, not geometry's shapes.
fn elements(design: &Polycentric) -> Vec<Element> {
    let a = design.arcs().unwrap();
    let deg: Vec<f64> = a.junctions_rad.iter().map(|j| j.to_degrees()).collect();
    let arc =
        |c: [f64; 2], r: f64, from_deg: f64, to_deg: f64| Element::Arc { centre_m: c, radius_m: r, from_deg, to_deg };
    let (c, r) = (&a.centres, &a.radii_m);
    let mirror = |c: [f64; 2]| [-c[0], c[1]];
    vec![
        arc(c[2], r[2], deg[2], deg[1]),
        arc(c[1], r[1], deg[1], deg[0]),
        arc(c[0], r[0], deg[0], 180.0 - deg[0]),
        arc(mirror(c[1]), r[1], 180.0 - deg[0], 180.0 - deg[1]),
        arc(mirror(c[2]), r[2], 180.0 - deg[1], 180.0 - deg[2]),
        arc(c[3], r[3], 180.0 - deg[2], 360.0 + deg[2]),
    ]
}

fn design_table(els: &[Element], fit_rotation: bool) -> String {
    let mut t = format!("[profile.design]\nfit_rotation = {fit_rotation}\n");
    for e in els {
        match *e {
            Element::Arc { centre_m, radius_m, from_deg, to_deg } => {
                let _ = write!(
                    t,
                    "[[profile.design.element]]\nkind = \"arc\"\ncentre_m = [{:?}, {:?}]\nradius_m = {radius_m:?}\nfrom_deg = {from_deg:?}\nto_deg = {to_deg:?}\n",
                    centre_m[0], centre_m[1]
                );
            }
            Element::Line { from_m, to_m } => {
                let _ = write!(
                    t,
                    "[[profile.design.element]]\nkind = \"line\"\nfrom_m = [{:?}, {:?}]\nto_m = [{:?}, {:?}]\n",
                    from_m[0], from_m[1], to_m[0], to_m[1]
                );
            }
        }
    }
    t
}

/// survey.toml with `model = "design"` and the table after `[profile]`'s keys.
fn with_design(toml: &str, table: &str) -> String {
    let toml = toml.replace("model = \"ellipse\"", "model = \"design\"");
    let at = toml.find("[profile]").unwrap();
    let end = toml[at + 1..].find("\n[").map_or(toml.len(), |k| at + 1 + k + 1);
    format!("{}{}\n{}", &toml[..end], table, &toml[end..])
}

#[test]
fn the_design_model_finds_the_twins_placement_breaks_and_areas() {
    check(1);
}

#[test]
#[ignore = "seeds 2 and 3 of the same checks (2.5 min): run with --ignored"]
fn the_same_on_seeds_2_and_3() {
    check(2);
    check(3);
}

fn check(seed: u64) {
    let d = std::env::temp_dir().join(format!("tr-design-{}-{seed}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    let sim = d.join("sim");
    let seed_arg = seed.to_string();
    let (code, _, err) =
        run(&["-q", "simulate", "--lining", "design", "--seed", &seed_arg, "--out", sim.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    let truth = load_truth(&sim.join("truth/truth.json")).unwrap();
    let dt = truth.lining.as_ref().unwrap().design.clone().unwrap();
    let els = elements(&dt.template);
    let toml = std::fs::read_to_string(sim.join("survey.toml")).unwrap();

    // a template that does not close: exit 2 naming the element, nothing written
    let mut gap = els.clone();
    if let Element::Arc { centre_m, .. } = &mut gap[3] {
        centre_m[1] += 0.0124;
    }
    let bad = sim.join("survey-gap.toml");
    std::fs::write(&bad, with_design(&toml, &design_table(&gap, true))).unwrap();
    let out_bad = d.join("run-bad");
    assert_bad(
        &["profile", bad.to_str().unwrap(), "--out", out_bad.to_str().unwrap()],
        &["element 4 (arc)", "12.4 mm"],
    );
    assert!(!out_bad.exists(), "nothing written for a bad template");

    let path = sim.join("survey-design.toml");
    std::fs::write(&path, with_design(&toml, &design_table(&els, true))).unwrap();
    let out = d.join("run-design");
    let (code, _, err) = run(&["-q", "profile", path.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    let rd = RunDir::new(&out);
    let p = rd.load_profile().unwrap();
    assert_eq!(p.model, "design");
    // 80 curves due, every one extracted (seeds 1-3 since v11: on a slab of
    // 1-2 scan lines the floor beside a wall was not found on 6-11 of them,
    // until the floor search by height; failed_lining would say so)
    assert!(
        p.design.len() == 80 && p.failed_lining.is_empty(),
        "{} design sections, failed: {:?}, failed curves: {:?}",
        p.design.len(),
        p.failed_design,
        p.failed_lining
    );

    // the truth's placement in each curve's block section frame: the true
    // design axis (a line along the true tunnel) where it crosses the section
    let tf = &truth.frame;
    let design_axis = |s: f64| {
        [0, 1, 2].map(|k| {
            tf.origin_world[k] + s * tf.axis[k] + dt.placement_m[0] * tf.right[k] + dt.placement_m[1] * tf.up[k]
        })
    };
    let (mut off_mm, mut rot_mrad) = (Vec::new(), Vec::new());
    for s in &p.design {
        let f = BlockFrame::from(&p.block(s.block).unwrap().frame);
        let (a, b) = (f.block_from_world(design_axis(0.0)), f.block_from_world(design_axis(40.0)));
        let t = (s.chainage_m - a[1]) / (b[1] - a[1]);
        let at = [a[0] + t * (b[0] - a[0]), a[2] + t * (b[2] - a[2])];
        let dot = |u: [f64; 3], v: [f64; 3]| u[0] * v[0] + u[1] * v[1] + u[2] * v[2];
        let roll = dot(tf.right, f.up).atan2(dot(tf.right, f.right));
        off_mm.push((s.offset_m[0] - at[0]).hypot(s.offset_m[1] - at[1]) * 1e3);
        rot_mrad.push((s.rotation_rad - dt.rotation_rad - roll).abs() * 1e3);
    }
    let max = |v: &[f64]| v.iter().copied().fold(0.0, f64::max);
    println!("seed {seed}:");
    println!(
        "placement vs truth: offset median {:.2} mm, max {:.2} mm; rotation median {:.2} mrad, max {:.2} mrad",
        percentile(&off_mm, 50.0).unwrap(),
        max(&off_mm),
        percentile(&rot_mrad, 50.0).unwrap(),
        max(&rot_mrad)
    );
    assert!(max(&off_mm) < 2.0, "offset off by up to {:.2} mm", max(&off_mm));

    // areas against the truth's (the area between the design and the lining with only that break)
    for (name, got, want) in [
        ("over", p.design.iter().map(|s| s.over_break_m2).collect::<Vec<_>>(), dt.over_break_area_m2),
        ("under", p.design.iter().map(|s| s.under_break_m2).collect(), dt.under_break_area_m2),
    ] {
        let rel: Vec<f64> = got.iter().map(|g| (g / want - 1.0).abs() * 100.0).collect();
        println!(
            "{name}-break area: truth {want:.4} m^2, median {:.4} m^2, |error| median {:.2} %, max {:.2} %",
            percentile(&got, 50.0).unwrap(),
            percentile(&rel, 50.0).unwrap(),
            max(&rel)
        );
        let (k, worst) = rel.iter().enumerate().fold((0, 0.0), |m, (k, &e)| if e > m.1 { (k, e) } else { m });
        println!("{name}-break area: worst section {worst:.2} % at chainage {:.2} m", p.design[k].chainage_m);
        // every section within 5 % (docs/formats.md, the deviation map's
        // accuracy: seeds 1-3 worst 1.7 % over, 3.9 % under)
        assert!(worst < 5.0, "{name}-break area off by {worst:.2} % at {:.2} m", p.design[k].chainage_m);
    }

    // the deviation map, every cell, against the true deviation at the
    // cell's design arc: the built lining (the unplaced design with both
    // breaks, the frame the map's rows are in) cast along the design's
    // normal there. Cells within EDGE_M of a break's edge (the four
    // corners of each: the extractor's smoothing scale, 0.1 m, rounds a
    // corner) are left out and counted.
    const EDGE_M: f64 = 0.1;
    let design = DesignProfile::new(DesignTemplate { closed: true, element: els.clone() }).unwrap();
    let arcs = dt.template.arcs().unwrap();
    let built = arch_chain(&arcs, &[dt.over_break, dt.under_break]);
    let true_deviation = |s: f64| {
        let (q, n) = design.point_at_arc(s);
        let from = [q[0] - 0.2 * n[0], q[1] - 0.2 * n[1]];
        built.cast(from, n).map(|h| h.range_m - 0.2)
    };
    // the breaks' corners in the design's arc: on the wall arc (arc 1 of
    // each half) from its lower end, the left half mirrored
    let (c, r, lower_rad) = (arcs.centres[1], arcs.radii_m[1], arcs.junctions_rad[1]);
    let mut corners = Vec::new();
    for brk in [dt.over_break, dt.under_break] {
        for along in [0.0, brk.ramp_m, brk.ramp_m + brk.plateau_m, 2.0 * brk.ramp_m + brk.plateau_m] {
            let phi = lower_rad + (brk.start_m + along) / r;
            let q = if brk.side > 0 {
                [c[0] + r * phi.cos(), c[1] + r * phi.sin()]
            } else {
                [-c[0] - r * phi.cos(), c[1] + r * phi.sin()]
            };
            corners.push(design.arc_of(q));
        }
    }
    let near_edge = |s: f64| corners.iter().any(|&k| (s - k).abs() <= EDGE_M);

    // where each section's under-break area error comes from: the curve's
    // deviations (as design_deviations counts them: the placement's inlier
    // band is on the design) against the truth's, integrated over the same
    // pairs of curve vertices, split into the break's own arc (its ramps and
    // plateau), the wall below it down to the foot, and elsewhere
    let (ub_lo, ub_hi) = (corners[4..].iter().copied().fold(f64::INFINITY, f64::min), corners[4]);
    let mut parts_pct: Vec<(f64, [f64; 3])> = Vec::new();
    for s in &p.design {
        let c = p.lining.iter().find(|l| l.block == s.block && l.chainage_m == s.chainage_m).unwrap();
        let placed = design.placed(s.offset_m, s.rotation_rad).unwrap();
        let band =
            3.0 * tunnelrecon_geometry::design::place(&placed, &c.points_m, &PlaceParams::default()).unwrap().scale_m;
        let mut pts = deviation(&placed, &c.points_m, &DeviationParams::default()).unwrap().per_point;
        pts.sort_by(|a, b| a.arc_m.total_cmp(&b.arc_m));
        let mut part = [0.0f64; 3];
        for w in pts.windows(2) {
            let ds = w[1].arc_m - w[0].arc_m;
            if !(ds > 0.0 && ds <= DeviationParams::default().max_gap_m) {
                continue;
            }
            let neg = |d: f64| if d.abs() <= band { 0.0 } else { d.min(0.0) };
            let got = -0.5 * (neg(w[0].deviation_m) + neg(w[1].deviation_m)) * ds;
            let want = -0.5
                * (true_deviation(w[0].arc_m).unwrap().min(0.0) + true_deviation(w[1].arc_m).unwrap().min(0.0))
                * ds;
            let m = 0.5 * (w[0].arc_m + w[1].arc_m);
            let k = if m > ub_hi {
                1
            } else if m >= ub_lo {
                0
            } else {
                2
            };
            part[k] += (got - want) / dt.under_break_area_m2 * 100.0;
        }
        parts_pct.push((s.chainage_m, part));
    }
    parts_pct.sort_by(|a, b| b.1.iter().sum::<f64>().abs().total_cmp(&a.1.iter().sum::<f64>().abs()));
    for (c, part) in &parts_pct[..3] {
        println!(
            "under-break area error at {c:.2} m: {:+.2} % = {:+.2} % on the break's arc, {:+.2} % below it to the foot, {:+.2} % elsewhere",
            part.iter().sum::<f64>(),
            part[0],
            part[1],
            part[2]
        );
    }
    let worst_part = |k: usize| parts_pct.iter().map(|q| q.1[k].abs()).fold(0.0, f64::max);
    println!(
        "under-break area error, worst section by part: the break's arc {:.2} %, below it {:.2} %, elsewhere {:.2} %",
        worst_part(0),
        worst_part(1),
        worst_part(2)
    );
    let (mut err_mm, mut excluded, mut worst) = (Vec::new(), 0usize, (0.0f64, 0.0, 0usize));
    let (mut worst_column, mut worst_depth, mut n_plateau) = (0.0f64, [0.0f64; 2], [0usize; 2]);
    let mut off_3 = [0usize; 3];
    for b in &p.blocks {
        let tif = rd.deviation_tif(b.block);
        let (w, h, v) = tunnelrecon_raster::read_tiff_i16(&tif).unwrap();
        assert!(rd.deviation_png(b.block).is_file());
        let mut dec = tiff::decoder::Decoder::new(std::fs::File::open(&tif).unwrap()).unwrap();
        let desc = dec.get_tag_ascii_string(tiff::tags::Tag::ImageDescription).unwrap();
        let grid: serde_json::Value = serde_json::from_str(&desc).unwrap();
        let (arc0, step) = (grid["arc0_m"].as_f64().unwrap(), grid["arc_step_m"].as_f64().unwrap());
        let mut column: Vec<Vec<f64>> = vec![Vec::new(); w as usize];
        // each column's first and last row with data: the feet
        let vals = &v;
        let valid_rows = |col: usize| (0..h as usize).filter(move |&row| vals[row * w as usize + col] != i16::MIN);
        let feet: Vec<(f64, f64)> = (0..w as usize)
            .map(|col| {
                let at = |row: Option<usize>| row.map_or(f64::NAN, |r| arc0 + r as f64 * step);
                (at(valid_rows(col).next()), at(valid_rows(col).next_back()))
            })
            .collect();
        let mut plateau: [Vec<Vec<f64>>; 2] = [vec![Vec::new(); w as usize], vec![Vec::new(); w as usize]];
        for row in 0..h as usize {
            let s = arc0 + row as f64 * step;
            let want_mm = true_deviation(s).unwrap() * 1e3;
            for col in 0..w as usize {
                let mm = v[row * w as usize + col];
                if mm == i16::MIN {
                    continue;
                }
                if near_edge(s) {
                    excluded += 1;
                    continue;
                }
                let e = (mm as f64 - want_mm).abs();
                if e > worst.0 {
                    worst = (e, s, b.block);
                }
                err_mm.push(e);
                column[col].push(e);
                if e > 3.5 {
                    let near_foot = (s - feet[col].0).min(feet[col].1 - s) <= 0.3;
                    let near_corner = corners.iter().any(|&k| (s - k).abs() <= 0.3);
                    off_3[if near_foot {
                        0
                    } else if near_corner {
                        1
                    } else {
                        2
                    }] += 1;
                }
                for (k, brk) in [dt.over_break, dt.under_break].iter().enumerate() {
                    if (want_mm - brk.depth_m * 1e3).abs() < 0.01 {
                        plateau[k][col].push(mm as f64 - want_mm);
                    }
                }
            }
        }
        // every section (a map column): its cells' median within 3 mm, and
        // each break's depth (the mean over its plateau) within 3 mm
        for col in 0..w as usize {
            if column[col].is_empty() {
                continue;
            }
            let med = percentile(&column[col], 50.0).unwrap();
            worst_column = worst_column.max(med);
            for (k, cells) in plateau.iter().enumerate() {
                n_plateau[k] += cells[col].len();
                if cells[col].len() >= 20 {
                    let bias = cells[col].iter().sum::<f64>() / cells[col].len() as f64;
                    worst_depth[k] = worst_depth[k].max(bias.abs());
                }
            }
        }
    }
    let n_cells = err_mm.len() + excluded;
    let over_3 = err_mm.iter().filter(|&&e| e > 3.5).count();
    println!(
        "deviation map: {} cells, {excluded} within {EDGE_M} m of a break's edge left out; |error| median {:.2} mm, p95 {:.2} mm, max {:.1} mm (block {}, design arc {:.3} m)",
        n_cells,
        percentile(&err_mm, 50.0).unwrap(),
        percentile(&err_mm, 95.0).unwrap(),
        worst.0,
        worst.2,
        worst.1
    );
    println!(
        "deviation map: {:.1} % of the cells more than 3 mm off; worst section median {worst_column:.2} mm; break depth per section (plateau mean) worst {:.2} mm (over), {:.2} mm (under)",
        100.0 * over_3 as f64 / err_mm.len() as f64,
        worst_depth[0],
        worst_depth[1]
    );
    println!(
        "deviation map: of the cells more than 3 mm off, {} within 0.3 m of a foot, {} within 0.1-0.3 m of a break's edge, {} elsewhere",
        off_3[0], off_3[1], off_3[2]
    );
    assert!(err_mm.len() > 1000 && excluded < n_cells / 10, "{} cells checked, {excluded} left out", err_mm.len());
    // whole mm in the TIFF: 3 mm of deviation error plus 0.5 mm of rounding
    // at the 95th percentile of all cells and at every section's median;
    // not at every cell: the curve's own noise (4 mm range noise, 5-7
    // points in a 0.1 m smoothing window of a slab of 1-2 scan lines:
    // sigma 1.5-2 mm) puts 4 % of the cells beyond 3.5 mm anywhere on the
    // lining, breaks or not (the worst, 15 mm on seed 1, is printed)
    let p95 = percentile(&err_mm, 95.0).unwrap();
    assert!(p95 <= 3.5, "deviation map p95 {p95:.1} mm");
    assert!(worst_column <= 3.5, "a section's deviations off by {worst_column:.1} mm (median)");
    // the break's depth per section: the mean over its plateau (2 m and 3 m
    // of arc less the edges: 180 and 280 cells a column)
    assert!(n_plateau.iter().all(|&n| n > 100 * p.design.len()), "plateau cells {n_plateau:?}");
    assert!(worst_depth.iter().all(|&d| d <= 3.0), "break depth off by {worst_depth:?} mm");
    let _ = std::fs::remove_dir_all(&d);
}
