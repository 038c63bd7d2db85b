//! Pixel to world with a calibrated sensor: what the reconstruction and the
//! measurements use.

use crate::SurveyError;
use serde::Deserialize;
use std::path::Path;
use tunnelrecon_camera::{Intrinsics, Pose};
use tunnelrecon_geometry::{BlockFrame, Ellipse};
use tunnelrecon_recon::Sensor;

#[derive(Deserialize)]
struct RawSensor {
    x_s_m: f64,
    y_s_m: f64,
    theta_deg: f64,
    chainage_start_m: f64,
    line_step_m: f64,
    intrinsics: RawIntrinsics,
    profile: Ellipse,
    frame: BlockFrame,
}

#[derive(Deserialize)]
struct RawIntrinsics {
    pixels: u32,
    pixel_pitch_um: f64,
    focal_length_mm: f64,
    principal_point_px: f64,
    k1: f64,
    k2: f64,
    direction: String,
    model: RawModel,
}

#[derive(Deserialize)]
struct RawModel {
    kind: String,
    view_rad: Option<f64>,
}

/// Load DIR/sensors/<id>.json into a calibrated image.
///
/// # Errors
/// Missing (the calibrate stage has not run) or malformed.
pub fn load_sensor(run_dir: &Path, id: &str) -> Result<Sensor, SurveyError> {
    SensorFile::load(run_dir, id)
}

struct SensorFile;

impl SensorFile {
    fn load(run_dir: &Path, id: &str) -> Result<Sensor, SurveyError> {
        let path = run_dir.join("sensors").join(format!("{id}.json"));
        let text = std::fs::read_to_string(&path).map_err(|_| SurveyError::Value {
            path: path.clone(),
            key: format!("sensors/{id}.json"),
            message: "missing: the calibrate stage has not run for this image into this folder; run `tunnelrecon calibrate SURVEY.toml --out DIR` first".into(),
        })?;
        let r: RawSensor = serde_json::from_str(&text).map_err(|e| SurveyError::Syntax {
            path: path.clone(),
            message: format!("not a sensor file written by tunnelrecon: {e}"),
        })?;
        let direction = if r.intrinsics.direction == "cw" {
            tunnelrecon_camera::Direction::Cw
        } else {
            tunnelrecon_camera::Direction::Ccw
        };
        let model = match (r.intrinsics.model.kind.as_str(), r.intrinsics.model.view_rad) {
            ("linear", Some(v)) => tunnelrecon_camera::AngleModel::Linear { view_rad: v },
            _ => tunnelrecon_camera::AngleModel::Pinhole,
        };
        Ok(Sensor {
            image: id.to_string(),
            camera: Intrinsics {
                pixels: r.intrinsics.pixels,
                pixel_pitch_um: r.intrinsics.pixel_pitch_um,
                focal_length_mm: r.intrinsics.focal_length_mm,
                principal_point_px: r.intrinsics.principal_point_px,
                k1: r.intrinsics.k1,
                k2: r.intrinsics.k2,
                direction,
                model,
            },
            pose: Pose { x_s_m: r.x_s_m, y_s_m: r.y_s_m, theta_rad: r.theta_deg.to_radians() },
            chainage_start_m: r.chainage_start_m,
            line_step_m: r.line_step_m,
            profile: r.profile,
            frame: r.frame,
        })
    }
}
