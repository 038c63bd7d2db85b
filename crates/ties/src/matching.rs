//! Image-to-cloud tie points: patches along a whole-run image, each
//! developed on the lining with the a-priori mounting (the patch's cells
//! on the MLS raster's grid, each cell's centre projected into the image
//! and the image averaged over the cell's footprint there), matched by
//! normalised cross-correlation (the image's logarithm and the raster,
//! both band-passed: [`crate::raster::band_pass`]) against the MLS raster over a search
//! window, the peak refined to a sub-cell shift (a parabola per axis), and
//! rejected when weak (peak below `min_ncc`), ambiguous (a second peak,
//! farther than 2 cells, above `max_second` of it), on the window's edge,
//! on holes, or inconsistent with its neighbours along the run (the median
//! shift of the same view position within `neighbour_m`). An accepted
//! match is a pixel <-> world observation: the patch centre's pixel under
//! the a-priori pose sees the lining point at the centre plus the shift.

use crate::raster::{band_pass, IntensityRaster, RasterSet, Surface, HIGH_PASS_CELLS};
use nalgebra::Point3;
use rayon::prelude::*;
use tunnelrecon_camera::trajectory::MountedPoses;
use tunnelrecon_camera::{Intrinsics, LinePoses, SensorPose};

/// A whole-run image in memory: `data[line * pixels + pixel]`.
#[derive(Debug, Clone)]
pub struct LineImage {
    /// sensor pixels (image rows)
    pub pixels: usize,
    /// scan lines (image columns)
    pub lines: usize,
    /// the values
    pub data: Vec<f32>,
}

impl LineImage {
    /// The mean over the pixels within `hi` of `i` and the lines within `hk` of `k`.
    fn box_mean(&self, i: f64, k: f64, hi: f64, hk: f64) -> Option<f64> {
        let (i0, i1) = ((i - hi).round(), (i + hi).round());
        let (k0, k1) = ((k - hk).round(), (k + hk).round());
        if i0 < 0.0 || k0 < 0.0 || i1 >= self.pixels as f64 || k1 >= self.lines as f64 {
            return None;
        }
        let (mut s, mut n) = (0.0, 0usize);
        for kk in k0 as usize..=k1 as usize {
            let row = &self.data[kk * self.pixels..(kk + 1) * self.pixels];
            for v in &row[i0 as usize..=i1 as usize] {
                s += f64::from(*v);
                n += 1;
            }
        }
        Some(s / n as f64)
    }
}

/// Parameters of [`match_image`].
#[derive(Debug, Clone, PartialEq)]
pub struct TieParams {
    /// patch half-size in raster cells (default 20: 41 x 41 cells, 0.82 m at 20 mm)
    pub half_cells: usize,
    /// search window half-size in cells (default 8: +/-160 mm at 20 mm)
    pub search_cells: usize,
    /// a patch every this many scan lines (default 100)
    pub step_lines: usize,
    /// the patches' view positions, fractions of the sensor (default 0.15 to 0.85, 8 positions:
    /// a patch reaching past the sensor's end is matched on one side only)
    pub across: Vec<f64>,
    /// the weakest accepted peak (default 0.2)
    pub min_ncc: f64,
    /// the largest accepted second peak, as a fraction of the peak (default 0.65)
    pub max_second: f64,
    /// the least fraction of the patch's cells with data (default 0.7)
    pub min_valid: f64,
    /// neighbours along the run within this (m, default 3)
    pub neighbour_m: f64,
    /// the largest accepted departure from the neighbours' median shift (m, default 0.03)
    pub neighbour_max_m: f64,
    /// the a-priori error of a tie, per axis (m, default 0.007; the adjustment re-estimates it)
    pub sigma_m: f64,
}

impl Default for TieParams {
    fn default() -> Self {
        TieParams {
            half_cells: 20,
            search_cells: 8,
            step_lines: 100,
            across: (0..8).map(|q| 0.15 + 0.1 * q as f64).collect(),
            min_ncc: 0.2,
            max_second: 0.65,
            min_valid: 0.7,
            neighbour_m: 3.0,
            neighbour_max_m: 0.03,
            sigma_m: 0.007,
        }
    }
}

/// Why a tie was kept or not.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TieStatus {
    /// used by the adjustment
    Accepted,
    /// the peak below `min_ncc` (no texture to match)
    Weak,
    /// a second peak near the first's height (a joint, a repeating texture)
    Ambiguous,
    /// the peak on the search window's edge
    Edge,
    /// too few cells with data (holes, the view's edge)
    Holes,
    /// its shift far from its neighbours'
    Inconsistent,
    /// rejected by the adjustment (residual beyond 3 sigma)
    Outlier,
}

impl TieStatus {
    /// Its name in ties.csv.
    pub fn name(self) -> &'static str {
        match self {
            TieStatus::Accepted => "accepted",
            TieStatus::Weak => "weak",
            TieStatus::Ambiguous => "ambiguous",
            TieStatus::Edge => "edge",
            TieStatus::Holes => "holes",
            TieStatus::Inconsistent => "inconsistent",
            TieStatus::Outlier => "outlier",
        }
    }
}

/// One image-to-cloud tie.
#[derive(Debug, Clone, PartialEq)]
pub struct Tie {
    /// the sensor pixel (image row, fractional)
    pub pixel: f64,
    /// the scan line (image column, fractional)
    pub line: f64,
    /// the lining point it sees (world)
    pub world: [f64; 3],
    /// its arc coordinate (m)
    pub sigma_m: f64,
    /// its chainage (m)
    pub chainage_m: f64,
    /// the match's shift from the a-priori prediction (arc, along; m)
    pub shift_m: [f64; 2],
    /// the peak's NCC
    pub ncc: f64,
    /// the second peak's NCC
    pub second: f64,
    /// its a-priori error per axis (m)
    pub sigma_obs_m: f64,
    /// why kept or not
    pub status: TieStatus,
    /// its residual (across, along; m) in the adjustment, if used
    pub residual_m: Option<[f64; 2]>,
    /// its view position (the index in [`TieParams::across`])
    pub position: usize,
}

/// The pixel and line that see world point `w` under `poses`, from line `k`:
/// the secant on the point's camera z (the scan plane), then the pixel of
/// its ray angle.
pub fn project(cam: &Intrinsics, poses: &MountedPoses, w: [f64; 3], k: f64) -> Option<(f64, f64)> {
    let p = Point3::from(w);
    let z = |k: f64| poses.world_from_camera(k).inverse_transform_point(&p);
    let (mut k0, mut k1) = (k, k + 1.0);
    let (mut z0, mut z1) = (z(k0).z, z(k1).z);
    for _ in 0..30 {
        if z1 == z0 {
            break;
        }
        let k2 = k1 - z1 * (k1 - k0) / (z1 - z0);
        (k0, z0) = (k1, z1);
        k1 = k2;
        z1 = z(k1).z;
        if (k1 - k0).abs() < 1e-6 {
            break;
        }
    }
    if !k1.is_finite() {
        return None;
    }
    let c = z(k1);
    let i = cam.pixel_of(&SensorPose { x_s_m: 0.0, y_s_m: 0.0, theta_rad: 0.0 }, c.y.atan2(c.x))?;
    Some((i, k1))
}

/// The NCC of the `n x n` patch against raster `r`'s detail at every shift
/// of the `m x m` search window whose shift `(0, 0)` puts the patch's first
/// cell on raster cell `(r0, q0)` (row-major scores; NaN with fewer than
/// `min_pairs` pairs of values, or no variance). Each shift's five sums
/// are those of the plain NCC, in its order (the patch's rows, then its
/// columns, a pair with a hole skipped: bit for bit, the tests' reference),
/// but a row of shifts is summed at once over a copy of the window (one
/// contiguous loop the compiler vectorises), and where the window's rows
/// have no hole the patch's own sums are shared by every shift.
fn ncc_scores(
    patch: &[f64],
    n: usize,
    r: &IntensityRaster,
    (r0, q0): (isize, isize),
    m: usize,
    min_pairs: usize,
) -> Vec<f64> {
    // the window's detail with its holes (and the raster's outside) 0, and
    // 1 where a value, 0 where a hole: a hole's pair adds an exact 0 to
    // every sum (x 0 or 0 x 0; no sum is ever -0)
    let w = n + m - 1;
    let (mut wy, mut wv) = (vec![0.0f64; w * w], vec![0.0f64; w * w]);
    for a in 0..w {
        for b in 0..w {
            let y = f64::from(r.detail(r0 + a as isize, q0 + b as isize));
            if !y.is_nan() {
                (wy[a * w + b], wv[a * w + b]) = (y, 1.0);
            }
        }
    }
    // the window's rows with a hole
    let holed: Vec<bool> = wv.chunks_exact(w).map(|row| row.contains(&0.0)).collect();
    // the patch's own sums, each shift's where its pairs are all whole (in the same order)
    let (mut px, mut pxx, mut pn) = (0.0f64, 0.0f64, 0.0f64);
    for &x in patch.iter().filter(|x| !x.is_nan()) {
        px += x;
        pxx += x * x;
        pn += 1.0;
    }
    let mut score = vec![f64::NAN; m * m];
    let mut sum: [Vec<f64>; 6] = std::array::from_fn(|_| vec![0.0; m]);
    for sa in 0..m {
        let whole = !holed[sa..sa + n].contains(&true);
        sum.iter_mut().for_each(|v| v.fill(0.0));
        let [sx, sy, sxx, syy, sxy, cnt] = &mut sum;
        for a in 0..n {
            let xs = &patch[a * n..(a + 1) * n];
            let row = (a + sa) * w;
            for (b, &x) in xs.iter().enumerate() {
                if x.is_nan() {
                    continue;
                }
                let ys = &wy[row + b..row + b + m];
                // every shift of the row at once, each its own sums
                for (((y, s), ss), sp) in ys.iter().zip(sy.iter_mut()).zip(syy.iter_mut()).zip(sxy.iter_mut()) {
                    *s += y;
                    *ss += y * y;
                    *sp += x * y;
                }
                if !whole {
                    let (vs, xx) = (&wv[row + b..row + b + m], x * x);
                    for (((v, s), ss), c) in vs.iter().zip(sx.iter_mut()).zip(sxx.iter_mut()).zip(cnt.iter_mut()) {
                        *s += x * v;
                        *ss += xx * v;
                        *c += v;
                    }
                }
            }
        }
        if whole {
            sx.fill(px);
            sxx.fill(pxx);
            cnt.fill(pn);
        }
        for sb in 0..m {
            // an exact count
            if (cnt[sb] as usize) < min_pairs {
                continue;
            }
            let mf = cnt[sb];
            let cov = sxy[sb] - sx[sb] * sy[sb] / mf;
            let vx = sxx[sb] - sx[sb] * sx[sb] / mf;
            let vy = syy[sb] - sy[sb] * sy[sb] / mf;
            if vx > 0.0 && vy > 0.0 {
                score[sa * m + sb] = cov / (vx * vy).sqrt();
            }
        }
    }
    score
}

/// The patch's cells projected into the image on a grid of this step, the
/// cells between interpolated (4: 15 x 15 projections for 57 x 57 cells).
const PROJECT_STEP: usize = 4;

/// What every patch of one image is matched with.
pub(crate) struct Inputs<'a> {
    pub(crate) cam: &'a Intrinsics,
    pub(crate) poses: &'a MountedPoses,
    pub(crate) image: &'a LineImage,
    pub(crate) surface: &'a dyn Surface,
    pub(crate) rasters: &'a RasterSet,
    pub(crate) p: &'a TieParams,
}

/// The world ray (origin, unit direction) of sensor pixel `i` at line `k`.
pub fn ray(cam: &Intrinsics, poses: &MountedPoses, i: f64, k: f64) -> ([f64; 3], [f64; 3]) {
    let iso = poses.world_from_camera(k);
    let (s, c) = cam.offset_angle(i).sin_cos();
    let d = iso.rotation * nalgebra::Vector3::new(c, s, 0.0);
    let o = iso.translation.vector;
    ([o.x, o.y, o.z], [d.x, d.y, d.z])
}

/// An image seen through its poses.
#[derive(Clone, Copy)]
pub struct View<'a> {
    /// the camera
    pub cam: &'a Intrinsics,
    /// its poses (the mounting the prediction uses)
    pub poses: &'a MountedPoses,
    /// its pixels
    pub image: &'a LineImage,
}

/// The image developed on the `n x n` cells of raster `r` about cell `(rc,
/// qc)` (`n = 2 h + 1`; the raster's grid only, not its values): each cell
/// centre projected into the image (on a coarse grid every
/// [`PROJECT_STEP`] cells, warm start `k0`, the cells between
/// interpolated) and the image's logarithm averaged over the cell's
/// footprint there (NaN off the image). Also the cells' (pixel, line).
#[allow(clippy::type_complexity)]
pub(crate) fn develop_cells(
    v: View<'_>,
    surface: &dyn Surface,
    r: &IntensityRaster,
    (rc, qc): (usize, usize),
    h: usize,
    k0: f64,
) -> Option<(Vec<f32>, Vec<(f64, f64)>)> {
    let View { cam, poses, image } = v;
    let n = 2 * h + 1;
    // project the cell centres of a coarse grid (every PROJECT_STEP cells,
    // warm start along the patch's columns), the cells between
    // interpolated bilinearly (the mapping is smooth over a patch; a cell
    // whose corners do not all project is projected itself)
    if rc < h || qc < h {
        return None;
    }
    let project_cell = |a: usize, b: usize, k: f64| {
        let (sg, cc) = r.centre(rc + a - h, qc + b - h);
        project(cam, poses, surface.world(sg, cc), k)
    };
    let grid: Vec<usize> =
        (0..n).step_by(PROJECT_STEP).chain((!(n - 1).is_multiple_of(PROJECT_STEP)).then_some(n - 1)).collect();
    let mut px = vec![(f64::NAN, f64::NAN); n * n];
    for &a in &grid {
        let mut k = k0;
        for &b in &grid {
            if let Some(v) = project_cell(a, b, k) {
                k = v.1;
                px[a * n + b] = v;
            }
        }
    }
    let below = |x: usize| grid[grid.partition_point(|&g| g <= x).saturating_sub(1)];
    let above = |x: usize| grid[grid.partition_point(|&g| g < x).min(grid.len() - 1)];
    for a in 0..n {
        for b in 0..n {
            let (a0, a1, b0, b1) = (below(a), above(a), below(b), above(b));
            if (a0 == a && b0 == b) || !px[a * n + b].0.is_nan() {
                continue;
            }
            let corners = [px[a0 * n + b0], px[a0 * n + b1], px[a1 * n + b0], px[a1 * n + b1]];
            px[a * n + b] = if corners.iter().all(|c| c.0.is_finite()) {
                let u = if a1 > a0 { (a - a0) as f64 / (a1 - a0) as f64 } else { 0.0 };
                let v = if b1 > b0 { (b - b0) as f64 / (b1 - b0) as f64 } else { 0.0 };
                let mix = |f: fn(&(f64, f64)) -> f64| {
                    let w = corners.map(|c| f(&c));
                    (1.0 - u) * ((1.0 - v) * w[0] + v * w[1]) + u * ((1.0 - v) * w[2] + v * w[3])
                };
                (mix(|c| c.0), mix(|c| c.1))
            } else {
                project_cell(a, b, corners.iter().find(|c| c.1.is_finite()).map_or(k0, |c| c.1))
                    .unwrap_or((f64::NAN, f64::NAN))
            };
        }
    }
    let centre = px[h * n + h];
    let (up, dn, fw, bw) = (px[(h + 1) * n + h], px[(h - 1) * n + h], px[h * n + h + 1], px[h * n + h - 1]);
    let hi = (0.25 * ((up.0 - dn.0).abs() + (fw.0 - bw.0).abs())).max(0.5);
    let hk = (0.25 * ((up.1 - dn.1).abs() + (fw.1 - bw.1).abs())).max(0.5);
    if !(centre.0.is_finite() && hi.is_finite() && hk.is_finite()) {
        return None;
    }
    let wide: Vec<f32> = px
        .iter()
        .map(|&(i, k)| {
            // the logarithm: the flash's fall-off multiplies the reflectance
            let v = if i.is_finite() { image.box_mean(i, k, hi, hk) } else { None };
            v.map_or(f32::NAN, |v| v.max(1.0).ln() as f32)
        })
        .collect();
    Some((wide, px))
}

/// One patch at sensor pixel `i0`, line `k0`.
pub(crate) fn one_patch(x: &Inputs<'_>, i0: f64, k0: f64) -> Option<Tie> {
    let Inputs { cam, poses, image, surface, rasters, p } = *x;
    let (o, d) = ray(cam, poses, i0, k0);
    let hit = surface.cast(o, d)?;
    let [sigma, ch, _] = surface.develop(hit)?;
    // the patch with the high-pass's margin
    let h = p.half_cells + HIGH_PASS_CELLS;
    let n = 2 * h + 1;
    let reach = (h + p.search_cells + 1) as f64 * rasters.rasters.first()?.cell_m;
    let r = rasters.covering(ch - reach, ch + reach)?;
    let (rc, qc) = r.cell_of(sigma, ch)?;
    let cell = r.cell_m;
    let (wide, px) = develop_cells(View { cam, poses, image }, surface, r, (rc, qc), h, k0)?;
    let centre = px[h * n + h];
    let wide = band_pass(&wide, n, n, HIGH_PASS_CELLS);
    let (h, m0) = (p.half_cells, HIGH_PASS_CELLS);
    let n = 2 * h + 1;
    let patch: Vec<f64> = (0..n * n).map(|j| f64::from(wide[(j / n + m0) * (n + 2 * m0) + j % n + m0])).collect();
    let (sg_c, c_c) = r.centre(rc, qc);
    let mut tie = Tie {
        pixel: centre.0,
        line: centre.1,
        world: surface.world(sg_c, c_c),
        sigma_m: sg_c,
        chainage_m: c_c,
        shift_m: [0.0; 2],
        ncc: f64::NAN,
        second: f64::NAN,
        sigma_obs_m: p.sigma_m,
        status: TieStatus::Holes,
        residual_m: None,
        position: 0,
    };
    let min_pairs = (p.min_valid * (n * n) as f64) as usize;
    if patch.iter().filter(|v| !v.is_nan()).count() < min_pairs {
        return Some(tie);
    }
    let sw = p.search_cells as isize;
    let m = (2 * sw + 1) as usize;
    let score = ncc_scores(&patch, n, r, (rc as isize - h as isize - sw, qc as isize - h as isize - sw), m, min_pairs);
    let best = (0..m * m).filter(|&j| score[j].is_finite()).max_by(|&x, &y| score[x].total_cmp(&score[y]));
    let Some(best) = best else { return Some(tie) };
    let (ba, bb) = ((best / m) as isize, (best % m) as isize);
    let peak = score[best];
    // the second peak: the highest other local maximum farther than 2 cells
    let local_max = |j: usize| {
        let (a, b) = ((j / m) as isize, (j % m) as isize);
        let v = score[j];
        v.is_finite()
            && (-1..=1).all(|da: isize| {
                (-1..=1).all(|db: isize| {
                    let (x, y) = (a + da, b + db);
                    (da == 0 && db == 0)
                        || x < 0
                        || y < 0
                        || x >= m as isize
                        || y >= m as isize
                        || !(score[x as usize * m + y as usize] > v)
                })
            })
    };
    let second = (0..m * m)
        .filter(|&j| ((j / m) as isize - ba).abs().max(((j % m) as isize - bb).abs()) > 2 && local_max(j))
        .map(|j| score[j])
        .fold(f64::NEG_INFINITY, f64::max);
    tie.ncc = peak;
    tie.second = second;
    tie.status = if ba == 0 || bb == 0 || ba == 2 * sw || bb == 2 * sw {
        TieStatus::Edge
    } else if peak < p.min_ncc {
        TieStatus::Weak
    } else if second > p.max_second * peak {
        TieStatus::Ambiguous
    } else {
        TieStatus::Accepted
    };
    if tie.status != TieStatus::Edge {
        let at = |a: isize, b: isize| score[a as usize * m + b as usize];
        let vertex = |lo: f64, mid: f64, hi: f64| {
            let den = lo - 2.0 * mid + hi;
            if den < 0.0 {
                (0.5 * (lo - hi) / den).clamp(-0.5, 0.5)
            } else {
                0.0
            }
        };
        let da = vertex(at(ba - 1, bb), peak, at(ba + 1, bb));
        let db = vertex(at(ba, bb - 1), peak, at(ba, bb + 1));
        if da.is_finite() && db.is_finite() {
            tie.shift_m = [((ba - sw) as f64 + da) * cell, ((bb - sw) as f64 + db) * cell];
        } else {
            tie.status = TieStatus::Holes;
        }
        tie.world = surface.world(sg_c + tie.shift_m[0], c_c + tie.shift_m[1]);
        tie.sigma_m = sg_c + tie.shift_m[0];
        tie.chainage_m = c_c + tie.shift_m[1];
    }
    Some(tie)
}

/// The ties of one image: patches every `step_lines` lines at the view
/// positions `across`, predicted with `poses` (the a-priori mounting),
/// matched against `rasters`, checked against their neighbours; in
/// line order, then view position (stable).
pub fn match_image(
    cam: &Intrinsics,
    poses: &MountedPoses,
    image: &LineImage,
    surface: &dyn Surface,
    rasters: &RasterSet,
    p: &TieParams,
) -> Vec<Tie> {
    let inputs = Inputs { cam, poses, image, surface, rasters, p };
    let px = cam.pixels as f64 - 1.0;
    let centres: Vec<(usize, f64, f64)> = (0..)
        .map(|j| p.step_lines / 2 + j * p.step_lines)
        .take_while(|k| *k < image.lines)
        .flat_map(|k| p.across.iter().enumerate().map(move |(q, f)| (q, f * px, k as f64)))
        .collect();
    let found: Vec<(usize, Option<Tie>)> = centres.par_iter().map(|&(q, i, k)| (q, one_patch(&inputs, i, k))).collect();
    let mut ties: Vec<(usize, Tie)> =
        found.into_iter().filter_map(|(q, t)| t.map(|t| (q, Tie { position: q, ..t }))).collect();
    flag_inconsistent(&mut ties, p);
    ties.drain(..).map(|(_, t)| t).collect()
}

/// Consistency with the neighbours at the same view position along the
/// run: an accepted tie farther than `neighbour_max_m` from the median
/// shift of the accepted ties within `neighbour_m` (at least 2) becomes
/// `inconsistent`.
pub(crate) fn flag_inconsistent(ties: &mut [(usize, Tie)], p: &TieParams) {
    let median = |mut v: Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let flags: Vec<bool> = (0..ties.len())
        .map(|j| {
            let (q, t) = &ties[j];
            if t.status != TieStatus::Accepted {
                return false;
            }
            let near: Vec<&Tie> = ties
                .iter()
                .enumerate()
                .filter(|(x, (qq, u))| {
                    *x != j
                        && qq == q
                        && u.status == TieStatus::Accepted
                        && (u.chainage_m - t.chainage_m).abs() <= p.neighbour_m
                })
                .map(|(_, (_, u))| u)
                .collect();
            if near.len() < 2 {
                return false;
            }
            let m0 = median(near.iter().map(|u| u.shift_m[0]).collect());
            let m1 = median(near.iter().map(|u| u.shift_m[1]).collect());
            (t.shift_m[0] - m0).hypot(t.shift_m[1] - m1) > p.neighbour_max_m
        })
        .collect();
    for ((_, t), bad) in ties.iter_mut().zip(flags) {
        if bad {
            t.status = TieStatus::Inconsistent;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The reference: the NCC of the patch against the raster shifted by `(a, b)` cells; `None`
    /// with too few pairs.
    fn ncc(patch: &[f64], n: usize, raster: &IntensityRaster, r0: isize, q0: isize, min_pairs: usize) -> Option<f64> {
        let (mut sx, mut sy, mut sxx, mut syy, mut sxy, mut m) = (0.0, 0.0, 0.0, 0.0, 0.0, 0usize);
        for a in 0..n {
            for b in 0..n {
                let x = patch[a * n + b];
                let y = raster.detail(r0 + a as isize, q0 + b as isize);
                if x.is_nan() || y.is_nan() {
                    continue;
                }
                let y = f64::from(y);
                sx += x;
                sy += y;
                sxx += x * x;
                syy += y * y;
                sxy += x * y;
                m += 1;
            }
        }
        if m < min_pairs {
            return None;
        }
        let mf = m as f64;
        let cov = sxy - sx * sy / mf;
        let vx = sxx - sx * sx / mf;
        let vy = syy - sy * sy / mf;
        (vx > 0.0 && vy > 0.0).then(|| cov / (vx * vy).sqrt())
    }

    /// A deterministic pseudo-random stream in [0, 1) (splitmix64).
    fn stream(mut s: u64) -> impl FnMut() -> f64 {
        move || {
            s = s.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = s;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            (z ^ (z >> 31)) as f64 / 2f64.powi(64)
        }
    }

    /// [`ncc_scores`] against [`ncc`] shift by shift, bit for bit: a raster
    /// with holes and one without, a patch with holes, windows inside (every
    /// score then finite), across the raster's edges and off it, the
    /// matchings' patch and search sizes (41 / 17, 29 / 25) and others.
    #[test]
    fn a_row_of_shifts_at_once_gives_the_shift_by_shift_scores_bit_for_bit() {
        let mut u = stream(7);
        let mut r = IntensityRaster::new(0, (0.0, 1.2), (0.0, 1.4), 0.02);
        // holes (10 %, then none: the whole rows' path)
        for holes in [0.1, 0.0] {
            let values: Vec<f32> =
                (0..r.rows * r.cols).map(|_| if u() < holes { f32::NAN } else { (100.0 * u()) as f32 }).collect();
            r.set_values(&values);
            for (n, m, r0, q0) in [
                (41, 17, 2, 3),
                (29, 25, 4, 10),
                (41, 17, 5, 7),
                (29, 25, 20, 15),
                (41, 17, -10, 40),
                (11, 3, 48, 58),
                (9, 8, 0, 0),
            ] {
                let patch: Vec<f64> = (0..n * n).map(|_| if u() < 0.05 { f64::NAN } else { u() - 0.5 }).collect();
                let min_pairs = (0.7 * (n * n) as f64) as usize;
                let lanes = ncc_scores(&patch, n, &r, (r0, q0), m, min_pairs);
                let mut finite = 0;
                for a in 0..m {
                    for b in 0..m {
                        let one = ncc(&patch, n, &r, r0 + a as isize, q0 + b as isize, min_pairs).unwrap_or(f64::NAN);
                        assert_eq!(
                            lanes[a * m + b].to_bits(),
                            one.to_bits(),
                            "n {n} m {m} at ({r0}, {q0}) shift ({a}, {b})"
                        );
                        finite += usize::from(one.is_finite());
                    }
                }
                if r0 >= 0 && r0 + (n + m) as isize <= r.rows as isize {
                    assert!(finite == m * m, "n {n} m {m}: {finite} scores");
                }
            }
        }
    }
}
