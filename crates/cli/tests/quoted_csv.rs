//! `compare --core-points` on the text files other tools export: PDAL's
//! `writers.text` quotes its header (`"X","Y","Z",...`, its `quote_header`
//! default), which the XYZ/CSV reader refused before it parsed headers with
//! the `csv` crate (issue 13).

// test helpers outside #[test] functions: a panic is a failed test
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use common::{plane, run};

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
