//! Tunnel profiles from a point cloud (the paper's sections 2.1 and 4.1):
//! the tunnel axis, cross-section slices, robust orthogonal-distance ellipse
//! fits, block means and representative sections, and the continuity of the
//! profile along the whole tunnel (the paper's Fig. 13).
//!
//! # Algorithm
//! 1. One streaming pass over the cloud collects a deterministic subsample
//!    (every k-th point) and the point count.
//! 2. A first axis: `[axis] start`/`end` when given, else the principal
//!    horizontal direction of the subsample (a tunnel is long), pointed so
//!    that its east component is non-negative (north if it has none).
//! 3. Chainage 0 is `[axis] start` when given, else the lowest extent of the
//!    cloud along the axis. Blocks of `block_length_m` follow; each has
//!    `sections_per_block` sections at `j * 0.95 L / (n-1)` (0, 3.8, ...,
//!    19.0 m for L = 20 m and n = 6, as the paper).
//! 4. A streaming pass cuts the slices (`slice_width_m` thick) and each is
//!    fitted by the section fitter ([`fit::RobustEllipse`]:
//!    [`tunnelrecon_geometry::robust::fit`]). A slice that is empty or far
//!    too sparse (a profile-scanner cloud between two profiles) moves to the
//!    nearest data (see [`FailedSection`] and `SectionFit::nominal_chainage_m`).
//!    A section that cannot be fitted is recorded in
//!    `ProfileResult::failed_sections` and left out; a block with no usable
//!    section in `failed_blocks` (an error only where an image needs it,
//!    which the later stages decide). Only a cloud with no usable section at
//!    all is an error.
//! 5. The axis of each block becomes the least-squares line through its
//!    section centres (the whole tunnel's through all of them); steps 3-5
//!    repeat until the axes stop moving, so axis and sections agree.
//!
//! With `ProfileParams::axis_model` [`AxisModel::Curve`] (or a given
//! [`AxisModel::Alignment`]) steps 2-5 follow a smooth 3-D centre line
//! instead: chainage its arc length, slices normal to it, the centre line
//! refitted through the section centres; see [`curve`].
//!
//! The first pass of a [`FileSource`] also checks each file's coordinate
//! resolution ([`precision`]): single precision at map magnitudes is one
//! clear error, before any fit.

mod axis;
pub mod curve;
pub mod design;
mod error;
pub mod fit;
mod lining;
mod measured;
mod pipeline;
pub mod precision;
mod section;
mod slices;
mod source;
mod summary;

pub use design::{
    design_deviations, deviation_map, DesignDeviations, DesignParams, DesignSection, DeviationCurve, DeviationMap,
    MapParams, WorstPoint,
};
pub use error::ProfileError;
pub use fit::SectionFitter;
pub use lining::{extract_lining, LiningCurve, LiningError, LiningParams};
pub use measured::{measured_lining, measured_linings, FailedLining, LiningSection, MeasuredLining, MeasuredParams};
pub use pipeline::{fit_profiles, AxisHint, AxisModel, ProfileParams, Progress};
pub use section::{FailedBlock, FailedSection, SectionFit, SectionPoints, SectionStd};
pub use source::{FileSource, MemorySource, PointSource, DEFAULT_CACHE_POINTS};
pub use summary::{
    lining_floor_y_m, BlockSummary, CentreLine, Continuity, DistributionFit, FrameJson, MeanEllipse, ParamsJson,
    ProfileResult, Timings,
};
