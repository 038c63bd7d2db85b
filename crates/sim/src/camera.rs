//! The simulator's own line-scan camera (SPEC.md's model, written apart
//! from the pipeline's): a 1D pinhole in the section plane with radial
//! distortion, swept along the axis.
//!
//! `beta(i) = theta + s atan(u)`, `u_d = (i - u0) p / f`,
//! `u_d = u (1 + k1 u^2 + k2 u^4)`, `s = +1` (ccw) or `-1` (cw).

use serde::{Deserialize, Serialize};

/// Intrinsics of a line-scan camera.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TrueCamera {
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
    /// ray angle grows with the pixel index
    pub ccw: bool,
}

/// A camera's pose in the section: position relative to the lining's
/// centre and optical-axis angle (counter-clockwise from +x).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct TruePose {
    /// sensor x (m)
    pub x_s_m: f64,
    /// sensor y (m)
    pub y_s_m: f64,
    /// optical axis angle (rad)
    pub theta_rad: f64,
}

impl TrueCamera {
    fn sign(&self) -> f64 {
        if self.ccw {
            1.0
        } else {
            -1.0
        }
    }

    /// Undistorted normalized coordinate of a (fractional) pixel.
    pub fn u_of_pixel(&self, i: f64) -> f64 {
        let ud = (i - self.principal_point_px) * self.pixel_pitch_um * 1e-3 / self.focal_length_mm;
        if self.k1 == 0.0 && self.k2 == 0.0 {
            return ud;
        }
        // Newton on u (1 + k1 u^2 + k2 u^4) = ud from u = ud
        let mut u = ud;
        for _ in 0..50 {
            let u2 = u * u;
            let f = u * (1.0 + self.k1 * u2 + self.k2 * u2 * u2) - ud;
            let df = 1.0 + 3.0 * self.k1 * u2 + 5.0 * self.k2 * u2 * u2;
            let step = f / df;
            u -= step;
            if step.abs() < 1e-17 {
                break;
            }
        }
        u
    }

    /// Ray angle of a (fractional) pixel for a pose (rad).
    pub fn beta(&self, pose: &TruePose, i: f64) -> f64 {
        pose.theta_rad + self.sign() * self.u_of_pixel(i).atan()
    }

    /// Fractional pixel whose ray has angle `beta`, if in front of the camera.
    pub fn pixel_of_beta(&self, pose: &TruePose, beta: f64) -> Option<f64> {
        let mut d = self.sign() * (beta - pose.theta_rad);
        d = (d + std::f64::consts::PI).rem_euclid(2.0 * std::f64::consts::PI) - std::f64::consts::PI;
        if d.abs() >= std::f64::consts::FRAC_PI_2 {
            return None;
        }
        let u = d.tan();
        let u2 = u * u;
        let ud = u * (1.0 + self.k1 * u2 + self.k2 * u2 * u2);
        Some(self.principal_point_px + ud * self.focal_length_mm / (self.pixel_pitch_um * 1e-3))
    }

    /// Full view angle between the outer edges of pixel 0 and pixel n (rad).
    pub fn view_angle(&self) -> f64 {
        (self.u_of_pixel(self.pixels as f64 - 0.5).atan() - self.u_of_pixel(-0.5).atan()).abs()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn pixel_angle_round_trip_with_distortion_both_directions() {
        for ccw in [true, false] {
            let cam = TrueCamera {
                pixels: 6144,
                pixel_pitch_um: 7.0,
                focal_length_mm: 35.0,
                principal_point_px: 3071.5,
                k1: 0.03,
                k2: -0.004,
                ccw,
            };
            let pose = TruePose { x_s_m: -1.5, y_s_m: 1.0, theta_rad: 2.7 };
            for i in [0.0, 0.5, 100.25, 3071.5, 6000.0, 6143.0] {
                let b = cam.beta(&pose, i);
                assert!((cam.pixel_of_beta(&pose, b).unwrap() - i).abs() < 1e-8);
            }
            // the paper's lens: 63.1 degrees for 6144 x 7 um at 35 mm
            let plain = TrueCamera { k1: 0.0, k2: 0.0, ..cam };
            assert!((plain.view_angle().to_degrees() - 63.1).abs() < 0.05);
        }
    }
}
