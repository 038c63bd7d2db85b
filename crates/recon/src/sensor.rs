//! A calibrated image and pixel -> world.
//!
//! The record keeps today's fields (B types the run-folder records from
//! them); [`Sensor::poses`] and [`Sensor::surface`] give the same data as
//! the interfaces the pixel mapping works with: [`BlockLinear`] line poses
//! and a [`Prismatic`] lining.

use crate::ReconError;
use tunnelrecon_camera::model::{pixel_of_point, pixel_on_profile};
use tunnelrecon_camera::{BlockLinear, Intrinsics, SensorPose};
use tunnelrecon_geometry::{BlockFrame, Prismatic, Profile, ProfileModel, SensorFrame, P2, P3};

/// A calibrated image.
#[derive(Debug, Clone)]
pub struct Sensor {
    /// image id
    pub image: String,
    /// intrinsics
    pub camera: Intrinsics,
    /// pose in the sensor frame (relative to the representative profile's centre)
    pub pose: SensorPose,
    /// chainage of scan line 0 (m)
    pub chainage_start_m: f64,
    /// along-track step (m)
    pub line_step_m: f64,
    /// the block's representative profile, block-frame section coordinates
    pub profile: ProfileModel,
    /// the block frame
    pub frame: BlockFrame,
}

impl Sensor {
    /// The sensor frame: block section coordinates about the profile centre.
    pub fn sensor_frame(&self) -> SensorFrame {
        SensorFrame::centred_on(self.profile.centre())
    }

    /// The profile in the sensor frame.
    pub fn profile_in_sensor(&self) -> ProfileModel {
        self.sensor_frame().profile_in_sensor(&self.profile)
    }

    /// The camera's poses along the image (the line range is open: the
    /// image width is not part of the calibration).
    pub fn poses(&self) -> BlockLinear {
        BlockLinear {
            world_from_block: self.frame,
            sensor_frame: self.sensor_frame(),
            pose: self.pose,
            chainage_start_m: self.chainage_start_m,
            line_step_m: self.line_step_m,
            lines: 0.0..f64::INFINITY,
        }
    }

    /// The block's lining: its profile swept along its axis.
    pub fn surface(&self) -> Prismatic {
        Prismatic::new(self.profile.clone(), self.frame)
    }

    /// Section point (block frame, m) seen by sensor pixel `i`.
    ///
    /// # Errors
    /// The ray misses the profile.
    pub fn section_of_pixel(&self, i: f64) -> Result<P2, ReconError> {
        section_of_pixel(&self.image, &self.camera, &self.poses(), &self.profile_in_sensor(), i)
    }

    /// Chainage of scan line `k`.
    pub fn chainage_of_line(&self, k: f64) -> f64 {
        self.chainage_start_m + self.line_step_m * k
    }

    /// World point of image pixel (row `i`, column `k`), fractional allowed.
    ///
    /// # Errors
    /// The pixel's ray misses the profile.
    pub fn pixel_to_world(&self, i: f64, k: f64) -> Result<P3, ReconError> {
        let p = self.section_of_pixel(i)?;
        Ok(self.frame.world_from_block([p[0], self.chainage_of_line(k), p[1]]))
    }

    /// The (fractional) pixel row that sees a block-frame section point on
    /// the profile, if it is in the view.
    pub fn pixel_of_section(&self, p: P2) -> Option<f64> {
        let q = self.sensor_frame().sensor_from_block(p);
        let i = pixel_of_point(&self.camera, &self.pose, q)?;
        // the point must be the first hit of its ray (it is, inside a convex
        // profile), and on the line
        (i >= -0.5
            && i <= self.camera.pixels as f64 - 0.5
            && self.profile_in_sensor().signed_distance_m(q).abs() < 1e-3)
            .then_some(i)
    }

    /// The (fractional) scan line at chainage `c`.
    pub fn line_of_chainage(&self, c: f64) -> f64 {
        (c - self.chainage_start_m) / self.line_step_m
    }
}

/// The block section point that sensor pixel `i` sees with block-linear
/// poses: the 2-D ray cast in the sensor frame, carried back to the block.
pub(crate) fn section_of_pixel(
    image: &str,
    camera: &Intrinsics,
    poses: &BlockLinear,
    profile_in_sensor: &ProfileModel,
    i: f64,
) -> Result<P2, ReconError> {
    let p = pixel_on_profile(profile_in_sensor, camera, &poses.pose, i)
        .map_err(|_| ReconError::RayMisses { image: image.to_string(), pixel: i.max(0.0) as u32 })?;
    Ok(poses.sensor_frame.block_from_sensor(p))
}
