//! The profile stage's driver: the axis/section iteration of the crate docs.

use crate::axis::{axis_shift_m, first_axis, orient, project_on_line, rebase, spread_along, sub3};
use crate::section::{fit_slice, FailedBlock, FailedSection, SectionFit};
use crate::slices::{band_margins, cut_bands, plan_slices, search_radius_m, Band, Slice};
use crate::summary::{summarize, CentreLine, ProfileResult, Timings};
use crate::{PointSource, ProfileError};
use rayon::prelude::*;
use serde::Serialize;
use std::time::Instant;
use tunnelrecon_geometry::line_fit::fit_line;
use tunnelrecon_geometry::robust::RobustParams;
use tunnelrecon_geometry::{BlockFrame, P3};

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
    /// the centre line: straight per block (the default), a fitted curve,
    /// or a given alignment (see [`AxisModel`]); left out of the settings'
    /// hash when straight, so that today's runs keep it
    #[serde(skip_serializing_if = "AxisModel::is_line")]
    pub axis_model: AxisModel,
}

/// `[axis] model` / `file` of survey.toml: what the sections are normal to.
#[derive(Debug, Clone, PartialEq, Default, Serialize)]
pub enum AxisModel {
    /// a straight axis per block through its section centres, one through
    /// all of them for the whole tunnel (the paper's; the default)
    #[default]
    Line,
    /// a smooth 3-D centre line through the section centres (see [`crate::curve`])
    Curve,
    /// a given design alignment: `(chainage_m, world point)` rows, chainage
    /// increasing (checked by [`tunnelrecon_geometry::curved::CurvedAlignment::new`])
    Alignment(Vec<(f64, P3)>),
}

impl AxisModel {
    /// Whether this is the straight model.
    pub fn is_line(&self) -> bool {
        *self == AxisModel::Line
    }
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
            axis_model: AxisModel::Line,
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
    let t = Instant::now();
    let Subsample { points: sub, seen, hint } = subsample(src, params, progress)?;
    decode_s += t.elapsed().as_secs_f64();
    if params.axis_model != AxisModel::Line {
        return crate::curve::fit_curved(src, params, sub, seen, hint, (t_start, decode_s), progress);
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
    let mut failed: Vec<FailedSection> = Vec::new();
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
        check_only_block(params, nb)?;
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
            let mut sub_chainages: Vec<f64> = sub.iter().map(|&p| global.chainage(p)).collect();
            sub_chainages.sort_by(f64::total_cmp);
            let margins = band_margins(&slices, &sub_chainages, params.band_margin_m, search_radius_m(params));
            bands = cut_bands(src, &global, &slices, &margins, passes, hint, progress)?;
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
        let (new_fits, new_failed, _) = collect_fits(&slices, results, &failed, n_blocks, params)?;
        let previous = std::mem::replace(&mut failed, new_failed);
        fits = new_fits;
        // a section whose centre is off the line through its block's other
        // centres is not the lining's (a portal's terrain, a structure): left
        // out, so that it turns no axis
        let off = off_axis_sections(&fits, n_blocks);
        if !off.is_empty() {
            let mut kept = Vec::with_capacity(fits.len());
            for (i, f) in fits.drain(..).enumerate() {
                match off.iter().find(|o| o.0 == i) {
                    Some((_, d)) => failed.push(FailedSection {
                        block: f.block,
                        section: f.section,
                        chainage_m: f.chainage_m,
                        reason: format!(
                            "block {}, section {} (chainage {:.3} m), {} points: its centre is {d:.2} m off the axis through the block's other sections (a = {:.2} m, b = {:.2} m, rms {:.0} mm): not the lining (a portal, terrain, a structure?)",
                            f.block,
                            f.section,
                            f.chainage_m,
                            f.n_points,
                            f.a_m,
                            f.b_m,
                            f.rms_m * 1e3
                        ),
                    }),
                    None => kept.push(f),
                }
            }
            fits = kept;
            failed.sort_by_key(|f| (f.block, f.section));
        }
        let key = |f: &FailedSection| (f.block, f.section);
        let stable = failed.is_empty() || failed.iter().map(key).eq(previous.iter().map(key));

        // new axes through the section centres
        let centres: Vec<P3> = fits.iter().map(|f| f.center_world).collect();
        let mut moved = 0.0f64;
        if centres.len() >= 2 && spread_along(&centres, global.axis) > 0.5 {
            let line = robust_centre_line(&centres).map_err(|e| ProfileError::Axis { reason: e.to_string() })?.0;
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
                let line = robust_centre_line(&own).map_err(|e| ProfileError::Axis { reason: e.to_string() })?.0;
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
        log_iteration(iteration, &fits, moved, progress);
        if moved < params.axis_tolerance_m && iteration >= 2 && stable {
            break;
        }
    }
    let total_s = t_start.elapsed().as_secs_f64();
    Ok(finish(
        src,
        params,
        Outcome {
            fits,
            failed,
            block_frames,
            global,
            n_blocks,
            length_m,
            chainage0_m: 0.0,
            centre_line: None,
            n_points: seen,
            iterations,
            passes,
            timings: Timings { decode_s, fit_s, total_s },
        },
    ))
}

/// Log an axis iteration's sections and report its progress.
pub(crate) fn log_iteration(iteration: usize, fits: &[SectionFit], moved: f64, progress: &dyn Fn(Progress)) {
    tracing::info!(iteration, sections = fits.len(), axis_moved_mm = moved * 1e3, "profile: axis iteration");
    for f in fits {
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
}

/// What the axis/section iteration ends with.
pub(crate) struct Outcome {
    pub fits: Vec<SectionFit>,
    pub failed: Vec<FailedSection>,
    pub block_frames: Vec<BlockFrame>,
    pub global: BlockFrame,
    pub n_blocks: usize,
    pub length_m: f64,
    /// chainage of block 0's start (0 but for a given alignment)
    pub chainage0_m: f64,
    pub centre_line: Option<CentreLine>,
    pub n_points: u64,
    pub iterations: usize,
    pub passes: usize,
    pub timings: Timings,
}

/// Warn of the failed sections and blocks, and summarise.
pub(crate) fn finish(src: &dyn PointSource, params: &ProfileParams, o: Outcome) -> ProfileResult {
    for f in &o.failed {
        tracing::warn!("profile: section left out: {}", f.reason);
    }
    let failed_blocks = failed_blocks(&o.failed, &o.fits, &o, params);
    for b in &failed_blocks {
        tracing::warn!("profile: block {} has no usable section", b.block);
    }
    summarize(failed_blocks, src.warnings().to_vec(), o, params)
}

/// The line through section centres, robust to centres that are not the
/// lining's: started from the least-median line through a pair of centres,
/// then least squares without the centres more than `max(0.25 m, 5 x
/// 1.4826 MAD)` off it, until the kept set no longer changes (at most 5
/// rounds; at least 2 centres kept). Returns the line and each centre's
/// distance to it. On centres that all lie near one line this is the
/// least-squares line through all of them (today's line, bit for bit).
pub(crate) fn robust_centre_line(
    centres: &[P3],
) -> Result<(tunnelrecon_geometry::line_fit::Line3, Vec<f64>), tunnelrecon_geometry::GeometryError> {
    let dist = |l: &tunnelrecon_geometry::line_fit::Line3, p: P3| {
        let v = sub3(p, l.point);
        let t = (0..3).map(|k| v[k] * l.direction[k]).sum::<f64>();
        (0..3).map(|k| (v[k] - t * l.direction[k]).powi(2)).sum::<f64>().sqrt()
    };
    // the start: the line through the pair of centres with the least median
    // distance of all centres (least median of squares; a pair at least
    // 0.5 m apart), the least-squares line when no pair is better than it
    let mut line = fit_line(centres)?;
    let median_of = |l: &tunnelrecon_geometry::line_fit::Line3| {
        let mut d: Vec<f64> = centres.iter().map(|&p| dist(l, p)).collect();
        d.sort_by(f64::total_cmp);
        d[d.len() / 2]
    };
    let mut best = median_of(&line);
    // pairs among at most 60 centres spread over the set
    let step = centres.len().div_ceil(60).max(1);
    for i in (0..centres.len()).step_by(step) {
        for j in (i + step..centres.len()).step_by(step) {
            let v = sub3(centres[j], centres[i]);
            let n = (0..3).map(|k| v[k] * v[k]).sum::<f64>().sqrt();
            if n < 0.5 {
                continue;
            }
            let cand = tunnelrecon_geometry::line_fit::Line3 {
                point: centres[i],
                direction: [v[0] / n, v[1] / n, v[2] / n],
                eigenvalues: [0.0; 3],
            };
            let m = median_of(&cand);
            if m < best {
                best = m;
                line = cand;
            }
        }
    }
    let mut keep = vec![true; centres.len()];
    for _ in 0..5 {
        let d: Vec<f64> = centres.iter().map(|&p| dist(&line, p)).collect();
        let mut sorted = d.clone();
        sorted.sort_by(f64::total_cmp);
        let med = sorted[sorted.len() / 2];
        let mut dev: Vec<f64> = d.iter().map(|x| (x - med).abs()).collect();
        dev.sort_by(f64::total_cmp);
        let limit = (5.0 * 1.4826 * dev[dev.len() / 2]).max(0.25f64);
        let next: Vec<bool> = d.iter().map(|&x| x <= limit).collect();
        if next == keep || next.iter().filter(|k| **k).count() < 2 {
            break;
        }
        keep = next;
        let kept: Vec<P3> = centres.iter().zip(&keep).filter(|(_, k)| **k).map(|(p, _)| *p).collect();
        line = fit_line(&kept)?;
    }
    if keep.iter().all(|k| *k) {
        // every centre near one line: the least-squares line through all
        line = fit_line(centres)?;
    }
    let d = centres.iter().map(|&p| dist(&line, p)).collect();
    Ok((line, d))
}

/// The fits (index, distance m) whose centre is off its block's robust
/// centre line (blocks of at least 4 fits).
fn off_axis_sections(fits: &[SectionFit], n_blocks: usize) -> Vec<(usize, f64)> {
    let mut out = Vec::new();
    for k in 0..n_blocks {
        let idx: Vec<usize> = (0..fits.len()).filter(|&i| fits[i].block == k).collect();
        if idx.len() < 4 {
            continue;
        }
        let centres: Vec<P3> = idx.iter().map(|&i| fits[i].center_world).collect();
        let Ok((line, d)) = robust_centre_line(&centres) else { continue };
        let kept: Vec<P3> = centres.iter().zip(&d).filter(|(_, x)| **x <= 0.25).map(|(p, _)| *p).collect();
        // only when the others hold a line (a block's centres spread along it)
        if kept.len() >= 3 && spread_along(&kept, line.direction) > 0.5 {
            out.extend(idx.iter().zip(&d).filter(|(_, x)| **x > 0.25).map(|(&i, &x)| (i, x)));
        }
    }
    out.sort_unstable_by_key(|o| o.0);
    out
}

/// Split the slices' results into the fits and the failed sections (see
/// [`fit_profiles`]); `stable` when the failed sections are those of
/// `previous` (or none).
///
/// # Errors
/// [`ProfileError::NoUsableSection`] when no slice could be fitted.
pub(crate) fn collect_fits(
    slices: &[Slice],
    results: Vec<Result<SectionFit, ProfileError>>,
    previous: &[FailedSection],
    n_blocks: usize,
    params: &ProfileParams,
) -> Result<(Vec<SectionFit>, Vec<FailedSection>, bool), ProfileError> {
    // A section that cannot be fitted is recorded and left out (the
    // first axis is a guess: a slice at a block end may then cut the
    // lining obliquely and fail in the first round only).
    let mut errors = Vec::new();
    let mut fits = Vec::with_capacity(results.len());
    for (s, r) in slices.iter().zip(results) {
        match r {
            Ok(f) => fits.push(f),
            Err(e) => errors.push((s, e)),
        }
    }
    if fits.is_empty() {
        let n_sections = errors.len();
        let blocks = match params.only_block {
            Some(b) => format!("block {b}"),
            None if n_blocks == 1 => "block 0".to_string(),
            None => format!("blocks 0..={}", n_blocks - 1),
        };
        let first = errors
            .into_iter()
            .next()
            .map(|(_, e)| Box::new(e))
            .ok_or_else(|| ProfileError::Axis { reason: "the cloud holds no section to fit".into() })?;
        return Err(ProfileError::NoUsableSection { blocks, n_sections, first });
    }
    let failed: Vec<FailedSection> = errors
        .iter()
        .map(|(s, e)| FailedSection {
            block: s.block,
            section: s.section,
            chainage_m: s.chainage_m,
            reason: e.to_string(),
        })
        .collect();
    let key = |f: &FailedSection| (f.block, f.section);
    let stable = failed.is_empty() || failed.iter().map(key).eq(previous.iter().map(key));
    Ok((fits, failed, stable))
}

/// The first pass's deterministic subsample (every k-th point, at most
/// about `2 * subsample_points`) and the point count.
pub(crate) struct Subsample {
    pub points: Vec<P3>,
    pub seen: u64,
    pub hint: Option<u64>,
}

pub(crate) fn subsample(
    src: &mut dyn PointSource,
    params: &ProfileParams,
    progress: &dyn Fn(Progress),
) -> Result<Subsample, ProfileError> {
    let hint = src.len_hint();
    let target = params.subsample_points.max(1000);
    let mut stride = hint.map_or(1, |n| (n as usize).div_ceil(target)).max(1);
    let mut sub: Vec<P3> = Vec::with_capacity(2 * target);
    let mut seen = 0u64;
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
    if sub.len() < 10 {
        return Err(ProfileError::Axis { reason: format!("the cloud holds {seen} points; a tunnel needs thousands") });
    }
    Ok(Subsample { points: sub, seen, hint })
}

/// `--block` names a block the cloud covers.
pub(crate) fn check_only_block(params: &ProfileParams, n_blocks: usize) -> Result<(), ProfileError> {
    match params.only_block {
        Some(b) if b >= n_blocks => Err(ProfileError::Parameter {
            name: "block",
            value: b as f64,
            expected: "a block the cloud covers (see the block count in profile.json)",
        }),
        _ => Ok(()),
    }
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

/// The blocks (of those fitted) without a usable section, with the first
/// failed section's message.
fn failed_blocks(
    failed: &[FailedSection],
    fits: &[SectionFit],
    o: &Outcome,
    params: &ProfileParams,
) -> Vec<FailedBlock> {
    (0..o.n_blocks)
        .filter(|k| params.only_block.is_none_or(|b| b == *k) && !fits.iter().any(|f| f.block == *k))
        .filter_map(|k| {
            let first = failed.iter().find(|f| f.block == k)?;
            Some(FailedBlock {
                block: k,
                chainage_start_m: o.chainage0_m + k as f64 * params.block_length_m,
                chainage_end_m: o.chainage0_m + ((k + 1) as f64 * params.block_length_m).min(o.length_m),
                reason: first.reason.clone(),
            })
        })
        .collect()
}
