//! Surveys over time: two epochs of a tunnel compared.
//!
//! - [`icp`]: robust point-to-plane ICP of epoch B to epoch A on what did
//!   not change, with its residual and the directions the data do not fix.
//! - [`convergence`]: per section the change of the ellipse's semi-axes and
//!   of the lining along its arc.
//! - [`grid`]: a block's developed grid (the M3C2 core points on its
//!   profile, the change map of values at them) and the epochs' points
//!   near the block.
//! - [`regions`]: significant-change regions of a developed change map.
//! - [`ortho`]: the two orthophotos registered to each other (tiles
//!   matched by NCC about the geometric prior, sub-pixel) and differenced
//!   (the difference's int16 tiles and preview).
//! - [`cracks`]: the cracks of both epochs matched on A's orthophoto:
//!   grown, widened, new, gone, unchanged.
//!
//! The M3C2 distances themselves are the compare crate's.

pub mod convergence;
pub mod cracks;
pub mod grid;
pub mod icp;
pub mod ortho;
pub mod regions;

use thiserror::Error;
use tunnelrecon_geometry::P3;

/// Errors of the change analysis.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum ChangeError {
    /// a parameter out of range
    #[error("{name} {value}: expected {expected}")]
    Parameter {
        /// which
        name: &'static str,
        /// its value
        value: f64,
        /// what it should be
        expected: &'static str,
    },
    /// an empty cloud
    #[error("the {which} cloud is empty")]
    Empty {
        /// which
        which: &'static str,
    },
    /// a section's points give no fit
    #[error("the {which} gives no ellipse fit ({points} points within the band): {reason}")]
    SectionFit {
        /// which epoch's section
        which: &'static str,
        /// points within the band about the reference
        points: usize,
        /// why the fit failed
        reason: String,
    },
    /// the clouds do not overlap
    #[error("the epochs do not overlap: {used} of {sampled} sampled points of B lie within reach of A's surfaces; are they surveys of the same tunnel, in the same coordinate system?")]
    NoOverlap {
        /// correspondences found
        used: usize,
        /// points sampled
        sampled: usize,
    },
}

/// The first point of each voxel of `spacing_m`, in the cloud's order.
pub fn voxel_subsample(points: &[P3], spacing_m: f64) -> Vec<P3> {
    let Some(o) = points.first() else { return Vec::new() };
    let mut seen = std::collections::HashSet::new();
    points
        .iter()
        .filter(|p| seen.insert([0, 1, 2].map(|k| ((p[k] - o[k]) / spacing_m).floor() as i64)))
        .copied()
        .collect()
}
