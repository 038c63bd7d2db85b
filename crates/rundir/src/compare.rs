//! compare/block-KK.json: a block's reconstruction against the MLS cloud.

use crate::schema_v1;
use serde::{Deserialize, Serialize};
use tunnelrecon_compare::summary::Summary;

/// DIR/compare/block-KK.json: C2C (the paper's Fig. 11) and M3C2 (Fig. 12)
/// distances of a block's stitched reconstruction from the MLS cloud cropped
/// to the reconstruction's chainage range.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct CompareRecord {
    /// record layout version (1; absent in files before it was written = 1)
    #[serde(default = "schema_v1")]
    pub schema_version: u32,
    /// block index
    pub block: usize,
    /// MLS points in the reconstruction's chainage range
    pub reference_points: usize,
    /// reconstructed points compared
    pub compared_points: usize,
    /// how the reconstruction was sampled, in words
    pub compared_sampling: String,
    /// the reconstruction's first chainage (m)
    pub chainage_from_m: f64,
    /// its last chainage (m)
    pub chainage_to_m: f64,
    /// cloud-to-cloud distances
    pub c2c: C2cRecord,
    /// M3C2 distances
    pub m3c2: M3c2Record,
}

/// The C2C part of a [`CompareRecord`].
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct C2cRecord {
    /// its parameters
    pub params: C2cSettings,
    /// statistics of the distances (m)
    pub summary: Summary,
}

/// C2C parameters as recorded.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct C2cSettings {
    /// the local model of the reference (`"nearest point"`)
    pub local_model: String,
    /// spacing of the compared sample (m)
    pub compared_subsample_m: f64,
}

/// The M3C2 part of a [`CompareRecord`].
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct M3c2Record {
    /// its parameters
    pub params: M3c2Settings,
    /// core points whose distance exceeds its level of detection (95 %)
    pub significant: usize,
    /// statistics of the distances (m)
    pub summary: Summary,
}

/// M3C2 parameters as recorded (radii, not CloudCompare's diameters).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct M3c2Settings {
    /// normal radius (m)
    pub normal_radius_m: f64,
    /// projection cylinder radius (m)
    pub cylinder_radius_m: f64,
    /// cylinder half-length (m)
    pub max_depth_m: f64,
    /// what the core points are, in words
    pub core_points: String,
    /// spacing of the core points (m)
    pub core_spacing_m: f64,
    /// normal orientation, in words
    pub orientation: String,
}

/// `compare --report FILE`: the statistics of a comparison of two cloud
/// files (the `compare` command, not a run stage).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct CompareReportRecord {
    /// record layout version (1; absent in files before it was written = 1)
    #[serde(default = "schema_v1")]
    pub schema_version: u32,
    /// the reference cloud file
    pub reference: std::path::PathBuf,
    /// the compared cloud file
    pub compared: std::path::PathBuf,
    /// the method and its parameters
    pub params: CompareReportParams,
    /// statistics of the distances (m)
    pub summary: Summary,
    /// wall times (s)
    pub timing_s: CompareReportTiming,
    /// reference points read
    pub n_reference: usize,
    /// compared points read
    pub n_compared: usize,
}

/// The method of a [`CompareReportRecord`], with its parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "method", rename_all = "lowercase")]
#[non_exhaustive]
pub enum CompareReportParams {
    /// cloud-to-cloud distances
    C2c {
        /// the local model, in words
        local_model: String,
        /// distances above this were reported as this (m)
        max_distance_m: Option<f64>,
    },
    /// M3C2 distances at core points
    M3c2 {
        /// core points
        core_points: usize,
        /// normal radii (m; one per scale)
        normal_radii_m: Vec<f64>,
        /// cylinder radius (m)
        cylinder_radius_m: f64,
        /// cylinder half-length (m)
        max_depth_m: f64,
        /// registration error added to the LoD95 (m)
        registration_error_m: f64,
        /// `mean/std` or `median/iqr`
        aggregate: String,
        /// core points whose change is significant
        significant: usize,
        /// radii, not CloudCompare's diameters
        radii_note: String,
    },
}

impl CompareReportParams {
    /// The method's name as the file writes it (`c2c`, `m3c2`).
    pub fn method(&self) -> &'static str {
        match self {
            CompareReportParams::C2c { .. } => "c2c",
            CompareReportParams::M3c2 { .. } => "m3c2",
        }
    }
}

/// Wall times of a comparison of two cloud files (s).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CompareReportTiming {
    /// reading both clouds
    pub read: f64,
    /// the distances
    pub compute: f64,
    /// writing the output cloud, and choosing the core points
    pub write_and_core_points: f64,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn compare_report_params_carry_their_method_as_the_file_always_did() {
        let c2c = CompareReportParams::C2c { local_model: "nearest point".into(), max_distance_m: None };
        let j = serde_json::to_value(&c2c).unwrap();
        assert_eq!(j, serde_json::json!({"method": "c2c", "local_model": "nearest point", "max_distance_m": null}));
        assert_eq!(c2c.method(), "c2c");
        let m3c2 = CompareReportParams::M3c2 {
            core_points: 12,
            normal_radii_m: vec![0.1, 0.2],
            cylinder_radius_m: 0.05,
            max_depth_m: 0.3,
            registration_error_m: 0.0,
            aggregate: "mean/std".into(),
            significant: 3,
            radii_note: "radii".into(),
        };
        let text = serde_json::to_string(&m3c2).unwrap();
        assert!(text.starts_with(r#"{"method":"m3c2","core_points":12,"#), "{text}");
        assert_eq!(serde_json::from_str::<CompareReportParams>(&text).unwrap(), m3c2);
        assert!(serde_json::from_str::<CompareReportParams>(r#"{"method":"icp"}"#).is_err());
    }
}
