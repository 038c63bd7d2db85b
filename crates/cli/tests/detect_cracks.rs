//! `tunnelrecon detect-cracks` end to end on a seeded synthetic lining
//! (cracks, two joints, a stain): the outputs' shape and what they say
//! against the truth, from a 16-bit TIFF, an 8-bit PNG and JPEGs (grey and
//! colour); and bad input.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use common::{assert_bad, run};
use std::path::Path;
use tunnelrecon_cracks::synth::{render, to_u16, Scene};

fn scene() -> (Scene, tunnelrecon_cracks::synth::Synthetic) {
    let mut sc = Scene::new(31);
    sc.joints = 2;
    sc.stain = true;
    let t = render(&sc);
    (sc, t)
}

fn write_tiff(path: &Path, img: &tunnelrecon_cracks::Image) {
    let n = img.width as u32;
    let tile = 256u32;
    let data = to_u16(img);
    let mut w =
        tunnelrecon_raster::TiledTiffWriter::create(path, n, n, tile, tunnelrecon_raster::BitDepth::U16, "synthetic")
            .unwrap();
    let (nx, ny) = w.tiles();
    for ty in 0..ny {
        for tx in 0..nx {
            let mut t = vec![0u16; (tile * tile) as usize];
            for r in 0..tile {
                for c in 0..tile {
                    let (y, x) = (ty * tile + r, tx * tile + c);
                    if y < n && x < n {
                        t[(r * tile + c) as usize] = data[(y * n + x) as usize];
                    }
                }
            }
            w.write_tile_u16(tx, ty, &t).unwrap();
        }
    }
    w.finish().unwrap();
}

fn read_png(path: &Path) -> (u32, u32, Vec<u8>) {
    let mut d = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(path).unwrap())).read_info().unwrap();
    let mut buf = vec![0u8; d.output_buffer_size().unwrap()];
    let info = d.next_frame(&mut buf).unwrap();
    (info.width, info.height, buf)
}

fn check_outputs(out: &Path, sc: &Scene, t: &tunnelrecon_cracks::synth::Synthetic) {
    let (w, h, mask) = read_png(&out.join("mask.png"));
    assert_eq!((w as usize, h as usize), (sc.size, sc.size));
    assert!(mask.iter().all(|v| *v == 0 || *v == 255));
    // the mask covers the true centreline where the crack is >= 1 px wide
    let (mut n, mut hit) = (0, 0);
    for c in &t.cracks {
        for (p, wmm) in c.points.iter().zip(&c.widths_mm) {
            if wmm / sc.pixel_mm >= 1.0 {
                n += 1;
                let (r, cc) = (p[0].round() as usize, p[1].round() as usize);
                let near = (r.saturating_sub(2)..=(r + 2).min(sc.size - 1))
                    .any(|y| (cc.saturating_sub(2)..=(cc + 2).min(sc.size - 1)).any(|x| mask[y * sc.size + x] == 255));
                hit += near as usize;
            }
        }
    }
    assert!(hit as f64 >= 0.85 * n as f64, "mask near {hit} of {n} true centreline points");
    let csv = std::fs::read_to_string(out.join("cracks.csv")).unwrap();
    let mut lines = csv.lines();
    assert_eq!(lines.next(), Some("crack,block,length_m,width_mean_mm,width_max_mm,confidence"));
    let rows: Vec<Vec<String>> = lines.map(|l| l.split(',').map(String::from).collect()).collect();
    assert!(!rows.is_empty());
    let mut total = 0.0;
    for r in &rows {
        assert_eq!(r.len(), 6, "{r:?}");
        assert_eq!(r[1], "", "block is empty for an image");
        total += r[2].parse::<f64>().unwrap();
        let conf: f64 = r[5].parse().unwrap();
        assert!((0.0..=1.0).contains(&conf));
        if !r[3].is_empty() {
            let (mean, max): (f64, f64) = (r[3].parse().unwrap(), r[4].parse().unwrap());
            assert!(mean > 0.0 && max >= mean - 1e-9 && max < 10.0, "{r:?}");
        }
    }
    // the total crack length against the truth's (the tips narrower than
    // the resolution are not all found, so a little less)
    let truth_m: f64 = t
        .cracks
        .iter()
        .map(|c| c.points.windows(2).map(|s| (s[1][0] - s[0][0]).hypot(s[1][1] - s[0][1])).sum::<f64>())
        .sum::<f64>()
        * sc.pixel_mm
        * 1e-3;
    assert!(total > 0.8 * truth_m && total < 1.05 * truth_m, "cracks {total:.4} m, truth {truth_m:.4} m");
    let joints = std::fs::read_to_string(out.join("joints.csv")).unwrap();
    assert!(joints.starts_with("joint,length_m,angle_deg,row0,col0,row1,col1\n"));
    let jl: f64 = joints.lines().skip(1).map(|l| l.split(',').nth(1).unwrap().parse::<f64>().unwrap()).sum();
    let truth_j = 2.0 * sc.size as f64 * sc.pixel_mm * 1e-3;
    assert!(jl > 0.8 * truth_j && jl < 1.05 * truth_j, "joints {jl:.4} m of {truth_j:.4} m");
}

#[test]
fn tiff_png_and_jpeg_give_the_cracks_and_joints() {
    let dir = tempfile::tempdir().unwrap();
    let (sc, t) = scene();
    let tif = dir.path().join("lining.tif");
    write_tiff(&tif, &t.image);
    let out = dir.path().join("out-tif");
    let (code, stdout, stderr) =
        run(&["detect-cracks", tif.to_str().unwrap(), "--pixel-mm", "0.2", "--out", out.to_str().unwrap()]);
    assert_eq!(code, 0, "{stderr}");
    assert!(stdout.contains("cracks") && stdout.contains("wrote"), "{stdout}");
    check_outputs(&out, &sc, &t);
    // 8-bit PNG of the same image (scaled into 0-255)
    let png = dir.path().join("lining.png");
    let bytes: Vec<u8> = t.image.data.iter().map(|v| (v / 40_000.0 * 255.0).round().clamp(0.0, 255.0) as u8).collect();
    tunnelrecon_raster::write_png_gray8(&png, sc.size as u32, sc.size as u32, &bytes).unwrap();
    let out2 = dir.path().join("out-png");
    let (code, _, stderr) =
        run(&["detect-cracks", png.to_str().unwrap(), "--pixel-mm", "0.2", "--out", out2.to_str().unwrap()]);
    assert_eq!(code, 0, "{stderr}");
    check_outputs(&out2, &sc, &t);
    // and as JPEG (quality 92: a camera's), grey and colour: the same checks
    let (n, q) = (sc.size as u16, 92);
    let grey = dir.path().join("lining.jpg");
    jpeg_encoder::Encoder::new_file(&grey, q).unwrap().encode(&bytes, n, n, jpeg_encoder::ColorType::Luma).unwrap();
    let rgb: Vec<u8> = bytes.iter().flat_map(|v| [*v; 3]).collect();
    let colour = dir.path().join("lining-rgb.jpeg");
    jpeg_encoder::Encoder::new_file(&colour, q).unwrap().encode(&rgb, n, n, jpeg_encoder::ColorType::Rgb).unwrap();
    for (jpg, name) in [(grey, "out-jpg"), (colour, "out-jpg-rgb")] {
        let o = dir.path().join(name);
        let (code, _, stderr) =
            run(&["detect-cracks", jpg.to_str().unwrap(), "--pixel-mm", "0.2", "--out", o.to_str().unwrap()]);
        assert_eq!(code, 0, "{stderr}");
        check_outputs(&o, &sc, &t);
    }
}

#[test]
fn bad_input_exit_2_nothing_written() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let o = out.to_str().unwrap();
    let empty = dir.path().join("empty.png");
    std::fs::write(&empty, b"").unwrap();
    let text = dir.path().join("notes.tif");
    std::fs::write(&text, b"II*\0 not really a tiff").unwrap();
    let tiny = dir.path().join("tiny.png");
    tunnelrecon_raster::write_png_gray8(&tiny, 4, 4, &[0; 16]).unwrap();
    let good = dir.path().join("good.png");
    tunnelrecon_raster::write_png_gray8(&good, 32, 32, &[200; 1024]).unwrap();
    let g = good.to_str().unwrap();
    assert_bad(&["detect-cracks", "missing.tif", "--pixel-mm", "0.2", "--out", o], &["missing.tif"]);
    assert_bad(&["detect-cracks", empty.to_str().unwrap(), "--pixel-mm", "0.2", "--out", o], &["empty.png", "empty"]);
    assert_bad(&["detect-cracks", text.to_str().unwrap(), "--pixel-mm", "0.2", "--out", o], &["notes.tif"]);
    assert_bad(&["detect-cracks", tiny.to_str().unwrap(), "--pixel-mm", "0.2", "--out", o], &["tiny.png", "too small"]);
    for bad in ["0", "-0.2", "nan", "inf"] {
        assert_bad(&["detect-cracks", g, "--pixel-mm", bad, "--out", o], &["--pixel-mm"]);
    }
    assert_bad(&["detect-cracks", g, "--pixel-mm", "0.2", "--low", "0.2", "--high", "0.1", "--out", o], &["--low"]);
    assert!(!out.exists(), "nothing written on bad input");
    // and a uniform image is no error: no cracks, an all-zero mask
    let (code, _, stderr) = run(&["detect-cracks", g, "--pixel-mm", "0.2", "--out", o]);
    assert_eq!(code, 0, "{stderr}");
    assert_eq!(std::fs::read_to_string(out.join("cracks.csv")).unwrap().lines().count(), 1);
    assert!(read_png(&out.join("mask.png")).2.iter().all(|v| *v == 0));
}
