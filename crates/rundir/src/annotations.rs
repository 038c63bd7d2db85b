//! RUN/annotations.geojson: the damage an inspector marked in `tunnelrecon
//! view` (class, note, 3D world geometry), and RUN/view-cache/, the
//! viewer's tile pyramid.

use crate::schema_v1;
use serde::{Deserialize, Serialize};

/// RUN/annotations.geojson: a GeoJSON FeatureCollection of 3D points,
/// lines and polygons in the survey's world coordinates (its projected CRS).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AnnotationsRecord {
    /// record layout version (1), a foreign member
    #[serde(default = "schema_v1")]
    pub schema_version: u32,
    /// `"FeatureCollection"`
    #[serde(rename = "type")]
    pub kind: String,
    /// `"tunnelrecon annotations"`
    pub name: String,
    /// one feature per annotation, in the order they were made
    pub features: Vec<AnnotationFeature>,
}

impl Default for AnnotationsRecord {
    fn default() -> Self {
        AnnotationsRecord {
            schema_version: crate::SCHEMA_VERSION,
            kind: "FeatureCollection".into(),
            name: "tunnelrecon annotations".into(),
            features: Vec::new(),
        }
    }
}

/// One annotation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AnnotationFeature {
    /// `"Feature"`
    #[serde(rename = "type")]
    pub kind: String,
    /// the annotation's id (unique in the file, never reused)
    pub id: u64,
    /// its world geometry
    pub geometry: AnnotationGeometry,
    /// what it is
    pub properties: AnnotationProperties,
}

/// A GeoJSON geometry with 3D world coordinates (m).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", content = "coordinates")]
pub enum AnnotationGeometry {
    /// one point
    Point([f64; 3]),
    /// a polyline (a crack)
    LineString(Vec<[f64; 3]>),
    /// a closed area (a spall), its ring closed (first vertex repeated)
    Polygon(Vec<Vec<[f64; 3]>>),
}

/// An annotation's properties.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AnnotationProperties {
    /// damage class (e.g. `"crack"`, `"spall"`, `"efflorescence"`)
    pub class: String,
    /// the inspector's note
    pub note: String,
    /// the block whose orthophoto it was drawn on
    pub block: usize,
    /// the orthophoto pixels clicked, `[row, col]` (fractional; centres are integers)
    pub pixels: Vec<[f64; 2]>,
    /// the chainage of each vertex (m)
    pub chainage_m: Vec<f64>,
    /// 3D length of the line (or of the ring), m; absent for a point
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub length_m: Option<f64>,
}
