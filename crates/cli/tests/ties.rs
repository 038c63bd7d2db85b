//! Targetless calibration from the command line (issue 16, docs/ties.md):
//! `simulate --preset curve-small --vehicle --laser-texture` (the laser
//! sees the lining's texture), survey.toml without a single target and
//! `[calibration] mode = "ties"` from an a-priori mounting (the truth off
//! by 30 mm and 0.3 deg per angle); `profile` and `calibrate`. Oracles: the
//! twin's check pixels along the whole run mapped from the run's own
//! outputs (sensors/<image>.json, the trajectory, profile.json) within 8 mm
//! median / 20 mm p95 of their truth; ties.csv and the sensor record's tie
//! calibration. The uniform twin (`--laser-texture uniform`): mode `ties`
//! is refused naming the image (exit 2, nothing written), `targets+ties`
//! falls back to the targets with the named warning. Bad `[calibration]`
//! keys are named with their line.

// test helpers outside #[test] functions: a panic is a failed test
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use common::{assert_bad, run};
use std::path::{Path, PathBuf};
use tunnelrecon_sim::Truth;
use tunnelrecon_survey::records::RunDir;

/// `simulate --preset curve-small --vehicle --laser-texture [uniform]` into `dir`, then `profile`.
fn twin(dir: &Path, uniform: bool) -> Truth {
    let _ = std::fs::remove_dir_all(dir);
    let mut args = vec!["-q", "simulate", "--preset", "curve-small", "--vehicle", "--laser-texture"];
    if uniform {
        args.push("uniform");
    }
    args.extend(["--out", dir.to_str().unwrap()]);
    let (code, _, err) = run(&args);
    assert_eq!(code, 0, "{err}");
    let (code, _, err) =
        run(&["-q", "profile", dir.join("survey.toml").to_str().unwrap(), "--out", dir.join("run").to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    serde_json::from_str(&std::fs::read_to_string(dir.join("truth/truth.json")).unwrap()).unwrap()
}

/// The rig drawing's mounting of every image: the truth's lever arm off by
/// 30 mm (a fixed direction per image) and each angle by 0.3 deg.
fn a_priori(truth: &Truth, id: &str) -> String {
    let m = &truth.vehicle.as_ref().unwrap().images[id].mount;
    let (d, s): ([f64; 3], [f64; 3]) =
        if id.starts_with("lw") { ([2.0, -1.5, 1.7], [1.0, -1.0, 1.0]) } else { ([-1.7, 2.0, 1.5], [-1.0, 1.0, 1.0]) };
    let n = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
    let l: Vec<String> = (0..3).map(|q| format!("{:.4}", m.lever_arm_m[q] + 0.03 * d[q] / n)).collect();
    let b: Vec<String> = (0..3).map(|q| format!("{:.4}", m.boresight_deg[q] + 0.3 * s[q])).collect();
    format!("mount_lever_arm_m = [{}]\nmount_boresight_deg = [{}]\n", l.join(", "), b.join(", "))
}

/// The twin's survey.toml as `name` beside it: `[calibration] mode` (none
/// for `None`), every image with its a-priori mounting, its targets kept or not.
fn variant(dir: &Path, truth: &Truth, name: &str, mode: Option<&str>, targets: bool) -> PathBuf {
    variant_with(dir, truth, name, mode, &|id| targets.then(|| format!("targets/{id}.csv")))
}

/// [`variant`] with each image's targets CSV `targets(id)` (none for `None`).
fn variant_with(
    dir: &Path,
    truth: &Truth,
    name: &str,
    mode: Option<&str>,
    targets: &dyn Fn(&str) -> Option<String>,
) -> PathBuf {
    let mut text = std::fs::read_to_string(dir.join("survey.toml")).unwrap();
    for id in truth.vehicle.as_ref().unwrap().images.keys() {
        let line = format!("targets = \"targets/{id}.csv\"\n");
        let keep = targets(id).map_or(String::new(), |f| format!("targets = \"{f}\"\n"));
        text = text.replace(&line, &format!("{keep}{}", a_priori(truth, id)));
    }
    if let Some(m) = mode {
        text = text.replace("[trajectory]", &format!("[calibration]\nmode = \"{m}\"\n\n[trajectory]"));
    }
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

#[test]
fn ties_alone_calibrate_the_vehicle_twin_without_a_target() {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("ties-sim");
    let truth = twin(&dir, false);
    let out = dir.join("run");
    let s = variant(&dir, &truth, "survey-ties.toml", Some("ties"), false);
    let text = std::fs::read_to_string(&s).unwrap();
    assert!(!text.contains("targets ="), "no target at all: {text}");

    // bad [calibration] keys, named with their line; nothing written
    let bad = |name: &str, edit: &dyn Fn(String) -> String, needles: &[&str]| {
        let p = dir.join(format!("survey-bad-{name}.toml"));
        std::fs::write(&p, edit(text.clone())).unwrap();
        let o = dir.join(format!("run-bad-{name}"));
        assert_bad(&["calibrate", p.to_str().unwrap(), "--out", o.to_str().unwrap()], needles);
        assert!(!o.exists(), "{name}: nothing written");
    };
    let line = text.lines().position(|l| l.starts_with("mode = ")).unwrap() + 1;
    bad(
        "mode",
        &|t| t.replace("mode = \"ties\"", "mode = \"tie\""),
        &["survey-bad-mode.toml", "calibration.mode", "\"tie\"", &format!("line {line}"), "\"targets+ties\""],
    );
    bad("key", &|t| t.replace("mode = \"ties\"", "mdoe = \"ties\""), &["mdoe", "[calibration]", "mode"]);
    // the first image's a-priori mounting removed
    let drop_first = |t: String, key: &str| {
        let at = t.find(key).unwrap();
        let end = at + t[at..].find('\n').unwrap() + 1;
        format!("{}{}", &t[..at], &t[end..])
    };
    bad(
        "mount",
        &|t| drop_first(drop_first(t, "mount_lever_arm_m"), "mount_boresight_deg"),
        &["images[0].mount_lever_arm_m", "missing", "calibration mode \"ties\"", "a-priori mounting"],
    );

    let (code, stdout, err) = run(&["calibrate", s.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    println!("{stdout}");
    let rd = RunDir::new(&out);
    let v = truth.vehicle.as_ref().unwrap();
    for (id, im) in &v.images {
        let rec = rd.load_sensor(id).unwrap();
        let t = rec.ties.as_ref().expect("the tie calibration");
        let m = rec.mount.as_ref().unwrap();
        println!(
            "{id}: {} of {} ties accepted, sigma {:.1} mm, rho {:.2}; matching {:.1} s, adjustment {:.2} s; lever arm error {:?} mm",
            t.accepted,
            t.matched,
            t.tie_sigma_m * 1e3,
            t.tie_correlation,
            t.matching_ms / 1e3,
            t.adjustment_ms / 1e3,
            (0..3).map(|q| ((m.lever_arm_m[q] - im.mount.lever_arm_m[q]) * 1e4).round() / 10.0).collect::<Vec<_>>()
        );
        assert_eq!((t.mode.as_str(), t.source.as_str()), ("ties", "ties"), "{id}");
        assert!(t.accepted >= 100 && t.matched > t.accepted, "{id}: {t:?}");
        assert!(rec.residuals.is_empty(), "{id}: no target residual");
        let tie = t.residuals.iter().find(|r| r.kind == "tie").unwrap();
        assert!(tie.n == t.accepted && tie.rms_across_m < 0.03 && tie.rms_along_m < 0.03, "{id}: {tie:?}");
        // the mounting moved from the a-priori one toward the truth
        let err = |l: [f64; 3]| (0..3).map(|q| (l[q] - im.mount.lever_arm_m[q]).powi(2)).sum::<f64>().sqrt();
        assert!((err(t.a_priori_lever_arm_m) - 0.03).abs() < 1e-3, "{id}: the a-priori mounting is 30 mm off");
        // the check pixels along the whole run, from the run's own outputs, in mm against the truth
        let (e, n) = common::check_pixel_errors(&out, &truth, id);
        assert!(e.len() * 10 >= n * 9 && e.len() > 100, "{id}: {} of {n} land", e.len());
        let (median, p95) = (e[e.len() / 2], e[(e.len() * 95) / 100]);
        println!("{id}: {} check pixels: median {:.1} mm, p95 {:.1} mm (no target)", e.len(), median * 1e3, p95 * 1e3);
        assert!(median < 0.008 && p95 < 0.020, "{id}: median {median}, p95 {p95}");
    }
    // ties.csv: every patch of both images, its status and the residuals of the used ones
    let csv = std::fs::read_to_string(rd.ties_csv()).unwrap();
    let mut rows = csv.lines();
    assert!(rows.next().unwrap().starts_with("image,pixel,line,x,y,z,sigma_m,chainage_m"), "{csv}");
    let rows: Vec<Vec<&str>> = rows.map(|r| r.split(',').collect()).collect();
    for id in v.images.keys() {
        let rec = rd.load_sensor(id).unwrap();
        let t = rec.ties.unwrap();
        let mine: Vec<_> = rows.iter().filter(|r| r[0] == id.as_str()).collect();
        assert_eq!(mine.len(), t.matched, "{id}");
        assert_eq!(mine.iter().filter(|r| r[12] == "accepted" && !r[13].is_empty()).count(), t.accepted, "{id}");
    }
    let calibration = std::fs::read_to_string(rd.calibration_csv()).unwrap();
    assert!(calibration.lines().count() == 3, "{calibration}");
    assert!(!rd.trajectory_correction_json().exists(), "no correction without the key");

    // [calibration] trajectory_correction: the body's position corrected from the
    // ties of both images, with their mountings (docs/ties.md); bad keys named
    let with = |v: &'static str| {
        move |t: String| t.replace("mode = \"ties\"", &format!("mode = \"ties\"\ntrajectory_correction = {v}"))
    };
    bad(
        "correction-type",
        &with("\"yes\""),
        &["survey-bad-correction-type.toml", "trajectory_correction", "line", "boolean"],
    );
    bad(
        "correction-targets",
        &|t| with("true")(t).replace("mode = \"ties\"", "mode = \"targets\""),
        &["calibration.trajectory_correction", "no whole-run image calibrated by ties"],
    );
    let sc = dir.join("survey-ties-corrected.toml");
    std::fs::write(&sc, with("true")(text.clone())).unwrap();
    let oc = dir.join("run-corrected");
    std::fs::create_dir_all(&oc).unwrap();
    for f in ["profile.json", "sections.csv", "blocks.csv"] {
        std::fs::copy(out.join(f), oc.join(f)).unwrap();
    }
    let (code, stdout, err) = run(&["calibrate", sc.to_str().unwrap(), "--out", oc.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    println!("{stdout}");
    let rc = RunDir::new(&oc);
    // (a) the correction against the twin's true INS error at its knots (measured, seed 1:
    // 4.9 mm 3-D rms before and after: on this 60 m run with two cameras on opposite walls the
    // correction does not reduce the trajectory's error, x 2.5 -> 3.5, y 3.6 -> 2.7, z 2.1 ->
    // 2.1 mm; on the 200 m run with the third camera 6.2 -> 3.8 mm, docs/ties.md): guarded
    // against getting worse, not claimed
    let (before, after) = common::correction_against_truth(&oc, &dir);
    let norm = |v: [f64; 3]| v.iter().map(|x| x * x).sum::<f64>().sqrt();
    assert!(norm(after) < 1.1 * norm(before), "trajectory rms {after:?} against {before:?} uncorrected");
    // (b) the check pixels: the p95 drops (measured 11.5 -> 9.8 mm pooled; with the correction
    // off the ratio is 1 and this fails), the median no worse (6.5 -> 6.6 mm); (c) the mountings
    let mut pooled = [Vec::new(), Vec::new()];
    for id in v.images.keys() {
        let m = rc.load_sensor(id).unwrap().mount.unwrap();
        let file = oc.canonicalize().unwrap().join("trajectory-correction.json");
        assert_eq!(m.trajectory_correction.as_deref(), Some(file.as_path()), "{id}");
        let (e0, _) = common::check_pixel_errors(&out, &truth, id);
        let (e1, n) = common::check_pixel_errors(&oc, &truth, id);
        assert_eq!(e1.len(), e0.len(), "{id}: {} of {n} land", e1.len());
        pooled[0].extend(e0.iter().copied());
        pooled[1].extend(e1.iter().copied());
        let (m0, p0) = common::median_p95_mm(&format!("{id}: uncorrected"), e0);
        let (m1, p1) = common::median_p95_mm(&format!("{id}: trajectory corrected"), e1);
        assert!(m1 <= m0 + 5e-4 && p1 <= p0, "{id}: median {m1} p95 {p1} against {m0} {p0} uncorrected");
        common::mount_errors(&oc, v, id);
    }
    let (m0, p0) = common::median_p95_mm("pooled: uncorrected", pooled[0].clone());
    let (m1, p1) = common::median_p95_mm("pooled: trajectory corrected", pooled[1].clone());
    assert!(p1 < 0.9 * p0 && m1 <= m0 + 3e-4, "pooled: median {m1} p95 {p1} against {m0} {p0} uncorrected");
}

/// The 200 m twin with `[calibration] trajectory_correction = true`
/// (docs/ties.md, "A smooth correction of the trajectory"), beside
/// `curve_200m_targetless`'s folders: `TR_TRAJ200=DIR` holds `sim/` (the
/// twin's files linked from TR_TIES200's `sim/`, read-only) with
/// `survey-NAME-corr.toml` (TR_TIES200's `survey-NAME.toml` with the key)
/// and `run-NAME-corr/` calibrated from run-ties's profile (made by hand:
/// docs/ties.md). Per survey found: the correction against the true INS
/// error, the check pixels with and without it, the mountings.
#[test]
#[ignore = "TR_TIES200=DIR TR_TRAJ200=DIR2 (made by hand, docs/ties.md) cargo test --release -p tunnelrecon --test ties curve_200m_trajectory -- --ignored --nocapture"]
fn curve_200m_trajectory_correction() {
    let root = PathBuf::from(std::env::var("TR_TIES200").expect("TR_TIES200: curve_200m_targetless's folder"));
    let work = PathBuf::from(std::env::var("TR_TRAJ200").expect("TR_TRAJ200: the corrected runs' folder"));
    let dir = root.join("sim");
    let truth: Truth = serde_json::from_str(&std::fs::read_to_string(dir.join("truth/truth.json")).unwrap()).unwrap();
    let v = truth.vehicle.as_ref().unwrap();
    let ids: Vec<&str> = v.images.keys().map(String::as_str).collect();
    let mut found = 0;
    for name in ["group1-ties", "ties", "targets-ties"] {
        let o = work.join(format!("run-{name}-corr"));
        if !o.join("calibration.csv").exists() {
            continue;
        }
        found += 1;
        let (before, after) = common::correction_against_truth(&o, &dir);
        let mut pooled = [Vec::new(), Vec::new()];
        for id in &ids {
            for (k, run) in [root.join(format!("run-{name}")), o.clone()].iter().enumerate() {
                let (e, n) = common::check_pixel_errors(run, &truth, id);
                assert_eq!(e.len(), n, "{name} {id}: every check pixel lands");
                pooled[k].extend(e.iter().copied());
                let what = if k == 0 { "uncorrected" } else { "corrected" };
                common::median_p95_mm(&format!("{name} {what}: {id}"), e);
            }
            common::mount_errors(&o, v, id);
        }
        let (m0, p0) = common::median_p95_mm(&format!("{name} uncorrected: pooled"), pooled[0].clone());
        let (m1, p1) = common::median_p95_mm(&format!("{name} corrected: pooled"), pooled[1].clone());
        common::check_pixels_per_50m(&o, &truth, &ids);
        // the floor: each image's TRUE mounting, on the corrected trajectory and on the INS's
        for corrected in [true, false] {
            let what = if corrected { "corrected" } else { "uncorrected" };
            let floor = work.join(format!("run-{name}-corr-true-mount-{what}"));
            std::fs::create_dir_all(floor.join("sensors")).unwrap();
            for f in ["profile.json", "sections.csv", "blocks.csv"] {
                std::fs::copy(o.join(f), floor.join(f)).unwrap();
            }
            let mut e = Vec::new();
            for id in &ids {
                let mut rec = RunDir::new(&o).load_sensor(id).unwrap();
                let m = rec.mount.as_mut().unwrap();
                (m.lever_arm_m, m.boresight_deg) = (v.images[*id].mount.lever_arm_m, v.images[*id].mount.boresight_deg);
                if !corrected {
                    m.trajectory_correction = None;
                }
                RunDir::new(&floor).save_sensor(&rec).unwrap();
                e.extend(common::check_pixel_errors(&floor, &truth, id).0);
            }
            common::median_p95_mm(&format!("{name}: the true mountings on the {what} trajectory: pooled"), e);
        }
        println!(
            "{name}: trajectory rms {before:?} -> {after:?} m; check pixels {:.1} / {:.1} -> {:.1} / {:.1} mm",
            m0 * 1e3,
            p0 * 1e3,
            m1 * 1e3,
            p1 * 1e3
        );
    }
    assert!(found > 0, "no run-NAME-corr with calibration.csv in {}", work.display());
}
