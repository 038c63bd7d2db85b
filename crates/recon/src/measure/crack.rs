//! Crack widths along a polyline on a [`SurfaceImage`].
//!
//! # Crack width
//! At each vertex of a crack polyline, the intensity is sampled along the
//! crack's normal *on the lining* (the normal is taken in surface
//! coordinates, arc `s` and chainage `c`, so the local metric scale of the
//! image in that direction is accounted for: a line-scan pixel is a
//! rectangle of `ds x dc` whose sizes differ and vary along the sensor).
//! With the background `B(x)` (medians of the outer parts of the profile,
//! one per side, linear in between) the relative darkness is
//! `d(x) = 1 - I(x) / B(x)`. A crack of width `w` whose floor darkens the
//! lining by the *contrast* `k` has, whatever the blur of the pixel
//! footprint, `integral d(x) dx = k w` (the area method). The integral runs
//! over the dark band around the centre (where `d` exceeds a tenth of its
//! peak and three noise sigmas, widened by half a footprint each side for
//! the blurred edges). The contrast is the crack's own: the peak darkness
//! where the crack is wider than the footprint reaches its floor; per
//! polyline, the 90th percentile of the vertices' peaks (or a value given
//! by the user, e.g. measured on a wide part or on a gauge). Cracks narrower
//! than the footprint never show their floor, so their width is bounded
//! by what the image resolves: each vertex reports the footprint across the
//! crack, and a width below about two footprints should be read with it.

use super::SurfaceImage;

/// The width at one vertex.
#[derive(Debug, Clone, Copy, serde::Serialize)]
pub struct VertexWidth {
    /// crack width (m), NaN where it could not be measured
    pub width_m: f64,
    /// peak relative darkness `1 - I / B` across the crack
    pub peak_darkness: f64,
    /// the pixel footprint across the crack (m): the resolution there
    pub footprint_m: f64,
    /// offset of the darkest point from the vertex, across the crack (m)
    pub centre_offset_m: f64,
    /// why there is no width, if there is none
    pub note: Option<&'static str>,
}

/// The widths along one crack polyline.
#[derive(Debug, Clone, serde::Serialize)]
pub struct CrackWidth {
    /// per vertex
    pub vertices: Vec<VertexWidth>,
    /// the crack's contrast used (floor darkness)
    pub contrast: f64,
    /// mean width over the measured vertices (m)
    pub mean_m: f64,
    /// sample standard deviation (m)
    pub std_m: f64,
    /// median footprint across the crack (m)
    pub footprint_m: f64,
}

/// One profile across the crack at a vertex, before the contrast is known.
struct Across {
    area_m: f64,
    peak: f64,
    footprint_m: f64,
    offset_m: f64,
}

fn median(v: &mut [f64]) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    Some(tunnelrecon_geometry::stats::percentile_sorted(v, 50.0))
}

fn across(img: &dyn SurfaceImage, sc: [f64; 2], n: [f64; 2], row: f64, col: f64) -> Result<Across, &'static str> {
    let ps = img.pixel_size_m(row, col);
    let fp = n[0].abs() * ps[0] + n[1].abs() * ps[1];
    if !(fp > 0.0 && fp.is_finite()) {
        return Err("no pixel footprint here");
    }
    // a window of at least 6 footprints and 10 mm each side, widened for a
    // wide crack
    let mut last = Err("no samples");
    for widen in [1.0, 2.0, 4.0] {
        last = across_in(img, sc, n, fp, widen * (6.0 * fp).max(0.010));
        match last {
            Err(WIDER) => continue,
            _ => break,
        }
    }
    last
}

const WIDER: &str = "the dark band reaches the background window (wider than 80 mm, or another feature beside it)";

fn across_in(img: &dyn SurfaceImage, sc: [f64; 2], n: [f64; 2], fp: f64, half: f64) -> Result<Across, &'static str> {
    let h = fp / 8.0;
    let m = (half / h).ceil() as i64;
    let xs: Vec<f64> = (-m..=m).map(|j| j as f64 * h).collect();
    let vals: Vec<Option<f64>> = xs
        .iter()
        .map(|&x| img.pixel_of([sc[0] + x * n[0], sc[1] + x * n[1]]).and_then(|p| img.value(p[0], p[1])))
        .collect();
    let side = |lo: f64, hi: f64| -> Option<f64> {
        let mut v: Vec<f64> =
            xs.iter().zip(&vals).filter(|(x, _)| **x >= lo && **x <= hi).filter_map(|(_, v)| *v).collect();
        if v.len() < 4 {
            None
        } else {
            median(&mut v)
        }
    };
    // a clipped background hides how bright it is (an 8-bit sensor on a
    // white card): no width where a tenth of the background clips
    let sat = img.saturation() - 0.5;
    let bg: Vec<f64> = xs.iter().zip(&vals).filter(|(x, _)| x.abs() >= 0.5 * half).filter_map(|(_, v)| *v).collect();
    if bg.iter().filter(|v| **v >= sat).count() * 10 >= bg.len() {
        return Err("the background is saturated (clipped at the image's maximum): its darkness cannot be measured");
    }
    let (bl, br) = match (side(-half, -0.5 * half), side(0.5 * half, half)) {
        (Some(a), Some(b)) if a > 0.0 && b > 0.0 => (a, b),
        _ => return Err("no background on both sides (image edge or no data)"),
    };
    let bg = |x: f64| bl + (br - bl) * (x + half) / (2.0 * half);
    let d: Vec<f64> = xs.iter().zip(&vals).map(|(&x, v)| v.map(|v| 1.0 - v / bg(x)).unwrap_or(f64::NAN)).collect();
    // noise of the darkness on the background parts
    let mut bgd: Vec<f64> =
        xs.iter().zip(&d).filter(|(x, v)| x.abs() >= 0.5 * half && v.is_finite()).map(|(_, v)| *v).collect();
    let med = median(&mut bgd).unwrap_or(0.0);
    let mut dev: Vec<f64> = bgd.iter().map(|v| (v - med).abs()).collect();
    let sigma = 1.4826 * median(&mut dev).unwrap_or(0.0);
    // the darkest point within half the window of the vertex, on the
    // darkness smoothed over one footprint (8 samples)
    let smooth = |j: usize| -> f64 {
        let (a, b) = (j.saturating_sub(4), (j + 4).min(d.len() - 1));
        let w: Vec<f64> = d[a..=b].iter().copied().filter(|v| v.is_finite()).collect();
        if w.is_empty() {
            f64::NAN
        } else {
            w.iter().sum::<f64>() / w.len() as f64
        }
    };
    let centre = (0..d.len())
        .filter(|&j| xs[j].abs() <= 0.5 * half)
        .max_by(|&a, &b| smooth(a).total_cmp(&smooth(b)).then(b.cmp(&a)))
        .ok_or("no samples")?;
    let peak = d[centre.saturating_sub(4)..=(centre + 4).min(d.len() - 1)]
        .iter()
        .copied()
        .filter(|v| v.is_finite())
        .fold(f64::NEG_INFINITY, f64::max);
    if !(peak > 5.0 * sigma && peak > 0.05) {
        return Err("no dark band across the vertex (no crack, or below the image noise)");
    }
    let tau = (0.1 * peak).max(3.0 * sigma);
    let (mut a, mut b) = (centre, centre);
    while a > 0 && d[a - 1].is_finite() && d[a - 1] > tau {
        a -= 1;
    }
    while b + 1 < d.len() && d[b + 1].is_finite() && d[b + 1] > tau {
        b += 1;
    }
    // the blurred edges: half a footprint beyond the threshold crossings
    let (a, b) = (a.saturating_sub(4), (b + 4).min(d.len() - 1));
    if xs[a] < -0.5 * half || xs[b] > 0.5 * half {
        return Err(WIDER);
    }
    let area: f64 = d[a..=b].iter().map(|v| if v.is_finite() { *v } else { 0.0 }).sum::<f64>() * h;
    Ok(Across { area_m: area, peak, footprint_m: fp, offset_m: xs[centre] })
}

/// Crack widths along a polyline of pixel vertices `[row, col]`.
/// `contrast`: the crack floor's relative darkness when known; else
/// estimated from the polyline (see the module's documentation).
pub fn crack_widths(img: &dyn SurfaceImage, vertices: &[[f64; 2]], contrast: Option<f64>) -> CrackWidth {
    let sc: Vec<Option<[f64; 2]>> = vertices.iter().map(|v| img.surface_of(v[0], v[1])).collect();
    let n = vertices.len();
    let profiles: Vec<Result<Across, &'static str>> = (0..n)
        .map(|j| {
            let here = sc[j].ok_or("the vertex is outside the mapped image")?;
            let (p, q) = (sc[j.saturating_sub(1)], sc[(j + 1).min(n - 1)]);
            let (p, q) = match (p, q) {
                (Some(p), Some(q)) if p != q => (p, q),
                _ => return Err("a crack needs two distinct vertices for its direction"),
            };
            let t = [q[0] - p[0], q[1] - p[1]];
            let l = t[0].hypot(t[1]);
            across(img, here, [-t[1] / l, t[0] / l], vertices[j][0], vertices[j][1])
        })
        .collect();
    let mut peaks: Vec<f64> = profiles.iter().filter_map(|p| p.as_ref().ok().map(|a| a.peak)).collect();
    peaks.sort_by(f64::total_cmp);
    let k = contrast.unwrap_or_else(|| {
        if peaks.is_empty() {
            f64::NAN
        } else if peaks.len() >= 10 {
            tunnelrecon_geometry::stats::percentile_sorted(&peaks, 90.0)
        } else {
            peaks[peaks.len() - 1]
        }
    });
    let verts: Vec<VertexWidth> = profiles
        .iter()
        .map(|p| match p {
            Ok(a) => VertexWidth {
                width_m: a.area_m / k.max(a.peak),
                peak_darkness: a.peak,
                footprint_m: a.footprint_m,
                centre_offset_m: a.offset_m,
                note: None,
            },
            Err(e) => VertexWidth {
                width_m: f64::NAN,
                peak_darkness: f64::NAN,
                footprint_m: f64::NAN,
                centre_offset_m: f64::NAN,
                note: Some(e),
            },
        })
        .collect();
    let w: Vec<f64> = verts.iter().map(|v| v.width_m).filter(|v| v.is_finite()).collect();
    let mean = if w.is_empty() { f64::NAN } else { w.iter().sum::<f64>() / w.len() as f64 };
    let std = if w.len() > 1 {
        (w.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (w.len() - 1) as f64).sqrt()
    } else {
        f64::NAN
    };
    let mut fps: Vec<f64> = verts.iter().map(|v| v.footprint_m).filter(|v| v.is_finite()).collect();
    CrackWidth {
        vertices: verts,
        contrast: k,
        mean_m: mean,
        std_m: std,
        footprint_m: median(&mut fps).unwrap_or(f64::NAN),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::measure::images::bilinear;
    use tunnelrecon_geometry::P3;
    use tunnelrecon_raster::Raster;

    /// A flat synthetic image: rows along s at `ds`, columns along c at
    /// `dc`, textured background, and one straight crack of width `w`
    /// whose floor darkens the background by `k`, rendered with exact
    /// box-filtered coverage over each pixel footprint.
    struct Flat {
        r: Raster,
        ds: f64,
        dc: f64,
    }

    impl SurfaceImage for Flat {
        fn rows(&self) -> u32 {
            self.r.height
        }
        fn cols(&self) -> u32 {
            self.r.width
        }
        fn value(&self, row: f64, col: f64) -> Option<f64> {
            bilinear(&self.r, row, col, None)
        }
        fn surface_of(&self, row: f64, col: f64) -> Option<[f64; 2]> {
            Some([row * self.ds, col * self.dc])
        }
        fn pixel_of(&self, sc: [f64; 2]) -> Option<[f64; 2]> {
            Some([sc[0] / self.ds, sc[1] / self.dc])
        }
        fn world_of(&self, row: f64, col: f64) -> Option<P3> {
            Some([row * self.ds, col * self.dc, 0.0])
        }
        fn pixel_size_m(&self, _row: f64, _col: f64) -> [f64; 2] {
            [self.ds, self.dc]
        }
        fn saturation(&self) -> f64 {
            65535.0
        }
    }

    /// The crack: the line through (s0, c0) at angle `ang` to the c axis.
    fn flat(ds: f64, dc: f64, w: f64, k: f64, ang: f64, seed: u64) -> (Flat, [f64; 2], [f64; 2]) {
        let (h, wd) = (200u32, 200u32);
        let mut rng = tunnelrecon_geometry::rng::Rng::new(seed);
        let (s0, c0) = (100.3 * ds, 100.7 * dc);
        let dir = [ang.sin(), ang.cos()];
        let nrm = [-dir[1], dir[0]];
        let mut data = vec![0u16; (h * wd) as usize];
        for i in 0..h {
            for j in 0..wd {
                // exact coverage by supersampling the footprint finely
                let m = 24;
                let mut cov = 0.0;
                for a in 0..m {
                    for b in 0..m {
                        let s = (i as f64 - 0.5 + (a as f64 + 0.5) / m as f64) * ds - s0;
                        let c = (j as f64 - 0.5 + (b as f64 + 0.5) / m as f64) * dc - c0;
                        if (s * nrm[0] + c * nrm[1]).abs() <= 0.5 * w {
                            cov += 1.0;
                        }
                    }
                }
                cov /= (m * m) as f64;
                let bg = 30_000.0 * (1.0 + 0.03 * rng.gauss(0.0, 1.0));
                data[(i * wd + j) as usize] = (bg * (1.0 - k * cov)).round() as u16;
            }
        }
        let r = Raster { width: wd, height: h, bits: 16, data };
        let v0 = [(s0 - 40.0 * ds * dir[0]) / ds, (c0 - 40.0 * dc * dir[1]) / dc];
        let v1 = [(s0 + 40.0 * ds * dir[0]) / ds, (c0 + 40.0 * dc * dir[1]) / dc];
        (Flat { r, ds, dc }, v0, v1)
    }

    #[test]
    fn area_method_recovers_widths_above_the_footprint_in_both_orientations() {
        // 1 mm pixels along s, 1.5 mm along c; cracks along c (across s)
        // and along s (across c), and oblique
        for (ang, name) in [(0.0, "along c"), (std::f64::consts::FRAC_PI_2, "along s"), (0.6, "oblique")] {
            for (w_mm, tol_mm) in [(2.0, 0.3), (3.0, 0.3), (5.0, 0.3)] {
                let (img, v0, v1) = flat(0.001, 0.0015, w_mm * 1e-3, 0.7, ang, 3);
                let verts: Vec<[f64; 2]> = (0..=10)
                    .map(|q| [v0[0] + (v1[0] - v0[0]) * q as f64 / 10.0, v0[1] + (v1[1] - v0[1]) * q as f64 / 10.0])
                    .collect();
                let r = crack_widths(&img, &verts, None);
                assert!(
                    (r.mean_m * 1e3 - w_mm).abs() < tol_mm,
                    "{name}, {w_mm} mm: measured {:.3} mm (contrast {:.3}, {:?})",
                    r.mean_m * 1e3,
                    r.contrast,
                    r.vertices.iter().map(|v| v.note).collect::<Vec<_>>()
                );
                // the floor shows where some pixel lies wholly inside the crack
                if w_mm * 1e-3 >= 2.0 * r.footprint_m {
                    assert!((r.contrast - 0.7).abs() < 0.05, "{name} {w_mm}: contrast {}", r.contrast);
                }
                eprintln!(
                    "{name}, {w_mm} mm, footprint {:.2} mm: {:.3} +- {:.3} mm",
                    r.footprint_m * 1e3,
                    r.mean_m * 1e3,
                    r.std_m * 1e3
                );
            }
        }
        // a given contrast measures sub-footprint cracks too (the area method is exact)
        let (img, v0, v1) = flat(0.001, 0.001, 0.0005, 0.7, 0.0, 5);
        let verts: Vec<[f64; 2]> = (0..=10)
            .map(|q| [v0[0] + (v1[0] - v0[0]) * q as f64 / 10.0, v0[1] + (v1[1] - v0[1]) * q as f64 / 10.0])
            .collect();
        let r = crack_widths(&img, &verts, Some(0.7));
        assert!((r.mean_m - 0.0005).abs() < 0.00015, "0.5 mm with known contrast: {:.3} mm", r.mean_m * 1e3);
        // estimated, the floor of a sub-footprint crack is not seen: the
        // width is then bounded below by about the footprint
        let r = crack_widths(&img, &verts, None);
        assert!(r.mean_m > 0.0005 && r.mean_m < 0.0015, "{}", r.mean_m);
        // a polyline on bare concrete has no crack
        let none: Vec<[f64; 2]> = (0..5).map(|q| [20.0, 20.0 + q as f64 * 10.0]).collect();
        let r = crack_widths(&img, &none, None);
        assert!(r.mean_m.is_nan() && r.vertices.iter().all(|v| v.note.is_some()));
    }
}
