//! What the binary's end-to-end tests share: the binary, a simulated
//! survey folder, running a command, the bad-input assertion, a run's
//! outputs checked by their readers.

// test helpers outside #[test] functions: a panic is a failed test
#![allow(clippy::unwrap_used, clippy::expect_used)]
// each test file uses some of these
#![allow(dead_code)]

use std::path::Path;
use std::path::PathBuf;
use std::process::Command;
use tunnelrecon_cloud::create;
use tunnelrecon_cloud::PointChunk;
use tunnelrecon_cloud::WriteOptions;
use tunnelrecon_sim::simulate_mls;
use tunnelrecon_sim::MlsParams;
use tunnelrecon_sim::TrueTunnel;

pub fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_tunnelrecon"))
}

pub fn tunnel() -> TrueTunnel {
    TrueTunnel {
        origin_world: [350_100.0, 4_800_200.0, 512.0],
        azimuth_rad: 0.4,
        slope_rad: 0.005,
        shape: tunnelrecon_sim::Shape::Ellipse { a_m: 5.113, b_m: 5.168 },
        phi_rad: 0.0,
        drift_m: 0.0,
        drift_wavelength_m: 100.0,
        length_m: 20.0,
        road_y_m: -1.6,
        curve: None,
    }
}

/// A survey folder with a 20 m LAZ cloud at ~750 points/m^2.
pub fn survey_dir(dir: &Path) -> PathBuf {
    std::fs::create_dir_all(dir.join("mls")).unwrap();
    let mut w = create(&dir.join("mls/block-00.laz"), WriteOptions::default()).unwrap();
    let p = MlsParams { to_m: 20.0, line_spacing_m: 0.04, point_spacing_m: 0.035, ..Default::default() };
    simulate_mls(&tunnel(), &p, |c: &PointChunk, _| w.write(c, &[])).unwrap();
    w.finish().unwrap();
    let toml = dir.join("survey.toml");
    std::fs::write(&toml, "name = \"test tunnel\"\nblock_length_m = 20.0\n[cloud]\nfiles = [\"mls/block-00.laz\"]\n[profile]\nslice_width_m = 0.1\nsections_per_block = 6\n").unwrap();
    toml
}

pub fn run(args: &[&str]) -> (i32, String, String) {
    let o = bin().args(args).output().unwrap();
    (
        o.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

pub fn assert_bad(args: &[&str], needles: &[&str]) -> String {
    let (code, _, stderr) = run(args);
    assert_eq!(code, 2, "expected exit 2 for {args:?}, got {code}: {stderr}");
    assert!(!stderr.contains("panicked") && !stderr.contains("internal error"), "{stderr}");
    assert_eq!(stderr.lines().filter(|l| l.starts_with("error:")).count(), 1, "one message: {stderr}");
    for n in needles {
        assert!(stderr.contains(n), "message lacks {n:?}: {stderr}");
    }
    stderr
}

/// A simulated survey with its profile stage run (shared by the calibration tests).
pub fn simulated_run(dir: &Path) -> (PathBuf, PathBuf) {
    let sim = dir.join("sim");
    let (code, _, err) = run(&["-q", "simulate", "--preset", "small", "--out", sim.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    let out = dir.join("run");
    let (code, _, err) =
        run(&["-q", "profile", sim.join("survey.toml").to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    (sim, out)
}

/// Every output of a finished run, opened by its reader.
pub fn assert_run_outputs_valid(out: &Path, images: &[&str]) {
    for f in ["profile.json", "compare/block-00.json", "ortho/block-00.json"] {
        let _: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join(f)).unwrap()).unwrap_or_else(|e| panic!("{f}: {e}"));
    }
    for id in images {
        let _: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join(format!("sensors/{id}.json"))).unwrap()).unwrap();
        let c = tunnelrecon_cloud::read_all(&out.join(format!("clouds/{id}.laz"))).unwrap();
        assert_eq!(c.len(), 2048 * 3000, "{id}");
    }
    assert_eq!(std::fs::read_to_string(out.join("calibration.csv")).unwrap().lines().count(), images.len() + 1);
    let b = tunnelrecon_cloud::read_all(&out.join("clouds/block-00.laz")).unwrap();
    assert!(b.len() > 2 * 2048 * 3000);
    let img = tunnelrecon_raster::read_tiff(&out.join("ortho/block-00.tif")).unwrap();
    assert!(img.width > 1000 && img.height > 1000);
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    assert!(html.trim_end().ends_with("</html>"));
    // no temporary file left behind
    for p in tree(out) {
        assert!(!p.to_string_lossy().ends_with(".tmp"), "left behind: {}", p.display());
    }
}

/// Every file under `dir`, relative, sorted.
pub fn tree(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap().flatten() {
            let p = e.path();
            if p.is_dir() {
                stack.push(p);
            } else {
                out.push(p.strip_prefix(dir).unwrap().to_path_buf());
            }
        }
    }
    out.sort();
    out
}

/// A 1.2 m x 1.2 m rough plane at height 500 + `dz`, 1 cm spacing.
pub fn plane(dir: &Path, name: &str, dz: f64) -> PathBuf {
    let mut s = String::new();
    for i in 0..120 {
        for j in 0..120 {
            s.push_str(&format!(
                "{:.4} {:.4} {:.4}\n",
                350_000.0 + i as f64 * 0.01,
                4_800_000.0 + j as f64 * 0.01,
                500.0 + dz + 0.001 * ((i * 7 + j * 3) % 5) as f64
            ));
        }
    }
    let p = dir.join(name);
    std::fs::write(&p, s).unwrap();
    p
}

/// The small preset (seed 1) in `root/sim-a` and its second epoch (seed 2)
/// in `root/sim-b`, each then taken by `stage` (`profile` or `run`) into
/// `root/run-a`, `root/run-b`: (sim_a, sim_b, run_a, run_b).
#[allow(dead_code)]
pub fn two_epochs(root: &Path, stage: &str) -> (PathBuf, PathBuf, PathBuf, PathBuf) {
    let s = |p: &Path| p.to_str().unwrap().to_string();
    let (sim_a, sim_b) = (root.join("sim-a"), root.join("sim-b"));
    let (code, _, err) = run(&["-q", "simulate", "--preset", "small", "--seed", "1", "--out", &s(&sim_a)]);
    assert_eq!(code, 0, "{err}");
    let (code, _, err) = run(&["-q", "simulate", "--epoch-of", &s(&sim_a), "--seed", "2", "--out", &s(&sim_b)]);
    assert_eq!(code, 0, "{err}");
    let (run_a, run_b) = (root.join("run-a"), root.join("run-b"));
    for (sim, out) in [(&sim_a, &run_a), (&sim_b, &run_b)] {
        let (code, _, err) = run(&["-q", stage, &s(&sim.join("survey.toml")), "--out", &s(out)]);
        assert_eq!(code, 0, "{err}");
    }
    (sim_a, sim_b, run_a, run_b)
}

/// The twin's check pixels of whole-run image `id` mapped from run folder
/// `out`'s own outputs (its sensor file, the trajectory, profile.json):
/// the distances (m) of those that land on the lining from their truth,
/// sorted, and how many check pixels the image has.
pub fn check_pixel_errors(out: &Path, truth: &tunnelrecon_sim::Truth, id: &str) -> (Vec<f64>, usize) {
    let cps: Vec<_> = truth.check_pixels.iter().filter(|c| c.image == id).collect();
    let px: Vec<[f64; 2]> = cps.iter().map(|c| [c.image_row, c.image_col]).collect();
    let got = tunnelrecon_survey::measure_stage::map_pixels(out, id, &px).unwrap();
    let mut e: Vec<f64> = got
        .iter()
        .zip(&cps)
        .filter_map(|(g, c)| g.map(|g| (0..3).map(|q| (g[q] - c.world[q]).powi(2)).sum::<f64>().sqrt()))
        .collect();
    e.sort_by(f64::total_cmp);
    (e, cps.len())
}

/// The median and p95 of errors `e` (m), printed in mm with their count and max.
pub fn median_p95_mm(what: &str, mut e: Vec<f64>) -> (f64, f64) {
    e.sort_by(f64::total_cmp);
    let (median, p95) = (e[e.len() / 2], e[(e.len() * 95) / 100]);
    println!(
        "{what}: {}: median {:.1} mm, p95 {:.1} mm, max {:.1} mm against the truth",
        e.len(),
        median * 1e3,
        p95 * 1e3,
        e[e.len() - 1] * 1e3
    );
    (median, p95)
}

/// The check pixels of whole-run images `ids` mapped from run folder `out`
/// ([`check_pixel_errors`]), the images pooled, per 50 m of the true
/// point's chainage (the last stretch takes the run's end): printed, and
/// each stretch's (median, p95) in m.
pub fn check_pixels_per_50m(out: &Path, truth: &tunnelrecon_sim::Truth, ids: &[&str]) -> Vec<(f64, f64)> {
    let n = ((truth.tunnel.length_m / 50.0).floor() as usize).max(1);
    (0..n)
        .map(|q| {
            let mut t = truth.clone();
            t.check_pixels.retain(|c| ((truth.tunnel.to_section(c.world)[1] / 50.0).floor() as usize).min(n - 1) == q);
            let e: Vec<f64> = ids.iter().flat_map(|id| check_pixel_errors(out, &t, id).0).collect();
            median_p95_mm(&format!("{} check pixels at {}-{} m", ids.join(" + "), 50 * q, 50 * (q + 1)), e)
        })
        .collect()
}

/// Whole-run image `id`'s calibrated mounting (`sensors/<id>.json` in
/// `out`) against the twin's true one, printed: the lever arm's three
/// errors (m), then the boresight's (deg), each with its standard deviation.
pub fn mount_errors(out: &Path, v: &tunnelrecon_sim::truth::VehicleTruth, id: &str) -> [(f64, f64); 6] {
    let rec = tunnelrecon_survey::records::RunDir::new(out).load_sensor(id).unwrap();
    let m = rec.mount.as_ref().expect("the mounting");
    let t = &v.images[id].mount;
    let mut r = [(0.0, 0.0); 6];
    for q in 0..3 {
        let (e, sd) = (m.lever_arm_m[q] - t.lever_arm_m[q], m.lever_arm_sd_m[q]);
        println!("{id} lever arm [{q}]: error {:.1} mm, sd {:.1} mm, error/sd {:.2}", e * 1e3, sd * 1e3, e / sd);
        r[q] = (e, sd);
        let (e, sd) = (m.boresight_deg[q] - t.boresight_deg[q], m.boresight_sd_deg[q]);
        println!("{id} boresight [{q}]: error {e:.3} deg, sd {sd:.3} deg, error/sd {:.2}", e / sd);
        r[3 + q] = (e, sd);
    }
    r
}

/// How far registration `g` composed with the twin's misregistration `m`
/// moves the tunnel's lining (54 points: 9 stations, 6 points of the
/// section each): the worst displacement across the axis and along it (m).
pub fn registration_residual(
    g: &tunnelrecon_change::icp::Registration,
    m: &tunnelrecon_sim::epoch::RigidMotion,
    tun: &TrueTunnel,
) -> (f64, f64) {
    let (axis, _, _) = tun.basis();
    let (mut across, mut along) = (0.0f64, 0.0f64);
    for k in 0..=8 {
        let c = tun.length_m * k as f64 / 8.0;
        for (x, y) in [(0.0, 0.0), (5.1, 0.0), (-5.1, 0.0), (0.0, 5.17), (4.0, -2.0), (-4.0, -2.0)] {
            let p = tun.to_world(x, c, y);
            let q = g.apply(m.apply(p));
            let d = [q[0] - p[0], q[1] - p[1], q[2] - p[2]];
            let a: f64 = (0..3).map(|i| d[i] * axis[i]).sum();
            across = across.max(((0..3).map(|i| d[i] * d[i]).sum::<f64>() - a * a).max(0.0).sqrt());
            along = along.max(a.abs());
        }
    }
    (across, along)
}

/// Print where the measured lining curves of `run_dir` are furthest from
/// the truth: the block, the curve's chainage, the vertex and its distance.
pub fn print_lining_max(run_dir: &Path, truth: &Path) {
    let v = tunnelrecon_twin_check::lining_vertex_errors(run_dir, truth).unwrap();
    if let Some(e) = v.iter().max_by(|a, b| a.distance_m.abs().total_cmp(&b.distance_m.abs())) {
        println!(
            "lining curves vs truth: the max at block {}, {:.2} m, vertex {} of {} ({:.3}, {:.3}) m, {:+.1} mm",
            e.block,
            e.chainage_m,
            e.index,
            e.of,
            e.point_m[0],
            e.point_m[1],
            e.distance_m * 1e3
        );
    }
}

/// The trajectory correction of run folder `out` (DIR/trajectory-correction.json)
/// against the twin's true INS error (`sim`'s truth/trajectory.csv less its
/// trajectory.csv: what the correction should be) at every knot: printed,
/// and the rms per axis (m) of the true error (the uncorrected
/// trajectory's) and of the corrected trajectory's (true error less the
/// correction).
pub fn correction_against_truth(out: &Path, sim: &Path) -> ([f64; 3], [f64; 3]) {
    use tunnelrecon_survey::trajectory_file::read_trajectory;
    let c = tunnelrecon_survey::records::RunDir::load_trajectory_correction(
        &tunnelrecon_survey::records::RunDir::new(out).trajectory_correction_json(),
    )
    .unwrap();
    let truth = read_trajectory(&sim.join("truth/trajectory.csv")).unwrap();
    let ins = read_trajectory(&sim.join("trajectory.csv")).unwrap();
    let (mut before, mut after) = ([0.0; 3], [0.0; 3]);
    for (k, d) in c.knots_m.iter().enumerate() {
        let t = c.t0_s + k as f64 * c.knot_s;
        let (a, b) = (truth.body_at(t).unwrap().translation.vector, ins.body_at(t).unwrap().translation.vector);
        for q in 0..3 {
            let e = a[q] - b[q];
            before[q] += e * e;
            after[q] += (e - d[q]).powi(2);
        }
    }
    let n = c.knots_m.len() as f64;
    let (before, after) = (before.map(|v| (v / n).sqrt()), after.map(|v| (v / n).sqrt()));
    println!(
        "trajectory against the truth at {} knots ({} s apart): rms x, y, z {:.2}, {:.2}, {:.2} mm uncorrected, {:.2}, {:.2}, {:.2} mm corrected",
        c.knots_m.len(),
        c.knot_s,
        before[0] * 1e3,
        before[1] * 1e3,
        before[2] * 1e3,
        after[0] * 1e3,
        after[1] * 1e3,
        after[2] * 1e3
    );
    (before, after)
}
