//! Where the camera is at each scan line: world <- camera as a rigid
//! transform of the (fractional) line index.
//!
//! # Why an interface
//! A line-scan image is a sweep: every scan line has its own camera pose.
//! Today's survey moves the camera along one straight block axis with its
//! pose fixed in the section and the chainage linear in the line,
//! `c(k) = c0 + step k` ([`BlockLinear`]); a trajectory with a lever arm and
//! boresight will be another [`LinePoses`]. The pixel mapping keeps its fast
//! path (one section point per sensor pixel for the whole image) when the
//! poses are [`BlockLinear`].
//!
//! # The camera frame
//! Origin at the projection centre; `+x` the optical axis, `+y` the
//! direction of growing ray angle in the scan plane (the optical axis turned
//! by +90 degrees counter-clockwise in the section), `+z = x cross y`. With
//! the section's `(right, up)` the scan plane, `+z` points toward
//! *decreasing* chainage. A pixel's ray in the camera frame is
//! [`ray_in_camera`]: `(cos d, sin d, 0)` with `d` its offset angle.
//!
//! # Example
//! ```
//! use tunnelrecon_camera::line_poses::{ray_in_camera, BlockLinear, LinePoses};
//! use tunnelrecon_camera::{Direction, Intrinsics, SensorPose};
//! use tunnelrecon_geometry::{BlockFrame, SensorFrame};
//! let poses = BlockLinear {
//!     world_from_block: BlockFrame::new([0.0; 3], [1.0, 0.0, 0.0], 0.0).unwrap(),
//!     sensor_frame: SensorFrame::centred_on([0.0, 0.0]),
//!     pose: SensorPose { x_s_m: 0.0, y_s_m: 1.0, theta_rad: std::f64::consts::FRAC_PI_2 },
//!     chainage_start_m: 10.0,
//!     line_step_m: 0.002,
//!     lines: 0.0..1000.0,
//! };
//! let cam = Intrinsics::pinhole(768, 56.0, 35.0, Direction::Ccw);
//! let at = poses.world_from_camera(500.0);
//! // line 500 is at chainage 11 m, the camera 1 m up, looking up
//! assert!((at.translation.vector.x - 11.0).abs() < 1e-12 && (at.translation.vector.z - 1.0).abs() < 1e-12);
//! let up = at.rotation * ray_in_camera(&cam, cam.principal_point_px);
//! assert!((up.z - 1.0).abs() < 1e-12);
//! ```

use crate::model::{Intrinsics, SensorPose};
use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};
use std::ops::Range;
use tunnelrecon_geometry::{BlockFrame, SensorFrame, P3};

/// Camera poses along an image, one per (fractional) scan line.
pub trait LinePoses: Send + Sync {
    /// The scan lines the poses are defined for (fractional; an open end is infinite).
    fn lines(&self) -> Range<f64>;
    /// World <- camera at scan line `line` (see the module's camera frame).
    fn world_from_camera(&self, line: f64) -> Isometry3<f64>;
    /// The straight, linear-in-chainage poses, when these are: lets the
    /// pixel mapping use its fast path.
    fn as_block_linear(&self) -> Option<&BlockLinear> {
        None
    }
    /// Whether the poses are smooth along the lines (a vehicle's
    /// trajectory): the pixel mapping may then cast every few lines and
    /// interpolate between, checking the interpolation against the cast.
    fn smooth(&self) -> bool {
        false
    }
    /// The (fractional) lines, increasing, at which smooth poses change
    /// their rate (a trajectory's rows, a lines table's rows): between two
    /// of them the poses are one linear piece, and the keyed pixel mapping
    /// puts its key lines there. Empty for poses without such pieces.
    fn knots(&self) -> Vec<f64> {
        Vec::new()
    }
}

/// Today's poses: a camera fixed in the section of one straight block,
/// moving along its axis by `line_step_m` per scan line.
#[derive(Debug, Clone, PartialEq)]
pub struct BlockLinear {
    /// the block's straight axis and section directions
    pub world_from_block: BlockFrame,
    /// the sensor frame (block section coordinates about the representative centre)
    pub sensor_frame: SensorFrame,
    /// the camera's pose in the sensor frame
    pub pose: SensorPose,
    /// chainage of scan line 0 (m)
    pub chainage_start_m: f64,
    /// along-track step per scan line (m)
    pub line_step_m: f64,
    /// the image's scan lines (`0.0..f64::INFINITY` when the width is not known)
    pub lines: Range<f64>,
}

impl BlockLinear {
    /// Chainage of scan line `k`: `c0 + step k`.
    pub fn chainage_of_line(&self, k: f64) -> f64 {
        self.chainage_start_m + self.line_step_m * k
    }
    /// The (fractional) scan line at chainage `c_m`.
    pub fn line_of_chainage(&self, c_m: f64) -> f64 {
        (c_m - self.chainage_start_m) / self.line_step_m
    }
    /// The projection centre in block coordinates `(x, c, y)` at line `k`.
    pub fn camera_in_block(&self, k: f64) -> P3 {
        let p = self.sensor_frame.block_from_sensor([self.pose.x_s_m, self.pose.y_s_m]);
        [p[0], self.chainage_of_line(k), p[1]]
    }
}

impl LinePoses for BlockLinear {
    fn lines(&self) -> Range<f64> {
        self.lines.clone()
    }
    fn world_from_camera(&self, line: f64) -> Isometry3<f64> {
        let f = &self.world_from_block;
        let (s, c) = self.pose.theta_rad.sin_cos();
        let (r, u, a) = (Vector3::from(f.right), Vector3::from(f.up), Vector3::from(f.axis));
        let x = r * c + u * s;
        let y = u * c - r * s;
        let rot = Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[x, y, -a]));
        let t = Vector3::from(f.world_from_block(self.camera_in_block(line)));
        Isometry3::from_parts(Translation3::from(t), UnitQuaternion::from_rotation_matrix(&rot))
    }
    fn as_block_linear(&self) -> Option<&BlockLinear> {
        Some(self)
    }
}

/// The unit ray of pixel `i` in the camera frame: `(cos d, sin d, 0)`, `d`
/// the pixel's offset angle from the optical axis.
pub fn ray_in_camera(cam: &Intrinsics, i: f64) -> Vector3<f64> {
    let (s, c) = cam.offset_angle(i).sin_cos();
    Vector3::new(c, s, 0.0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::Direction;
    use proptest::prelude::*;
    use tunnelrecon_geometry::Ellipse;

    proptest! {
        /// The isometry sends each pixel's ray to the section ray of the
        /// 2-D model: same origin, same direction, same hit.
        #[test]
        fn world_from_camera_is_the_section_model(x in -2.0..2.0f64, y in -2.0..2.0f64, theta in -3.2..3.2f64,
                k in 0.0..20_000.0f64, i in -0.5..767.5f64) {
            let e = Ellipse::new(0.02, -0.01, 5.113, 5.168, -0.001).unwrap();
            let poses = BlockLinear {
                world_from_block: BlockFrame::new([350_100.0, 4_800_200.0, 512.0], [0.8, 0.6, 0.02], 0.0).unwrap(),
                sensor_frame: SensorFrame::centred_on([e.x0_m, e.y0_m]),
                pose: SensorPose { x_s_m: x, y_s_m: y, theta_rad: theta },
                chainage_start_m: 3.0,
                line_step_m: 0.002,
                lines: 0.0..f64::INFINITY,
            };
            let cam = Intrinsics { k1: 0.01, ..Intrinsics::pinhole(768, 56.0, 35.0, Direction::Cw) };
            let iso = poses.world_from_camera(k);
            let f = &poses.world_from_block;
            let b = cam.beta(&poses.pose, i);
            let want = [0, 1, 2].map(|q| f.right[q] * b.cos() + f.up[q] * b.sin());
            let got = iso.rotation * ray_in_camera(&cam, i);
            prop_assert!((0..3).all(|q| (got[q] - want[q]).abs() < 1e-12), "{got:?} vs {want:?}");
            let o = f.world_from_block(poses.camera_in_block(k));
            prop_assert!((0..3).all(|q| (iso.translation.vector[q] - o[q]).abs() < 1e-9));
            // camera z is backward along the axis; the frame is a rotation
            let z = iso.rotation * Vector3::z();
            prop_assert!((z + Vector3::from(f.axis)).norm() < 1e-12);
            // the line <-> chainage maps are inverse
            prop_assert!((poses.line_of_chainage(poses.chainage_of_line(k)) - k).abs() < 1e-6);
        }
    }
}
