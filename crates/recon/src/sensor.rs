//! A calibrated image and pixel -> world.

use crate::ReconError;
use tunnelrecon_camera::model::{pixel_of_point, pixel_on_profile};
use tunnelrecon_camera::{Intrinsics, Pose};
use tunnelrecon_geometry::{BlockFrame, Ellipse, Profile, P2, P3};

/// A calibrated image.
#[derive(Debug, Clone)]
pub struct Sensor {
    /// image id
    pub image: String,
    /// intrinsics
    pub camera: Intrinsics,
    /// pose relative to the representative ellipse centre
    pub pose: Pose,
    /// chainage of scan line 0 (m)
    pub chainage_start_m: f64,
    /// along-track step (m)
    pub line_step_m: f64,
    /// the block's representative ellipse, block-frame section coordinates
    pub profile: Ellipse,
    /// the block frame
    pub frame: BlockFrame,
}

impl Sensor {
    /// The profile in sensor coordinates (centred on the representative centre).
    pub fn centred_profile(&self) -> Ellipse {
        Ellipse { x0_m: 0.0, y0_m: 0.0, ..self.profile }
    }

    /// Section point (block frame, m) seen by sensor pixel `i`.
    ///
    /// # Errors
    /// The ray misses the profile.
    pub fn section_of_pixel(&self, i: f64) -> Result<P2, ReconError> {
        let p = pixel_on_profile(&self.centred_profile(), &self.camera, &self.pose, i)
            .map_err(|_| ReconError::RayMisses { image: self.image.clone(), pixel: i.max(0.0) as u32 })?;
        Ok([p[0] + self.profile.x0_m, p[1] + self.profile.y0_m])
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
        Ok(self.frame.local_to_world([p[0], self.chainage_of_line(k), p[1]]))
    }

    /// The (fractional) pixel row that sees a block-frame section point on
    /// the profile, if it is in the view.
    pub fn pixel_of_section(&self, p: P2) -> Option<f64> {
        let q = [p[0] - self.profile.x0_m, p[1] - self.profile.y0_m];
        let i = pixel_of_point(&self.camera, &self.pose, q)?;
        // the point must be the first hit of its ray (it is, inside a convex
        // profile), and on the line
        (i >= -0.5 && i <= self.camera.pixels as f64 - 0.5 && self.centred_profile().signed_distance(q).abs() < 1e-3)
            .then_some(i)
    }

    /// The (fractional) scan line at chainage `c`.
    pub fn line_of_chainage(&self, c: f64) -> f64 {
        (c - self.chainage_start_m) / self.line_step_m
    }
}
