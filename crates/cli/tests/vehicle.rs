//! The vehicle twin from the command line (issue 15, part 5):
//! `simulate --preset curve-small --vehicle` writes SPEC's whole-run survey
//! (trajectory, lines tables, images over the whole run, truth of every
//! pose); `run` on it is refused by name (the stages do not read
//! trajectories yet, docs/trajectory.md), exit 2, nothing written; and
//! `--vehicle` on a straight preset is refused.

// test helpers outside #[test] functions: a panic is a failed test
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use common::{assert_bad, run};
use std::path::PathBuf;
use tunnelrecon_sim::Truth;

#[test]
fn the_vehicle_twin_and_run_on_it() {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("vehicle-sim");
    let _ = std::fs::remove_dir_all(&dir);
    let (code, _, err) =
        run(&["-q", "simulate", "--preset", "curve-small", "--vehicle", "--out", dir.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    let truth: Truth = serde_json::from_str(&std::fs::read_to_string(dir.join("truth/truth.json")).unwrap()).unwrap();
    let v = truth.vehicle.expect("the vehicle's truth");
    for (id, im) in &v.images {
        let tif = tunnelrecon_raster::tiff_info(&dir.join(format!("images/{id}.tif"))).unwrap();
        // one image over the whole run: lines wide, pixels high
        assert_eq!((tif.width, tif.height), (im.lines, im.intrinsics.pixels), "{id}");
        assert!(dir.join(format!("lines/{id}.csv")).exists() && dir.join(&im.poses_file).exists());
    }
    assert!(dir.join("trajectory.csv").exists());
    let out = dir.join("run");
    assert_bad(
        &["run", dir.join("survey.toml").to_str().unwrap(), "--out", out.to_str().unwrap()],
        &["`trajectory`", "whole-run images", "docs/trajectory.md"],
    );
    assert!(!out.exists(), "nothing written");
    assert_bad(
        &["simulate", "--preset", "small", "--vehicle", "--out", dir.join("x").to_str().unwrap()],
        &["--vehicle", "curve"],
    );
    assert!(!dir.join("x").exists());
}
