//! ortho/block-KK.json: the sidecar of a block's developed orthophoto.

use crate::schema_v1;
use serde::{Deserialize, Serialize};
use tunnelrecon_recon::ortho::OrthoGeometry;

/// DIR/ortho/block-KK.json: the orthophoto's size and its geometry, pixel
/// <-> (arc, chainage) <-> world. The geometry's fields (`resolution_m`,
/// `chainage_origin_m`, `arc_origin_m`, `profile`, `frame`) sit at the top
/// level of the file, as [`OrthoGeometry`] reads them.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct OrthoRecord {
    /// record layout version (1; absent in files before it was written = 1)
    #[serde(default = "schema_v1")]
    pub schema_version: u32,
    /// block index
    pub block: usize,
    /// the TIFF, relative to the sidecar's folder
    pub file: String,
    /// the 8-bit preview PNG, relative to the sidecar's folder
    pub preview: String,
    /// columns (px)
    pub width_px: u32,
    /// rows (px)
    pub height_px: u32,
    /// bits per sample of the TIFF (8 or 16)
    pub bit_depth: u32,
    /// pixel <-> (arc, chainage) <-> world
    #[serde(flatten)]
    pub geometry: OrthoGeometry,
    /// arcs per row: -1 (arcs decrease with the row)
    pub arc_direction: i32,
    /// the pixel-centre formula, in words
    pub pixel_to_arc_chainage: String,
    /// what the arc coordinate is, in words
    pub arc_convention: String,
    /// (arc, chainage) to world, in words
    pub arc_chainage_to_world: String,
    /// the block's image ids
    pub images: Vec<String>,
    /// the seams, with their rows
    pub seams: Vec<OrthoSeam>,
    /// width of the blend across a seam (m)
    pub feather_m: f64,
    /// fraction of the pixels that an image covers
    pub covered_fraction: f64,
}

/// A seam in the orthophoto.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OrthoSeam {
    /// arc coordinate (m)
    pub arc_m: f64,
    /// its row, fractional (row centres are integers)
    pub row: f64,
    /// the image below the seam (smaller arc, larger row)
    pub below: String,
    /// the image above it
    pub above: String,
}
