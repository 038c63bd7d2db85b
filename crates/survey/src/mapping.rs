//! Pixel to world with a calibrated sensor: what the reconstruction and the
//! measurements use.

use crate::SurveyError;
use std::path::Path;
use tunnelrecon_camera::Pose;
use tunnelrecon_recon::Sensor;
use tunnelrecon_rundir::{RunDir, SensorRecord};

/// Load DIR/sensors/<id>.json into a calibrated image.
///
/// # Errors
/// Missing (the calibrate stage has not run), malformed (including a
/// `direction` or angle `model` that tunnelrecon does not know).
pub fn load_sensor(run_dir: &Path, id: &str) -> Result<Sensor, SurveyError> {
    Ok(sensor_of(id, &RunDir::new(run_dir).load_sensor(id)?))
}

/// The calibrated image of a sensor record.
pub fn sensor_of(id: &str, r: &SensorRecord) -> Sensor {
    Sensor {
        image: id.to_string(),
        camera: r.intrinsics,
        pose: Pose { x_s_m: r.x_s_m, y_s_m: r.y_s_m, theta_rad: r.theta_deg.to_radians() },
        chainage_start_m: r.chainage_start_m,
        line_step_m: r.line_step_m,
        profile: r.profile,
        frame: r.frame,
    }
}
