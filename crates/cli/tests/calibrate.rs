//! `calibrate` end to end: the sensor records with the spec keys, and bad target files named.

// test helpers outside #[test] functions: a panic is a failed test
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use common::{assert_bad, run, simulated_run};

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
    // the image's block had no usable section: the profile stage reported it, calibrate names it
    let o = tmp.path().join("run-failed-block");
    std::fs::create_dir_all(&o).unwrap();
    let mut j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("profile.json")).unwrap()).unwrap();
    j["blocks"] = serde_json::json!([]);
    j["sections"] = serde_json::json!([]);
    let reason = "block 0, section 0 (chainage 0.000 m): the slice holds 3 points, at least 30 are needed";
    j["failed_blocks"] =
        serde_json::json!([{"block": 0, "chainage_start_m": 0.0, "chainage_end_m": 20.0, "reason": reason}]);
    std::fs::write(o.join("profile.json"), j.to_string()).unwrap();
    assert_bad(
        &["calibrate", toml.to_str().unwrap(), "--out", o.to_str().unwrap(), "--image", "lw-cam01-b00"],
        &["images.lw-cam01-b00.block", "block 0 has no usable section in profile.json", reason],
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
