//! The true centre line of a curved tunnel, closed-form and written apart
//! from `tunnelrecon_geometry::curved` (which it checks).
//!
//! # Model
//! In plan, a circular curve of radius `horizontal_radius_m` (positive:
//! turning left, counter-clockwise seen from above) starting at the
//! tunnel's `origin_world` with heading `azimuth_rad`; in elevation, a
//! parabolic vertical curve: the grade (rise per horizontal metre) is
//! `tan(slope_rad)` at chainage 0 and changes by `1 / vertical_radius_m`
//! per horizontal metre (negative: a crest). With `h` the horizontal arc
//! length and `g(h) = g0 + h / Rv`:
//!
//! ```text
//! heading  psi(h) = azimuth + h / Rh
//! plan     (x, y)(h) = origin + Rh (sin psi - sin azimuth, cos azimuth - cos psi)
//! height   z(h) = origin_z + g0 h + h^2 / (2 Rv)
//! chainage c(h) = integral_0^h sqrt(1 + g^2) = Rv (F(g(h)) - F(g0)),
//!          F(u) = (u sqrt(1 + u^2) + asinh u) / 2
//! ```
//!
//! so the chainage is the exact 3-D arc length; its inverse is Newton's
//! (`dc/dh = sqrt(1 + g^2)`). The section frame at a chainage: `axis` the
//! unit tangent, `right` horizontal (`(sin psi, -cos psi, 0)`), `up = right
//! x axis` — the straight tunnel's convention (`TrueTunnel::basis`).

use serde::{Deserialize, Serialize};

/// A horizontal circular curve and a parabolic vertical curve (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Curve {
    /// radius of the horizontal curve (m); positive turns left (counter-clockwise from above)
    pub horizontal_radius_m: f64,
    /// radius of the vertical curve (m): the grade changes by its inverse per
    /// horizontal metre; positive a sag (the grade grows), negative a crest
    pub vertical_radius_m: f64,
}

fn f_arc(u: f64) -> f64 {
    0.5 * (u * (1.0 + u * u).sqrt() + u.asinh())
}

impl Curve {
    /// The 3-D arc length from chainage 0 to horizontal arc `h` (m), grade `g0` at 0.
    fn chainage_of_h(&self, g0: f64, h: f64) -> f64 {
        let rv = self.vertical_radius_m;
        rv * (f_arc(g0 + h / rv) - f_arc(g0))
    }

    /// The horizontal arc length at chainage `c` (Newton).
    fn h_of_chainage(&self, g0: f64, c: f64) -> f64 {
        let mut h = c / (1.0 + g0 * g0).sqrt();
        for _ in 0..30 {
            let g = g0 + h / self.vertical_radius_m;
            let step = (self.chainage_of_h(g0, h) - c) / (1.0 + g * g).sqrt();
            h -= step;
            if step.abs() < 1e-12 * (1.0 + c.abs()) {
                break;
            }
        }
        h
    }

    /// The centre-line point and the unit (axis, right, up) at chainage `c`,
    /// for a tunnel starting at `origin` with heading `azimuth_rad` and grade
    /// `tan(slope_rad)` there.
    pub fn at(&self, origin: [f64; 3], azimuth_rad: f64, slope_rad: f64, c: f64) -> CurvePoint {
        let g0 = slope_rad.tan();
        let h = self.h_of_chainage(g0, c);
        let rh = self.horizontal_radius_m;
        let psi = azimuth_rad + h / rh;
        let (s0, c0) = azimuth_rad.sin_cos();
        let (sp, cp) = psi.sin_cos();
        let g = g0 + h / self.vertical_radius_m;
        let k = (1.0 + g * g).sqrt();
        let point = [
            origin[0] + rh * (sp - s0),
            origin[1] + rh * (c0 - cp),
            origin[2] + g0 * h + h * h / (2.0 * self.vertical_radius_m),
        ];
        CurvePoint {
            point,
            axis: [cp / k, sp / k, g / k],
            right: [sp, -cp, 0.0],
            up: [-g * cp / k, -g * sp / k, 1.0 / k],
            curvature_per_m: 1.0 / rh.abs(),
        }
    }
}

/// A point of the true centre line and its section frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CurvePoint {
    /// on the centre line (world)
    pub point: [f64; 3],
    /// unit tangent, toward increasing chainage
    pub axis: [f64; 3],
    /// unit right (horizontal)
    pub right: [f64; 3],
    /// unit up
    pub up: [f64; 3],
    /// plan curvature 1/Rh (1/m), for the closest-point iteration
    pub curvature_per_m: f64,
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
        a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
    }

    #[test]
    fn chainage_is_the_3d_arc_length_and_the_frame_is_orthonormal() {
        let c = Curve { horizontal_radius_m: -300.0, vertical_radius_m: -5000.0 };
        let (o, az, sl) = ([350_000.0, 4_800_000.0, 500.0], 0.7, 0.02f64.atan());
        // brute force: 200 000 chords over 200 m
        let n = 200_000;
        let mut len = 0.0;
        let mut prev = c.at(o, az, sl, 0.0).point;
        let mut h_prev = 0.0;
        for i in 1..=n {
            // walk in horizontal arc h, then compare the chords' sum with the chainage
            let h = 196.0 * i as f64 / n as f64;
            let rh = c.horizontal_radius_m;
            let psi = az + h / rh;
            let g0 = sl.tan();
            let p = [
                o[0] + rh * (psi.sin() - az.sin()),
                o[1] + rh * (az.cos() - psi.cos()),
                o[2] + g0 * h + h * h / (2.0 * c.vertical_radius_m),
            ];
            len += ((p[0] - prev[0]).powi(2) + (p[1] - prev[1]).powi(2) + (p[2] - prev[2]).powi(2)).sqrt();
            prev = p;
            h_prev = h;
        }
        let chainage = c.chainage_of_h(sl.tan(), h_prev);
        assert!((chainage - len).abs() < 1e-6, "{chainage} vs {len}");
        let at = c.at(o, az, sl, chainage);
        assert!(((0..3).map(|k| (at.point[k] - prev[k]).powi(2)).sum::<f64>()).sqrt() < 1e-9);
        for ch in [0.0, 50.0, 137.5] {
            let f = c.at(o, az, sl, ch);
            for (u, v) in [(f.axis, f.right), (f.axis, f.up), (f.right, f.up)] {
                assert!(dot(u, v).abs() < 1e-12);
            }
            for u in [f.axis, f.right, f.up] {
                assert!((dot(u, u) - 1.0).abs() < 1e-12);
            }
            // right-handed as the straight tunnel: right x axis = up
            let r = f.right;
            let a = f.axis;
            let x = [r[1] * a[2] - r[2] * a[1], r[2] * a[0] - r[0] * a[2], r[0] * a[1] - r[1] * a[0]];
            assert!((dot(x, f.up) - 1.0).abs() < 1e-12);
            // the tangent is the derivative of the point
            let (p0, p1) = (c.at(o, az, sl, ch - 1e-2).point, c.at(o, az, sl, ch + 1e-2).point);
            let d = [0, 1, 2].map(|k| (p1[k] - p0[k]) / 2e-2);
            assert!((0..3).all(|k| (d[k] - f.axis[k]).abs() < 1e-6), "{d:?} vs {:?}", f.axis);
        }
    }
}
