//! The measured lining model on the twin's masonry lining seen by a profile
//! scanner, with a portal (terrain beyond the lining for the last 6 m) and
//! clutter inside it (catenary wires on the centre line, a cable bundle on
//! the right wall, lamps under the vault), against the truth: no curve
//! beyond the portal (those sections reported), the lining curves and the
//! check pixels of the calibrated images (issue 14's numbers: curves within
//! 3 mm median / 8 mm p95, check pixels within 5 / 12 mm). The same with
//! the dense MLS cloud: there the terrain beyond the portal is fitted as
//! sections 40-55 m off the axis (a ~ 30 m), which turned the blocks' axes
//! until the profile stage left such sections out (their centres off the
//! robust line through the block's others).

// test helpers outside #[test] functions: a panic is a failed test
#![allow(clippy::unwrap_used)]

mod common;

use common::run;
use tunnelrecon_geometry::stats::percentile;
use tunnelrecon_survey::records::RunDir;
use tunnelrecon_twin_check::{calibration_accuracy, lining_accuracy, load_truth};

#[test]
fn the_measured_lining_through_a_portal_and_catenary() {
    portal_and_catenary("profile", 64);
}

#[test]
fn the_measured_lining_through_a_portal_and_catenary_dense_mls() {
    portal_and_catenary("mls", 60);
}

/// The masonry twin with a portal and clutter seen by `scanner`: at least
/// `min_curves` curves before the portal.
fn portal_and_catenary(scanner: &str, min_curves: usize) {
    let d = std::env::temp_dir().join(format!("tr-measured-portal-{scanner}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    let sim = d.join("sim");
    let args = [
        "-q",
        "simulate",
        "--lining",
        "masonry",
        "--scanner",
        scanner,
        "--portal",
        "--clutter",
        "catenary,cables,lamps",
        "--out",
        sim.to_str().unwrap(),
    ];
    let (code, _, err) = run(&args);
    assert_eq!(code, 0, "{err}");
    let truth_path = sim.join("truth/truth.json");
    let truth = load_truth(&truth_path).unwrap();
    let toml = std::fs::read_to_string(sim.join("survey.toml")).unwrap();
    let measured = sim.join("survey-measured.toml");
    std::fs::write(&measured, toml.replace("model = \"ellipse\"", "model = \"measured\"")).unwrap();
    let out = d.join("run");
    for stage in ["profile", "calibrate"] {
        let (code, _, err) = run(&["-q", stage, measured.to_str().unwrap(), "--out", out.to_str().unwrap()]);
        assert_eq!(code, 0, "{stage}: {err}");
    }
    let p = RunDir::new(&out).load_profile().unwrap();
    // the portal: the lining ends there, the terrain beyond is not lining
    let portal_m = truth.lining.as_ref().and_then(|l| l.clutter.portal_m).unwrap();
    let beyond: Vec<f64> = p.lining.iter().map(|c| c.chainage_m).filter(|&c| c > portal_m + 0.5).collect();
    println!(
        "{} curves, {} left out ({:?}); portal at {portal_m:.1} m; curves beyond it: {beyond:?}",
        p.lining.len(),
        p.failed_lining.len(),
        p.failed_lining
            .iter()
            .map(|f| (f.chainage_m, f.reason.chars().take(60).collect::<String>()))
            .collect::<Vec<_>>()
    );
    assert!(beyond.is_empty(), "curves beyond the portal at {portal_m} m: {beyond:?}");
    assert!(
        p.failed_lining.iter().filter(|f| f.chainage_m > portal_m + 0.5).count() >= 8,
        "the sections beyond the portal are reported"
    );
    assert!(p.lining.len() >= min_curves, "{} curves before the portal", p.lining.len());
    // no section fit beyond the portal carries the lining's axis
    for f in p.sections.iter().filter(|f| f.chainage_m > portal_m + 0.5) {
        assert!(
            f.a_m < 6.0 && f.b_m < 6.0,
            "a section beyond the portal: {} at {:.2} m, a {:.2} m",
            f.section,
            f.chainage_m,
            f.a_m
        );
    }
    let l = lining_accuracy(&out, &truth_path).unwrap().unwrap();
    println!(
        "lining curves vs truth: median {:.2} mm, p95 {:.2} mm, max {:.1} mm",
        l.median_m * 1e3,
        l.p95_m * 1e3,
        l.max_m * 1e3
    );
    // where the largest is. Dense MLS, seed 1: 560.1 mm at block 1, 32.50 m,
    // the left foot: the kerb's top against the wall (0.6 m wide) was no
    // floor (its two polar bins' surface points 0.28 m apart, short of
    // `floor_run_m`), so the curve ran along it from its edge, 0.56 m
    // inside the lining (fixed in the extractor's floor search:
    // `a_kerbs_top_against_the_wall_is_the_floor_though_it_spans_two_bins`).
    // The largest left are the chords bridging the lay-by's and the niche's
    // ceilings, seen edge-on from the axis, as in `--test measured`
    common::print_lining_max(&out, &truth_path);
    assert!(l.max_m < 0.2, "lining max {:.1} mm: more than the overhangs' chords", l.max_m * 1e3);
    let errs: Vec<f64> =
        calibration_accuracy(&out, &truth_path).unwrap().into_iter().flat_map(|a| a.map_errors_m).collect();
    assert!(errs.len() >= 20, "{} check pixels", errs.len());
    let (med, p95) = (percentile(&errs, 50.0).unwrap(), percentile(&errs, 95.0).unwrap());
    println!("check pixels vs truth: median {:.2} mm, p95 {:.2} mm", med * 1e3, p95 * 1e3);
    assert!(
        l.median_m < 0.003 && l.p95_m < 0.008,
        "lining median {:.2} mm, p95 {:.2} mm",
        l.median_m * 1e3,
        l.p95_m * 1e3
    );
    assert!(med < 0.005 && p95 < 0.012, "check pixels median {:.2} mm, p95 {:.2} mm", med * 1e3, p95 * 1e3);
    let _ = std::fs::remove_dir_all(&d);
}
