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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::RunDir;

    /// The record round-trips through its file; a record without knots
    /// or with a spacing that is not positive is refused naming the key.
    #[test]
    fn the_correction_round_trips_and_a_bad_one_names_its_key() {
        let dir = std::env::temp_dir().join(format!("tr-rundir-correction-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap_or_default();
        let run = RunDir::new(&dir);
        let rec = TrajectoryCorrectionRecord {
            schema_version: crate::SCHEMA_VERSION,
            method: "test".into(),
            trajectory_file: "trajectory.csv".into(),
            images: vec!["a".into()],
            prior_sigma_m: 0.003,
            prior_tau_s: 1.0,
            t0_s: 10.0,
            knot_s: 0.5,
            knots_m: vec![[0.001, -0.002, 0.0], [0.0, 0.0, 0.003]],
            knots_sd_m: vec![[0.002; 3]; 2],
            iterations: 3,
            adjustment_ms: 1.5,
        };
        let path = run.save_trajectory_correction(&rec).unwrap_or_default();
        assert_eq!(RunDir::load_trajectory_correction(&path).ok(), Some(rec.clone()));
        for (bad, key) in [
            (TrajectoryCorrectionRecord { knots_m: Vec::new(), ..rec.clone() }, "knots_m"),
            (TrajectoryCorrectionRecord { knot_s: 0.0, ..rec.clone() }, "knot_s"),
        ] {
            run.save_trajectory_correction(&bad).unwrap_or_default();
            let e = RunDir::load_trajectory_correction(&path).err().map(|e| e.to_string()).unwrap_or_default();
            assert!(e.contains(&format!("`{key}`")) && e.contains("trajectory-correction.json"), "{e}");
        }
        let _ = std::fs::remove_dir_all(&dir);
    }
}
