//! Line-scan cameras: the model of SPEC.md, pixel rays onto the profile,
//! and sensor calibration from a few targets (the paper's sections 2.2,
//! 4.2, Table 2).
//!
//! # Modules
//! - [`model`]: intrinsics, the pinhole (default) and the paper's linear
//!   angle models, pixel <-> ray both ways, rays onto a [`Profile`].
//! - [`resection`]: the closed-form 2D resection (Snellius-Pothenot, by
//!   Tienstra's formula) from three targets.
//! - [`calibrate`]: the calibration: global stage, Levenberg-Marquardt,
//!   honest standard deviations, check and leave-one-out RMSE, warnings.
//! - [`ga`]: the paper's genetic algorithm, as a baseline.
//! - [`line_poses`]: the [`LinePoses`] trait (world <- camera per scan
//!   line) and today's [`BlockLinear`] poses.
//! - [`trajectory`]: the vehicle's INS trajectory, lines tables, a camera's
//!   mounting and the per-line poses of whole-run images ([`trajectory::MountedPoses`]);
//!   [`calibrate::mount`] calibrates the mounting from targets along the run.
//!
//! [`Profile`]: tunnelrecon_geometry::Profile

pub mod calibrate;
mod error;
pub mod ga;
pub mod line_poses;
pub mod model;
pub mod resection;
pub mod trajectory;

pub use calibrate::{calibrate, calibrate_on_sections, CalibrationParams, CalibrationResult, Target, TargetRole};
pub use error::CameraError;
pub use line_poses::{BlockLinear, LinePoses};
pub use model::{AngleModel, Direction, Intrinsics, PixelOfDirection, SensorPose};
