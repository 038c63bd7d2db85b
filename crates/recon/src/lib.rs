//! Reconstruction: every pixel of a calibrated line-scan image to 3D,
//! streamed point clouds, the stitching of a block's images, and the
//! developed orthophoto (the paper's sections 2.3 and 4.3).
//!
//! # Modules
//! - [`sensor`]: a calibrated image (camera, pose, along-track model, the
//!   block's profile and frame) and pixel -> world.
//! - [`mapping`]: the fast per-image mapping: each sensor pixel's section
//!   point is the same on every scan line, so a pixel's world point is one
//!   vector per row plus one per column.
//! - [`intensity`]: pixel intensities on one scale, flattened against the
//!   lamps' fall-off.
//! - [`stitch`]: which image sees each part of the lining finest.
//! - [`ortho`]: the developed orthophoto of a block.
//! - [`ortho_lofted`]: the developed orthophoto of a lofted (measured)
//!   lining and its stitching along the chainage.
//! - [`measure`]: pixels to world, lengths, crack widths (mm), the square check.

mod error;
pub mod intensity;
pub mod inverse;
pub mod mapping;
pub mod measure;
pub mod ortho;
pub mod ortho_lofted;
pub mod ortho_swept;
pub mod sensor;
pub mod stitch;

pub use error::ReconError;
pub use mapping::ImageMapping;
pub use sensor::Sensor;
