//! The binary end to end: outputs, exit codes and messages for bad input.

// test helpers outside #[test] functions: a panic is a failed test
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};
use std::process::Command;
use tunnelrecon_cloud::{create, PointChunk, WriteOptions};
use tunnelrecon_sim::{simulate_mls, MlsParams, TrueTunnel};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_tunnelrecon"))
}

fn tunnel() -> TrueTunnel {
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
    }
}

/// A survey folder with a 20 m LAZ cloud at ~750 points/m^2.
fn survey_dir(dir: &Path) -> PathBuf {
    std::fs::create_dir_all(dir.join("mls")).unwrap();
    let mut w = create(&dir.join("mls/block-00.laz"), WriteOptions::default()).unwrap();
    let p = MlsParams { to_m: 20.0, line_spacing_m: 0.04, point_spacing_m: 0.035, ..Default::default() };
    simulate_mls(&tunnel(), &p, |c: &PointChunk, _| w.write(c, &[])).unwrap();
    w.finish().unwrap();
    let toml = dir.join("survey.toml");
    std::fs::write(&toml, "name = \"test tunnel\"\nblock_length_m = 20.0\n[cloud]\nfiles = [\"mls/block-00.laz\"]\n[profile]\nslice_width_m = 0.1\nsections_per_block = 6\n").unwrap();
    toml
}

fn run(args: &[&str]) -> (i32, String, String) {
    let o = bin().args(args).output().unwrap();
    (
        o.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

#[test]
fn profile_writes_every_output_with_the_spec_keys() {
    let tmp = tempfile::tempdir().unwrap();
    let toml = survey_dir(tmp.path());
    let out = tmp.path().join("run");
    let (code, stdout, stderr) = run(&["profile", toml.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert_eq!(code, 0, "{stderr}");
    assert!(stdout.contains("6 sections in 1 blocks"), "{stdout}");
    let j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("profile.json")).unwrap()).unwrap();
    let s = &j["sections"].as_array().unwrap();
    assert_eq!(s.len(), 6);
    for key in [
        "block",
        "section",
        "chainage_m",
        "a_m",
        "b_m",
        "phi_rad",
        "x0_m",
        "y0_m",
        "rms_m",
        "radial_error_pct",
        "n_points",
        "n_inliers",
        "center_world",
    ] {
        assert!(!s[0][key].is_null(), "sections[].{key}");
    }
    let chainages: Vec<f64> = s.iter().map(|x| x["chainage_m"].as_f64().unwrap()).collect();
    assert_eq!(chainages, vec![0.0, 3.8, 7.6, 11.4, 15.2, 19.0]);
    for x in s.iter() {
        assert!((x["a_m"].as_f64().unwrap() - 5.113).abs() < 0.002);
        assert!((x["b_m"].as_f64().unwrap() - 5.168).abs() < 0.002);
    }
    let b = &j["blocks"][0];
    for key in ["block", "chainage_start_m", "chainage_end_m", "frame", "mean", "representative_section"] {
        assert!(!b[key].is_null(), "blocks[].{key}");
    }
    for key in ["origin_world", "axis", "right", "up"] {
        assert_eq!(b["frame"][key].as_array().unwrap().len(), 3);
    }
    for key in ["a_m", "b_m", "phi_rad", "x0_m", "y0_m"] {
        assert!(b["mean"][key].is_f64());
    }
    // one block: no boundary, the quartiles are null but present
    assert!(j["continuity"].get("delta_a_m").is_some() && j["continuity"]["delta_a_m"].is_null());
    let csv = std::fs::read_to_string(out.join("sections.csv")).unwrap();
    assert!(
        csv.starts_with("block,section,chainage_m,a_m,b_m,phi_rad,x0_m,y0_m,rms_m,radial_error_pct,n_points,n_inliers")
    );
    assert_eq!(csv.lines().count(), 7);
    assert!(std::fs::read_to_string(out.join("blocks.csv")).unwrap().lines().count() == 2);
    for k in 0..6 {
        let svg = std::fs::read_to_string(out.join(format!("figures/section-b00-s{k:02}.svg"))).unwrap();
        assert!(svg.contains("<svg") && svg.contains("<polyline") && svg.contains("circle"));
    }
    assert!(out.join("figures/continuity.svg").exists());
}

fn assert_bad(args: &[&str], needles: &[&str]) -> String {
    let (code, _, stderr) = run(args);
    assert_eq!(code, 2, "expected exit 2 for {args:?}, got {code}: {stderr}");
    assert!(!stderr.contains("panicked") && !stderr.contains("internal error"), "{stderr}");
    assert_eq!(stderr.lines().filter(|l| l.starts_with("error:")).count(), 1, "one message: {stderr}");
    for n in needles {
        assert!(stderr.contains(n), "message lacks {n:?}: {stderr}");
    }
    stderr
}

#[test]
fn bad_inputs_exit_2_with_the_culprit_named_and_nothing_written() {
    let tmp = tempfile::tempdir().unwrap();
    let toml = survey_dir(tmp.path());
    let out = tmp.path().join("out");
    let o = out.to_str().unwrap();
    // missing survey
    assert_bad(&["profile", "nope.toml", "--out", o], &["nope.toml"]);
    // unknown key with a suggestion
    let bad = tmp.path().join("bad-key.toml");
    std::fs::write(&bad, "name = \"x\"\n[cloud]\nfiles = [\"mls/block-00.laz\"]\n[profile]\nsections_per_blok = 6\n")
        .unwrap();
    assert_bad(
        &["profile", bad.to_str().unwrap(), "--out", o],
        &["bad-key.toml", "line 5", "sections_per_blok", "did you mean `sections_per_block`"],
    );
    // missing cloud file
    let bad = tmp.path().join("missing-cloud.toml");
    std::fs::write(&bad, "name = \"x\"\n[cloud]\nfiles = [\"mls/none.laz\"]\n").unwrap();
    assert_bad(&["profile", bad.to_str().unwrap(), "--out", o], &["cloud.files[0]", "none.laz"]);
    // truncated LAZ
    let laz = std::fs::read(tmp.path().join("mls/block-00.laz")).unwrap();
    std::fs::write(tmp.path().join("mls/cut.laz"), &laz[..laz.len() / 3]).unwrap();
    let bad = tmp.path().join("cut.toml");
    std::fs::write(&bad, "name = \"x\"\n[cloud]\nfiles = [\"mls/cut.laz\"]\n").unwrap();
    assert_bad(&["profile", bad.to_str().unwrap(), "--out", o], &["cut.laz"]);
    // NaN coordinates
    std::fs::write(tmp.path().join("mls/nan.xyz"), "350000 4800000 500\n350001 nan 500\n").unwrap();
    let bad = tmp.path().join("nan.toml");
    std::fs::write(&bad, "name = \"x\"\n[cloud]\nfiles = [\"mls/nan.xyz\"]\n").unwrap();
    assert_bad(&["profile", bad.to_str().unwrap(), "--out", o], &["nan.xyz", "line 2", "non-finite"]);
    // an empty file in the cloud list
    let bad = tmp.path().join("empty.toml");
    std::fs::write(&bad, "name = \"x\"\n[cloud]\nfiles = [\"mls/block-00.laz\", \"mls/empty.xyz\"]\n").unwrap();
    std::fs::write(tmp.path().join("mls/empty.xyz"), "").unwrap();
    assert_bad(&["profile", bad.to_str().unwrap(), "--out", o], &["empty.xyz", "no points"]);
    // an empty slice: the cloud has a gap around section 2 (chainage 7.6 m)
    for (name, from, to) in [("gap-a.laz", 0.0, 7.0), ("gap-b.laz", 8.2, 20.0)] {
        let mut w = create(&tmp.path().join("mls").join(name), WriteOptions::default()).unwrap();
        let p =
            MlsParams { from_m: from, to_m: to, line_spacing_m: 0.04, point_spacing_m: 0.035, ..Default::default() };
        simulate_mls(&tunnel(), &p, |c: &PointChunk, _| w.write(c, &[])).unwrap();
        w.finish().unwrap();
    }
    let bad = tmp.path().join("gap.toml");
    std::fs::write(&bad, "name = \"x\"\n[cloud]\nfiles = [\"mls/gap-a.laz\", \"mls/gap-b.laz\"]\n").unwrap();
    assert_bad(
        &["profile", bad.to_str().unwrap(), "--out", o],
        &["gap.toml", "block 0, section 2", "7.600 m", "0 points"],
    );
    // degenerate (flat) cloud
    let mut flat = String::new();
    for i in 0..4000 {
        flat.push_str(&format!("{} {} 500\n", 350_000.0 + (i / 40) as f64 * 0.3, 4_800_000.0 + (i % 40) as f64 * 0.1));
    }
    std::fs::write(tmp.path().join("mls/flat.xyz"), flat).unwrap();
    let bad = tmp.path().join("flat.toml");
    std::fs::write(&bad, "name = \"x\"\n[cloud]\nfiles = [\"mls/flat.xyz\"]\n").unwrap();
    assert_bad(&["profile", bad.to_str().unwrap(), "--out", o], &["flat.toml"]);
    // nothing was written by any failed run
    assert!(!out.join("profile.json").exists());
    // a good run still works afterwards
    let (code, _, err) = run(&["profile", toml.to_str().unwrap(), "--out", o]);
    assert_eq!(code, 0, "{err}");
}

#[test]
fn fit_ellipse_reproduces_gander_golub_strebel() {
    let tmp = tempfile::tempdir().unwrap();
    let f = tmp.path().join("ggs.csv");
    std::fs::write(&f, "x,y\n1,7\n2,6\n5,8\n7,7\n9,5\n3,7\n6,2\n8,4\n").unwrap();
    let (code, out, err) = run(&["fit-ellipse", f.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    let j: serde_json::Value = serde_json::from_str(&out).unwrap();
    let g = |k: &str| j[k].as_f64().unwrap();
    assert!((g("x0_m") - 2.6996).abs() < 1e-3 && (g("y0_m") - 3.8160).abs() < 1e-3);
    assert!(
        (g("a_m") - 6.5187).abs() < 1e-3 && (g("b_m") - 3.0319).abs() < 1e-3 && (g("phi_rad") - 0.3596).abs() < 1e-3
    );
    assert_eq!(j["n_points"], 8);
    std::fs::write(&f, "x,y\n1,1\n2,2\n3,3\n4,4\n5,5\n6,6\n").unwrap();
    assert_bad(&["fit-ellipse", f.to_str().unwrap()], &["ggs.csv", "collinear"]);
}

#[test]
fn fit_ellipse_of_a_world_section_polyline_gives_world_centre() {
    // a vertical section in world coordinates (axis heading north-east)
    let tmp = tempfile::tempdir().unwrap();
    let f = tmp.path().join("section.xyz");
    let t = tunnel();
    let mut s = String::new();
    for k in 0..400 {
        let ang = -0.3 + k as f64 * (std::f64::consts::PI + 0.6) / 400.0;
        let (q, _) = t.lining_point(5.0, ang);
        let w = t.to_world(q[0], 5.0, q[1]);
        s.push_str(&format!("{:.5} {:.5} {:.5}\n", w[0], w[1], w[2]));
    }
    std::fs::write(&f, s).unwrap();
    let (code, out, err) = run(&["fit-ellipse", f.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    let j: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert!((j["a_m"].as_f64().unwrap() - 5.113).abs() < 1e-3, "{out}");
    assert!((j["b_m"].as_f64().unwrap() - 5.168).abs() < 1e-3, "{out}");
    let c = t.to_world(0.0, 5.0, 0.0);
    for k in 0..3 {
        assert!((j["center_world"][k].as_f64().unwrap() - c[k]).abs() < 1e-3, "{out}");
    }
    // regression: --sector FROM,TO once swallowed the next argument
    let (code, out, err) = run(&["fit-ellipse", "--sector=-30,210", f.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    let j: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert!((j["a_m"].as_f64().unwrap() - 5.113).abs() < 1e-3, "{out}");
    assert_bad(&["fit-ellipse", "--sector=10", f.to_str().unwrap()], &["--sector needs FROM,TO"]);
}

#[test]
fn sor_removes_isolated_points() {
    let tmp = tempfile::tempdir().unwrap();
    let f = tmp.path().join("in.xyz");
    let mut s = String::new();
    for i in 0..50 {
        for j in 0..50 {
            s.push_str(&format!("{} {} 0\n", i as f64 * 0.01, j as f64 * 0.01));
        }
    }
    s.push_str("10 10 10\n-5 3 2\n");
    std::fs::write(&f, s).unwrap();
    let o = tmp.path().join("out.las");
    let (code, out, err) = run(&["sor", f.to_str().unwrap(), o.to_str().unwrap(), "--k", "6", "--sigma", "1"]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("of 2502 points"), "{out}");
    let c = tunnelrecon_cloud::read_all(&o).unwrap();
    assert!(c.len() < 2502 && c.len() > 2300);
    assert!(c.x.iter().all(|x| *x < 1.0 && *x >= 0.0));
    assert_bad(&["sor", "missing.laz", o.to_str().unwrap()], &["missing.laz"]);
}

#[test]
fn demo_simulates_runs_and_reports_accuracy_against_the_truth() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("demo");
    let (code, stdout, stderr) = run(&["demo", "--out", out.to_str().unwrap()]);
    assert_eq!(code, 0, "{stderr}");
    assert!(stdout.contains("max |a - a_true|") && stdout.contains("sections fitted"), "{stdout}");
    // every stage reports, measurements included
    for needle in [
        "compare      block 0 vs MLS, C2C",
        "M3C2",
        "crack lengths: max relative error",
        "squares from 4 corner pixels",
        "report ",
    ] {
        assert!(stdout.contains(needle), "demo output lacks {needle:?}: {stdout}");
    }
    assert!(out.join("run/report.html").is_file() && out.join("run/measure/lw-cam01-b00/polylines.csv").is_file());
    let html = std::fs::read_to_string(out.join("run/report.html")).unwrap();
    assert!(html.contains("L0-5"), "the report shows the measurements");
    let acc = tunnelrecon_twin_check::profile_accuracy(&out.join("run"), &out.join("sim/truth/truth.json")).unwrap();
    assert_eq!(acc.sections, 12);
    // at the small preset's density (~550 points/m^2) the standard deviations are
    // ~0.2 mm (a) and ~0.75 mm (b): the errors must be consistent with them
    assert!(acc.max_da_sigmas < 3.5 && acc.max_db_sigmas < 3.5 && acc.max_centre_sigmas < 3.5, "{acc:?}");
    assert!(acc.max_abs_da_m < 0.002 && acc.max_abs_db_m < 0.003, "{acc:?}");
    // the survey folder is complete
    for f in [
        "survey.toml",
        "cloud/block-00.laz",
        "cloud/block-01.laz",
        "images/lw-cam01-b00.tif",
        "targets/rw-cam02-b00.csv",
        "truth/truth.json",
    ] {
        assert!(out.join("sim").join(f).is_file(), "{f}");
    }
    let csv = std::fs::read_to_string(out.join("sim/targets/lw-cam01-b00.csv")).unwrap();
    assert!(
        csv.starts_with("id,image_row,image_col,x,y,z,role\n")
            && csv.contains(",control\n")
            && csv.contains(",check\n")
    );
}

#[test]
fn simulate_rejects_an_unwritable_folder() {
    let (code, _, stderr) = run(&["simulate", "--preset", "small", "--out", "/proc/tunnelrecon-cannot-write-here"]);
    assert_eq!(code, 2, "{stderr}");
    assert!(stderr.contains("/proc/tunnelrecon-cannot-write-here"), "{stderr}");
}

/// A simulated survey with its profile stage run (shared by the calibration tests).
fn simulated_run(dir: &Path) -> (PathBuf, PathBuf) {
    let sim = dir.join("sim");
    let (code, _, err) = run(&["-q", "simulate", "--preset", "small", "--out", sim.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    let out = dir.join("run");
    let (code, _, err) =
        run(&["-q", "profile", sim.join("survey.toml").to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    (sim, out)
}

#[test]
fn calibrate_writes_sensors_with_the_spec_keys_and_bad_targets_are_named() {
    let tmp = tempfile::tempdir().unwrap();
    let (sim, out) = simulated_run(tmp.path());
    let toml = sim.join("survey.toml");
    let (code, stdout, err) = run(&["calibrate", toml.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    assert!(stdout.contains("lw-cam01-b00") && stdout.contains("exactly determined"), "{stdout}");
    let j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("sensors/lw-cam01-b00.json")).unwrap()).unwrap();
    for k in [
        "x_s_m",
        "y_s_m",
        "theta_deg",
        "beta0_deg",
        "beta1_deg",
        "chainage_start_m",
        "line_step_m",
        "rmse_m",
        "check_rmse_m",
        "residuals",
        "std",
        "warnings",
        "sensor_world_first_line",
    ] {
        assert!(!j[k].is_null(), "sensors json lacks {k}");
    }
    for k in ["x_s_m", "y_s_m", "theta_deg"] {
        assert!(j["std"][k].as_f64().unwrap() > 0.0);
    }
    assert_eq!(j["residuals"].as_array().unwrap().len(), 8);
    // the left-wall sensor has x < 0 (relative to the representative centre), as the paper's Table 2
    assert!(j["x_s_m"].as_f64().unwrap() < 0.0);
    let csv = std::fs::read_to_string(out.join("calibration.csv")).unwrap();
    assert!(
        csv.starts_with("image,camera,block,n_targets,x_s_m,y_s_m,beta0_deg,rmse_m,check_rmse_m,evaluations,time_ms\n")
    );
    assert_eq!(csv.lines().count(), 5);
    assert!(out.join("figures/calibration-rw-cam02-b00.svg").is_file());
    // accuracy against the truth: the truth's check pixels
    let acc = tunnelrecon_twin_check::calibration_accuracy(&out, &sim.join("truth/truth.json")).unwrap();
    assert_eq!(acc.len(), 4);
    for a in &acc {
        assert!(a.map_median_m < 0.008 && a.map_p95_m < 0.012, "{a:?}");
        assert!(a.sensor_error_m < 3.0 * a.sensor_std_m, "{a:?}");
    }

    // bad inputs, each: exit 2, named, and no sensor file written for the image
    let targets = std::fs::read_to_string(sim.join("targets/lw-cam01-b00.csv")).unwrap();
    let lines: Vec<&str> = targets.lines().collect();
    let case = |name: &str, csv: String, needles: &[&str]| {
        let f = sim.join(format!("targets/{name}.csv"));
        std::fs::write(&f, csv).unwrap();
        let t =
            std::fs::read_to_string(&toml).unwrap().replace("targets/lw-cam01-b00.csv", &format!("targets/{name}.csv"));
        let tt = sim.join(format!("{name}.toml"));
        std::fs::write(&tt, t).unwrap();
        let o = tmp.path().join(format!("run-{name}"));
        std::fs::create_dir_all(&o).unwrap();
        std::fs::copy(out.join("profile.json"), o.join("profile.json")).unwrap();
        assert_bad(
            &["calibrate", tt.to_str().unwrap(), "--out", o.to_str().unwrap(), "--image", "lw-cam01-b00"],
            needles,
        );
        assert!(!o.join("sensors/lw-cam01-b00.json").exists(), "{name}: a sensor file was written");
    };
    // fewer controls than unknowns
    let two: Vec<&str> = lines.iter().enumerate().filter(|(i, _)| *i != 1).map(|(_, l)| *l).collect();
    case("two-controls", two.join("\n"), &["lw-cam01-b00", "2 control targets, at least 3"]);
    // a target outside the image
    let mut outside = lines.clone();
    let bad_row = outside[2].replacen(',', ",9999,", 1);
    let bad_row = {
        let mut f: Vec<&str> = bad_row.split(',').collect();
        f.remove(2);
        f.join(",")
    };
    outside[2] = &bad_row;
    case("outside", outside.join("\n"), &["outside.csv", "line 3", "outside the image"]);
    // a duplicate id
    let mut dup = lines.clone();
    dup.push(lines[1]);
    case("dup", dup.join("\n"), &["dup.csv", "twice"]);
    // a target far from the profile (its world point moved 0.5 m)
    let f: Vec<&str> = lines[1].split(',').collect();
    let moved =
        format!("{},{},{},{:.4},{},{},{}", f[0], f[1], f[2], f[3].parse::<f64>().unwrap() + 0.5, f[4], f[5], f[6]);
    let mut far = lines.clone();
    far[1] = &moved;
    case("far", far.join("\n"), &[f[0], "threshold"]);
    // a camera section missing from survey.toml
    let t = std::fs::read_to_string(&toml).unwrap().replace("[cameras.cam02]", "[cameras.cam03]");
    let nocam = sim.join("nocam.toml");
    std::fs::write(&nocam, t).unwrap();
    assert_bad(
        &["calibrate", nocam.to_str().unwrap(), "--out", out.to_str().unwrap()],
        &["nocam.toml", "cam02", "[cameras.cam02]"],
    );
    // an image whose height is not the camera's pixel count
    let t = std::fs::read_to_string(&toml).unwrap().replacen("pixels = 2048", "pixels = 4096", 1);
    let tall = sim.join("tall.toml");
    std::fs::write(&tall, t).unwrap();
    assert_bad(
        &["calibrate", tall.to_str().unwrap(), "--out", out.to_str().unwrap(), "--image", "lw-cam01-b00"],
        &["lw-cam01-b00.tif", "2048 pixels high", "4096"],
    );
    // the wrong pixel direction: the targets cannot be fitted inside the profile
    let t =
        std::fs::read_to_string(&toml).unwrap().replacen("pixel_direction = \"ccw\"", "pixel_direction = \"cw\"", 1);
    let flip = sim.join("flip.toml");
    std::fs::write(&flip, t).unwrap();
    let o = tmp.path().join("run-flip");
    std::fs::create_dir_all(&o).unwrap();
    std::fs::copy(out.join("profile.json"), o.join("profile.json")).unwrap();
    assert_bad(
        &["calibrate", flip.to_str().unwrap(), "--out", o.to_str().unwrap(), "--image", "lw-cam01-b00"],
        &["lw-cam01-b00"],
    );
    // a run folder without the profile stage
    let empty = tmp.path().join("empty-run");
    assert_bad(
        &["calibrate", toml.to_str().unwrap(), "--out", empty.to_str().unwrap()],
        &["profile.json", "tunnelrecon profile"],
    );
    // an unknown image id
    assert_bad(
        &["calibrate", toml.to_str().unwrap(), "--out", out.to_str().unwrap(), "--image", "nope"],
        &["nope", "lw-cam01-b00"],
    );
}

#[test]
fn reconstruct_and_ortho_are_metric_stitched_and_readable() {
    let tmp = tempfile::tempdir().unwrap();
    let (sim, out) = simulated_run(tmp.path());
    let toml = sim.join("survey.toml");
    let t = toml.to_str().unwrap();
    let o = out.to_str().unwrap();
    // before calibration: the stage names what is missing
    assert_bad(&["reconstruct", t, "--out", o], &["sensors", "tunnelrecon calibrate"]);
    let (code, _, err) = run(&["-q", "calibrate", t, "--out", o]);
    assert_eq!(code, 0, "{err}");
    let (code, stdout, err) = run(&["reconstruct", t, "--out", o]);
    assert_eq!(code, 0, "{err}");
    assert!(stdout.contains("block 0:") && stdout.contains("3 seams"), "{stdout}");
    // every pixel of an image, with its extra bytes
    let c = tunnelrecon_cloud::read_all(&out.join("clouds/lw-cam01-b00.laz")).unwrap();
    assert_eq!(c.len(), 2048 * 3000);
    let r = las::Reader::from_path(out.join("clouds/lw-cam01-b00.laz")).unwrap();
    assert_eq!(r.header().point_format().extra_bytes, 6);
    // the block cloud: every arc position from one image only
    let seams: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("clouds/block-00-seams.json")).unwrap()).unwrap();
    let iv = seams["intervals"].as_array().unwrap();
    assert_eq!(iv.len(), 4);
    for w in iv.windows(2) {
        assert!(
            (w[0]["arc_to_m"].as_f64().unwrap() - w[1]["arc_from_m"].as_f64().unwrap()).abs() < 1e-9,
            "intervals must abut without overlap"
        );
    }
    let block = las::Reader::from_path(out.join("clouds/block-00.laz")).unwrap();
    let n_block = block.header().number_of_points();
    assert_eq!(n_block, seams["points"].as_u64().unwrap());
    assert!(n_block < 4 * 2048 * 3000 && n_block > 2 * 2048 * 3000, "{n_block}");
    // the ortho
    let (code, _, err) = run(&["-q", "ortho", t, "--out", o]);
    assert_eq!(code, 0, "{err}");
    let side: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("ortho/block-00.json")).unwrap()).unwrap();
    for k in ["resolution_m", "chainage_origin_m", "arc_origin_m"] {
        assert!(side[k].is_f64(), "{k}");
    }
    assert!(out.join("ortho/block-00-preview.png").is_file());
    let img = tunnelrecon_raster::read_tiff(&out.join("ortho/block-00.tif")).unwrap();
    assert_eq!(
        (img.width, img.height),
        (side["width_px"].as_u64().unwrap() as u32, side["height_px"].as_u64().unwrap() as u32)
    );
    // the 20 cm square, measured in the ortho along both axes
    let (side_c, side_s) = tunnelrecon_twin_check::ortho_square(&out, &sim.join("truth/truth.json"), 0).unwrap();
    eprintln!(
        "square in the ortho: {:.2} mm along the chainage, {:.2} mm along the lining",
        side_c * 1e3,
        side_s * 1e3
    );
    assert!((side_c - 0.2).abs() < 0.002, "square along the chainage {:.2} mm", side_c * 1e3);
    assert!((side_s - 0.2).abs() < 0.002, "square along the lining {:.2} mm", side_s * 1e3);
    // measure on an image: the simulated cracks' true pixels
    let truth: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(sim.join("truth/truth.json")).unwrap()).unwrap();
    let meas = tmp.path().join("meas");
    let px = sim.join("truth/pixels/lw-cam01-b00.csv");
    let (code, stdout, err) = run(&[
        "measure",
        "--run",
        o,
        "--image",
        "lw-cam01-b00",
        "--pixels",
        px.to_str().unwrap(),
        "--out",
        meas.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(stdout.contains("L0-5"), "{stdout}");
    let pl = std::fs::read_to_string(meas.join("polylines.csv")).unwrap();
    assert!(pl.starts_with("polyline,n_vertices,length_m,width_mean_mm,width_std_mm"), "{pl}");
    let mut n_cracks = 0;
    for l in pl.lines().skip(1) {
        let f: Vec<&str> = l.split(',').collect();
        let t = truth["cracks"].as_array().unwrap().iter().find(|c| c["id"] == f[0]).unwrap();
        let (len, w, fp): (f64, f64, f64) = (f[2].parse().unwrap(), f[3].parse().unwrap(), f[5].parse().unwrap());
        let (tl, tw) = (t["length_3d_m"].as_f64().unwrap(), t["width_mm"].as_f64().unwrap());
        eprintln!("small preset {}: width {w} mm (true {tw}, footprint {fp} mm), length {len} m (true {tl:.4})", f[0]);
        assert!((len - tl).abs() < 0.01 * tl, "{l}");
        // 2 mm footprints here: widths of 1.5 footprints and more are resolved
        if tw >= 1.5 * fp {
            assert!((w - tw).abs() <= 0.3, "{l}");
        }
        n_cracks += 1;
    }
    assert_eq!(n_cracks, 6);
    let pts = std::fs::read_to_string(meas.join("points.csv")).unwrap();
    assert!(pts.starts_with("id,image_row,image_col,polyline,x,y,z\n") && pts.lines().count() == 1 + 6 * 21);
    let gj: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(meas.join("polylines.geojson")).unwrap()).unwrap();
    assert_eq!(gj["features"][0]["geometry"]["type"], "LineString");
    assert_eq!(gj["features"][0]["geometry"]["coordinates"][0].as_array().unwrap().len(), 3);
    let ply = std::fs::read_to_string(meas.join("polylines.ply")).unwrap();
    assert!(ply.contains("element vertex 126") && ply.contains("element edge 120"));
    // measure on the ortho: the square's true corners, through the ortho's geometry
    let g: tunnelrecon_recon::ortho::OrthoGeometry = serde_json::from_value(side.clone()).unwrap();
    let mut csv = String::from("id,image_row,image_col,polyline\n");
    for (j, c) in truth["squares"][0]["corners_world"].as_array().unwrap().iter().enumerate() {
        let w: Vec<f64> = c.as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
        let (r, col) = g.world_to_pixel([w[0], w[1], w[2]]);
        csv.push_str(&format!("c{j},{r},{col},sq\n"));
    }
    let sq = tmp.path().join("square.csv");
    std::fs::write(&sq, csv).unwrap();
    let meas_o = tmp.path().join("meas-ortho");
    let (code, stdout, err) = run(&[
        "measure",
        "--run",
        o,
        "--ortho",
        "0",
        "--pixels",
        sq.to_str().unwrap(),
        "--square",
        "sq",
        "--out",
        meas_o.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    let sqs = std::fs::read_to_string(meas_o.join("squares.csv")).unwrap();
    let f: Vec<f64> = sqs.lines().nth(1).unwrap().split(',').skip(1).map(|v| v.parse().unwrap()).collect();
    eprintln!("square on the ortho: {stdout}");
    for v in &f[..4] {
        assert!((v - 200.0).abs() < 2.0, "{sqs}");
    }
    for v in &f[4..] {
        assert!((v - 282.843).abs() < 2.0, "{sqs}");
    }
    // bad inputs, each named
    let bad = |name: &str, text: &str| {
        let p = tmp.path().join(name);
        std::fs::write(&p, text).unwrap();
        p
    };
    let m_out = tmp.path().join("meas-bad");
    let mo = m_out.to_str().unwrap();
    let p1 = bad("cols.csv", "id,image_row,image_col,colour\na,1,2,red\n");
    assert_bad(
        &["measure", "--run", o, "--image", "lw-cam01-b00", "--pixels", p1.to_str().unwrap(), "--out", mo],
        &["cols.csv", "line 1", "unknown column `colour`", "id,image_row,image_col"],
    );
    let p2 = bad("outside.csv", "id,image_row,image_col\na,10,20\nb,5000,20\n");
    assert_bad(
        &["measure", "--run", o, "--image", "lw-cam01-b00", "--pixels", p2.to_str().unwrap(), "--out", mo],
        &["outside.csv", "line 3", "outside the image", "2048 rows x 3000 columns"],
    );
    assert_bad(
        &["measure", "--run", o, "--image", "nope-b00", "--pixels", p2.to_str().unwrap(), "--out", mo],
        &["nope-b00", "not in the run", "lw-cam01-b00"],
    );
    let empty_run = tmp.path().join("empty-run");
    std::fs::create_dir_all(&empty_run).unwrap();
    assert_bad(
        &[
            "measure",
            "--run",
            empty_run.to_str().unwrap(),
            "--image",
            "lw-cam01-b00",
            "--pixels",
            p2.to_str().unwrap(),
            "--out",
            mo,
        ],
        &["calibrate stage has not run"],
    );
    assert_bad(
        &[
            "measure",
            "--run",
            empty_run.to_str().unwrap(),
            "--ortho",
            "0",
            "--pixels",
            p2.to_str().unwrap(),
            "--out",
            mo,
        ],
        &["ortho stage has not run"],
    );
    let p3 = bad("tri.csv", "id,image_row,image_col,polyline\na,10,20,t\nb,20,20,t\nc,20,30,t\n");
    assert_bad(
        &[
            "measure",
            "--run",
            o,
            "--image",
            "lw-cam01-b00",
            "--pixels",
            p3.to_str().unwrap(),
            "--square",
            "t",
            "--out",
            mo,
        ],
        &["tri.csv", "3 corners", "expected 4"],
    );
    assert!(!m_out.exists(), "nothing written on bad input");
    // texture continuity across every seam: both images, resampled on the same
    // ortho row just below the seam, agree (correlation along the chainage)
    for seam in side["seams"].as_array().unwrap() {
        let row = seam["row"].as_f64().unwrap();
        let a: Vec<f64> = (0..img.width).step_by(3).map(|c| img.get((row - 12.0) as u32, c) as f64).collect();
        let b: Vec<f64> = (0..img.width).step_by(3).map(|c| img.get((row + 12.0) as u32, c) as f64).collect();
        let corr = spearman(&a, &b);
        eprintln!("seam at row {row:.0}: texture rank correlation across it {corr:.3}");
        // 24 mm apart on the lining, the texture (octaves down to 6 mm) still
        // correlates; rank correlation, so that a target's black disk in one
        // row and its white ring in the other do not dominate
        assert!(corr > 0.5, "seam at row {row}: correlation {corr}");
    }
}

fn spearman(a: &[f64], b: &[f64]) -> f64 {
    let rank = |v: &[f64]| {
        let mut idx: Vec<usize> = (0..v.len()).collect();
        idx.sort_by(|&x, &y| v[x].total_cmp(&v[y]));
        let mut r = vec![0.0; v.len()];
        for (k, &i) in idx.iter().enumerate() {
            r[i] = k as f64;
        }
        r
    };
    pearson(&rank(a), &rank(b))
}

fn pearson(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len() as f64;
    let (ma, mb) = (a.iter().sum::<f64>() / n, b.iter().sum::<f64>() / n);
    let cov: f64 = a.iter().zip(b).map(|(x, y)| (x - ma) * (y - mb)).sum();
    let va: f64 = a.iter().map(|x| (x - ma).powi(2)).sum();
    let vb: f64 = b.iter().map(|y| (y - mb).powi(2)).sum();
    cov / (va * vb).sqrt()
}

#[test]
fn reconstruct_bad_inputs_are_named() {
    let tmp = tempfile::tempdir().unwrap();
    let (sim, out) = simulated_run(tmp.path());
    let toml = sim.join("survey.toml");
    let (t, o) = (toml.to_str().unwrap(), out.to_str().unwrap());
    let (code, _, err) = run(&["-q", "calibrate", t, "--out", o]);
    assert_eq!(code, 0, "{err}");
    let img = "lw-cam01-b00";
    // a truncated TIFF
    let tif = sim.join(format!("images/{img}.tif"));
    let bytes = std::fs::read(&tif).unwrap();
    std::fs::write(&tif, &bytes[..bytes.len() / 2]).unwrap();
    assert_bad(&["reconstruct", t, "--out", o, "--image", img], &[&format!("{img}.tif")]);
    assert!(!out.join(format!("clouds/{img}.laz")).exists(), "no cloud for an unreadable image");
    // a colour TIFF
    {
        let f = std::fs::File::create(&tif).unwrap();
        let mut enc = tiff::encoder::TiffEncoder::new(f).unwrap();
        enc.write_image::<tiff::encoder::colortype::RGB8>(3000, 2048, &vec![100u8; 3000 * 2048 * 3]).unwrap();
    }
    assert_bad(&["reconstruct", t, "--out", o, "--image", img], &[&format!("{img}.tif"), "grayscale"]);
    std::fs::write(&tif, &bytes).unwrap();
    // a sensor that cannot see the lining: moved outside the profile
    let sp = out.join(format!("sensors/{img}.json"));
    let mut j: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&sp).unwrap()).unwrap();
    j["x_s_m"] = serde_json::json!(-9.0);
    std::fs::write(&sp, serde_json::to_string(&j).unwrap()).unwrap();
    assert_bad(&["reconstruct", t, "--out", o, "--image", img], &[img, "misses the profile"]);
    // a missing sensor file
    std::fs::remove_file(&sp).unwrap();
    assert_bad(&["reconstruct", t, "--out", o, "--image", img], &[&format!("sensors/{img}.json"), "calibrate"]);
    assert_bad(&["ortho", t, "--out", o], &[&format!("sensors/{img}.json")]);
}

/// The paper's rig (6144 px x 7 um, 1 mm steps, Table 2 poses, 8 images),
/// shortened to 2.5 m of images so that it runs in a test: every check pixel
/// of the truth mapped to world against its true point.
#[test]
fn paper_rig_check_pixels_within_3_mm_median_10_mm_p95() {
    use tunnelrecon_sim::{Lining, Preset, Scenario};
    let tmp = tempfile::tempdir().unwrap();
    let sim = tmp.path().join("sim");
    let s = Scenario::preset(Preset::Paper, Lining::Ellipse, 2).with_lines(2500);
    tunnelrecon_sim::simulate(&s, &sim, &|_| {}).unwrap();
    let out = tmp.path().join("run");
    let survey = tunnelrecon_survey::Survey::load(&sim.join("survey.toml")).unwrap();
    tunnelrecon_survey::profile_stage::run(&survey, &out, None, &|_| {}).unwrap();
    tunnelrecon_survey::calibrate_stage::run(&survey, &out, None, false, &|_| {}).unwrap();
    let truth: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(sim.join("truth/truth.json")).unwrap()).unwrap();
    let mut errs = Vec::new();
    for c in truth["check_pixels"].as_array().unwrap() {
        let img = c["image"].as_str().unwrap();
        let sensor = tunnelrecon_survey::mapping::load_sensor(&out, img).unwrap();
        let p = sensor.pixel_to_world(c["image_row"].as_f64().unwrap(), c["image_col"].as_f64().unwrap()).unwrap();
        let w: Vec<f64> = c["world"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
        errs.push(((0..3).map(|k| (p[k] - w[k]).powi(2)).sum::<f64>()).sqrt());
    }
    errs.sort_by(f64::total_cmp);
    let (median, p95) = (errs[errs.len() / 2], errs[errs.len() * 95 / 100]);
    eprintln!(
        "paper rig, {} check pixels: median {:.2} mm, p95 {:.2} mm, max {:.2} mm",
        errs.len(),
        median * 1e3,
        p95 * 1e3,
        errs[errs.len() - 1] * 1e3
    );
    assert!(errs.len() > 500);
    assert!(median <= 0.003, "median {:.2} mm", median * 1e3);
    assert!(p95 <= 0.010, "p95 {:.2} mm", p95 * 1e3);

    // measurements on the same rig (issue 7): cracks of known widths in
    // both orientations, their lengths, the gauge, the square
    let images: Vec<String> = survey.images.iter().map(|i| i.id.clone()).collect();
    let acc = measure_at_true_pixels(&sim, &out, &images);
    for c in &acc.cracks {
        eprintln!(
            "{} crack {}: true {} mm, measured {:.2} mm (footprint {:.2} mm); length {:.4} m vs {:.4} m",
            c.image, c.id, c.true_width_mm, c.width_mm, c.footprint_mm, c.length_m, c.true_length_m
        );
        assert!((c.length_m - c.true_length_m).abs() <= 0.01 * c.true_length_m, "{c:?}");
        // the paper rig's footprint across a crack is 0.6-1.1 mm
        if c.true_width_mm >= 1.0 {
            assert!((c.width_mm - c.true_width_mm).abs() <= 0.3, "{c:?}");
        }
    }
    assert!(acc.cracks.iter().filter(|c| c.true_width_mm >= 1.0).count() >= 30, "{}", acc.cracks.len());
    for q in &acc.squares {
        let (id, sides, diags) = (&q.image, &q.sides_m, &q.diagonals_m);
        eprintln!("{id} square: sides {:?} mm, diagonals {:?} mm", sides.map(|v| v * 1e3), diags.map(|v| v * 1e3));
        assert!(sides.iter().all(|v| (v - 0.2).abs() < 0.002), "{sides:?}");
        assert!(diags.iter().all(|v| (v - 0.2 * 2f64.sqrt()).abs() < 0.002), "{diags:?}");
    }
    assert!(!acc.squares.is_empty());
    for g in &acc.gauge {
        eprintln!(
            "{} gauge bar {} mm: measured {:.2} mm (footprint {:.2} mm)",
            g.image, g.true_width_mm, g.width_mm, g.footprint_mm
        );
    }
    let reliable = acc.smallest_reliable_bar_mm(0.3);
    eprintln!("smallest reliably measured gauge bar: {reliable:?} mm");
    assert!(reliable.is_some_and(|w| w <= 1.6), "the paper measures the 1.6 mm bar to 0.1-0.3 mm");
}

#[test]
fn compare_c2c_and_m3c2_with_bad_inputs() {
    let tmp = tempfile::tempdir().unwrap();
    // a reference surface and the same surface 5 mm higher
    let write = |name: &str, dz: f64| {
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
        let p = tmp.path().join(name);
        std::fs::write(&p, s).unwrap();
        p
    };
    let (r, c) = (write("ref.xyz", 0.0), write("cmp.xyz", 0.005));
    let (rs, cs) = (r.to_str().unwrap(), c.to_str().unwrap());
    let out = tmp.path().join("c2c.las");
    let rep = tmp.path().join("c2c.json");
    let (code, stdout, err) =
        run(&["compare", rs, cs, "--method", "c2c", "--out", out.to_str().unwrap(), "--report", rep.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    assert!(stdout.contains("14400 values"), "{stdout}");
    let j: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&rep).unwrap()).unwrap();
    let mean = j["summary"]["mean_m"].as_f64().unwrap();
    assert!((mean - 0.005).abs() < 0.0015, "{mean}");
    assert!(tmp.path().join("c2c.svg").is_file());
    let l = las::Reader::from_path(&out).unwrap();
    assert_eq!(l.header().number_of_points(), 14400);
    // M3C2 toward a point above: +5 mm
    let m = tmp.path().join("m3c2.las");
    let rep = tmp.path().join("m3c2.json");
    let (code, _, err) = run(&[
        "compare",
        rs,
        cs,
        "--method",
        "m3c2",
        "--orient-toward",
        "350000.6,4800000.6,520",
        "--core-spacing",
        "0.1",
        "--normal-radius",
        "0.05",
        "--cylinder-radius",
        "0.03",
        "--max-depth",
        "0.05",
        "--out",
        m.to_str().unwrap(),
        "--report",
        rep.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    let j: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&rep).unwrap()).unwrap();
    let med = j["summary"]["median_m"].as_f64().unwrap();
    assert!((med - 0.005).abs() < 0.0003, "M3C2 median {med}");
    // bad inputs
    assert_bad(&["compare", "missing.laz", cs, "--method", "c2c", "--out", out.to_str().unwrap()], &["missing.laz"]);
    let empty = tmp.path().join("empty.xyz");
    std::fs::write(&empty, "").unwrap();
    assert_bad(
        &["compare", empty.to_str().unwrap(), cs, "--method", "c2c", "--out", out.to_str().unwrap()],
        &["empty.xyz", "no points"],
    );
    assert_bad(
        &["compare", rs, cs, "--method", "m3c2", "--cylinder-radius", "0", "--out", m.to_str().unwrap()],
        &["cylinder radius", "positive"],
    );
    // core points far from both clouds: no data, an error rather than zeros
    let far = tmp.path().join("far.xyz");
    std::fs::write(&far, "351000 4801000 600\n351001 4801000 600\n").unwrap();
    assert_bad(
        &[
            "compare",
            rs,
            cs,
            "--method",
            "m3c2",
            "--core-points",
            far.to_str().unwrap(),
            "--orient-toward",
            "350000,4800000,520",
            "--out",
            m.to_str().unwrap(),
        ],
        &["no core point"],
    );
}

#[test]
fn run_does_every_stage_then_nothing_and_redoes_what_is_missing() {
    let tmp = tempfile::tempdir().unwrap();
    let sim = tmp.path().join("sim");
    let (code, _, err) = run(&["-q", "simulate", "--preset", "small", "--out", sim.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    let t = sim.join("survey.toml");
    let out = tmp.path().join("run");
    let (code, stdout, err) = run(&["run", t.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    assert!(!stdout.contains("skipped"), "{stdout}");
    for f in [
        "profile.json",
        "calibration.csv",
        "clouds/block-00.laz",
        "ortho/block-00.tif",
        "compare/block-00.json",
        "report.html",
    ] {
        assert!(out.join(f).is_file(), "{f}");
    }
    let j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("compare/block-00.json")).unwrap()).unwrap();
    // the reconstruction sits on the MLS lining: M3C2 median within 2 mm
    assert!(j["m3c2"]["summary"]["median_m"].as_f64().unwrap().abs() < 0.002, "{}", j["m3c2"]["summary"]);
    // nothing changed: nothing done
    let (code, stdout, _) = run(&["run", t.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert_eq!(code, 0);
    assert_eq!(stdout.matches("up to date, skipped").count(), 6, "{stdout}");
    // a missing output: only its stage again (and the report, which shows it)
    std::fs::remove_file(out.join("ortho/block-00.json")).unwrap();
    let (code, stdout, _) = run(&["run", t.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert_eq!(code, 0);
    assert_eq!(stdout.matches("up to date, skipped").count(), 4, "{stdout}");
    assert!(stdout.contains("ortho ") && stdout.contains("report "), "{stdout}");
    assert!(out.join("ortho/block-00.json").is_file());
}

/// Every output of a finished run, opened by its reader.
fn assert_run_outputs_valid(out: &Path, images: &[&str]) {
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

#[test]
fn run_killed_at_random_moments_then_rerun_gives_complete_valid_outputs() {
    let tmp = tempfile::tempdir().unwrap();
    let sim = tmp.path().join("sim");
    let (code, _, err) = run(&["-q", "simulate", "--preset", "small", "--out", sim.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    let t = sim.join("survey.toml");
    let out = tmp.path().join("run");
    // SIGKILL at seeded random moments within the ~25 s a run takes
    let mut rng = tunnelrecon_geometry::rng::Rng::new(2026);
    let mut kills = 0;
    for _ in 0..4 {
        let after = std::time::Duration::from_secs_f64(rng.uniform(1.0, 12.0));
        let mut child = bin().args(["-q", "run", t.to_str().unwrap(), "--out", out.to_str().unwrap()]).spawn().unwrap();
        std::thread::sleep(after);
        if child.try_wait().unwrap().is_none() {
            child.kill().unwrap(); // SIGKILL on Unix
            kills += 1;
        }
        let _ = child.wait();
        eprintln!("run killed after {:.1} s", after.as_secs_f64());
    }
    assert!(kills >= 2, "the run finished before being killed");
    let (code, stdout, err) = run(&["run", t.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    eprintln!("rerun:\n{stdout}");
    assert_run_outputs_valid(&out, &["lw-cam01-b00", "lc-cam01-b00", "rc-cam02-b00", "rw-cam02-b00"]);
    // and once complete, nothing more to do
    let (code, stdout, _) = run(&["run", t.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert_eq!(code, 0);
    assert_eq!(stdout.matches("up to date, skipped").count(), 6, "{stdout}");
}

/// Every file under `dir`, relative, sorted.
fn tree(dir: &Path) -> Vec<PathBuf> {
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

#[test]
fn two_runs_parallel_and_single_threaded_give_the_same_bytes() {
    let tmp = tempfile::tempdir().unwrap();
    let sim = tmp.path().join("sim");
    let (code, _, err) = run(&["-q", "simulate", "--preset", "small", "--out", sim.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    let t = sim.join("survey.toml");
    let (a, b) = (tmp.path().join("a"), tmp.path().join("b"));
    let o = bin().args(["-q", "run", t.to_str().unwrap(), "--out", a.to_str().unwrap()]).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = bin()
        .env("RAYON_NUM_THREADS", "1")
        .args(["-q", "run", t.to_str().unwrap(), "--out", b.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let (ta, tb) = (tree(&a), tree(&b));
    assert_eq!(ta, tb, "the same files");
    assert!(ta.len() > 30, "{ta:?}");
    // the only differences allowed: the report's `generated` line and the
    // calibration's time_ms (a timing SPEC.md asks for)
    let scrub = |p: &Path, bytes: Vec<u8>| -> Vec<u8> {
        let name = p.to_string_lossy();
        if name.ends_with("report.html") {
            let s = String::from_utf8(bytes).unwrap();
            return s
                .lines()
                .filter(|l| !l.contains("class=\"stamp\">generated"))
                .collect::<Vec<_>>()
                .join("\n")
                .into_bytes();
        }
        if name.ends_with("calibration.csv") {
            let s = String::from_utf8(bytes).unwrap();
            return s
                .lines()
                .map(|l| l.rsplit_once(',').map_or(l, |x| x.0))
                .collect::<Vec<_>>()
                .join("\n")
                .into_bytes();
        }
        if name.starts_with("sensors/") {
            let mut j: serde_json::Value = serde_json::from_slice(&bytes).unwrap();
            j["time_ms"] = serde_json::Value::Null;
            return serde_json::to_vec(&j).unwrap();
        }
        bytes
    };
    let mut compared = 0u64;
    for f in &ta {
        let (x, y) = (std::fs::read(a.join(f)).unwrap(), std::fs::read(b.join(f)).unwrap());
        let (xs, ys) = (scrub(f, x), scrub(f, y));
        assert!(xs == ys, "{} differs between a parallel and a single-threaded run", f.display());
        compared += xs.len() as u64;
    }
    eprintln!("{} files, {:.1} MB, byte-identical", ta.len(), compared as f64 / 1e6);
    assert!(compared > 100_000_000, "the clouds and the ortho are compared");
}

/// `measure` on every image of a simulated run at its features' true
/// pixels (as `demo` does), against the truth.
fn measure_at_true_pixels(
    sim: &std::path::Path,
    run_dir: &std::path::Path,
    images: &[String],
) -> tunnelrecon_twin_check::MeasureAccuracy {
    use tunnelrecon_survey::measure_stage::{run, Request, Target};
    let mut measured = Vec::new();
    for t in tunnelrecon_twin_check::truth_pixels(sim, images).unwrap() {
        let out = run_dir.join("measure").join(&t.image);
        let req = Request {
            run_dir: run_dir.to_path_buf(),
            target: Target::Image(t.image.clone()),
            pixels: t.pixels,
            out: out.clone(),
            squares: t.squares,
            contrast: None,
        };
        run(&req).unwrap();
        let rec = tunnelrecon_survey::records::read_json(&out.join("polylines.geojson"), "polylines.geojson").unwrap();
        measured.push((t.image, rec));
    }
    let truth = tunnelrecon_twin_check::load_truth(&sim.join("truth/truth.json")).unwrap();
    tunnelrecon_twin_check::measure_accuracy(&truth, &measured)
}
