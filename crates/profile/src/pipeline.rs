use crate::summary::{summarize, ProfileResult};
use crate::{PointSource, ProfileError};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::time::Instant;
use tunnelrecon_geometry::line_fit::fit_line;
use tunnelrecon_geometry::robust::{self, RobustParams};
use tunnelrecon_geometry::v3::{dot, sub};
use tunnelrecon_geometry::{BlockFrame, Ellipse, GeometryError, P2, P3};

/// `[axis] start` and `end` of survey.toml: chainage 0 at `start`, the axis
/// pointing from `start` to `end`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct AxisHint {
    /// world point of chainage 0
    pub start: P3,
    /// a world point further along the tunnel
    pub end: P3,
}

/// Parameters of [`fit_profiles`]. `Serialize` so that a run can hash them
/// (a stage reruns when its settings change).
#[derive(Debug, Clone, Serialize)]
pub struct ProfileParams {
    /// block length (default 20 m, the MIT 2022 guidelines)
    pub block_length_m: f64,
    /// slice thickness (default 0.1 m, as the paper)
    pub slice_width_m: f64,
    /// sections per block (default 6, as the paper)
    pub sections_per_block: usize,
    /// the robust section fit
    pub robust: RobustParams,
    /// maximum axis/section iterations (default 8)
    pub max_axis_iterations: usize,
    /// points kept in memory for the first axis (default 200 000)
    pub subsample_points: usize,
    /// optional axis from survey.toml
    pub axis: Option<AxisHint>,
    /// points per section kept for figures (default 3000)
    pub plot_points: usize,
    /// margin around each slice cached between iterations (default 0.25 m)
    pub band_margin_m: f64,
    /// fit only this block (its axis then comes from its own sections)
    pub only_block: Option<usize>,
    /// the axes have converged when no section coordinate within
    /// `max_semi_axis_m` of them moves more than this (default 0.01 mm;
    /// slices gain and lose points as the axis moves, so the fixed point is
    /// only defined to about a micrometre)
    pub axis_tolerance_m: f64,
}

impl Default for ProfileParams {
    fn default() -> Self {
        ProfileParams {
            block_length_m: 20.0,
            slice_width_m: 0.1,
            sections_per_block: 6,
            robust: RobustParams::default(),
            max_axis_iterations: 8,
            subsample_points: 200_000,
            axis: None,
            plot_points: 3000,
            band_margin_m: 0.25,
            only_block: None,
            axis_tolerance_m: 1e-5,
        }
    }
}

/// Progress of [`fit_profiles`], for a progress bar.
#[derive(Debug, Clone, Copy)]
pub enum Progress {
    /// points streamed so far in a pass (of `total` when known)
    Reading {
        /// pass number, from 1
        pass: usize,
        /// points read in this pass
        points: u64,
        /// total points, if known
        total: Option<u64>,
    },
    /// an axis iteration fitted its sections
    Fitted {
        /// iteration, from 1
        iteration: usize,
        /// largest axis movement (m at the lining)
        axis_moved_m: f64,
    },
}

/// Points of a section kept for figures.
#[derive(Debug, Clone, Default)]
pub struct SectionPoints {
    /// section coordinates of a subsample of the slice
    pub xy: Vec<P2>,
    /// whether each kept point is lining (an inlier)
    pub inlier: Vec<bool>,
    /// signed residuals of all inliers (m), for histograms
    pub inlier_residuals_m: Vec<f64>,
}

/// One fitted cross-section (the paper's Table 1 row, and more).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct SectionFit {
    /// block index
    pub block: usize,
    /// section index within the block
    pub section: usize,
    /// nominal chainage (m)
    pub chainage_m: f64,
    /// slice start (m)
    pub slice_from_m: f64,
    /// slice end (m)
    pub slice_to_m: f64,
    /// semi-axis within 45 degrees of horizontal (m)
    pub a_m: f64,
    /// the other semi-axis (m)
    pub b_m: f64,
    /// rotation, (-pi/4, pi/4] (rad)
    pub phi_rad: f64,
    /// centre x in the block frame (m)
    pub x0_m: f64,
    /// centre y in the block frame (m)
    pub y0_m: f64,
    /// rms orthogonal distance of the inliers (m)
    pub rms_m: f64,
    /// mean squared orthogonal distance of the inliers (m^2)
    pub mse_m2: f64,
    /// the paper's radial error (percent)
    pub radial_error_pct: f64,
    /// points in the slice
    pub n_points: usize,
    /// lining points (inliers)
    pub n_inliers: usize,
    /// centre in world coordinates
    pub center_world: P3,
    /// standard deviations of a, b, phi, x0, y0
    pub std: SectionStd,
    /// robust residual scale (m)
    pub scale_m: f64,
    /// points for figures
    #[serde(skip)]
    pub points: SectionPoints,
}

/// Standard deviations of a section's parameters.
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
pub struct SectionStd {
    /// of a (m)
    #[serde(deserialize_with = "tunnelrecon_geometry::serde_f64::nan_if_null")]
    pub a_m: f64,
    /// of b (m)
    #[serde(deserialize_with = "tunnelrecon_geometry::serde_f64::nan_if_null")]
    pub b_m: f64,
    /// of phi (rad)
    #[serde(deserialize_with = "tunnelrecon_geometry::serde_f64::nan_if_null")]
    pub phi_rad: f64,
    /// of x0 (m)
    #[serde(deserialize_with = "tunnelrecon_geometry::serde_f64::nan_if_null")]
    pub x0_m: f64,
    /// of y0 (m)
    #[serde(deserialize_with = "tunnelrecon_geometry::serde_f64::nan_if_null")]
    pub y0_m: f64,
}

impl SectionFit {
    /// The fitted ellipse.
    pub fn ellipse(&self) -> Ellipse {
        Ellipse { x0_m: self.x0_m, y0_m: self.y0_m, a_m: self.a_m, b_m: self.b_m, phi_rad: self.phi_rad }
    }
}

/// A planned slice.
#[derive(Debug, Clone, Copy)]
struct Slice {
    block: usize,
    section: usize,
    chainage_m: f64,
    from_m: f64,
    to_m: f64,
}

/// Points near one slice, cached between iterations: f32 offsets from a
/// world reference point (2 um resolution over the band).
struct Band {
    reference: P3,
    offsets: Vec<[f32; 3]>,
}

fn plan_slices(length_m: f64, p: &ProfileParams) -> (usize, Vec<Slice>) {
    let l = p.block_length_m;
    let w = p.slice_width_m;
    let n_blocks = (((length_m - 0.05 * l) / l).ceil() as usize).max(1);
    let mut slices = Vec::new();
    for k in 0..n_blocks {
        if p.only_block.is_some_and(|b| b != k) {
            continue;
        }
        let start = k as f64 * l;
        let end = ((k + 1) as f64 * l).min(length_m.max(start + w));
        for j in 0..p.sections_per_block {
            let off = if p.sections_per_block == 1 {
                0.5 * l
            } else {
                j as f64 * 0.95 * l / (p.sections_per_block - 1) as f64
            };
            let c = start + off;
            if c > end {
                continue;
            }
            let (mut lo, mut hi) = (c - 0.5 * w, c + 0.5 * w);
            if lo < start {
                lo = start;
                hi = start + w;
            }
            if hi > end {
                hi = end;
                lo = end - w;
            }
            slices.push(Slice { block: k, section: j, chainage_m: c, from_m: lo, to_m: hi });
        }
    }
    (n_blocks, slices)
}

fn orient(dir: P3, like: P3) -> P3 {
    if dot(dir, like) < 0.0 {
        [-dir[0], -dir[1], -dir[2]]
    } else {
        dir
    }
}

/// East-positive (north if exactly north-south) orientation of a first axis.
fn east_positive(d: P3) -> P3 {
    if d[0] < -1e-12 || (d[0].abs() <= 1e-12 && d[1] < 0.0) {
        [-d[0], -d[1], -d[2]]
    } else {
        d
    }
}

/// Fit the profiles of a tunnel cloud (see the crate docs for the steps).
///
/// # Errors
/// Unreadable clouds, too few points, a slice that cannot be fitted (named
/// by block, section and chainage), bad parameters.
pub fn fit_profiles(
    src: &mut dyn PointSource,
    params: &ProfileParams,
    progress: &dyn Fn(Progress),
) -> Result<ProfileResult, ProfileError> {
    check_params(params)?;
    let t_start = Instant::now();
    let mut decode_s = 0.0;
    let mut fit_s = 0.0;

    // pass 1: deterministic subsample
    let hint = src.len_hint();
    let target = params.subsample_points.max(1000);
    let mut stride = hint.map_or(1, |n| (n as usize).div_ceil(target)).max(1);
    let mut sub: Vec<P3> = Vec::with_capacity(2 * target);
    let mut seen = 0u64;
    let t = Instant::now();
    src.pass(&mut |c| {
        for i in 0..c.len() {
            if (seen as usize).is_multiple_of(stride) {
                sub.push(c.point(i));
            }
            seen += 1;
        }
        if sub.len() > 2 * target {
            let mut k = 0;
            sub.retain(|_| {
                k += 1;
                k % 2 == 1
            });
            stride *= 2;
        }
        progress(Progress::Reading { pass: 1, points: seen, total: hint });
        Ok(())
    })?;
    decode_s += t.elapsed().as_secs_f64();
    if sub.len() < 10 {
        return Err(ProfileError::Axis { reason: format!("the cloud holds {seen} points; a tunnel needs thousands") });
    }

    // first axis
    let (origin, dir) = match params.axis {
        Some(h) => {
            let d = sub3(h.end, h.start);
            if tunnelrecon_geometry::v3::norm(d) < 1e-6 {
                return Err(ProfileError::Axis { reason: "[axis] start and end are the same point".into() });
            }
            (h.start, d)
        }
        None => first_axis(&sub)?,
    };
    let mut global = BlockFrame::new(origin, dir, 0.0).map_err(|e| ProfileError::Axis { reason: e.to_string() })?;
    let rmax = params.robust.max_semi_axis_m;
    let mut bands: Vec<Band> = Vec::new();
    let mut band_frame: Option<BlockFrame> = None;
    let mut block_frames: Vec<BlockFrame> = Vec::new();
    let mut fits: Vec<SectionFit> = Vec::new();
    let mut n_blocks = 0;
    let mut iterations = 0;
    let mut passes = 1;
    let mut length_m = 0.0;

    for iteration in 1..=params.max_axis_iterations {
        iterations = iteration;
        // chainage origin and length along the current axis
        let (cmin, cmax) = sub.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &p| {
            let c = global.chainage(p);
            (lo.min(c), hi.max(c))
        });
        if params.axis.is_none() {
            global = global.with_origin_at(cmin);
            global.chainage_at_origin_m = 0.0;
            length_m = cmax - cmin;
        } else {
            length_m = cmax;
        }
        if length_m < params.slice_width_m {
            return Err(ProfileError::Axis {
                reason: format!(
                    "the cloud extends {length_m:.3} m along the axis, less than one slice ({} m)",
                    params.slice_width_m
                ),
            });
        }
        let (nb, sl) = plan_slices(length_m, params);
        if let Some(b) = params.only_block {
            if b >= nb {
                return Err(ProfileError::Parameter {
                    name: "block",
                    value: b as f64,
                    expected: "a block the cloud covers (see the block count in profile.json)",
                });
            }
        }
        if nb != n_blocks {
            block_frames = (0..nb).map(|k| global.with_origin_at(k as f64 * params.block_length_m)).collect();
        }
        n_blocks = nb;
        let slices = sl;

        // (re)cut the bands when the axis moved more than the margin allows
        let need_pass = match &band_frame {
            None => true,
            Some(bf) => {
                axis_shift_m(bf, &global, rmax, length_m) > 0.5 * params.band_margin_m || bands.len() != slices.len()
            }
        };
        if need_pass {
            passes += 1;
            let t = Instant::now();
            bands = cut_bands(src, &global, &slices, params.band_margin_m, passes, hint, progress)?;
            decode_s += t.elapsed().as_secs_f64();
            band_frame = Some(global);
        }

        // fit every slice in its block's frame
        let t = Instant::now();
        let results: Vec<Result<SectionFit, ProfileError>> = slices
            .par_iter()
            .zip(bands.par_iter())
            .map(|(s, band)| fit_slice(s, band, &block_frames[s.block], params))
            .collect();
        fit_s += t.elapsed().as_secs_f64();
        // The first axis is a guess: a slice at a block end may then cut the
        // lining obliquely and see only part of it. The first round takes
        // the axis from the sections that fit; later rounds need them all.
        let first_error = results.iter().position(|r| r.is_err());
        if iteration > 1 || results.iter().filter(|r| r.is_ok()).count() < 2 {
            fits = results.into_iter().collect::<Result<Vec<_>, _>>()?;
        } else {
            fits = results.into_iter().filter_map(Result::ok).collect();
        }
        let partial = first_error.is_some();

        // new axes through the section centres
        let centres: Vec<P3> = fits.iter().map(|f| f.center_world).collect();
        let mut moved = 0.0f64;
        if centres.len() >= 2 && spread_along(&centres, global.axis) > 0.5 {
            let line = fit_line(&centres).map_err(|e| ProfileError::Axis { reason: e.to_string() })?;
            let d = orient(line.direction, global.axis);
            let new_origin = match params.axis {
                Some(h) => project_on_line(h.start, line.point, d),
                None => line.point,
            };
            let new_global =
                BlockFrame::new(new_origin, d, 0.0).map_err(|e| ProfileError::Axis { reason: e.to_string() })?;
            let new_global = if params.axis.is_some() { new_global } else { rebase(&new_global, &sub) };
            moved = moved.max(axis_shift_m(&global, &new_global, rmax, length_m));
            global = new_global;
        }
        for (k, bf) in block_frames.iter_mut().enumerate() {
            let own: Vec<P3> = fits.iter().filter(|f| f.block == k).map(|f| f.center_world).collect();
            let start_point = global.world_from_block([0.0, k as f64 * params.block_length_m, 0.0]);
            let (p0, d) = if own.len() >= 2 && spread_along(&own, global.axis) > 0.5 {
                let line = fit_line(&own).map_err(|e| ProfileError::Axis { reason: e.to_string() })?;
                let d = orient(line.direction, global.axis);
                (project_on_line(start_point, line.point, d), d)
            } else {
                (start_point, global.axis)
            };
            let nf = BlockFrame::new(p0, d, k as f64 * params.block_length_m)
                .map_err(|e| ProfileError::Axis { reason: e.to_string() })?;
            moved = moved.max(axis_shift_m(bf, &nf, rmax, params.block_length_m));
            *bf = nf;
        }
        tracing::info!(iteration, sections = fits.len(), axis_moved_mm = moved * 1e3, "profile: axis iteration");
        for f in &fits {
            tracing::debug!(
                block = f.block,
                section = f.section,
                chainage_m = f.chainage_m,
                a_m = f.a_m,
                b_m = f.b_m,
                rms_mm = f.rms_m * 1e3,
                inliers = f.n_inliers,
                points = f.n_points,
                "profile: section"
            );
        }
        progress(Progress::Fitted { iteration, axis_moved_m: moved });
        if moved < params.axis_tolerance_m && iteration >= 2 && !partial {
            break;
        }
        if iteration == params.max_axis_iterations && partial {
            // the last round must fit every section: one more try with the final axes
            return Err(ProfileError::Axis { reason: "sections still fail after the axis iterations".into() });
        }
    }
    let total_s = t_start.elapsed().as_secs_f64();
    Ok(summarize(
        fits,
        block_frames,
        global,
        n_blocks,
        length_m,
        params,
        seen,
        iterations,
        passes,
        decode_s,
        fit_s,
        total_s,
    ))
}

fn check_params(p: &ProfileParams) -> Result<(), ProfileError> {
    let bad = |name, value, expected| Err(ProfileError::Parameter { name, value, expected });
    if !(p.block_length_m > 0.0 && p.block_length_m.is_finite()) {
        return bad("block_length_m", p.block_length_m, "a positive length in metres");
    }
    if !(p.slice_width_m > 0.0 && p.slice_width_m < p.block_length_m) {
        return bad("slice_width_m", p.slice_width_m, "positive and shorter than the block");
    }
    if p.sections_per_block == 0 {
        return bad("sections_per_block", 0.0, "at least 1");
    }
    Ok(())
}

fn sub3(a: P3, b: P3) -> P3 {
    sub(a, b)
}

fn project_on_line(p: P3, point: P3, d: P3) -> P3 {
    let t = dot(sub(p, point), d);
    [point[0] + t * d[0], point[1] + t * d[1], point[2] + t * d[2]]
}

fn spread_along(points: &[P3], d: P3) -> f64 {
    let cs: Vec<f64> = points.iter().map(|p| dot(sub(*p, points[0]), d)).collect();
    cs.iter().cloned().fold(f64::NEG_INFINITY, f64::max) - cs.iter().cloned().fold(f64::INFINITY, f64::min)
}

/// Move a frame's origin to the lowest chainage of the subsample, chainage 0 there.
fn rebase(f: &BlockFrame, sub: &[P3]) -> BlockFrame {
    let cmin = sub.iter().map(|&p| f.chainage(p)).fold(f64::INFINITY, f64::min);
    let mut g = f.with_origin_at(cmin);
    g.chainage_at_origin_m = 0.0;
    g
}

/// Largest displacement between two frames' section coordinates of points
/// within `radius` of the axis over `length` (m).
fn axis_shift_m(a: &BlockFrame, b: &BlockFrame, radius: f64, length: f64) -> f64 {
    let mut worst = 0.0f64;
    for c in [0.0, length] {
        for (x, y) in [(0.0, 0.0), (radius, 0.0), (-radius, 0.0), (0.0, radius), (0.0, -radius)] {
            let w = a.world_from_block([x, a.chainage_at_origin_m + c, y]);
            let l = b.block_from_world(w);
            let back = a.block_from_world(w);
            worst = worst.max((l[0] - back[0]).abs()).max((l[2] - back[2]).abs()).max((l[1] - back[1]).abs());
        }
    }
    worst
}

/// The first axis guess: the principal direction of the cloud in 3D when
/// the cloud is clearly elongated (it then carries the slope), else the
/// principal horizontal direction.
fn first_axis(sub: &[P3]) -> Result<(P3, P3), ProfileError> {
    if let Ok(line) = fit_line(sub) {
        if line.eigenvalues[0] > 2.0 * line.eigenvalues[1] && line.direction[2].abs() < 0.5 {
            return Ok((line.point, east_positive(line.direction)));
        }
    }
    horizontal_principal(sub)
}

fn horizontal_principal(sub: &[P3]) -> Result<(P3, P3), ProfileError> {
    let o = sub[0];
    let n = sub.len() as f64;
    let (mut mx, mut my, mut mz) = (0.0, 0.0, 0.0);
    for p in sub {
        mx += p[0] - o[0];
        my += p[1] - o[1];
        mz += p[2] - o[2];
    }
    mx /= n;
    my /= n;
    mz /= n;
    let (mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0);
    for p in sub {
        let (dx, dy) = (p[0] - o[0] - mx, p[1] - o[1] - my);
        sxx += dx * dx;
        sxy += dx * dy;
        syy += dy * dy;
    }
    let ang = 0.5 * (2.0 * sxy).atan2(sxx - syy);
    let lmax = 0.5 * (sxx + syy) + (0.25 * (sxx - syy).powi(2) + sxy * sxy).sqrt();
    let lmin = sxx + syy - lmax;
    if !(lmax > 1.2 * lmin) {
        return Err(ProfileError::Axis {
            reason: "the cloud is not elongated horizontally (a block shorter than the tunnel is wide?); give [axis] start and end in survey.toml".into(),
        });
    }
    let d = east_positive([ang.cos(), ang.sin(), 0.0]);
    Ok(([o[0] + mx, o[1] + my, o[2] + mz], d))
}

fn cut_bands(
    src: &mut dyn PointSource,
    global: &BlockFrame,
    slices: &[Slice],
    margin: f64,
    pass: usize,
    total: Option<u64>,
    progress: &dyn Fn(Progress),
) -> Result<Vec<Band>, ProfileError> {
    let mut bands: Vec<Band> = slices
        .iter()
        .map(|s| Band {
            reference: global.world_from_block([0.0, 0.5 * (s.from_m + s.to_m), 0.0]),
            offsets: Vec::new(),
        })
        .collect();
    // slices are in chainage order; binary search by band start
    let lo: Vec<f64> = slices.iter().map(|s| s.from_m - margin).collect();
    let max_w = slices.iter().map(|s| s.to_m - s.from_m).fold(0.0, f64::max) + 2.0 * margin;
    let mut seen = 0u64;
    src.pass(&mut |c| {
        for i in 0..c.len() {
            let p = c.point(i);
            let ch = global.chainage(p);
            let first = lo.partition_point(|&l| l < ch - max_w);
            for (k, s) in slices.iter().enumerate().skip(first) {
                if s.from_m - margin > ch {
                    break;
                }
                if ch <= s.to_m + margin {
                    let r = bands[k].reference;
                    bands[k].offsets.push([(p[0] - r[0]) as f32, (p[1] - r[1]) as f32, (p[2] - r[2]) as f32]);
                }
            }
        }
        seen += c.len() as u64;
        progress(Progress::Reading { pass, points: seen, total });
        Ok(())
    })?;
    Ok(bands)
}

fn fit_slice(s: &Slice, band: &Band, frame: &BlockFrame, params: &ProfileParams) -> Result<SectionFit, ProfileError> {
    let r = band.reference;
    let mut xy: Vec<P2> = Vec::with_capacity(band.offsets.len() / 4);
    for o in &band.offsets {
        let w = [r[0] + o[0] as f64, r[1] + o[1] as f64, r[2] + o[2] as f64];
        let l = frame.block_from_world(w);
        if l[1] >= s.from_m && l[1] < s.to_m {
            xy.push([l[0], l[2]]);
        }
    }
    let min = params.robust.min_inliers.max(6);
    if xy.len() < min {
        return Err(ProfileError::EmptySlice {
            block: s.block,
            section: s.section,
            chainage_m: s.chainage_m,
            n_points: xy.len(),
            min,
        });
    }
    let fit = robust::fit(&xy, &params.robust).map_err(|source| match source {
        GeometryError::TooFewPoints { n, min } => {
            ProfileError::EmptySlice { block: s.block, section: s.section, chainage_m: s.chainage_m, n_points: n, min }
        }
        source => ProfileError::Fit {
            block: s.block,
            section: s.section,
            chainage_m: s.chainage_m,
            n_points: xy.len(),
            source,
        },
    })?;
    let e = fit.ellipse;
    let c_mid = 0.5 * (s.from_m + s.to_m);
    let stride = (xy.len() / params.plot_points.max(1)).max(1);
    let points = SectionPoints {
        xy: xy.iter().step_by(stride).copied().collect(),
        inlier: fit.inlier.iter().step_by(stride).copied().collect(),
        inlier_residuals_m: fit.residuals_m.iter().zip(&fit.inlier).filter(|(_, &k)| k).map(|(r, _)| *r).collect(),
    };
    Ok(SectionFit {
        block: s.block,
        section: s.section,
        chainage_m: s.chainage_m,
        slice_from_m: s.from_m,
        slice_to_m: s.to_m,
        a_m: e.a_m,
        b_m: e.b_m,
        phi_rad: e.phi_rad,
        x0_m: e.x0_m,
        y0_m: e.y0_m,
        rms_m: fit.rms_m,
        mse_m2: fit.mse_m2,
        radial_error_pct: fit.radial_error_pct,
        n_points: fit.n_points,
        n_inliers: fit.n_inliers,
        center_world: frame.world_from_block([e.x0_m, c_mid, e.y0_m]),
        std: SectionStd { x0_m: fit.std[0], y0_m: fit.std[1], a_m: fit.std[2], b_m: fit.std[3], phi_rad: fit.std[4] },
        scale_m: fit.scale_m,
        points,
    })
}
