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
//! with a margin of the kernels' reach plus 2 pixels, even (so the result
//! is the same as on the whole image, and each tile's 2 x 2 reduced image
//! lies on the whole image's grid), and only its interior is kept.
//!
//! # Coarse scales
//! [`ridge_reduced`] filters the scales from [`HALF_RES_FROM`] up on the
//! image's 2 x 2 mean and interpolates their derivatives back (cubic) to
//! every pixel: a quarter of the pixels and half the kernel, an eighth of the
//! work. The detector uses [`ridge`] (every scale at full resolution): the
//! reduced form cut a crack of the epoch twin (docs/cracks.md). The working memory is that of one tile per thread; the outputs
//! (response, normal) are whole-image arrays.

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

/// Scales from this one up (pixels) are filtered on the image reduced 2 x 2
/// ([`ridge`]); below it at full resolution.
pub const HALF_RES_FROM: f64 = 3.0;

/// The Gaussian blur (pixels) before the image is reduced 2 x 2: the 2 x 2
/// mean alone lets the texture's fine detail (specks, 2-4 px) alias into the
/// reduced image's low frequencies, which moved weak responses near the
/// growth threshold by up to a third and cut cracks where a speck crossed
/// them; after this blur the aliased part is some 7x smaller.
const PRE_BLUR: f64 = 1.0;

/// The scale on the 2 x 2 reduced image (its pixels) that, after the
/// pre-blur and the 2 x 2 mean (variance 0.25 px^2 per axis), gives `sigma`
/// at full resolution.
fn half_sigma(sigma: f64) -> f64 {
    (sigma * sigma - PRE_BLUR * PRE_BLUR - 0.25).max(0.25).sqrt() / 2.0
}

/// The reach of the filter (full-resolution pixels) plus 2, rounded up to
/// even so that every tile's reduced image is cut on the whole image's 2 x 2
/// grid.
fn margin(sigmas: &[f64], half_from: f64) -> usize {
    let reach = sigmas
        .iter()
        .map(|&s| {
            if s >= half_from {
                // the reduced kernel, the pre-blur, the 2 x 2 mean and the interpolation
                2 * (4.0 * half_sigma(s)).ceil() as usize + (4.0 * PRE_BLUR).ceil() as usize + 4
            } else {
                (4.0 * s.max(1.0)).ceil() as usize
            }
        })
        .fold(4, usize::max);
    (reach + 3) & !1
}

/// `sub` (`w x h`) blurred ([`PRE_BLUR`], clamped borders) and reduced by
/// its 2 x 2 means, the last row/column of an odd size from the edge pixel
/// repeated.
fn reduce(sub: &[f32], w: usize, h: usize) -> (Vec<f32>, usize, usize) {
    let (r, g, _, _) = kernels(PRE_BLUR);
    let g: Vec<f32> = g.iter().map(|v| *v as f32).collect();
    // along the rows, then down the columns
    let mut tmp = vec![0f32; w * h];
    for y in 0..h {
        let row = &sub[y * w..(y + 1) * w];
        for (x, o) in tmp[y * w..(y + 1) * w].iter_mut().enumerate() {
            *o = g.iter().enumerate().map(|(k, c)| c * row[(x + k).saturating_sub(r).min(w - 1)]).sum();
        }
    }
    let mut blurred = vec![0f32; w * h];
    for y in 0..h {
        for (k, c) in g.iter().enumerate() {
            let yy = (y + k).saturating_sub(r).min(h - 1);
            let (src, dst) = (&tmp[yy * w..(yy + 1) * w], &mut blurred[y * w..(y + 1) * w]);
            for (o, v) in dst.iter_mut().zip(src) {
                *o += c * v;
            }
        }
    }
    let sub = &blurred;
    let (hw, hh) = (w.div_ceil(2), h.div_ceil(2));
    let mut out = vec![0f32; hw * hh];
    for y in 0..hh {
        let (r0, r1) = (2 * y * w, (2 * y + 1).min(h - 1) * w);
        for (x, o) in out[y * hw..(y + 1) * hw].iter_mut().enumerate() {
            let (c0, c1) = (2 * x, (2 * x + 1).min(w - 1));
            *o = 0.25 * (sub[r0 + c0] + sub[r0 + c1] + sub[r1 + c0] + sub[r1 + c1]);
        }
    }
    (out, hw, hh)
}

/// Cubic (Catmull-Rom) interpolation taps from full-resolution index `s`
/// (pixel centre `s + 0.5`) onto the reduced grid of `n` pixels (centres
/// `2 i + 1`): four indices (clamped) and their weights. Cubic, not linear:
/// linear interpolation between samples 2 px apart flattens a 7 px wide
/// crack's curvature peak by up to 10 %, the cubic by < 2 % (the test below).
fn taps_half(s: usize, n: usize) -> ([usize; 4], [f32; 4]) {
    let f = ((s as f64 - 0.5) / 2.0).clamp(0.0, (n - 1) as f64);
    let i0 = (f.floor() as usize).min(n - 1);
    let t = (f - i0 as f64) as f32;
    let (t2, t3) = (t * t, t * t * t);
    let w = [
        0.5 * (-t3 + 2.0 * t2 - t),
        0.5 * (3.0 * t3 - 5.0 * t2 + 2.0),
        0.5 * (-3.0 * t3 + 4.0 * t2 + t),
        0.5 * (t3 - t2),
    ];
    let i = |k: isize| (i0 as isize + k).clamp(0, n as isize - 1) as usize;
    ([i(-1), i(0), i(1), i(2)], w)
}

/// `f` (`hw` wide) interpolated along its rows at the tile's `cols`
/// ([`taps_half`]): one row of `cols.len()` values per row of `f`.
fn along_rows(f: &[f32], hw: usize, cols: &[([usize; 4], [f32; 4])]) -> Vec<f32> {
    let hh = f.len() / hw;
    let mut out = Vec::with_capacity(hh * cols.len());
    for r in 0..hh {
        let row = &f[r * hw..(r + 1) * hw];
        out.extend(cols.iter().map(|(i, w)| w[0] * row[i[0]] + w[1] * row[i[1]] + w[2] * row[i[2]] + w[3] * row[i[3]]));
    }
    out
}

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
    half_from: f64,
    x0: usize,
    y0: usize,
    tile: usize,
    deriv: Derivatives,
) -> TileOut {
    let margin = margin(sigmas, half_from);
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
    let reduced = sigmas.iter().any(|&s| s >= half_from).then(|| reduce(&sub, w, h));
    let mut resp = vec![0f32; tw];
    for (si, &sigma) in sigmas.iter().enumerate() {
        match &reduced {
            Some((half, hw, hh)) if sigma >= half_from => {
                // derivatives on the reduced grid (per reduced pixel: a
                // second derivative is 4x, a first 2x the full-resolution
                // one), interpolated to the tile's pixels: along the rows
                // once per reduced row, then down the columns
                let (hw, hh) = (*hw, *hh);
                let cols: Vec<_> = (0..tw).map(|x| taps_half(x0 + x - ax, hw)).collect();
                let fields = deriv(half, hw, hh, half_sigma(sigma)).map(|f| along_rows(&f, hw, &cols));
                let mut rows: [Vec<f32>; 5] = std::array::from_fn(|_| vec![0f32; tw]);
                for y in 0..th {
                    let (r, v) = taps_half(y0 + y - ay, hh);
                    for ((row, f), unit) in rows.iter_mut().zip(&fields).zip([0.25f32, 0.25, 0.25, 0.5, 0.5]) {
                        let [f0, f1, f2, f3] = r.map(|r| &f[r * tw..(r + 1) * tw]);
                        let v = v.map(|v| v * unit);
                        for (x, o) in row.iter_mut().enumerate() {
                            *o = v[0] * f0[x] + v[1] * f1[x] + v[2] * f2[x] + v[3] * f3[x];
                        }
                    }
                    let [a, b, c, d, e] = &rows;
                    keep_best(&mut t, y, si, sigma as f32, [a, b, c, d, e], &mut resp);
                }
            }
            _ => {
                let fields = deriv(&sub, w, h, sigma);
                for y in 0..th {
                    let q = (y0 + y - ay) * w + (x0 - ax);
                    let row = std::array::from_fn(|k| &fields[k][q..q + tw]);
                    keep_best(&mut t, y, si, sigma as f32, row, &mut resp);
                }
            }
        }
    }
    t.normal = normals(&t);
    t.hessian = Vec::new();
    t
}

/// Filter the whole image (intensities > 0), tile by tile in parallel,
/// every scale at full resolution: the detector's filter.
pub fn ridge(data: &[f32], width: usize, height: usize, sigmas: &[f64]) -> Ridge {
    ridge_tiled(data, width, height, sigmas, f64::INFINITY, TILE, derivatives)
}

/// [`ridge`] with the scales from [`HALF_RES_FROM`] up on the image
/// reduced 2 x 2 (a quarter of the pixels and half the kernel: the coarse
/// scales cost an eighth; 1.6x faster in all). Not the detector's: on the
/// epoch twin it cut a 0.6 m crack that [`ridge`] finds whole into two
/// pieces (docs/cracks.md); kept, tested and benchmarked for that work.
#[doc(hidden)]
pub fn ridge_reduced(data: &[f32], width: usize, height: usize, sigmas: &[f64]) -> Ridge {
    ridge_tiled(data, width, height, sigmas, HALF_RES_FROM, TILE, derivatives)
}

/// [`ridge`] through the slow reference convolution (f64, five
/// passes a scale): the oracle of the fast one, and the bench's baseline.
#[doc(hidden)]
pub fn ridge_reference(data: &[f32], width: usize, height: usize, sigmas: &[f64]) -> Ridge {
    ridge_tiled(data, width, height, sigmas, f64::INFINITY, TILE, derivatives_reference)
}

fn ridge_tiled(
    data: &[f32],
    width: usize,
    height: usize,
    sigmas: &[f64],
    half_from: f64,
    tile: usize,
    deriv: Derivatives,
) -> Ridge {
    let log: Vec<f32> = data.iter().map(|v| -(v.max(1e-3)).ln()).collect();
    let mut origins = Vec::new();
    for y0 in (0..height).step_by(tile) {
        for x0 in (0..width).step_by(tile) {
            origins.push((x0, y0));
        }
    }
    let tiles: Vec<TileOut> = origins
        .par_iter()
        .map(|&(x0, y0)| filter_tile(&log, width, height, sigmas, half_from, x0, y0, tile, deriv))
        .collect();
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

    /// Tiling changes nothing: a 1101 x 699 image (odd sizes: the reduced
    /// image's last row and column are half pixels) in tiles of 512 (three
    /// across, two down) gives exactly the response of one tile holding
    /// the whole image, with the coarse scale at full resolution and on the
    /// reduced image.
    #[test]
    fn tiles_with_margin_match_the_whole_image() {
        let (w, h) = (1101usize, 699usize);
        let mut rng = tunnelrecon_geometry::rng::Rng::new(5);
        let data: Vec<f32> = (0..w * h).map(|_| 1000.0 + rng.uniform(0.0, 300.0) as f32).collect();
        let sig = [1.0, 3.0, 7.5];
        for half_from in [f64::INFINITY, HALF_RES_FROM] {
            let tiled = ridge_tiled(&data, w, h, &sig, half_from, 512, derivatives);
            let whole = ridge_tiled(&data, w, h, &sig, half_from, 2048, derivatives);
            assert!(tiled.response.iter().filter(|v| **v > 0.0).count() > 1000);
            assert!(tiled.scale.iter().filter(|s| **s == 2).count() > 100, "the coarsest scale wins somewhere");
            assert_eq!(tiled.response, whole.response);
            assert_eq!(tiled.scale, whole.scale);
        }
    }

    /// The coarse scales on the reduced image against all scales at full
    /// resolution, on a synthetic lining with cracks 0.1-5 px wide: where
    /// either responds above the growth threshold (0.035) the responses
    /// agree within 5 % of the largest, the normals within 5 degrees at
    /// 99 % of those pixels.
    #[test]
    fn reduced_coarse_scales_match_full_resolution() {
        let syn = crate::synth::render(&crate::synth::Scene { size: 700, ..crate::synth::Scene::new(4) });
        let (w, h, d) = (syn.image.width, syn.image.height, &syn.image.data);
        let sig = [1.0, 1.5, 2.25, 3.4, 5.0, 7.5];
        let (half, full) = (ridge_reduced(d, w, h, &sig), ridge(d, w, h, &sig));
        let top = full.response.iter().cloned().fold(0.0f32, f32::max);
        let strong: Vec<usize> = (0..w * h).filter(|&i| full.response[i].max(half.response[i]) > 0.035).collect();
        let worst = strong.iter().map(|&i| (half.response[i] - full.response[i]).abs()).fold(0.0f32, f32::max);
        let coarse = strong.iter().filter(|&&i| full.scale[i] >= 3).count();
        let turned = strong
            .iter()
            .filter(|&&i| {
                let (a, b) = (half.normal[i], full.normal[i]);
                (a[0] * b[0] + a[1] * b[1]).abs() < 5f32.to_radians().cos()
            })
            .count();
        println!(
            "{} strong pixels ({coarse} at a coarse scale): worst response difference {worst:.4} of {top:.4}, normals > 5 deg off at {turned}",
            strong.len()
        );
        assert!(coarse > 500, "the coarse scales matter in this scene: {coarse}");
        assert!(worst <= 0.05 * top, "response differs by {worst} (largest {top})");
        assert!(turned as f64 <= 0.01 * strong.len() as f64, "normals turned at {turned} of {}", strong.len());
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
