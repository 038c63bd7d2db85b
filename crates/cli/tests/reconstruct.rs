//! `reconstruct` and `ortho` end to end: metric, stitched, readable outputs, and bad inputs named.

// test helpers outside #[test] functions: a panic is a failed test
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use common::{assert_bad, run, simulated_run};

#[test]
fn reconstruct_and_ortho_are_metric_stitched_and_readable() {
    let tmp = tempfile::tempdir().unwrap();
    let (sim, out) = simulated_run(tmp.path());
    let toml = sim.join("survey.toml");
    let t = toml.to_str().unwrap();
    let o = out.to_str().unwrap();
    // before calibration: the stage names what is missing
    assert_bad(&["reconstruct", t, "--out", o], &["sensors", "tunnelrecon calibrate"]);
    let (code, _, err) = run(&["-q", "calibrate", t, "--out", o]);
    assert_eq!(code, 0, "{err}");
    let (code, stdout, err) = run(&["reconstruct", t, "--out", o]);
    assert_eq!(code, 0, "{err}");
    assert!(stdout.contains("block 0:") && stdout.contains("3 seams"), "{stdout}");
    // every pixel of an image, with its extra bytes
    let c = tunnelrecon_cloud::read_all(&out.join("clouds/lw-cam01-b00.laz")).unwrap();
    assert_eq!(c.len(), 2048 * 3000);
    let r = las::Reader::from_path(out.join("clouds/lw-cam01-b00.laz")).unwrap();
    assert_eq!(r.header().point_format().extra_bytes, 6);
    // the block cloud: every arc position from one image only
    let seams: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("clouds/block-00-seams.json")).unwrap()).unwrap();
    let iv = seams["intervals"].as_array().unwrap();
    assert_eq!(iv.len(), 4);
    for w in iv.windows(2) {
        assert!(
            (w[0]["arc_to_m"].as_f64().unwrap() - w[1]["arc_from_m"].as_f64().unwrap()).abs() < 1e-9,
            "intervals must abut without overlap"
        );
    }
    let block = las::Reader::from_path(out.join("clouds/block-00.laz")).unwrap();
    let n_block = block.header().number_of_points();
    assert_eq!(n_block, seams["points"].as_u64().unwrap());
    assert!(n_block < 4 * 2048 * 3000 && n_block > 2 * 2048 * 3000, "{n_block}");
    // the ortho
    let (code, _, err) = run(&["-q", "ortho", t, "--out", o]);
    assert_eq!(code, 0, "{err}");
    let side: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("ortho/block-00.json")).unwrap()).unwrap();
    for k in ["resolution_m", "chainage_origin_m", "arc_origin_m"] {
        assert!(side[k].is_f64(), "{k}");
    }
    assert!(out.join("ortho/block-00-preview.png").is_file());
    let img = tunnelrecon_raster::read_tiff(&out.join("ortho/block-00.tif")).unwrap();
    assert_eq!(
        (img.width, img.height),
        (side["width_px"].as_u64().unwrap() as u32, side["height_px"].as_u64().unwrap() as u32)
    );
    // the 20 cm square, measured in the ortho along both axes
    let (side_c, side_s) = tunnelrecon_twin_check::ortho_square(&out, &sim.join("truth/truth.json"), 0).unwrap();
    eprintln!(
        "square in the ortho: {:.2} mm along the chainage, {:.2} mm along the lining",
        side_c * 1e3,
        side_s * 1e3
    );
    assert!((side_c - 0.2).abs() < 0.002, "square along the chainage {:.2} mm", side_c * 1e3);
    assert!((side_s - 0.2).abs() < 0.002, "square along the lining {:.2} mm", side_s * 1e3);
    // measure on an image: the simulated cracks' true pixels
    let truth: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(sim.join("truth/truth.json")).unwrap()).unwrap();
    let meas = tmp.path().join("meas");
    let px = sim.join("truth/pixels/lw-cam01-b00.csv");
    let (code, stdout, err) = run(&[
        "measure",
        "--run",
        o,
        "--image",
        "lw-cam01-b00",
        "--pixels",
        px.to_str().unwrap(),
        "--out",
        meas.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(stdout.contains("L0-5"), "{stdout}");
    let pl = std::fs::read_to_string(meas.join("polylines.csv")).unwrap();
    assert!(pl.starts_with("polyline,n_vertices,length_m,width_mean_mm,width_std_mm"), "{pl}");
    let mut n_cracks = 0;
    for l in pl.lines().skip(1) {
        let f: Vec<&str> = l.split(',').collect();
        let t = truth["cracks"].as_array().unwrap().iter().find(|c| c["id"] == f[0]).unwrap();
        let (len, w, fp): (f64, f64, f64) = (f[2].parse().unwrap(), f[3].parse().unwrap(), f[5].parse().unwrap());
        let (tl, tw) = (t["length_3d_m"].as_f64().unwrap(), t["width_mm"].as_f64().unwrap());
        eprintln!("small preset {}: width {w} mm (true {tw}, footprint {fp} mm), length {len} m (true {tl:.4})", f[0]);
        assert!((len - tl).abs() < 0.01 * tl, "{l}");
        // 2 mm footprints here: widths of 1.5 footprints and more are resolved
        if tw >= 1.5 * fp {
            assert!((w - tw).abs() <= 0.3, "{l}");
        }
        n_cracks += 1;
    }
    assert_eq!(n_cracks, 6);
    let pts = std::fs::read_to_string(meas.join("points.csv")).unwrap();
    assert!(pts.starts_with("id,image_row,image_col,polyline,x,y,z\n") && pts.lines().count() == 1 + 6 * 21);
    let gj: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(meas.join("polylines.geojson")).unwrap()).unwrap();
    assert_eq!(gj["features"][0]["geometry"]["type"], "LineString");
    assert_eq!(gj["features"][0]["geometry"]["coordinates"][0].as_array().unwrap().len(), 3);
    let ply = std::fs::read_to_string(meas.join("polylines.ply")).unwrap();
    assert!(ply.contains("element vertex 126") && ply.contains("element edge 120"));
    // measure on the ortho: the square's true corners, through the ortho's geometry
    let g: tunnelrecon_recon::ortho::OrthoGeometry = serde_json::from_value(side.clone()).unwrap();
    let mut csv = String::from("id,image_row,image_col,polyline\n");
    for (j, c) in truth["squares"][0]["corners_world"].as_array().unwrap().iter().enumerate() {
        let w: Vec<f64> = c.as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
        let (r, col) = g.world_to_pixel([w[0], w[1], w[2]]);
        csv.push_str(&format!("c{j},{r},{col},sq\n"));
    }
    let sq = tmp.path().join("square.csv");
    std::fs::write(&sq, csv).unwrap();
    let meas_o = tmp.path().join("meas-ortho");
    let (code, stdout, err) = run(&[
        "measure",
        "--run",
        o,
        "--ortho",
        "0",
        "--pixels",
        sq.to_str().unwrap(),
        "--square",
        "sq",
        "--out",
        meas_o.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    let sqs = std::fs::read_to_string(meas_o.join("squares.csv")).unwrap();
    let f: Vec<f64> = sqs.lines().nth(1).unwrap().split(',').skip(1).map(|v| v.parse().unwrap()).collect();
    eprintln!("square on the ortho: {stdout}");
    for v in &f[..4] {
        assert!((v - 200.0).abs() < 2.0, "{sqs}");
    }
    for v in &f[4..] {
        assert!((v - 282.843).abs() < 2.0, "{sqs}");
    }
    // bad inputs, each named
    let bad = |name: &str, text: &str| {
        let p = tmp.path().join(name);
        std::fs::write(&p, text).unwrap();
        p
    };
    let m_out = tmp.path().join("meas-bad");
    let mo = m_out.to_str().unwrap();
    let p1 = bad("cols.csv", "id,image_row,image_col,colour\na,1,2,red\n");
    assert_bad(
        &["measure", "--run", o, "--image", "lw-cam01-b00", "--pixels", p1.to_str().unwrap(), "--out", mo],
        &["cols.csv", "line 1", "unknown column `colour`", "id,image_row,image_col"],
    );
    let p2 = bad("outside.csv", "id,image_row,image_col\na,10,20\nb,5000,20\n");
    assert_bad(
        &["measure", "--run", o, "--image", "lw-cam01-b00", "--pixels", p2.to_str().unwrap(), "--out", mo],
        &["outside.csv", "line 3", "outside the image", "2048 rows x 3000 columns"],
    );
    assert_bad(
        &["measure", "--run", o, "--image", "nope-b00", "--pixels", p2.to_str().unwrap(), "--out", mo],
        &["nope-b00", "not in the run", "lw-cam01-b00"],
    );
    let empty_run = tmp.path().join("empty-run");
    std::fs::create_dir_all(&empty_run).unwrap();
    assert_bad(
        &[
            "measure",
            "--run",
            empty_run.to_str().unwrap(),
            "--image",
            "lw-cam01-b00",
            "--pixels",
            p2.to_str().unwrap(),
            "--out",
            mo,
        ],
        &["calibrate stage has not run"],
    );
    assert_bad(
        &[
            "measure",
            "--run",
            empty_run.to_str().unwrap(),
            "--ortho",
            "0",
            "--pixels",
            p2.to_str().unwrap(),
            "--out",
            mo,
        ],
        &["ortho stage has not run"],
    );
    let p3 = bad("tri.csv", "id,image_row,image_col,polyline\na,10,20,t\nb,20,20,t\nc,20,30,t\n");
    assert_bad(
        &[
            "measure",
            "--run",
            o,
            "--image",
            "lw-cam01-b00",
            "--pixels",
            p3.to_str().unwrap(),
            "--square",
            "t",
            "--out",
            mo,
        ],
        &["tri.csv", "3 corners", "expected 4"],
    );
    assert!(!m_out.exists(), "nothing written on bad input");
    // texture continuity across every seam: both images, resampled on the same
    // ortho row just below the seam, agree (correlation along the chainage)
    for seam in side["seams"].as_array().unwrap() {
        let row = seam["row"].as_f64().unwrap();
        let a: Vec<f64> = (0..img.width).step_by(3).map(|c| img.get((row - 12.0) as u32, c) as f64).collect();
        let b: Vec<f64> = (0..img.width).step_by(3).map(|c| img.get((row + 12.0) as u32, c) as f64).collect();
        let corr = spearman(&a, &b);
        eprintln!("seam at row {row:.0}: texture rank correlation across it {corr:.3}");
        // 24 mm apart on the lining, the texture (octaves down to 6 mm) still
        // correlates; rank correlation, so that a target's black disk in one
        // row and its white ring in the other do not dominate
        assert!(corr > 0.5, "seam at row {row}: correlation {corr}");
    }
}

fn spearman(a: &[f64], b: &[f64]) -> f64 {
    let rank = |v: &[f64]| {
        let mut idx: Vec<usize> = (0..v.len()).collect();
        idx.sort_by(|&x, &y| v[x].total_cmp(&v[y]));
        let mut r = vec![0.0; v.len()];
        for (k, &i) in idx.iter().enumerate() {
            r[i] = k as f64;
        }
        r
    };
    pearson(&rank(a), &rank(b))
}

fn pearson(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len() as f64;
    let (ma, mb) = (a.iter().sum::<f64>() / n, b.iter().sum::<f64>() / n);
    let cov: f64 = a.iter().zip(b).map(|(x, y)| (x - ma) * (y - mb)).sum();
    let va: f64 = a.iter().map(|x| (x - ma).powi(2)).sum();
    let vb: f64 = b.iter().map(|y| (y - mb).powi(2)).sum();
    cov / (va * vb).sqrt()
}

#[test]
fn reconstruct_bad_inputs_are_named() {
    let tmp = tempfile::tempdir().unwrap();
    let (sim, out) = simulated_run(tmp.path());
    let toml = sim.join("survey.toml");
    let (t, o) = (toml.to_str().unwrap(), out.to_str().unwrap());
    let (code, _, err) = run(&["-q", "calibrate", t, "--out", o]);
    assert_eq!(code, 0, "{err}");
    let img = "lw-cam01-b00";
    // a truncated TIFF
    let tif = sim.join(format!("images/{img}.tif"));
    let bytes = std::fs::read(&tif).unwrap();
    std::fs::write(&tif, &bytes[..bytes.len() / 2]).unwrap();
    assert_bad(&["reconstruct", t, "--out", o, "--image", img], &[&format!("{img}.tif")]);
    assert!(!out.join(format!("clouds/{img}.laz")).exists(), "no cloud for an unreadable image");
    // a colour TIFF
    {
        let f = std::fs::File::create(&tif).unwrap();
        let mut enc = tiff::encoder::TiffEncoder::new(f).unwrap();
        enc.write_image::<tiff::encoder::colortype::RGB8>(3000, 2048, &vec![100u8; 3000 * 2048 * 3]).unwrap();
    }
    assert_bad(&["reconstruct", t, "--out", o, "--image", img], &[&format!("{img}.tif"), "grayscale"]);
    std::fs::write(&tif, &bytes).unwrap();
    // a sensor that cannot see the lining: moved outside the profile
    let sp = out.join(format!("sensors/{img}.json"));
    let mut j: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&sp).unwrap()).unwrap();
    j["x_s_m"] = serde_json::json!(-9.0);
    std::fs::write(&sp, serde_json::to_string(&j).unwrap()).unwrap();
    assert_bad(&["reconstruct", t, "--out", o, "--image", img], &[img, "misses the profile"]);
    // a missing sensor file
    std::fs::remove_file(&sp).unwrap();
    assert_bad(&["reconstruct", t, "--out", o, "--image", img], &[&format!("sensors/{img}.json"), "calibrate"]);
    assert_bad(&["ortho", t, "--out", o], &[&format!("sensors/{img}.json")]);
}
