//! clouds/block-KK-seams.json: how a block's images were stitched.

use crate::schema_v1;
use serde::{Deserialize, Serialize};

/// DIR/clouds/block-KK-seams.json: which image owns which arc interval of
/// the block's stitched cloud, and where the seams between them run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SeamsRecord {
    /// record layout version (1; absent in files before it was written = 1)
    #[serde(default = "schema_v1")]
    pub schema_version: u32,
    /// block index
    pub block: usize,
    /// the block's image ids, in survey.toml order
    pub images: Vec<String>,
    /// what the arc coordinates are
    pub arc_convention: String,
    /// arc intervals and their images, in increasing arc
    pub intervals: Vec<SeamInterval>,
    /// seams between consecutive intervals of different images
    pub seams: Vec<SeamRecord>,
    /// points in the block cloud
    pub points: u64,
    /// with a lofted (measured) lining: the stitching at each knot along
    /// the chainage, arcs developed from each section's crown (`intervals`
    /// and `seams` then hold the knot nearest the block's middle)
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub along_chainage: Vec<SeamsAt>,
}

/// The stitching at one chainage knot of a lofted lining.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SeamsAt {
    /// chainage (m)
    pub chainage_m: f64,
    /// arc intervals and their images, in increasing developed arc
    pub intervals: Vec<SeamInterval>,
    /// seams between consecutive intervals of different images
    pub seams: Vec<SeamRecord>,
}

/// One image's arc interval.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SeamInterval {
    /// arc at the interval's start (m)
    pub arc_from_m: f64,
    /// arc at its end (m)
    pub arc_to_m: f64,
    /// the image id
    pub image: String,
}

/// One seam between two images.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SeamRecord {
    /// arc coordinate of the seam (m)
    pub arc_m: f64,
    /// the image below the seam (smaller arc)
    pub below: String,
    /// the image above it
    pub above: String,
    /// pixel footprint of the image below, at the seam (m)
    pub footprint_below_m: f64,
    /// pixel footprint of the image above, at the seam (m)
    pub footprint_above_m: f64,
}
