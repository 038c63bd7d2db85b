//! DIR/trajectory-correction.json: the smooth correction of the body's
//! position the calibrate stage estimated from the ties
//! (`[calibration] trajectory_correction`, docs/ties.md, "A smooth
//! correction of the trajectory"): knots every `knot_s` from `t0_s`, the
//! correction linear in time between them and the end knots' beyond them;
//! the corrected body position is the trajectory's plus the correction.
//! A whole-run image's sensor file names it (`mount.trajectory_correction`)
//! when its mounting was calibrated on the corrected trajectory.

use crate::RunDirError;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The correction.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrajectoryCorrectionRecord {
    /// [`crate::SCHEMA_VERSION`]
    pub schema_version: u32,
    /// what the correction was estimated from and how (the prior)
    pub method: String,
    /// the trajectory it corrects, canonicalised
    pub trajectory_file: std::path::PathBuf,
    /// the images whose ties estimated it
    pub images: Vec<String>,
    /// the prior: the INS position's sd per axis (m) and its correlation time (s)
    pub prior_sigma_m: f64,
    /// (s)
    pub prior_tau_s: f64,
    /// the first knot's time (s)
    pub t0_s: f64,
    /// the knots' spacing (s)
    pub knot_s: f64,
    /// per knot: the correction (world x, y, z; m)
    pub knots_m: Vec<[f64; 3]>,
    /// per knot: its standard deviations (m; indicative)
    pub knots_sd_m: Vec<[f64; 3]>,
    /// Gauss-Newton iterations
    pub iterations: usize,
    /// the adjustment's wall time (ms; 0 in a record written before the key)
    #[serde(default)]
    pub adjustment_ms: f64,
}

impl TrajectoryCorrectionRecord {
    /// Checked after reading: knots present, a positive spacing, finite values.
    ///
    /// # Errors
    /// [`RunDirError::Inconsistent`] naming the key.
    pub fn validate(&self, path: &Path) -> Result<(), RunDirError> {
        let bad = |key: &str, problem: String| RunDirError::Inconsistent {
            path: path.to_path_buf(),
            key: key.into(),
            problem,
        };
        if self.knots_m.is_empty() {
            return Err(bad("knots_m", "no knots".into()));
        }
        if !(self.knot_s > 0.0 && self.knot_s.is_finite()) {
            return Err(bad("knot_s", format!("{} (a positive spacing in seconds)", self.knot_s)));
        }
        if !self.t0_s.is_finite() {
            return Err(bad("t0_s", "not finite".into()));
        }
        if let Some(k) = self.knots_m.iter().position(|v| v.iter().any(|x| !x.is_finite())) {
            return Err(bad(&format!("knots_m[{k}]"), "not finite".into()));
        }
        Ok(())
    }
}
