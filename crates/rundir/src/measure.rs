//! The JSON output of `measure`: polylines.geojson (the CSVs beside it are
//! described in docs/formats.md).

use crate::schema_v1;
use serde::{Deserialize, Serialize};

/// `measure`'s polylines.geojson: a GeoJSON FeatureCollection of 3D
/// LineStrings in the survey's world coordinates (its projected CRS).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MeasureRecord {
    /// record layout version (1; absent in files before it was written = 1), a foreign member
    #[serde(default = "schema_v1")]
    pub schema_version: u32,
    /// `"FeatureCollection"`
    #[serde(rename = "type")]
    pub kind: String,
    /// `"tunnelrecon polylines"`
    pub name: String,
    /// one feature per polyline
    pub features: Vec<PolylineFeature>,
}

/// A measured polyline.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PolylineFeature {
    /// `"Feature"`
    #[serde(rename = "type")]
    pub kind: String,
    /// its LineString
    pub geometry: LineString,
    /// what was measured
    pub properties: PolylineProperties,
}

/// A GeoJSON LineString with 3D world coordinates (m).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LineString {
    /// `"LineString"`
    #[serde(rename = "type")]
    pub kind: String,
    /// world vertices (x, y, z in m)
    pub coordinates: Vec<[f64; 3]>,
}

/// A polyline's properties.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PolylineProperties {
    /// polyline name (the pixel file's `polyline` column)
    pub polyline: String,
    /// vertices
    pub n_vertices: usize,
    /// 3D length (m)
    pub length_m: f64,
    /// what the pixels were on (`"image <id>"` or `"orthophoto of block <k>"`)
    pub source: String,
    /// crack widths (cracks only)
    #[serde(flatten)]
    pub widths: Option<WidthProperties>,
    /// the square check (`--square` polylines only)
    #[serde(flatten)]
    pub square: Option<SquareProperties>,
}

/// A crack's widths; `null` where no width was found.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WidthProperties {
    /// mean width (mm)
    pub width_mean_mm: Option<f64>,
    /// standard deviation of the widths (mm)
    pub width_std_mm: Option<f64>,
    /// the pixel footprint across the crack (mm)
    pub footprint_mm: Option<f64>,
    /// width at each vertex (mm)
    pub width_per_vertex_mm: Vec<Option<f64>>,
}

/// A square target's sides and diagonals.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SquareProperties {
    /// the four sides, in corner order (mm)
    pub sides_mm: [f64; 4],
    /// the two diagonals (mm)
    pub diagonals_mm: [f64; 2],
}
