//! `run` reruns a stage when the settings it reads change, not when
//! survey.toml's text or time does (issue 13: per-stage settings hashes).

// test helpers outside #[test] functions: a panic is a failed test
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::collections::BTreeMap;
use std::path::Path;
use std::process::Command;

/// `run` on `toml`; for each stage, whether it was done (not skipped).
fn run(toml: &Path, out: &Path) -> BTreeMap<String, bool> {
    let o = Command::new(env!("CARGO_BIN_EXE_tunnelrecon"))
        .args(["run", toml.to_str().unwrap(), "--out", out.to_str().unwrap()])
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout).into_owned();
    assert!(o.status.success(), "{}\n{stdout}", String::from_utf8_lossy(&o.stderr));
    let mut done = BTreeMap::new();
    for l in stdout.lines() {
        let mut w = l.split_whitespace();
        let Some(stage) = w.next() else { continue };
        if ["profile", "calibrate", "reconstruct", "ortho", "compare", "report"].contains(&stage) {
            done.insert(stage.to_string(), !(l.contains("skipped") || l.contains("clouds off")));
        }
    }
    assert_eq!(done.len(), 6, "{stdout}");
    done
}

fn done(m: &BTreeMap<String, bool>) -> Vec<&str> {
    m.iter().filter(|(_, d)| **d).map(|(s, _)| s.as_str()).collect()
}

/// Rewrite survey.toml (its time changes too).
fn edit(toml: &Path, f: &dyn Fn(&str) -> String) {
    let t = std::fs::read_to_string(toml).unwrap();
    let n = f(&t);
    assert_ne!(n, t, "the edit changed nothing");
    // a time surely later than the outputs', on any file system
    std::thread::sleep(std::time::Duration::from_millis(20));
    std::fs::write(toml, n).unwrap();
}

#[test]
fn comments_rerun_nothing_and_a_setting_reruns_its_stage_and_the_later_ones() {
    let tmp = tempfile::tempdir().unwrap();
    let sim = tmp.path().join("sim");
    let o = Command::new(env!("CARGO_BIN_EXE_tunnelrecon"))
        .args(["-q", "simulate", "--preset", "small", "--out", sim.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let toml = sim.join("survey.toml");
    // lighter: no clouds, a coarse orthophoto
    edit(&toml, &|t| {
        t.replace("format = \"laz\"", "format = \"none\"")
            .replace("ortho_resolution_m = 0.001", "ortho_resolution_m = 0.004")
    });
    let out = tmp.path().join("run");
    assert_eq!(done(&run(&toml, &out)), ["calibrate", "compare", "ortho", "profile", "report"]);

    // comments, blank lines and reordered keys: nothing to do
    edit(&toml, &|t| {
        format!("# edited by hand\n\n{t}\n# the end\n").replace(
            "slice_width_m = 0.1\nsections_per_block = 6\n",
            "sections_per_block = 6   # paper\nslice_width_m = 0.1\n",
        )
    });
    assert_eq!(done(&run(&toml, &out)), Vec::<&str>::new());

    // a calibrate-only setting (one image's line step): calibrate and after, not profile
    edit(&toml, &|t| t.replacen("line_step_m = 0.002002", "line_step_m = 0.002003", 1));
    assert_eq!(done(&run(&toml, &out)), ["calibrate", "compare", "ortho", "report"]);

    // a camera key: the same
    edit(&toml, &|t| t.replacen("k1 = 0.01", "k1 = 0.0101", 1));
    assert_eq!(done(&run(&toml, &out)), ["calibrate", "compare", "ortho", "report"]);

    // an ortho-only setting: ortho and what shows it
    edit(&toml, &|t| t.replace("ortho_resolution_m = 0.004", "ortho_resolution_m = 0.005"));
    assert_eq!(done(&run(&toml, &out)), ["ortho", "report"]);

    // a profile setting: profile and everything after it
    edit(&toml, &|t| t.replace("slice_width_m = 0.1", "slice_width_m = 0.12"));
    assert_eq!(done(&run(&toml, &out)), ["calibrate", "compare", "ortho", "profile", "report"]);

    // the survey's folder and its run moved elsewhere together: nothing to do
    // (every stage's settings name paths as survey.toml does, the report's too)
    let moved = tmp.path().join("moved");
    std::fs::create_dir(&moved).unwrap();
    std::fs::rename(&sim, moved.join("sim")).unwrap();
    std::fs::rename(&out, moved.join("run")).unwrap();
    assert_eq!(done(&run(&moved.join("sim").join("survey.toml"), &moved.join("run"))), Vec::<&str>::new());
}
