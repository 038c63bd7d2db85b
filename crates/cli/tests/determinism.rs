//! The same bytes from a parallel and a single-threaded run.

// test helpers outside #[test] functions: a panic is a failed test
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use common::{bin, run, tree};
use std::path::Path;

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
