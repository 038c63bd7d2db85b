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

use crate::v3::{add, cross, dot, normalize, scale, sub};
use crate::{GeometryError, P3};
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

    /// World point to `(x, c, y)`: right, chainage, up.
    pub fn world_to_local(&self, p: P3) -> P3 {
        let d = sub(p, self.origin_world);
        [dot(d, self.right), self.chainage_at_origin_m + dot(d, self.axis), dot(d, self.up)]
    }

    /// `(x, c, y)` to world.
    pub fn local_to_world(&self, l: P3) -> P3 {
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
        BlockFrame { origin_world: self.local_to_world([0.0, c, 0.0]), chainage_at_origin_m: c, ..*self }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn right_handed_and_round_trip_at_utm_scale() {
        let f = BlockFrame::new([350_100.0, 4_800_200.0, 512.0], [300.0, 100.0, 3.0], 0.0).unwrap();
        assert!((dot(cross(f.right, f.axis), f.up) - 1.0).abs() < 1e-12);
        assert!(f.right[2].abs() < 1e-15, "right is horizontal");
        let p = [350_123.456_789, 4_800_210.987_654, 515.321];
        let q = f.local_to_world(f.world_to_local(p));
        for k in 0..3 {
            assert!((p[k] - q[k]).abs() < 1e-9);
        }
        // looking north, right is east
        let n = BlockFrame::new([0.0; 3], [0.0, 1.0, 0.0], 0.0).unwrap();
        assert!((n.right[0] - 1.0).abs() < 1e-15);
        assert!(BlockFrame::new([0.0; 3], [0.0, 0.0, 1.0], 0.0).is_err());
    }
}
