//! The vehicle twin from the command line (issue 15): `simulate --preset
//! curve-small --vehicle` writes SPEC's whole-run survey (trajectory, lines
//! tables, images over the whole run, truth of every pose); `profile` and
//! `calibrate` read it (the mounting of each image against the truth, within
//! 3 of its standard deviations; the check pixels along the run mapped from
//! the run's own outputs, in mm against the truth); its bad files are refused by file and line,
//! by image, line and time, or by image and chainage (a mounting outside the
//! lining): exit 2, nothing written; `run` and `reconstruct`, not built for
//! whole-run images, refuse it before writing anything; `--vehicle` on a
//! straight preset is refused.

// test helpers outside #[test] functions: a panic is a failed test
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use common::{assert_bad, run};
use std::path::{Path, PathBuf};
use tunnelrecon_sim::Truth;
use tunnelrecon_survey::records::RunDir;

/// A copy of the twin's survey.toml in `dir` with `edit` applied, its files
/// still the twin's (absolute paths), and `files` (name, text) written
/// beside it.
fn variant(sim: &Path, dir: &Path, edit: &dyn Fn(String) -> String, files: &[(&str, String)]) -> PathBuf {
    let _ = std::fs::remove_dir_all(dir);
    std::fs::create_dir_all(dir).unwrap();
    let mut text = std::fs::read_to_string(sim.join("survey.toml")).unwrap();
    for d in ["cloud/", "images/", "lines/", "targets/", "trajectory.csv"] {
        text = text.replace(&format!("\"{d}"), &format!("\"{}/{d}", sim.display()));
    }
    for (name, body) in files {
        std::fs::write(dir.join(name), body).unwrap();
    }
    let p = dir.join("survey.toml");
    std::fs::write(&p, edit(text)).unwrap();
    p
}

#[test]
fn the_vehicle_twin_profile_calibrate_and_its_bad_inputs() {
    let tmp = PathBuf::from(env!("CARGO_TARGET_TMPDIR"));
    let dir = tmp.join("vehicle-sim");
    let _ = std::fs::remove_dir_all(&dir);
    let (code, _, err) =
        run(&["-q", "simulate", "--preset", "curve-small", "--vehicle", "--out", dir.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    let truth: Truth = serde_json::from_str(&std::fs::read_to_string(dir.join("truth/truth.json")).unwrap()).unwrap();
    let v = truth.vehicle.clone().expect("the vehicle's truth");
    for (id, im) in &v.images {
        let tif = tunnelrecon_raster::tiff_info(&dir.join(format!("images/{id}.tif"))).unwrap();
        // one image over the whole run: lines wide, pixels high
        assert_eq!((tif.width, tif.height), (im.lines, im.intrinsics.pixels), "{id}");
        assert!(dir.join(format!("lines/{id}.csv")).exists() && dir.join(&im.poses_file).exists());
    }
    let survey = dir.join("survey.toml");
    let s = survey.to_str().unwrap();

    let out = dir.join("run");
    // profile and calibrate read it
    let (code, _, err) = run(&["-q", "profile", s, "--out", out.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    let (code, stdout, err) = run(&["calibrate", s, "--out", out.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    assert!(stdout.contains("lw-cam01") && stdout.contains("warning: weak geometry"), "{stdout}");
    let rd = RunDir::new(&out);
    for (id, im) in &v.images {
        let rec = rd.load_sensor(id).unwrap();
        assert_eq!(rec.schema_version, 2, "{id}: a whole-run sensor file is version 2");
        let m = rec.mount.as_ref().expect("the mounting");
        let t = &im.mount;
        for q in 0..3 {
            let (e, sd) = (m.lever_arm_m[q] - t.lever_arm_m[q], m.lever_arm_sd_m[q]);
            println!("{id} lever arm [{q}]: error {:.1} mm, sd {:.1} mm", e * 1e3, sd * 1e3);
            assert!(e.abs() <= 3.0 * sd && sd < 0.05, "{id} lever arm {q}: {e} vs sd {sd}");
            let (e, sd) = (m.boresight_deg[q] - t.boresight_deg[q], m.boresight_sd_deg[q]);
            println!("{id} boresight [{q}]: error {e:.3} deg, sd {sd:.3} deg");
            assert!(e.abs() <= 3.0 * sd && sd < 0.6, "{id} boresight {q}: {e} vs sd {sd}");
        }
        // the check targets (held out) and the leave-one-out of the controls, in mm
        let check = rec.check_rmse_m.unwrap();
        println!(
            "{id}: control {:.1} mm, check {:.1} mm, loo {:.1} mm",
            rec.rmse_m * 1e3,
            check * 1e3,
            rec.loo_rmse_m.unwrap() * 1e3
        );
        assert!(check < 0.012 && rec.loo_rmse_m.unwrap() < 0.015, "{id}: check {check}");
        assert!(rec.warnings.iter().any(|w| w.contains("weak geometry")), "{id}: {:?}", rec.warnings);
        assert_eq!(m.lines, im.lines);
    }
    // check pixels along the whole run, mapped from the run's own outputs: the
    // calibrated mounting, the trajectory and the run's lining swept along its centre line
    for id in v.images.keys() {
        let (e, n) = common::check_pixel_errors(&out, &truth, id);
        assert_eq!(e.len(), n, "{id}: every check pixel lands on the lining");
        within_5_12_mm(&format!("{id}: check pixels along the run"), e, 100);
    }
    let csv = std::fs::read_to_string(rd.calibration_csv()).unwrap();
    let mut rows = csv.lines();
    assert!(rows.next().unwrap().ends_with(",theta_sd_deg,phi_sd_deg,omega_sd_deg"), "{csv}");
    assert!(rows.all(|r| r.contains(",whole run,") && r.split(',').count() == 23), "{csv}");

    // run completes: each image's cloud and each block's from the lines in it, the
    // comparison against the LiDAR; the ortho (and so cracks) not built, said so
    let (code, stdout, err) = run(&["run", s, "--out", out.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    assert!(stdout.contains("ortho        not built for whole-run images"), "{stdout}");
    assert!(!out.join("ortho").exists());
    whole_run_clouds_against_the_truth(&out, &truth, v.images.keys().cloned().collect());
    keyed_mapping_against_the_3d_cast(&out, v.images.iter().map(|(id, im)| (id.clone(), im.lines)).collect());
    // the ortho command refuses them by name
    assert_bad(&["ortho", s, "--out", out.to_str().unwrap()], &["image lw-cam01 is a whole-run image", "ortho"]);

    // bad inputs: exit 2, the file and line / the image, line and time / the image and chainage; nothing written
    let traj = std::fs::read_to_string(dir.join("trajectory.csv")).unwrap();
    let bad = |name: &str, edit: &dyn Fn(String) -> String, files: &[(&str, String)], needles: &[&str]| {
        let d = tmp.join(format!("vehicle-bad-{name}"));
        let p = variant(&dir, &d, edit, files);
        let o = d.join("run");
        assert_bad(&["run", p.to_str().unwrap(), "--out", o.to_str().unwrap()], needles);
        assert!(!o.exists(), "{name}: nothing written");
    };
    let mut rows: Vec<&str> = traj.lines().collect();
    rows.swap(4, 5);
    bad(
        "time",
        &|t| t.replace(&format!("{}/trajectory.csv", dir.display()), "trajectory.csv"),
        &[("trajectory.csv", rows.join("\n") + "\n")],
        &["trajectory.csv", "line 6", "does not increase"],
    );
    let half: Vec<&str> = traj.lines().take(traj.lines().count() / 2).collect();
    bad(
        "short",
        &|t| t.replace(&format!("{}/trajectory.csv", dir.display()), "trajectory.csv"),
        &[("trajectory.csv", half.join("\n") + "\n")],
        &["image lw-cam01", "outside the trajectory", "images[0].lines"],
    );
    let lines = std::fs::read_to_string(dir.join("lines/lw-cam01.csv")).unwrap();
    let mut lrows: Vec<&str> = lines.lines().collect();
    lrows.swap(3, 4);
    bad(
        "lines",
        &|t| t.replace(&format!("{}/lines/lw-cam01.csv", dir.display()), "lw.csv"),
        &[("lw.csv", lrows.join("\n") + "\n")],
        &["lw.csv", "line 5", "does not increase"],
    );
    bad(
        "block-and-lines",
        &|t| t.replacen("camera = \"cam01\"\n", "camera = \"cam01\"\nblock = 0\n", 1),
        &[],
        &["images[0].lines", "either block"],
    );
    // a starting mounting 20 m up: the sensor is outside the lining (calibrate after profile)
    let d = tmp.join("vehicle-bad-mount");
    let p = variant(
        &dir,
        &d,
        &|t| {
            t.replacen(
                "camera = \"cam01\"\n",
                "camera = \"cam01\"\nmount_lever_arm_m = [0.8, 1.5, 20.0]\nmount_boresight_deg = [159.0, 0.0, 0.0]\n",
                1,
            )
        },
        &[],
    );
    let o = d.join("run");
    let (code, _, err) = run(&["-q", "profile", p.to_str().unwrap(), "--out", o.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    assert_bad(
        &["calibrate", p.to_str().unwrap(), "--out", o.to_str().unwrap()],
        &["image lw-cam01", "the starting mounting", "outside the lining at chainage"],
    );
    assert!(!o.join("sensors").exists() && !o.join("calibration.csv").exists(), "nothing written");

    assert_bad(
        &["simulate", "--preset", "small", "--vehicle", "--out", dir.join("x").to_str().unwrap()],
        &["--vehicle", "curve"],
    );
    assert!(!dir.join("x").exists());
}

/// The `run` clouds of the vehicle twin against its truth: every 499th point
/// of each image cloud and of each block cloud, its `(image_row,
/// image_col)` cast through the true pose into the true lining (a block
/// cloud's point: the nearer of its images' true points, metres apart);
/// each block's points within the block (its chainage); the comparison's
/// M3C2 median against the LiDAR of each block.
fn whole_run_clouds_against_the_truth(out: &Path, truth: &Truth, ids: Vec<String>) {
    use tunnelrecon_sim::vehicle::VehicleRun;
    use tunnelrecon_sim::{Lining, Preset, Scenario};
    let seed = truth.seed;
    let vr = VehicleRun::new(Scenario::preset(Preset::CurveSmall, Lining::Ellipse, seed), seed);
    let table = vr.scenario.tunnel.arc_table();
    let true_of = |id: &str, i: f64, k: f64| {
        let im = vr.images.iter().find(|im| im.id == id).unwrap();
        vr.hit_of_pixel(&table, im, i, k)
    };
    // (world point, row, col) of every 499th point
    let sample = |path: &Path| -> Vec<([f64; 3], f64, f64)> {
        let mut r = las::Reader::from_path(path).unwrap();
        let mut v = Vec::new();
        let mut n = 0usize;
        loop {
            let pd = r.read_points(500_000).unwrap();
            if pd.is_empty() {
                return v;
            }
            for p in pd.points() {
                let p = p.unwrap();
                if n.is_multiple_of(499) {
                    let e = &p.extra_bytes;
                    let row = u16::from_le_bytes([e[0], e[1]]) as f64;
                    let col = u32::from_le_bytes([e[2], e[3], e[4], e[5]]) as f64;
                    v.push(([p.x, p.y, p.z], row, col));
                }
                n += 1;
            }
        }
    };
    let dist = |a: [f64; 3], b: [f64; 3]| (0..3).map(|q| (a[q] - b[q]).powi(2)).sum::<f64>().sqrt();
    for id in &ids {
        let pts = sample(&out.join(format!("clouds/{id}.laz")));
        let e: Vec<f64> = pts.iter().filter_map(|(p, i, k)| true_of(id, *i, *k).map(|h| dist(*p, h.world))).collect();
        assert!(e.len() * 100 >= pts.len() * 99, "{id}: the points see the true lining");
        within_5_12_mm(&format!("{id} cloud"), e, 1000);
    }
    let blocks: Vec<usize> = (0..3).filter(|b| out.join(format!("clouds/block-{b:02}.laz")).exists()).collect();
    assert_eq!(blocks, vec![0, 1, 2], "a cloud for every block of the 60 m twin");
    for b in blocks {
        let pts = sample(&out.join(format!("clouds/block-{b:02}.laz")));
        let hits: Vec<(f64, f64)> = pts
            .iter()
            .filter_map(|(p, i, k)| {
                ids.iter()
                    .filter_map(|id| true_of(id, *i, *k))
                    .map(|h| (dist(*p, h.world), h.chainage_m))
                    .min_by(|a, b| a.0.total_cmp(&b.0))
            })
            .collect();
        // the lines whose middle pixel is in the block: the other pixels within the view's 0.3 m along
        let (lo, hi) = (20.0 * b as f64 - 0.3, 20.0 * (b + 1) as f64 + 0.3);
        assert!(hits.iter().all(|h| h.1 > lo && h.1 < hi), "block {b}: points outside its chainage");
        within_5_12_mm(&format!("block {b} cloud"), hits.iter().map(|h| h.0).collect(), 1000);
        let c: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join(format!("compare/block-{b:02}.json"))).unwrap())
                .unwrap();
        let m = c["m3c2"]["summary"]["median_m"].as_f64().unwrap();
        println!("block {b}: M3C2 median {:.1} mm against the LiDAR", m * 1e3);
        assert!(m.abs() < 0.005, "block {b}: M3C2 median {m}");
    }
}

/// The fast mapping of a whole-run image (key lines at the trajectory's
/// rows, cast in the lining's tangent prism, linear between) against the
/// general per-pixel 3-D cast on the swept lining (its oracle): every 7th
/// pixel of every 97th line, within 0.1 mm; and it casts few lines.
fn keyed_mapping_against_the_3d_cast(out: &Path, ids: Vec<(String, u32)>) {
    use tunnelrecon_survey::whole_run::{SweptLining, WholeRunImage};
    let lining = std::sync::Arc::new(SweptLining::of_run(out).unwrap());
    for (id, total) in ids {
        let img = WholeRunImage::load(out, &id, lining.clone()).unwrap();
        let t = std::time::Instant::now();
        let map = img.mapping().unwrap();
        let built = t.elapsed().as_secs_f64();
        let lines = map.key_lines().unwrap();
        let total = total as usize;
        let mut worst = 0.0f64;
        let mut n = 0;
        for k in (0..total as u32).step_by(97) {
            for i in (k % 7..map.pixels).step_by(7) {
                let (a, b) = (map.world(i, k), img.world_of(i as f64, k as f64));
                if let (false, Some(b)) = (a[0].is_nan(), b) {
                    worst = worst.max((0..3).map(|q| (a[q] - b[q]).powi(2)).sum::<f64>().sqrt());
                    n += 1;
                }
            }
        }
        println!("{id}: keyed mapping built in {built:.2} s, {lines} key lines of {total}; against the 3-D cast: {n} pixels, max {:.4} mm", worst * 1e3);
        assert!(n > 5000 && worst <= 1e-4, "{id}: {worst} m");
        assert!(lines * 5 < total, "{id}: {lines} key lines of {total}");
    }
}

/// The check-pixel goal on errors `e` (m): more than `n` of them,
/// median within 5 mm, p95 within 12 mm (printed in mm).
fn within_5_12_mm(what: &str, mut e: Vec<f64>, n: usize) {
    e.sort_by(f64::total_cmp);
    let (median, p95) = (e[e.len() / 2], e[(e.len() * 95) / 100]);
    println!(
        "{what}: {}: median {:.1} mm, p95 {:.1} mm, max {:.1} mm against the truth",
        e.len(),
        median * 1e3,
        p95 * 1e3,
        e[e.len() - 1] * 1e3
    );
    assert!(e.len() > n && median < 0.005 && p95 < 0.012, "{what}: median {median}, p95 {p95}");
}
