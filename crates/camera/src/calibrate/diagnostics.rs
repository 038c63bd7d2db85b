//! Diagnostics of a calibration: the leave-one-out RMSE, the gap to the
//! paper's linear pixel-angle model, and the warnings a surveyor can act on.

use super::problem::Problem;
use super::{rms, AlongTrack, CalibrationParams, Target};
use crate::model::{pixel_on_profile, AngleModel, SensorPose};

/// RMSE (m) of each control predicted by the pose fitted without it; `None`
/// with three controls or diagnostics off.
pub(super) fn leave_one_out(prob: &Problem<'_>, pose: SensorPose, params: &CalibrationParams) -> Option<f64> {
    let (profile, cam, controls, n) = (prob.profile, &prob.cam, &prob.controls, prob.controls.len());
    (n > 3 && params.diagnostics).then(|| {
        let mut d = Vec::new();
        for skip in 0..n {
            let sub = Problem {
                profile,
                cam: *cam,
                controls: controls.iter().enumerate().filter(|(q, _)| *q != skip).map(|(_, t)| *t).collect(),
                evaluations: std::cell::Cell::new(0),
            };
            let p = sub.lm(pose);
            prob.evaluations.set(prob.evaluations.get() + sub.evaluations.get());
            if let Ok(h) = pixel_on_profile(controls[skip].section, cam, &p, controls[skip].pixel) {
                d.push((h[0] - controls[skip].target_in_sensor[0]).hypot(h[1] - controls[skip].target_in_sensor[1]));
            }
        }
        rms(&d).unwrap_or(f64::NAN)
    })
}

/// The largest distance (m) between the pinhole mapping and the paper's
/// linear model calibrated on the same controls (0 unless the camera is a
/// pinhole and diagnostics are on).
pub(super) fn linear_model_gap_m(prob: &Problem<'_>, pose: SensorPose, params: &CalibrationParams) -> f64 {
    let (profile, cam, controls) = (prob.profile, &prob.cam, &prob.controls);
    if matches!(cam.model, AngleModel::Pinhole) && params.diagnostics {
        let lin_cam = cam.linearized();
        let lp = Problem { profile, cam: lin_cam, controls: controls.clone(), evaluations: std::cell::Cell::new(0) };
        let lpose = lp.lm(pose);
        let mut gap = 0.0f64;
        for k in 0..=64 {
            let i = cam.pixels as f64 * k as f64 / 64.0;
            if let (Ok(a), Ok(b)) =
                (pixel_on_profile(profile, cam, &pose, i), pixel_on_profile(profile, &lin_cam, &lpose, i))
            {
                gap = gap.max((a[0] - b[0]).hypot(a[1] - b[1]));
            }
        }
        gap
    } else {
        0.0
    }
}

/// The warnings after the pose, in the order the result lists them.
pub(super) fn warn(
    prob: &Problem<'_>,
    targets: &[Target],
    params: &CalibrationParams,
    fit: (f64, SensorPose),
    at: &AlongTrack,
    linear_model_gap_m: f64,
    sd: [f64; 3],
    warnings: &mut Vec<String>,
) {
    let (cam, controls, n) = (&prob.cam, &prob.controls, prob.controls.len());
    let (rmse, pose) = fit;
    let k_spread = at.k_spread;
    if n == 3 {
        warnings.push(format!(
            "exactly determined: 3 control targets for 3 unknowns (x_s, y_s, theta); the fit along the profile is exact by construction, so the control RMSE ({:.1} mm, the targets' distance from the profile) says nothing about the mapping: read check_rmse_m, or add controls",
            rmse * 1e3
        ));
    }
    let px: Vec<f64> = controls.iter().map(|t| t.pixel).collect();
    let pspread = (px.iter().cloned().fold(f64::NEG_INFINITY, f64::max)
        - px.iter().cloned().fold(f64::INFINITY, f64::min))
        / cam.pixels as f64;
    if pspread < 0.3 {
        warnings.push(format!(
            "the control targets cover only {:.0} % of the view (pixels {:.0}-{:.0}): the pose is weakly determined and pixels away from them may be centimetres off (the paper's Cam_01 RW case); spread targets over the whole view",
            pspread * 100.0,
            px.iter().cloned().fold(f64::INFINITY, f64::min),
            px.iter().cloned().fold(f64::NEG_INFINITY, f64::max)
        ));
    }
    if params.lines > 0 && targets.len() >= 2 && k_spread < 0.05 * params.lines as f64 {
        warnings.push(format!(
            "the targets span only {:.0} of {} scan lines: the along-track step is taken from survey.toml ({} m)",
            k_spread, params.lines, params.line_step_m
        ));
    }
    if let Some(b) = params.bounds {
        let near = |v: f64, r: [f64; 2]| (v - r[0]).abs() < 0.01 || (v - r[1]).abs() < 0.01 || v < r[0] || v > r[1];
        if near(pose.x_s_m, b[0]) || near(pose.y_s_m, b[1]) {
            warnings.push(format!(
                "the solution ({:.3}, {:.3}) m is on or outside the configured bounds",
                pose.x_s_m, pose.y_s_m
            ));
        }
    }
    if linear_model_gap_m > 0.005 {
        warnings.push(format!("the paper's linear pixel-angle model, calibrated on the same targets, would place pixels up to {:.1} mm from the pinhole mapping", linear_model_gap_m * 1e3));
    }
    if sd[0].hypot(sd[1]) > 0.02 {
        warnings.push(format!("the sensor position is uncertain by {:.0} mm (1 sigma): the mapping can still be good (check targets), the pose itself is weakly determined", sd[0].hypot(sd[1]) * 1e3));
    }
}
