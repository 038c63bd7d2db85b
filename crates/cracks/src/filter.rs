//! The multi-scale ridge filter for dark lines, tile by tile.
//!
//! On `L = -ln(I)` (so a crack, darker than its surroundings by a factor,
//! is a bright ridge whatever the shading), at each scale `sigma` the
//! Hessian's most negative eigenvalue `l1` (across the ridge) and the
//! gradient `g` give the scale-normalised response
//! `R = sigma^2 * (-l1) - 2 sigma |g|`. The first term is, for a bar of
//! any width `w >= 2 sigma_min`, the same at its best scale (`sigma = w/2`,
//! `0.48` times the bar's log-contrast); the second removes the response of
//! a step edge (a stain's border, a panel edge), which has the curvature
//! of a ridge on its dark side but also a gradient as large, while a
//! ridge's centre has none (with the factor 2 a step edge keeps under 2 %
//! of a bar's response; the price: a narrow ridge centred between two
//! pixels loses some response too). `R` is the maximum over the scales; the normal
//! (the eigenvector of `l1`) and the scale are kept with it.
//!
//! # Memory
//! The image is cut into tiles of [`TILE`] pixels; each tile is filtered
//! with a margin of `4 sigma_max + 2` pixels (the kernels' reach, so the
//! result is the same as on the whole image), and only its interior is
//! kept. The working memory is that of one tile per thread; the outputs
//! (response, normal) are whole-image arrays.
//!
//! (The coarse scales on a 2 x 2 reduced image were tried, 1.6x faster, and
//! dropped: they cut a crack of the epoch twin; docs/cracks.md.)

use rayon::prelude::*;

/// Tile side (pixels) of the filter.
pub const TILE: usize = 512;

/// The filter's output for the whole image.
pub struct Ridge {
    /// width (pixels)
    pub width: usize,
    /// height
    pub height: usize,
    /// response `R` (>= 0), row-major
    pub response: Vec<f32>,
    /// unit normal across the ridge `[d_row, d_col]`
    pub normal: Vec<[f32; 2]>,
    /// index of the scale of the maximum
    pub scale: Vec<u8>,
}

fn kernels(sigma: f64) -> (usize, Vec<f64>, Vec<f64>, Vec<f64>) {
    let r = (4.0 * sigma).ceil() as usize;
    let s2 = sigma * sigma;
    let mut g = Vec::with_capacity(2 * r + 1);
    for i in 0..=2 * r {
        let x = i as f64 - r as f64;
        g.push((-x * x / (2.0 * s2)).exp());
    }
    let sum: f64 = g.iter().sum();
    let g: Vec<f64> = g.iter().map(|v| v / sum).collect();
    let g1: Vec<f64> = g.iter().enumerate().map(|(i, v)| -(i as f64 - r as f64) / s2 * v).collect();
    let g2: Vec<f64> = g.iter().enumerate().map(|(i, v)| ((i as f64 - r as f64).powi(2) / s2 - 1.0) / s2 * v).collect();
    (r, g, g1, g2)
}

/// `sum_j c_j (hi_j + lo_j)` into `sym` and `sum_j c'_j (hi_j - lo_j)`
/// into `anti` over the taps `j = 1..=r`: one step of a symmetric and an
/// antisymmetric kernel sharing their loads (loops over `x` the compiler
/// vectorises).
fn taps(
    dst_sym: &mut [&mut [f32]],
    c_sym: &[f32],
    dst_anti: &mut [&mut [f32]],
    c_anti: &[f32],
    lo: &[f32],
    hi: &[f32],
) {
    let n = lo.len();
    for (d, c) in dst_sym.iter_mut().zip(c_sym) {
        for ((o, l), h) in d[..n].iter_mut().zip(lo).zip(hi) {
            *o += c * (h + l);
        }
    }
    for (d, c) in dst_anti.iter_mut().zip(c_anti) {
        for ((o, l), h) in d[..n].iter_mut().zip(lo).zip(hi) {
            *o += c * (h - l);
        }
    }
}

/// The five derivative images `[dxx, dyy, dxy, dx, dy]` of `sub` at one
/// scale, separable with clamped borders: the row passes `g`, `g'`, `g''`
/// then five column passes, each kernel folded on its symmetry (`g`, `g''`
/// even, `g'` odd: half the products) and the kernels of one pass sharing
/// their loads. f32 throughout (the reference below is f64).
fn derivatives(sub: &[f32], w: usize, h: usize, sigma: f64) -> [Vec<f32>; 5] {
    let (r, g, g1, g2) = kernels(sigma);
    let f = |k: &[f64]| k[r..].iter().map(|v| *v as f32).collect::<Vec<f32>>();
    // the kernels' right halves: k[0] the centre (0 for g')
    let (g, g1, g2) = (f(&g), f(&g1), f(&g2));
    // the centre taps initialise the passes (no zeroing pass over memory)
    let scaled = |src: &[f32], k: f32| src.iter().map(|v| k * v).collect::<Vec<f32>>();
    let (mut xg, mut xg1, mut xg2) = (scaled(sub, g[0]), vec![0f32; w * h], scaled(sub, g2[0]));
    let mut pad = vec![0f32; w + 2 * r];
    for y in 0..h {
        let row = &sub[y * w..(y + 1) * w];
        pad[..r].fill(row[0]);
        pad[r..r + w].copy_from_slice(row);
        pad[r + w..].fill(row[w - 1]);
        let rows = y * w..(y + 1) * w;
        let (a, b, e) = (&mut xg[rows.clone()], &mut xg1[rows.clone()], &mut xg2[rows]);
        for j in 1..=r {
            let (lo, hi) = (&pad[r - j..r - j + w], &pad[r + j..r + j + w]);
            taps(&mut [&mut *a, &mut *e], &[g[j], g2[j]], &mut [&mut *b], &[g1[j]], lo, hi);
        }
    }
    let mut out: [Vec<f32>; 5] =
        [scaled(&xg2, g[0]), scaled(&xg, g2[0]), vec![0f32; w * h], scaled(&xg1, g[0]), vec![0f32; w * h]];
    let [dxx, dyy, dxy, dx, dy] = &mut out;
    for y in 0..h {
        let rows = y * w..(y + 1) * w;
        let (oxx, oyy, oxy, ox, oy) = (
            &mut dxx[rows.clone()],
            &mut dyy[rows.clone()],
            &mut dxy[rows.clone()],
            &mut dx[rows.clone()],
            &mut dy[rows.clone()],
        );
        for j in 1..=r {
            let (yl, yh) = (y.saturating_sub(j), (y + j).min(h - 1));
            let (l, hh) = (yl * w..(yl + 1) * w, yh * w..(yh + 1) * w);
            taps(&mut [&mut *oyy], &[g2[j]], &mut [&mut *oy], &[g1[j]], &xg[l.clone()], &xg[hh.clone()]);
            taps(&mut [&mut *ox], &[g[j]], &mut [&mut *oxy], &[g1[j]], &xg1[l.clone()], &xg1[hh.clone()]);
            taps(&mut [&mut *oxx], &[g[j]], &mut [], &[], &xg2[l], &xg2[hh]);
        }
    }
    out
}

/// The slow reference of [`derivatives`] (the filter as first written:
/// five separable passes, each in f64 with clamped indices), for the tests
/// and the bench.
fn derivatives_reference(sub: &[f32], w: usize, h: usize, sigma: f64) -> [Vec<f32>; 5] {
    let (r, g, g1, g2) = kernels(sigma);
    [
        conv_reference(sub, w, h, r, &g2, &g),
        conv_reference(sub, w, h, r, &g, &g2),
        conv_reference(sub, w, h, r, &g1, &g1),
        conv_reference(sub, w, h, r, &g1, &g),
        conv_reference(sub, w, h, r, &g, &g1),
    ]
}

/// Separable correlation with clamped borders: along columns (x) with
/// `kx`, then along rows (y) with `ky`.
fn conv_reference(src: &[f32], w: usize, h: usize, r: usize, kx: &[f64], ky: &[f64]) -> Vec<f32> {
    let mut tmp = vec![0f32; w * h];
    for y in 0..h {
        let row = &src[y * w..(y + 1) * w];
        for x in 0..w {
            let mut s = 0.0;
            for (k, c) in kx.iter().enumerate() {
                let xx = (x + k).saturating_sub(r).min(w - 1);
                s += c * row[xx] as f64;
            }
            tmp[y * w + x] = s as f32;
        }
    }
    let mut out = vec![0f32; w * h];
    for y in 0..h {
        for (k, c) in ky.iter().enumerate() {
            let yy = (y + k).saturating_sub(r).min(h - 1);
            let src_row = &tmp[yy * w..(yy + 1) * w];
            let dst = &mut out[y * w..(y + 1) * w];
            for x in 0..w {
                dst[x] += (*c as f32) * src_row[x];
            }
        }
    }
    out
}

struct TileOut {
    x0: usize,
    y0: usize,
    w: usize,
    h: usize,
    response: Vec<f32>,
    /// the best scale's Hessian `[dyy, dxy, dxx]` (while the tile is filtered)
    hessian: Vec<[f32; 3]>,
    normal: Vec<[f32; 2]>,
    scale: Vec<u8>,
}

type Derivatives = fn(&[f32], usize, usize, f64) -> [Vec<f32>; 5];

/// The derivatives of one scale along one row of the tile:
/// `[dxx, dyy, dxy, dx, dy]`, each `tw` long.
type Row<'a> = [&'a [f32]; 5];

/// One scale's response along row `y` of the tile into the tile's best so
/// far: `R` from the Hessian `[[dyy, dxy], [dxy, dxx]]` (rows, cols) and the
/// gradient (where `l1 >= 0` it is `<= 0`: no ridge), computed branch-free
/// over the row (it vectorises) into `resp`, then kept where it beats the
/// best (which starts at 0); the best scale's Hessian is
/// kept for its normal ([`normals`]).
fn keep_best(t: &mut TileOut, y: usize, si: usize, sigma: f32, [dxx, dyy, dxy, dx, dy]: Row, resp: &mut [f32]) {
    let (s2, s1) = (sigma * sigma, 2.0 * sigma);
    // the same length as `resp`, so that the loops need no bounds checks
    let n = resp.len();
    let [dxx, dyy, dxy, dx, dy] = [&dxx[..n], &dyy[..n], &dxy[..n], &dx[..n], &dy[..n]];
    for (x, r) in resp.iter_mut().enumerate() {
        let (a, b, c) = (dyy[x], dxy[x], dxx[x]);
        let l1 = 0.5 * (a + c) - (0.25 * (a - c) * (a - c) + b * b).sqrt();
        let grad = (dx[x] * dx[x] + dy[x] * dy[x]).sqrt();
        // no test of l1 < 0: where l1 >= 0 this is <= 0 and never kept
        *r = -s2 * l1 - s1 * grad;
    }
    let o = y * t.w;
    let (best, hessian, scale) = (&mut t.response[o..o + n], &mut t.hessian[o..o + n], &mut t.scale[o..o + n]);
    for (x, &r) in resp.iter().enumerate() {
        if r > best[x] {
            best[x] = r;
            hessian[x] = [dyy[x], dxy[x], dxx[x]];
            scale[x] = si as u8;
        }
    }
}

/// The unit eigenvector of the kept Hessian's most negative eigenvalue
/// (across the ridge) at every pixel that responded; `[0, 0]` where none
/// did.
fn normals(t: &TileOut) -> Vec<[f32; 2]> {
    t.hessian
        .iter()
        .zip(&t.response)
        .map(|(h, &r)| {
            if r <= 0.0 {
                return [0.0, 0.0];
            }
            let [a, b, c] = h.map(f64::from);
            let l1 = 0.5 * (a + c) - (0.25 * (a - c) * (a - c) + b * b).sqrt();
            // eigenvector of l1: (b, l1 - a) or (l1 - c, b)
            let (nr, nc) = if (l1 - a).abs() > (l1 - c).abs() { (b, l1 - a) } else { (l1 - c, b) };
            let n = nr.hypot(nc);
            if n > 0.0 {
                [(nr / n) as f32, (nc / n) as f32]
            } else {
                [1.0, 0.0]
            }
        })
        .collect()
}

#[allow(clippy::too_many_arguments)]
fn filter_tile(
    log: &[f32],
    width: usize,
    height: usize,
    sigmas: &[f64],
    x0: usize,
    y0: usize,
    tile: usize,
    deriv: Derivatives,
) -> TileOut {
    let margin = (4.0 * sigmas.iter().cloned().fold(1.0, f64::max)).ceil() as usize + 2;
    let (tw, th) = ((x0 + tile).min(width) - x0, (y0 + tile).min(height) - y0);
    let (ax, ay) = (x0.saturating_sub(margin), y0.saturating_sub(margin));
    let (bx, by) = ((x0 + tw + margin).min(width), (y0 + th + margin).min(height));
    let (w, h) = (bx - ax, by - ay);
    let mut sub = vec![0f32; w * h];
    for y in 0..h {
        sub[y * w..(y + 1) * w].copy_from_slice(&log[(ay + y) * width + ax..(ay + y) * width + bx]);
    }
    let mut t = TileOut {
        x0,
        y0,
        w: tw,
        h: th,
        response: vec![0f32; tw * th],
        hessian: vec![[0.0; 3]; tw * th],
        normal: Vec::new(),
        scale: vec![0u8; tw * th],
    };
    let mut resp = vec![0f32; tw];
    for (si, &sigma) in sigmas.iter().enumerate() {
        let fields = deriv(&sub, w, h, sigma);
        for y in 0..th {
            let q = (y0 + y - ay) * w + (x0 - ax);
            let row = std::array::from_fn(|k| &fields[k][q..q + tw]);
            keep_best(&mut t, y, si, sigma as f32, row, &mut resp);
        }
    }
    t.normal = normals(&t);
    t.hessian = Vec::new();
    t
}

/// Filter the whole image (intensities > 0), tile by tile in parallel.
pub fn ridge(data: &[f32], width: usize, height: usize, sigmas: &[f64]) -> Ridge {
    ridge_tiled(data, width, height, sigmas, TILE, derivatives)
}

/// [`ridge`] through the slow reference convolution (f64, five
/// passes a scale): the oracle of the fast one, and the bench's baseline.
#[doc(hidden)]
pub fn ridge_reference(data: &[f32], width: usize, height: usize, sigmas: &[f64]) -> Ridge {
    ridge_tiled(data, width, height, sigmas, TILE, derivatives_reference)
}

fn ridge_tiled(data: &[f32], width: usize, height: usize, sigmas: &[f64], tile: usize, deriv: Derivatives) -> Ridge {
    let log: Vec<f32> = data.iter().map(|v| -(v.max(1e-3)).ln()).collect();
    let mut origins = Vec::new();
    for y0 in (0..height).step_by(tile) {
        for x0 in (0..width).step_by(tile) {
            origins.push((x0, y0));
        }
    }
    let tiles: Vec<TileOut> =
        origins.par_iter().map(|&(x0, y0)| filter_tile(&log, width, height, sigmas, x0, y0, tile, deriv)).collect();
    let mut out = Ridge {
        width,
        height,
        response: vec![0.0; width * height],
        normal: vec![[1.0, 0.0]; width * height],
        scale: vec![0; width * height],
    };
    for t in tiles {
        for y in 0..t.h {
            let dst = (t.y0 + y) * width + t.x0;
            out.response[dst..dst + t.w].copy_from_slice(&t.response[y * t.w..(y + 1) * t.w]);
            out.normal[dst..dst + t.w].copy_from_slice(&t.normal[y * t.w..(y + 1) * t.w]);
            out.scale[dst..dst + t.w].copy_from_slice(&t.scale[y * t.w..(y + 1) * t.w]);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Tiling changes nothing: a 1101 x 699 image (odd sizes) in tiles of
    /// 512 (three across, two down) gives exactly the response of one tile
    /// holding the whole image.
    #[test]
    fn tiles_with_margin_match_the_whole_image() {
        let (w, h) = (1101usize, 699usize);
        let mut rng = tunnelrecon_geometry::rng::Rng::new(5);
        let data: Vec<f32> = (0..w * h).map(|_| 1000.0 + rng.uniform(0.0, 300.0) as f32).collect();
        let sig = [1.0, 3.0, 7.5];
        let tiled = ridge_tiled(&data, w, h, &sig, 512, derivatives);
        let whole = ridge_tiled(&data, w, h, &sig, 2048, derivatives);
        assert!(tiled.response.iter().filter(|v| **v > 0.0).count() > 1000);
        assert!(tiled.scale.iter().filter(|s| **s == 2).count() > 100, "the coarsest scale wins somewhere");
        assert_eq!(tiled.response, whole.response);
        assert_eq!(tiled.scale, whole.scale);
    }

    /// The fast convolution (f32, three row passes shared by five column
    /// passes) against the slow reference (f64, five separable passes) on
    /// a synthetic lining with cracks: the response within 1e-4 of its
    /// largest value everywhere, the same scale wherever it matters.
    #[test]
    fn fast_filter_matches_the_reference() {
        let syn = crate::synth::render(&crate::synth::Scene { size: 700, ..crate::synth::Scene::new(4) });
        let (w, h, d) = (syn.image.width, syn.image.height, &syn.image.data);
        let sig = [1.0, 1.5, 2.25, 3.4, 5.0, 7.5];
        let (fast, slow) = (ridge(d, w, h, &sig), ridge_reference(d, w, h, &sig));
        let top = slow.response.iter().cloned().fold(0.0f32, f32::max);
        let worst = fast.response.iter().zip(&slow.response).map(|(a, b)| (a - b).abs()).fold(0.0f32, f32::max);
        assert!(top > 0.3, "the scene's cracks respond: {top}");
        assert!(worst <= 1e-4 * top, "response differs by {worst} (largest {top})");
        let strong: Vec<usize> = (0..w * h).filter(|&i| slow.response[i] > 0.035).collect();
        let same = strong.iter().filter(|&&i| fast.scale[i] == slow.scale[i]).count();
        assert!(same as f64 >= 0.999 * strong.len() as f64, "scale the same at {same} of {}", strong.len());
    }

    /// A straight dark bar of width w: the response peaks on its centre,
    /// at about 0.48 times its log-contrast (the closed form), for widths
    /// from 3 to 12 px.
    #[test]
    fn bar_response_matches_the_closed_form() {
        for wpx in [3.0f64, 6.0, 12.0] {
            let (w, h) = (160usize, 40usize);
            let k: f64 = 0.5;
            let data: Vec<f32> = (0..w * h)
                .map(|i| {
                    let x = (i % w) as f64 - 80.0;
                    let cov = ((x.abs() - 0.5 * wpx + 0.5).clamp(0.0, 1.0) - 1.0).abs();
                    (1000.0 * (1.0 - k * cov)) as f32
                })
                .collect();
            let sig = [1.0, 1.5, 2.25, 3.4, 5.0, 7.5];
            let rd = ridge(&data, w, h, &sig);
            let row = 20 * w;
            let (best, _) =
                (0..w).map(|x| (x, rd.response[row + x])).fold((0, 0.0f32), |a, b| if b.1 > a.1 { b } else { a });
            assert!((best as f64 - 80.0).abs() <= 0.5, "peak at {best} for w {wpx}");
            let want = 0.484 * (-(1.0 - k).ln());
            let got = rd.response[row + best] as f64;
            assert!((got - want).abs() < 0.2 * want, "w {wpx}: {got} vs {want}");
        }
    }
}
