//! The twin's second epoch with its images (`simulate --epoch-of`): a
//! whole survey that `run` takes as any, in its own (misregistered) world
//! frame, whose orthophoto shows the image changes of truth.json `epoch`
//! and the reference's does not.

// test helpers outside #[test] functions: a panic is a failed test
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use common::{assert_run_outputs_valid, two_epochs};
use std::path::{Path, PathBuf};
use std::sync::OnceLock;
use tunnelrecon_change::cracks::CrackStatus;
use tunnelrecon_geometry::stats::percentile;
use tunnelrecon_survey::records::RunDir;
use tunnelrecon_twin_check::{calibration_accuracy, load_truth, ortho_square_sides};

struct Epochs {
    _dir: tempfile::TempDir,
    sim_a: PathBuf,
    sim_b: PathBuf,
    run_a: PathBuf,
    run_b: PathBuf,
}

/// The small preset (seed 1) and its second epoch (seed 2), each run whole.
fn epochs() -> &'static Epochs {
    static E: OnceLock<Epochs> = OnceLock::new();
    E.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap();
        let (sim_a, sim_b, run_a, run_b) = two_epochs(dir.path(), "run");
        Epochs { _dir: dir, sim_a, sim_b, run_a, run_b }
    })
}

/// Mean of an ortho's samples within `r_in` px of `(row, col)` over the
/// mean of those from `r_out.0` to `r_out.1` px: a patch's contrast
/// against its surroundings.
fn contrast(run_dir: &Path, row: f64, col: f64, r_in: f64, r_out: (f64, f64)) -> f64 {
    let mut w = tunnelrecon_raster::TiffWindows::open(&RunDir::new(run_dir).ortho_tif(0)).unwrap();
    let n = r_out.1.ceil() as i64;
    let (r0, c0) = (row.round() as i64 - n, col.round() as i64 - n);
    let side = (2 * n + 1) as u32;
    let v = w.read_window(r0, c0, side, side).unwrap();
    let (mut si, mut ni, mut so, mut no) = (0.0, 0, 0.0, 0);
    for i in 0..side as i64 {
        for j in 0..side as i64 {
            let x = v[(i * side as i64 + j) as usize];
            if x == 0 {
                continue;
            }
            let d = ((r0 + i) as f64 - row).hypot((c0 + j) as f64 - col);
            if d <= r_in {
                si += f64::from(x);
                ni += 1;
            } else if d >= r_out.0 && d <= r_out.1 {
                so += f64::from(x);
                no += 1;
            }
        }
    }
    assert!(ni > 100 && no > 100, "{ni} {no} samples");
    (si / ni as f64) / (so / no as f64)
}

/// `change A B` of the two epochs, once: A with its cracks stage (`cracks
/// A --out A/cracks`), B without (its cracks found by `change`).
fn change_out(e: &Epochs) -> &'static Path {
    static C: OnceLock<PathBuf> = OnceLock::new();
    C.get_or_init(|| {
        let s = |p: &Path| p.to_str().unwrap().to_string();
        let (code, _, err) = common::run(&["-q", "cracks", &s(&e.run_a), "--out", &s(&e.run_a.join("cracks"))]);
        assert_eq!(code, 0, "{err}");
        let out = e.run_a.parent().unwrap().join("change");
        let (code, _, err) = common::run(&["-q", "change", &s(&e.run_a), &s(&e.run_b), "--out", &s(&out)]);
        assert_eq!(code, 0, "{err}");
        out
    })
}

#[test]
fn the_second_epoch_is_a_whole_survey_that_run_takes() {
    let e = epochs();
    let truth_b = load_truth(&e.sim_b.join("truth/truth.json")).unwrap();
    let ids: Vec<&str> = truth_b.sensors.keys().map(String::as_str).collect();
    assert_eq!(ids.len(), 4);
    assert_run_outputs_valid(&e.run_b, &ids);
    // the pixels of the second pass against its truth (in its own frame):
    // as good as the reference's
    for (run_dir, sim) in [(&e.run_a, &e.sim_a), (&e.run_b, &e.sim_b)] {
        let errs: Vec<f64> = calibration_accuracy(run_dir, &sim.join("truth/truth.json"))
            .unwrap()
            .into_iter()
            .flat_map(|a| a.map_errors_m)
            .collect();
        let (med, p95) = (percentile(&errs, 50.0).unwrap(), percentile(&errs, 95.0).unwrap());
        println!("{}: check pixels vs truth: median {:.2} mm, p95 {:.2} mm", sim.display(), med * 1e3, p95 * 1e3);
        assert!(errs.len() >= 200 && med < 0.006 && p95 < 0.012, "median {med}, p95 {p95}");
        let sq = ortho_square_sides(run_dir, &sim.join("truth/truth.json"), 0).unwrap();
        println!("  the 20 cm square in the ortho: {:.2} x {:.2} mm", sq.world_m[0] * 1e3, sq.world_m[1] * 1e3);
        assert!(sq.world_m.iter().all(|x| (x - 0.2).abs() < 0.002), "{sq:?}");
    }
    // the other pass: other poses, start, exposure
    let truth_a = load_truth(&e.sim_a.join("truth/truth.json")).unwrap();
    let ep = truth_b.epoch.as_ref().unwrap();
    for (id, sa) in &truth_a.sensors {
        let sb = &truth_b.sensors[id];
        let moved = (sb.x_s_m - sa.x_s_m).hypot(sb.y_s_m - sa.y_s_m);
        assert!(moved > 0.01 && moved < 0.06, "{id}: the sensor moved {moved} m");
        assert!((sb.chainage_start_m - sa.chainage_start_m - ep.chainage_start_shift_m).abs() < 1e-12);
    }
    let mean = |p: &Path| {
        let img = tunnelrecon_raster::read_tiff(p).unwrap();
        let n = img.width as usize * img.height as usize;
        (0..img.height)
            .flat_map(|r| (0..img.width).map(move |c| (r, c)))
            .map(|(r, c)| img.get(r, c) as f64)
            .sum::<f64>()
            / n as f64
    };
    let id = "lc-cam01-b00";
    let ratio = mean(&e.sim_b.join(format!("images/{id}.tif"))) / mean(&e.sim_a.join(format!("images/{id}.tif")));
    println!("{id}: mean brightness B / A {ratio:.3} (exposure {})", ep.exposure_gain);
    assert!((ratio - ep.exposure_gain).abs() < 0.08, "{ratio}");
    // the grown crack's truth
    let g = &ep.grown[0];
    let k = truth_b.cracks.iter().find(|k| k.id == g.id).unwrap();
    assert!((k.length_surface_m - g.length_surface_m[1]).abs() < 1e-12 && (k.width_mm - g.width_mm[1]).abs() < 1e-12);
    assert!((g.length_surface_m[1] - g.length_surface_m[0] - 0.08).abs() < 1e-9);
    assert!(truth_b.cracks.iter().any(|k| k.id == "N1") && !truth_a.cracks.iter().any(|k| k.id == "N1"));
}

#[test]
fn the_second_epochs_ortho_shows_the_stain_and_the_spall_the_first_does_not() {
    let e = epochs();
    let truth_b = load_truth(&e.sim_b.join("truth/truth.json")).unwrap();
    let ep = truth_b.epoch.as_ref().unwrap();
    let t = &truth_b.tunnel;
    let table = t.arc_table();
    let (ga, gb) = (RunDir::new(&e.run_a).ortho_surface(0).unwrap(), RunDir::new(&e.run_b).ortho_surface(0).unwrap());
    for (what, b) in [("stain", ep.stains[0]), ("spall", ep.spalls[0])] {
        let (q, _) = t.lining_at_sigma(&table, b.centre[1], b.centre[0]);
        let w = t.to_world(q[0], b.centre[1], q[1]);
        let res = ga.resolution_m();
        let r_in = 0.8 * b.radii_m[0].min(b.radii_m[1]) / res;
        let r_out = (1.3 * b.radii_m[0].max(b.radii_m[1]) / res, 1.8 * b.radii_m[0].max(b.radii_m[1]) / res);
        let pa = ga.world_to_pixel(w).unwrap();
        let pb = gb.world_to_pixel(ep.misregistration.apply(w)).unwrap();
        let (ca, cb) = (contrast(&e.run_a, pa.0, pa.1, r_in, r_out), contrast(&e.run_b, pb.0, pb.1, r_in, r_out));
        println!(
            "{what}: contrast against its surroundings A {ca:.3}, B {cb:.3}: B / A {:.3} (painted {})",
            cb / ca,
            b.factor
        );
        assert!((cb / ca - b.factor).abs() < 0.08, "{what}: {ca} {cb}");
    }
}

/// The centre of a painted target (a black disk of `radius_px` on a white
/// one) in a run's block-0 ortho near `guess`: the centroid of the
/// darkness `(white - v) / (white - black)` within 1.4 radii, twice
/// re-centred.
fn disk_centre(run_dir: &Path, guess: (f64, f64), radius_px: f64) -> (f64, f64) {
    let mut w = tunnelrecon_raster::TiffWindows::open(&RunDir::new(run_dir).ortho_tif(0)).unwrap();
    let n = (3.0 * radius_px).ceil() as i64;
    let (r0, c0) = (guess.0.round() as i64 - n, guess.1.round() as i64 - n);
    let side = (2 * n + 1) as u32;
    let v: Vec<f64> = w.read_window(r0, c0, side, side).unwrap().iter().map(|&x| f64::from(x)).collect();
    let mut sorted = v.clone();
    sorted.sort_by(f64::total_cmp);
    let (black, white) = (sorted[sorted.len() / 50], sorted[sorted.len() * 98 / 100]);
    let mut c = guess;
    for _ in 0..4 {
        let (mut sw, mut sr, mut sc) = (0.0, 0.0, 0.0);
        for i in 0..side as i64 {
            for j in 0..side as i64 {
                let (r, cc) = ((r0 + i) as f64, (c0 + j) as f64);
                if (r - c.0).hypot(cc - c.1) <= 1.4 * radius_px {
                    let d = ((white - v[(i * side as i64 + j) as usize]) / (white - black)).clamp(0.0, 1.0);
                    sw += d;
                    sr += d * r;
                    sc += d * cc;
                }
            }
        }
        c = (sr / sw, sc / sw);
    }
    c
}

/// The ortho difference (int16, 1e-4 of the local mean) read whole.
struct Diff {
    cols: usize,
    rows: usize,
    v: Vec<i16>,
}

impl Diff {
    fn read(path: &Path) -> Self {
        let (w, h, v) = tunnelrecon_raster::read_tiff_i16(path).unwrap();
        Diff { cols: w as usize, rows: h as usize, v }
    }

    /// Rows `r0..r0 + rows`, columns `c0..c0 + cols` as fractions of the
    /// local mean (NaN: no data or outside).
    fn window(&self, r0: i64, c0: i64, rows: u32, cols: u32) -> Vec<f64> {
        let mut out = Vec::with_capacity(rows as usize * cols as usize);
        for r in r0..r0 + i64::from(rows) {
            for c in c0..c0 + i64::from(cols) {
                let inside = r >= 0 && c >= 0 && (r as usize) < self.rows && (c as usize) < self.cols;
                let x = if inside { self.v[r as usize * self.cols + c as usize] } else { i16::MIN };
                out.push(if x == i16::MIN { f64::NAN } else { f64::from(x) * 1e-4 });
            }
        }
        out
    }
}

#[test]
fn the_orthos_registered_to_each_other_and_their_difference_show_the_image_changes() {
    use tunnelrecon_change::ortho::{OrthoRegParams, OrthoRegistration};
    let e = epochs();
    let out = change_out(e);
    let r: tunnelrecon_rundir::ChangeRecord =
        tunnelrecon_rundir::read_json(&out.join("change.json"), "change.json").unwrap();
    let o = r.orthos.iter().find(|o| o.block == 0).expect("block 0's orthos compared");
    println!(
        "orthos: {} of {} tiles used ({} outliers), residual {:.3} px, {:.2} s; median shift from the clouds' registration {:.2} / {:.2} mm (arc / chainage); gain {:.3}",
        o.tiles_used, o.tiles, o.tiles_outliers, o.residual_px, o.registration_s, o.median_from_prior_mm[0], o.median_from_prior_mm[1], o.median_gain
    );
    assert!(o.tiles_used * 2 > o.tiles && o.residual_px < 0.3, "{o:?}");
    let tiles = OrthoRegistration::parse_tiles_csv(&std::fs::read_to_string(out.join(&o.tiles_csv)).unwrap()).unwrap();
    // the field the change stage used: its tiles, and both orthos' seams
    let seams = |run: &Path| tunnelrecon_change::ortho::SeamRows {
        knots: RunDir::new(run).load_ortho(0).unwrap().seam_rows_along(),
    };
    let bands = tunnelrecon_change::ortho::SeamBands { a: seams(&e.run_a), b: seams(&e.run_b) };
    println!("seams' rows: A {:?}, B {:?}", bands.a.knots, bands.b.knots);
    let plain = OrthoRegistration::from_tiles(tiles.clone(), OrthoRegParams::default());
    let reg = OrthoRegistration::from_tiles(tiles, OrthoRegParams::default()).with_seams(bands.clone());

    // the registration against the truth: each painted target, the same
    // point of the wall in both epochs, found in both orthos (its disk's
    // centroid): the shift there against the registration's
    let (ta, tb) = (
        load_truth(&e.sim_a.join("truth/truth.json")).unwrap(),
        load_truth(&e.sim_b.join("truth/truth.json")).unwrap(),
    );
    let ep = tb.epoch.as_ref().unwrap();
    let (ga, gb) = (RunDir::new(&e.run_a).ortho_surface(0).unwrap(), RunDir::new(&e.run_b).ortho_surface(0).unwrap());
    let res = ga.resolution_m();
    let (mut errs, mut prior_errs, mut plain_errs) = (Vec::new(), Vec::new(), Vec::new());
    let mut seen = std::collections::BTreeSet::new();
    let r_feather = RunDir::new(&e.run_a).load_ortho(0).unwrap().feather_m;
    let mut left_out = 0;
    for t in &ta.targets {
        if !seen.insert(t.id.clone()) {
            continue;
        }
        let (Some(pa), Some(pb)) = (ga.world_to_pixel(t.world), gb.world_to_pixel(ep.misregistration.apply(t.world)))
        else {
            continue;
        };
        let inside = |p: (f64, f64)| {
            p.0 > 100.0 && p.1 > 100.0 && p.0 < o.height_px as f64 - 100.0 && p.1 < o.width_px as f64 - 100.0
        };
        if !inside(pa) || !inside(pb) {
            continue;
        }
        let (ca, cb) = (disk_centre(&e.run_a, pa, 0.03 / res), disk_centre(&e.run_b, pb, 0.03 / res));
        // a disk across a seam of either ortho is torn (two images, the
        // shift's jump between them, blended over the feather): its
        // centroid is no oracle of the shift there
        let reach = (0.03 + 0.5 * r_feather) / res;
        let torn = |s: &tunnelrecon_change::ortho::SeamRows, p: (f64, f64)| {
            s.band(p.0 - reach, p.1) != s.band(p.0 + reach, p.1)
        };
        if torn(&bands.a, ca) || torn(&bands.b, cb) {
            println!("  {} at A px ({:.0}, {:.0}): its disk lies across a seam, left out", t.id, ca.0, ca.1);
            left_out += 1;
            continue;
        }
        let truth = [cb.0 - ca.0, cb.1 - ca.1];
        let s = reg.shift_at(ca.0, ca.1);
        let prior = reg
            .tiles
            .iter()
            .min_by(|x, y| {
                let d = |t: &tunnelrecon_change::ortho::TileMatch| (t.centre_px[0] - ca.0).hypot(t.centre_px[1] - ca.1);
                d(x).total_cmp(&d(y))
            })
            .unwrap()
            .prior_px;
        errs.push((s[0] - truth[0]).hypot(s[1] - truth[1]));
        let sp = plain.shift_at(ca.0, ca.1);
        plain_errs.push((sp[0] - truth[0]).hypot(sp[1] - truth[1]));
        prior_errs.push((prior[0] - truth[0]).hypot(prior[1] - truth[1]));
        println!(
            "  {} at A px ({:.0}, {:.0}): disks moved ({:+.2}, {:+.2}) px, registration ({:+.2}, {:+.2}) (label {:?}; not following the seams ({:+.2}, {:+.2})), prior ({:+.2}, {:+.2}); A's disk {:.1} px from its prediction",
            t.id, ca.0, ca.1, truth[0], truth[1], s[0], s[1], reg.label_at(ca.0, ca.1), sp[0], sp[1], prior[0], prior[1], (ca.0 - pa.0).hypot(ca.1 - pa.1)
        );
    }
    let (med, p90, worst) =
        (percentile(&errs, 50.0).unwrap(), percentile(&errs, 90.0).unwrap(), errs.iter().cloned().fold(0.0, f64::max));
    println!(
        "registration at {} targets vs their disks' centroids in both orthos: median {med:.3} px, p90 {p90:.3} px, worst {worst:.3} px (the clouds' registration alone: median {:.2} px, worst {:.2} px)",
        errs.len(),
        percentile(&prior_errs, 50.0).unwrap(),
        prior_errs.iter().cloned().fold(0.0, f64::max)
    );
    difference_oracles(e, out, o);
    assert!(errs.len() >= 20 && left_out <= 4, "{} targets, {left_out} across a seam", errs.len());
    // near an image seam the content's shift jumps (each epoch's cameras
    // have their own mapping errors, and the seams differ): the field
    // follows the seams (docs/change.md); the same tiles without them
    let plain_worst = plain_errs.iter().cloned().fold(0.0, f64::max);
    let within = errs.iter().filter(|&&x| x < 0.5).count() as f64 / errs.len() as f64;
    println!(
        "  {:.0} % of the targets within 0.5 px; {left_out} left out (their disks across a seam); the field not following the seams: worst {plain_worst:.2} px",
        100.0 * within
    );
    assert!(med < 0.25 && within >= 0.85, "median {med} px, {:.0} % within 0.5 px", 100.0 * within);
    assert!(worst < 2.0 && worst < plain_worst, "worst {worst} px, {plain_worst} px without the seams");
}

/// The translation along the axis that the clouds of a straight tunnel
/// leave free (change.rs: flagged, left as surveyed when there are no
/// orthos) fixed from the two epochs' orthophotos: the registration composed
/// with the twin's misregistration moves no point of the lining more than
/// 1 mm along the axis (or across it).
#[test]
fn the_orthos_fix_the_translation_along_the_axis() {
    let e = epochs();
    let out = change_out(e);
    let r: tunnelrecon_rundir::ChangeRecord =
        tunnelrecon_rundir::read_json(&out.join("change.json"), "change.json").unwrap();
    let t: tunnelrecon_sim::epoch::EpochTruth =
        serde_json::from_str(&std::fs::read_to_string(e.sim_b.join("truth/changes.json")).unwrap()).unwrap();
    let (tun, m, g) = (&t.tunnel, &t.misregistration, &r.registration);
    let (across, along) = common::registration_residual(g, m, tun);
    let fix = g.axial_from_orthos_m.expect("the axial translation fixed from the orthophotos");
    let o = r.orthos.iter().find(|o| o.block == 0).expect("block 0's orthos compared");
    println!(
        "registration with the orthos' axial fix ({:+.2} mm): worst displacement along the axis {:.3} mm, across it {:.3} mm; block 0's ortho texture from the registration {:+.2} / {:+.2} mm (arc / chainage)",
        fix * 1e3,
        along * 1e3,
        across * 1e3,
        o.median_from_prior_mm[0],
        o.median_from_prior_mm[1]
    );
    assert!(r.warnings.iter().any(|w| w.contains("fixed from the orthophotos")), "{:?}", r.warnings);
    assert!(along < 0.001, "along the axis {:.2} mm", along * 1e3);
    assert!(across < 0.001, "across the axis {:.2} mm", across * 1e3);
}

/// The difference where the image changes are and away from them.
fn difference_oracles(e: &Epochs, out: &Path, o: &tunnelrecon_rundir::OrthoChange) {
    let tb = load_truth(&e.sim_b.join("truth/truth.json")).unwrap();
    let ep = tb.epoch.as_ref().unwrap();
    let t = &tb.tunnel;
    let table = t.arc_table();
    let ga = RunDir::new(&e.run_a).ortho_surface(0).unwrap();
    let px = |p: [f64; 2]| {
        let (q, _) = t.lining_at_sigma(&table, p[1], p[0]);
        ga.world_to_pixel(t.to_world(q[0], p[1], q[1])).unwrap()
    };
    let diff = Diff::read(&out.join(&o.diff_tif));
    // a patch's mean difference within 0.7 of its radii
    let mut boxes: Vec<[f64; 4]> = Vec::new();
    for (what, b, bound) in [("stain", ep.stains[0], -0.2), ("spall", ep.spalls[0], -0.3)] {
        let c = px(b.centre);
        let rad = 0.7 * b.radii_m[0].min(b.radii_m[1]) / ga.resolution_m();
        let n = rad.ceil() as i64;
        let v = diff.window(c.0.round() as i64 - n, c.1.round() as i64 - n, (2 * n + 1) as u32, (2 * n + 1) as u32);
        let inside: Vec<f64> = (0..v.len())
            .filter(|k| {
                ((k / (2 * n as usize + 1)) as f64 - n as f64).hypot((k % (2 * n as usize + 1)) as f64 - n as f64)
                    <= rad
            })
            .map(|k| v[k])
            .filter(|x| x.is_finite())
            .collect();
        let mean = inside.iter().sum::<f64>() / inside.len() as f64;
        println!("{what}: mean difference {mean:+.3} of the local mean (painted {:+.2})", b.factor - 1.0);
        assert!(mean < bound, "{what}: {mean}");
        let r = b.radii_m[0].max(b.radii_m[1]) / ga.resolution_m() + 60.0;
        boxes.push([c.0 - r, c.0 + r, c.1 - r, c.1 + r]);
    }
    // a crack's difference along its centreline: each point's darkest
    // sample within 8 px (the true point's pixel through A's geometry is a
    // few px from where A's cameras put it: 1.4-7.1 px at the targets), the
    // median along
    let along = |poly: &[[f64; 2]]| -> f64 {
        let mut d = Vec::new();
        for w in poly.windows(2) {
            for q in 0..10 {
                let f = q as f64 / 10.0;
                let p = px([w[0][0] + f * (w[1][0] - w[0][0]), w[0][1] + f * (w[1][1] - w[0][1])]);
                let v = diff.window(p.0.round() as i64 - 8, p.1.round() as i64 - 8, 17, 17);
                d.push(v.iter().cloned().filter(|x| x.is_finite()).fold(f64::INFINITY, f64::min));
            }
        }
        percentile(&d, 50.0).unwrap()
    };
    let g = &ep.grown[0];
    let old = tb.cracks.iter().find(|k| k.id == g.id).unwrap();
    let n_old = old.polyline_sigma_c.len() - g.added_sigma_c.len();
    let added: Vec<[f64; 2]> = old.polyline_sigma_c[n_old - 1..].to_vec();
    let new = tb.cracks.iter().find(|k| k.id == "N1").unwrap();
    let (d_added, d_old, d_new) = (along(&added), along(&old.polyline_sigma_c[..n_old]), along(&new.polyline_sigma_c));
    println!(
        "cracks along their centrelines: the grown part of {} {d_added:+.3}, its old part {d_old:+.3}, the new crack {d_new:+.3}",
        g.id
    );
    assert!(d_added < -0.3 && d_new < -0.3, "{d_added} {d_new}");
    assert!(d_old > d_added + 0.2, "the old part reads as new: {d_old}");
    for k in [old, new] {
        let p: Vec<(f64, f64)> = k.polyline_sigma_c.iter().map(|q| px(*q)).collect();
        let (r0, r1) = p.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |a, q| (a.0.min(q.0), a.1.max(q.0)));
        let (c0, c1) = p.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |a, q| (a.0.min(q.1), a.1.max(q.1)));
        boxes.push([r0 - 60.0, r1 + 60.0, c0 - 60.0, c1 + 60.0]);
    }
    // away from the changes: the 5 x 5 px mean of the difference above 0.15
    // of the local mean, as a share of the compared area
    let (rows, cols) = (o.height_px, o.width_px);
    let (mut above, mut compared) = (0usize, 0usize);
    let band = 256usize;
    for r0 in (0..rows).step_by(band) {
        let h = band.min(rows - r0);
        let v = diff.window(r0 as i64 - 2, 0, (h + 4) as u32, cols as u32);
        // column sums of 5 rows, then 5 columns
        for r in 0..h {
            let rr = r0 + r;
            let mut col5 = vec![(0.0, 0u32); cols];
            for (c, cs) in col5.iter_mut().enumerate() {
                for k in 0..5 {
                    let x = v[(r + k) * cols + c];
                    if x.is_finite() {
                        cs.0 += x;
                        cs.1 += 1;
                    }
                }
            }
            for c in 2..cols.saturating_sub(2) {
                if !v[(r + 2) * cols + c].is_finite() {
                    continue;
                }
                let (s, n) = col5[c - 2..=c + 2].iter().fold((0.0, 0u32), |a, x| (a.0 + x.0, a.1 + x.1));
                let near = boxes
                    .iter()
                    .any(|b| (rr as f64) >= b[0] && (rr as f64) <= b[1] && (c as f64) >= b[2] && (c as f64) <= b[3]);
                if near || n < 13 {
                    continue;
                }
                compared += 1;
                if (s / f64::from(n)).abs() > 0.15 {
                    above += 1;
                }
            }
        }
    }
    let pct = 100.0 * above as f64 / compared as f64;
    println!(
        "false difference: {:.4} % of {:.2} m^2 compared away from the changes has |5 x 5 mean| > 0.15 of the local mean",
        pct,
        compared as f64 * ga.resolution_m().powi(2)
    );
    assert!(compared as f64 > 0.5 * (rows * cols) as f64, "{compared} of {} px compared", rows * cols);
    assert!(pct < 1.0, "{pct} %");
}

#[test]
fn the_cracks_of_the_two_epochs_are_matched_grown_widened_and_new() {
    let e = epochs();
    let out = change_out(e);
    let r: tunnelrecon_rundir::ChangeRecord =
        tunnelrecon_rundir::read_json(&out.join("change.json"), "change.json").unwrap();
    let c = r.cracks.as_ref().expect("the cracks compared");
    println!("cracks: A {} ({}), B {} ({})", c.cracks_a, c.source_a, c.cracks_b, c.source_b);
    assert!(c.source_a.contains("cracks stage") && c.source_b.contains("found by change"), "{c:?}");
    let csv = std::fs::read_to_string(out.join(&c.csv)).unwrap();
    assert_eq!(csv.lines().count(), c.changes.len() + 1, "{csv}");
    for x in &c.changes {
        println!(
            "  {:>2} {:<14} A {:?} B {:?}: length {:.4} -> {:.4} m ({:+.2} mm), new part {:?}, width {:.3} -> {:.3} mm ({:+.3} +- {:.3}, sd {:.3}, {} pairs)",
            x.change, x.status.name(), x.cracks_a, x.cracks_b, x.length_a_m, x.length_b_m, x.length_change_m * 1e3,
            x.new_part.as_ref().map(|p| (p.length_m, p.chainage_m, p.arc_m)), x.width_a_mm, x.width_b_mm,
            x.width_change_mm, x.width_change_uncertainty_mm, x.width_change_sd_mm, x.width_pairs
        );
    }
    // the truth on A's ortho: chainage and arc of the truth's (sigma, c)
    let tb = load_truth(&e.sim_b.join("truth/truth.json")).unwrap();
    let ep = tb.epoch.as_ref().unwrap();
    let t = &tb.tunnel;
    let table = t.arc_table();
    let ga = RunDir::new(&e.run_a).ortho_surface(0).unwrap();
    let on_a = |p: [f64; 2]| -> [f64; 2] {
        let (q, _) = t.lining_at_sigma(&table, p[1], p[0]);
        let (row, col) = ga.world_to_pixel(t.to_world(q[0], p[1], q[1])).unwrap();
        let (arc, chainage) = ga.arc_chainage(row, col);
        [chainage, arc]
    };
    let near = |x: &tunnelrecon_change::cracks::CrackChange, poly: &[[f64; 2]]| {
        let m: Vec<[f64; 2]> = poly.iter().map(|p| on_a(*p)).collect();
        let centre = [
            m.iter().map(|q| q[0]).sum::<f64>() / m.len() as f64,
            m.iter().map(|q| q[1]).sum::<f64>() / m.len() as f64,
        ];
        (x.centre_m[0] - centre[0]).hypot(x.centre_m[1] - centre[1]) < 0.1
    };
    // the grown crack: +80 mm (its 3D length) within 10 mm, +0.4 mm within 0.15 mm, its new part where the truth's is
    let g = &ep.grown[0];
    let k = tb.cracks.iter().find(|k| k.id == g.id).unwrap();
    let grown: Vec<_> = c.changes.iter().filter(|x| !x.cracks_a.is_empty() && near(x, &k.polyline_sigma_c)).collect();
    assert_eq!(grown.len(), 1, "{grown:?}");
    let x = grown[0];
    let (dl, dw) = (g.length_3d_m[1] - g.length_3d_m[0], g.width_mm[1] - g.width_mm[0]);
    let part = x.new_part.as_ref().expect("a new part");
    // the new part from the old end (added_sigma_c holds the vertices after it)
    let n_old = k.polyline_sigma_c.len() - g.added_sigma_c.len();
    let added: Vec<[f64; 2]> = k.polyline_sigma_c[n_old - 1..].iter().map(|p| on_a(*p)).collect();
    let range = |f: &dyn Fn(&[f64; 2]) -> f64| {
        added.iter().map(f).fold([f64::INFINITY, f64::NEG_INFINITY], |r, v| [r[0].min(v), r[1].max(v)])
    };
    let (tc, ta) = (range(&|q| q[0]), range(&|q| q[1]));
    println!(
        "grown {}: length {:+.2} mm (truth {:+.2}), new part {:.2} mm at chainage {:.4}-{:.4} m (truth {:.4}-{:.4}), arc {:.4}-{:.4} (truth {:.4}-{:.4}); width {:+.3} mm (truth {:+.3}) -> {}",
        g.id, x.length_change_m * 1e3, dl * 1e3, part.length_m * 1e3, part.chainage_m[0], part.chainage_m[1], tc[0], tc[1],
        part.arc_m[0], part.arc_m[1], ta[0], ta[1], x.width_change_mm, dw, x.status.name()
    );
    assert!(matches!(x.status, CrackStatus::Grown | CrackStatus::GrownWidened), "{x:?}");
    assert!((x.length_change_m - dl).abs() < 0.010, "{} vs {dl}", x.length_change_m);
    assert!((part.length_m - dl).abs() < 0.010, "{} vs {dl}", part.length_m);
    assert!((part.chainage_m[0] - tc[0]).abs() < 0.01 && (part.chainage_m[1] - tc[1]).abs() < 0.01, "{part:?}");
    assert!((x.width_change_mm - dw).abs() < 0.15, "{} vs {dw}", x.width_change_mm);
    // the new crack, and no other new or gone crack
    let n1 = tb.cracks.iter().find(|k| k.id == "N1").unwrap();
    let new: Vec<_> = c.changes.iter().filter(|x| x.status == CrackStatus::New).collect();
    assert!(new.len() == 1 && near(new[0], &n1.polyline_sigma_c), "{new:?}");
    let n1_len = tunnelrecon_survey::cracks_stage::length_3d(
        &n1.polyline_sigma_c
            .iter()
            .map(|p| {
                let (q, _) = t.lining_at_sigma(&table, p[1], p[0]);
                t.to_world(q[0], p[1], q[1])
            })
            .collect::<Vec<_>>(),
    );
    println!("new N1: {:.4} m (truth {:.4} m)", new[0].length_b_m, n1_len);
    assert!((new[0].length_b_m - n1_len).abs() < 0.02, "{} vs {n1_len}", new[0].length_b_m);
    assert!(c.changes.iter().all(|x| x.status != CrackStatus::Gone), "{:?}", c.changes);
    // the other cracks of both epochs (painted, 0.5-0.6 m): matched, none grown
    let others: Vec<_> =
        c.changes.iter().filter(|x| x.change != grown[0].change && x.status != CrackStatus::New).collect();
    assert!(others.len() >= 9, "{others:?}");
    for x in &others {
        assert!(x.new_part.as_ref().is_none_or(|p| p.length_m < 0.02) && x.length_change_m.abs() < 0.01, "{x:?}");
    }
    // every change has its close-up, twice as wide as a crack's: A | B
    for f in c.close_ups.iter().flatten() {
        assert!(out.join(f).is_file(), "{f}");
    }
    assert_eq!(c.close_ups.iter().flatten().count(), c.changes.len().min(32));
    change_page_names_every_block_and_crack_change(out, &r);
}

/// change.html parses (XHTML), has every block in order, a row for every
/// crack change, and its images are the files beside it.
fn change_page_names_every_block_and_crack_change(out: &Path, r: &tunnelrecon_rundir::ChangeRecord) {
    let text = std::fs::read_to_string(out.join("change.html")).unwrap();
    let doc = roxmltree::Document::parse_with_options(
        &text,
        roxmltree::ParsingOptions { allow_dtd: true, ..Default::default() },
    )
    .unwrap_or_else(|e| panic!("change.html does not parse: {e}"));
    let ids = |tag: &str| -> Vec<String> {
        doc.descendants()
            .filter(|n| n.tag_name().name() == tag)
            .filter_map(|n| n.attribute("id").map(String::from))
            .collect()
    };
    assert_eq!(ids("h2"), tunnelrecon_report::CHANGE_PAGE_BLOCKS.map(String::from).to_vec());
    let c = r.cracks.as_ref().unwrap();
    let rows = ids("tr");
    for x in &c.changes {
        assert!(rows.contains(&format!("crack-change-{}", x.change)), "no row for crack change {}", x.change);
    }
    let srcs: Vec<&str> =
        doc.descendants().filter(|n| n.tag_name().name() == "img").filter_map(|n| n.attribute("src")).collect();
    for f in r
        .blocks
        .iter()
        .map(|b| b.map_png.as_str())
        .chain(r.orthos.iter().map(|o| o.diff_png.as_str()))
        .chain(c.close_ups.iter().flatten().map(String::as_str))
    {
        assert!(srcs.contains(&f), "change.html does not show {f}");
    }
    for s in &srcs {
        assert!(out.join(s).is_file(), "{s}");
    }
    // the convergence figure: a point per section and series
    let svg = doc.descendants().find(|n| n.tag_name().name() == "svg").expect("the convergence figure");
    let dots = svg.descendants().filter(|n| n.tag_name().name() == "circle" && n.attribute("r") == Some("3")).count();
    assert!(dots >= r.sections.len() * 2 - 2, "{dots} points for {} sections", r.sections.len());
    println!("change.html: {} bytes, {} images, {} crack rows", text.len(), srcs.len(), c.changes.len());
}

#[test]
fn an_epoch_of_a_survey_with_other_images_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let (a, b) = (dir.path().join("a"), dir.path().join("b"));
    let (code, _, err) = common::run(&["-q", "simulate", "--lines", "200", "--out", a.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    common::assert_bad(
        &["simulate", "--epoch-of", a.to_str().unwrap(), "--seed", "2", "--out", b.to_str().unwrap()],
        &["--lines or --blocks", "lw-cam01-b00"],
    );
    assert!(!b.exists(), "{} was written", b.display());
}
