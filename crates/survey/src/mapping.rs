//! Pixel to world with a calibrated sensor: what the reconstruction and the
//! measurements use.

use crate::rundir::BlockGeometry;
use crate::SurveyError;
use std::path::Path;
use std::sync::Arc;
use tunnelrecon_camera::SensorPose;
use tunnelrecon_recon::{ImageMapping, Sensor};
use tunnelrecon_rundir::{RunDir, SensorRecord};

/// The pixel mapping of a calibrated image of block `block` on its lining:
/// the block's profile swept along its axis (the ellipse model), or the
/// measured lining lofted through its curves, each scan line cast on the
/// section at its chainage.
///
/// # Errors
/// The block is not in profile.json or has no usable measured lining; a
/// pixel whose ray misses the lining.
pub fn image_mapping(
    run_dir: &Path,
    sensor: &Sensor,
    block: usize,
    blocks: &[BlockGeometry],
) -> Result<ImageMapping, SurveyError> {
    let profile_json = RunDir::new(run_dir).profile_json();
    let lining = match blocks.iter().find(|b| b.block == block) {
        Some(g) => g.measured(&profile_json)?,
        None => None,
    };
    Ok(match lining {
        None => ImageMapping::new(sensor)?,
        Some(l) => {
            let m = ImageMapping::from_parts(&sensor.image, &sensor.camera, Arc::new(sensor.poses()), l.clone())?;
            if m.is_general() {
                tracing::warn!(
                    image = %sensor.image,
                    "the sensor's block frame differs from the lining's (sensors/{}.json vs profile.json): every pixel is cast on its own, which is slow; rerun calibrate",
                    sensor.image
                );
            }
            m
        }
    })
}

/// Load DIR/sensors/<id>.json into a calibrated image.
///
/// # Errors
/// Missing (the calibrate stage has not run), malformed (including a
/// `direction` or angle `model` that tunnelrecon does not know).
pub fn load_sensor(run_dir: &Path, id: &str) -> Result<Sensor, SurveyError> {
    let run = RunDir::new(run_dir);
    let r = run.load_sensor(id)?;
    if r.mount.is_some() {
        // its block-frame pose is only line 0's: mapping every line with it would be decimetres off
        return Err(SurveyError::WholeRunNotBuilt {
            file: run.sensor_json(id),
            image: id.to_string(),
            what: "mapping its pixels".into(),
        });
    }
    Ok(sensor_of(id, &r))
}

/// The calibrated image of a sensor record.
pub fn sensor_of(id: &str, r: &SensorRecord) -> Sensor {
    Sensor {
        image: id.to_string(),
        camera: r.intrinsics,
        pose: SensorPose { x_s_m: r.x_s_m, y_s_m: r.y_s_m, theta_rad: r.theta_deg.to_radians() },
        chainage_start_m: r.chainage_start_m,
        line_step_m: r.line_step_m,
        profile: r.profile.clone(),
        frame: r.frame,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    // a run folder written by the json! writers before the records (crates/rundir/tests/data)
    fn old_run() -> std::path::PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../rundir/tests/data/run")
    }

    #[test]
    fn a_sensor_file_maps_to_the_calibrated_image_in_radians() {
        let s = load_sensor(&old_run(), "rw-cam02-b00").unwrap();
        let r = RunDir::new(old_run()).load_sensor("rw-cam02-b00").unwrap();
        assert_eq!(s.image, "rw-cam02-b00");
        assert_eq!(s.pose.theta_rad, r.theta_deg.to_radians());
        assert_eq!((s.pose.x_s_m, s.pose.y_s_m), (r.x_s_m, r.y_s_m));
        assert_eq!(s.camera.direction, tunnelrecon_camera::Direction::Cw);
        assert_eq!((&s.profile, s.frame), (&r.profile, r.frame));
        assert_eq!((s.chainage_start_m, s.line_step_m), (r.chainage_start_m, r.line_step_m));
    }

    #[test]
    fn an_unknown_direction_is_an_error_naming_the_file() {
        let text = std::fs::read_to_string(old_run().join("sensors/lc-cam01-b00.json")).unwrap();
        let dir = std::env::temp_dir().join(format!("tunnelrecon-mapping-{}", std::process::id()));
        std::fs::create_dir_all(dir.join("sensors")).unwrap();
        std::fs::write(dir.join("sensors/x.json"), text.replace("\"ccw\"", "\"clockwise\"")).unwrap();
        let e = load_sensor(&dir, "x").unwrap_err().to_string();
        std::fs::remove_dir_all(&dir).unwrap();
        assert!(e.contains("sensors/x.json") && e.contains("clockwise") && e.contains("not a sensor file"), "{e}");
        // and a missing one says which stage to run
        let e = load_sensor(&old_run(), "nope").unwrap_err().to_string();
        assert!(e.contains("calibrate stage has not run") && e.contains("tunnelrecon calibrate"), "{e}");
    }
}
