//! The survey: `survey.toml`, checked once into types that cannot be wrong,
//! the output folder, and the stages that read and write it.
//!
//! This is the only crate that knows every stage.

pub mod accuracy;
pub mod calibrate_stage;
pub mod compare_stage;
pub mod config;
mod csv;
mod error;
pub mod mapping;
pub mod measure_stage;
pub mod output;
pub mod profile_stage;
pub mod recon_stage;
pub mod report_stage;
pub mod run_stage;
pub mod rundir;
pub mod targets;

pub use config::{Camera, Image, Output, Survey};
pub use error::SurveyError;
