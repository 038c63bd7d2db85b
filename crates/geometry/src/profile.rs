//! The profile interface: what every cross-section model offers the later
//! stages (calibration, pixel mapping, unrolling).
//!
//! The ellipse is the first model. Polycentric/horseshoe and measured
//! (LiDAR polyline) profiles implement the same trait.

use crate::distance::foot_point;
use crate::{Ellipse, P2};

/// A closed cross-section curve in section coordinates `(x, y)` (metres).
///
/// The curve is parametrised by a monotone counter-clockwise parameter `u`
/// (for the ellipse: the parametric angle, radians); arc length is measured
/// along the curve in metres.
pub trait Profile: Send + Sync {
    /// Signed orthogonal distance (m), positive outside.
    fn signed_distance(&self, p: P2) -> f64;
    /// Whether `p` is strictly inside.
    fn contains(&self, p: P2) -> bool {
        self.signed_distance(p) < 0.0
    }
    /// First intersection `origin + s*dir`, `s > 0`, with the curve.
    fn intersect_ray(&self, origin: P2, dir: P2) -> Option<f64>;
    /// Outward unit normal at a point of the curve (the gradient direction
    /// of its implicit function there), for analytic derivatives of ray hits.
    fn normal_at(&self, p: P2) -> P2;
    /// Curve parameter of the point of the curve closest to `p`.
    fn param_of(&self, p: P2) -> f64;
    /// The curve point at parameter `u`.
    fn point_at_param(&self, u: f64) -> P2;
    /// Arc length from `u0` to `u1` (m; negative when `u1 < u0`).
    fn arc_length(&self, u0: f64, u1: f64) -> f64;
    /// Parameter reached after arc length `s_m` from `u0`.
    fn param_at_arc(&self, u0: f64, s_m: f64) -> f64;
}

impl Profile for Ellipse {
    fn signed_distance(&self, p: P2) -> f64 {
        foot_point(self, p).signed_distance_m
    }
    fn intersect_ray(&self, origin: P2, dir: P2) -> Option<f64> {
        Ellipse::intersect_ray(self, origin, dir)
    }
    fn normal_at(&self, p: P2) -> P2 {
        let [u, v] = self.to_local(p);
        let n = [u / (self.a_m * self.a_m), v / (self.b_m * self.b_m)];
        let l = n[0].hypot(n[1]);
        self.rotate_from_local([n[0] / l, n[1] / l])
    }
    fn param_of(&self, p: P2) -> f64 {
        let f = foot_point(self, p);
        (f.local[1] / self.b_m).atan2(f.local[0] / self.a_m)
    }
    fn point_at_param(&self, u: f64) -> P2 {
        self.point_at(u)
    }
    fn arc_length(&self, u0: f64, u1: f64) -> f64 {
        Ellipse::arc_length(self, u0, u1)
    }
    fn param_at_arc(&self, u0: f64, s_m: f64) -> f64 {
        Ellipse::param_at_arc(self, u0, s_m)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn ellipse_through_the_trait() {
        let e = Ellipse::new(0.0, 1.0, 5.113, 5.168, 0.0).unwrap();
        let p: &dyn Profile = &e;
        assert!(p.contains([0.0, 1.0]));
        let s = p.intersect_ray([0.0, 1.0], [0.0, 1.0]).unwrap();
        assert!((s - 5.168).abs() < 1e-12);
        let u = p.param_of([0.0, 20.0]);
        assert!((u - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
        let q = p.point_at_param(p.param_at_arc(0.0, 2.0));
        assert!(p.signed_distance(q).abs() < 1e-12);
    }
}
