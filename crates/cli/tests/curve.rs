//! The curved axis end to end (issue 15, part 1): `simulate --preset
//! curve-small` (60 m, R = 300 m, a crest vertical curve), `profile` with
//! its `[axis] model = "curve"` and with `[axis] file` = the truth's
//! centre line, against the truth (LAZ at 0.1 mm included); and the bad
//! alignment files: exit 2, the file and line named, no profile.json.

// test helpers outside #[test] functions: a panic is a failed test
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use common::{assert_bad, run};
use std::path::{Path, PathBuf};
use std::sync::OnceLock;
use tunnelrecon_sim::Truth;

/// The simulated curve-small survey, made once and shared (read-only).
fn sim() -> &'static Path {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("curve-sim");
        let _ = std::fs::remove_dir_all(&dir);
        let (code, _, err) = run(&["-q", "simulate", "--preset", "curve-small", "--out", dir.to_str().unwrap()]);
        assert_eq!(code, 0, "{err}");
        dir
    })
}

fn scratch(name: &str) -> PathBuf {
    let d = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(format!("curve-{name}"));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// survey.toml of the simulated survey with its `[axis]` table replaced by `axis`.
fn survey_with_axis(dir: &Path, axis: &str) -> PathBuf {
    let text = std::fs::read_to_string(sim().join("survey.toml")).unwrap();
    assert!(text.contains("[axis]\nmodel = \"curve\"\n"), "the curve preset asks for the curved axis");
    let text = text.replace("[axis]\nmodel = \"curve\"\n", axis);
    let cloud = sim().join("cloud");
    let text = text.replace("\"cloud/", &format!("\"{}/", cloud.display()));
    let p = dir.join("survey.toml");
    std::fs::write(&p, text).unwrap();
    p
}

fn profile(survey: &Path, out: &Path) -> serde_json::Value {
    let (code, _, err) = run(&["-q", "profile", survey.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    serde_json::from_str(&std::fs::read_to_string(out.join("profile.json")).unwrap()).unwrap()
}

fn truth() -> Truth {
    serde_json::from_str(&std::fs::read_to_string(sim().join("truth/truth.json")).unwrap()).unwrap()
}

fn f(v: &serde_json::Value) -> f64 {
    v.as_f64().unwrap()
}

/// Profile the simulated survey in `sim_dir`; check profile.json's
/// centre line against the truth: (worst distance from the true centre
/// line, worst chainage error per 100 m), both m.
fn curve_run(sim_dir: &Path, out: &Path) -> (serde_json::Value, [f64; 2]) {
    let p = profile(&sim_dir.join("survey.toml"), out);
    let t: Truth = serde_json::from_str(&std::fs::read_to_string(sim_dir.join("truth/truth.json")).unwrap()).unwrap();
    assert_eq!(p["schema_version"], 2, "a curved axis' profile.json is version 2");
    assert_eq!(p["axis"]["model"], "curve");
    let line = p["axis"]["polyline_world"].as_array().unwrap();
    let mut worst = [0.0f64; 2];
    let c0 = f(&line[0][0]);
    let e0 = t.tunnel.to_section([f(&line[0][1]), f(&line[0][2]), f(&line[0][3])])[1] - c0;
    for (i, q) in line.iter().enumerate() {
        let (c, w) = (f(&q[0]), [f(&q[1]), f(&q[2]), f(&q[3])]);
        if i > 0 {
            assert!(c > f(&line[i - 1][0]) && c - f(&line[i - 1][0]) <= 1.0 + 1e-9, "spacing at {c}");
        }
        let [x, c_true, y] = t.tunnel.to_section(w);
        worst[0] = worst[0].max(x.hypot(y));
        if c > c0 + 1.0 {
            worst[1] = worst[1].max(((c_true - c) - e0).abs() / (c - c0) * 100.0);
        }
    }
    // chainage 0 is the cloud's start
    assert!(e0.abs() < 0.03, "chainage origin {e0} m from the truth's");
    println!(
        "{}: polyline_world {:.2} mm off the true centre line, chainage {:.3} mm per 100 m",
        sim_dir.display(),
        worst[0] * 1e3,
        worst[1] * 1e3
    );
    (p, worst)
}

#[test]
fn profile_follows_the_curve_and_writes_its_centre_line() {
    let (p, worst) = curve_run(sim(), &scratch("run"));
    assert!(worst[0] < 0.002 && worst[1] < 0.002, "{worst:?}");
    assert!(p["axis"]["polyline_world"].as_array().unwrap().len() >= 61);
    // the blocks are 20 m of 3-D arc
    let blocks = p["blocks"].as_array().unwrap();
    assert_eq!(blocks.len(), 3);
    assert_eq!(f(&blocks[1]["chainage_start_m"]), 20.0);
    assert_eq!(p["sections"].as_array().unwrap().len(), 18);
}

/// The whole 200 m preset (ten blocks, 3.4 M points; about a minute):
/// `cargo test --release -p tunnelrecon --test curve -- --ignored --nocapture`.
#[test]
#[ignore]
fn the_200_m_curve_preset() {
    let dir = scratch("200m");
    let sim_dir = dir.join("sim");
    let (code, _, err) = run(&["-q", "simulate", "--preset", "curve", "--out", sim_dir.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    let t = std::time::Instant::now();
    let (p, worst) = curve_run(&sim_dir, &dir.join("run"));
    println!("profile of 200 m: {:.1} s, {} iterations", t.elapsed().as_secs_f64(), p["iterations"]);
    assert!(worst[0] < 0.002 && worst[1] < 0.002, "{worst:?}");
    assert_eq!(p["blocks"].as_array().unwrap().len(), 10);
}

#[test]
fn a_given_alignment_sets_the_chainage() {
    let dir = scratch("file");
    // the truth's centre line, 500 m further on (a project's chainage)
    let csv = std::fs::read_to_string(sim().join("truth/centre_line.csv")).unwrap();
    let mut shifted = String::from("chainage_m,x,y,z\n");
    for l in csv.lines().skip(1) {
        let (c, rest) = l.split_once(',').unwrap();
        shifted.push_str(&format!("{},{rest}\n", c.parse::<f64>().unwrap() + 500.0));
    }
    std::fs::write(dir.join("alignment.csv"), shifted).unwrap();
    let survey = survey_with_axis(&dir, "[axis]\nfile = \"alignment.csv\"\n");
    let p = profile(&survey, &dir.join("run"));
    assert_eq!(p["axis"]["model"], "file");
    assert_eq!(f(&p["blocks"][0]["chainage_start_m"]), 500.0);
    let t = truth();
    let mut worst = 0.0f64;
    for s in p["sections"].as_array().unwrap() {
        let w = [f(&s["center_world"][0]), f(&s["center_world"][1]), f(&s["center_world"][2])];
        let c = 0.5 * (f(&s["slice_from_m"]) + f(&s["slice_to_m"]));
        worst = worst.max((500.0 + t.tunnel.to_section(w)[1] - c).abs());
    }
    // the alignment is the truth (at 0.1 mm in the csv): the sections are at its chainage
    assert!(worst < 5e-4, "{worst} m");
}

/// A change to an alignment file's data rows.
type Edit = dyn Fn(&mut Vec<String>);

#[test]
fn bad_alignment_rows_are_named_and_nothing_is_written() {
    let good: Vec<String> = (0..40)
        .map(|i| {
            let a = 2.0 * i as f64;
            let t = a / 300.0;
            format!("{a},{},{},500.0", 350_000.0 + 300.0 * t.sin(), 4_800_000.0 + 300.0 * (1.0 - t.cos()))
        })
        .collect();
    let cases: [(&str, Box<Edit>, &str, &str); 4] = [
        ("decreasing", Box::new(|r| r[10] = r[10].replacen("20", "17", 1)), "line 12", "does not increase"),
        ("nan", Box::new(|r| r[5] = "10,NaN,4800000.0,500.0".into()), "line 7", "not finite"),
        ("gap", Box::new(|r| r.drain(10..36).for_each(drop)), "line 12", "a gap"),
        (
            "kink",
            Box::new(|r| {
                // the rows after row 19 bent 8 deg to the left about it
                let p = |s: &str| s.split(',').map(|v| v.parse::<f64>().unwrap()).collect::<Vec<f64>>();
                let pivot = p(&r[19]);
                let (sn, cs) = 8f64.to_radians().sin_cos();
                for row in r.iter_mut().skip(20) {
                    let q = p(row);
                    let (dx, dy) = (q[1] - pivot[1], q[2] - pivot[2]);
                    *row =
                        format!("{},{},{},{}", q[0], pivot[1] + cs * dx - sn * dy, pivot[2] + sn * dx + cs * dy, q[3]);
                }
            }),
            "line 21",
            "turns by",
        ),
    ];
    for (name, edit, line, what) in cases {
        let dir = scratch(&format!("bad-{name}"));
        let mut rows = good.clone();
        edit(&mut rows);
        std::fs::write(dir.join("alignment.csv"), format!("chainage_m,x,y,z\n{}\n", rows.join("\n"))).unwrap();
        let survey = survey_with_axis(&dir, "[axis]\nfile = \"alignment.csv\"\n");
        let out = dir.join("run");
        assert_bad(
            &["profile", survey.to_str().unwrap(), "--out", out.to_str().unwrap()],
            &["alignment.csv", line, what],
        );
        assert!(!out.join("profile.json").exists(), "{name}: profile.json written");
    }
}
