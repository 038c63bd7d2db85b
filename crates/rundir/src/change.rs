//! OUT/change.json: two epochs compared (`tunnelrecon change`).

use crate::{schema_v1, SCHEMA_VERSION};
use serde::{Deserialize, Serialize};
use std::path::PathBuf;
use tunnelrecon_change::convergence::SectionChange;
use tunnelrecon_change::icp::Registration;
use tunnelrecon_change::regions::Region;
use tunnelrecon_geometry::serde_f64::nan_if_null;

/// OUT/change.json.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ChangeRecord {
    /// record layout version (1)
    #[serde(default = "schema_v1")]
    pub schema_version: u32,
    /// the tunnelrecon version that wrote the file
    pub tool_version: String,
    /// the reference epoch's run folder
    pub run_a: PathBuf,
    /// the compared epoch's run folder
    pub run_b: PathBuf,
    /// the profile model of both
    pub model: String,
    /// the registration of B to A (`p_A = rotation p_B + translation_m`)
    pub registration: Registration,
    /// the largest move of the registration on A's axis (the blocks' ends, m)
    #[serde(deserialize_with = "nan_if_null")]
    pub registration_move_m: f64,
    /// warnings about the registration (poor residual, unconstrained directions)
    /// and sections left out (no fit in an epoch: a gap in a cloud)
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub warnings: Vec<String>,
    /// per section of A: the convergence
    pub sections: Vec<SectionChangeRow>,
    /// per block and scale: the M3C2 change map and its significant regions
    pub blocks: Vec<BlockChange>,
}

/// One section's convergence.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct SectionChangeRow {
    /// block of A
    pub block: usize,
    /// section of A
    pub section: usize,
    /// chainage (m, A's)
    #[serde(deserialize_with = "nan_if_null")]
    pub chainage_m: f64,
    /// the change
    #[serde(flatten)]
    pub change: SectionChange,
}

/// One block's change map at one scale.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct BlockChange {
    /// block of A
    pub block: usize,
    /// the map's scale (`local`, `broad`)
    pub scale: String,
    /// the M3C2 core points with their distances (relative to the output folder)
    pub m3c2: String,
    /// the developed map (float32 mm, rows arc, columns chainage)
    pub map_tif: String,
    /// its colour preview (one pixel a cell, the arc upward; the colour bar
    /// at the right from +`png_scale_mm` at the top to -`png_scale_mm`)
    pub map_png: String,
    /// the colour bar's end (mm)
    #[serde(deserialize_with = "nan_if_null")]
    pub png_scale_mm: f64,
    /// chainage of the map's first column (m)
    #[serde(deserialize_with = "nan_if_null")]
    pub chainage0_m: f64,
    /// arc of the map's first row (m, A's block profile)
    #[serde(deserialize_with = "nan_if_null")]
    pub arc0_m: f64,
    /// cell size (m)
    #[serde(deserialize_with = "nan_if_null")]
    pub cell_m: f64,
    /// columns (chainage) and rows (arc)
    pub width: usize,
    /// see `width`
    pub height: usize,
    /// cells with a distance
    pub cells_with_data: usize,
    /// the lining's area with data (m^2)
    #[serde(deserialize_with = "nan_if_null")]
    pub area_with_data_m2: f64,
    /// median LoD95 (m)
    #[serde(deserialize_with = "nan_if_null")]
    pub median_lod95_m: f64,
    /// the significant-change regions
    pub regions: Vec<Region>,
}

impl ChangeRecord {
    /// A record of this version.
    pub fn new(
        run_a: PathBuf,
        run_b: PathBuf,
        model: String,
        registration: Registration,
        registration_move_m: f64,
        warnings: Vec<String>,
        sections: Vec<SectionChangeRow>,
        blocks: Vec<BlockChange>,
    ) -> Self {
        ChangeRecord {
            schema_version: SCHEMA_VERSION,
            tool_version: env!("CARGO_PKG_VERSION").to_string(),
            run_a,
            run_b,
            model,
            registration,
            registration_move_m,
            warnings,
            sections,
            blocks,
        }
    }
}
