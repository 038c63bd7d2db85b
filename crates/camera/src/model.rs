//! The line-scan camera model of SPEC.md: a 1D pinhole in the section
//! plane, swept along the tunnel axis.
//!
//! - Ray angle of pixel `i`, counter-clockwise from +x:
//!   `beta(i) = theta + s atan(u)`, with `u_d = (i - u0) p / f` and
//!   `u_d = u (1 + k1 u^2 + k2 u^4)` solved for `u`; `s = +1` for ccw
//!   (the ray angle grows with `i`), `-1` for cw. `theta` is the optical
//!   axis angle.
//! - The paper's linear model (`angle_model = "linear"`):
//!   `beta(i) = theta + s * view * (i - u0) / n`, i.e.
//!   `beta(i) = beta0 + (beta1 - beta0) i / n` with
//!   `beta1 - beta0 = view_angle`.
//! - Along track: `c(k) = c0 + step k`.

use serde::{Deserialize, Serialize};
use tunnelrecon_geometry::{Profile, P2};

/// Pixel direction along the sensor line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Direction {
    /// the ray angle grows with the pixel index
    Ccw,
    /// the ray angle falls with the pixel index
    Cw,
}

/// Pixel-to-angle model.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "lowercase")]
pub enum AngleModel {
    /// 1D pinhole with radial distortion
    Pinhole,
    /// the paper's linear model with its view angle (rad)
    Linear {
        /// full view angle between pixel 0 and pixel n (rad)
        view_rad: f64,
    },
}

/// Intrinsics of a line-scan camera.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Intrinsics {
    /// pixels on the line
    pub pixels: u32,
    /// pixel pitch (um)
    pub pixel_pitch_um: f64,
    /// focal length (mm)
    pub focal_length_mm: f64,
    /// principal point (px)
    pub principal_point_px: f64,
    /// radial distortion
    pub k1: f64,
    /// radial distortion
    pub k2: f64,
    /// pixel direction
    pub direction: Direction,
    /// angle model
    pub model: AngleModel,
}

/// A sensor pose in the section, in the sensor frame (section coordinates
/// relative to the representative profile's centre, the `_s` of the field
/// names): position and optical-axis angle. The serialised keys
/// (`x_s_m`, `y_s_m`, `theta_rad`) are those of earlier runs.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SensorPose {
    /// x in the sensor frame (m)
    pub x_s_m: f64,
    /// y in the sensor frame (m)
    pub y_s_m: f64,
    /// optical axis angle, ccw from +x (rad)
    pub theta_rad: f64,
}

impl Intrinsics {
    /// A pinhole camera with the default principal point (n-1)/2, no distortion.
    pub fn pinhole(pixels: u32, pixel_pitch_um: f64, focal_length_mm: f64, direction: Direction) -> Self {
        Intrinsics {
            pixels,
            pixel_pitch_um,
            focal_length_mm,
            principal_point_px: (pixels as f64 - 1.0) / 2.0,
            k1: 0.0,
            k2: 0.0,
            direction,
            model: AngleModel::Pinhole,
        }
    }

    fn sign(&self) -> f64 {
        match self.direction {
            Direction::Ccw => 1.0,
            Direction::Cw => -1.0,
        }
    }

    /// Undistorted normalized image coordinate of a (fractional) pixel.
    pub fn undistort(&self, i: f64) -> f64 {
        let ud = (i - self.principal_point_px) * self.pixel_pitch_um * 1e-3 / self.focal_length_mm;
        if self.k1 == 0.0 && self.k2 == 0.0 {
            return ud;
        }
        let mut u = ud;
        for _ in 0..60 {
            let u2 = u * u;
            let f = u * (1.0 + self.k1 * u2 + self.k2 * u2 * u2) - ud;
            let df = 1.0 + 3.0 * self.k1 * u2 + 5.0 * self.k2 * u2 * u2;
            let step = f / df;
            u -= step;
            if step.abs() <= 1e-16 * (1.0 + u.abs()) {
                break;
            }
        }
        u
    }

    /// Angle of a pixel's ray from the optical axis (signed by the direction).
    pub fn offset_angle(&self, i: f64) -> f64 {
        match self.model {
            AngleModel::Pinhole => self.sign() * self.undistort(i).atan(),
            AngleModel::Linear { view_rad } => {
                self.sign() * view_rad * (i - self.principal_point_px) / self.pixels as f64
            }
        }
    }

    /// Ray angle of a pixel for a pose (rad).
    pub fn beta(&self, pose: &SensorPose, i: f64) -> f64 {
        pose.theta_rad + self.offset_angle(i)
    }

    /// The (fractional) pixel whose ray has angle `beta`; `None` behind the camera.
    pub fn pixel_of(&self, pose: &SensorPose, beta: f64) -> Option<f64> {
        let pi = std::f64::consts::PI;
        let d = self.sign() * ((beta - pose.theta_rad + pi).rem_euclid(2.0 * pi) - pi);
        match self.model {
            AngleModel::Pinhole => {
                if d.abs() >= 0.5 * pi {
                    return None;
                }
                let u = d.tan();
                let u2 = u * u;
                let ud = u * (1.0 + self.k1 * u2 + self.k2 * u2 * u2);
                Some(self.principal_point_px + ud * self.focal_length_mm / (self.pixel_pitch_um * 1e-3))
            }
            AngleModel::Linear { view_rad } => Some(self.principal_point_px + d * self.pixels as f64 / view_rad),
        }
    }

    /// Full view angle of the pinhole between pixel 0 and pixel n (rad).
    pub fn pinhole_view_rad(&self) -> f64 {
        let p = Intrinsics { model: AngleModel::Pinhole, ..*self };
        (p.offset_angle(self.pixels as f64) - p.offset_angle(0.0)).abs()
    }

    /// The paper's linear model with the same view as this pinhole.
    pub fn linearized(&self) -> Self {
        Intrinsics { model: AngleModel::Linear { view_rad: self.pinhole_view_rad() }, ..*self }
    }

    /// Check that the intrinsics make sense.
    ///
    /// # Errors
    /// Non-positive sizes, a principal point off the line, distortion that
    /// folds the line (a non-monotone pixel-angle map).
    pub fn validate(&self) -> Result<(), crate::CameraError> {
        let bad = |m: String| Err(crate::CameraError::Intrinsics(m));
        if self.pixels < 2 || !(self.pixel_pitch_um > 0.0) || !(self.focal_length_mm > 0.0) {
            return bad(format!(
                "pixels {}, pitch {} um, focal length {} mm must be positive",
                self.pixels, self.pixel_pitch_um, self.focal_length_mm
            ));
        }
        if !(self.principal_point_px >= 0.0 && self.principal_point_px <= self.pixels as f64) {
            return bad(format!("principal point {} px is off the line 0..{}", self.principal_point_px, self.pixels));
        }
        let ud_max = self.pixels as f64 * self.pixel_pitch_um * 1e-3 / self.focal_length_mm;
        for k in 0..=100 {
            let u = ud_max * k as f64 / 100.0;
            let u2 = u * u;
            if 1.0 + 3.0 * self.k1 * u2 + 5.0 * self.k2 * u2 * u2 <= 0.0 {
                return bad(format!("k1 {} and k2 {} fold the image line (distortion not monotone)", self.k1, self.k2));
            }
        }
        Ok(())
    }
}

/// The section point where pixel `i`'s ray first meets the profile.
///
/// # Errors
/// The ray misses (the sensor is outside the profile or looks away).
pub fn pixel_on_profile(
    profile: &dyn Profile,
    cam: &Intrinsics,
    pose: &SensorPose,
    i: f64,
) -> Result<P2, crate::CameraError> {
    let b = cam.beta(pose, i);
    let d = [b.cos(), b.sin()];
    let o = [pose.x_s_m, pose.y_s_m];
    let s = profile.ray_param(o, d).ok_or(crate::CameraError::RayMisses { pixel: i })?;
    Ok([o[0] + s * d[0], o[1] + s * d[1]])
}

/// The pixel of a ray direction for one pose, with the pose's trigonometry
/// done once: a tight loop's [`Intrinsics::pixel_of`] of `atan2(d)`. For the
/// pinhole, `tan(beta - theta) = (a x d) / (a . d)` with `a` the optical
/// axis, so a pixel costs a division instead of an `atan2` and a `tan`
/// (the same pixel to rounding: the test holds it within 1e-9 px over the
/// whole view); the linear model keeps the angle.
#[derive(Debug, Clone, Copy)]
pub struct PixelOfDirection {
    cam: Intrinsics,
    pose: SensorPose,
    /// the optical axis (cos theta, sin theta)
    axis: P2,
    /// the direction's sign times the focal length in pixels
    signed_focal_px: f64,
}

impl PixelOfDirection {
    /// The map of `cam` at `pose`.
    pub fn new(cam: &Intrinsics, pose: &SensorPose) -> Self {
        let (s, c) = pose.theta_rad.sin_cos();
        PixelOfDirection {
            cam: *cam,
            pose: *pose,
            axis: [c, s],
            signed_focal_px: cam.sign() * cam.focal_length_mm / (cam.pixel_pitch_um * 1e-3),
        }
    }
    /// The (fractional) pixel whose ray runs along `d` (sensor frame, any
    /// length); `None` behind the camera.
    #[inline]
    pub fn pixel(&self, d: P2) -> Option<f64> {
        match self.cam.model {
            AngleModel::Pinhole => {
                let along = self.axis[0] * d[0] + self.axis[1] * d[1];
                if !(along > 0.0) {
                    return None;
                }
                let u = (self.axis[0] * d[1] - self.axis[1] * d[0]) / along;
                let u2 = u * u;
                let ud = u * (1.0 + self.cam.k1 * u2 + self.cam.k2 * u2 * u2);
                Some(self.cam.principal_point_px + ud * self.signed_focal_px)
            }
            AngleModel::Linear { .. } => self.cam.pixel_of(&self.pose, d[1].atan2(d[0])),
        }
    }
}

/// The pixel that sees a section point (the inverse of [`pixel_on_profile`]
/// for a point on the profile).
pub fn pixel_of_point(cam: &Intrinsics, pose: &SensorPose, p: P2) -> Option<f64> {
    cam.pixel_of(pose, (p[1] - pose.y_s_m).atan2(p[0] - pose.x_s_m))
}

#[cfg(test)]
mod tests {
    use super::*;
    use tunnelrecon_geometry::Ellipse;

    #[test]
    fn pixel_ray_profile_pixel_round_trip_over_the_whole_line() {
        let e = Ellipse::new(0.0, 0.0, 5.113, 5.168, -0.001).unwrap();
        for direction in [Direction::Ccw, Direction::Cw] {
            for (k1, k2) in [(0.0, 0.0), (0.03, -0.004), (-0.02, 0.0)] {
                let cam = Intrinsics { k1, k2, ..Intrinsics::pinhole(6144, 7.0, 35.0, direction) };
                cam.validate().unwrap();
                let pose = SensorPose { x_s_m: -1.5356, y_s_m: 0.9847, theta_rad: 159.07f64.to_radians() };
                let mut worst: f64 = 0.0;
                for k in 0..=6144 {
                    let i = k as f64 - 0.5 + (k % 7) as f64 * 0.13;
                    let p = pixel_on_profile(&e, &cam, &pose, i).unwrap();
                    worst = worst.max((pixel_of_point(&cam, &pose, p).unwrap() - i).abs());
                }
                assert!(worst < 1e-6, "{direction:?} k1 {k1}: {worst} px");
            }
        }
        // the paper's lens: 63.1 degrees
        let cam = Intrinsics::pinhole(6144, 7.0, 35.0, Direction::Ccw);
        assert!((cam.pinhole_view_rad().to_degrees() - 63.1).abs() < 0.05);
        let lin = cam.linearized();
        let pose = SensorPose { x_s_m: 0.0, y_s_m: 0.0, theta_rad: 1.0 };
        assert!((lin.beta(&pose, 0.0) - cam.beta(&pose, 0.0)).abs() < 1e-3);
        assert!((lin.pixel_of(&pose, lin.beta(&pose, 1234.5)).unwrap() - 1234.5).abs() < 1e-9);
    }

    #[test]
    fn the_pixel_of_a_direction_is_the_pixel_of_its_angle() {
        // oracle: pixel_of(atan2(d)), both directions, with distortion, both models, over the half
        // plane in front (within 1e-9 px on the line; relative beyond, where tan grows without bound)
        for direction in [Direction::Ccw, Direction::Cw] {
            for (k1, k2) in [(0.0, 0.0), (0.03, -0.004)] {
                let pin = Intrinsics { k1, k2, ..Intrinsics::pinhole(6144, 7.0, 35.0, direction) };
                for cam in [pin, pin.linearized()] {
                    for theta_deg in [-170.0f64, -90.0, 0.0, 61.0, 159.07, 180.0] {
                        let pose = SensorPose { x_s_m: 0.3, y_s_m: -0.2, theta_rad: theta_deg.to_radians() };
                        let map = PixelOfDirection::new(&cam, &pose);
                        let mut worst: f64 = 0.0;
                        for k in 0..3600 {
                            let a = (k as f64 * 0.1 + 0.05).to_radians();
                            let r = 0.5 + (k % 13) as f64;
                            let d = [r * a.cos(), r * a.sin()];
                            match (cam.pixel_of(&pose, d[1].atan2(d[0])), map.pixel(d)) {
                                (Some(x), Some(y)) => {
                                    worst = worst.max((x - y).abs() / (1.0 + (x.abs() / 1e4).powi(2)))
                                }
                                (None, None) => {}
                                (x, y) => panic!("{direction:?} {theta_deg} deg, ray {a} rad: {x:?} vs {y:?}"),
                            }
                        }
                        assert!(worst < 1e-9, "{direction:?} k1 {k1} theta {theta_deg}: {worst} px");
                    }
                }
            }
        }
    }

    #[test]
    fn folding_distortion_is_rejected() {
        let cam = Intrinsics { k1: -2.0, ..Intrinsics::pinhole(6144, 7.0, 35.0, Direction::Ccw) };
        assert!(cam.validate().is_err());
    }
}
