//! The cloud commands end to end: `profile` (its outputs with the spec keys, and every bad input named
//! with exit 2 and nothing written), `fit-ellipse` and `sor`.

// test helpers outside #[test] functions: a panic is a failed test
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use common::{assert_bad, run, survey_dir, tunnel};
use tunnelrecon_cloud::create;
use tunnelrecon_cloud::PointChunk;
use tunnelrecon_cloud::WriteOptions;
use tunnelrecon_sim::simulate_mls;
use tunnelrecon_sim::MlsParams;

#[test]
fn profile_writes_every_output_with_the_spec_keys() {
    let tmp = tempfile::tempdir().unwrap();
    let toml = survey_dir(tmp.path());
    let out = tmp.path().join("run");
    let (code, stdout, stderr) = run(&["profile", toml.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert_eq!(code, 0, "{stderr}");
    assert!(stdout.contains("6 sections in 1 blocks"), "{stdout}");
    let j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("profile.json")).unwrap()).unwrap();
    let s = &j["sections"].as_array().unwrap();
    assert_eq!(s.len(), 6);
    for key in [
        "block",
        "section",
        "chainage_m",
        "a_m",
        "b_m",
        "phi_rad",
        "x0_m",
        "y0_m",
        "rms_m",
        "radial_error_pct",
        "n_points",
        "n_inliers",
        "center_world",
    ] {
        assert!(!s[0][key].is_null(), "sections[].{key}");
    }
    let chainages: Vec<f64> = s.iter().map(|x| x["chainage_m"].as_f64().unwrap()).collect();
    // every 3.8 m from 0 (as computed: 3 x 3.8 is 11.399999999999999, which
    // profile.json keeps and now reads back exactly)
    let expected = [0.0, 3.8, 7.6, 11.4, 15.2, 19.0];
    assert_eq!(chainages.len(), expected.len());
    assert!(chainages.iter().zip(expected).all(|(c, e)| (c - e).abs() < 1e-12), "{chainages:?}");
    for x in s.iter() {
        assert!((x["a_m"].as_f64().unwrap() - 5.113).abs() < 0.002);
        assert!((x["b_m"].as_f64().unwrap() - 5.168).abs() < 0.002);
    }
    let b = &j["blocks"][0];
    for key in ["block", "chainage_start_m", "chainage_end_m", "frame", "mean", "representative_section"] {
        assert!(!b[key].is_null(), "blocks[].{key}");
    }
    for key in ["origin_world", "axis", "right", "up"] {
        assert_eq!(b["frame"][key].as_array().unwrap().len(), 3);
    }
    for key in ["a_m", "b_m", "phi_rad", "x0_m", "y0_m"] {
        assert!(b["mean"][key].is_f64());
    }
    // one block: no boundary, the quartiles are null but present
    assert!(j["continuity"].get("delta_a_m").is_some() && j["continuity"]["delta_a_m"].is_null());
    let csv = std::fs::read_to_string(out.join("sections.csv")).unwrap();
    assert!(
        csv.starts_with("block,section,chainage_m,a_m,b_m,phi_rad,x0_m,y0_m,rms_m,radial_error_pct,n_points,n_inliers")
    );
    assert_eq!(csv.lines().count(), 7);
    assert!(std::fs::read_to_string(out.join("blocks.csv")).unwrap().lines().count() == 2);
    for k in 0..6 {
        let svg = std::fs::read_to_string(out.join(format!("figures/section-b00-s{k:02}.svg"))).unwrap();
        assert!(svg.contains("<svg") && svg.contains("<polyline") && svg.contains("circle"));
    }
    assert!(out.join("figures/continuity.svg").exists());
}

#[test]
fn bad_inputs_exit_2_with_the_culprit_named_and_nothing_written() {
    let tmp = tempfile::tempdir().unwrap();
    let toml = survey_dir(tmp.path());
    let out = tmp.path().join("out");
    let o = out.to_str().unwrap();
    // missing survey
    assert_bad(&["profile", "nope.toml", "--out", o], &["nope.toml"]);
    // unknown key with a suggestion
    let bad = tmp.path().join("bad-key.toml");
    std::fs::write(&bad, "name = \"x\"\n[cloud]\nfiles = [\"mls/block-00.laz\"]\n[profile]\nsections_per_blok = 6\n")
        .unwrap();
    assert_bad(
        &["profile", bad.to_str().unwrap(), "--out", o],
        &["bad-key.toml", "line 5", "sections_per_blok", "did you mean `sections_per_block`"],
    );
    // missing cloud file
    let bad = tmp.path().join("missing-cloud.toml");
    std::fs::write(&bad, "name = \"x\"\n[cloud]\nfiles = [\"mls/none.laz\"]\n").unwrap();
    assert_bad(&["profile", bad.to_str().unwrap(), "--out", o], &["cloud.files[0]", "none.laz"]);
    // truncated LAZ
    let laz = std::fs::read(tmp.path().join("mls/block-00.laz")).unwrap();
    std::fs::write(tmp.path().join("mls/cut.laz"), &laz[..laz.len() / 3]).unwrap();
    let bad = tmp.path().join("cut.toml");
    std::fs::write(&bad, "name = \"x\"\n[cloud]\nfiles = [\"mls/cut.laz\"]\n").unwrap();
    assert_bad(&["profile", bad.to_str().unwrap(), "--out", o], &["cut.laz"]);
    // NaN coordinates
    std::fs::write(tmp.path().join("mls/nan.xyz"), "350000 4800000 500\n350001 nan 500\n").unwrap();
    let bad = tmp.path().join("nan.toml");
    std::fs::write(&bad, "name = \"x\"\n[cloud]\nfiles = [\"mls/nan.xyz\"]\n").unwrap();
    assert_bad(&["profile", bad.to_str().unwrap(), "--out", o], &["nan.xyz", "line 2", "non-finite"]);
    // an empty file in the cloud list
    let bad = tmp.path().join("empty.toml");
    std::fs::write(&bad, "name = \"x\"\n[cloud]\nfiles = [\"mls/block-00.laz\", \"mls/empty.xyz\"]\n").unwrap();
    std::fs::write(tmp.path().join("mls/empty.xyz"), "").unwrap();
    assert_bad(&["profile", bad.to_str().unwrap(), "--out", o], &["empty.xyz", "no points"]);
    // coordinates stored in single precision at map magnitudes (E 350 100: 31.2 mm steps)
    let mut f32_xyz = String::new();
    let p = MlsParams { from_m: 0.0, to_m: 2.0, line_spacing_m: 0.04, point_spacing_m: 0.035, ..Default::default() };
    simulate_mls(&tunnel(), &p, |c: &PointChunk, _| -> Result<(), ()> {
        for i in 0..c.len() {
            // the f32 values exactly, as a PLY float file holds them
            let q = c.point(i).map(|v| f64::from(v as f32));
            f32_xyz.push_str(&format!("{} {} {}\n", q[0], q[1], q[2]));
        }
        Ok(())
    })
    .unwrap();
    std::fs::write(tmp.path().join("mls/f32.xyz"), f32_xyz).unwrap();
    let bad = tmp.path().join("f32.toml");
    std::fs::write(&bad, "name = \"x\"\n[cloud]\nfiles = [\"mls/f32.xyz\"]\n").unwrap();
    assert_bad(
        &["profile", bad.to_str().unwrap(), "--out", o],
        &[
            "f32.xyz: the x coordinates step by 31.2 mm",
            "stored in single precision",
            "re-export in double precision or with a local offset",
        ],
    );
    // degenerate (flat) cloud
    let mut flat = String::new();
    for i in 0..4000 {
        flat.push_str(&format!("{} {} 500\n", 350_000.0 + (i / 40) as f64 * 0.3, 4_800_000.0 + (i % 40) as f64 * 0.1));
    }
    std::fs::write(tmp.path().join("mls/flat.xyz"), flat).unwrap();
    let bad = tmp.path().join("flat.toml");
    std::fs::write(&bad, "name = \"x\"\n[cloud]\nfiles = [\"mls/flat.xyz\"]\n").unwrap();
    assert_bad(&["profile", bad.to_str().unwrap(), "--out", o], &["flat.toml"]);
    // nothing was written by any failed run
    assert!(!out.join("profile.json").exists());
    // a good run still works afterwards
    let (code, _, err) = run(&["profile", toml.to_str().unwrap(), "--out", o]);
    assert_eq!(code, 0, "{err}");
}

/// A survey of the test tunnel with the cloud missing between `gap_from`
/// and `gap_to` (m of chainage).
fn gap_survey(dir: &std::path::Path, gap_from: f64, gap_to: f64) -> std::path::PathBuf {
    std::fs::create_dir_all(dir.join("mls")).unwrap();
    for (name, from, to) in [("gap-a.laz", 0.0, gap_from), ("gap-b.laz", gap_to, 20.0)] {
        let mut w = create(&dir.join("mls").join(name), WriteOptions::default()).unwrap();
        let p =
            MlsParams { from_m: from, to_m: to, line_spacing_m: 0.04, point_spacing_m: 0.035, ..Default::default() };
        simulate_mls(&tunnel(), &p, |c: &PointChunk, _| w.write(c, &[])).unwrap();
        w.finish().unwrap();
    }
    let toml = dir.join("gap.toml");
    std::fs::write(&toml, "name = \"x\"\n[cloud]\nfiles = [\"mls/gap-a.laz\", \"mls/gap-b.laz\"]\n").unwrap();
    toml
}

#[test]
fn a_gap_moves_a_section_to_the_data_and_a_wider_one_leaves_it_out() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("run");
    let o = out.to_str().unwrap();
    let read = || -> serde_json::Value {
        serde_json::from_str(&std::fs::read_to_string(out.join("profile.json")).unwrap()).unwrap()
    };
    // a 1.2 m gap around section 2 (7.6 m): the section moves to the nearest data
    let toml = gap_survey(&tmp.path().join("a"), 7.0, 8.2);
    let (code, _, err) = run(&["profile", toml.to_str().unwrap(), "--out", o]);
    assert_eq!(code, 0, "{err}");
    let j = read();
    let s2 = &j["sections"][2];
    assert_eq!(s2["nominal_chainage_m"].as_f64(), Some(7.6));
    let c = s2["chainage_m"].as_f64().unwrap();
    assert!((c - 7.6).abs() >= 0.55 && (c - 7.6).abs() <= 1.9, "{c}");
    assert!((s2["a_m"].as_f64().unwrap() - 5.113).abs() < 0.002);
    assert!(j["sections"][1].get("nominal_chainage_m").is_none(), "a section on data does not move");
    assert!(j.get("failed_sections").is_none(), "absent when every section fits");
    // a 5.5 m gap: no data within half the section spacing (1.9 m); the
    // section is reported and left out, the run goes on
    let toml = gap_survey(&tmp.path().join("b"), 5.0, 10.5);
    let (code, stdout, err) = run(&["profile", toml.to_str().unwrap(), "--out", o]);
    assert_eq!(code, 0, "{err}");
    assert!(stdout.contains("5 sections in 1 blocks"), "{stdout}");
    assert!(err.contains("section left out: block 0, section 2 (chainage 7.600 m)"), "{err}");
    let j = read();
    let f = &j["failed_sections"][0];
    assert_eq!((f["block"].as_u64(), f["section"].as_u64(), f["chainage_m"].as_f64()), (Some(0), Some(2), Some(7.6)));
    assert!(f["reason"].as_str().unwrap().contains("the slice holds 0 points"), "{f}");
    assert_eq!(j["blocks"][0]["n_sections"], 5);
    let sections: Vec<u64> = j["sections"].as_array().unwrap().iter().map(|s| s["section"].as_u64().unwrap()).collect();
    assert_eq!(sections, vec![0, 1, 3, 4, 5]);
    let csv = std::fs::read_to_string(out.join("sections.csv")).unwrap();
    assert_eq!(csv.lines().count(), 6);
}

#[test]
fn fit_ellipse_reproduces_gander_golub_strebel() {
    let tmp = tempfile::tempdir().unwrap();
    let f = tmp.path().join("ggs.csv");
    std::fs::write(&f, "x,y\n1,7\n2,6\n5,8\n7,7\n9,5\n3,7\n6,2\n8,4\n").unwrap();
    let (code, out, err) = run(&["fit-ellipse", f.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    let j: serde_json::Value = serde_json::from_str(&out).unwrap();
    let g = |k: &str| j[k].as_f64().unwrap();
    assert!((g("x0_m") - 2.6996).abs() < 1e-3 && (g("y0_m") - 3.8160).abs() < 1e-3);
    assert!(
        (g("a_m") - 6.5187).abs() < 1e-3 && (g("b_m") - 3.0319).abs() < 1e-3 && (g("phi_rad") - 0.3596).abs() < 1e-3
    );
    assert_eq!(j["n_points"], 8);
    std::fs::write(&f, "x,y\n1,1\n2,2\n3,3\n4,4\n5,5\n6,6\n").unwrap();
    assert_bad(&["fit-ellipse", f.to_str().unwrap()], &["ggs.csv", "collinear"]);
}

/// A vertical section of the test tunnel in world coordinates (axis heading
/// north-east), as an XYZ file in `dir`.
fn world_section_file(dir: &std::path::Path) -> std::path::PathBuf {
    let f = dir.join("section.xyz");
    let t = tunnel();
    let mut s = String::new();
    for k in 0..400 {
        let ang = -0.3 + k as f64 * (std::f64::consts::PI + 0.6) / 400.0;
        let (q, _) = t.lining_point(5.0, ang);
        let w = t.to_world(q[0], 5.0, q[1]);
        s.push_str(&format!("{:.5} {:.5} {:.5}\n", w[0], w[1], w[2]));
    }
    std::fs::write(&f, s).unwrap();
    f
}

#[test]
fn fit_ellipse_of_a_world_section_polyline_gives_world_centre() {
    let tmp = tempfile::tempdir().unwrap();
    let f = world_section_file(tmp.path());
    let t = tunnel();
    let (code, out, err) = run(&["fit-ellipse", f.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    let j: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert!((j["a_m"].as_f64().unwrap() - 5.113).abs() < 1e-3, "{out}");
    assert!((j["b_m"].as_f64().unwrap() - 5.168).abs() < 1e-3, "{out}");
    let c = t.to_world(0.0, 5.0, 0.0);
    for k in 0..3 {
        assert!((j["center_world"][k].as_f64().unwrap() - c[k]).abs() < 1e-3, "{out}");
    }
}

/// Regression (2daf742): `--sector FROM,TO` once swallowed the next argument.
#[test]
fn fit_ellipse_sector_from_to_no_longer_swallows_the_next_argument() {
    let tmp = tempfile::tempdir().unwrap();
    let f = world_section_file(tmp.path());
    let (code, out, err) = run(&["fit-ellipse", "--sector=-30,210", f.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    let j: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert!((j["a_m"].as_f64().unwrap() - 5.113).abs() < 1e-3, "{out}");
    assert_bad(&["fit-ellipse", "--sector=10", f.to_str().unwrap()], &["--sector needs FROM,TO"]);
}

#[test]
fn sor_removes_isolated_points() {
    let tmp = tempfile::tempdir().unwrap();
    let f = tmp.path().join("in.xyz");
    let mut s = String::new();
    for i in 0..50 {
        for j in 0..50 {
            s.push_str(&format!("{} {} 0\n", i as f64 * 0.01, j as f64 * 0.01));
        }
    }
    s.push_str("10 10 10\n-5 3 2\n");
    std::fs::write(&f, s).unwrap();
    let o = tmp.path().join("out.las");
    let (code, out, err) = run(&["sor", f.to_str().unwrap(), o.to_str().unwrap(), "--k", "6", "--sigma", "1"]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("of 2502 points"), "{out}");
    let c = tunnelrecon_cloud::read_all(&o).unwrap();
    assert!(c.len() < 2502 && c.len() > 2300);
    assert!(c.x.iter().all(|x| *x < 1.0 && *x >= 0.0));
    assert_bad(&["sor", "missing.laz", o.to_str().unwrap()], &["missing.laz"]);
}
