//! The measured lining model end to end on the twin's masonry lining (a
//! crown rising 0.45 m over the survey, bulges, a niche, a lay-by; the best
//! ellipse is 70-140 mm rms off it), against the truth: the lining curves,
//! the check pixels, and the paper's ellipse model on the same survey.

// test helpers outside #[test] functions: a panic is a failed test
#![allow(clippy::unwrap_used)]

mod common;

use common::run;
use std::path::{Path, PathBuf};
use tunnelrecon_geometry::stats::percentile;
use tunnelrecon_survey::records::RunDir;
use tunnelrecon_twin_check::{calibration_accuracy, lining_accuracy, load_truth, ortho_square_sides, seam_offsets};

fn pooled(run_dir: &Path, truth: &Path) -> (f64, f64) {
    let errs: Vec<f64> =
        calibration_accuracy(run_dir, truth).unwrap().into_iter().flat_map(|a| a.map_errors_m).collect();
    assert!(errs.len() >= 20, "{} check pixels", errs.len());
    (percentile(&errs, 50.0).unwrap(), percentile(&errs, 95.0).unwrap())
}

/// Simulate with `sim_args` into a fresh temporary folder named by `tag`,
/// run the survey with `model = "measured"`, and check its curves and check
/// pixels against issue 14's bounds (curves 3/8 mm, check pixels 5/12 mm,
/// median/p95): the folder, the simulated survey, its truth, the run.
fn measured_run(tag: &str, sim_args: &[&str]) -> (PathBuf, PathBuf, PathBuf, PathBuf) {
    let d = std::env::temp_dir().join(format!("tr-measured-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    let sim = d.join("sim");
    let (code, _, err) = run_cli(&["-q", "simulate"], &[sim_args, &["--out", sim.to_str().unwrap()]].concat());
    assert_eq!(code, 0, "{err}");
    let truth = sim.join("truth/truth.json");
    let toml = std::fs::read_to_string(sim.join("survey.toml")).unwrap();
    let measured = sim.join("survey-measured.toml");
    std::fs::write(&measured, toml.replace("model = \"ellipse\"", "model = \"measured\"")).unwrap();
    let out = d.join("run");
    let (code, _, err) = run(&["-q", "run", measured.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    let l = lining_accuracy(&out, &truth).unwrap().unwrap();
    println!("{tag}: {} curves vs truth: median {:.2} mm, p95 {:.2} mm", l.curves, l.median_m * 1e3, l.p95_m * 1e3);
    assert!(l.curves >= 76 && l.median_m < 0.003 && l.p95_m < 0.008);
    let (med, p95) = pooled(&out, &truth);
    println!("{tag}: check pixels vs truth: median {:.2} mm, p95 {:.2} mm", med * 1e3, p95 * 1e3);
    assert!(med < 0.005 && p95 < 0.012, "median {:.2} mm, p95 {:.2} mm", med * 1e3, p95 * 1e3);
    (d, sim, truth, out)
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
    // where the largest is. Issue 14, masonry seed 1: 789.4 mm at block 0,
    // 15.00 m, the left foot, the slab's two scan lines on either side of
    // the niche's mouth (15.0 m). Two faults: the niche's lowest metre of
    // back wall, oblique to the radius, had no lining points and was
    // extrapolated 0.29 m behind it (fixed in the extractor: 6.6 mm,
    // `a_niches_back_wall_oblique_to_the_radius_is_lining_down_to_its_floor`),
    // and the truth measured it in the section plane, at 14.984 m of the
    // truth's chainage, where the section has no niche and the wall is 0.5 m
    // in front (now the distance to the surface in 3D next to a niche's
    // ends: 16 mm, the curve's chainage from the mouth). Then the chords
    // bridging overhangs seen edge-on from the axis (the lay-by's ceiling,
    // 1 m wide, at 23.5-30.5 m; the niche's ceiling), up to 172.5 mm: now
    // followed along their faces (`an_overhangs_ceiling_is_followed_not_bridged_by_a_chord`)
    common::print_lining_max(&out, &truth);
    // issue 14: within 3 mm median / 8 mm p95 of the true surface; and no
    // vertex more than 5 cm off (39.6 mm now, in the lay-by's taper; 172.5
    // mm with the chords, 789 mm before)
    assert!(
        l.median_m < 0.003 && l.p95_m < 0.008 && l.max_m < 0.05,
        "lining median {:.2} mm, p95 {:.2} mm, max {:.1} mm",
        l.median_m * 1e3,
        l.p95_m * 1e3,
        l.max_m * 1e3
    );
    let (m_med, m_p95) = pooled(&out, &truth);
    println!("measured model, check pixels vs truth: median {:.2} mm, p95 {:.2} mm", m_med * 1e3, m_p95 * 1e3);
    assert!(m_med < 0.005 && m_p95 < 0.012, "median {:.2} mm, p95 {:.2} mm", m_med * 1e3, m_p95 * 1e3);
    assert!(out.join("clouds/block-00.laz").is_file() && out.join("compare/block-00.json").is_file());
    developed_ortho_on_the_lofted_lining(&out, &truth, &d);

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
    let (d, _, truth, out) = measured_run("scanner", &["--lining", "masonry", "--scanner", "profile"]);
    // and its developed orthophoto as on the dense cloud
    developed_ortho_on_the_lofted_lining(&out, &truth, &d);
    let _ = std::fs::remove_dir_all(&d);
}

/// The developed orthophoto of the measured lining against the truth: the
/// 20 cm square found in its pixels, measured in 3D; `measure` on it at the
/// square's true corners; the seams' misregistration at the true points;
/// the TIFF through the crate's reader and tifffile.
fn developed_ortho_on_the_lofted_lining(out: &Path, truth: &Path, tmp: &Path) {
    let run = RunDir::new(out);
    let rec = run.load_ortho(0).unwrap();
    // a lofted ortho names its lining
    let lining = rec.lining.as_ref().unwrap();
    assert_eq!(lining.surface, "lofted");
    println!(
        "ortho block 0: {} x {} px, covered {:.2}, curves {:.3}..{:.3} m long, left foot u {:.3}..{:.3} m, chainage scale <= {:.6}",
        rec.width_px,
        rec.height_px,
        rec.covered_fraction,
        lining.extent.curve_length_min_m,
        lining.extent.curve_length_max_m,
        lining.extent.left_foot_arc_m[0],
        lining.extent.left_foot_arc_m[1],
        lining.extent.chainage_scale_max
    );
    // the square from the ortho's pixels (its dark run's sub-pixel edges), in 3D through the lofted lining
    let sq = ortho_square_sides(out, truth, 0).unwrap();
    println!(
        "ortho square: developed {:.2} / {:.2} mm, 3D {:.2} / {:.2} mm (along the tunnel / the lining)",
        sq.developed_m[0] * 1e3,
        sq.developed_m[1] * 1e3,
        sq.world_m[0] * 1e3,
        sq.world_m[1] * 1e3
    );
    for v in sq.world_m.iter().chain(&sq.developed_m) {
        assert!((v - 0.2).abs() < 0.002, "{sq:?}");
    }
    // measure on the ortho at the square's true corners (their ortho pixels through the lofted geometry)
    let g = run.ortho_surface(0).unwrap();
    let t = load_truth(truth).unwrap();
    let mut csv = String::from("id,image_row,image_col,polyline\n");
    for (j, w) in t.squares[0].corners_world.iter().enumerate() {
        let (r, c) = g.world_to_pixel(*w).unwrap();
        csv.push_str(&format!("c{j},{r},{c},sq\n"));
    }
    let px = tmp.join("square.csv");
    std::fs::write(&px, csv).unwrap();
    let meas = tmp.join("meas-ortho");
    let args = ["-q", "measure", "--run", out.to_str().unwrap(), "--ortho", "0", "--pixels", px.to_str().unwrap()];
    let (code, _, err) = run_cli(&args, &["--square", "sq", "--out", meas.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    let sqs = std::fs::read_to_string(meas.join("squares.csv")).unwrap();
    let f: Vec<f64> = sqs.lines().nth(1).unwrap().split(',').skip(1).map(|v| v.parse().unwrap()).collect();
    println!("measure on the ortho at the true corners: sides {:?} mm", &f[..4]);
    for v in &f[..4] {
        assert!((v - 200.0).abs() < 2.0, "{sqs}");
    }
    // the seams follow the footprints along the track, and the two images agree at the true points
    let seams = run.load_seams(0).unwrap();
    assert!(seams.along_chainage.len() >= 20, "{} knots", seams.along_chainage.len());
    let arcs: Vec<f64> = seams.along_chainage.iter().filter_map(|k| k.seams.first().map(|s| s.arc_m)).collect();
    let spread =
        arcs.iter().cloned().fold(f64::NEG_INFINITY, f64::max) - arcs.iter().cloned().fold(f64::INFINITY, f64::min);
    println!("first seam: developed arc moves {:.1} mm over {} knots", spread * 1e3, arcs.len());
    let offs = seam_offsets(out, truth, 0).unwrap();
    assert!(offs.len() >= 20, "{} seam samples", offs.len());
    let o: Vec<f64> = offs.iter().map(|s| s.offset_m).collect();
    let e: Vec<f64> = offs.iter().flat_map(|s| s.errors_m).collect();
    let (o_med, o_p95) = (percentile(&o, 50.0).unwrap(), percentile(&o, 95.0).unwrap());
    let (e_med, e_p95) = (percentile(&e, 50.0).unwrap(), percentile(&e, 95.0).unwrap());
    println!(
        "seams: {} samples, offset of the two images median {:.1} mm, p95 {:.1} mm; each image's error there median {:.1} mm, p95 {:.1} mm",
        offs.len(),
        o_med * 1e3,
        o_p95 * 1e3,
        e_med * 1e3,
        e_p95 * 1e3
    );
    // the ortho samples, in each image, the pixel whose own 3-D cast lands on the seam's point
    let worst = offs.iter().flat_map(|s| s.round_trip_m).fold(0.0, f64::max);
    assert!(worst < 1e-6, "a seam pixel's forward cast is {worst} m from its ortho point");
    let cal = calibration_accuracy(out, truth).unwrap();
    for c in &cal {
        let here: Vec<f64> = offs
            .iter()
            .flat_map(|s| [(&s.below, s.errors_m[0]), (&s.above, s.errors_m[1])])
            .filter(|(id, _)| **id == c.image)
            .map(|x| x.1)
            .collect();
        if let Some(med) = percentile(&here, 50.0) {
            println!(
                "  {}: at {} seam samples median {:.1} mm from the truth (its check pixels: median {:.1}, p95 {:.1} mm)",
                c.image,
                here.len(),
                med * 1e3,
                c.map_median_m * 1e3,
                c.map_p95_m * 1e3
            );
        }
    }
    // two images are at most twice the check-pixel p95 bound (12 mm) apart
    assert!(o_p95 < 2.0 * 0.012, "seam offset p95 {:.1} mm", o_p95 * 1e3);
    // the TIFF: the crate's reader, and tifffile where python has it
    let img = tunnelrecon_raster::read_tiff(&run.ortho_tif(0)).unwrap();
    assert_eq!((img.width, img.height, u32::from(img.bits)), (rec.width_px, rec.height_px, rec.bit_depth));
    let covered = img.data.iter().filter(|&&v| v > 0).count() as f64 / img.data.len() as f64;
    assert!((covered - rec.covered_fraction).abs() < 1e-9, "{covered} vs {}", rec.covered_fraction);
    let py = std::process::Command::new("python3")
        .args(["-c", "import sys, tifffile; a = tifffile.imread(sys.argv[1]); print(a.shape[0], a.shape[1], a.dtype.itemsize * 8, int((a > 0).sum()))"])
        .arg(run.ortho_tif(0))
        .output();
    match py {
        Ok(o) if o.status.success() => {
            let v: Vec<u64> =
                String::from_utf8_lossy(&o.stdout).split_whitespace().map(|x| x.parse().unwrap()).collect();
            let nonzero = img.data.iter().filter(|&&x| x > 0).count() as u64;
            assert_eq!(v, [rec.height_px as u64, rec.width_px as u64, rec.bit_depth as u64, nonzero]);
            println!("tifffile reads the ortho: {v:?}");
        }
        _ => println!("tifffile not available: the crate's reader only"),
    }
}

fn run_cli(a: &[&str], b: &[&str]) -> (i32, String, String) {
    let all: Vec<&str> = a.iter().chain(b).copied().collect();
    run(&all)
}

#[test]
fn the_measured_lining_carries_the_pixels_of_a_railway_horseshoe() {
    // the 3-centre railway horseshoe (65 mm rms off its best ellipse)
    let (d, sim, truth, _) = measured_run("horseshoe", &["--lining", "polycentric3"]);
    let (med, p95) = pooled(&d.join("run"), &truth);
    // the paper's ellipse model on the same survey: its calibration is refused
    // (a fitness over 50 mm) or its check pixels are worse
    let out_e = d.join("run-ellipse");
    let (code, _, err) =
        run(&["-q", "run", sim.join("survey.toml").to_str().unwrap(), "--out", out_e.to_str().unwrap()]);
    if code == 0 {
        let (e_med, e_p95) = pooled(&out_e, &truth);
        println!("horseshoe, ellipse model: check pixels median {:.2} mm, p95 {:.2} mm", e_med * 1e3, e_p95 * 1e3);
        assert!(e_med > med && e_p95 > p95, "the ellipse model is only {:.1} / {:.1} mm off", e_med * 1e3, e_p95 * 1e3);
    } else {
        println!("horseshoe, ellipse model: {}", err.trim());
        assert_eq!(code, 2, "{err}");
    }
    let _ = std::fs::remove_dir_all(&d);
}
