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

/// Pixels whose taps are summed together in registers by [`fold`] (16
/// registers of 8 or 4 lanes: more spills them).
const CHUNK: usize = 16;
/// The same with AVX-512's 32 registers of 16 lanes.
const CHUNK_AVX512: usize = 64;

/// Over the taps `j = 1..=r`, `sym[k][x] += c_sym[k][j] * (hi(j)[x] +
/// lo(j)[x])` and `anti[k][x] += c_anti[k][j] * (hi(j)[x] - lo(j)[x])` for
/// `x < n`: symmetric and antisymmetric kernels sharing their loads. The
/// taps run innermost over [`CHUNK`] pixels held in registers, so an output
/// is read and written once a chunk instead of once a tap; each pixel still
/// adds its taps in the order `j = 1, 2, ..`, so the sums are the same bits
/// as with the taps outermost (the tail of a row, under a chunk, is done
/// that way).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn fold<'a, const CHUNK: usize, const S: usize, const A: usize>(
    sym: [&mut [f32]; S],
    c_sym: [&[f32]; S],
    anti: [&mut [f32]; A],
    c_anti: [&[f32]; A],
    r: usize,
    n: usize,
    lo: impl Fn(usize) -> &'a [f32],
    hi: impl Fn(usize) -> &'a [f32],
) {
    let full = n - n % CHUNK;
    for x0 in (0..full).step_by(CHUNK) {
        let mut s = [[0f32; CHUNK]; S];
        let mut t = [[0f32; CHUNK]; A];
        for k in 0..S {
            s[k].copy_from_slice(&sym[k][x0..x0 + CHUNK]);
        }
        for k in 0..A {
            t[k].copy_from_slice(&anti[k][x0..x0 + CHUNK]);
        }
        for j in 1..=r {
            let (Some(l), Some(h)) = (lo(j)[x0..].first_chunk::<CHUNK>(), hi(j)[x0..].first_chunk::<CHUNK>()) else {
                continue;
            };
            for k in 0..S {
                let c = c_sym[k][j];
                for i in 0..CHUNK {
                    s[k][i] += c * (h[i] + l[i]);
                }
            }
            for k in 0..A {
                let c = c_anti[k][j];
                for i in 0..CHUNK {
                    t[k][i] += c * (h[i] - l[i]);
                }
            }
        }
        for k in 0..S {
            sym[k][x0..x0 + CHUNK].copy_from_slice(&s[k]);
        }
        for k in 0..A {
            anti[k][x0..x0 + CHUNK].copy_from_slice(&t[k]);
        }
    }
    for j in 1..=r {
        let (l, h) = (&lo(j)[full..n], &hi(j)[full..n]);
        for k in 0..S {
            let c = c_sym[k][j];
            for ((o, l), h) in sym[k][full..n].iter_mut().zip(l).zip(h) {
                *o += c * (h + l);
            }
        }
        for k in 0..A {
            let c = c_anti[k][j];
            for ((o, l), h) in anti[k][full..n].iter_mut().zip(l).zip(h) {
                *o += c * (h - l);
            }
        }
    }
}

/// Row `y - j` (`up`: `y + j`) of a `w x h` field as a function of `j`,
/// clamped at its edges.
#[inline(always)]
fn row_at<'a>(src: &'a [f32], y: usize, w: usize, h: usize, up: bool) -> impl Fn(usize) -> &'a [f32] {
    move |j| {
        let r = if up { (y + j).min(h - 1) } else { y.saturating_sub(j) };
        &src[r * w..(r + 1) * w]
    }
}

/// The five derivative images `[dxx, dyy, dxy, dx, dy]` of `sub` at one
/// scale, separable with clamped borders: the row passes `g`, `g'`, `g''`
/// then five column passes, each kernel folded on its symmetry (`g`, `g''`
/// even, `g'` odd: half the products) and the kernels of one pass sharing
/// their loads. f32 throughout (the reference below is f64).
fn derivatives(sub: &[f32], w: usize, h: usize, sigma: f64) -> [Vec<f32>; 5] {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx512f") {
        return derivatives_avx512(sub, w, h, sigma);
    }
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        return derivatives_avx2(sub, w, h, sigma);
    }
    derivatives_portable::<CHUNK>(sub, w, h, sigma)
}

/// [`derivatives_portable`] compiled for AVX2 (8 lanes where the default
/// x86-64 target has SSE2's 4), chosen at run time (AVX-512 first, below):
/// the same operations in the same order for every pixel (neither form
/// enables fused multiply-add, and Rust never contracts `a * b + c`), so
/// the same bits on every CPU (tested against the portable form).
#[cfg(target_arch = "x86_64")]
#[allow(unsafe_code)]
fn derivatives_avx2(sub: &[f32], w: usize, h: usize, sigma: f64) -> [Vec<f32>; 5] {
    #[target_feature(enable = "avx2")]
    fn inner(sub: &[f32], w: usize, h: usize, sigma: f64) -> [Vec<f32>; 5] {
        derivatives_portable::<CHUNK>(sub, w, h, sigma)
    }
    // SAFETY: only called after `is_x86_feature_detected!("avx2")` (the
    // function's only requirement is that the CPU has AVX2)
    unsafe { inner(sub, w, h, sigma) }
}

#[cfg(target_arch = "x86_64")]
#[allow(unsafe_code)]
fn derivatives_avx512(sub: &[f32], w: usize, h: usize, sigma: f64) -> [Vec<f32>; 5] {
    #[target_feature(enable = "avx512f")]
    fn inner(sub: &[f32], w: usize, h: usize, sigma: f64) -> [Vec<f32>; 5] {
        derivatives_portable::<CHUNK_AVX512>(sub, w, h, sigma)
    }
    // SAFETY: only called after `is_x86_feature_detected!("avx512f")` (the
    // function's only requirement is that the CPU has AVX-512F)
    unsafe { inner(sub, w, h, sigma) }
}

#[inline(always)]
fn derivatives_portable<const CHUNK: usize>(sub: &[f32], w: usize, h: usize, sigma: f64) -> [Vec<f32>; 5] {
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
        let pad = &pad;
        fold::<CHUNK, 2, 1>(
            [a, e],
            [&g, &g2],
            [b],
            [&g1],
            r,
            w,
            |j| &pad[r - j..r - j + w],
            |j| &pad[r + j..r + j + w],
        );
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
        fold::<CHUNK, 1, 1>([oyy], [&g2], [oy], [&g1], r, w, row_at(&xg, y, w, h, false), row_at(&xg, y, w, h, true));
        fold::<CHUNK, 1, 1>([ox], [&g], [oxy], [&g1], r, w, row_at(&xg1, y, w, h, false), row_at(&xg1, y, w, h, true));
        fold::<CHUNK, 1, 0>([oxx], [&g], [], [], r, w, row_at(&xg2, y, w, h, false), row_at(&xg2, y, w, h, true));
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

/// [`ridge`] without the run-time choice of AVX2: the code the default
/// x86-64 target (SSE2) or another architecture runs, for the test that
/// both give the same bits and for the bench.
pub fn ridge_portable(data: &[f32], width: usize, height: usize, sigmas: &[f64]) -> Ridge {
    fn portable(sub: &[f32], w: usize, h: usize, sigma: f64) -> [Vec<f32>; 5] {
        derivatives_portable::<CHUNK>(sub, w, h, sigma)
    }
    ridge_tiled(data, width, height, sigmas, TILE, portable)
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
    fn the_avx2_filter_gives_the_portable_filters_bits() {
        let syn = crate::synth::render(&crate::synth::Scene { size: 600, ..crate::synth::Scene::new(5) });
        let (w, h, d) = (syn.image.width, syn.image.height, &syn.image.data);
        let sig = [1.0, 1.5, 2.25, 3.4, 5.0, 7.5];
        let (fast, port) = (ridge(d, w, h, &sig), ridge_portable(d, w, h, &sig));
        let bits = |r: &Ridge| r.response.iter().map(|v| v.to_bits()).collect::<Vec<u32>>();
        assert_eq!(bits(&fast), bits(&port));
        assert_eq!(fast.scale, port.scale);
        let nbits = |r: &Ridge| r.normal.iter().map(|v| [v[0].to_bits(), v[1].to_bits()]).collect::<Vec<_>>();
        assert_eq!(nbits(&fast), nbits(&port));
    }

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
