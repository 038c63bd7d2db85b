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
//! kept: the row passes are computed at the core's columns only (on its
//! rows and the kernel's radius more above and below), the column passes
//! on the core only, so the margin costs only the row passes' reads. The
//! working memory is that of one tile per thread; the outputs (response,
//! normal) are whole-image arrays.
//!
//! (The coarse scales on a 2 x 2 reduced image were tried, 1.6x faster, and
//! dropped: they cut a crack of the epoch twin; docs/cracks.md.)

use rayon::prelude::*;

/// The most a tile of the filter spans on a side (pixels): an image is cut
/// into the fewest tiles of at most this side, of equal sides. (Larger
/// tiles filter fewer margin pixels but were slower: 1024 px tiles took
/// 1.35 times the CPU of 512 px ones on the paper crop, their passes'
/// images no longer in the core's cache.)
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
/// that way). With `Z` the `anti` outputs start at 0 (what they held is
/// not read: the buffers are reused from scale to scale).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn fold<'a, const CHUNK: usize, const S: usize, const A: usize, const Z: bool>(
    sym: [&mut [f32]; S],
    c_sym: [&[f32]; S],
    mut anti: [&mut [f32]; A],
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
        if !Z {
            for k in 0..A {
                t[k].copy_from_slice(&anti[k][x0..x0 + CHUNK]);
            }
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
    if Z {
        for a in &mut anti {
            a[full..n].fill(0.0);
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

/// Columns `xs..xs + n` of the row passes' row holding row `y - j`
/// (`up`: `y + j`) of the `h` rows of the tile, clamped to them, as a
/// function of `j`; the row passes hold the tile's rows from `ry0`, `cw`
/// columns each.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn row_at<'a>(
    src: &'a [f32],
    y: usize,
    ry0: usize,
    h: usize,
    cw: usize,
    xs: usize,
    n: usize,
    up: bool,
) -> impl Fn(usize) -> &'a [f32] {
    move |j| {
        let yy = if up { (y + j).min(h - 1) } else { y.saturating_sub(j) };
        let o = (yy - ry0) * cw + xs;
        &src[o..o + n]
    }
}

/// The column passes run over strips of this many columns, top to bottom
/// in each: the `2 r + 1` rows a pass reads for an output row stay in the
/// core's L1/L2 cache (61 rows of a 1280 px tile are 300 kB; of a strip,
/// 62 kB), and each pixel's sums are the same.
const STRIP: usize = 256;

/// [`filter_tile`] with the derivatives of [`derivatives_portable`],
/// compiled for the best SIMD this CPU has (chosen at run time: AVX-512,
/// AVX2, else the portable form). The whole tile (the passes and each
/// scale's response and its keeping) runs in the chosen form.
fn tile_dispatched(log: &[f32], width: usize, height: usize, sigmas: &[f64], tile: Tile) -> TileOut {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx512f") {
        return tile_avx512(log, width, height, sigmas, tile);
    }
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        return tile_avx2(log, width, height, sigmas, tile);
    }
    tile_portable(log, width, height, sigmas, tile)
}

/// [`filter_tile`] as the default x86-64 target (SSE2) or another
/// architecture compiles it.
fn tile_portable(log: &[f32], width: usize, height: usize, sigmas: &[f64], tile: Tile) -> TileOut {
    filter_tile::<Portable<CHUNK>>(log, width, height, sigmas, tile)
}

/// [`tile_portable`] compiled for AVX2 (8 lanes where the default
/// x86-64 target has SSE2's 4), chosen at run time (AVX-512 first, below):
/// the same operations in the same order for every pixel (neither form
/// enables fused multiply-add, and Rust never contracts `a * b + c`), so
/// the same bits on every CPU (tested against the portable form).
#[cfg(target_arch = "x86_64")]
#[allow(unsafe_code)]
fn tile_avx2(log: &[f32], width: usize, height: usize, sigmas: &[f64], tile: Tile) -> TileOut {
    #[target_feature(enable = "avx2")]
    fn inner(log: &[f32], width: usize, height: usize, sigmas: &[f64], tile: Tile) -> TileOut {
        filter_tile::<Portable<CHUNK>>(log, width, height, sigmas, tile)
    }
    // SAFETY: only called after `is_x86_feature_detected!("avx2")` (the
    // function's only requirement is that the CPU has AVX2)
    unsafe { inner(log, width, height, sigmas, tile) }
}

#[cfg(target_arch = "x86_64")]
#[allow(unsafe_code)]
fn tile_avx512(log: &[f32], width: usize, height: usize, sigmas: &[f64], tile: Tile) -> TileOut {
    #[target_feature(enable = "avx512f")]
    fn inner(log: &[f32], width: usize, height: usize, sigmas: &[f64], tile: Tile) -> TileOut {
        filter_tile::<Portable<CHUNK_AVX512>>(log, width, height, sigmas, tile)
    }
    // SAFETY: only called after `is_x86_feature_detected!("avx512f")` (the
    // function's only requirement is that the CPU has AVX-512F)
    unsafe { inner(log, width, height, sigmas, tile) }
}

/// The five derivative images `[dxx, dyy, dxy, dx, dy]` of `sub` at one
/// scale, separable with clamped borders: the row passes `g`, `g'`, `g''`
/// then five column passes, each kernel folded on its symmetry (`g`, `g''`
/// even, `g'` odd: half the products) and the kernels of one pass sharing
/// their loads. f32 throughout (the reference below is f64).
/// A tile's working images, allocated once a tile and reused by each
/// scale: the row passes `g`, `g'`, `g''` (the core's columns, its rows
/// and `r` more on each side) and the five derivative images `[dxx, dyy,
/// dxy, dx, dy]` (the core).
struct Scratch {
    rows: [Vec<f32>; 3],
    out: [Vec<f32>; 5],
}

impl Scratch {
    fn new(rows: usize, core: usize) -> Self {
        Self { rows: std::array::from_fn(|_| vec![0f32; rows]), out: std::array::from_fn(|_| vec![0f32; core]) }
    }
}

/// The part `[x0, x0 + w) x [y0, y0 + h)` of the `sub` image (the tile
/// with its margin) whose derivatives are wanted: the tile's core.
#[derive(Debug, Clone, Copy)]
struct Core {
    x0: usize,
    y0: usize,
    w: usize,
    h: usize,
}

/// `dst = k * src` (a pass's centre tap).
#[inline(always)]
fn scaled(dst: &mut [f32], src: &[f32], k: f32) {
    for (d, v) in dst.iter_mut().zip(src) {
        *d = k * v;
    }
}

/// The five derivative images `[dxx, dyy, dxy, dx, dy]` at one scale, on
/// the `core` of the `w x h` image `sub`, into `sc.out` (`core.w x
/// core.h`), separable with clamped borders (at `sub`'s edges): the row
/// passes `g`, `g'`, `g''` on the rows the column passes read (the core's
/// and `r` more above and below, clamped), at the core's columns only,
/// then five column passes on the core, each kernel folded on its symmetry
/// (`g`, `g''` even, `g'` odd: half the products) and the kernels of one
/// pass sharing their loads. A pixel's sums are those of the passes over
/// the whole of `sub` (the same taps in the same order): only what the
/// core does not need is left out. f32 throughout (the reference below is
/// f64).
#[inline(always)]
fn derivatives_portable<const CHUNK: usize>(sub: &[f32], w: usize, h: usize, sigma: f64, core: Core, sc: &mut Scratch) {
    let (r, g, g1, g2) = kernels(sigma);
    let f = |k: &[f64]| k[r..].iter().map(|v| *v as f32).collect::<Vec<f32>>();
    // the kernels' right halves: k[0] the centre (0 for g')
    let (g, g1, g2) = (f(&g), f(&g1), f(&g2));
    let Core { x0: cx, y0: cy, w: cw, h: ch } = core;
    // the rows the column passes read: [ry0, ry1) of sub
    let (ry0, ry1) = (cy.saturating_sub(r), (cy + ch + r).min(h));
    let nr = ry1 - ry0;
    let [xg, xg1, xg2] = &mut sc.rows;
    let (xg, xg1, xg2) = (&mut xg[..nr * cw], &mut xg1[..nr * cw], &mut xg2[..nr * cw]);
    let mut pad = vec![0f32; w + 2 * r];
    for (k, y) in (ry0..ry1).enumerate() {
        let row = &sub[y * w..(y + 1) * w];
        pad[..r].fill(row[0]);
        pad[r..r + w].copy_from_slice(row);
        pad[r + w..].fill(row[w - 1]);
        let rows = k * cw..(k + 1) * cw;
        let (a, b, e) = (&mut xg[rows.clone()], &mut xg1[rows.clone()], &mut xg2[rows]);
        // the centre taps initialise the even passes, the odd ones start at 0
        // (no zeroing pass over memory)
        scaled(a, &row[cx..cx + cw], g[0]);
        scaled(e, &row[cx..cx + cw], g2[0]);
        let pad = &pad;
        fold::<CHUNK, 2, 1, true>(
            [a, e],
            [&g, &g2],
            [b],
            [&g1],
            r,
            cw,
            |j| &pad[cx + r - j..cx + r - j + cw],
            |j| &pad[cx + r + j..cx + r + j + cw],
        );
    }
    let (xg, xg1, xg2) = (&*xg, &*xg1, &*xg2);
    let [dxx, dyy, dxy, dx, dy] = &mut sc.out;
    let (dxx, dyy, dxy, dx, dy) =
        (&mut dxx[..cw * ch], &mut dyy[..cw * ch], &mut dxy[..cw * ch], &mut dx[..cw * ch], &mut dy[..cw * ch]);
    for y in 0..ch {
        // row y of the core is row `cy + y` of sub, row `cy + y - ry0` of the row passes
        let (src, dst) = ((cy + y - ry0) * cw..(cy + y - ry0 + 1) * cw, y * cw..(y + 1) * cw);
        scaled(&mut dxx[dst.clone()], &xg2[src.clone()], g[0]);
        scaled(&mut dyy[dst.clone()], &xg[src.clone()], g2[0]);
        scaled(&mut dx[dst], &xg1[src], g[0]);
    }
    for xs in (0..cw).step_by(STRIP) {
        let n = STRIP.min(cw - xs);
        let at = |src, y, up| row_at(src, cy + y, ry0, h, cw, xs, n, up);
        for y in 0..ch {
            let cols = y * cw + xs..y * cw + xs + n;
            let (oxx, oyy, oxy, ox, oy) = (
                &mut dxx[cols.clone()],
                &mut dyy[cols.clone()],
                &mut dxy[cols.clone()],
                &mut dx[cols.clone()],
                &mut dy[cols.clone()],
            );
            fold::<CHUNK, 1, 1, true>([oyy], [&g2], [oy], [&g1], r, n, at(xg, y, false), at(xg, y, true));
            fold::<CHUNK, 1, 1, true>([ox], [&g], [oxy], [&g1], r, n, at(xg1, y, false), at(xg1, y, true));
            fold::<CHUNK, 1, 0, true>([oxx], [&g], [], [], r, n, at(xg2, y, false), at(xg2, y, true));
        }
    }
}

/// The slow reference of [`derivatives_portable`] (the filter as first written:
/// five separable passes over the whole of `sub`, each in f64 with clamped
/// indices), for the tests and the bench; the core cut out.
fn derivatives_reference(sub: &[f32], w: usize, h: usize, sigma: f64, core: Core, sc: &mut Scratch) {
    let (r, g, g1, g2) = kernels(sigma);
    let whole = [
        conv_reference(sub, w, h, r, &g2, &g),
        conv_reference(sub, w, h, r, &g, &g2),
        conv_reference(sub, w, h, r, &g1, &g1),
        conv_reference(sub, w, h, r, &g1, &g),
        conv_reference(sub, w, h, r, &g, &g1),
    ];
    for (o, f) in sc.out.iter_mut().zip(&whole) {
        for y in 0..core.h {
            let q = (core.y0 + y) * w + core.x0;
            o[y * core.w..(y + 1) * core.w].copy_from_slice(&f[q..q + core.w]);
        }
    }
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

/// How a tile's derivatives are computed: a trait of types, not a function
/// value, so that [`filter_tile`] inlines them (a function passed as a
/// value is called, compiled without the caller's SIMD).
trait Deriv {
    fn run(sub: &[f32], w: usize, h: usize, sigma: f64, core: Core, sc: &mut Scratch);
}

/// [`derivatives_portable`] with chunks of `C` pixels.
struct Portable<const C: usize>;

impl<const C: usize> Deriv for Portable<C> {
    #[inline(always)]
    fn run(sub: &[f32], w: usize, h: usize, sigma: f64, core: Core, sc: &mut Scratch) {
        derivatives_portable::<C>(sub, w, h, sigma, core, sc);
    }
}

/// [`derivatives_reference`].
struct Reference;

impl Deriv for Reference {
    fn run(sub: &[f32], w: usize, h: usize, sigma: f64, core: Core, sc: &mut Scratch) {
        derivatives_reference(sub, w, h, sigma, core, sc);
    }
}

/// A tile's part of the image (its core, without the margin).
#[derive(Debug, Clone, Copy)]
struct Tile {
    x0: usize,
    y0: usize,
    w: usize,
    h: usize,
}

struct TileOut {
    tile: Tile,
    response: Vec<f32>,
    /// the best scale's Hessian `dyy`, `dxy`, `dxx` (while the tile is
    /// filtered; three arrays, so that keeping them vectorises)
    hessian: [Vec<f32>; 3],
    normal: Vec<[f32; 2]>,
    scale: Vec<u8>,
}

/// The derivatives of one scale along one row of the tile:
/// `[dxx, dyy, dxy, dx, dy]`, each `tw` long.
type Row<'a> = [&'a [f32]; 5];

/// One scale's response along row `y` of the tile into the tile's best so
/// far: `R` from the Hessian `[[dyy, dxy], [dxy, dxx]]` (rows, cols) and the
/// gradient (where `l1 >= 0` it is `<= 0`: no ridge), computed branch-free
/// over the row (it vectorises) into `resp`, then kept where it beats the
/// best (which starts at 0), branch-free too (a select per pixel); the best
/// scale's Hessian is kept for its normal ([`normals`]).
#[inline(always)]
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
    let o = y * t.tile.w;
    let [ha, hb, hc] = &mut t.hessian;
    let (best, scale) = (&mut t.response[o..o + n], &mut t.scale[o..o + n]);
    let (ha, hb, hc) = (&mut ha[o..o + n], &mut hb[o..o + n], &mut hc[o..o + n]);
    let s = si as u8;
    for x in 0..n {
        let r = resp[x];
        let better = r > best[x];
        best[x] = if better { r } else { best[x] };
        ha[x] = if better { dyy[x] } else { ha[x] };
        hb[x] = if better { dxy[x] } else { hb[x] };
        hc[x] = if better { dxx[x] } else { hc[x] };
        scale[x] = if better { s } else { scale[x] };
    }
}

/// The unit eigenvector of the kept Hessian's most negative eigenvalue
/// (across the ridge) at every pixel that responded; `[0, 0]` where none
/// did.
fn normals(t: &TileOut) -> Vec<[f32; 2]> {
    let [ha, hb, hc] = &t.hessian;
    (0..t.response.len())
        .map(|i| {
            if t.response[i] <= 0.0 {
                return [0.0, 0.0];
            }
            let (a, b, c) = (f64::from(ha[i]), f64::from(hb[i]), f64::from(hc[i]));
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

/// Filter one tile (its core `tile` of the `width x height` log image,
/// with the margin of the kernels' reach around it) at every scale, the
/// derivatives by `deriv`. Inlined into each compiled form of
/// [`tile_dispatched`], so that the response's arithmetic runs in that
/// form's SIMD too.
#[inline(always)]
fn filter_tile<D: Deriv>(log: &[f32], width: usize, height: usize, sigmas: &[f64], tile: Tile) -> TileOut {
    let margin = (4.0 * sigmas.iter().cloned().fold(1.0, f64::max)).ceil() as usize + 2;
    let Tile { x0, y0, w: tw, h: th } = tile;
    let (ax, ay) = (x0.saturating_sub(margin), y0.saturating_sub(margin));
    let (bx, by) = ((x0 + tw + margin).min(width), (y0 + th + margin).min(height));
    let (w, h) = (bx - ax, by - ay);
    let mut sub = Vec::with_capacity(w * h);
    for y in 0..h {
        sub.extend_from_slice(&log[(ay + y) * width + ax..(ay + y) * width + bx]);
    }
    let mut t = TileOut {
        tile,
        response: vec![0f32; tw * th],
        hessian: std::array::from_fn(|_| vec![0f32; tw * th]),
        normal: Vec::new(),
        scale: vec![0u8; tw * th],
    };
    let mut resp = vec![0f32; tw];
    // the core's rows and up to the margin more above and below
    let mut sc = Scratch::new((th + 2 * margin).min(h) * tw, th * tw);
    let core = Core { x0: x0 - ax, y0: y0 - ay, w: tw, h: th };
    for (si, &sigma) in sigmas.iter().enumerate() {
        D::run(&sub, w, h, sigma, core, &mut sc);
        let fields = &sc.out;
        for y in 0..th {
            let q = y * tw;
            let row = std::array::from_fn(|k| &fields[k][q..q + tw]);
            keep_best(&mut t, y, si, sigma as f32, row, &mut resp);
        }
    }
    t.normal = normals(&t);
    t.hessian = Default::default();
    t
}

/// Filter the whole image (intensities > 0), tile by tile in parallel.
pub fn ridge(data: &[f32], width: usize, height: usize, sigmas: &[f64]) -> Ridge {
    ridge_tiled(data, width, height, sigmas, TILE, tile_dispatched)
}

/// [`ridge`] without the run-time choice of AVX2: the code the default
/// x86-64 target (SSE2) or another architecture runs, for the test that
/// both give the same bits and for the bench.
pub fn ridge_portable(data: &[f32], width: usize, height: usize, sigmas: &[f64]) -> Ridge {
    ridge_tiled(data, width, height, sigmas, TILE, tile_portable)
}

/// [`ridge`] through the slow reference convolution (f64, five
/// passes a scale): the oracle of the fast one, and the bench's baseline.
#[doc(hidden)]
pub fn ridge_reference(data: &[f32], width: usize, height: usize, sigmas: &[f64]) -> Ridge {
    fn reference(log: &[f32], width: usize, height: usize, sigmas: &[f64], tile: Tile) -> TileOut {
        filter_tile::<Reference>(log, width, height, sigmas, tile)
    }
    ridge_tiled(data, width, height, sigmas, TILE, reference)
}

type TileFilter = fn(&[f32], usize, usize, &[f64], Tile) -> TileOut;

/// The tiles' origins and sides along a side of `n` pixels: the fewest of
/// at most `tile` pixels, of equal sides (the last one shorter by the
/// rest of the division).
fn spans(n: usize, tile: usize) -> Vec<(usize, usize)> {
    let side = n.div_ceil(n.div_ceil(tile).max(1)).max(1);
    (0..n).step_by(side).map(|a| (a, side.min(n - a))).collect()
}

fn ridge_tiled(data: &[f32], width: usize, height: usize, sigmas: &[f64], tile: usize, f: TileFilter) -> Ridge {
    let log: Vec<f32> = data.iter().map(|v| -(v.max(1e-3)).ln()).collect();
    let mut tiles = Vec::new();
    for &(y0, h) in &spans(height, tile) {
        for &(x0, w) in &spans(width, tile) {
            tiles.push(Tile { x0, y0, w, h });
        }
    }
    let tiles: Vec<TileOut> = tiles.par_iter().map(|&t| f(&log, width, height, sigmas, t)).collect();
    let mut out = Ridge {
        width,
        height,
        response: vec![0.0; width * height],
        normal: vec![[1.0, 0.0]; width * height],
        scale: vec![0; width * height],
    };
    for t in tiles {
        let Tile { x0, y0, w, h } = t.tile;
        for y in 0..h {
            let dst = (y0 + y) * width + x0;
            out.response[dst..dst + w].copy_from_slice(&t.response[y * w..(y + 1) * w]);
            out.normal[dst..dst + w].copy_from_slice(&t.normal[y * w..(y + 1) * w]);
            out.scale[dst..dst + w].copy_from_slice(&t.scale[y * w..(y + 1) * w]);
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
        let tiled = ridge_tiled(&data, w, h, &sig, 512, tile_dispatched);
        let whole = ridge_tiled(&data, w, h, &sig, 2048, tile_dispatched);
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
