//! ortho/block-KK.json: the sidecar of a block's developed orthophoto.

use crate::schema_v1;
use serde::{Deserialize, Serialize};
use tunnelrecon_recon::ortho::OrthoGeometry;
use tunnelrecon_recon::ortho_lofted::DevelopedExtent;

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
    /// the developed surface when it is not the `profile` swept along the
    /// axis: the measured lining lofted through profile.json's `lining[]`
    /// curves of the block (absent for the ellipse model)
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lining: Option<OrthoLining>,
    /// with a lofted lining: the seams at each stitching knot along the
    /// chainage (`seams` then holds the knot nearest the middle column)
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub seams_along: Vec<OrthoSeamsAt>,
}

impl OrthoRecord {
    /// Where the ortho changes image: the seams' rows (ascending) at each
    /// stitching knot's column, by column; one knot at column 0 when the
    /// seams do not move along the block (`seams`).
    pub fn seam_rows_along(&self) -> Vec<(f64, Vec<f64>)> {
        let sorted = |seams: &[OrthoSeam]| {
            let mut v: Vec<f64> = seams.iter().map(|s| s.row).filter(|r| r.is_finite()).collect();
            v.sort_by(f64::total_cmp);
            v
        };
        if self.seams_along.is_empty() {
            return vec![(0.0, sorted(&self.seams))];
        }
        let mut knots: Vec<(f64, Vec<f64>)> = self.seams_along.iter().map(|k| (k.col, sorted(&k.seams))).collect();
        knots.sort_by(|a, b| a.0.total_cmp(&b.0));
        knots
    }
}

/// The developed surface of a lofted lining's orthophoto.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OrthoLining {
    /// "lofted"
    pub surface: String,
    /// where the surface comes from, in words
    pub source: String,
    /// the origin of the developed arc, in words
    pub arc_origin: String,
    /// the along-arc and along-chainage scale, in words
    pub scale: String,
    /// the chainages of the block's first and last curve (m)
    pub curve_chainages_m: [f64; 2],
    /// curves in the block
    pub curves: usize,
    /// the columns' sections: curve lengths, the feet's developed arcs
    #[serde(flatten)]
    pub extent: DevelopedExtent,
}

/// The seams at one chainage knot.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OrthoSeamsAt {
    /// chainage (m)
    pub chainage_m: f64,
    /// its column, fractional
    pub col: f64,
    /// the seams there (arc = developed arc)
    pub seams: Vec<OrthoSeam>,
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
