//! The ellipse of a tunnel cross-section.
//!
//! Parametric form (the paper's eq. 2):
//! `x(t) = x0 + a cos t cos phi - b sin t sin phi`,
//! `y(t) = y0 + a cos t sin phi + b sin t cos phi`.
//!
//! # Convention (SPEC.md)
//! `a` is the semi-axis within 45 degrees of horizontal and `phi` lies in
//! `(-pi/4, pi/4]`; `a` may be shorter than `b` (the paper's tunnel has
//! a = 5.113 m, b = 5.168 m). [`Ellipse::normalized`] brings any description
//! of the same curve into this form.

use crate::{GeometryError, P2};
use serde::{Deserialize, Serialize};
use std::f64::consts::{FRAC_PI_2, FRAC_PI_4, PI};

/// The nodes of 5-point Gauss-Legendre quadrature on `[-1, 1]` (what
/// [`Ellipse::arc_length`] integrates with; shared with the tie stage's
/// tabulated arc lengths).
pub const GAUSS_LEGENDRE_5_NODES: [f64; 5] =
    [0.0, -0.538_469_310_105_683_1, 0.538_469_310_105_683_1, -0.906_179_845_938_664, 0.906_179_845_938_664];
/// The weights of [`GAUSS_LEGENDRE_5_NODES`].
pub const GAUSS_LEGENDRE_5_WEIGHTS: [f64; 5] = [
    0.568_888_888_888_888_9,
    0.478_628_670_499_366_5,
    0.478_628_670_499_366_5,
    0.236_926_885_056_189_1,
    0.236_926_885_056_189_1,
];

/// An ellipse in section coordinates (metres, radians).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Ellipse {
    /// centre x (m)
    pub x0_m: f64,
    /// centre y (m)
    pub y0_m: f64,
    /// semi-axis along direction `phi` (m)
    pub a_m: f64,
    /// semi-axis perpendicular to it (m)
    pub b_m: f64,
    /// rotation of the `a` axis from +x, counter-clockwise (rad)
    pub phi_rad: f64,
}

impl Ellipse {
    /// A new ellipse, normalized to the SPEC.md convention.
    ///
    /// # Errors
    /// Non-positive or non-finite semi-axes.
    pub fn new(x0_m: f64, y0_m: f64, a_m: f64, b_m: f64, phi_rad: f64) -> Result<Self, GeometryError> {
        for (name, v) in [("a_m", a_m), ("b_m", b_m)] {
            if !(v > 0.0 && v.is_finite()) {
                return Err(GeometryError::InvalidParameter {
                    name,
                    value: v,
                    expected: "a positive, finite semi-axis",
                });
            }
        }
        if !(x0_m.is_finite() && y0_m.is_finite() && phi_rad.is_finite()) {
            return Err(GeometryError::InvalidParameter {
                name: "centre/phi",
                value: f64::NAN,
                expected: "finite values",
            });
        }
        Ok(Ellipse { x0_m, y0_m, a_m, b_m, phi_rad }.normalized())
    }

    /// A circle.
    pub fn circle(x0_m: f64, y0_m: f64, r_m: f64) -> Result<Self, GeometryError> {
        Self::new(x0_m, y0_m, r_m, r_m, 0.0)
    }

    /// The same curve with `phi` in `(-pi/4, pi/4]`, swapping the semi-axes
    /// for each quarter turn.
    pub fn normalized(self) -> Self {
        self.normalized_with_swap().0
    }

    /// [`Ellipse::normalized`], also telling whether `a` and `b` were swapped.
    pub fn normalized_with_swap(self) -> (Self, bool) {
        let mut swapped = false;
        let mut phi = self.phi_rad.rem_euclid(PI); // [0, pi)
        let (mut a, mut b) = (self.a_m, self.b_m);
        if phi > FRAC_PI_4 && phi <= 3.0 * FRAC_PI_4 {
            phi -= FRAC_PI_2;
            std::mem::swap(&mut a, &mut b);
            swapped = true;
        } else if phi > 3.0 * FRAC_PI_4 {
            phi -= PI;
        }
        (Ellipse { x0_m: self.x0_m, y0_m: self.y0_m, a_m: a, b_m: b, phi_rad: phi }, swapped)
    }

    /// Centre (m).
    pub fn centre(&self) -> P2 {
        [self.x0_m, self.y0_m]
    }

    /// The point at parametric angle `t` (eq. 2).
    pub fn point_at(&self, t: f64) -> P2 {
        let (s, c) = self.phi_rad.sin_cos();
        let (u, v) = (self.a_m * t.cos(), self.b_m * t.sin());
        [self.x0_m + u * c - v * s, self.y0_m + u * s + v * c]
    }

    /// Point into the ellipse's own frame (centre at origin, `a` along +u).
    pub fn to_local(&self, p: P2) -> P2 {
        let (s, c) = self.phi_rad.sin_cos();
        let (dx, dy) = (p[0] - self.x0_m, p[1] - self.y0_m);
        [dx * c + dy * s, -dx * s + dy * c]
    }

    /// Local-frame vector back to section coordinates (no translation).
    pub fn rotate_from_local(&self, v: P2) -> P2 {
        let (s, c) = self.phi_rad.sin_cos();
        [v[0] * c - v[1] * s, v[0] * s + v[1] * c]
    }

    /// Radius of the ellipse from its centre at polar angle `alpha`
    /// (measured from +x), the paper's eq. 8 generalised to a rotated ellipse.
    pub fn radius_at_polar(&self, alpha_rad: f64) -> f64 {
        let (s, c) = (alpha_rad - self.phi_rad).sin_cos();
        self.a_m * self.b_m / ((self.b_m * c).powi(2) + (self.a_m * s).powi(2)).sqrt()
    }

    /// The paper's radial error of one point (percent): `|r_point - r_ellipse(alpha)| / r_ellipse(alpha) * 100`.
    pub fn radial_error_pct(&self, p: P2) -> f64 {
        let (dx, dy) = (p[0] - self.x0_m, p[1] - self.y0_m);
        let r = dx.hypot(dy);
        let re = self.radius_at_polar(dy.atan2(dx));
        (r - re).abs() / re * 100.0
    }

    /// Algebraic value `(u/a)^2 + (v/b)^2 - 1` of a point (negative inside).
    pub fn implicit(&self, p: P2) -> f64 {
        let [u, v] = self.to_local(p);
        (u / self.a_m).powi(2) + (v / self.b_m).powi(2) - 1.0
    }

    /// Conic coefficients `[A, B, C, D, E, F]` of `A x^2 + B xy + C y^2 + D x + E y + F = 0`.
    pub fn to_conic(&self) -> [f64; 6] {
        let (s, c) = self.phi_rad.sin_cos();
        let (ia, ib) = (1.0 / (self.a_m * self.a_m), 1.0 / (self.b_m * self.b_m));
        let qa = c * c * ia + s * s * ib;
        let qb = 2.0 * c * s * (ia - ib);
        let qc = s * s * ia + c * c * ib;
        let (x0, y0) = (self.x0_m, self.y0_m);
        let d = -2.0 * qa * x0 - qb * y0;
        let e = -qb * x0 - 2.0 * qc * y0;
        let f = qa * x0 * x0 + qb * x0 * y0 + qc * y0 * y0 - 1.0;
        [qa, qb, qc, d, e, f]
    }

    /// The ellipse of a conic, if the conic is a real ellipse.
    ///
    /// # Errors
    /// [`GeometryError::Degenerate`] for a hyperbola, parabola, imaginary or
    /// degenerate conic.
    pub fn from_conic(k: [f64; 6]) -> Result<Self, GeometryError> {
        let [a, b, c, d, e, f] = k;
        let det = 4.0 * a * c - b * b;
        let scale = a.abs().max(b.abs()).max(c.abs());
        if !(det > 1e-14 * scale * scale) || !det.is_finite() {
            return Err(GeometryError::Degenerate { reason: "the conic is not an ellipse".into() });
        }
        let x0 = (b * e - 2.0 * c * d) / det;
        let y0 = (b * d - 2.0 * a * e) / det;
        let f0 = a * x0 * x0 + b * x0 * y0 + c * y0 * y0 + d * x0 + e * y0 + f;
        // eigen-decomposition of [[a, b/2], [b/2, c]]
        let phi = 0.5 * b.atan2(a - c);
        let (s, co) = phi.sin_cos();
        let l1 = a * co * co + b * co * s + c * s * s;
        let l2 = a * s * s - b * co * s + c * co * co;
        let (r1, r2) = (-f0 / l1, -f0 / l2);
        if !(r1 > 0.0 && r2 > 0.0) || !r1.is_finite() || !r2.is_finite() {
            return Err(GeometryError::Degenerate { reason: "the conic is an imaginary ellipse".into() });
        }
        Ellipse::new(x0, y0, r1.sqrt(), r2.sqrt(), phi)
    }

    /// Outward unit normal at parametric angle `t`, in section coordinates.
    pub fn normal_at(&self, t: f64) -> P2 {
        let n = [t.cos() / self.a_m, t.sin() / self.b_m];
        let l = n[0].hypot(n[1]);
        self.rotate_from_local([n[0] / l, n[1] / l])
    }

    /// Parametric angle of the foot point: the point of the ellipse closest to `p`.
    pub fn param_of(&self, p: P2) -> f64 {
        let f = crate::distance::foot_point(self, p);
        (f.local[1] / self.b_m).atan2(f.local[0] / self.a_m)
    }

    /// Parametric angle of the point of the ellipse seen from the centre in
    /// the direction of `p` (not the foot point).
    pub fn param_toward(&self, p: P2) -> f64 {
        let [u, v] = self.to_local(p);
        (v / self.b_m).atan2(u / self.a_m)
    }

    /// Arc length between parametric angles `t0 <= t1` (m), by composite
    /// Gauss-Legendre quadrature (exact to ~1e-12 m for tunnel-sized ellipses).
    pub fn arc_length(&self, t0: f64, t1: f64) -> f64 {
        if t1 < t0 {
            return -self.arc_length(t1, t0);
        }
        // 5-point Gauss-Legendre on pieces of at most pi/32.
        const X: [f64; 5] = GAUSS_LEGENDRE_5_NODES;
        const W: [f64; 5] = GAUSS_LEGENDRE_5_WEIGHTS;
        let pieces = (((t1 - t0) / (PI / 32.0)).ceil() as usize).max(1);
        let h = (t1 - t0) / pieces as f64;
        let mut total = 0.0;
        for k in 0..pieces {
            let mid = t0 + (k as f64 + 0.5) * h;
            for (x, w) in X.iter().zip(W) {
                let t = mid + 0.5 * h * x;
                total += w * (self.a_m * t.sin()).hypot(self.b_m * t.cos());
            }
        }
        total * 0.5 * h
    }

    /// Parametric angle reached after arc length `s_m` from `t0` (s may be negative).
    pub fn param_at_arc(&self, t0: f64, s_m: f64) -> f64 {
        let mean_r = 0.5 * (self.a_m + self.b_m);
        let mut t = t0 + s_m / mean_r;
        for _ in 0..50 {
            let f = self.arc_length(t0, t) - s_m;
            let speed = (self.a_m * t.sin()).hypot(self.b_m * t.cos());
            let step = f / speed;
            t -= step;
            if step.abs() < 1e-15 {
                break;
            }
        }
        t
    }

    /// Intersection of the ray `origin + s*dir` (s > 0) with the ellipse: the
    /// smallest positive `s`, if any. `dir` need not be unit length.
    pub fn intersect_ray(&self, origin: P2, dir: P2) -> Option<f64> {
        let o = self.to_local(origin);
        let d = {
            let (s, c) = self.phi_rad.sin_cos();
            [dir[0] * c + dir[1] * s, -dir[0] * s + dir[1] * c]
        };
        let (ia, ib) = (1.0 / self.a_m, 1.0 / self.b_m);
        let (ou, ov, du, dv) = (o[0] * ia, o[1] * ib, d[0] * ia, d[1] * ib);
        let qa = du * du + dv * dv;
        let qb = 2.0 * (ou * du + ov * dv);
        let qc = ou * ou + ov * ov - 1.0;
        if qa <= 0.0 {
            return None;
        }
        let disc = qb * qb - 4.0 * qa * qc;
        if disc < 0.0 {
            return None;
        }
        let sq = disc.sqrt();
        // numerically stable roots
        let q = -0.5 * (qb + qb.signum() * sq);
        let (mut s0, mut s1) = if q != 0.0 { (q / qa, qc / q) } else { (-qb / (2.0 * qa), -qb / (2.0 * qa)) };
        if s0 > s1 {
            std::mem::swap(&mut s0, &mut s1);
        }
        if s0 > 0.0 {
            Some(s0)
        } else if s1 > 0.0 {
            Some(s1)
        } else {
            None
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn convention_puts_a_within_45_degrees_of_horizontal() {
        let e = Ellipse::new(1.0, 2.0, 3.0, 5.0, 1.2).unwrap();
        assert!(e.phi_rad > -FRAC_PI_4 && e.phi_rad <= FRAC_PI_4);
        assert!((e.a_m - 5.0).abs() < 1e-15 && (e.b_m - 3.0).abs() < 1e-15);
        assert!((e.phi_rad - (1.2 - FRAC_PI_2)).abs() < 1e-12);
        // the curve is unchanged: a point of the original lies on the normalized one
        let orig = Ellipse { x0_m: 1.0, y0_m: 2.0, a_m: 3.0, b_m: 5.0, phi_rad: 1.2 };
        for k in 0..16 {
            let p = orig.point_at(k as f64 * 0.4);
            assert!(e.implicit(p).abs() < 1e-12);
        }
    }

    #[test]
    fn conic_round_trip() {
        let e = Ellipse::new(350_000.0 - 349_990.0, 3.0, 5.113, 5.168, -0.2).unwrap();
        let back = Ellipse::from_conic(e.to_conic()).unwrap();
        for (x, y) in
            [(e.x0_m, back.x0_m), (e.y0_m, back.y0_m), (e.a_m, back.a_m), (e.b_m, back.b_m), (e.phi_rad, back.phi_rad)]
        {
            assert!((x - y).abs() < 1e-9, "{x} vs {y}");
        }
        assert!(Ellipse::from_conic([1.0, 0.0, -1.0, 0.0, 0.0, -1.0]).is_err());
    }

    #[test]
    fn arc_length_of_circle_and_ellipse() {
        let c = Ellipse::circle(0.0, 0.0, 2.0).unwrap();
        assert!((c.arc_length(0.0, 2.0 * PI) - 4.0 * PI).abs() < 1e-12);
        // Ramanujan II is accurate to ~1e-10 relative for this eccentricity
        let e = Ellipse::new(0.0, 0.0, 5.113, 5.168, 0.0).unwrap();
        let h = ((e.a_m - e.b_m) / (e.a_m + e.b_m)).powi(2);
        let ram = PI * (e.a_m + e.b_m) * (1.0 + 3.0 * h / (10.0 + (4.0 - 3.0 * h).sqrt()));
        assert!((e.arc_length(0.0, 2.0 * PI) - ram).abs() < 1e-9);
        let t = e.param_at_arc(0.3, 7.5);
        assert!((e.arc_length(0.3, t) - 7.5).abs() < 1e-10);
    }

    #[test]
    fn ray_from_inside_hits_once_forward() {
        let e = Ellipse::new(0.0, 0.0, 5.0, 4.0, 0.1).unwrap();
        let o = [1.0, 0.5];
        for k in 0..64 {
            let ang = k as f64 * 2.0 * PI / 64.0;
            let d = [ang.cos(), ang.sin()];
            let s = e.intersect_ray(o, d).unwrap();
            let p = [o[0] + s * d[0], o[1] + s * d[1]];
            assert!(e.implicit(p).abs() < 1e-12);
        }
        assert!(e.intersect_ray([10.0, 0.0], [1.0, 0.0]).is_none());
    }
}
