//! survey.toml's tables as serde reads them, before any check: every
//! optional key an `Option`, no units converted, no path resolved.

use serde::Deserialize;
use std::collections::BTreeMap;

#[derive(Deserialize)]
pub(super) struct RawSurvey {
    pub(super) name: String,
    pub(super) block_length_m: Option<f64>,
    pub(super) axis: Option<RawAxis>,
    pub(super) cloud: RawCloud,
    pub(super) profile: Option<RawProfile>,
    pub(super) cameras: Option<BTreeMap<String, RawCamera>>,
    pub(super) images: Option<Vec<RawImage>>,
    pub(super) output: Option<RawOutput>,
    pub(super) compare: Option<RawCompare>,
    pub(super) cracks: Option<RawCracks>,
    pub(super) trajectory: Option<RawTrajectory>,
    pub(super) calibration: Option<RawCalibration>,
}

#[derive(Deserialize, Default)]
pub(super) struct RawCalibration {
    pub(super) mode: Option<String>,
    pub(super) pair_ties: Option<bool>,
    pub(super) trajectory_correction: Option<bool>,
}

#[derive(Deserialize)]
pub(super) struct RawTrajectory {
    pub(super) file: String,
}

#[derive(Deserialize)]
pub(super) struct RawAxis {
    pub(super) start: Option<[f64; 3]>,
    pub(super) end: Option<[f64; 3]>,
    pub(super) model: Option<String>,
    pub(super) file: Option<String>,
}

#[derive(Deserialize)]
pub(super) struct RawCloud {
    pub(super) files: Vec<String>,
}

#[derive(Deserialize, Default)]
pub(super) struct RawProfile {
    pub(super) model: Option<String>,
    pub(super) section_spacing_m: Option<f64>,
    pub(super) slice_width_m: Option<f64>,
    pub(super) sections_per_block: Option<usize>,
    pub(super) sector_deg: Option<[f64; 2]>,
    pub(super) ransac_threshold_m: Option<f64>,
    pub(super) inlier_sigmas: Option<f64>,
    pub(super) seed: Option<u64>,
    pub(super) design: Option<RawDesign>,
}

/// `[profile.design]`: the elements stay TOML tables, so that one that
/// does not parse is named by its number.
#[derive(Deserialize, Default)]
pub(super) struct RawDesign {
    pub(super) closed: Option<bool>,
    pub(super) fit_rotation: Option<bool>,
    pub(super) element: Option<Vec<toml::Table>>,
}

#[derive(Deserialize)]
pub(super) struct RawCamera {
    pub(super) pixels: u32,
    pub(super) pixel_pitch_um: f64,
    pub(super) focal_length_mm: f64,
    pub(super) principal_point_px: Option<f64>,
    pub(super) k1: Option<f64>,
    pub(super) k2: Option<f64>,
    pub(super) pixel_direction: Option<String>,
    pub(super) angle_model: Option<String>,
    pub(super) view_angle_deg: Option<f64>,
    pub(super) bit_depth: Option<u8>,
}

#[derive(Deserialize)]
pub(super) struct RawImage {
    pub(super) id: String,
    pub(super) file: String,
    pub(super) camera: String,
    pub(super) block: Option<usize>,
    pub(super) line_step_m: Option<f64>,
    pub(super) chainage_start_m: Option<f64>,
    pub(super) targets: Option<String>,
    pub(super) lines: Option<String>,
    pub(super) mount_lever_arm_m: Option<[f64; 3]>,
    pub(super) mount_boresight_deg: Option<[f64; 3]>,
    pub(super) mount_lever_arm_sd_m: Option<[f64; 3]>,
    pub(super) mount_boresight_sd_deg: Option<[f64; 3]>,
}

#[derive(Deserialize, Default)]
pub(super) struct RawOutput {
    pub(super) format: Option<String>,
    pub(super) every: Option<u32>,
    pub(super) frame: Option<String>,
    pub(super) ortho_resolution_m: Option<f64>,
    pub(super) flatten_illumination: Option<bool>,
}

#[derive(Deserialize, Default)]
pub(super) struct RawCracks {
    pub(super) enabled: Option<bool>,
    pub(super) high: Option<f64>,
    pub(super) low: Option<f64>,
}

#[derive(Deserialize, Default)]
pub(super) struct RawCompare {
    pub(super) normal_radius_m: Option<f64>,
    pub(super) cylinder_radius_m: Option<f64>,
    pub(super) max_depth_m: Option<f64>,
    pub(super) core_spacing_m: Option<f64>,
}
