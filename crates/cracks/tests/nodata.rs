//! No-data in the image (an ortho's uncovered band, a gap between two
//! images' coverage): the synthetic twin with bands set to 0, against its
//! truth clipped to the covered pixels. Without the no-data value the
//! band's edge is found as cracks or joints (the paper block's false 40 m
//! crack); with it, none, and the cracks in the covered part are found as
//! on the same image without bands. Seeds 11-12 held out (3 while
//! developing).
#![allow(clippy::unwrap_used, clippy::expect_used)]

use tunnelrecon_cracks::synth::{render, score, Scene, Synthetic, TrueCrack};
use tunnelrecon_cracks::windows::{detect_windowed, WindowParams};
use tunnelrecon_cracks::{detect, Detection, Image, Params};

/// Rows above this are no data.
const TOP: usize = 150;
/// Columns from this on are no data.
const RIGHT: usize = 700;
/// A gap one pixel wide between two images' coverage.
const GAP: usize = 380;

fn uncovered(r: usize, c: usize) -> bool {
    r < TOP || c >= RIGHT || c == GAP
}

/// The scene with its bands at 0, and its truth cut to the covered pixels
/// (a crack crossing the gap in two pieces).
fn banded(sc: &Scene) -> (Synthetic, Synthetic) {
    let clean = render(sc);
    let w = clean.image.width;
    let data =
        clean.image.data.iter().enumerate().map(|(i, v)| if uncovered(i / w, i % w) { 0.0 } else { *v }).collect();
    let mut cracks = Vec::new();
    for c in &clean.cracks {
        let mut run = TrueCrack { points: vec![], widths_mm: vec![] };
        for (p, wmm) in c.points.iter().zip(&c.widths_mm) {
            let (r, cc) = (p[0].round().max(0.0) as usize, p[1].round().max(0.0) as usize);
            if uncovered(r, cc) || (p[1] - GAP as f64).abs() < 1.0 {
                if run.points.len() > 1 {
                    cracks.push(std::mem::replace(&mut run, TrueCrack { points: vec![], widths_mm: vec![] }));
                }
                run.points.clear();
                run.widths_mm.clear();
            } else {
                run.points.push(*p);
                run.widths_mm.push(*wmm);
            }
        }
        if run.points.len() > 1 {
            cracks.push(run);
        }
    }
    let image = Image { data, ..clean.image.clone() };
    let cut = Synthetic { image, cracks, joints: clean.joints.clone() };
    (clean, cut)
}

/// Length (px) of the detected lines' segments that run along a band's
/// edge (both ends within 4 px of it, within 30 degrees of its direction)
/// and are no true crack (their midpoint over 3 px from the clean truth's
/// centrelines: a true crack may run beside an edge).
fn along_edges(d: &Detection, truth: &Synthetic) -> f64 {
    let tp: Vec<[f64; 2]> = truth
        .cracks
        .iter()
        .flat_map(|c| {
            c.points.windows(2).flat_map(|s| {
                let n = ((s[1][0] - s[0][0]).hypot(s[1][1] - s[0][1]) / 0.5).ceil().max(1.0) as usize;
                (0..n).map(move |k| {
                    let t = k as f64 / n as f64;
                    [s[0][0] + t * (s[1][0] - s[0][0]), s[0][1] + t * (s[1][1] - s[0][1])]
                })
            })
        })
        .collect();
    let is_true = |q: [f64; 2]| tp.iter().any(|p| (p[0] - q[0]).hypot(p[1] - q[1]) <= 3.0);
    let edges = [(true, TOP as f64 - 0.5), (false, RIGHT as f64 - 0.5), (false, GAP as f64)];
    let mut len = 0.0;
    for l in d.cracks.iter().chain(&d.joints) {
        for s in l.points.windows(2) {
            let (dr, dc) = (s[1][0] - s[0][0], s[1][1] - s[0][1]);
            let n = dr.hypot(dc);
            for (is_row, at) in edges {
                let (k, along, across) = if is_row { (0, dc, dr) } else { (1, dr, dc) };
                let mid = [0.5 * (s[0][0] + s[1][0]), 0.5 * (s[0][1] + s[1][1])];
                if (s[0][k] - at).abs() <= 4.0
                    && (s[1][k] - at).abs() <= 4.0
                    && along.abs() >= across.abs() * 1.7
                    && !is_true(mid)
                {
                    len += n;
                }
            }
        }
    }
    len
}

#[test]
fn uncovered_bands_are_not_cracks_and_the_covered_cracks_are_found() {
    for seed in [11u64, 12] {
        let sc = Scene { cracks: 5, ..Scene::new(seed) };
        let (clean, cut) = banded(&sc);
        let plain = Params::default();
        let masked = Params { nodata: Some(0.0), ..Params::default() };
        let d_plain = detect(&cut.image, sc.pixel_mm, &plain).unwrap();
        let d_masked = detect(&cut.image, sc.pixel_mm, &masked).unwrap();
        let d_clean = detect(&clean.image, sc.pixel_mm, &plain).unwrap();
        let (e_plain, e_masked) = (along_edges(&d_plain, &clean), along_edges(&d_masked, &clean));
        let (s_clean, s_masked) = (score(&clean, &d_clean, 2.0, 1.0), score(&cut, &d_masked, 2.0, 1.0));
        println!(
            "seed {seed}: along the edges {e_plain:.0} px without the no-data value, {e_masked:.0} px with it; \
             recall {:.3} / precision {:.3} (no bands) vs {:.3} / {:.3} (bands, masked); {} joints masked",
            s_clean.recall,
            s_clean.precision,
            s_masked.recall,
            s_masked.precision,
            d_masked.joints.len()
        );
        // the defect reproduced: the edges found as lines when no-data is data
        assert!(e_plain > 300.0, "seed {seed}: {e_plain:.0} px along the edges without the no-data value");
        assert!(e_masked <= 10.0, "seed {seed}: {e_masked:.0} px along the edges with it");
        assert!(d_masked.joints.is_empty(), "seed {seed}: the scene has no joints: {} found", d_masked.joints.len());
        // no detection on no-data
        for v in d_masked.cracks.iter().flat_map(|c| &c.points) {
            let (r, c) = (v[0].round() as usize, v[1].round() as usize);
            assert!(!(r < TOP || c >= RIGHT), "seed {seed}: a crack vertex at {v:?} on no data");
        }
        assert!(s_masked.recall >= s_clean.recall - 0.04, "seed {seed}: recall {s_masked:?} vs {s_clean:?}");
        assert!(s_masked.precision >= s_clean.precision - 0.04, "seed {seed}: precision {s_masked:?} vs {s_clean:?}");
        assert!(
            s_masked.width_err_median_mm <= s_clean.width_err_median_mm + 0.05,
            "seed {seed}: widths {s_masked:?} vs {s_clean:?}"
        );
    }
}

/// Windows with no-data find what the whole image finds (the fill depends
/// on `FILL_PX` around a pixel only: within the margin).
#[test]
fn windows_with_no_data_match_the_whole_image() {
    let sc = Scene { cracks: 5, ..Scene::new(11) };
    let (clean, cut) = banded(&sc);
    let p = Params { nodata: Some(0.0), ..Params::default() };
    let whole = detect(&cut.image, sc.pixel_mm, &p).unwrap();
    let img = &cut.image;
    let win = detect_windowed(
        img.width,
        img.height,
        sc.pixel_mm,
        &p,
        WindowParams { core_px: 256, margin_px: 128 },
        |r0, c0, w, h| Ok(img.window(r0, c0, w, h)),
        &|_, _| {},
    )
    .unwrap();
    let (sw, sn) = (score(&cut, &whole, 2.0, 1.0), score(&cut, &win, 2.0, 1.0));
    println!("whole {sw:?}\nwindowed {sn:?}; along the edges {:.0} px windowed", along_edges(&win, &clean));
    assert!((sw.recall - sn.recall).abs() < 0.03 && (sw.precision - sn.precision).abs() < 0.03, "{sw:?} vs {sn:?}");
    assert!(along_edges(&win, &clean) <= 10.0);
    assert!(win.joints.is_empty());
}
