//! `compare --core-points` on the text files other tools export: PDAL's
//! `writers.text` quotes its header (`"X","Y","Z",...`, its `quote_header`
//! default), which the XYZ/CSV reader refused before it parsed headers with
//! the `csv` crate (issue 13).

// test helpers outside #[test] functions: a panic is a failed test
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};
use std::process::Command;

fn run(args: &[&str]) -> (i32, String, String) {
    let o = Command::new(env!("CARGO_BIN_EXE_tunnelrecon")).args(args).output().unwrap();
    (
        o.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

/// A 1.2 m x 1.2 m rough plane at height 500 + `dz`, 1 cm spacing.
fn plane(dir: &Path, name: &str, dz: f64) -> PathBuf {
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

/// The core points as PDAL's `writers.text` writes them by default: every
/// dimension of the layout, the header quoted, `,` between, 3 decimals.
fn pdal_csv(core: &[[f64; 3]]) -> String {
    let mut s = String::from(
        "\"X\",\"Y\",\"Z\",\"Intensity\",\"ReturnNumber\",\"NumberOfReturns\",\"ScanDirectionFlag\",\"EdgeOfFlightLine\",\"Classification\",\"ScanAngleRank\",\"UserData\",\"PointSourceId\",\"GpsTime\"\n",
    );
    for p in core {
        s.push_str(&format!(
            "{:.3},{:.3},{:.3},0.000,1.000,1.000,0.000,0.000,1.000,0.000,0.000,0.000,0.000\n",
            p[0], p[1], p[2]
        ));
    }
    s
}

#[test]
fn compare_m3c2_takes_core_points_from_a_pdal_text_export() {
    let tmp = tempfile::tempdir().unwrap();
    let (r, c) = (plane(tmp.path(), "ref.xyz", 0.0), plane(tmp.path(), "cmp.xyz", 0.005));
    // 12 core points on the reference, inside the planes' overlap
    let core: Vec<[f64; 3]> =
        (0..12).map(|k| [350_000.3 + 0.05 * (k % 4) as f64, 4_800_000.3 + 0.1 * (k / 4) as f64, 500.002]).collect();
    let core_file = tmp.path().join("pdal.csv");
    std::fs::write(&core_file, pdal_csv(&core)).unwrap();
    let out = tmp.path().join("m3c2.xyz");
    let rep = tmp.path().join("m3c2.json");
    let (code, _, err) = run(&[
        "compare",
        r.to_str().unwrap(),
        c.to_str().unwrap(),
        "--method",
        "m3c2",
        "--core-points",
        core_file.to_str().unwrap(),
        "--orient-toward",
        "350000.6,4800000.6,520",
        "--normal-radius",
        "0.05",
        "--cylinder-radius",
        "0.03",
        "--max-depth",
        "0.05",
        "--out",
        out.to_str().unwrap(),
        "--report",
        rep.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    // the output holds exactly those core points, in order, with their distances
    let written = tunnelrecon_cloud::read_all(&out).unwrap().to_rows();
    assert_eq!(written.len(), core.len());
    for (w, c) in written.iter().zip(&core) {
        for k in 0..3 {
            assert!((w[k] - c[k]).abs() < 1e-4, "{w:?} vs {c:?}");
        }
    }
    let text = std::fs::read_to_string(&out).unwrap();
    let mut lines = text.lines();
    let head: Vec<&str> = lines.next().unwrap().split(',').collect();
    let d = head.iter().position(|h| *h == "m3c2_distance").unwrap();
    for l in lines {
        let v: f64 = l.split(',').nth(d).unwrap().parse().unwrap();
        assert!((v - 0.005).abs() < 0.001, "M3C2 distance {v} in {l}");
    }
    let j: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&rep).unwrap()).unwrap();
    assert_eq!(j["params"]["core_points"], 12);
}
