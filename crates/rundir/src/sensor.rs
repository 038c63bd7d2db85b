//! sensors/<image>.json: one calibrated line-scan image (the calibrate stage).

use crate::schema_v1;
use serde::{Deserialize, Serialize};
use std::path::PathBuf;
use tunnelrecon_camera::calibrate::PoseStd;
use tunnelrecon_camera::{Intrinsics, TargetRole};
use tunnelrecon_geometry::serde_f64::nan_if_null;
use tunnelrecon_geometry::{BlockFrame, ProfileModel};

/// DIR/sensors/<image>.json: the calibrated pose and camera of one image,
/// with the block profile and frame it was calibrated against, so that the
/// file alone maps pixels to world points.
///
/// Sensor coordinates are the block frame's section coordinates relative to
/// the representative profile's centre (for the ellipse `profile.x0_m`,
/// `profile.y0_m`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SensorRecord {
    /// record layout version (1; absent in files before it was written = 1)
    #[serde(default = "schema_v1")]
    pub schema_version: u32,
    /// image id (survey.toml `images.id`)
    pub image: String,
    /// camera name (survey.toml `[cameras.NAME]`)
    pub camera: String,
    /// block index
    pub block: usize,
    /// the image file, canonicalised when the calibration ran
    pub image_file: PathBuf,
    /// sensor x in sensor coordinates (m)
    pub x_s_m: f64,
    /// sensor y in sensor coordinates (m)
    pub y_s_m: f64,
    /// optical-axis angle, counter-clockwise from +x (deg)
    pub theta_deg: f64,
    /// ray angle of pixel 0, counter-clockwise from +x (deg; the paper's beta0)
    pub beta0_deg: f64,
    /// ray angle of pixel `pixels` (deg)
    pub beta1_deg: f64,
    /// chainage of scan line 0 (m)
    pub chainage_start_m: f64,
    /// chainage step per scan line (m)
    pub line_step_m: f64,
    /// whether the step was estimated (else survey.toml's)
    pub step_estimated: bool,
    /// control-target RMSE, the paper's fitness (m)
    pub rmse_m: f64,
    /// check-target RMSE (m), when there are check targets
    pub check_rmse_m: Option<f64>,
    /// leave-one-out RMSE of the controls (m), with more controls than unknowns
    pub loo_rmse_m: Option<f64>,
    /// every target's residual
    pub residuals: Vec<SensorResidual>,
    /// standard deviations of the calibrated parameters
    pub std: PoseStd,
    /// warnings for the user
    pub warnings: Vec<String>,
    /// the sensor's world position at scan line 0
    pub sensor_world_first_line: [f64; 3],
    /// largest distance on the lining between the pinhole mapping and the
    /// paper's linear model calibrated on the same controls (m)
    #[serde(deserialize_with = "nan_if_null")]
    pub linear_model_gap_m: f64,
    /// fitness evaluations
    pub evaluations: usize,
    /// calibration wall time (ms)
    pub time_ms: f64,
    /// the camera as calibrated
    pub intrinsics: Intrinsics,
    /// the block's representative profile (block-frame section coordinates;
    /// files without its `model` key hold the ellipse)
    pub profile: ProfileModel,
    /// the block frame
    pub frame: BlockFrame,
    /// the paper's genetic algorithm on the same targets (`calibrate --compare-ga`), else null
    pub ga: Option<GaRecord>,
    /// a whole-run image's mounting on the vehicle (schema_version 2): its
    /// pixels map through the trajectory and this mounting, and the
    /// block-frame pose above is only its pose at scan line 0 in the block
    /// it starts in; absent for an image of one block
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mount: Option<MountRecord>,
    /// a whole-run image calibrated by tie points (`[calibration] mode`
    /// `"ties"` or `"targets+ties"`, docs/ties.md): what the mounting came
    /// from, the ties' counts and residuals; additive (schema_version stays
    /// 2: the mounting maps the pixels as without it); absent otherwise
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ties: Option<TieRecord>,
}

/// A whole-run image's calibration by ties (docs/ties.md): the mounting
/// and its standard deviations are `mount`'s.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TieRecord {
    /// `[calibration] mode` of the image: `"ties"` or `"targets+ties"`
    pub mode: String,
    /// what the mounting came from: `"ties"`, `"targets and ties"`, or
    /// `"targets (the texture too weak for ties)"`
    pub source: String,
    /// the a-priori mounting the matching started from (survey.toml's `mount_*`)
    pub a_priori_lever_arm_m: [f64; 3],
    /// its boresight `[theta, phi, omega]` (deg)
    pub a_priori_boresight_deg: [f64; 3],
    /// ties accepted (used by the adjustment)
    pub accepted: usize,
    /// patches matched in all (every row of ties.csv for the image)
    pub matched: usize,
    /// the ties' own error per axis, re-estimated from their residuals (m; null in the fallback)
    #[serde(deserialize_with = "nan_if_null")]
    pub tie_sigma_m: f64,
    /// lag-1 correlation of the tie residuals along the run (null in the fallback)
    #[serde(deserialize_with = "nan_if_null")]
    pub tie_correlation: f64,
    /// the factor the standard deviations were inflated by for that correlation
    pub sd_inflation: f64,
    /// residuals per observation type (`tie`, `target`, `check target`)
    pub residuals: Vec<TieResidualRecord>,
    /// chainage ranges with too few ties (m)
    pub weak_ranges_m: Vec<[f64; 2]>,
    /// the MLS points on the lining that the intensity rasters hold, and the points left out
    pub cloud_points: [u64; 2],
    /// the matching's wall time (ms)
    pub matching_ms: f64,
    /// the adjustment's wall time (ms)
    pub adjustment_ms: f64,
    /// the joint adjustment with the images whose linings overlap this
    /// image's (image-to-image ties, DIR/ties-pairs.csv); the mounting,
    /// its standard deviations and `residuals` are then the joint
    /// solution's; absent when the image was calibrated on its own
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub joint: Option<JointTieRecord>,
}

/// The joint adjustment of the overlapping images an image was calibrated
/// with (docs/ties.md, "Part 2").
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct JointTieRecord {
    /// the images adjusted together (survey.toml's order)
    pub images: Vec<String>,
    /// this image's own mounting by its image-to-cloud ties (the joint
    /// adjustment's start), lever arm (m)
    pub own_lever_arm_m: [f64; 3],
    /// its boresight `[theta, phi, omega]` (deg)
    pub own_boresight_deg: [f64; 3],
    /// the pairs of the group: their ties and whether they were used
    pub pairs: Vec<PairTieRecord>,
    /// Levenberg-Marquardt iterations of the last joint adjustment
    pub iterations: usize,
    /// the image-to-image matching's wall time of the whole group (ms)
    pub matching_ms: f64,
    /// the joint adjustment's wall time (ms)
    pub adjustment_ms: f64,
}

/// One pair of overlapping images of a joint adjustment.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PairTieRecord {
    /// image A (its patches matched in B)
    pub image_a: String,
    /// image B
    pub image_b: String,
    /// image-to-image ties accepted (used when `used`)
    pub accepted: usize,
    /// patches matched in all (rows of ties-pairs.csv for the pair)
    pub matched: usize,
    /// their own error per axis, re-estimated from their residuals (m)
    pub sigma_m: f64,
    /// whether the pair entered the adjustment (enough accepted ties)
    pub used: bool,
}

/// The residuals of one observation type of a tie calibration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TieResidualRecord {
    /// `"tie"`, `"target"`, `"check target"` or `"image-image"`
    pub kind: String,
    /// `image-image`: the other image of the pair; absent otherwise
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub with: Option<String>,
    /// observations
    pub n: usize,
    /// rms across the scan line (m)
    pub rms_across_m: f64,
    /// rms along the run (out of the scan plane, m)
    pub rms_along_m: f64,
}

/// A whole-run image's calibrated mounting (docs/trajectory.md):
/// `body <- camera = (lever_arm_m, C0 Rz(theta) Ry(phi) Rx(omega))`,
/// `boresight_deg = [theta, phi, omega]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MountRecord {
    /// the projection centre in the body frame (m; x forward, y left, z up)
    pub lever_arm_m: [f64; 3],
    /// `[theta, phi, omega]` (deg)
    pub boresight_deg: [f64; 3],
    /// standard deviations of the lever arm (m; null when the targets do not determine it)
    #[serde(deserialize_with = "tunnelrecon_geometry::serde_f64::nan_if_null_vec")]
    pub lever_arm_sd_m: Vec<f64>,
    /// standard deviations of the boresight angles (deg; null as above)
    #[serde(deserialize_with = "tunnelrecon_geometry::serde_f64::nan_if_null_vec")]
    pub boresight_sd_deg: Vec<f64>,
    /// the image's lines table (`line,time_s`), canonicalised
    pub lines_file: PathBuf,
    /// the trajectory, canonicalised
    pub trajectory_file: PathBuf,
    /// the trajectory's correction the mounting was calibrated on
    /// (DIR/trajectory-correction.json, canonicalised): the poses are the
    /// trajectory plus it; absent without `[calibration]
    /// trajectory_correction`
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub trajectory_correction: Option<PathBuf>,
    /// scan lines of the image
    pub lines: u32,
    /// Levenberg-Marquardt iterations
    pub iterations: usize,
    /// the starting mounting: survey.toml's `mount_*`, else the calibration's own
    pub start: String,
}

impl MountRecord {
    /// The mounting.
    pub fn mount(&self) -> tunnelrecon_camera::trajectory::Mount {
        tunnelrecon_camera::trajectory::Mount { lever_arm_m: self.lever_arm_m, boresight_deg: self.boresight_deg }
    }
}

/// One target's residual after the calibration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SensorResidual {
    /// target id
    pub id: String,
    /// control (used by the fit) or check (held out)
    pub role: TargetRole,
    /// distance between the target and its pixel's ray on the profile (m)
    #[serde(deserialize_with = "nan_if_null")]
    pub residual_m: f64,
    /// along-track residual: target chainage minus c0 + step k (m)
    #[serde(deserialize_with = "nan_if_null")]
    pub along_track_m: f64,
}

/// The baseline: the paper's genetic algorithm on the same model and fitness.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GaRecord {
    /// what ran (population and generations)
    pub method: String,
    /// sensor x (m)
    pub x_s_m: f64,
    /// sensor y (m)
    pub y_s_m: f64,
    /// optical-axis angle (deg)
    pub theta_deg: f64,
    /// control RMSE, the fitness (m)
    pub rmse_m: f64,
    /// fitness evaluations
    pub evaluations: usize,
    /// wall time (ms)
    pub time_ms: f64,
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A tie record written before image-to-image ties (no `joint`, no
    /// `with`) still loads, and one without them writes neither key.
    #[test]
    fn a_tie_record_without_the_joint_adjustment_loads_and_keeps_its_keys() {
        let old = r#"{"mode":"ties","source":"ties","a_priori_lever_arm_m":[0.8,1.5,2.0],"a_priori_boresight_deg":[159.0,0.0,0.0],"accepted":656,"matched":936,"tie_sigma_m":0.0099,"tie_correlation":0.3,"sd_inflation":1.36,"residuals":[{"kind":"tie","n":656,"rms_across_m":0.01,"rms_along_m":0.01}],"weak_ranges_m":[],"cloud_points":[10,2],"matching_ms":3.0,"adjustment_ms":0.3}"#;
        let r: TieRecord = serde_json::from_str(old).unwrap_or_else(|e| panic!("{e}"));
        assert!(r.joint.is_none() && r.residuals[0].with.is_none());
        let back = serde_json::to_string(&r).unwrap_or_default();
        assert!(!back.contains("joint") && !back.contains("with"), "{back}");
    }
}
