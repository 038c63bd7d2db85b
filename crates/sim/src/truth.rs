//! truth/truth.json: what the twin knows and no real survey does.
//!
//! Defined here, in the twin, and not in the pipeline's record crate: the
//! truth must not depend on the code it checks. Readers (the accuracy
//! checks) load it with this type.

use crate::camera::TrueCamera;
use crate::clutter::Clutter;
use crate::features::Rect;
use crate::linings::{Break, Polycentric};
use crate::tunnel::{TrueSection, TrueTunnel};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// The record layout version of truth.json that this build writes.
pub const TRUTH_SCHEMA_VERSION: u32 = 1;

fn schema_v1() -> u32 {
    1
}

/// DIR/truth/truth.json of a simulated survey.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Truth {
    /// record layout version (1; absent in files before it was written = 1)
    #[serde(default = "schema_v1")]
    pub schema_version: u32,
    /// preset name ("small", "paper")
    pub preset: String,
    /// seed of the simulation
    pub seed: u64,
    /// the coordinate conventions, in words
    pub conventions: String,
    /// the true tunnel
    pub tunnel: TrueTunnel,
    /// the true axis frame (chainage 0 at `tunnel.origin_world`)
    pub frame: TruthFrame,
    /// block length of the survey (m)
    pub block_length_m: f64,
    /// the true cross-sections every 0.5 m
    pub sections: Vec<TrueSection>,
    /// the true sensor of each image, by image id
    pub sensors: BTreeMap<String, TrueSensor>,
    /// the targets: true and picked pixels and world points
    pub targets: Vec<TrueTarget>,
    /// a 9 x 9 grid of pixels per image with their true world points
    pub check_pixels: Vec<CheckPixel>,
    /// the painted cracks
    pub cracks: Vec<TrueCrack>,
    /// the 20 cm squares
    pub squares: Vec<TrueSquare>,
    /// the crack-width gauge card
    pub gauge: Gauge,
    /// ring joints: (chainage m, width m)
    pub ring_joints: Vec<(f64, f64)>,
    /// longitudinal joints: (sigma m, width m)
    pub longitudinal_joints: Vec<(f64, f64)>,
    /// the errors the simulated crew made in survey.toml and the targets
    pub survey_errors: SurveyErrors,
    /// the lining, scanner and clutter when any is not the paper's (absent
    /// otherwise); the lining's exact surface is `tunnel`'s
    /// ([`TrueTunnel::distance_to_lining_m`])
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lining: Option<LiningTruth>,
    /// a curved tunnel's true centre line, `[chainage_m, x, y, z]` every
    /// metre (chainage: 3-D arc length from `tunnel.origin_world`; also
    /// truth/centre_line.csv, an `[axis] file`); absent for a straight tunnel
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub centre_line: Option<Vec<[f64; 4]>>,
    /// the survey vehicle of `simulate --vehicle`: its mountings and motion
    /// (absent for the block surveys)
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub vehicle: Option<VehicleTruth>,
    /// a second epoch's pass and image changes (`simulate --epoch-of`;
    /// absent for a reference survey): its world coordinates are in the
    /// second epoch's frame
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub epoch: Option<crate::epoch_images::ImageChanges>,
}

/// truth.json `vehicle`: what the vehicle twin knows of its motion and cameras.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct VehicleTruth {
    /// speed, sway, attitude, INS noise, line step
    pub params: crate::vehicle::VehicleParams,
    /// each whole-run image's camera and true mounting
    pub images: BTreeMap<String, VehicleImageTruth>,
    /// the true body trajectory (same columns as trajectory.csv, no noise)
    pub trajectory_file: String,
    /// chainages of the target groups (m)
    pub groups_m: Vec<f64>,
}

/// One whole-run image of the vehicle twin.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct VehicleImageTruth {
    /// camera name
    pub camera: String,
    /// the true camera
    pub intrinsics: TrueCamera,
    /// the true mounting (lever arm in the body frame, boresight)
    pub mount: crate::vehicle::TrueMount,
    /// scan lines
    pub lines: u32,
    /// every line's true pose (relative to the survey folder)
    pub poses_file: String,
}

/// truth.json `lining`: what a run-folder test needs beyond `tunnel`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LiningTruth {
    /// "ellipse", "horseshoe", "polycentric3", "polycentric5", "design", "masonry"
    pub kind: String,
    /// the scanner that made the cloud
    pub scanner: ScannerTruth,
    /// the clutter in the cloud, and the portal's chainage
    pub clutter: Clutter,
    /// for the design lining: the design, its placement and the breaks
    pub design: Option<DesignTruth>,
}

/// The scanner of the simulated cloud.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ScannerTruth {
    /// "mls" or "profile"
    pub mode: String,
    /// distance between profiles (m)
    pub profile_spacing_m: Option<f64>,
    /// rays per profile
    pub points_per_profile: Option<u32>,
    /// range noise, sigma (m)
    pub range_noise_m: Option<f64>,
    /// tilt of the profile plane about the vertical (rad)
    pub tilt_rad: Option<f64>,
    /// the scanner head, section coordinates (m)
    pub head_m: Option<[f64; 2]>,
    /// coordinates written as whole millimetres
    pub integer_mm: bool,
}

/// The design twin's truth: design, placement, over- and under-break.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DesignTruth {
    /// the design template
    pub template: Polycentric,
    /// section coordinates of the design origin (its crown centre) (m)
    pub placement_m: [f64; 2],
    /// rotation of the design (rad, counter-clockwise)
    pub rotation_rad: f64,
    /// the over-break (positive depth)
    pub over_break: Break,
    /// the under-break (negative depth)
    pub under_break: Break,
    /// over-break area per section (m^2)
    pub over_break_area_m2: f64,
    /// under-break area per section (m^2, positive)
    pub under_break_area_m2: f64,
}

/// A straight frame, in the pipeline's BlockFrame layout (written apart from it).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TruthFrame {
    /// world point of chainage `chainage_at_origin_m` on the axis
    pub origin_world: [f64; 3],
    /// unit axis
    pub axis: [f64; 3],
    /// unit right (horizontal)
    pub right: [f64; 3],
    /// unit up
    pub up: [f64; 3],
    /// chainage of `origin_world` (m)
    pub chainage_at_origin_m: f64,
}

/// An image's true sensor.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrueSensor {
    /// camera name
    pub camera: String,
    /// block index
    pub block: usize,
    /// sensor x, true section coordinates (m)
    pub x_s_m: f64,
    /// sensor y (m)
    pub y_s_m: f64,
    /// optical-axis angle, counter-clockwise from +x (deg)
    pub theta_deg: f64,
    /// ray angle of pixel 0 (deg)
    pub beta0_deg: f64,
    /// ray angle of pixel `pixels` (deg)
    pub beta1_deg: f64,
    /// true chainage of scan line 0 (m)
    pub chainage_start_m: f64,
    /// true chainage step per scan line (m)
    pub line_step_m: f64,
    /// scan lines
    pub lines: u32,
    /// the sensor's world position at scan line 0
    pub sensor_world_first_line: [f64; 3],
    /// the true camera
    pub intrinsics: TrueCamera,
}

/// A target: where it truly is and where the crew picked it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrueTarget {
    /// target id
    pub id: String,
    /// the image that sees it
    pub image: String,
    /// "control" or "check"
    pub role: String,
    /// true pixel row (sensor pixel)
    pub image_row: f64,
    /// true pixel column (scan line)
    pub image_col: f64,
    /// true world point
    pub world: [f64; 3],
    /// arc coordinate of its centre (m)
    pub sigma_m: f64,
    /// chainage of its centre (m)
    pub chainage_m: f64,
    /// picked row (with pick noise)
    pub picked_image_row: f64,
    /// picked column
    pub picked_image_col: f64,
    /// surveyed world point (with survey noise)
    pub picked_world: [f64; 3],
}

/// A pixel with its true world point.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CheckPixel {
    /// image id
    pub image: String,
    /// pixel row
    pub image_row: f64,
    /// pixel column
    pub image_col: f64,
    /// true world point
    pub world: [f64; 3],
}

/// A painted crack.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrueCrack {
    /// crack id (the measure polyline name)
    pub id: String,
    /// width (mm)
    pub width_mm: f64,
    /// length along the surface (m)
    pub length_surface_m: f64,
    /// length of the world polyline (m)
    pub length_3d_m: f64,
    /// vertices as (sigma m, chainage m)
    pub polyline_sigma_c: Vec<[f64; 2]>,
    /// vertices in world coordinates
    pub polyline_world: Vec<[f64; 3]>,
}

/// A 20 cm square.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrueSquare {
    /// side (m)
    pub side_m: f64,
    /// its rectangle in (sigma, chainage)
    pub rect_sigma_c: Rect,
    /// corners in world coordinates, in order around the square
    pub corners_world: [[f64; 3]; 4],
}

/// The crack-width gauge card.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Gauge {
    /// its bars
    pub bars: Vec<GaugeBar>,
}

/// One bar of the gauge card.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GaugeBar {
    /// width (mm)
    pub width_mm: f64,
    /// length (mm)
    pub length_mm: f64,
    /// its rectangle in (sigma, chainage)
    pub rect_sigma_c: Rect,
    /// corners in world coordinates
    pub corners_world: [[f64; 3]; 4],
}

/// The errors of the simulated survey's inputs.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SurveyErrors {
    /// odometer error of `chainage_start_m` (m)
    pub chainage_start_m: f64,
    /// relative scale error of `line_step_m`
    pub line_step_relative: f64,
    /// pick noise of target pixels (px, sigma)
    pub pick_noise_px: f64,
    /// noise of target world coordinates (m, sigma per axis)
    pub target_noise_m: f64,
}

/// The JSON description that the twin writes into each TIFF's
/// ImageDescription tag. Its fields are in alphabetical order: the tag's
/// bytes are those of the `json!` map that wrote it before.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ImageDescription {
    /// camera name
    pub camera: String,
    /// the layout, in words
    pub layout: String,
    /// scan lines (the image's width)
    pub lines: u32,
    /// sensor pixels (the image's height)
    pub pixels: u32,
    /// image id
    pub tunnelrecon_image: String,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_image_description_keeps_the_bytes_of_the_json_map() {
        // what `json!({...}).to_string()` wrote into the TIFFs (keys sorted)
        let before = r#"{"camera":"cam01","layout":"columns are scan lines, rows are sensor pixels","lines":3000,"pixels":2048,"tunnelrecon_image":"lw-cam01-b00"}"#;
        let d = ImageDescription {
            camera: "cam01".into(),
            layout: "columns are scan lines, rows are sensor pixels".into(),
            lines: 3000,
            pixels: 2048,
            tunnelrecon_image: "lw-cam01-b00".into(),
        };
        assert_eq!(serde_json::to_string(&d).unwrap(), before);
        assert_eq!(serde_json::from_str::<ImageDescription>(before).unwrap(), d);
    }
}
