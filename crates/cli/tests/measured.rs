//! The measured lining model end to end on the twin's masonry lining (a
//! crown rising 0.45 m over the survey, bulges, a niche, a lay-by; the best
//! ellipse is 70-140 mm rms off it), against the truth: the lining curves,
//! the check pixels, and the paper's ellipse model on the same survey.

// test helpers outside #[test] functions: a panic is a failed test
#![allow(clippy::unwrap_used)]

mod common;

use common::run;
use std::path::Path;
use tunnelrecon_geometry::stats::percentile;
use tunnelrecon_survey::records::RunDir;
use tunnelrecon_twin_check::{calibration_accuracy, lining_accuracy};

fn pooled(run_dir: &Path, truth: &Path) -> (f64, f64) {
    let errs: Vec<f64> =
        calibration_accuracy(run_dir, truth).unwrap().into_iter().flat_map(|a| a.map_errors_m).collect();
    assert!(errs.len() >= 20, "{} check pixels", errs.len());
    (percentile(&errs, 50.0).unwrap(), percentile(&errs, 95.0).unwrap())
}

#[test]
fn the_measured_lining_carries_the_pixels_of_a_masonry_tunnel() {
    let d = std::env::temp_dir().join(format!("tr-measured-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    let sim = d.join("sim");
    let (code, _, err) = run(&["-q", "simulate", "--lining", "masonry", "--out", sim.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    let truth = sim.join("truth/truth.json");
    let toml = std::fs::read_to_string(sim.join("survey.toml")).unwrap();
    assert!(toml.contains("model = \"ellipse\""));
    let measured = sim.join("survey-measured.toml");
    std::fs::write(&measured, toml.replace("model = \"ellipse\"", "model = \"measured\"")).unwrap();

    let out = d.join("run-measured");
    let (code, _, err) = run(&["-q", "run", measured.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    let p = RunDir::new(&out).load_profile().unwrap();
    assert_eq!((p.model.as_str(), p.section_spacing_m), ("measured", Some(0.5)));
    // a curve every 0.5 m over both 20 m blocks (a few may be left out, with reasons)
    assert!(p.lining.len() >= 76, "{} curves, failed: {:?}", p.lining.len(), p.failed_lining);
    assert!(p.lining.windows(2).all(|w| w[0].block < w[1].block || w[0].chainage_m < w[1].chainage_m));
    let l = lining_accuracy(&out, &truth).unwrap().unwrap();
    println!(
        "lining curves vs truth: median {:.2} mm, p95 {:.2} mm, max {:.1} mm",
        l.median_m * 1e3,
        l.p95_m * 1e3,
        l.max_m * 1e3
    );
    // issue 14: within 3 mm median / 8 mm p95 of the true surface
    assert!(
        l.median_m < 0.003 && l.p95_m < 0.008,
        "lining median {:.2} mm, p95 {:.2} mm",
        l.median_m * 1e3,
        l.p95_m * 1e3
    );
    let (m_med, m_p95) = pooled(&out, &truth);
    println!("measured model, check pixels vs truth: median {:.2} mm, p95 {:.2} mm", m_med * 1e3, m_p95 * 1e3);
    assert!(m_med < 0.005 && m_p95 < 0.012, "median {:.2} mm, p95 {:.2} mm", m_med * 1e3, m_p95 * 1e3);
    // clouds and the comparison are built; the developed ortho is not (yet) for this model
    assert!(out.join("clouds/block-00.laz").is_file() && out.join("compare/block-00.json").is_file());
    assert!(!out.join("ortho").join("block-00.tif").exists());

    // the paper's ellipse model on the same survey: its calibration is
    // refused (a target's residual over 50 mm: since the left kerb stands
    // against the left wall, into the niche, seed 1's is 116 mm; 30.6 mm
    // median check pixels before) or its check pixels are far worse
    let out_e = d.join("run-ellipse");
    let (code, _, err) =
        run(&["-q", "run", sim.join("survey.toml").to_str().unwrap(), "--out", out_e.to_str().unwrap()]);
    if code == 0 {
        let (e_med, e_p95) = pooled(&out_e, &truth);
        println!("ellipse model, check pixels vs truth: median {:.2} mm, p95 {:.2} mm", e_med * 1e3, e_p95 * 1e3);
        assert!(e_med > 3.0 * m_med, "the ellipse model is only {:.1} mm off", e_med * 1e3);
    } else {
        println!("ellipse model: {}", err.trim());
        assert!(code == 2 && err.contains("above the threshold"), "{err}");
    }
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn a_profile_scanner_cloud_carries_them_as_well() {
    // planar profiles every 0.5 m in whole millimetres, as real profile scanners give
    let d = std::env::temp_dir().join(format!("tr-measured-scanner-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    let sim = d.join("sim");
    let args = ["-q", "simulate", "--lining", "masonry", "--scanner", "profile", "--out", sim.to_str().unwrap()];
    let (code, _, err) = run(&args);
    assert_eq!(code, 0, "{err}");
    let truth = sim.join("truth/truth.json");
    let toml = std::fs::read_to_string(sim.join("survey.toml")).unwrap();
    let measured = sim.join("survey-measured.toml");
    std::fs::write(&measured, toml.replace("model = \"ellipse\"", "model = \"measured\"")).unwrap();
    let out = d.join("run");
    let (code, _, err) = run(&["-q", "run", measured.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    let l = lining_accuracy(&out, &truth).unwrap().unwrap();
    println!("scanner: {} curves vs truth: median {:.2} mm, p95 {:.2} mm", l.curves, l.median_m * 1e3, l.p95_m * 1e3);
    assert!(l.curves >= 76 && l.median_m < 0.003 && l.p95_m < 0.008);
    let (med, p95) = pooled(&out, &truth);
    println!("scanner: check pixels vs truth: median {:.2} mm, p95 {:.2} mm", med * 1e3, p95 * 1e3);
    assert!(med < 0.005 && p95 < 0.012, "median {:.2} mm, p95 {:.2} mm", med * 1e3, p95 * 1e3);
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn the_measured_lining_carries_the_pixels_of_a_railway_horseshoe() {
    // the 3-centre railway horseshoe (65 mm rms off its best ellipse)
    let d = std::env::temp_dir().join(format!("tr-measured-p3-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    let sim = d.join("sim");
    let (code, _, err) = run(&["-q", "simulate", "--lining", "polycentric3", "--out", sim.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    let truth = sim.join("truth/truth.json");
    let toml = std::fs::read_to_string(sim.join("survey.toml")).unwrap();
    let measured = sim.join("survey-measured.toml");
    std::fs::write(&measured, toml.replace("model = \"ellipse\"", "model = \"measured\"")).unwrap();
    let out = d.join("run");
    let (code, _, err) = run(&["-q", "run", measured.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    let l = lining_accuracy(&out, &truth).unwrap().unwrap();
    println!("horseshoe: {} curves vs truth: median {:.2} mm, p95 {:.2} mm", l.curves, l.median_m * 1e3, l.p95_m * 1e3);
    assert!(l.curves >= 76 && l.median_m < 0.003 && l.p95_m < 0.008);
    let (med, p95) = pooled(&out, &truth);
    println!("horseshoe: check pixels vs truth: median {:.2} mm, p95 {:.2} mm", med * 1e3, p95 * 1e3);
    assert!(med < 0.005 && p95 < 0.012, "median {:.2} mm, p95 {:.2} mm", med * 1e3, p95 * 1e3);
    // the paper's ellipse model on the same survey: its calibration is refused
    // (a fitness over 50 mm) or its check pixels are far worse
    let out_e = d.join("run-ellipse");
    let (code, _, err) =
        run(&["-q", "run", sim.join("survey.toml").to_str().unwrap(), "--out", out_e.to_str().unwrap()]);
    if code == 0 {
        let (e_med, _) = pooled(&out_e, &truth);
        println!("horseshoe, ellipse model: check pixels median {:.2} mm", e_med * 1e3);
        assert!(e_med > 2.0 * med, "the ellipse model is only {:.1} mm off", e_med * 1e3);
    } else {
        println!("horseshoe, ellipse model: {}", err.trim());
        assert_eq!(code, 2, "{err}");
    }
    let _ = std::fs::remove_dir_all(&d);
}
