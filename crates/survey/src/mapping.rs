//! Pixel to world with a calibrated sensor: what the reconstruction and the
//! measurements use.

use crate::SurveyError;
use serde::Deserialize;
use std::path::Path;
use tunnelrecon_camera::model::pixel_on_profile;
use tunnelrecon_camera::{Intrinsics, Pose};
use tunnelrecon_geometry::{BlockFrame, Ellipse};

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

/// A calibrated image: camera, pose, along-track model, profile and frame.
#[derive(Debug, Clone)]
pub struct SensorModel {
    /// the image id
    pub image: String,
    /// intrinsics
    pub camera: Intrinsics,
    /// pose relative to the representative ellipse centre
    pub pose: Pose,
    /// chainage of scan line 0 (m)
    pub chainage_start_m: f64,
    /// along-track step (m)
    pub line_step_m: f64,
    /// the representative ellipse (block-frame section coordinates)
    pub profile: Ellipse,
    /// the block frame
    pub frame: BlockFrame,
}

impl SensorModel {
    /// Load DIR/sensors/<id>.json.
    ///
    /// # Errors
    /// Missing (the calibrate stage has not run) or malformed.
    pub fn load(run_dir: &Path, id: &str) -> Result<Self, SurveyError> {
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
        Ok(SensorModel {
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

    /// World point of image pixel (row `i`, column `k`), fractional allowed.
    ///
    /// # Errors
    /// The pixel's ray misses the profile (named with the image and pixel).
    pub fn pixel_to_world(&self, i: f64, k: f64) -> Result<[f64; 3], SurveyError> {
        let e = Ellipse { x0_m: 0.0, y0_m: 0.0, ..self.profile };
        let p = pixel_on_profile(&e, &self.camera, &self.pose, i).map_err(|source| SurveyError::Calibration {
            image: format!("{} pixel (row {i}, col {k})", self.image),
            source,
        })?;
        let c = self.chainage_start_m + self.line_step_m * k;
        Ok(self.frame.local_to_world([p[0] + self.profile.x0_m, c, p[1] + self.profile.y0_m]))
    }
}
