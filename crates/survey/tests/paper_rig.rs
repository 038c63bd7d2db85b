//! The paper's rig through the library stages (profile, calibrate, then the
//! sensors' pixel mapping and `measure`) against the twin's truth: numbers
//! only, so no process is spawned (it lived in the binary's tests before).

// test helpers outside #[test] functions: a panic is a failed test
#![allow(clippy::unwrap_used, clippy::expect_used)]

/// The paper's rig (6144 px x 7 um, 1 mm steps, Table 2 poses, 8 images),
/// shortened to 2.5 m of images so that it runs in a test: every check pixel
/// of the truth mapped to world against its true point.
#[test]
fn paper_rig_check_pixels_within_3_mm_median_10_mm_p95() {
    use tunnelrecon_sim::{Lining, Preset, Scenario};
    let tmp = tempfile::tempdir().unwrap();
    let sim = tmp.path().join("sim");
    let s = Scenario::preset(Preset::Paper, Lining::Ellipse, 2).with_lines(2500);
    tunnelrecon_sim::simulate(&s, &sim, &|_| {}).unwrap();
    let out = tmp.path().join("run");
    let survey = tunnelrecon_survey::Survey::load(&sim.join("survey.toml")).unwrap();
    tunnelrecon_survey::profile_stage::run(&survey, &out, None, &|_| {}).unwrap();
    tunnelrecon_survey::calibrate_stage::run(&survey, &out, None, false, &|_| {}).unwrap();
    let truth: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(sim.join("truth/truth.json")).unwrap()).unwrap();
    let mut errs = Vec::new();
    for c in truth["check_pixels"].as_array().unwrap() {
        let img = c["image"].as_str().unwrap();
        let sensor = tunnelrecon_survey::mapping::load_sensor(&out, img).unwrap();
        let p = sensor.pixel_to_world(c["image_row"].as_f64().unwrap(), c["image_col"].as_f64().unwrap()).unwrap();
        let w: Vec<f64> = c["world"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
        errs.push(((0..3).map(|k| (p[k] - w[k]).powi(2)).sum::<f64>()).sqrt());
    }
    errs.sort_by(f64::total_cmp);
    let (median, p95) = (errs[errs.len() / 2], errs[errs.len() * 95 / 100]);
    eprintln!(
        "paper rig, {} check pixels: median {:.2} mm, p95 {:.2} mm, max {:.2} mm",
        errs.len(),
        median * 1e3,
        p95 * 1e3,
        errs[errs.len() - 1] * 1e3
    );
    assert!(errs.len() > 500);
    assert!(median <= 0.003, "median {:.2} mm", median * 1e3);
    assert!(p95 <= 0.010, "p95 {:.2} mm", p95 * 1e3);

    // measurements on the same rig (issue 7): cracks of known widths in
    // both orientations, their lengths, the gauge, the square
    let images: Vec<String> = survey.images.iter().map(|i| i.id.clone()).collect();
    let acc = measure_at_true_pixels(&sim, &out, &images);
    for c in &acc.cracks {
        eprintln!(
            "{} crack {}: true {} mm, measured {:.2} mm (footprint {:.2} mm); length {:.4} m vs {:.4} m",
            c.image, c.id, c.true_width_mm, c.width_mm, c.footprint_mm, c.length_m, c.true_length_m
        );
        assert!((c.length_m - c.true_length_m).abs() <= 0.01 * c.true_length_m, "{c:?}");
        // the paper rig's footprint across a crack is 0.6-1.1 mm
        if c.true_width_mm >= 1.0 {
            assert!((c.width_mm - c.true_width_mm).abs() <= 0.3, "{c:?}");
        }
    }
    assert!(acc.cracks.iter().filter(|c| c.true_width_mm >= 1.0).count() >= 30, "{}", acc.cracks.len());
    for q in &acc.squares {
        let (id, sides, diags) = (&q.image, &q.sides_m, &q.diagonals_m);
        eprintln!("{id} square: sides {:?} mm, diagonals {:?} mm", sides.map(|v| v * 1e3), diags.map(|v| v * 1e3));
        assert!(sides.iter().all(|v| (v - 0.2).abs() < 0.002), "{sides:?}");
        assert!(diags.iter().all(|v| (v - 0.2 * 2f64.sqrt()).abs() < 0.002), "{diags:?}");
    }
    assert!(!acc.squares.is_empty());
    for g in &acc.gauge {
        eprintln!(
            "{} gauge bar {} mm: measured {:.2} mm (footprint {:.2} mm)",
            g.image, g.true_width_mm, g.width_mm, g.footprint_mm
        );
    }
    let reliable = acc.smallest_reliable_bar_mm(0.3);
    eprintln!("smallest reliably measured gauge bar: {reliable:?} mm");
    assert!(reliable.is_some_and(|w| w <= 1.6), "the paper measures the 1.6 mm bar to 0.1-0.3 mm");
}

/// `measure` on every image of a simulated run at its features' true
/// pixels (as `demo` does), against the truth.
fn measure_at_true_pixels(
    sim: &std::path::Path,
    run_dir: &std::path::Path,
    images: &[String],
) -> tunnelrecon_twin_check::MeasureAccuracy {
    use tunnelrecon_survey::measure_stage::{run, Request, Target};
    let mut measured = Vec::new();
    for t in tunnelrecon_twin_check::truth_pixels(sim, images).unwrap() {
        let out = run_dir.join("measure").join(&t.image);
        let req = Request {
            run_dir: run_dir.to_path_buf(),
            target: Target::Image(t.image.clone()),
            pixels: t.pixels,
            out: out.clone(),
            squares: t.squares,
            contrast: None,
        };
        run(&req).unwrap();
        let rec = tunnelrecon_survey::records::read_json(&out.join("polylines.geojson"), "polylines.geojson").unwrap();
        measured.push((t.image, rec));
    }
    let truth = tunnelrecon_twin_check::load_truth(&sim.join("truth/truth.json")).unwrap();
    tunnelrecon_twin_check::measure_accuracy(&truth, &measured)
}
