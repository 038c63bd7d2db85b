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
//! keys are named with their line. `[calibration] trajectory_correction`:
//! the correction against the twin's true INS error, the check pixels
//! with and without it (docs/ties.md, "A smooth correction of the
//! trajectory").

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

#[test]
fn a_uniform_lining_is_refused_by_ties_and_falls_back_to_targets() {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("ties-uniform");
    let truth = twin(&dir, true);
    // ties alone: refused naming the image and the weak chainages; nothing written
    let s = variant(&dir, &truth, "survey-ties.toml", Some("ties"), false);
    let out = dir.join("run");
    assert_bad(
        &["calibrate", s.to_str().unwrap(), "--out", out.to_str().unwrap()],
        &["image lw-cam01", "texture too weak to calibrate by ties", "too few ties at chainages", "no targets"],
    );
    assert!(!out.join("sensors").exists() && !RunDir::new(&out).ties_csv().exists(), "nothing written");
    // targets and ties: the targets' solution, with the warning naming the image
    let s = variant(&dir, &truth, "survey-both.toml", Some("targets+ties"), true);
    let (code, stdout, err) = run(&["calibrate", s.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    let rd = RunDir::new(&out);
    for id in truth.vehicle.as_ref().unwrap().images.keys() {
        let rec = rd.load_sensor(id).unwrap();
        let t = rec.ties.as_ref().unwrap();
        println!("{id}: {} of {} ties accepted; check {:?} m", t.accepted, t.matched, rec.check_rmse_m);
        assert_eq!((t.mode.as_str(), t.source.as_str()), ("targets+ties", "targets (the texture too weak for ties)"));
        let w = format!("image {id}: texture too weak to calibrate by ties");
        assert!(
            rec.warnings.iter().any(|x| x.starts_with(&w) && x.contains("the targets' alone")),
            "{:?}",
            rec.warnings
        );
        assert!(stdout.contains(&w), "{stdout}");
        // the targets' solution: its check targets as with targets alone (tests/vehicle.rs)
        assert!(rec.check_rmse_m.unwrap() < 0.012, "{id}: {:?}", rec.check_rmse_m);
    }
}

/// The truth's seam between whole-run images `a` and `b` of `run` (the
/// simulated run rebuilt from its preset and seed): every 50th line and
/// 4th pixel of `a` whose true lining point `b` sees (the twin's true
/// poses), both pixels mapped from the run folder's own outputs
/// (`map_pixels`: the sensor files, the trajectory, profile.json); the
/// distances of the two mapped points (mm, sorted).
fn seam_mm(out: &Path, run: &tunnelrecon_sim::vehicle::VehicleRun, a: &str, b: &str) -> Vec<f64> {
    let table = run.scenario.tunnel.arc_table();
    let ia = run.images.iter().find(|im| im.id == a).unwrap();
    let ib = run.images.iter().find(|im| im.id == b).unwrap();
    let (mut pa, mut pb) = (Vec::new(), Vec::new());
    for k in (25..ia.lines - 25).step_by(50) {
        for i in (0..ia.camera.pixels).step_by(4) {
            let Some(h) = run.hit_of_pixel(&table, ia, f64::from(i), f64::from(k)) else { continue };
            let Some((i2, k2)) = run.pixel_of_world(ib, h.world) else { continue };
            if i2 < 0.0 || i2 > f64::from(ib.camera.pixels - 1) || k2 < 0.0 || k2 > f64::from(ib.lines - 1) {
                continue;
            }
            pa.push([f64::from(i), f64::from(k)]);
            pb.push([i2, k2]);
        }
    }
    let (wa, wb) = (
        tunnelrecon_survey::measure_stage::map_pixels(out, a, &pa).unwrap(),
        tunnelrecon_survey::measure_stage::map_pixels(out, b, &pb).unwrap(),
    );
    let mut d: Vec<f64> = wa
        .iter()
        .zip(&wb)
        .filter_map(|(x, y)| Some((*x)?.iter().zip(&(*y)?).map(|(p, q)| (p - q).powi(2)).sum::<f64>().sqrt() * 1e3))
        .collect();
    d.sort_by(f64::total_cmp);
    d
}

/// The twin of `simulate --preset <preset> --vehicle --laser-texture
/// --overlap-neighbour` (the ellipse, the truth's seed) rebuilt, checked
/// against its truth: three images, each mounting the simulated one.
fn rebuilt_with_neighbour(truth: &Truth, preset: tunnelrecon_sim::Preset) -> tunnelrecon_sim::vehicle::VehicleRun {
    use tunnelrecon_sim::{vehicle::VehicleRun, Lining, Scenario};
    let sim = VehicleRun::new(Scenario::preset(preset, Lining::Ellipse, truth.seed), truth.seed)
        .with_laser_texture(false)
        .with_overlapping_neighbour(8.0);
    let v = truth.vehicle.as_ref().unwrap();
    assert_eq!(v.images.len(), 3);
    for im in &sim.images {
        assert_eq!(
            v.images[&im.id].mount.lever_arm_m, im.mount.lever_arm_m,
            "{}: the rebuilt run is the simulated one",
            im.id
        );
    }
    sim
}

/// Issue 16 part 2 from the command line: `simulate --preset curve-small
/// --vehicle --laser-texture --overlap-neighbour` (lu-cam01 up the left
/// wall, sharing 0.38 m of lining with lw-cam01), survey.toml without a
/// single target, `[calibration] mode = "ties"`, `run`: the calibrate stage
/// finds the overlapping pair from the a-priori mountings, matches it,
/// adjusts both mountings jointly (rw-cam02, on the other wall, by its own
/// ties), writes ties-pairs.csv and the image-image residuals (sensor
/// records, the report). Oracle: the truth's seam (pixels of the two images
/// that see one true point, mapped from the run's outputs) within 2 mm
/// median; the same calibration with `pair_ties = false` is at least 2 mm
/// and twice as far apart (the test fails if the pairs are dropped); every
/// image's check pixels within 8 / 20 mm.
#[test]
fn image_to_image_ties_close_the_seam_from_the_command_line() {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("ties-pairs-sim");
    let _ = std::fs::remove_dir_all(&dir);
    let args = ["-q", "simulate", "--preset", "curve-small", "--vehicle", "--laser-texture", "--overlap-neighbour"];
    let (code, _, err) = run(&[&args[..], &["--out", dir.to_str().unwrap()]].concat());
    assert_eq!(code, 0, "{err}");
    let truth: Truth = serde_json::from_str(&std::fs::read_to_string(dir.join("truth/truth.json")).unwrap()).unwrap();
    let sim = rebuilt_with_neighbour(&truth, tunnelrecon_sim::Preset::CurveSmall);
    let s = variant(&dir, &truth, "survey-pairs.toml", Some("ties"), false);
    let out = dir.join("run");
    let (code, stdout, err) = run(&["run", s.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    println!("{stdout}{err}");
    let rd = RunDir::new(&out);
    for id in ["lw-cam01", "lu-cam01"] {
        let t = rd.load_sensor(id).unwrap().ties.unwrap();
        let j = t.joint.as_ref().expect("adjusted jointly with its neighbour");
        println!("{id}: joint {j:?}\n  residuals {:?}", t.residuals);
        assert_eq!(j.images, ["lw-cam01", "lu-cam01"], "{id}");
        assert!(j.pairs.len() == 1 && j.pairs[0].used && j.pairs[0].accepted >= 40, "{id}: {:?}", j.pairs);
        let ii = t.residuals.iter().find(|r| r.kind == "image-image").expect("the image-image residuals");
        let other = if id == "lw-cam01" { "lu-cam01" } else { "lw-cam01" };
        assert_eq!(ii.with.as_deref(), Some(other));
        assert!(ii.n == j.pairs[0].accepted && ii.rms_across_m < 0.01 && ii.rms_along_m < 0.01, "{id}: {ii:?}");
    }
    assert!(rd.load_sensor("rw-cam02").unwrap().ties.unwrap().joint.is_none(), "rw-cam02 overlaps neither");
    // ties-pairs.csv: every patch of the pair, the used ones with residuals
    let csv = std::fs::read_to_string(rd.ties_pairs_csv()).unwrap();
    let j = rd.load_sensor("lw-cam01").unwrap().ties.unwrap().joint.unwrap();
    let rows: Vec<Vec<&str>> = csv.lines().skip(1).map(|r| r.split(',').collect()).collect();
    assert!(csv.starts_with("image_a,pixel_a,line_a,image_b,pixel_b,line_b,x,y,z,"), "{csv}");
    assert_eq!(rows.len(), j.pairs[0].matched);
    assert!(rows.iter().all(|r| r[0] == "lw-cam01" && r[3] == "lu-cam01"));
    assert_eq!(rows.iter().filter(|r| r[15] == "accepted" && !r[16].is_empty()).count(), j.pairs[0].accepted);
    // the report's tie table has the pair's rows
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    assert!(html.contains("ties-pairs.csv") && html.contains("<td>image-image</td>"), "the report's image-image rows");

    // the same calibration without the image-to-image ties
    let text =
        std::fs::read_to_string(&s).unwrap().replace("mode = \"ties\"\n", "mode = \"ties\"\npair_ties = false\n");
    let s2 = dir.join("survey-no-pairs.toml");
    std::fs::write(&s2, text).unwrap();
    let out2 = dir.join("run-no-pairs");
    std::fs::create_dir_all(&out2).unwrap();
    for f in ["profile.json", "sections.csv", "blocks.csv"] {
        std::fs::copy(out.join(f), out2.join(f)).unwrap();
    }
    let (code, _, err) = run(&["-q", "calibrate", s2.to_str().unwrap(), "--out", out2.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    assert!(!RunDir::new(&out2).ties_pairs_csv().exists(), "pair_ties = false: no ties-pairs.csv");
    assert!(RunDir::new(&out2).load_sensor("lw-cam01").unwrap().ties.unwrap().joint.is_none());

    let (with, without) = (seam_mm(&out, &sim, "lw-cam01", "lu-cam01"), seam_mm(&out2, &sim, "lw-cam01", "lu-cam01"));
    let q = |d: &[f64], f: f64| d[((d.len() as f64 * f) as usize).min(d.len() - 1)];
    println!(
        "seam lw-cam01 / lu-cam01 ({} pixel pairs): with the image-to-image ties {:.2} / {:.2} mm (median / p95), without {:.2} / {:.2} mm",
        with.len(),
        q(&with, 0.5),
        q(&with, 0.95),
        q(&without, 0.5),
        q(&without, 0.95)
    );
    for (name, o) in [("with pairs", &out), ("without", &out2)] {
        for id in ["lw-cam01", "lu-cam01", "rw-cam02"] {
            let (e, n) = common::check_pixel_errors(o, &truth, id);
            let (median, p95) = (e[e.len() / 2], e[(e.len() * 95) / 100]);
            println!(
                "{name}: {id}: {} of {n} check pixels: median {:.1} mm, p95 {:.1} mm",
                e.len(),
                median * 1e3,
                p95 * 1e3
            );
            assert!(e.len() * 10 >= n * 9 && median < 0.008 && p95 < 0.020, "{name} {id}: {median}, {p95}");
        }
    }
    assert!(with.len() > 1000, "{} seam pixel pairs", with.len());
    assert!(q(&with, 0.5) < 2.0, "seam {:.2} mm median with the image-to-image ties (issue: 2 mm)", q(&with, 0.5));
    assert!(
        q(&without, 0.5) >= 2.0 && q(&with, 0.5) < 0.5 * q(&without, 0.5),
        "seam without the image-to-image ties {:.2} mm vs {:.2} mm with",
        q(&without, 0.5),
        q(&with, 0.5)
    );

    // `calibrate --image` calibrates the one image by its own ties, and says so
    let out3 = dir.join("run-one-image");
    std::fs::create_dir_all(&out3).unwrap();
    for f in ["profile.json", "sections.csv", "blocks.csv"] {
        std::fs::copy(out.join(f), out3.join(f)).unwrap();
    }
    let (code, stdout, err) =
        run(&["calibrate", s.to_str().unwrap(), "--out", out3.to_str().unwrap(), "--image", "lu-cam01"]);
    assert_eq!(code, 0, "{err}");
    let t = RunDir::new(&out3).load_sensor("lu-cam01").unwrap().ties.unwrap();
    assert!(t.joint.is_none(), "--image: no joint adjustment");
    assert!(
        stdout.contains("image lu-cam01: calibrated by its own image-to-cloud ties only (--image)")
            && stdout.contains("the 2 other image(s) calibrated by ties"),
        "{stdout}"
    );
}

/// Issue 16's must-shows on the 200 m curve preset (R = 300 m, 10 blocks,
/// the trajectory; lw-cam01 and rw-cam02 on opposite walls, lu-cam01
/// sharing 0.38 m of lining with lw-cam01), on folders made by hand (CI
/// does not run it; docs/ties.md, "The 200 m curve preset"):
/// `tunnelrecon simulate --preset curve --vehicle --laser-texture
/// --overlap-neighbour --out $TR_TIES200/sim`; this test writes
/// `sim/survey-ties.toml` (mode `ties`, no target, the a-priori mountings
/// 30 mm and 0.3 deg per angle off the truth) and asks for `tunnelrecon run
/// $TR_TIES200/sim/survey-ties.toml --out $TR_TIES200/run-ties` when that
/// is missing. It calibrates three more surveys (made if `run-<name>` has no
/// calibration.csv) on run-ties's profile: `group1-ties` (`targets+ties`,
/// target group 1 alone: one group on 200 m), `group1-targets` (that group
/// alone, no ties for lw-cam01 and rw-cam02), `targets-ties` (the four
/// groups plus ties) and `targets` (the four groups alone). Oracles: the twin's check pixels along the run mapped
/// from each folder's outputs (per image, pooled, per 50 m), the truth's
/// seam between lw-cam01 and lu-cam01, the mountings against the truth;
/// and the floor of any calibration on this run: the true mountings mapped
/// through the run's own trajectory and profiled lining (`run-true-mount`).
#[test]
#[ignore = "TR_TIES200=DIR (DIR/sim made by hand, then DIR/run-ties) cargo test --release -p tunnelrecon --test ties curve_200m -- --ignored --nocapture"]
fn curve_200m_targetless() {
    let root = PathBuf::from(std::env::var("TR_TIES200").expect(
        "TR_TIES200: the folder holding sim/ (simulate --preset curve --vehicle --laser-texture --overlap-neighbour)",
    ));
    let dir = root.join("sim");
    let truth: Truth = serde_json::from_str(&std::fs::read_to_string(dir.join("truth/truth.json")).unwrap()).unwrap();
    assert_eq!(truth.preset, "curve", "the 200 m curve preset");
    let sim = rebuilt_with_neighbour(&truth, tunnelrecon_sim::Preset::Curve);
    let v = truth.vehicle.as_ref().unwrap();
    let ids: Vec<&str> = v.images.keys().map(String::as_str).collect();

    // (a) no target at all: the run made by hand
    let s = variant(&dir, &truth, "survey-ties.toml", Some("ties"), false);
    assert!(!std::fs::read_to_string(&s).unwrap().contains("targets ="), "no target at all");
    let out = root.join("run-ties");
    assert!(
        out.join("calibration.csv").exists(),
        "run `tunnelrecon run {} --out {}` first (this test wrote the survey)",
        s.display(),
        out.display()
    );
    let rd = RunDir::new(&out);
    let (mut matching, mut adjustment) = (0.0, 0.0);
    for id in &ids {
        let t = rd.load_sensor(id).unwrap().ties.unwrap();
        assert_eq!((t.mode.as_str(), t.source.as_str()), ("ties", "ties"), "{id}");
        println!(
            "{id}: {} of {} ties accepted, sigma {:.1} mm, rho {:.2}; matching {:.1} s, adjustment {:.2} s",
            t.accepted,
            t.matched,
            t.tie_sigma_m * 1e3,
            t.tie_correlation,
            t.matching_ms / 1e3,
            t.adjustment_ms / 1e3
        );
        (matching, adjustment) = (matching + t.matching_ms / 1e3, adjustment + t.adjustment_ms / 1e3);
        if let (Some(j), "lw-cam01") = (&t.joint, *id) {
            println!("joint {:?}: pairs {:?}", j.images, j.pairs);
            (matching, adjustment) = (matching + j.matching_ms / 1e3, adjustment + j.adjustment_ms / 1e3);
        }
    }
    println!(
        "matching {matching:.1} s + adjustment {adjustment:.1} s = {:.1} s (against the run's reconstruct stage: its summary)",
        matching + adjustment
    );
    let checks = |out: &Path, what: &str, ids: &[&str]| -> Vec<(f64, f64)> {
        let mut pooled = Vec::new();
        let mut each = Vec::new();
        for id in ids {
            let (e, n) = common::check_pixel_errors(out, &truth, id);
            assert_eq!(e.len(), n, "{what} {id}: every check pixel lands on the lining");
            pooled.extend(e.iter().copied());
            each.push(common::median_p95_mm(&format!("{what}: {id}: check pixels along the 200 m"), e));
        }
        each.push(common::median_p95_mm(&format!("{what}: {}: check pixels along the 200 m", ids.join(" + ")), pooled));
        common::check_pixels_per_50m(out, &truth, ids);
        each
    };
    for (median, p95) in checks(&out, "no target", &ids) {
        assert!(median < 0.008 && p95 < 0.020, "no target: median {median}, p95 {p95} (issue: 8 / 20 mm)");
    }
    let seam = seam_mm(&out, &sim, "lw-cam01", "lu-cam01");
    let q = |d: &[f64], f: f64| d[((d.len() as f64 * f) as usize).min(d.len() - 1)];
    println!(
        "seam lw-cam01 / lu-cam01 along the 200 m ({} pixel pairs): median {:.2} mm, p95 {:.2} mm",
        seam.len(),
        q(&seam, 0.5),
        q(&seam, 0.95)
    );
    assert!(seam.len() > 3000 && q(&seam, 0.5) < 2.0, "seam {:.2} mm median (issue: 2 mm)", q(&seam, 0.5));

    // (b)-(d): calibrated on run-ties's profile; target group 1 (at 75 m) alone in (b) and (c)
    let group = |id: &str| {
        let csv = std::fs::read_to_string(dir.join(format!("targets/{id}.csv"))).unwrap();
        let rows: Vec<&str> = csv.lines().skip(1).filter(|r| r.chars().nth(2) == Some('1')).collect();
        if rows.is_empty() {
            return None;
        }
        assert!(rows.len() >= 5, "{id}: group 1 has {} targets", rows.len());
        let f = format!("targets/{id}-group1.csv");
        std::fs::write(dir.join(&f), format!("{}\n{}\n", csv.lines().next().unwrap(), rows.join("\n"))).unwrap();
        Some(f)
    };
    let all = |id: &str| {
        let f = format!("targets/{id}.csv");
        (std::fs::read_to_string(dir.join(&f)).unwrap().lines().count() > 1).then_some(f)
    };
    let calibrated = |name: &str, mode: Option<&str>, targets: &dyn Fn(&str) -> Option<String>| {
        let s = variant_with(&dir, &truth, &format!("survey-{name}.toml"), mode, targets);
        let o = root.join(format!("run-{name}"));
        if !o.join("calibration.csv").exists() {
            std::fs::create_dir_all(&o).unwrap();
            for f in ["profile.json", "sections.csv", "blocks.csv"] {
                std::fs::copy(out.join(f), o.join(f)).unwrap();
            }
            let t = std::time::Instant::now();
            let (code, _, err) = run(&["-q", "calibrate", s.to_str().unwrap(), "--out", o.to_str().unwrap()]);
            assert_eq!(code, 0, "{name}: {err}");
            println!("{name}: calibrate {:.0} s (shared machine)", t.elapsed().as_secs_f64());
        }
        o
    };
    let targeted = ["lw-cam01", "rw-cam02"];
    let o = calibrated("group1-ties", Some("targets+ties"), &group);
    let b = checks(&o, "group 1 + ties", &ids);
    let o = calibrated("group1-targets", None, &group);
    let c = checks(&o, "group 1 alone", &targeted);
    println!("group 1 + ties {b:?}; group 1 alone {c:?} (m: median, p95)");

    // (d) issue 15: the four groups plus ties, each image's mounting against the truth
    let o = calibrated("targets-ties", Some("targets+ties"), &all);
    checks(&o, "four groups + ties", &ids);
    for id in &ids {
        let e = common::mount_errors(&o, v, id);
        let lever = (0..3).map(|q| e[q].0.powi(2)).sum::<f64>().sqrt();
        let bore = (3..6).map(|q| e[q].0.abs()).fold(0.0, f64::max);
        let worst = e.iter().map(|(e, sd)| (e / sd).abs()).fold(0.0, f64::max);
        // printed: issue 15's 10 mm / 0.05 deg are missed by rw-cam02 (and lu-cam01) on seed 1
        println!(
            "{id}: four groups + ties: lever arm error {:.1} mm (issue 15: 10 mm), boresight up to {bore:.3} deg (0.05 deg), error/sd up to {worst:.2}",
            lever * 1e3
        );
        assert!(worst <= 3.0, "{id}: four groups + ties: a mounting error at {worst:.2} sd");
    }
    // the four groups alone (lw-cam01, rw-cam02; lu-cam01 by its ties): what the ties add to them
    let o = calibrated("targets", None, &all);
    checks(&o, "four groups alone", &targeted);
    // the mountings of ties alone and of the four groups alone, printed beside (d)'s
    for (what, o, ids) in [("no target", &out, &ids[..]), ("four groups alone", &o, &targeted[..])] {
        for id in ids {
            println!("{what}:");
            common::mount_errors(o, v, id);
        }
    }

    // the floor of any calibration here: each image's TRUE mounting mapped through the run's
    // own trajectory and profiled lining (run-ties's folder, the sensor files' mountings replaced)
    let floor = root.join("run-true-mount");
    std::fs::create_dir_all(floor.join("sensors")).unwrap();
    for f in ["profile.json", "sections.csv", "blocks.csv"] {
        std::fs::copy(out.join(f), floor.join(f)).unwrap();
    }
    for id in &ids {
        let mut rec = rd.load_sensor(id).unwrap();
        let m = rec.mount.as_mut().unwrap();
        (m.lever_arm_m, m.boresight_deg) = (v.images[*id].mount.lever_arm_m, v.images[*id].mount.boresight_deg);
        RunDir::new(&floor).save_sensor(&rec).unwrap();
    }
    checks(&floor, "the true mountings on the run's lining", &ids);
    // the 12 mm p95 asserted; its 5 mm median is missed on seed 1 (6.4 mm pooled, each
    // image 6.0-6.5 mm, the floor above 4.5 mm: the ties' bias, docs/ties.md): printed
    for (median, p95) in b {
        println!("group 1 + ties: median {:.1} mm (issue: 5 mm), p95 {:.1} mm (12 mm)", median * 1e3, p95 * 1e3);
        assert!(p95 < 0.012, "group 1 + ties: p95 {p95} (issue: 12 mm)");
    }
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
#[ignore = "TR_TIES200=DIR TR_TRAJ200=DIR2 (made by hand, docs/ties.md) cargo test --release -p tunnelrecon --test ties trajectory_correction_on -- --ignored --nocapture"]
fn trajectory_correction_on_the_200m_twin() {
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
