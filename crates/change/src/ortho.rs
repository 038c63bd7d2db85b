//! The two epochs' orthophotos registered to each other and differenced.
//!
//! Tiles of A's ortho on a regular grid are matched in B's by normalised
//! cross-correlation (NCC), around the geometric registration's prediction
//! (the prior: where B's ortho puts A's pixel after the ICP): first on 4 x 4
//! box-averaged copies over the whole search window, then at full resolution
//! within +-3 px of that, the peak refined to a fraction of a pixel by a
//! parabola through it and its two neighbours in each direction. A tile
//! counts when both windows are all data, A's is textured and the peak's NCC
//! is high; a tile more than `outlier_px` from the median of its used
//! neighbours is replaced by that median. The shifts between tile centres
//! are bilinear: the mapping errors of each epoch's cameras differ across
//! the block (a few millimetres), a single shift would not do.
//!
//! At a seam an ortho changes image, and with it the mapping error: the
//! shift jumps there (up to ~20 px on the twin). Given both orthos' seams
//! ([`SeamBands`]), each pixel of A has a label (A's image band there, and
//! B's at the pixel the shift takes it to): a tile that straddles a seam of
//! either is not used, a tile's neighbours are those of its own label, and
//! the field (shift, gain, mean) at a pixel is interpolated from the tiles of
//! the pixel's label only (bilinear where its four surrounding tiles share
//! it, else inverse-distance over the nearest ring of tiles that do).
//!
//! The difference, at each pixel of A: `(g B(p + s(p)) - A(p)) / m(p)`,
//! with `s` the shift field, `g` the tiles' brightness ratio `mean(A) /
//! mean(B)` (another exposure and lighting) and `m` A's tile mean, all
//! bilinear between tile centres; B sampled bilinearly. Units: A's local
//! mean brightness (a stain darkening the concrete by 30 % reads -0.3).
//! A sample that is clipped in either ortho (a saturated sensor: at or
//! above `saturation`) is not compared (NaN).
//!
//! Everything is read a window at a time through the caller's readers
//! (`read(row0, col0, rows, cols)`, samples row-major, 0 = no data): a
//! band of the difference at a time, never a whole ortho.

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// How the orthos are matched.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct OrthoRegParams {
    /// side of a matched tile (px)
    pub tile_px: u32,
    /// distance between tile centres (px)
    pub step_px: u32,
    /// search radius about the prior (px)
    pub search_px: u32,
    /// least NCC of a used tile
    pub min_ncc: f64,
    /// least standard deviation of A's tile over its mean
    pub min_contrast: f64,
    /// a tile this far (px) from its neighbours' median is replaced by it
    pub outlier_px: f64,
    /// samples at or above this are clipped (a saturated sensor): not compared
    pub saturation: u16,
}

impl Default for OrthoRegParams {
    fn default() -> Self {
        OrthoRegParams {
            tile_px: 128,
            step_px: 256,
            search_px: 40,
            min_ncc: 0.5,
            min_contrast: 0.03,
            outlier_px: 1.0,
            // 98 % of the 16-bit range (an 8-bit camera's 250 of 255)
            saturation: 64_224,
        }
    }
}

/// One tile of A matched in B.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TileMatch {
    /// A's pixel at the tile's centre (row, column)
    pub centre_px: [f64; 2],
    /// the prior's shift there (px, B = A + shift)
    pub prior_px: [f64; 2],
    /// the matched shift (px); the prior where the tile was not used
    pub shift_px: [f64; 2],
    /// the peak's NCC (NaN where the windows were not all data)
    pub ncc: f64,
    /// mean(A) / mean(B) over the tile
    pub gain: f64,
    /// A's mean over the tile
    pub mean_a: f64,
    /// matched and kept
    pub used: bool,
    /// matched, but replaced by its neighbours' median
    pub outlier: bool,
    /// rows the matched window was moved from the grid's node to lie in
    /// one image band of both orthos (following the seams; else 0)
    #[serde(default)]
    pub moved_px: f64,
}

impl TileMatch {
    /// The matched window's centre (A's pixel).
    pub fn at_px(&self) -> [f64; 2] {
        [self.centre_px[0] + self.moved_px, self.centre_px[1]]
    }
}

/// The registration of B's ortho to A's.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OrthoRegistration {
    /// tile rows and columns of the grid
    pub grid: [usize; 2],
    /// the tiles, row-major
    pub tiles: Vec<TileMatch>,
    /// tiles matched and kept
    pub used: usize,
    /// tiles matched but replaced (outliers)
    pub outliers: usize,
    /// median shift of the used tiles (px, row then column)
    pub median_shift_px: [f64; 2],
    /// median of the used tiles' shift from the prior (px): what the
    /// images fix that the clouds did not (the axial shift)
    pub median_from_prior_px: [f64; 2],
    /// the residual: 1.4826 MAD of the used tiles' distance from the
    /// median of their used neighbours (px)
    pub residual_px: f64,
    /// median of the used tiles' mean(A) / mean(B)
    pub median_gain: f64,
    /// the parameters
    pub params: OrthoRegParams,
    /// both orthos' seams, when known: the field follows them
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub seams: Option<SeamBands>,
    /// with `seams`: each tile's label (`None`: it straddles a seam)
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub tile_labels: Vec<Option<u32>>,
    /// the distinct labels of `tile_labels`, ascending
    #[serde(skip)]
    labels_present: Vec<u32>,
}

/// Where an ortho changes image: its seams' rows at knots along its columns.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct SeamRows {
    /// (column, the seams' rows there ascending), by column; the rows are
    /// linear in the column between knots of as many seams, the nearest
    /// knot's elsewhere
    pub knots: Vec<(f64, Vec<f64>)>,
}

impl SeamRows {
    /// The image band of the pixel (row, column): how many seams lie above
    /// it (at its row or a smaller one).
    pub fn band(&self, row: f64, col: f64) -> u32 {
        let k = &self.knots;
        if k.is_empty() {
            return 0;
        }
        let i = k.partition_point(|x| x.0 <= col);
        let count = |rows: &[f64]| rows.iter().filter(|&&r| r <= row).count() as u32;
        if i == 0 {
            return count(&k[0].1);
        }
        if i == k.len() {
            return count(&k[i - 1].1);
        }
        let ((c0, r0), (c1, r1)) = ((k[i - 1].0, &k[i - 1].1), (k[i].0, &k[i].1));
        if r0.len() != r1.len() || c1 <= c0 {
            return count(if col - c0 <= c1 - col { r0 } else { r1 });
        }
        let f = (col - c0) / (c1 - c0);
        r0.iter().zip(r1).filter(|(a, b)| *a + f * (*b - *a) <= row).count() as u32
    }
}

/// Both orthos' seams: A's in A's pixels, B's in B's.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct SeamBands {
    /// A's (the reference's)
    pub a: SeamRows,
    /// B's
    pub b: SeamRows,
}

impl SeamBands {
    /// The label of A's pixel whose B pixel is `shift` away: A's band and B's.
    pub fn label(&self, row: f64, col: f64, shift: [f64; 2]) -> u32 {
        self.a.band(row, col) * 4096 + self.b.band(row + shift[0], col + shift[1])
    }

    /// The label of a tile of side `t` px (its corners and centre; B's at
    /// the prior's shift, else the matched one): `None` when they differ.
    fn of_tile(&self, m: &TileMatch, t: f64) -> Option<u32> {
        let s = if m.prior_px[0].is_finite() && m.prior_px[1].is_finite() { m.prior_px } else { m.shift_px };
        if !(s[0].is_finite() && s[1].is_finite()) {
            return None;
        }
        let h = 0.5 * t;
        let c = m.at_px();
        let l = self.label(c[0], c[1], s);
        [(-h, -h), (-h, h), (h, -h), (h, h)]
            .iter()
            .all(|(dr, dc)| self.label(c[0] + dr, c[1] + dc, s) == l)
            .then_some(l)
    }
}

/// `n x n` box average of a `rows x cols` window (sizes divisible by `n`).
fn shrink(v: &[f64], rows: usize, cols: usize, n: usize) -> Vec<f64> {
    let (r2, c2) = (rows / n, cols / n);
    let mut out = vec![0.0; r2 * c2];
    for r in 0..r2 * n {
        for c in 0..c2 * n {
            out[(r / n) * c2 + c / n] += v[r * cols + c];
        }
    }
    let k = (n * n) as f64;
    out.iter_mut().for_each(|x| *x /= k);
    out
}

/// NCC of `a` (`t x t`) with the `t x t` part of `b` (`bw` wide) at (`dr`, `dc`).
fn ncc_at(a: &[f64], t: usize, b: &[f64], bw: usize, dr: usize, dc: usize) -> f64 {
    let n = (t * t) as f64;
    let (mut sa, mut sb, mut saa, mut sbb, mut sab) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for r in 0..t {
        let (ar, br) = (&a[r * t..(r + 1) * t], &b[(r + dr) * bw + dc..(r + dr) * bw + dc + t]);
        for (x, y) in ar.iter().zip(br) {
            sa += x;
            sb += y;
            saa += x * x;
            sbb += y * y;
            sab += x * y;
        }
    }
    let va = saa - sa * sa / n;
    let vb = sbb - sb * sb / n;
    if va <= 0.0 || vb <= 0.0 {
        return f64::NAN;
    }
    (sab - sa * sb / n) / (va * vb).sqrt()
}

/// The best offset of `a` in `b` within the offsets `lo..=hi` (both
/// axes), with its NCC.
fn best(a: &[f64], t: usize, b: &[f64], bw: usize, lo: [usize; 2], hi: [usize; 2]) -> ([usize; 2], f64) {
    let mut top = ([lo[0], lo[1]], f64::NEG_INFINITY);
    for dr in lo[0]..=hi[0] {
        for dc in lo[1]..=hi[1] {
            let v = ncc_at(a, t, b, bw, dr, dc);
            if v > top.1 {
                top = ([dr, dc], v);
            }
        }
    }
    top
}

/// The vertex of the parabola through `(-1, m)`, `(0, z)`, `(1, p)`, within +-0.5.
fn vertex(m: f64, z: f64, p: f64) -> f64 {
    let d = m - 2.0 * z + p;
    if d < 0.0 {
        (0.5 * (m - p) / d).clamp(-0.5, 0.5)
    } else {
        0.0
    }
}

/// Match one tile: `a` A's `t x t` window, `b` B's `(t + 2 s)` square window
/// about the prior's integer shift. Returns the offset of the best match
/// from the window's centre (px, sub-pixel) and its NCC.
fn match_tile(a: &[f64], t: usize, b: &[f64], s: usize) -> Option<([f64; 2], f64)> {
    let bw = t + 2 * s;
    let f = 4;
    let (ac, bc) = (shrink(a, t, t, f), shrink(b, bw, bw, f));
    let (tc, bcw) = (t / f, bw / f);
    let coarse = best(&ac, tc, &bc, bcw, [0, 0], [bcw - tc, bcw - tc]).0;
    let centre = [coarse[0] * f, coarse[1] * f];
    let lo = [0, 1].map(|k| centre[k].saturating_sub(f - 1).max(1));
    let hi = [0, 1].map(|k| (centre[k] + f - 1).min(2 * s - 1));
    if lo[0] > hi[0] || lo[1] > hi[1] {
        return None;
    }
    let (at, v) = best(a, t, b, bw, lo, hi);
    if !v.is_finite() {
        return None;
    }
    let n = |dr: isize, dc: isize| ncc_at(a, t, b, bw, (at[0] as isize + dr) as usize, (at[1] as isize + dc) as usize);
    let fr = vertex(n(-1, 0), v, n(1, 0));
    let fc = vertex(n(0, -1), v, n(0, 1));
    Some(([at[0] as f64 + fr - s as f64, at[1] as f64 + fc - s as f64], v))
}

/// The rows (a multiple of 8, at most half the tile `t`, the smallest
/// first) to move a tile centred at `centre` so that it lies in one image
/// band of both orthos; 0 when it does already, or when no move does.
fn within_band(b: &SeamBands, centre: [f64; 2], t: usize, rows: usize, prior: &dyn Fn(f64, f64) -> [f64; 2]) -> i64 {
    let probe = |dr: i64| {
        let c = [centre[0] + dr as f64, centre[1]];
        let m = TileMatch {
            centre_px: c,
            prior_px: prior(c[0], c[1]),
            shift_px: [f64::NAN; 2],
            ncc: f64::NAN,
            gain: f64::NAN,
            mean_a: f64::NAN,
            used: false,
            outlier: false,
            moved_px: 0.0,
        };
        let inside = c[0] - 0.5 * t as f64 >= -0.5 && c[0] + 0.5 * t as f64 <= rows as f64 - 0.5;
        inside && b.of_tile(&m, t as f64).is_some()
    };
    if probe(0) {
        return 0;
    }
    let half = (t / 2) as i64;
    (1..=half / 8).flat_map(|k| [8 * k, -8 * k]).find(|&dr| probe(dr)).unwrap_or(0)
}

/// Register B's ortho to A's (`size_a`: A's rows and columns); `prior(row,
/// col)` is the geometric registration's shift of A's pixel (px, B = A +
/// shift).
///
/// # Errors
/// The readers' errors.
pub fn register_orthos<E: Send>(
    read_a: &mut dyn FnMut(i64, i64, u32, u32) -> Result<Vec<u16>, E>,
    read_b: &mut dyn FnMut(i64, i64, u32, u32) -> Result<Vec<u16>, E>,
    size_a: [usize; 2],
    prior: &dyn Fn(f64, f64) -> [f64; 2],
    seams: Option<&SeamBands>,
    p: &OrthoRegParams,
) -> Result<OrthoRegistration, E> {
    let (t, step, s) = (p.tile_px as usize, p.step_px as usize, p.search_px as usize);
    let rows = size_a[0].saturating_sub(t) / step + 1;
    let cols = size_a[1].saturating_sub(t) / step + 1;
    // the margins: the grid centred on the ortho
    let off = [0, 1].map(|k| (size_a[k].saturating_sub((if k == 0 { rows } else { cols } - 1) * step + t)) / 2);
    let mut tiles = Vec::with_capacity(rows * cols);
    for i in 0..rows {
        // a row of tiles read, then matched in parallel
        let mut work = Vec::with_capacity(cols);
        for j in 0..cols {
            let (r0, c0) = (off[0] + i * step, off[1] + j * step);
            let centre = [r0 as f64 + 0.5 * (t as f64 - 1.0), c0 as f64 + 0.5 * (t as f64 - 1.0)];
            // across a seam: the window moved up to half a tile to lie in one band
            let moved = seams.map_or(0, |b| within_band(b, centre, t, size_a[0], prior));
            let at = [centre[0] + moved as f64, centre[1]];
            let pr = prior(at[0], at[1]);
            let ib = [pr[0].round() as i64, pr[1].round() as i64];
            let ra = r0 as i64 + moved;
            let a = read_a(ra, c0 as i64, t as u32, t as u32)?;
            let b =
                read_b(ra + ib[0] - s as i64, c0 as i64 + ib[1] - s as i64, (t + 2 * s) as u32, (t + 2 * s) as u32)?;
            work.push((centre, moved as f64, pr, ib, a, b));
        }
        let row: Vec<TileMatch> = work
            .into_par_iter()
            .map(|(centre, moved, pr, ib, a, b)| {
                let mut m = TileMatch {
                    centre_px: centre,
                    prior_px: pr,
                    shift_px: pr,
                    ncc: f64::NAN,
                    gain: f64::NAN,
                    mean_a: f64::NAN,
                    used: false,
                    outlier: false,
                    moved_px: moved,
                };
                if a.contains(&0) || b.contains(&0) {
                    return m;
                }
                let a: Vec<f64> = a.iter().map(|&x| f64::from(x)).collect();
                let b: Vec<f64> = b.iter().map(|&x| f64::from(x)).collect();
                let n = a.len() as f64;
                let mean = a.iter().sum::<f64>() / n;
                let sd = (a.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n).sqrt();
                m.mean_a = mean;
                if sd < p.min_contrast * mean {
                    return m;
                }
                if let Some((d, v)) = match_tile(&a, t, &b, s) {
                    m.ncc = v;
                    if v >= p.min_ncc {
                        m.shift_px = [ib[0] as f64 + d[0], ib[1] as f64 + d[1]];
                        m.used = true;
                        // B's mean over the matched tile (nearest whole offset)
                        let (dr, dc) =
                            ((d[0].round() as i64 + s as i64) as usize, (d[1].round() as i64 + s as i64) as usize);
                        let bw = t + 2 * s;
                        let mb = (0..t)
                            .flat_map(|r| (0..t).map(move |c| (r, c)))
                            .map(|(r, c)| b[(r + dr) * bw + c + dc])
                            .sum::<f64>()
                            / n;
                        m.gain = mean / mb;
                    }
                }
                m
            })
            .collect();
        tiles.extend(row);
    }
    let labels: Vec<Option<u32>> =
        seams.map(|b| tiles.iter().map(|m| b.of_tile(m, t as f64)).collect()).unwrap_or_default();
    let mut reg = finish(tiles, [rows, cols], p, &labels);
    if let Some(b) = seams {
        reg.set_labels(b.clone(), labels);
    }
    Ok(reg)
}

fn median(v: &mut [f64]) -> f64 {
    tunnelrecon_geometry::stats::median(v).unwrap_or(f64::NAN)
}

/// Outliers replaced by their neighbours' median, the unused tiles filled
/// from the nearest used ones, the summary.
/// `labels` (empty, or one a tile): a labelled tile's neighbours are those
/// of its label; a tile straddling a seam is not used.
fn finish(
    mut tiles: Vec<TileMatch>,
    grid: [usize; 2],
    p: &OrthoRegParams,
    labels: &[Option<u32>],
) -> OrthoRegistration {
    let [rows, cols] = grid;
    if !labels.is_empty() {
        tiles.iter_mut().zip(labels).filter(|(_, l)| l.is_none()).for_each(|(t, _)| t.used = false);
    }
    let kin = |k: usize, n: usize| labels.is_empty() || labels[k].is_none() || labels[n] == labels[k];
    let neighbours_median = |tiles: &[TileMatch], i: usize, j: usize, reach: usize| -> Option<[f64; 2]> {
        let (mut a, mut b) = (Vec::new(), Vec::new());
        for r in i.saturating_sub(reach)..(i + reach + 1).min(rows) {
            for c in j.saturating_sub(reach)..(j + reach + 1).min(cols) {
                let t = &tiles[r * cols + c];
                if (r, c) != (i, j) && t.used && kin(i * cols + j, r * cols + c) {
                    a.push(t.shift_px[0] - t.prior_px[0]);
                    b.push(t.shift_px[1] - t.prior_px[1]);
                }
            }
        }
        (a.len() >= 2).then(|| [median(&mut a), median(&mut b)])
    };
    // residuals against the neighbours, outliers out
    let mut resid = Vec::new();
    let mut out = Vec::new();
    for i in 0..rows {
        for j in 0..cols {
            let t = tiles[i * cols + j];
            if !t.used {
                continue;
            }
            if let Some(m) = neighbours_median(&tiles, i, j, 1) {
                let d = (t.shift_px[0] - t.prior_px[0] - m[0]).hypot(t.shift_px[1] - t.prior_px[1] - m[1]);
                if d > p.outlier_px {
                    out.push((i * cols + j, m));
                } else {
                    resid.push(d);
                }
            }
        }
    }
    for &(k, m) in &out {
        let t = &mut tiles[k];
        t.used = false;
        t.outlier = true;
        t.shift_px = [t.prior_px[0] + m[0], t.prior_px[1] + m[1]];
    }
    // the unused tiles: their used neighbours' median correction, widening
    let filled: Vec<Option<[f64; 2]>> = (0..rows * cols)
        .map(|k| {
            let (i, j) = (k / cols, k % cols);
            if tiles[k].used {
                return None;
            }
            (1..rows.max(cols)).find_map(|reach| neighbours_median(&tiles, i, j, reach))
        })
        .collect();
    for (k, f) in filled.into_iter().enumerate() {
        if let Some(m) = f {
            let t = &mut tiles[k];
            if !t.outlier {
                t.shift_px = [t.prior_px[0] + m[0], t.prior_px[1] + m[1]];
            }
        }
    }
    let used: Vec<&TileMatch> = tiles.iter().filter(|t| t.used).collect();
    let med = |f: &dyn Fn(&TileMatch) -> f64| median(&mut used.iter().map(|t| f(t)).collect::<Vec<_>>());
    let mr = med(&|t| t.shift_px[0]);
    let mc = med(&|t| t.shift_px[1]);
    let pr = med(&|t| t.shift_px[0] - t.prior_px[0]);
    let pc = med(&|t| t.shift_px[1] - t.prior_px[1]);
    let residual = 1.4826 * median(&mut resid);
    let median_gain = med(&|t| t.gain);
    OrthoRegistration {
        median_gain,
        grid,
        used: used.len(),
        outliers: out.len(),
        median_shift_px: [mr, mc],
        median_from_prior_px: [pr, pc],
        residual_px: residual,
        tiles,
        params: *p,
        seams: None,
        tile_labels: Vec::new(),
        labels_present: Vec::new(),
    }
}

impl OrthoRegistration {
    /// The grid cell of A's pixel (its top-left tile, clamped at the grid's
    /// edges) and the pixel's fractions across it.
    fn cell(&self, row: f64, col: f64) -> ([usize; 2], [f64; 2]) {
        let [rows, cols] = self.grid;
        let first = self.tiles[0].centre_px;
        let step = self.params.step_px as f64;
        let u = ((row - first[0]) / step).clamp(0.0, (rows - 1) as f64);
        let v = ((col - first[1]) / step).clamp(0.0, (cols - 1) as f64);
        let (i, j) =
            ((u.floor() as usize).min(rows.saturating_sub(2)), (v.floor() as usize).min(cols.saturating_sub(2)));
        ([i, j], [u - i as f64, v - j as f64])
    }

    /// Bilinear interpolation of a tile quantity between tile centres
    /// (clamped at the grid's edges); NaN values are skipped.
    fn field(&self, row: f64, col: f64, f: &dyn Fn(&TileMatch) -> f64) -> f64 {
        let [rows, cols] = self.grid;
        let ([i, j], [fu, fv]) = self.cell(row, col);
        let (mut s, mut w) = (0.0, 0.0);
        for (di, wi) in [(0, 1.0 - fu), (1, fu)] {
            for (dj, wj) in [(0, 1.0 - fv), (1, fv)] {
                let (ii, jj) = ((i + di).min(rows - 1), (j + dj).min(cols - 1));
                let x = f(&self.tiles[ii * cols + jj]);
                if x.is_finite() && wi * wj > 0.0 {
                    s += wi * wj * x;
                    w += wi * wj;
                }
            }
        }
        if w > 0.0 {
            s / w
        } else {
            f64::NAN
        }
    }

    /// The label of A's pixel, with seams (else `None`).
    pub fn label_at(&self, row: f64, col: f64) -> Option<u32> {
        let b = self.seams.as_ref()?;
        let s = [self.field(row, col, &|t| t.shift_px[0]), self.field(row, col, &|t| t.shift_px[1])];
        (s[0].is_finite() && s[1].is_finite()).then(|| b.label(row, col, s))
    }

    /// A tile quantity at A's pixel from the tiles of its label `l` only:
    /// bilinear where the four surrounding tiles are of it, else
    /// inverse-distance over the nearest ring that holds one. A label no
    /// tile has (a sliver between two seams a few pixels apart) takes the
    /// tiles of its band in A, else in B; without a label, or with no such
    /// tile, [`Self::field`].
    fn field_in(&self, row: f64, col: f64, l: Option<u32>, f: &dyn Fn(&TileMatch) -> f64) -> f64 {
        let Some(l) = l.filter(|_| self.tile_labels.len() == self.tiles.len()) else {
            return self.field(row, col, f);
        };
        let has = |kin: &dyn Fn(u32) -> bool| self.labels_present.iter().any(|&x| kin(x));
        let same = |x: u32| x == l;
        let same_a = |x: u32| x / 4096 == l / 4096;
        let same_b = |x: u32| x % 4096 == l % 4096;
        let kin: &dyn Fn(u32) -> bool = if has(&same) {
            &same
        } else if has(&same_a) {
            &same_a
        } else if has(&same_b) {
            &same_b
        } else {
            return self.field(row, col, f);
        };
        let [rows, cols] = self.grid;
        let ([i, j], [fu, fv]) = self.cell(row, col);
        let value =
            |k: usize| Some(f(&self.tiles[k])).filter(|x| x.is_finite() && self.tile_labels[k].is_some_and(kin));
        let (mut s, mut w, mut all) = (0.0, 0.0, true);
        for (di, wi) in [(0, 1.0 - fu), (1, fu)] {
            for (dj, wj) in [(0, 1.0 - fv), (1, fv)] {
                let k = (i + di).min(rows - 1) * cols + (j + dj).min(cols - 1);
                match value(k).filter(|_| self.tiles[k].moved_px == 0.0) {
                    Some(x) => {
                        s += wi * wj * x;
                        w += wi * wj;
                    }
                    None => all &= wi * wj == 0.0,
                }
            }
        }
        if all && w > 0.0 {
            return s / w;
        }
        for reach in 1..rows.max(cols) {
            let (mut s, mut w) = (0.0, 0.0);
            for r in i.saturating_sub(reach)..(i + 2 + reach).min(rows) {
                for c in j.saturating_sub(reach)..(j + 2 + reach).min(cols) {
                    if let Some(x) = value(r * cols + c) {
                        let p = self.tiles[r * cols + c].at_px();
                        let d2 = ((p[0] - row).powi(2) + (p[1] - col).powi(2)).max(1.0);
                        s += x / d2;
                        w += 1.0 / d2;
                    }
                }
            }
            if w > 0.0 {
                return s / w;
            }
        }
        self.field(row, col, f)
    }

    /// A's pixel that B's pixel `q` shows: the inverse of `p + shift_at(p)`
    /// by fixed-point iteration from the median shift (the field is smooth
    /// within a band; 30 steps, to 1e-3 px); `None` where it does not
    /// settle (across a seam's jump the two bands may both claim `q`, or
    /// neither).
    pub fn a_of_b(&self, q: [f64; 2]) -> Option<[f64; 2]> {
        let mut p = [q[0] - self.median_shift_px[0], q[1] - self.median_shift_px[1]];
        for _ in 0..30 {
            let s = self.shift_at(p[0], p[1]);
            let next = [q[0] - s[0], q[1] - s[1]];
            if !next[0].is_finite() || !next[1].is_finite() {
                return None;
            }
            let d = (next[0] - p[0]).hypot(next[1] - p[1]);
            p = next;
            if d < 1e-3 {
                return Some(p);
            }
        }
        None
    }

    /// The shift of A's pixel (px, B = A + shift).
    pub fn shift_at(&self, row: f64, col: f64) -> [f64; 2] {
        self.shift_in(row, col, self.label_at(row, col))
    }

    fn shift_in(&self, row: f64, col: f64, l: Option<u32>) -> [f64; 2] {
        [self.field_in(row, col, l, &|t| t.shift_px[0]), self.field_in(row, col, l, &|t| t.shift_px[1])]
    }

    /// mean(A) / mean(B) and A's mean brightness about A's pixel (the
    /// tiles' values, bilinear; the used tiles' median where none is near).
    pub fn radiometry_at(&self, row: f64, col: f64) -> (f64, f64) {
        self.radiometry_in(row, col, self.label_at(row, col))
    }

    fn radiometry_in(&self, row: f64, col: f64, l: Option<u32>) -> (f64, f64) {
        let g0 = self.median_gain;
        let gain = self.field_in(row, col, l, &|t| if t.used { t.gain } else { f64::NAN });
        let mean = self.field_in(row, col, l, &|t| t.mean_a);
        (if gain.is_finite() { gain } else { g0 }, mean)
    }

    /// The registration with both orthos' seams: each tile labelled (from
    /// its centre, corners and prior), the field following the seams
    /// (`from_tiles` of a run's tiles CSV with its records' seams gives the
    /// field the change stage used).
    pub fn with_seams(mut self, seams: SeamBands) -> Self {
        let t = self.params.tile_px as f64;
        let labels = self.tiles.iter().map(|m| seams.of_tile(m, t)).collect();
        self.set_labels(seams, labels);
        self
    }

    fn set_labels(&mut self, seams: SeamBands, labels: Vec<Option<u32>>) {
        let mut present: Vec<u32> = labels.iter().flatten().copied().collect();
        present.sort_unstable();
        present.dedup();
        (self.seams, self.tile_labels, self.labels_present) = (Some(seams), labels, present);
    }
}

/// Bilinear sample of a `rows x cols` window at (`r`, `c`) (window
/// coordinates); NaN where a neighbour is outside or no data.
fn bilinear(v: &[u16], rows: usize, cols: usize, r: f64, c: f64, saturation: u16) -> f64 {
    let (r0, c0) = (r.floor(), c.floor());
    if r0 < 0.0 || c0 < 0.0 || r0 as usize + 1 >= rows || c0 as usize + 1 >= cols {
        return f64::NAN;
    }
    let (i, j) = (r0 as usize, c0 as usize);
    let (fr, fc) = (r - r0, c - c0);
    let q = [v[i * cols + j], v[i * cols + j + 1], v[(i + 1) * cols + j], v[(i + 1) * cols + j + 1]];
    if q.iter().any(|&x| x == 0 || x >= saturation) {
        return f64::NAN;
    }
    let q = q.map(f64::from);
    (1.0 - fr) * ((1.0 - fc) * q[0] + fc * q[1]) + fr * ((1.0 - fc) * q[2] + fc * q[3])
}

/// The difference of rows `row0..row0 + rows` of A (all its columns,
/// `cols`): `(g B(p + s(p)) - A(p)) / m(p)`, NaN where either has no data.
///
/// # Errors
/// The readers' errors.
pub fn difference_band<E>(
    reg: &OrthoRegistration,
    read_a: &mut dyn FnMut(i64, i64, u32, u32) -> Result<Vec<u16>, E>,
    read_b: &mut dyn FnMut(i64, i64, u32, u32) -> Result<Vec<u16>, E>,
    row0: usize,
    rows: usize,
    cols: usize,
) -> Result<Vec<f32>, E> {
    let a = read_a(row0 as i64, 0, rows as u32, cols as u32)?;
    // B's window: the band's shifts' extent, a pixel of margin
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for r in [row0, row0 + rows.saturating_sub(1)] {
        for c in (0..cols).step_by(64).chain([cols.saturating_sub(1)]) {
            let s = reg.shift_at(r as f64, c as f64);
            for k in 0..2 {
                lo[k] = lo[k].min(s[k]);
                hi[k] = hi[k].max(s[k]);
            }
        }
    }
    // the field between tile centres is bilinear: its extremes over the band
    // are at the tile centres it spans too (following the seams, a pixel may
    // take farther tiles' values: then all of them)
    let reach = if reg.seams.is_some() { f64::INFINITY } else { reg.params.step_px as f64 };
    for t in &reg.tiles {
        if t.centre_px[0] >= row0 as f64 - reach && t.centre_px[0] <= (row0 + rows) as f64 + reach {
            for k in 0..2 {
                lo[k] = lo[k].min(t.shift_px[k]);
                hi[k] = hi[k].max(t.shift_px[k]);
            }
        }
    }
    let (br0, bc0) = ((row0 as f64 + lo[0]).floor() as i64 - 2, lo[1].floor() as i64 - 2);
    let (brows, bcols) =
        (((row0 + rows) as f64 + hi[0]).ceil() as i64 + 3 - br0, (cols as f64 + hi[1]).ceil() as i64 + 3 - bc0);
    let b = read_b(br0, bc0, brows as u32, bcols as u32)?;
    let out: Vec<f32> = (0..rows)
        .into_par_iter()
        .flat_map_iter(|r| {
            let (a, b) = (&a, &b);
            (0..cols).map(move |c| {
                let va = a[r * cols + c];
                if va == 0 || va >= reg.params.saturation {
                    return f32::NAN;
                }
                let (rr, cc) = ((row0 + r) as f64, c as f64);
                let l = reg.label_at(rr, cc);
                let s = reg.shift_in(rr, cc, l);
                let vb = bilinear(
                    b,
                    brows as usize,
                    bcols as usize,
                    rr + s[0] - br0 as f64,
                    cc + s[1] - bc0 as f64,
                    reg.params.saturation,
                );
                let (g, m) = reg.radiometry_in(rr, cc, l);
                ((g * vb - f64::from(va)) / m) as f32
            })
        })
        .collect();
    Ok(out)
}

/// The difference's int16 samples: 1e-4 of A's local mean brightness.
pub const ORTHO_DIFF_SCALE: f64 = 1e4;
/// The difference's int16 no-data sample.
pub const ORTHO_DIFF_NODATA: i16 = -32768;

/// Tile column `tx` (`tile` px a side) of a band of the difference
/// ([`difference_band`]: `band_rows` rows of `cols`, NaN no data) as
/// int16 samples of [`ORTHO_DIFF_SCALE`], rounded and clamped to
/// +-32767; [`ORTHO_DIFF_NODATA`] for no data and beyond the band's rows
/// or columns.
///
/// # Panics
/// If `band_rows > tile`, or `band` holds fewer than `band_rows x cols`
/// samples.
pub fn difference_tile_i16(band: &[f32], band_rows: usize, cols: usize, tx: usize, tile: usize) -> Vec<i16> {
    let mut s = vec![ORTHO_DIFF_NODATA; tile * tile];
    for r in 0..band_rows {
        for c in 0..tile {
            let cc = tx * tile + c;
            if cc < cols {
                let v = band[r * cols + cc];
                if v.is_finite() {
                    s[r * tile + c] = (f64::from(v) * ORTHO_DIFF_SCALE).round().clamp(-32767.0, 32767.0) as i16;
                }
            }
        }
    }
    s
}

/// The difference's preview and its share of large differences,
/// accumulated a band at a time: means of `factor` x `factor` pixels
/// (the smallest whole factor that brings the longer side to at most
/// 2 000 px), and the count of samples with data and of those beyond
/// +-0.25 of A's local mean.
#[derive(Debug, Clone)]
pub struct DifferencePreview {
    /// the box factor
    pub factor: usize,
    /// the preview's size (px)
    pub width: usize,
    /// see `width`
    pub height: usize,
    sum: Vec<f64>,
    n: Vec<u32>,
    above: usize,
    with_data: usize,
}

impl DifferencePreview {
    /// An empty preview of a `rows` x `cols` difference.
    pub fn new(rows: usize, cols: usize) -> Self {
        let factor = rows.max(cols).div_ceil(2000).max(1);
        let (width, height) = (cols.div_ceil(factor), rows.div_ceil(factor));
        DifferencePreview {
            factor,
            width,
            height,
            sum: vec![0.0; width * height],
            n: vec![0; width * height],
            above: 0,
            with_data: 0,
        }
    }

    /// Add the band of rows `row0..` (`cols` a row, NaN no data).
    ///
    /// # Panics
    /// If the band reaches past the rows, or `cols` is not the width,
    /// given to `new`.
    pub fn add_band(&mut self, row0: usize, band: &[f32], cols: usize) {
        let (f, pw) = (self.factor, self.width);
        for (i, v) in band.iter().enumerate() {
            if v.is_finite() {
                let (r, c) = (row0 + i / cols, i % cols);
                self.sum[(r / f) * pw + c / f] += f64::from(*v);
                self.n[(r / f) * pw + c / f] += 1;
                self.with_data += 1;
                if v.abs() > 0.25 {
                    self.above += 1;
                }
            }
        }
    }

    /// The preview's 8-bit grey: 128 = no change, +-0.5 of the local mean
    /// to the ends (1 and 255), 0 no data.
    pub fn grey(&self) -> Vec<u8> {
        self.sum
            .iter()
            .zip(&self.n)
            .map(|(s, &n)| if n == 0 { 0 } else { (128.0 + 254.0 * s / f64::from(n)).round().clamp(1.0, 255.0) as u8 })
            .collect()
    }

    /// The share of the samples with data beyond +-0.25 (%; 0 without data).
    pub fn area_above_025_pct(&self) -> f64 {
        100.0 * self.above as f64 / self.with_data.max(1) as f64
    }
}

/// The shift along the chainage (m, B's ortho resolution `resolution_b_m`)
/// of B's texture beyond the prior of an ortho registration: its median
/// tile shift from the prior along the columns; `None` when no tile
/// matched.
pub fn axial_shift_m(reg: &OrthoRegistration, resolution_b_m: f64) -> Option<f64> {
    (reg.used > 0 && reg.median_from_prior_px[1].is_finite()).then(|| reg.median_from_prior_px[1] * resolution_b_m)
}

impl OrthoRegistration {
    /// The registration again from its tiles (`ortho-tiles-block-KK.csv`'s
    /// rows, in order) and parameters: the grid from the distinct centres.
    pub fn from_tiles(tiles: Vec<TileMatch>, params: OrthoRegParams) -> Self {
        let distinct = |k: usize| {
            let mut v: Vec<f64> = tiles.iter().map(|t| t.centre_px[k]).collect();
            v.sort_by(f64::total_cmp);
            v.dedup();
            v.len()
        };
        let grid = [distinct(0), distinct(1)];
        let used: Vec<&TileMatch> = tiles.iter().filter(|t| t.used).collect();
        let med = |f: &dyn Fn(&TileMatch) -> f64| median(&mut used.iter().map(|t| f(t)).collect::<Vec<_>>());
        let r = OrthoRegistration {
            grid,
            used: used.len(),
            outliers: tiles.iter().filter(|t| t.outlier).count(),
            median_shift_px: [med(&|t| t.shift_px[0]), med(&|t| t.shift_px[1])],
            median_from_prior_px: [med(&|t| t.shift_px[0] - t.prior_px[0]), med(&|t| t.shift_px[1] - t.prior_px[1])],
            residual_px: f64::NAN,
            median_gain: med(&|t| t.gain),
            params,
            tiles: tiles.clone(),
            seams: None,
            tile_labels: Vec::new(),
            labels_present: Vec::new(),
        };
        r
    }

    /// The tiles as CSV (`row_px,col_px,prior_row_px,prior_col_px,shift_row_px,shift_col_px,ncc,gain,mean_a,used,outlier,moved_row_px`).
    pub fn tiles_csv(&self) -> String {
        let mut csv = String::from(
            "row_px,col_px,prior_row_px,prior_col_px,shift_row_px,shift_col_px,ncc,gain,mean_a,used,outlier,moved_row_px\n",
        );
        for t in &self.tiles {
            csv.push_str(&format!(
                "{},{},{:.4},{:.4},{:.4},{:.4},{:.4},{:.5},{:.2},{},{},{}\n",
                t.centre_px[0],
                t.centre_px[1],
                t.prior_px[0],
                t.prior_px[1],
                t.shift_px[0],
                t.shift_px[1],
                t.ncc,
                t.gain,
                t.mean_a,
                u8::from(t.used),
                u8::from(t.outlier),
                t.moved_px
            ));
        }
        csv
    }

    /// Tiles read back from [`OrthoRegistration::tiles_csv`].
    ///
    /// # Errors
    /// A line that is not 11 or 12 numbers (its number; 11: a run before
    /// the tiles followed the seams).
    pub fn parse_tiles_csv(text: &str) -> Result<Vec<TileMatch>, String> {
        text.lines()
            .enumerate()
            .skip(1)
            .filter(|(_, l)| !l.trim().is_empty())
            .map(|(n, l)| {
                let v: Vec<f64> = l
                    .split(',')
                    .map(|x| x.trim().parse::<f64>())
                    .collect::<Result<_, _>>()
                    .map_err(|e| format!("line {}: {e}", n + 1))?;
                if v.len() != 11 && v.len() != 12 {
                    return Err(format!("line {}: {} values, expected 12", n + 1, v.len()));
                }
                Ok(TileMatch {
                    centre_px: [v[0], v[1]],
                    prior_px: [v[2], v[3]],
                    shift_px: [v[4], v[5]],
                    ncc: v[6],
                    gain: v[7],
                    mean_a: v[8],
                    used: v[9] != 0.0,
                    outlier: v[10] != 0.0,
                    moved_px: v.get(11).copied().unwrap_or(0.0),
                })
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Value noise: hashed values on a grid of `cell` px, bilinear between.
    fn noise(r: f64, c: f64, cell: f64, seed: u64) -> f64 {
        let h = |i: i64, j: i64| {
            let mut x =
                (i as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15) ^ (j as u64).wrapping_mul(0xc2b2_ae3d_27d4_eb4f) ^ seed;
            x ^= x >> 31;
            x = x.wrapping_mul(0xbf58_476d_1ce4_e5b9);
            x ^= x >> 29;
            (x >> 11) as f64 / (1u64 << 53) as f64
        };
        let (u, v) = (r / cell, c / cell);
        let (i, j) = (u.floor() as i64, v.floor() as i64);
        let (fu, fv) = (u - u.floor(), v - v.floor());
        let top = h(i, j) * (1.0 - fv) + h(i, j + 1) * fv;
        let bottom = h(i + 1, j) * (1.0 - fv) + h(i + 1, j + 1) * fv;
        top * (1.0 - fu) + bottom * fu
    }

    /// A concrete-like texture: three octaves of value noise (not periodic).
    fn texture(r: f64, c: f64) -> f64 {
        1000.0 + 400.0 * noise(r, c, 3.0, 1) + 300.0 * noise(r, c, 8.0, 2) + 300.0 * noise(r, c, 23.0, 3)
    }

    #[test]
    fn a_known_sub_pixel_shift_is_found_and_the_difference_is_flat() {
        // B = A shifted by (3.3, -17.6) px and 0.8x as bright; the prior off by (-1, 6) px
        let truth = [3.3, -17.6];
        let (rows, cols) = (900usize, 1100usize);
        let img = |dr: f64, dc: f64, g: f64| {
            move |r0: i64, c0: i64, h: u32, w: u32| -> Result<Vec<u16>, ()> {
                Ok((0..h as i64)
                    .flat_map(|i| (0..w as i64).map(move |j| (i, j)))
                    .map(|(i, j)| {
                        let (r, c) = ((r0 + i) as f64 - dr, (c0 + j) as f64 - dc);
                        if r < 0.0 || c < 0.0 || r >= rows as f64 + 40.0 || c >= cols as f64 + 40.0 {
                            0
                        } else {
                            (g * texture(r, c)).round() as u16
                        }
                    })
                    .collect())
            }
        };
        let (mut a, mut b) = (img(0.0, 0.0, 1.0), img(truth[0], truth[1], 0.8));
        let p = OrthoRegParams::default();
        let reg =
            register_orthos(&mut a, &mut b, [rows, cols], &|_, _| [truth[0] - 1.0, truth[1] + 6.0], None, &p).unwrap();
        assert!(reg.used >= 9, "{} of {} tiles", reg.used, reg.tiles.len());
        let mut worst_px = 0.0f64;
        for t in reg.tiles.iter().filter(|t| t.used) {
            let e = (t.shift_px[0] - truth[0]).hypot(t.shift_px[1] - truth[1]);
            worst_px = worst_px.max(e);
            assert!(e < 0.1, "tile at {:?}: {:?} vs {truth:?}", t.centre_px, t.shift_px);
            assert!((t.gain - 1.25).abs() < 0.01, "{}", t.gain);
        }
        println!("{} of {} tiles, worst {worst_px:.3} px from the truth", reg.used, reg.tiles.len());
        // the difference: flat but for the interpolation of B between samples
        let d = difference_band(&reg, &mut a, &mut b, 300, 64, cols).unwrap();
        let finite: Vec<f32> = d.iter().copied().filter(|v| v.is_finite()).collect();
        assert!(finite.len() > 60 * (cols - 40));
        // (B's bilinear samples of a texture with 3 px cells and the 0.06 px
        // registration error on its ~13 %/px gradients: ~1 % rms, a few % at worst)
        let worst = finite.iter().fold(0.0f32, |m, v| m.max(v.abs()));
        let rms = (finite.iter().map(|v| f64::from(*v).powi(2)).sum::<f64>() / finite.len() as f64).sqrt();
        println!("difference of the shifted copy: rms {rms:.4}, worst {worst:.4} of the mean");
        assert!(rms < 0.02 && worst < 0.1, "rms {rms}, worst {worst}");
        // the tiles through their CSV give the same field
        let back = OrthoRegistration::from_tiles(OrthoRegistration::parse_tiles_csv(&reg.tiles_csv()).unwrap(), p);
        let (x, y) = (reg.shift_at(412.0, 505.0), back.shift_at(412.0, 505.0));
        assert!((x[0] - y[0]).abs() < 1e-3 && (x[1] - y[1]).abs() < 1e-3 && back.grid == reg.grid);
        // B's pixel back to A's: the forward map's inverse, and the truth's
        for p in [[412.0, 505.0], [120.5, 80.25], [800.0, 1000.0]] {
            let s = reg.shift_at(p[0], p[1]);
            let a = reg.a_of_b([p[0] + s[0], p[1] + s[1]]).unwrap();
            assert!((a[0] - p[0]).hypot(a[1] - p[1]) < 2e-3, "{a:?} vs {p:?}");
            let t = reg.a_of_b([p[0] + truth[0], p[1] + truth[1]]).unwrap();
            assert!((t[0] - p[0]).hypot(t[1] - p[1]) < 0.1, "{t:?} vs {p:?}");
        }
    }

    #[test]
    fn the_field_follows_a_seam_where_the_shift_jumps() {
        // A's image changes at row 450 (a seam); B's content is A's shifted by
        // s1 above it and by s2 below (another mapping error per image: a
        // 12.4 px jump along the columns), so B's seam is at row 453.3
        let (s1, s2) = ([3.3, -17.6], [3.3, -5.2]);
        let (rows, cols) = (900usize, 1100usize);
        let seam = 450.0;
        let inside = |r: f64, c: f64| r >= 0.0 && c >= 0.0 && r < rows as f64 + 40.0 && c < cols as f64 + 40.0;
        let mut a = |r0: i64, c0: i64, h: u32, w: u32| -> Result<Vec<u16>, ()> {
            Ok((0..h as i64)
                .flat_map(|i| (0..w as i64).map(move |j| ((r0 + i) as f64, (c0 + j) as f64)))
                .map(|(r, c)| if inside(r, c) { texture(r, c).round() as u16 } else { 0 })
                .collect())
        };
        let mut b = |r0: i64, c0: i64, h: u32, w: u32| -> Result<Vec<u16>, ()> {
            Ok((0..h as i64)
                .flat_map(|i| (0..w as i64).map(move |j| ((r0 + i) as f64, (c0 + j) as f64)))
                .map(|(r, c)| {
                    let s = if r < seam + s1[0] { s1 } else { s2 };
                    let (ra, ca) = (r - s[0], c - s[1]);
                    if inside(ra, ca) {
                        texture(ra, ca).round() as u16
                    } else {
                        0
                    }
                })
                .collect())
        };
        let truth = |r: f64| if r < seam { s1 } else { s2 };
        let bands = SeamBands {
            a: SeamRows { knots: vec![(0.0, vec![seam])] },
            b: SeamRows { knots: vec![(0.0, vec![seam + s1[0]])] },
        };
        let p = OrthoRegParams { step_px: 128, ..OrthoRegParams::default() };
        let prior = |_: f64, _: f64| [3.0, -11.0];
        let worst = |reg: &OrthoRegistration| {
            let mut w = 0.0f64;
            for r in (380..520).step_by(5) {
                for c in (200..900).step_by(50) {
                    let (t, x) = (truth(r as f64), reg.shift_at(r as f64, c as f64));
                    w = w.max((x[0] - t[0]).hypot(x[1] - t[1]));
                }
            }
            w
        };
        let plain = register_orthos(&mut a, &mut b, [rows, cols], &prior, None, &p).unwrap();
        let along = register_orthos(&mut a, &mut b, [rows, cols], &prior, Some(&bands), &p).unwrap();
        let (wp, wa) = (worst(&plain), worst(&along));
        println!("within 70 px of the seam: worst {wp:.2} px without the seams, {wa:.3} px with them");
        assert!(wp > 3.0, "the plain field should blur the 12.4 px jump: {wp}");
        assert!(wa < 0.15, "{wa}");
        // the tiles across the seam: moved into a band and used (or, where
        // no move does, not used)
        let moved = along.tiles.iter().filter(|t| t.moved_px != 0.0 && t.used).count();
        let straddling = along.tile_labels.iter().filter(|l| l.is_none()).count();
        println!("{moved} tiles moved off the seam, {straddling} across it");
        assert!(moved >= 4 && along.used + along.outliers + straddling <= along.tiles.len());
        assert!(along.tiles.iter().all(|t| t.moved_px.abs() <= 64.0));
        // the tiles CSV and the seams give the same field again
        let back = OrthoRegistration::from_tiles(OrthoRegistration::parse_tiles_csv(&along.tiles_csv()).unwrap(), p)
            .with_seams(bands);
        for (r, c) in [(440.0, 300.0), (455.0, 700.0), (600.0, 50.0)] {
            let (x, y) = (along.shift_at(r, c), back.shift_at(r, c));
            assert!((x[0] - y[0]).abs() < 1e-3 && (x[1] - y[1]).abs() < 1e-3, "{x:?} vs {y:?}");
        }
        // and the difference is flat across the seam
        let d = difference_band(&along, &mut a, &mut b, 420, 60, cols).unwrap();
        let finite: Vec<f32> = d.iter().copied().filter(|v| v.is_finite()).collect();
        let rms = (finite.iter().map(|v| f64::from(*v).powi(2)).sum::<f64>() / finite.len() as f64).sqrt();
        println!("difference across the seam: rms {rms:.4} of the mean");
        assert!(finite.len() > 50 * (cols - 100) && rms < 0.03, "rms {rms}");
    }

    #[test]
    fn seam_bands_count_the_seams_above_and_move_between_knots() {
        let r = SeamRows { knots: vec![(0.0, vec![100.0, 300.0]), (1000.0, vec![200.0, 300.0]), (2000.0, vec![50.0])] };
        assert_eq!([r.band(90.0, -5.0), r.band(150.0, 0.0), r.band(400.0, 0.0)], [0, 1, 2]);
        // halfway between the first two knots the first seam is at row 150
        assert_eq!([r.band(149.0, 500.0), r.band(151.0, 500.0)], [0, 1]);
        // knots of different seam counts: the nearer one's
        assert_eq!([r.band(100.0, 1400.0), r.band(100.0, 1600.0), r.band(100.0, 2500.0)], [0, 1, 1]);
        assert_eq!(SeamRows::default().band(5.0, 5.0), 0);
    }

    #[test]
    fn a_band_of_the_difference_becomes_int16_tiles_with_no_data_beyond_it() {
        // 2 rows of 5 columns, tiles of 4: tile 0 holds columns 0-3, tile 1 column 4
        let nan = f32::NAN;
        let band = [0.25, -0.0625, nan, 3.5, -4.0, 0.0, 1e-5, -1e-5, 0.5, 0.125];
        let t0 = difference_tile_i16(&band, 2, 5, 0, 4);
        let n = ORTHO_DIFF_NODATA;
        #[rustfmt::skip]
        let want0 = [
            2500, -625, n, 32767,
            0, 0, 0, 5000,
            n, n, n, n,
            n, n, n, n,
        ];
        assert_eq!(t0, want0);
        let t1 = difference_tile_i16(&band, 2, 5, 1, 4);
        let mut want1 = [n; 16];
        want1[0] = -32767;
        want1[4] = 1250;
        assert_eq!(t1, want1);
        // 1e-4 of the mean is one sample
        assert_eq!(difference_tile_i16(&[1e-4, -3e-4], 1, 2, 0, 2)[..2], [1, -3]);
    }

    #[test]
    fn the_preview_is_the_box_means_of_the_difference_in_grey() {
        // 4001 rows: a factor of 3 brings them to 1334 <= 2000
        let (rows, cols) = (4001, 10);
        let mut p = DifferencePreview::new(rows, cols);
        assert_eq!((p.factor, p.width, p.height), (3, 4, 1334));
        // rows 0-2: columns 0-2 all 0.25 (cell 0: 128 + 63.5 -> 192), columns 3-5
        // +1, +0.25 and -0.5 (the same mean), column 9 -2 (clamped to 1)
        let mut band = vec![f32::NAN; 3 * cols];
        for r in 0..3 {
            for c in 0..3 {
                band[r * cols + c] = 0.25;
            }
            band[r * cols + 3] = 1.0;
            band[r * cols + 4] = 0.25;
            band[r * cols + 5] = -0.5;
            band[r * cols + 9] = -2.0;
        }
        p.add_band(0, &band, cols);
        // the last row alone in its cell: +0.1 at column 0
        let mut last = vec![f32::NAN; cols];
        last[0] = 0.1;
        p.add_band(4000, &last, cols);
        let g = p.grey();
        assert_eq!(g.len(), 4 * 1334);
        assert_eq!(&g[..4], &[192, 192, 0, 1]);
        assert_eq!(g[1333 * 4], (128.0f64 + 25.4).round() as u8);
        assert!(g[4..1333 * 4].iter().all(|&v| v == 0));
        // beyond +-0.25: the +1s, -0.5s and -2s (the 0.25s are not beyond): 9 of 22
        assert!((p.area_above_025_pct() - 100.0 * 9.0 / 22.0).abs() < 1e-12, "{}", p.area_above_025_pct());
        assert_eq!(DifferencePreview::new(10, 10).area_above_025_pct(), 0.0);
    }

    #[test]
    fn the_axial_shift_is_the_median_column_shift_from_the_prior_in_metres() {
        let tile = |c: f64, from_prior: f64, used: bool| TileMatch {
            centre_px: [10.0, c],
            prior_px: [0.5, 3.0],
            shift_px: [0.5, 3.0 + from_prior],
            ncc: 0.9,
            gain: 1.0,
            mean_a: 1000.0,
            used,
            outlier: false,
            moved_px: 0.0,
        };
        let r = OrthoRegistration::from_tiles(
            vec![tile(0.0, 2.0, true), tile(64.0, 4.0, true), tile(128.0, 2.5, true), tile(192.0, 40.0, false)],
            OrthoRegParams::default(),
        );
        // the median of 2, 4, 2.5 (the unused tile left out) px at 1 mm/px
        assert!((axial_shift_m(&r, 0.001).unwrap() - 0.0025).abs() < 1e-15);
        let none = OrthoRegistration::from_tiles(vec![tile(0.0, 2.0, false)], OrthoRegParams::default());
        assert_eq!(axial_shift_m(&none, 0.001), None);
    }
}
