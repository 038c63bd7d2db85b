//! OUT/change.json: two epochs compared (`tunnelrecon change`).

use crate::{schema_v1, SCHEMA_VERSION};
use serde::{Deserialize, Serialize};
use std::path::PathBuf;
use tunnelrecon_change::convergence::SectionChange;
use tunnelrecon_change::cracks::CrackChange;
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
    /// per block both epochs have an orthophoto of: B's registered to A's
    /// and their difference (absent in files before it was written)
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub orthos: Vec<OrthoChange>,
    /// the cracks of both epochs matched on A's orthophotos (absent where
    /// no block has an orthophoto in both, and in files before it was written)
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cracks: Option<CracksChange>,
}

/// The cracks of the two epochs matched (`DIR/cracks-change.csv`).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct CracksChange {
    /// the table (relative to the output folder)
    pub csv: String,
    /// where A's cracks come from: its cracks stage's cracks.geojson, or
    /// found by `change` with the cracks stage's detector
    pub source_a: String,
    /// the same for B
    pub source_b: String,
    /// A's cracks on the blocks compared
    pub cracks_a: usize,
    /// B's cracks on the blocks compared
    pub cracks_b: usize,
    /// a vertex within this of the other epoch's centreline is on it (A's ortho px)
    #[serde(deserialize_with = "nan_if_null")]
    pub tolerance_px: f64,
    /// a crack on none of the other epoch's is new or gone from this length (m)
    #[serde(deserialize_with = "nan_if_null")]
    pub min_length_m: f64,
    /// the changes, blocks in order, then by chainage (`change` numbers them)
    pub changes: Vec<CrackChange>,
    /// each change's close-up, A's ortho at the left, B's at the right
    /// (`crack-change-NNN.png`, by `change`; absent beyond the first few)
    pub close_ups: Vec<Option<String>>,
    /// cracks on none of the other epoch's, shorter than `min_length_m` (fragments)
    pub short_unmatched: usize,
    /// cracks on none of the other epoch's, mostly outside its orthophoto
    pub not_covered: usize,
    /// the time of finding (where `change` did) and matching the cracks (s)
    #[serde(deserialize_with = "nan_if_null")]
    pub time_s: f64,
}

/// One block's orthophotos registered to each other and differenced.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct OrthoChange {
    /// block of A
    pub block: usize,
    /// the difference: int16, 1e-4 of A's local mean brightness, A's ortho's
    /// size, -32768 no data (relative to the output folder)
    pub diff_tif: String,
    /// its preview: `png_factor` x `png_factor` means, 128 no change, +-0.5 to
    /// 1 and 255, 0 no data
    pub diff_png: String,
    /// the preview's reduction
    pub png_factor: usize,
    /// the matched tiles (`row_px,col_px,prior_row_px,prior_col_px,shift_row_px,shift_col_px,ncc,gain,mean_a,used,outlier`)
    pub tiles_csv: String,
    /// A's ortho's columns (chainage)
    pub width_px: usize,
    /// A's ortho's rows (arc)
    pub height_px: usize,
    /// A's ortho's pixel (m)
    #[serde(deserialize_with = "nan_if_null")]
    pub resolution_m: f64,
    /// tiles of the grid
    pub tiles: usize,
    /// tiles matched and kept
    pub tiles_used: usize,
    /// tiles matched, off their neighbours, replaced by their median
    pub tiles_outliers: usize,
    /// the used tiles' median shift (px, row then column; B = A + shift)
    pub median_shift_px: [f64; 2],
    /// their median shift from the geometric registration's prior (px)
    pub median_from_prior_px: [f64; 2],
    /// the same in mm (along the arc, along the chainage)
    pub median_from_prior_mm: [f64; 2],
    /// 1.4826 MAD of the used tiles' distance from their neighbours' median (px)
    #[serde(deserialize_with = "nan_if_null")]
    pub residual_px: f64,
    /// the used tiles' median mean(A) / mean(B) (exposure, lighting)
    #[serde(deserialize_with = "nan_if_null")]
    pub median_gain: f64,
    /// the area whose difference exceeds 0.25 of the local mean (%)
    #[serde(deserialize_with = "nan_if_null")]
    pub area_above_025_pct: f64,
    /// the registration's time (s)
    #[serde(deserialize_with = "nan_if_null")]
    pub registration_s: f64,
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
            orthos: Vec::new(),
            cracks: None,
        }
    }
}
