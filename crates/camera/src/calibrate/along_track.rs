//! Along track: `c(k) = c0 + step k` by least squares on the targets'
//! chainages, the step estimated only when the targets spread far enough
//! along the image (else taken from survey.toml).

use super::{CalibrationParams, Target};

/// The along-track model and its standard deviations.
pub(super) struct AlongTrack {
    /// chainage of scan line 0 (m)
    pub(super) c0: f64,
    /// step per scan line (m)
    pub(super) step: f64,
    /// standard deviation of c0 (m)
    pub(super) c0_sd: f64,
    /// standard deviation of the step (m), 0 when not estimated
    pub(super) step_sd: f64,
    /// whether the step was estimated
    pub(super) estimated: bool,
    /// the targets' spread in scan lines
    pub(super) k_spread: f64,
}

/// Fit the along-track model to the targets.
pub(super) fn along_track(targets: &[Target], params: &CalibrationParams) -> AlongTrack {
    let ks: Vec<f64> = targets.iter().map(|t| t.line).collect();
    let k_spread =
        ks.iter().cloned().fold(f64::NEG_INFINITY, f64::max) - ks.iter().cloned().fold(f64::INFINITY, f64::min);
    let est_step = targets.len() >= 3 && params.lines > 0 && k_spread >= params.step_min_spread * params.lines as f64;
    let sc = params.target_sigma_m.hypot(params.pick_sigma_px * params.line_step_m);
    let (c0, step, c0_sd, step_sd) = if est_step {
        let m = targets.len() as f64;
        let km = ks.iter().sum::<f64>() / m;
        let cm = targets.iter().map(|t| t.chainage_m).sum::<f64>() / m;
        let sxx: f64 = ks.iter().map(|k| (k - km).powi(2)).sum();
        let sxy: f64 = targets.iter().map(|t| (t.line - km) * (t.chainage_m - cm)).sum();
        let step = sxy / sxx;
        (cm - step * km, step, sc * (1.0 / m + km * km / sxx).sqrt(), sc / sxx.sqrt())
    } else {
        let step = params.line_step_m;
        let m = targets.len() as f64;
        let c0 = targets.iter().map(|t| t.chainage_m - step * t.line).sum::<f64>() / m;
        (c0, step, sc / m.sqrt(), 0.0)
    };

    AlongTrack { c0, step, c0_sd, step_sd, estimated: est_step, k_spread }
}
