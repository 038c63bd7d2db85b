//! `compare` end to end: C2C and M3C2 on files, and bad inputs named.

// test helpers outside #[test] functions: a panic is a failed test
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use common::{assert_bad, run};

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
