//! Whole simulated surveys: the presets, and the folder a survey crew would
//! hand over plus the truth no real survey has.
//!
//! ```text
//! DIR/survey.toml
//! DIR/cloud/block-KK.laz       MLS cloud, LAS 1.4 LAZ
//! DIR/images/<id>.tif          line-scan images (lines wide, pixels high)
//! DIR/targets/<id>.csv         id,image_row,image_col,x,y,z,role (picked: noisy)
//! DIR/truth/truth.json         true geometry, poses, targets, features, check pixels
//! ```
//!
//! Split by what each part holds: [`scenario`] (the presets, the paper's
//! Table 2), [`place_features`] (where the targets, cracks, square and gauge
//! go on the lining), [`write_survey`] (the folder and its truth; the schema
//! of `truth.json` is [`crate::truth`]).

pub mod place_features;
pub mod scenario;
pub mod write_survey;
pub mod write_vehicle;

pub use place_features::GAUGE_BARS_MM;
pub use scenario::{
    Lining, Preset, Scanner, Scenario, CURVE, CURVE_GRADE_AT_START, DESIGN, MASONRY, PAPER_TABLE_2, POLYCENTRIC_3,
    POLYCENTRIC_5,
};
pub use write_survey::{
    feature_pixels, simulate, true_pixel_of, true_world_of_pixel, write_clouds, SimProgress, SimSummary,
};

use std::path::PathBuf;
use thiserror::Error;
use tunnelrecon_cloud::CloudError;
use tunnelrecon_raster::RasterError;

/// Errors writing a simulated survey.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum SimError {
    /// writing the cloud failed
    #[error(transparent)]
    Cloud(#[from] CloudError),
    /// writing an image failed
    #[error(transparent)]
    Raster(#[from] RasterError),
    /// the lining's parameters are impossible
    #[error("cannot build the lining: {reason}")]
    Lining {
        /// which parameter, and why
        reason: String,
    },
    /// writing another file failed
    #[error("cannot write {}: {source}", path.display())]
    Io {
        /// the file
        path: PathBuf,
        /// the cause
        source: std::io::Error,
    },
}
