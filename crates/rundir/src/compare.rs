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
