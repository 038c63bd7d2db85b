//! One adjustment of an image's mounting (6 parameters) from its tie
//! points and its targets (where there are any), each weighted by its
//! a-priori error, the trajectory's error added correlated in time
//! (`camera::calibrate::mount::adjust_mount`, the sandwich covariance:
//! the ties and targets of one stretch share the trajectory's error and
//! are not counted as independent).
//!
//! # Rounds
//! The ties' error is not known a priori: each round adjusts, re-estimates
//! the ties' own sigma from their residuals (the robust spread, 1.4826 x
//! MAD, less the trajectory's share), and rejects the ties beyond 3 sigma
//! (status `outlier`), 3 rounds; a last adjustment with the final sigma
//! gives the mounting, its standard deviations and the residuals.
//!
//! # Correlated ties
//! Neighbouring ties share errors (the lining's shading, what only one of
//! the sensors sees): the standard deviations are inflated by
//! `sqrt((1 + rho) / (1 - rho))`, `rho` the lag-1 correlation of the tie
//! residuals along the run at each view position (the effective number of
//! observations of a first-order process); the trajectory's share is
//! inflated with it (conservative).
//!
//! # Verdict
//! The run is cut into `bin_m` stretches of chainage; stretches with fewer
//! than `min_per_bin` accepted ties are named in a warning (the image and
//! the chainage range). With fewer than `min_ties` accepted ties in all,
//! or stretches with enough of them on less than `min_cover` of the run,
//! the texture is too weak: the solution falls back to the
//! targets alone (`calibrate_mount`) when there are any, with the warning,
//! or is an error naming the image and its weak ranges.

use crate::matching::{Tie, TieStatus};
use tunnelrecon_camera::calibrate::mount::{
    adjust_mount, calibrate_mount, mount_residual, target_sigmas, MountAdjustment, MountObservation, MountParams,
    MountStd, MountTarget,
};
use tunnelrecon_camera::trajectory::{Mount, MountedPoses};
use tunnelrecon_camera::{Intrinsics, TargetRole};

/// Parameters of [`calibrate_with_ties`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TieCalibrationParams {
    /// the targets' and the trajectory's a-priori errors
    pub mount: MountParams,
    /// rejection beyond this many sigma (default 3)
    pub reject_sigmas: f64,
    /// adjustment rounds (default 3)
    pub rounds: usize,
    /// fewer accepted ties: too weak (default 30)
    pub min_ties: usize,
    /// stretches of the verdict (m, default 5)
    pub bin_m: f64,
    /// fewer accepted ties in a stretch: a weak stretch (default 2)
    pub min_per_bin: usize,
    /// the least fraction of the run's chainage in stretches with enough ties (default 0.5)
    pub min_cover: f64,
}

impl Default for TieCalibrationParams {
    fn default() -> Self {
        TieCalibrationParams {
            mount: MountParams::default(),
            reject_sigmas: 3.0,
            rounds: 3,
            min_ties: 30,
            bin_m: 5.0,
            min_per_bin: 2,
            min_cover: 0.5,
        }
    }
}

/// What the mounting came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Source {
    /// ties alone (no targets)
    Ties,
    /// ties and targets in one adjustment
    TargetsAndTies,
    /// the texture too weak: targets alone
    TargetsFallback,
}

/// The residuals of one observation type.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TypeResiduals {
    /// `"tie"`, `"target"` or `"check target"`
    pub kind: &'static str,
    /// observations
    pub n: usize,
    /// rms across and along (m)
    pub rms_m: [f64; 2],
}

/// The calibrated mounting of one image.
#[derive(Debug, Clone, PartialEq)]
pub struct TieCalibration {
    /// the image
    pub image: String,
    /// the mounting
    pub mount: Mount,
    /// its standard deviations
    pub std: MountStd,
    /// what it came from
    pub source: Source,
    /// ties accepted (used) and matched in all
    pub ties: (usize, usize),
    /// the ties' own error per axis, re-estimated (m)
    pub tie_sigma_m: f64,
    /// the lag-1 correlation of the tie residuals along the run (same view
    /// position, consecutive patches), and the factor the standard
    /// deviations were inflated by for it
    pub tie_correlation: (f64, f64),
    /// residuals per observation type
    pub residuals: Vec<TypeResiduals>,
    /// chainage ranges with too few ties (m)
    pub weak_ranges: Vec<(f64, f64)>,
    /// warnings for the user
    pub warnings: Vec<String>,
    /// Levenberg-Marquardt iterations of the last adjustment
    pub iterations: usize,
}

/// Why no mounting.
#[derive(Debug, Clone, PartialEq)]
pub enum TieError {
    /// too weak a texture and no targets to fall back on
    TooWeak {
        /// the image
        image: String,
        /// what was found
        message: String,
    },
    /// the targets' own calibration failed
    Targets(String),
}

impl std::fmt::Display for TieError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            TieError::TooWeak { image, message } => write!(f, "image {image}: {message}"),
            TieError::Targets(m) => write!(f, "{m}"),
        }
    }
}

impl std::error::Error for TieError {}

fn rms2(v: &[[f64; 2]]) -> [f64; 2] {
    let n = v.len().max(1) as f64;
    [0, 1].map(|q| (v.iter().map(|r| r[q] * r[q]).sum::<f64>() / n).sqrt())
}

fn ranges(ties: &[Tie], bin_m: f64, min_per_bin: usize) -> Vec<(f64, f64)> {
    let (lo, hi) =
        ties.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), t| (a.min(t.chainage_m), b.max(t.chainage_m)));
    if !lo.is_finite() {
        return Vec::new();
    }
    let bins = ((hi - lo) / bin_m).ceil().max(1.0) as usize;
    let mut count = vec![0usize; bins];
    for t in ties.iter().filter(|t| t.status == TieStatus::Accepted) {
        count[(((t.chainage_m - lo) / bin_m) as usize).min(bins - 1)] += 1;
    }
    let mut out: Vec<(f64, f64)> = Vec::new();
    for (b, n) in count.iter().enumerate() {
        if *n >= min_per_bin {
            continue;
        }
        let (a, z) = (lo + b as f64 * bin_m, (lo + (b + 1) as f64 * bin_m).min(hi));
        match out.last_mut() {
            Some(last) if (last.1 - a).abs() < 1e-9 => last.1 = z,
            _ => out.push((a, z)),
        }
    }
    out
}

/// The lag-1 correlation of the used ties' residuals, consecutive along
/// the run at each view position, both components pooled.
fn lag_one(ties: &[Tie]) -> f64 {
    let (mut num, mut den) = (0.0, 0.0);
    let positions = ties.iter().map(|t| t.position).max().map_or(0, |m| m + 1);
    for q in 0..positions {
        let mut v: Vec<(f64, [f64; 2])> =
            ties.iter().filter(|t| t.position == q).filter_map(|t| t.residual_m.map(|r| (t.chainage_m, r))).collect();
        v.sort_by(|a, b| a.0.total_cmp(&b.0));
        for w in v.windows(2) {
            num += w[0].1[0] * w[1].1[0] + w[0].1[1] * w[1].1[1];
        }
        den += v.iter().map(|(_, r)| r[0] * r[0] + r[1] * r[1]).sum::<f64>();
    }
    if den > 0.0 {
        num / den
    } else {
        0.0
    }
}

fn control(t: &Tie, id: String) -> MountTarget {
    MountTarget { id, pixel: t.pixel, line: t.line, world: t.world, role: TargetRole::Control }
}

/// The mounting of image `image` from its `ties` (their status and
/// residuals updated) and its `targets` (controls and checks), from the
/// a-priori mounting of `poses`.
///
/// # Errors
/// Too weak a texture without targets to fall back on (named image and
/// chainage ranges); the targets' own calibration failing in the fallback.
pub fn calibrate_with_ties(
    image: &str,
    cam: &Intrinsics,
    poses: &MountedPoses,
    ties: &mut [Tie],
    targets: &[MountTarget],
    p: &TieCalibrationParams,
) -> Result<TieCalibration, TieError> {
    let controls: Vec<&MountTarget> = targets.iter().filter(|t| t.role == TargetRole::Control).collect();
    let traj = p.mount.trajectory_sigma_m;
    let mut mount = poses.mount;
    let mut tie_sigma = ties.first().map_or(0.007, |t| t.sigma_obs_m);
    let mut adjusted = None;
    // the adjustment of the accepted ties (their sigma) and the controls, from `mount`
    let adjust = |ties: &[Tie], tie_sigma: f64, mount: Mount| {
        let at = poses.with_mount(mount);
        let used: Vec<usize> = (0..ties.len()).filter(|&j| ties[j].status == TieStatus::Accepted).collect();
        if used.len() < p.min_ties {
            return None;
        }
        let mut obs: Vec<MountObservation> = used
            .iter()
            .map(|&j| MountObservation { target: control(&ties[j], format!("tie{j}")), sigma_m: [tie_sigma; 2] })
            .collect();
        obs.extend(
            controls
                .iter()
                .map(|t| MountObservation { target: (*t).clone(), sigma_m: target_sigmas(cam, &at, t, &p.mount) }),
        );
        adjust_mount(cam, poses, &obs, mount, &p.mount).map(|a| (a, used))
    };
    for _ in 0..p.rounds.max(1) {
        let Some((adj, used)) = adjust(ties, tie_sigma, mount) else { break };
        mount = adj.mount;
        adjusted = Some(adj);
        let solved = poses.with_mount(mount);
        // the ties' own spread, robustly, less the trajectory's share
        let res: Vec<[f64; 2]> = used
            .iter()
            .map(|&j| {
                let (a, b) = mount_residual(cam, &solved, &control(&ties[j], String::new()));
                [a, b]
            })
            .collect();
        let mut abs: Vec<f64> = res.iter().flat_map(|r| [r[0].abs(), r[1].abs()]).collect();
        abs.sort_by(f64::total_cmp);
        let spread = 1.4826 * abs[abs.len() / 2];
        tie_sigma = (spread * spread - traj * traj).max(2.5e-7).sqrt();
        let limit = p.reject_sigmas * (tie_sigma * tie_sigma + traj * traj).sqrt();
        for (&j, r) in used.iter().zip(&res) {
            if r[0].abs().max(r[1].abs()) > limit {
                ties[j].status = TieStatus::Outlier;
            }
        }
    }
    // the last adjustment with the ties' re-estimated sigma, their residuals kept
    if adjusted.is_some() {
        adjusted = adjust(ties, tie_sigma, mount).map(|(adj, used)| {
            let solved = poses.with_mount(adj.mount);
            for j in used {
                let (a, b) = mount_residual(cam, &solved, &control(&ties[j], String::new()));
                ties[j].residual_m = Some([a, b]);
            }
            adj
        });
    }
    let accepted = ties.iter().filter(|t| t.status == TieStatus::Accepted).count();
    let weak_ranges = ranges(ties, p.bin_m, p.min_per_bin);
    let names = weak_ranges.iter().map(|(a, b)| format!("{a:.1}-{b:.1} m")).collect::<Vec<_>>().join(", ");
    let mut warnings = Vec::new();
    // too weak: too few ties, or ties on too little of the run
    let span =
        ties.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), t| (a.min(t.chainage_m), b.max(t.chainage_m)));
    let weak_m: f64 = weak_ranges.iter().map(|(a, b)| b - a).sum();
    let covered = span.1 > span.0 && weak_m <= (1.0 - p.min_cover) * (span.1 - span.0);
    let determined = adjusted.filter(|_| accepted >= p.min_ties && covered);
    let Some(adj) = determined else {
        let message = format!(
            "texture too weak to calibrate by ties: {accepted} of {} ties accepted (at least {} needed, over {:.0} % of the run); too few ties at chainages {}",
            ties.len(),
            p.min_ties,
            100.0 * p.min_cover,
            if names.is_empty() { "(none in range)".to_string() } else { names.clone() }
        );
        if controls.len() < 3 {
            return Err(TieError::TooWeak {
                image: image.to_string(),
                message: format!("{message}; no targets to fall back on"),
            });
        }
        warnings.push(format!("image {image}: {message}; the mounting is the targets' alone"));
        let cal = calibrate_mount(cam, poses, targets, Some(poses.mount), &p.mount)
            .map_err(|e| TieError::Targets(format!("image {image}: {e}")))?;
        warnings.extend(cal.warnings);
        for t in ties.iter_mut() {
            t.residual_m = None;
        }
        let of =
            |role| cal.residuals.iter().filter(|r| r.role == role).map(|r| [r.across_m, r.along_m]).collect::<Vec<_>>();
        let mut residuals = vec![TypeResiduals {
            kind: "target",
            n: of(TargetRole::Control).len(),
            rms_m: rms2(&of(TargetRole::Control)),
        }];
        let checks = of(TargetRole::Check);
        if !checks.is_empty() {
            residuals.push(TypeResiduals { kind: "check target", n: checks.len(), rms_m: rms2(&checks) });
        }
        return Ok(TieCalibration {
            image: image.to_string(),
            mount: cal.mount,
            std: cal.std,
            source: Source::TargetsFallback,
            ties: (0, ties.len()),
            tie_sigma_m: f64::NAN,
            tie_correlation: (f64::NAN, 1.0),
            residuals,
            weak_ranges,
            warnings,
            iterations: cal.iterations,
        });
    };
    // the ties' errors are not independent along the run (the lining's
    // shading, the laser's own features): the effective number of ties
    // n (1 - rho) / (1 + rho) of a first-order process, rho the residuals'
    // lag-1 correlation, inflates the standard deviations
    let rho = lag_one(ties);
    let inflate = if rho > 0.0 { ((1.0 + rho) / (1.0 - rho).max(1e-3)).sqrt() } else { 1.0 };
    let std = MountStd {
        lever_arm_m: adj.std.lever_arm_m.map(|v| v * inflate),
        boresight_deg: adj.std.boresight_deg.map(|v| v * inflate),
    };
    let adj = MountAdjustment { std, ..adj };
    let (wl, wb) = p.mount.weak_sd;
    if adj.std.lever_arm_m.iter().any(|s| *s > wl) || adj.std.boresight_deg.iter().any(|s| *s > wb) {
        warnings.push(format!(
            "image {image}: weak geometry: the mounting's standard deviations reach {:.1} mm and {:.3} deg (above {:.1} mm / {:.3} deg): the lever arm and the boresight trade off; the pixels' mapping is better determined than the mounting (read the tie residuals)",
            adj.std.lever_arm_m.iter().fold(0.0f64, |a, b| a.max(*b)) * 1e3,
            adj.std.boresight_deg.iter().fold(0.0f64, |a, b| a.max(*b)),
            wl * 1e3,
            wb
        ));
    }
    if !weak_ranges.is_empty() {
        warnings.push(format!("image {image}: too few ties at chainages {names} (weak texture there): the mounting rests on the rest of the run"));
    }
    let solved = poses.with_mount(adj.mount);
    let tie_res: Vec<[f64; 2]> = ties.iter().filter_map(|t| t.residual_m).collect();
    let mut residuals = vec![TypeResiduals { kind: "tie", n: tie_res.len(), rms_m: rms2(&tie_res) }];
    for (kind, role) in [("target", TargetRole::Control), ("check target", TargetRole::Check)] {
        let v: Vec<[f64; 2]> = targets
            .iter()
            .filter(|t| t.role == role)
            .map(|t| {
                let (a, b) = mount_residual(cam, &solved, t);
                [a, b]
            })
            .collect();
        if !v.is_empty() {
            residuals.push(TypeResiduals { kind, n: v.len(), rms_m: rms2(&v) });
        }
    }
    Ok(TieCalibration {
        image: image.to_string(),
        mount: adj.mount,
        std: adj.std,
        source: if controls.is_empty() { Source::Ties } else { Source::TargetsAndTies },
        ties: (accepted, ties.len()),
        tie_sigma_m: tie_sigma,
        tie_correlation: (rho, inflate),
        residuals,
        weak_ranges,
        warnings,
        iterations: adj.iterations,
    })
}
