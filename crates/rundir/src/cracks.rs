//! The JSON output of `cracks RUN`: cracks.geojson (cracks.csv and
//! joints.csv beside it are described in docs/cracks.md).

use crate::measure::LineString;
use crate::schema_v1;
use serde::{Deserialize, Serialize};

/// `cracks`' cracks.geojson: a GeoJSON FeatureCollection of the cracks
/// found on the developed orthophotos, 3D LineStrings in the survey's world
/// coordinates (its projected CRS).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CracksRecord {
    /// record layout version (1), a foreign member
    #[serde(default = "schema_v1")]
    pub schema_version: u32,
    /// `"FeatureCollection"`
    #[serde(rename = "type")]
    pub kind: String,
    /// `"tunnelrecon cracks"`
    pub name: String,
    /// one feature per crack, in cracks.csv's order
    pub features: Vec<CrackFeature>,
}

/// A crack found.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CrackFeature {
    /// `"Feature"`
    #[serde(rename = "type")]
    pub kind: String,
    /// its centreline in the world
    pub geometry: LineString,
    /// what was found
    pub properties: CrackProperties,
}

/// A found crack's properties (`null` where no width was measured).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CrackProperties {
    /// cracks.csv's `crack`
    pub crack: usize,
    /// the block whose orthophoto it was found on
    pub block: usize,
    /// 3D length along the lining (m)
    pub length_m: f64,
    /// mean width (mm)
    pub width_mean_mm: Option<f64>,
    /// largest width after a 3-vertex running median (mm)
    pub width_max_mm: Option<f64>,
    /// fraction of the centreline above the detector's seed threshold
    pub confidence: f64,
    /// chainage range (m)
    pub chainage_m: [f64; 2],
    /// developed arc range (m, the orthophoto's arc convention)
    pub arc_m: [f64; 2],
    /// the width at each vertex of the geometry (mm)
    pub width_per_vertex_mm: Vec<Option<f64>>,
    /// the centreline on the orthophoto, `[row, col]` per vertex (pixels)
    pub ortho_pixels: Vec<[f64; 2]>,
}

impl CracksRecord {
    /// A collection of `features`.
    pub fn new(features: Vec<CrackFeature>) -> Self {
        Self { schema_version: 1, kind: "FeatureCollection".into(), name: "tunnelrecon cracks".into(), features }
    }
}
