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
