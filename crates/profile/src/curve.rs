//! The curved axis (`[axis] model = "curve"`, or `file`): sections normal
//! to a smooth 3-D centre line, chainage its 3-D arc length.
//!
//! # Algorithm
//! 1. First guess (`model = "curve"`): the cloud's subsample is cut into
//!    half-block stretches along its principal direction (or `[axis]
//!    start -> end`); the centre line is the spline
//!    ([`CurvedAlignment`]) through their centroids, run out straight
//!    beyond the ends. With a `file`, the given alignment is the centre
//!    line and is not refitted.
//! 2. Chainage 0 is the cloud's lowest chainage along it (or `[axis]
//!    start`'s foot on it); with a `file`, the file's chainage, blocks
//!    starting on its block grid (`first row + k block_length_m`) at or
//!    before the cloud's start.
//! 3. Blocks and sections are planned along the chainage as for the
//!    straight axis; each slice is the slab of `slice_width_m` normal to
//!    the centre line at its middle, fitted in that normal section's frame
//!    (so `x0_m`, `y0_m` are relative to the centre line there).
//! 4. The centre line is refitted through the section centres: at knots
//!    every [`KNOT_SPACING_M`] (at most an eighth of a block), a local
//!    quadratic in chainage, tricube-weighted over half a block either side
//!    (LOESS: W. S. Cleveland, "Robust locally weighted regression and
//!    smoothing scatterplots", JASA 74, 1979, doi:10.1080/01621459.1979.10481038),
//!    which keeps a circular curve's shape (its bias is R^-3 small: 0.1 mm
//!    at R = 150 m) and averages the centres' millimetre noise; the spline
//!    runs through the knots. Steps 2-4 repeat until no point within the
//!    lining's radius of the centre line, at any section, moves by more
//!    than `axis_tolerance_m`.
//!
//! Each block's `frame` is its chord frame: the straight line from the
//! centre line's point at the block's start chainage to the one at its end
//! (what the later stages, straight per block, use; docs/profile.md).

use crate::axis::first_axis;
use crate::pipeline::{
    check_only_block, collect_fits, finish, log_iteration, AxisModel, Outcome, ProfileParams, Progress,
};
use crate::section::{fit_slice, FailedSection, SectionFit};
use crate::slices::{band_margins, cut_bands, plan_slices, search_radius_m, Band, BandAxis};
use crate::summary::{CentreLine, ProfileResult, Timings};
use crate::{PointSource, ProfileError};
use rayon::prelude::*;
use std::time::Instant;
use tunnelrecon_cloud::PointChunk;
use tunnelrecon_geometry::alignment::{Alignment, Station};
use tunnelrecon_geometry::curved::CurvedAlignment;
use tunnelrecon_geometry::v3::sub;
use tunnelrecon_geometry::{BlockFrame, P3};

/// Largest spacing of the fitted centre line's knots (m).
pub const KNOT_SPACING_M: f64 = 2.5;

/// Points farther than this from the centre line have no station (m): no
/// lining is that wide (road tunnels' semi-axes are 5-8 m).
pub const REACH_M: f64 = 20.0;

/// How far the fitted centre line runs beyond the cloud's ends (m).
const END_RUN_OUT_M: f64 = 1.0;

/// The local quadratic's window holds at least this many centres (so
/// that it widens to a one-sided span of twice its reach at the ends, as
/// Cleveland's nearest-neighbour span).
const NEAREST_CENTRES: usize = 8;

/// Largest spacing of `polyline_world` (m, SPEC.md).
const POLYLINE_SPACING_M: f64 = 1.0;

impl BandAxis for CurvedAlignment {
    fn chainages(&self, c: &PointChunk) -> Vec<f64> {
        (0..c.len())
            .into_par_iter()
            .map(|i| self.station_from_world(c.point(i)).map_or(f64::NAN, |s| s.chainage_m))
            .collect()
    }
    fn point_at(&self, c: f64) -> P3 {
        CurvedAlignment::point_at(self, c)
    }
}

fn axis_err(reason: impl Into<String>) -> ProfileError {
    ProfileError::Axis { reason: reason.into() }
}

/// An alignment with its chainage fixed: chainage 0 (or the file's), block
/// 0's start and the cloud's length from there.
struct Placed {
    align: CurvedAlignment,
    /// the subsample's chainages, sorted
    sub_chainages: Vec<f64>,
    chainage0_m: f64,
    length_m: f64,
}

/// Step 2 of the module docs; `anchor`: the world point of chainage 0
/// (the first refit's, so that later ones do not flip between the
/// subsample's extreme points).
fn place(
    align: CurvedAlignment,
    sub_points: &[P3],
    params: &ProfileParams,
    anchor: Option<P3>,
) -> Result<Placed, ProfileError> {
    let mut cs: Vec<f64> =
        sub_points.par_iter().filter_map(|&p| align.station_from_world(p).map(|s| s.chainage_m)).collect();
    if cs.len() < sub_points.len().div_ceil(2).max(10) {
        return Err(axis_err(format!(
            "only {} of {} points of the cloud lie within {REACH_M} m of the centre line; check [axis] (its file, start and end)",
            cs.len(),
            sub_points.len()
        )));
    }
    cs.sort_by(f64::total_cmp);
    let cmin = cs[0];
    let l = params.block_length_m;
    let start_world = anchor.or(params.axis.map(|h| h.start));
    let (align, shift, chainage0_m) = match (&params.axis_model, start_world) {
        (AxisModel::Alignment(_), _) => {
            let first = align.chainage_start_m();
            (align, 0.0, first + ((cmin - first) / l).floor() * l)
        }
        (_, Some(start_world)) => {
            let zero = align
                .station_from_world(start_world)
                .ok_or_else(|| {
                    axis_err(format!(
                        "[axis] start (or chainage 0 of the first fit) is more than {REACH_M} m from the fitted centre line, or beyond its ends"
                    ))
                })?
                .chainage_m;
            let start = align.chainage_start_m();
            (align.with_chainage_start(start - zero), zero, 0.0)
        }
        (_, None) => {
            let start = align.chainage_start_m();
            (align.with_chainage_start(start - cmin), cmin, 0.0)
        }
    };
    for c in cs.iter_mut() {
        *c -= shift;
    }
    let length_m = cs[cs.len() - 1] - chainage0_m;
    if length_m < params.slice_width_m {
        return Err(axis_err(format!(
            "the cloud extends {length_m:.3} m along the centre line, less than one slice ({} m)",
            params.slice_width_m
        )));
    }
    Ok(Placed { align, sub_chainages: cs, chainage0_m, length_m })
}

/// Step 1 of the module docs: the centre line through the centroids of
/// half-block stretches of the subsample (smoothed as the section centres
/// are, see [`through_centres`]), the stretches cut along the principal
/// direction first, then twice more along the guess itself (so that the
/// stretches at a curve's ends are cut across it, not obliquely).
fn first_guess(sub_points: &[P3], params: &ProfileParams) -> Result<CurvedAlignment, ProfileError> {
    let (origin, dir) = match params.axis {
        Some(h) => (h.start, sub(h.end, h.start)),
        None => first_axis(sub_points)?,
    };
    let line = BlockFrame::new(origin, dir, 0.0).map_err(|e| axis_err(e.to_string()))?;
    let mut cs: Vec<f64> = sub_points.iter().map(|&p| line.chainage(p)).collect();
    let mut guess = None;
    for _ in 0..3 {
        let centroids = stretch_centroids(sub_points, &cs, origin, 0.5 * params.block_length_m);
        let (Some(first), Some(last)) = (centroids.first(), centroids.last()) else {
            return Err(axis_err(format!(
                "first guess of the centre line: no stretch of {} m holds enough points ({} points in the subsample)",
                0.5 * params.block_length_m,
                sub_points.len()
            )));
        };
        if centroids.len() < 2 {
            return Err(axis_err(format!(
                "first guess of the centre line: the cloud covers one stretch of {} m; a curved axis needs at least two",
                0.5 * params.block_length_m
            )));
        }
        let (lo, hi) = (first.0, last.0);
        let run_out = END_RUN_OUT_M + 0.25 * params.block_length_m;
        let a = through_centres(&centroids, lo - run_out, hi + run_out, params)
            .map_err(|e| axis_err(format!("first guess of the centre line: {e}")))?;
        cs = sub_points.par_iter().map(|&p| a.station_from_world(p).map_or(f64::NAN, |s| s.chainage_m)).collect();
        guess = Some(a);
    }
    guess.ok_or_else(|| axis_err("no first guess"))
}

/// `(mean chainage, centroid)` of the points in stretches of about `bin`
/// (m) of chainage `cs` (NaN: no chainage), those with ten points or more.
fn stretch_centroids(points: &[P3], cs: &[f64], origin: P3, bin: f64) -> Vec<(f64, P3)> {
    let valid = || cs.iter().copied().filter(|c| !c.is_nan());
    let lo = valid().fold(f64::INFINITY, f64::min);
    let hi = valid().fold(f64::NEG_INFINITY, f64::max);
    let n = (((hi - lo) / bin).round() as usize).max(2);
    let width = (hi - lo) / n as f64;
    let mut sums = vec![(0.0f64, [0.0f64; 3], 0usize); n];
    for (p, &c) in points.iter().zip(cs) {
        if c.is_nan() {
            continue;
        }
        let k = (((c - lo) / width) as usize).min(n - 1);
        let d = sub(*p, origin);
        sums[k].0 += c;
        for j in 0..3 {
            sums[k].1[j] += d[j];
        }
        sums[k].2 += 1;
    }
    sums.iter()
        .filter(|s| s.2 >= 10)
        .map(|(c, d, count)| {
            let n = *count as f64;
            (c / n, [0, 1, 2].map(|j| origin[j] + d[j] / n))
        })
        .collect()
}

/// The given alignment (`[axis] file`), checked by the survey when read.
fn given(rows: &[(f64, P3)]) -> Result<CurvedAlignment, ProfileError> {
    let points: Vec<P3> = rows.iter().map(|r| r.1).collect();
    let first = rows.first().map_or(0.0, |r| r.0);
    CurvedAlignment::new(&points, first, REACH_M).map_err(|e| axis_err(format!("the [axis] file: {e}")))
}

/// Step 4 of the module docs: the centre line through the section
/// centres, over `[lo, hi]` of the current chainage.
pub(crate) fn through_centres(
    centres: &[(f64, P3)],
    lo: f64,
    hi: f64,
    params: &ProfileParams,
) -> Result<CurvedAlignment, ProfileError> {
    if centres.len() < 2 {
        return Err(axis_err(format!("{} section centre(s): a centre line needs two", centres.len())));
    }
    let spacing = if params.sections_per_block > 1 {
        0.95 * params.block_length_m / (params.sections_per_block - 1) as f64
    } else {
        params.block_length_m
    };
    let half_window = (0.5 * params.block_length_m).max(2.5 * spacing);
    let step = KNOT_SPACING_M.min(params.block_length_m / 8.0);
    let n = (((hi - lo) / step).ceil() as usize).max(1);
    let origin = centres[0].1;
    let knots: Vec<P3> = (0..=n)
        .map(|i| {
            let c = lo + (hi - lo) * i as f64 / n as f64;
            let rel = local_quadratic(centres, origin, c, half_window);
            [origin[0] + rel[0], origin[1] + rel[1], origin[2] + rel[2]]
        })
        .collect();
    CurvedAlignment::new(&knots, lo, REACH_M)
        .map_err(|e| axis_err(format!("the centre line through the sections: {e}")))
}

/// The tricube-weighted local quadratic (a line with fewer than four
/// centres) of the centres (relative to `origin`) at chainage `c`; the
/// window widens to hold at least [`NEAREST_CENTRES`] centres.
fn local_quadratic(centres: &[(f64, P3)], origin: P3, c: f64, half_window: f64) -> P3 {
    let mut d: Vec<f64> = centres.iter().map(|(ci, _)| (ci - c).abs()).collect();
    d.sort_by(f64::total_cmp);
    let w_reach = half_window.max(1.0001 * d[d.len().min(NEAREST_CENTRES) - 1]).max(1e-6);
    let degree = if centres.len() >= 4 { 2 } else { 1 };
    let k = degree + 1;
    // normal equations of sum w (p - sum_j beta_j t^j)^2, per coordinate
    let mut ata = [[0.0f64; 3]; 3];
    let mut atb = [[0.0f64; 3]; 3];
    for (ci, p) in centres {
        let t = ci - c;
        let u = t.abs() / w_reach;
        if u >= 1.0 {
            continue;
        }
        let w = (1.0 - u * u * u).powi(3);
        let basis = [1.0, t, t * t];
        let rel = sub(*p, origin);
        for r in 0..k {
            for q in 0..k {
                ata[r][q] += w * basis[r] * basis[q];
            }
            for j in 0..3 {
                atb[r][j] += w * basis[r] * rel[j];
            }
        }
    }
    let beta0 = solve_first(&ata, &atb, k);
    beta0.unwrap_or_else(|| {
        // degenerate weights: the nearest centre
        let nearest = centres.iter().min_by(|a, b| (a.0 - c).abs().total_cmp(&(b.0 - c).abs())).map_or(origin, |x| x.1);
        sub(nearest, origin)
    })
}

/// The first unknown (the value at `t = 0`) of the `k x k` system, for
/// three right-hand sides; Gaussian elimination with partial pivoting.
fn solve_first(a: &[[f64; 3]; 3], b: &[[f64; 3]; 3], k: usize) -> Option<P3> {
    let (mut a, mut b) = (*a, *b);
    for col in 0..k {
        let piv = (col..k).max_by(|&i, &j| a[i][col].abs().total_cmp(&a[j][col].abs()))?;
        if !(a[piv][col].abs() > 1e-12 * (1.0 + a[0][0].abs())) {
            return None;
        }
        a.swap(col, piv);
        b.swap(col, piv);
        for r in col + 1..k {
            let f = a[r][col] / a[col][col];
            for q in col..k {
                a[r][q] -= f * a[col][q];
            }
            for j in 0..3 {
                b[r][j] -= f * b[col][j];
            }
        }
    }
    let mut x = [[0.0f64; 3]; 3];
    for r in (0..k).rev() {
        for j in 0..3 {
            let s: f64 = (r + 1..k).map(|q| a[r][q] * x[q][j]).sum();
            x[r][j] = (b[r][j] - s) / a[r][r];
        }
    }
    Some(x[0])
}

/// The largest move, between two centre lines, of the section coordinates
/// of the points within `radius_m` of `from` at the chainages `cs`
/// (infinite when a point has no station on `to`).
fn moved_m(from: &CurvedAlignment, to: &CurvedAlignment, cs: &[f64], radius_m: f64) -> f64 {
    let mut worst = 0.0f64;
    for &c in cs {
        for (x, y) in [(0.0, 0.0), (radius_m, 0.0), (-radius_m, 0.0), (0.0, radius_m), (0.0, -radius_m)] {
            let p = from.world_from_station(Station { chainage_m: c, x_m: x, y_m: y });
            let Some(s) = to.station_from_world(p) else { return f64::INFINITY };
            worst = worst.max((s.chainage_m - c).abs()).max((s.x_m - x).abs()).max((s.y_m - y).abs());
        }
    }
    worst
}

/// The straight frame of the section normal to the centre line at `c`.
fn normal_frame(align: &CurvedAlignment, c: f64) -> Result<BlockFrame, ProfileError> {
    let f = align.section_frame(c);
    BlockFrame::new(f.origin_world, f.tangent, c).map_err(|e| axis_err(e.to_string()))
}

/// The profile stage on a curved centre line (see the module docs); the
/// subsample pass is done.
pub(crate) fn fit_curved(
    src: &mut dyn PointSource,
    params: &ProfileParams,
    sub_points: Vec<P3>,
    seen: u64,
    hint: Option<u64>,
    (t_start, mut decode_s): (Instant, f64),
    progress: &dyn Fn(Progress),
) -> Result<ProfileResult, ProfileError> {
    let fixed = matches!(params.axis_model, AxisModel::Alignment(_));
    let initial = match &params.axis_model {
        AxisModel::Alignment(rows) => given(rows)?,
        _ => first_guess(&sub_points, params)?,
    };
    let mut placed = place(initial, &sub_points, params, None)?;
    let mut anchor: Option<P3> = None;
    let mut fit_s = 0.0;
    let mut passes = 1;
    let mut bands: Vec<Band> = Vec::new();
    let mut band_align: Option<CurvedAlignment> = None;
    let mut fits: Vec<SectionFit> = Vec::new();
    let mut failed: Vec<FailedSection> = Vec::new();
    let mut radius_m = 10.0f64;
    let mut iterations = 0;
    // the centre line the final sections were cut on, and its blocks
    let mut cut_on: Option<(Placed, usize)> = None;
    for iteration in 1..=params.max_axis_iterations {
        iterations = iteration;
        let (n_blocks, mut slices) = plan_slices(placed.length_m, params);
        check_only_block(params, n_blocks)?;
        let c0 = placed.chainage0_m;
        for s in slices.iter_mut() {
            s.chainage_m += c0;
            s.from_m += c0;
            s.to_m += c0;
            s.block_from_m += c0;
            s.block_to_m += c0;
        }
        let mids: Vec<f64> = slices.iter().map(|s| 0.5 * (s.from_m + s.to_m)).collect();
        let need_pass = match &band_align {
            None => true,
            Some(old) => {
                bands.len() != slices.len() || moved_m(old, &placed.align, &mids, radius_m) > 0.5 * params.band_margin_m
            }
        };
        if need_pass {
            passes += 1;
            let t = Instant::now();
            let margins = band_margins(&slices, &placed.sub_chainages, params.band_margin_m, search_radius_m(params));
            bands = cut_bands(src, &placed.align, &slices, &margins, passes, hint, progress)?;
            decode_s += t.elapsed().as_secs_f64();
            band_align = Some(placed.align.clone());
        }
        let t = Instant::now();
        let frames: Vec<BlockFrame> = mids.iter().map(|&c| normal_frame(&placed.align, c)).collect::<Result<_, _>>()?;
        let results: Vec<Result<SectionFit, ProfileError>> = slices
            .par_iter()
            .zip(bands.par_iter())
            .zip(frames.par_iter())
            .map(|((s, band), frame)| fit_slice(s, band, frame, params))
            .collect();
        fit_s += t.elapsed().as_secs_f64();
        let (new_fits, new_failed, stable) = collect_fits(&slices, results, &failed, n_blocks, params)?;
        fits = new_fits;
        failed = new_failed;
        radius_m = fits.iter().map(|f| f.a_m.max(f.b_m)).fold(0.0, f64::max);
        if fixed {
            log_iteration(iteration, &fits, 0.0, progress);
            cut_on = Some((placed, n_blocks));
            break;
        }
        let centres: Vec<(f64, P3)> =
            fits.iter().map(|f| (0.5 * (f.slice_from_m + f.slice_to_m), f.center_world)).collect();
        let (lo, hi) = (placed.sub_chainages[0], placed.sub_chainages[placed.sub_chainages.len() - 1]);
        let refit = through_centres(&centres, lo - END_RUN_OUT_M, hi + END_RUN_OUT_M, params)?;
        let next = place(refit, &sub_points, params, anchor)?;
        anchor = anchor.or(Some(next.align.point_at(0.0)));
        let mut probe = mids.clone();
        probe.extend([0.0, placed.length_m]);
        let moved = moved_m(&placed.align, &next.align, &probe, radius_m);
        log_iteration(iteration, &fits, moved, progress);
        let done = moved < params.axis_tolerance_m && iteration >= 2 && stable;
        cut_on = Some((std::mem::replace(&mut placed, next), n_blocks));
        if done {
            break;
        }
    }
    let (placed, n_blocks) = cut_on.ok_or_else(|| axis_err("max_axis_iterations is 0"))?;
    let (align, c0, length_m) = (&placed.align, placed.chainage0_m, placed.length_m);
    let l = params.block_length_m;
    let block_frames: Vec<BlockFrame> = (0..n_blocks)
        .map(|k| {
            let (a, b) = (c0 + k as f64 * l, c0 + ((k + 1) as f64 * l).min(length_m));
            let (pa, pb) = (align.point_at(a), align.point_at(b));
            BlockFrame::new(pa, sub(pb, pa), a).map_err(|e| axis_err(format!("block {k}'s chord: {e}")))
        })
        .collect::<Result<_, _>>()?;
    let n = ((length_m / POLYLINE_SPACING_M).ceil() as usize).max(1);
    let polyline_world = (0..=n)
        .map(|i| {
            let c = c0 + length_m * i as f64 / n as f64;
            let p = align.point_at(c);
            [c, p[0], p[1], p[2]]
        })
        .collect();
    let model = if fixed { "file" } else { "curve" };
    let total_s = t_start.elapsed().as_secs_f64();
    Ok(finish(
        src,
        params,
        Outcome {
            fits,
            failed,
            block_frames,
            global: normal_frame(align, c0)?,
            n_blocks,
            length_m,
            chainage0_m: c0,
            centre_line: Some(CentreLine { model: model.into(), polyline_world }),
            n_points: seen,
            iterations,
            passes,
            timings: Timings { decode_s, fit_s, total_s },
        },
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_local_quadratic_keeps_a_parabola_and_averages_noise() {
        // centres on z = 0.001 c^2 every 3.8 m: reproduced exactly
        let centres: Vec<(f64, P3)> = (0..12)
            .map(|i| {
                let c = i as f64 * 3.8;
                (c, [c, 0.5 * c, 0.001 * c * c])
            })
            .collect();
        for c in [0.0, 7.3, 20.0, 41.8, 43.0] {
            let p = local_quadratic(&centres, [0.0; 3], c, 10.0);
            assert!((p[0] - c).abs() < 1e-9 && (p[1] - 0.5 * c).abs() < 1e-9, "{p:?}");
            assert!((p[2] - 0.001 * c * c).abs() < 1e-9, "{p:?} at {c}");
        }
        // three centres: a line through them
        let p = local_quadratic(&centres[..3], [0.0; 3], 5.0, 10.0);
        assert!((p[0] - 5.0).abs() < 1e-9);
    }

    #[test]
    fn a_refit_through_centres_on_a_circle_stays_on_it() {
        // R = 150 m, sections as the paper's (0, 3.8, ..., 19, 20, ...), no noise
        let r = 150.0;
        let params = ProfileParams::default();
        let mut centres = Vec::new();
        for k in 0..4 {
            for j in 0..6 {
                let c = k as f64 * 20.0 + j as f64 * 3.8;
                let t = c / r;
                centres.push((c, [r * t.sin(), r * (1.0 - t.cos()), 0.0]));
            }
        }
        let a = through_centres(&centres, -1.0, 80.0, &params).unwrap();
        let mut worst = 0.0f64;
        for i in 0..=790 {
            let c = i as f64 * 0.1;
            let p = a.point_at(c);
            let off = (p[0].hypot(p[1] - r) - r).abs();
            worst = worst.max(off);
        }
        // the LOESS bias of a circle: far below the centres' noise
        assert!(worst < 2e-4, "{worst} m off the circle");
        // the chainage is the arc length: 0.1 mm per 79 m
        let at = |c: f64| a.station_from_world([r * (c / r).sin(), r * (1.0 - (c / r).cos()), 0.0]).unwrap().chainage_m;
        let arc = at(79.0) - at(0.0);
        assert!((arc - 79.0).abs() < 1e-4, "{arc}");
    }
}
