//! The block frame of SPEC.md.
//!
//! Per block a straight tunnel axis. Chainage `c` runs along the axis
//! (metres). Section coordinates `(x, y)`: `y` up (world up made orthogonal
//! to the axis), `x` horizontal, positive to the right when looking toward
//! increasing chainage, so `right = axis x up`. The local 3D output frame is
//! `(x, c, y)` = (right, forward, up), right-handed.
//!
//! World coordinates are UTM-sized (E 350000, N 4800000): every transform
//! subtracts the frame origin first, in f64, so section coordinates keep
//! sub-micrometre precision.
//!
//! # Frames (named `a_from_b`, as rerun does: `p_a = a_from_b(p_b)`)
//! - world: the survey's coordinates (UTM-sized).
//! - block: `(x, c, y)` of one straight block ([`BlockFrame`]); its section
//!   coordinates are `(x, y)`.
//! - sensor: block section coordinates moved so that the block's
//!   representative profile centre is the origin ([`SensorFrame`]); the
//!   calibrated poses and targets live there (SPEC.md).
//!
//! [`BlockFrame`] is today's [`crate::alignment::Alignment`]: see
//! [`crate::alignment`] for the interface a curved axis will implement.

use crate::profile::ProfileModel;
use crate::v3::{add, cross, dot, normalize, scale, sub};
use crate::{GeometryError, P2, P3};
use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

/// A straight-axis frame: origin on the axis, unit axis, right and up.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BlockFrame {
    /// a world point on the axis where chainage = `chainage_at_origin_m`
    pub origin_world: P3,
    /// unit axis direction (toward increasing chainage)
    pub axis: P3,
    /// unit right vector (horizontal)
    pub right: P3,
    /// unit up vector (world +Z made orthogonal to the axis)
    pub up: P3,
    /// chainage of `origin_world` (m)
    pub chainage_at_origin_m: f64,
}

impl BlockFrame {
    /// Frame from an axis point and direction.
    ///
    /// # Errors
    /// A zero or vertical axis direction.
    pub fn new(origin_world: P3, axis_dir: P3, chainage_at_origin_m: f64) -> Result<Self, GeometryError> {
        let axis =
            normalize(axis_dir).ok_or_else(|| GeometryError::Degenerate { reason: "zero axis direction".into() })?;
        let z = [0.0, 0.0, 1.0];
        let up_raw = sub(z, scale(axis, dot(z, axis)));
        let up = normalize(up_raw)
            .filter(|_| dot(z, axis).abs() < 0.999)
            .ok_or_else(|| GeometryError::Degenerate { reason: "tunnel axis is (nearly) vertical".into() })?;
        let right = cross(axis, up);
        Ok(BlockFrame { origin_world, axis, right, up, chainage_at_origin_m })
    }

    /// World point to block coordinates `(x, c, y)`: right, chainage, up.
    pub fn block_from_world(&self, p: P3) -> P3 {
        let d = sub(p, self.origin_world);
        [dot(d, self.right), self.chainage_at_origin_m + dot(d, self.axis), dot(d, self.up)]
    }

    /// Block coordinates `(x, c, y)` to world.
    pub fn world_from_block(&self, l: P3) -> P3 {
        let p = add(self.origin_world, scale(self.right, l[0]));
        let p = add(p, scale(self.axis, l[1] - self.chainage_at_origin_m));
        add(p, scale(self.up, l[2]))
    }

    /// Chainage of a world point.
    pub fn chainage(&self, p: P3) -> f64 {
        self.chainage_at_origin_m + dot(sub(p, self.origin_world), self.axis)
    }

    /// The same axis with the origin moved to chainage `c` (on the axis).
    pub fn with_origin_at(&self, c: f64) -> Self {
        BlockFrame { origin_world: self.world_from_block([0.0, c, 0.0]), chainage_at_origin_m: c, ..*self }
    }

    /// The rigid transform world <- block as an isometry, for composing
    /// with camera poses (a block point `(x, c, y)` maps to world).
    pub fn world_from_block_isometry(&self) -> Isometry3<f64> {
        let r = Matrix3::from_columns(&[Vector3::from(self.right), Vector3::from(self.axis), Vector3::from(self.up)]);
        let rot = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r));
        let c = self.chainage_at_origin_m;
        let t = Vector3::from(self.origin_world) - rot * Vector3::new(0.0, c, 0.0);
        Isometry3::from_parts(Translation3::from(t), rot)
    }
}

/// The sensor frame of a block: section coordinates relative to the
/// representative profile centre (SPEC.md), where calibrated poses and
/// targets live. A pure translation of the block's section coordinates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorFrame {
    /// the sensor frame's origin in block section coordinates `(x, y)` (m)
    pub origin_in_block_m: P2,
}

impl SensorFrame {
    /// The sensor frame centred on `centre_in_block_m` (a profile centre).
    pub fn centred_on(centre_in_block_m: P2) -> Self {
        SensorFrame { origin_in_block_m: centre_in_block_m }
    }
    /// Block section point to sensor coordinates.
    pub fn sensor_from_block(&self, p: P2) -> P2 {
        [p[0] - self.origin_in_block_m[0], p[1] - self.origin_in_block_m[1]]
    }
    /// Sensor point to block section coordinates.
    pub fn block_from_sensor(&self, q: P2) -> P2 {
        [q[0] + self.origin_in_block_m[0], q[1] + self.origin_in_block_m[1]]
    }
    /// A block-frame profile seen in the sensor frame.
    pub fn profile_in_sensor(&self, profile: &ProfileModel) -> ProfileModel {
        profile.translated([-self.origin_in_block_m[0], -self.origin_in_block_m[1]])
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    #[test]
    fn right_handed_and_round_trip_at_utm_scale() {
        let f = BlockFrame::new([350_100.0, 4_800_200.0, 512.0], [300.0, 100.0, 3.0], 0.0).unwrap();
        assert!((dot(cross(f.right, f.axis), f.up) - 1.0).abs() < 1e-12);
        assert!(f.right[2].abs() < 1e-15, "right is horizontal");
        let p = [350_123.456_789, 4_800_210.987_654, 515.321];
        let q = f.world_from_block(f.block_from_world(p));
        for k in 0..3 {
            assert!((p[k] - q[k]).abs() < 1e-9);
        }
        // looking north, right is east
        let n = BlockFrame::new([0.0; 3], [0.0, 1.0, 0.0], 0.0).unwrap();
        assert!((n.right[0] - 1.0).abs() < 1e-15);
        assert!(BlockFrame::new([0.0; 3], [0.0, 0.0, 1.0], 0.0).is_err());
    }

    fn frame() -> impl Strategy<Value = BlockFrame> {
        (-1.0..1.0f64, -1.0..1.0f64, -0.3..0.3f64, -50.0..50.0f64, -20.0..20.0f64)
            .prop_filter("a horizontal-ish axis", |(x, y, _, _, _)| x.hypot(*y) > 0.1)
            .prop_map(|(x, y, z, c0, dz)| {
                BlockFrame::new([350_100.0 + c0, 4_800_200.0 - c0, 512.0 + dz], [x, y, z], c0).unwrap()
            })
    }

    proptest! {
        #[test]
        fn world_block_world_round_trips(f in frame(), x in -8.0..8.0f64, c in -30.0..30.0f64, y in -8.0..8.0f64) {
            let w = f.world_from_block([x, c, y]);
            let l = f.block_from_world(w);
            prop_assert!((l[0] - x).abs() < 1e-8 && (l[1] - c).abs() < 1e-8 && (l[2] - y).abs() < 1e-8);
            // the isometry is the same map
            let wi = f.world_from_block_isometry() * nalgebra::Point3::new(x, c, y);
            prop_assert!((0..3).all(|k| (wi[k] - w[k]).abs() < 1e-8), "{:?} vs {:?}", wi, w);
            // the sensor frame is a translation there and back, exactly
            let sf = SensorFrame::centred_on([0.02, -0.31]);
            let q = sf.block_from_sensor(sf.sensor_from_block([x, y]));
            prop_assert!((q[0] - x).abs() < 1e-14 && (q[1] - y).abs() < 1e-14);
        }
    }
}
