//! Pixels without data (an ortho's uncovered rows and columns, 0 there).
//!
//! The ridge filter works on `-ln(I)`: the step from the lining into no-data
//! is a step of some 10 log units, and even the 2 % of a step's response
//! that the filter's gradient term leaves is four times the seed threshold;
//! on the paper block the coverage's edge came out as a 40 m "crack" and as
//! parallel "joints" along it. So, before the filter, each no-data pixel is
//! filled with the mean of the valid pixels in the `(2 FILL_PX + 1)^2` box
//! around it (continuous as the box slides: no step left at the edge, only
//! the texture ending), and after it the response is zeroed on the no-data
//! pixels and within [`GUARD_PX`] of them: what the fill could not make
//! exact. A crack running into no-data ends [`GUARD_PX`] before it; one
//! crossing a gap of a pixel or two is cut there and joined again by the
//! linker (its gap of `2 GUARD_PX + gap` is within `Params::gap_px`).
//!
//! Pixels further than `FILL_PX` from any valid one take the mean of all
//! valid ones: they lie beyond the filter's reach (`4 sigma_max + 2`
//! pixels, 32 for the default scales) from every valid pixel, so they
//! change no response that is kept. The fill at a pixel depends on the
//! pixels within `FILL_PX` of it only, so a window's result equals the
//! whole image's as long as its margin exceeds `FILL_PX + 4 sigma_max + 2`.

/// The half side of the fill's box (pixels).
pub const FILL_PX: usize = 40;

/// The response is zeroed within this distance (pixels, a square) of no-data.
pub const GUARD_PX: usize = 2;

/// Box sums (the box `(2 r + 1)^2`, clipped at the image's edges) of `src`,
/// separable running sums in f64.
fn box_sum(src: &[f32], w: usize, h: usize, r: usize) -> Vec<f32> {
    let mut tmp = vec![0f32; w * h];
    for y in 0..h {
        let row = &src[y * w..(y + 1) * w];
        let out = &mut tmp[y * w..(y + 1) * w];
        let mut s: f64 = row[..r.min(w - 1) + 1].iter().map(|v| f64::from(*v)).sum();
        for x in 0..w {
            out[x] = s as f32;
            if x + r + 1 < w {
                s += f64::from(row[x + r + 1]);
            }
            if x >= r {
                s -= f64::from(row[x - r]);
            }
        }
    }
    let mut out = vec![0f32; w * h];
    let mut s = vec![0f64; w];
    for y in 0..=r.min(h - 1) {
        for (a, v) in s.iter_mut().zip(&tmp[y * w..(y + 1) * w]) {
            *a += f64::from(*v);
        }
    }
    for y in 0..h {
        for (o, a) in out[y * w..(y + 1) * w].iter_mut().zip(&s) {
            *o = *a as f32;
        }
        if y + r + 1 < h {
            for (a, v) in s.iter_mut().zip(&tmp[(y + r + 1) * w..(y + r + 2) * w]) {
                *a += f64::from(*v);
            }
        }
        if y >= r {
            for (a, v) in s.iter_mut().zip(&tmp[(y - r) * w..(y - r + 1) * w]) {
                *a -= f64::from(*v);
            }
        }
    }
    out
}

/// The no-data pixels of `data` (equal to `nodata`), or `None` when there
/// are none (the detector then runs exactly as without a no-data value).
pub fn mask(data: &[f32], nodata: f32) -> Option<Vec<bool>> {
    data.contains(&nodata).then(|| data.iter().map(|v| *v == nodata).collect())
}

/// `data` with its no-data pixels filled (see the module's text). `None`
/// when no pixel is valid.
pub fn fill(data: &[f32], m: &[bool], w: usize, h: usize) -> Option<Vec<f32>> {
    let valid: Vec<f32> = m.iter().map(|&n| if n { 0.0 } else { 1.0 }).collect();
    let masked: Vec<f32> = data.iter().zip(m).map(|(v, &n)| if n { 0.0 } else { *v }).collect();
    let n_valid: f64 = valid.iter().map(|v| f64::from(*v)).sum();
    if n_valid == 0.0 {
        return None;
    }
    let mean = (masked.iter().map(|v| f64::from(*v)).sum::<f64>() / n_valid) as f32;
    let (s, n) = (box_sum(&masked, w, h, FILL_PX), box_sum(&valid, w, h, FILL_PX));
    Some(
        data.iter()
            .zip(m)
            .enumerate()
            .map(|(i, (v, &nd))| match (nd, n[i] >= 0.5) {
                (false, _) => *v,
                (true, true) => s[i] / n[i],
                (true, false) => mean,
            })
            .collect(),
    )
}

/// Zero `response` on the no-data pixels and within [`GUARD_PX`] of them.
pub fn suppress(response: &mut [f32], m: &[bool], w: usize, h: usize) {
    let ones: Vec<f32> = m.iter().map(|&n| if n { 1.0 } else { 0.0 }).collect();
    let near = box_sum(&ones, w, h, GUARD_PX);
    for (r, n) in response.iter_mut().zip(near) {
        if n >= 0.5 {
            *r = 0.0;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The running box sums against brute force, at the edges too (boxes
    /// larger than the image included).
    #[test]
    fn box_sums_match_brute_force() {
        let mut rng = tunnelrecon_geometry::rng::Rng::new(3);
        for (w, h, r) in [(37usize, 23usize, 4usize), (5, 9, 7), (1, 12, 2), (16, 1, 0)] {
            let src: Vec<f32> = (0..w * h).map(|_| rng.uniform(0.0, 100.0) as f32).collect();
            let got = box_sum(&src, w, h, r);
            for y in 0..h {
                for x in 0..w {
                    let mut s = 0.0f64;
                    for yy in y.saturating_sub(r)..=(y + r).min(h - 1) {
                        for xx in x.saturating_sub(r)..=(x + r).min(w - 1) {
                            s += f64::from(src[yy * w + xx]);
                        }
                    }
                    assert!((f64::from(got[y * w + x]) - s).abs() < 1e-3, "{w}x{h} r {r} at {x},{y}");
                }
            }
        }
    }

    /// Filled pixels are means of valid ones (a constant image fills with
    /// its constant), valid ones are kept, the far ones take the mean.
    #[test]
    fn fill_keeps_valid_pixels_and_fills_with_their_mean() {
        let (w, h) = (200usize, 120usize);
        let data: Vec<f32> = (0..w * h).map(|i| if i % w < 100 { 500.0 } else { 0.0 }).collect();
        let m = mask(&data, 0.0).unwrap();
        let f = fill(&data, &m, w, h).unwrap();
        assert!(f.iter().all(|v| *v == 500.0), "a constant lining fills with its value");
        assert!(mask(&[1.0, 2.0], 0.0).is_none());
        assert!(fill(&[0.0; 4], &[true; 4], 2, 2).is_none());
    }
}
