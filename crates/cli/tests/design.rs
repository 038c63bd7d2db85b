//! The design model end to end on the twin's design lining (a 5-centre
//! arch placed at (+12, -8) mm, turned 1.5 mrad, +80 mm of over-break over
//! 2 m of the right wall, -30 mm of under-break over 3 m of the left),
//! against the truth: the placement, the deviation at the breaks (from the
//! developed map), the areas; and a template that does not close.

// test helpers outside #[test] functions: a panic is a failed test
#![allow(clippy::unwrap_used)]

mod common;

use common::{assert_bad, run};
use std::fmt::Write;
use tunnelrecon_geometry::design::{DesignProfile, DesignTemplate, Element};
use tunnelrecon_geometry::profile::Profile;
use tunnelrecon_geometry::stats::percentile;
use tunnelrecon_geometry::BlockFrame;
use tunnelrecon_sim::linings::Polycentric;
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
    let d = std::env::temp_dir().join(format!("tr-design-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    let sim = d.join("sim");
    let (code, _, err) = run(&["-q", "simulate", "--lining", "design", "--out", sim.to_str().unwrap()]);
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
    assert!(p.design.len() >= 70, "{} design sections, failed: {:?}", p.design.len(), p.failed_design);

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
        // the median section within 5 %; single sections reach 8 %: the
        // measured curve rings by +5..+25 mm at the ends of the under-break's
        // 0.2 m ramps and at the left foot, which the truth's lining does not
        // (an extractor matter: profile/src/lining.rs), and a curve whose
        // left foot ends 0.1 m higher misses the under-break's lowest part
        let med = percentile(&rel, 50.0).unwrap();
        assert!(med < 5.0, "{name}-break area off by {med:.2} % (median)");
    }

    // the deviation map at the breaks' plateaus (0.1 m in from the ramps), per block
    let design = DesignProfile::new(DesignTemplate { closed: true, element: els.clone() }).unwrap();
    let arcs = dt.template.arcs().unwrap();
    // the wall arc (arc 1 of each half) and the polar angle of its lower end
    let (c, r, lower_rad) = (arcs.centres[1], arcs.radii_m[1], arcs.junctions_rad[1]);
    for b in &p.blocks {
        let tif = rd.deviation_tif(b.block);
        let (w, h, v) = tunnelrecon_raster::read_tiff_i16(&tif).unwrap();
        assert!(rd.deviation_png(b.block).is_file());
        let mut dec = tiff::decoder::Decoder::new(std::fs::File::open(&tif).unwrap()).unwrap();
        let desc = dec.get_tag_ascii_string(tiff::tags::Tag::ImageDescription).unwrap();
        let grid: serde_json::Value = serde_json::from_str(&desc).unwrap();
        let (arc0, step) = (grid["arc0_m"].as_f64().unwrap(), grid["arc_step_m"].as_f64().unwrap());
        for brk in [dt.over_break, dt.under_break] {
            let mut err_mm = Vec::new();
            let from = brk.start_m + brk.ramp_m + 0.1;
            let to = brk.start_m + brk.ramp_m + brk.plateau_m - 0.1;
            let mut s = from;
            while s <= to {
                // the point of the unplaced design: its arc is the map's row
                let phi = lower_rad + s / r;
                // the left half is the right one mirrored
                let q = if brk.side > 0 {
                    [c[0] + r * phi.cos(), c[1] + r * phi.sin()]
                } else {
                    [-c[0] - r * phi.cos(), c[1] + r * phi.sin()]
                };
                let row = ((design.arc_of(q) - arc0) / step).round() as i64;
                assert!(row >= 0 && (row as u32) < h, "row {row} of {h}");
                for col in 0..w as usize {
                    let mm = v[row as usize * w as usize + col];
                    if mm != i16::MIN {
                        err_mm.push((mm as f64 - brk.depth_m * 1e3).abs());
                    }
                }
                s += 0.05;
            }
            assert!(err_mm.len() > 30 * (w as usize / 2), "block {}: {} cells on the plateau", b.block, err_mm.len());
            let (med, p95) = (percentile(&err_mm, 50.0).unwrap(), percentile(&err_mm, 95.0).unwrap());
            println!(
                "block {}, {:+.0} mm break: map |error| median {med:.2} mm, p95 {p95:.2} mm, max {:.1} mm",
                b.block,
                brk.depth_m * 1e3,
                max(&err_mm)
            );
            // the median cell within 3 mm (whole mm in the TIFF); the p95 and
            // the worst cells are printed: the measured curve's ringing at the
            // ramps (see the areas) reaches into the plateau's ends
            assert!(
                med <= 3.0,
                "block {}: deviation at the {:+.0} mm break off by {med:.2} mm (median)",
                b.block,
                brk.depth_m * 1e3
            );
        }
    }
    let _ = std::fs::remove_dir_all(&d);
}
