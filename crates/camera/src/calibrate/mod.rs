//! Sensor calibration from a few targets (the paper's section 2.2 and 4.2,
//! done exactly and in milliseconds).
//!
//! Unknowns: the sensor position `(x_s, y_s)` and optical-axis angle
//! `theta` in the section (relative to the block's representative ellipse
//! centre, as the paper's Table 2), and the along-track start `c0` (and the
//! step, when the targets spread far enough along the track).
//!
//! # Objective
//! The paper's fitness: the RMSE, over the control targets, of the distance
//! between each target's section position `(x_T, y_T)` and the point where
//! its pixel's ray meets the profile.
//!
//! # Algorithm
//! 1. **Global stage** that cannot miss the basin: every control triple
//!    (up to 20, widest first) is resected in closed form
//!    ([`crate::resection`]): with known intrinsics three rays fix the
//!    sensor with no search. When no resection reaches the noise level (a
//!    triple near the danger circle, a bad target), a deterministic grid of
//!    positions inside the profile (with the best axis angle for each in
//!    closed form) supplies more starts.
//! 2. **Levenberg-Marquardt** on the 2D residuals (hit point minus target),
//!    with the analytic Jacobian of the ray-profile hits.
//! 3. **Uncertainty**: the covariance of the least-squares estimate under the
//!    a-priori errors of the data, `(J^T J)^-1 J^T S J (J^T J)^-1` with `S`
//!    per target `s_T^2 I + s_px^2 g g^T` (target coordinates with `s_T`,
//!    the pixel pick with `s_px`, `g` the hit point's motion per pixel). It
//!    does not shrink to zero when three controls fit exactly, as a
//!    residual-based estimate would.
//! 4. Along track, `c(k) = c0 + step k` by least squares on the targets'
//!    chainages.
//!
//! The pose itself is weakly determined by targets on one wall seen from a
//! few metres (a shift of the sensor and a turn of its axis nearly cancel);
//! mapping accuracy — read it on check targets — is what matters.//!
//! # Files, one procedure each
//! - `problem`: residuals, the analytic Jacobian, the LM run.
//! - `global_start`: resection triples and the grid.
//! - `along_track`: `c0` and the step.
//! - `covariance`: the sandwich covariance.
//! - `diagnostics`: leave-one-out, the linear-model gap, warnings.

mod along_track;
mod covariance;
mod diagnostics;
mod global_start;
pub mod mount;
mod problem;

use crate::model::{pixel_on_profile, Intrinsics, SensorPose};
use crate::CameraError;
use along_track::{along_track, AlongTrack};
use covariance::pose_sd;
use diagnostics::{leave_one_out, linear_model_gap_m, warn};
use global_start::global_start;
use problem::{Control, Problem};
use serde::{Deserialize, Serialize};
use std::time::Instant;
use tunnelrecon_geometry::{Profile, P2};

/// Whether a target calibrates or checks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum TargetRole {
    /// used by the calibration
    Control,
    /// held out: its residual is the accuracy a user should read
    Check,
}

/// A target: its pixel in the image and its position in the block frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Target {
    /// id
    pub id: String,
    /// image row = sensor pixel `i` (fractional)
    pub pixel: f64,
    /// image column = scan line `k` (fractional)
    pub line: f64,
    /// the target in the sensor frame: section position relative to the
    /// representative profile's centre (m)
    pub target_in_sensor: P2,
    /// chainage (m)
    pub chainage_m: f64,
    /// role
    pub role: TargetRole,
}

/// Parameters of [`calibrate`].
#[derive(Debug, Clone)]
pub struct CalibrationParams {
    /// a-priori error of target coordinates, per axis (default 0.003 m)
    pub target_sigma_m: f64,
    /// a-priori pick error of target pixels (default 0.5 px)
    pub pick_sigma_px: f64,
    /// the sensor stays at least this far inside the lining (default 0.3 m)
    pub min_clearance_m: f64,
    /// optional box for the sensor: `[[x_min, x_max], [y_min, y_max]]` (m)
    pub bounds: Option<[[f64; 2]; 2]>,
    /// a target further than this from the profile is an error (default 0.15 m)
    pub max_target_offset_m: f64,
    /// a control residual above this after calibration is an error (default 0.05 m)
    pub max_residual_m: f64,
    /// grid of the global stage, per axis (default 24)
    pub grid: usize,
    /// scan lines of the image (for the along-track checks)
    pub lines: u32,
    /// along-track start value (survey.toml `chainage_start_m`)
    pub chainage_start_m: f64,
    /// along-track step value (survey.toml `line_step_m`)
    pub line_step_m: f64,
    /// estimate the step when the targets spread over at least this
    /// fraction of the lines (default 0.25; 2.0 never estimates)
    pub step_min_spread: f64,
    /// also compute the diagnostics: leave-one-out RMSE and the linear
    /// model's gap (default true)
    pub diagnostics: bool,
}

impl Default for CalibrationParams {
    fn default() -> Self {
        CalibrationParams {
            target_sigma_m: 0.003,
            pick_sigma_px: 0.5,
            min_clearance_m: 0.3,
            bounds: None,
            max_target_offset_m: 0.15,
            max_residual_m: 0.05,
            grid: 24,
            lines: 0,
            chainage_start_m: 0.0,
            line_step_m: 0.001,
            step_min_spread: 0.25,
            diagnostics: true,
        }
    }
}

/// One target's residual.
#[derive(Debug, Clone, Serialize)]
pub struct Residual {
    /// target id
    pub id: String,
    /// role
    pub role: TargetRole,
    /// distance between the target and its pixel's ray on the profile (m)
    pub residual_m: f64,
    /// along-track residual: target chainage minus c0 + step k (m)
    pub along_track_m: f64,
    /// where the ray meets the profile (section, m)
    pub hit: P2,
    /// the target's section position (m)
    pub target: P2,
}

/// Standard deviations of the calibrated parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PoseStd {
    /// of x_s (m)
    #[serde(deserialize_with = "tunnelrecon_geometry::serde_f64::nan_if_null")]
    pub x_s_m: f64,
    /// of y_s (m)
    #[serde(deserialize_with = "tunnelrecon_geometry::serde_f64::nan_if_null")]
    pub y_s_m: f64,
    /// of theta (deg)
    #[serde(deserialize_with = "tunnelrecon_geometry::serde_f64::nan_if_null")]
    pub theta_deg: f64,
    /// of c0 (m)
    #[serde(deserialize_with = "tunnelrecon_geometry::serde_f64::nan_if_null")]
    pub chainage_start_m: f64,
    /// of the step (m), 0 when not estimated
    #[serde(deserialize_with = "tunnelrecon_geometry::serde_f64::nan_if_null")]
    pub line_step_m: f64,
}

/// The calibration of one image.
#[derive(Debug, Clone, Serialize)]
pub struct CalibrationResult {
    /// the pose
    pub pose: SensorPose,
    /// the camera (as used)
    pub camera: Intrinsics,
    /// along-track start (m)
    pub chainage_start_m: f64,
    /// along-track step (m)
    pub line_step_m: f64,
    /// whether the step was estimated (else survey.toml's)
    pub step_estimated: bool,
    /// control RMSE: the paper's fitness (m)
    pub rmse_m: f64,
    /// check-target RMSE (m), if any
    pub check_rmse_m: Option<f64>,
    /// leave-one-out RMSE of the controls (m), with more controls than unknowns
    pub loo_rmse_m: Option<f64>,
    /// every target's residual
    pub residuals: Vec<Residual>,
    /// standard deviations
    pub std: PoseStd,
    /// warnings for the user
    pub warnings: Vec<String>,
    /// fitness evaluations
    pub evaluations: usize,
    /// wall time (ms)
    pub time_ms: f64,
    /// the largest distance on the lining between the pinhole mapping and
    /// the paper's linear model calibrated on the same controls (m)
    pub linear_model_gap_m: f64,
}

fn rms(v: &[f64]) -> Option<f64> {
    (!v.is_empty()).then(|| (v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64).sqrt())
}

/// Calibrate one image (see the module docs) on a lining of one profile.
///
/// # Errors
/// Fewer than three controls, a target too far from the profile, a
/// solution outside the profile, a control residual above the threshold.
pub fn calibrate(
    profile: &dyn Profile,
    cam: &Intrinsics,
    targets: &[Target],
    params: &CalibrationParams,
) -> Result<CalibrationResult, CameraError> {
    calibrate_on_sections(profile, &vec![profile; targets.len()], cam, targets, params)
}

/// Calibrate one image on a lining whose profile changes along the tunnel:
/// `sections[q]` is the profile in the section of `targets[q]` (the lining
/// at its chainage, sensor coordinates), `reference` the profile that must
/// hold the sensor (e.g. the one at the image's middle). With the same
/// profile everywhere this is [`calibrate`], bit for bit.
///
/// # Errors
/// As [`calibrate`]; and `sections` not one per target.
pub fn calibrate_on_sections(
    reference: &dyn Profile,
    sections: &[&dyn Profile],
    cam: &Intrinsics,
    targets: &[Target],
    params: &CalibrationParams,
) -> Result<CalibrationResult, CameraError> {
    let t0 = Instant::now();
    let profile = reference;
    if sections.len() != targets.len() {
        return Err(CameraError::SectionsMismatch { sections: sections.len(), targets: targets.len() });
    }
    let controls: Vec<Control<'_>> = targets
        .iter()
        .zip(sections)
        .filter(|(t, _)| t.role == TargetRole::Control)
        .map(|(target, section)| Control { target, section: *section })
        .collect();
    if controls.len() < 3 {
        return Err(CameraError::TooFewTargets {
            n: controls.len(),
            min: 3,
            unknowns: "sensor position and axis angle (x_s, y_s, theta)",
        });
    }
    for (t, section) in targets.iter().zip(sections) {
        let d = section.signed_distance_m(t.target_in_sensor).abs();
        if d > params.max_target_offset_m {
            return Err(CameraError::TargetOff {
                id: t.id.clone(),
                what: "its distance from the profile",
                distance_m: d,
                threshold_m: params.max_target_offset_m,
            });
        }
    }
    let prob = Problem { profile, cam: *cam, controls: controls.clone(), evaluations: std::cell::Cell::new(0) };
    let best = global_start(&prob, cam, params);
    let Some((rmse, pose)) = best else {
        return Err(CameraError::SensorOutside { x_m: f64::NAN, y_m: f64::NAN, hint: "no solution inside the profile: check pixel_direction, the targets' pixels and the image they belong to" });
    };
    if profile.signed_distance_m([pose.x_s_m, pose.y_s_m]) > -0.5 * params.min_clearance_m {
        return Err(CameraError::SensorOutside { x_m: pose.x_s_m, y_m: pose.y_s_m, hint: "the targets put it at the lining: check pixel_direction, the targets' pixels and the image they belong to" });
    }
    let mut warnings = Vec::new();

    let at = along_track(targets, params);
    let (c0, step) = (at.c0, at.step);

    // residuals of every target
    let mut residuals = Vec::new();
    for (t, section) in targets.iter().zip(sections) {
        let hit =
            pixel_on_profile(*section, cam, &pose, t.pixel).map_err(|_| CameraError::RayMisses { pixel: t.pixel })?;
        let r = (hit[0] - t.target_in_sensor[0]).hypot(hit[1] - t.target_in_sensor[1]);
        if t.role == TargetRole::Control && r > params.max_residual_m {
            return Err(CameraError::TargetOff {
                id: t.id.clone(),
                what: "its residual after calibration",
                distance_m: r,
                threshold_m: params.max_residual_m,
            });
        }
        residuals.push(Residual {
            id: t.id.clone(),
            role: t.role,
            residual_m: r,
            along_track_m: t.chainage_m - (c0 + step * t.line),
            hit,
            target: t.target_in_sensor,
        });
    }
    let checks: Vec<f64> = residuals.iter().filter(|r| r.role == TargetRole::Check).map(|r| r.residual_m).collect();

    let sd = pose_sd(&prob, pose, params).unwrap_or_else(|| {
        warnings.push("the target geometry does not determine the pose (singular normal equations); add targets spread over the view".into());
        [f64::NAN; 3]
    });
    let loo_rmse_m = leave_one_out(&prob, pose, params);
    let linear_model_gap_m = linear_model_gap_m(&prob, pose, params);
    warn(&prob, targets, params, (rmse, pose), &at, linear_model_gap_m, sd, &mut warnings);
    Ok(CalibrationResult {
        pose,
        camera: *cam,
        chainage_start_m: c0,
        line_step_m: step,
        step_estimated: at.estimated,
        rmse_m: rmse,
        check_rmse_m: rms(&checks),
        loo_rmse_m,
        residuals,
        std: PoseStd {
            x_s_m: sd[0],
            y_s_m: sd[1],
            theta_deg: sd[2].to_degrees(),
            chainage_start_m: at.c0_sd,
            line_step_m: at.step_sd,
        },
        warnings,
        evaluations: prob.evaluations.get(),
        time_ms: t0.elapsed().as_secs_f64() * 1e3,
        linear_model_gap_m,
    })
}
