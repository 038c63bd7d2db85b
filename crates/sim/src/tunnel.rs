//! The true tunnel geometry.

use serde::Serialize;
use std::f64::consts::PI;

/// The true cross-section at one chainage: an ellipse in section
/// coordinates (x right, y up, origin on the true axis).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct TrueSection {
    /// chainage (m)
    pub chainage_m: f64,
    /// horizontal semi-axis (m)
    pub a_m: f64,
    /// vertical semi-axis (m)
    pub b_m: f64,
    /// rotation (rad)
    pub phi_rad: f64,
    /// centre x (m)
    pub x0_m: f64,
    /// centre y (m)
    pub y0_m: f64,
    /// the centre in world coordinates
    pub center_world: [f64; 3],
}

/// A straight tunnel with an elliptical lining.
#[derive(Debug, Clone, Serialize)]
pub struct TrueTunnel {
    /// world position of chainage 0 on the axis
    pub origin_world: [f64; 3],
    /// azimuth of the axis, counter-clockwise from east (rad)
    pub azimuth_rad: f64,
    /// slope of the axis (rad, positive climbing)
    pub slope_rad: f64,
    /// mean horizontal semi-axis (m)
    pub a_m: f64,
    /// mean vertical semi-axis (m)
    pub b_m: f64,
    /// rotation of the ellipse (rad)
    pub phi_rad: f64,
    /// amplitude of the drift of a and b along the tunnel (m)
    pub drift_m: f64,
    /// wavelength of the drift (m)
    pub drift_wavelength_m: f64,
    /// length (m)
    pub length_m: f64,
    /// road level, section y (m)
    pub road_y_m: f64,
}

impl TrueTunnel {
    /// Unit vectors (axis, right, up) of the true frame.
    pub fn basis(&self) -> ([f64; 3], [f64; 3], [f64; 3]) {
        let (sa, ca) = self.azimuth_rad.sin_cos();
        let (ss, cs) = self.slope_rad.sin_cos();
        let axis = [ca * cs, sa * cs, ss];
        // up: +Z made orthogonal to the axis, i.e. tilted back by the slope
        let up = [-ca * ss, -sa * ss, cs];
        // right = axis x up
        let right =
            [axis[1] * up[2] - axis[2] * up[1], axis[2] * up[0] - axis[0] * up[2], axis[0] * up[1] - axis[1] * up[0]];
        (axis, right, up)
    }

    /// Section coordinates `(x, c, y)` to world.
    pub fn to_world(&self, x: f64, c: f64, y: f64) -> [f64; 3] {
        let (a, r, u) = self.basis();
        [0, 1, 2].map(|k| self.origin_world[k] + a[k] * c + r[k] * x + u[k] * y)
    }

    /// The true section at chainage `c`.
    pub fn section(&self, c: f64) -> TrueSection {
        let w = 2.0 * PI * c / self.drift_wavelength_m;
        let a = self.a_m + self.drift_m * w.sin();
        let b = self.b_m + self.drift_m * (0.7 * w).cos();
        TrueSection {
            chainage_m: c,
            a_m: a,
            b_m: b,
            phi_rad: self.phi_rad,
            x0_m: 0.0,
            y0_m: 0.0,
            center_world: self.to_world(0.0, c, 0.0),
        }
    }

    /// Point of the lining at parametric angle `t` and chainage `c`, and the
    /// outward unit normal there, in section coordinates.
    pub fn lining_point(&self, c: f64, t: f64) -> ([f64; 2], [f64; 2]) {
        let s = self.section(c);
        let (sp, cp) = s.phi_rad.sin_cos();
        let (u, v) = (s.a_m * t.cos(), s.b_m * t.sin());
        let p = [s.x0_m + u * cp - v * sp, s.y0_m + u * sp + v * cp];
        let (nu, nv) = (t.cos() / s.a_m, t.sin() / s.b_m);
        let l = nu.hypot(nv);
        ([p[0], p[1]], [(nu * cp - nv * sp) / l, (nu * sp + nv * cp) / l])
    }

    /// Half-width of the lining at height `y` (section coordinates), by
    /// solving the unrotated ellipse; used to place the road and kerbs.
    pub fn half_width_at(&self, c: f64, y: f64) -> f64 {
        let s = self.section(c);
        let q = 1.0 - ((y - s.y0_m) / s.b_m).powi(2);
        s.a_m * q.max(0.0).sqrt()
    }
}
