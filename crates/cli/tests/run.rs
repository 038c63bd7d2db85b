//! `demo`, `simulate` and the resumable `run` end to end: every stage, then nothing, then what is
//! missing; a run killed at random moments and rerun.

// test helpers outside #[test] functions: a panic is a failed test
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use common::{assert_run_outputs_valid, bin, run};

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
    // the report again over its own record: the same report but for its time stamp
    // (it lists the stages it reports on, not itself: a Dask rerun after a killed
    // worker rendered it over the record of the run before, with one row more)
    let stamp_free = |p: &std::path::Path| {
        let h = std::fs::read_to_string(p).unwrap();
        h.lines().filter(|l| !l.starts_with("<p class=\"stamp\">")).collect::<Vec<_>>().join("\n")
    };
    let first = stamp_free(&out.join("report.html"));
    assert!(out.join(".stages/report.json").is_file());
    let (code, _, err) = run(&["-q", "report", t.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    assert!(first == stamp_free(&out.join("report.html")), "the report changed when rendered again");
    // a missing output: only its stage again (and the report, which shows it)
    std::fs::remove_file(out.join("ortho/block-00.json")).unwrap();
    let (code, stdout, _) = run(&["run", t.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert_eq!(code, 0);
    assert_eq!(stdout.matches("up to date, skipped").count(), 4, "{stdout}");
    assert!(stdout.contains("ortho ") && stdout.contains("report "), "{stdout}");
    assert!(out.join("ortho/block-00.json").is_file());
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
