//! Orthogonal (Euclidean) distance from a point to an ellipse.
//!
//! # Algorithm
//! D. Eberly, "Distance from a Point to an Ellipse, an Ellipsoid, or a
//! Hyperellipsoid", Geometric Tools (2013, rev. 2020),
//! <https://www.geometrictools.com/Documentation/DistancePointEllipseEllipsoid.pdf>.
//! The point is reflected into the first quadrant of the ellipse's own frame
//! with the longer axis first; the foot point then solves a monotone, convex
//! scalar equation `G(s) = 0` on a known bracket. Eberly bisects; we take
//! safeguarded Newton steps inside the same bracket, which keeps the
//! robustness (no loss of a root near the axes or the centre) and converges
//! in a handful of steps.

use crate::{Ellipse, P2};

/// The closest point of an ellipse to a query point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Foot {
    /// signed distance (m): positive outside, negative inside
    pub signed_distance_m: f64,
    /// the closest point on the ellipse, section coordinates
    pub point: P2,
    /// the same point in the ellipse's local frame (u along `a`)
    pub local: P2,
    /// outward unit normal of the ellipse at the foot, section coordinates
    pub normal: P2,
}

/// Foot point of `e` closest to `p` and the signed distance.
pub fn foot_point(e: &Ellipse, p: P2) -> Foot {
    FootSolver::new(e).foot(p)
}

/// Foot points of many query points against one ellipse: the rotation and
/// the evolute bound are computed once.
#[derive(Debug, Clone, Copy)]
pub struct FootSolver {
    e: Ellipse,
    sphi: f64,
    cphi: f64,
    /// Newton fast path allowed (semi-axis ratio below 1.5)
    fast: bool,
    /// squared radius of a circle holding the evolute
    evolute_r2: f64,
    /// `|a^2 - b^2|^(2/3)`, the evolute's astroid constant
    evolute_k: f64,
}

impl FootSolver {
    /// Prepare for ellipse `e`.
    pub fn new(e: &Ellipse) -> Self {
        let (sphi, cphi) = e.phi_rad.sin_cos();
        let (a, b) = (e.a_m, e.b_m);
        let fast = a.max(b) <= 1.5 * a.min(b);
        let c2 = (a * a - b * b).abs();
        let r = 1.1 * c2 / a.min(b) + 1e-12 * a.max(b);
        FootSolver { e: *e, sphi, cphi, fast, evolute_r2: r * r, evolute_k: 1.1 * c2.powf(2.0 / 3.0) + 1e-12 * a * a }
    }

    /// The foot point of `p`.
    pub fn foot(&self, p: P2) -> Foot {
        let e = &self.e;
        let (s, c) = (self.sphi, self.cphi);
        let (dx, dy) = (p[0] - e.x0_m, p[1] - e.y0_m);
        let q = [dx * c + dy * s, -dx * s + dy * c];
        let (a, b) = (e.a_m, e.b_m);
        let f = (q[0] / a).powi(2) + (q[1] / b).powi(2) - 1.0;
        let fast = self.fast && self.outside_evolute(q);
        let (fu, fv) = match fast.then(|| newton(a, b, q)).flatten() {
            Some(x) => x,
            None => {
                // longer axis first
                let swapped = b > a;
                let (e0, e1, y0, y1) =
                    if swapped { (b, a, q[1].abs(), q[0].abs()) } else { (a, b, q[0].abs(), q[1].abs()) };
                let (x0, x1) = first_quadrant(e0, e1, y0, y1);
                let (fu, fv) = if swapped { (x1, x0) } else { (x0, x1) };
                (fu.copysign(q[0]), fv.copysign(q[1]))
            }
        };
        let dist = ((q[0] - fu).powi(2) + (q[1] - fv).powi(2)).sqrt();
        let n = [fu / (a * a), fv / (b * b)];
        let l = (n[0] * n[0] + n[1] * n[1]).sqrt();
        let nl = [n[0] / l, n[1] / l];
        Foot {
            signed_distance_m: if f < 0.0 { -dist } else { dist },
            point: [e.x0_m + fu * c - fv * s, e.y0_m + fu * s + fv * c],
            local: [fu, fv],
            normal: [nl[0] * c - nl[1] * s, nl[0] * s + nl[1] * c],
        }
    }

    fn outside_evolute(&self, q: P2) -> bool {
        if q[0] * q[0] + q[1] * q[1] > self.evolute_r2 {
            return true;
        }
        let (a, b) = (self.e.a_m, self.e.b_m);
        (a * q[0].abs()).powf(2.0 / 3.0) + (b * q[1].abs()).powf(2.0 / 3.0) > self.evolute_k
    }
}

/// Fast path for the common case of a tunnel slice: a mildly eccentric
/// ellipse (semi-axis ratio below 1.5) and a point outside its evolute (the
/// astroid `(a|u|)^(2/3) + (b|v|)^(2/3) = |a^2 - b^2|^(2/3)`). Outside the
/// evolute exactly two normals of the ellipse pass through the point, so the
/// squared distance along the curve has one minimum and one maximum: the
/// minimum that Newton's method finds from the radial projection (checked by
/// the second derivative) is the global one. It converges in 2-4 steps.
/// Points inside the evolute, or a step that does not settle, go to Eberly's
/// bracketed root.
fn newton(a: f64, b: f64, q: P2) -> Option<(f64, f64)> {
    let (u, v) = (q[0], q[1]);
    let d = b * b - a * a;
    let mut t = (v / b).atan2(u / a);
    for _ in 0..12 {
        let (s, c) = t.sin_cos();
        let g = d * s * c + a * u * s - b * v * c;
        let gp = d * (c * c - s * s) + a * u * c + b * v * s;
        if !(gp > 0.0) {
            return None;
        }
        let step = g / gp;
        t -= step;
        if step.abs() < 1e-14 {
            let (s, c) = t.sin_cos();
            return Some((a * c, b * s));
        }
    }
    None
}

/// Signed orthogonal distance (m), positive outside.
pub fn signed_distance(e: &Ellipse, p: P2) -> f64 {
    foot_point(e, p).signed_distance_m
}

/// Closest point for `e0 >= e1 > 0`, `y0, y1 >= 0`.
///
/// Coordinates within 1e-15 of an axis (relative) are put on it, where the
/// axis formulas are exact; the error is O(1e-15 m).
fn first_quadrant(e0: f64, e1: f64, y0: f64, y1: f64) -> (f64, f64) {
    let y0 = if y0 <= 1e-15 * e0 { 0.0 } else { y0 };
    let y1 = if y1 <= 1e-15 * e1 { 0.0 } else { y1 };
    if y1 > 0.0 {
        if y0 > 0.0 {
            let z0 = y0 / e0;
            let z1 = y1 / e1;
            let g = z0 * z0 + z1 * z1 - 1.0;
            if g != 0.0 {
                let r0 = (e0 / e1) * (e0 / e1);
                let (t, d0) = root(r0, z0, z1, g);
                (r0 * y0 / d0, y1 / t)
            } else {
                (y0, y1)
            }
        } else {
            (0.0, e1)
        }
    } else {
        let numer0 = e0 * y0;
        let denom0 = e0 * e0 - e1 * e1;
        if numer0 < denom0 {
            let xde0 = numer0 / denom0;
            (e0 * xde0, e1 * (1.0 - xde0 * xde0).max(0.0).sqrt())
        } else {
            (e0, 0.0)
        }
    }
}

/// Root of `G(s) = (r0 z0/(s+r0))^2 + (z1/(s+1))^2 - 1` in Eberly's bracket,
/// solved for `t = s + 1` so that `t` keeps its relative precision when the
/// point is near the major axis (there the root is `t = O(z1)`).
/// Returns `(t, t - 1 + r0)`, the two denominators of the foot point.
fn root(r0: f64, z0: f64, z1: f64, g: f64) -> (f64, f64) {
    let n0 = r0 * z0;
    let rm1 = r0 - 1.0;
    let mut t0 = z1;
    let mut t1 = if g < 0.0 { 1.0 } else { n0.hypot(z1) };
    let gf = |t: f64| {
        let d0 = t + rm1;
        let (a, b) = (n0 / d0, z1 / t);
        (a * a + b * b - 1.0, -2.0 * (a * a / d0 + b * b / t))
    };
    let mut t = 0.5 * (t0 + t1);
    for _ in 0..200 {
        let (gv, dg) = gf(t);
        if gv == 0.0 {
            break;
        }
        if gv > 0.0 {
            t0 = t;
        } else {
            t1 = t;
        }
        let newton = t - gv / dg;
        let next = if newton > t0 && newton < t1 && dg < 0.0 { newton } else { 0.5 * (t0 + t1) };
        let done = (next - t).abs() <= 4.0 * f64::EPSILON * t.abs() || t1 - t0 <= 4.0 * f64::EPSILON * t.abs();
        t = next;
        if done {
            break;
        }
    }
    (t, t + rm1)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Rng;
    use std::f64::consts::PI;

    /// Brute force: dense sampling of the parametric curve, then golden-section
    /// refinement around the best sample.
    fn brute(e: &Ellipse, p: P2) -> f64 {
        let n = 20_000;
        let d2 = |t: f64| {
            let q = e.point_at(t);
            (q[0] - p[0]).powi(2) + (q[1] - p[1]).powi(2)
        };
        let mut best = (f64::INFINITY, 0.0);
        for k in 0..n {
            let t = 2.0 * PI * k as f64 / n as f64;
            let d = d2(t);
            if d < best.0 {
                best = (d, t);
            }
        }
        let h = 2.0 * PI / n as f64;
        let (mut lo, mut hi) = (best.1 - h, best.1 + h);
        let gr = (5f64.sqrt() - 1.0) / 2.0;
        for _ in 0..200 {
            let m1 = hi - gr * (hi - lo);
            let m2 = lo + gr * (hi - lo);
            if d2(m1) < d2(m2) {
                hi = m2
            } else {
                lo = m1
            }
        }
        d2(0.5 * (lo + hi)).sqrt()
    }

    #[test]
    fn matches_brute_force_on_thousands_of_points() {
        let mut rng = Rng::new(7);
        let mut worst: f64 = 0.0;
        for i in 0..3000 {
            let a = rng.uniform(0.5, 8.0);
            let b = rng.uniform(0.5, 8.0);
            let e = Ellipse::new(rng.uniform(-3.0, 3.0), rng.uniform(-3.0, 3.0), a, b, rng.uniform(-3.0, 3.0)).unwrap();
            let p = match i % 5 {
                // near the centre
                0 => {
                    let c = e.centre();
                    [c[0] + rng.uniform(-1e-3, 1e-3), c[1] + rng.uniform(-1e-3, 1e-3)]
                }
                // on an axis (inside and outside)
                1 => {
                    let r = rng.uniform(0.0, 2.0 * a.max(b));
                    let ax = if rng.uniform(0.0, 1.0) < 0.5 { 0.0 } else { PI / 2.0 };
                    let v = e.rotate_from_local([r * ax.cos(), r * ax.sin()]);
                    [e.x0_m + v[0], e.y0_m + v[1]]
                }
                // a hair off the major axis, inside (the hard case)
                3 => {
                    let (major, minor) = if a >= b { (0.0, PI / 2.0) } else { (PI / 2.0, 0.0) };
                    let r = rng.uniform(0.0, a.max(b));
                    let off = 10f64.powf(rng.uniform(-14.0, -4.0));
                    let v =
                        e.rotate_from_local([r * major.cos() + off * minor.cos(), r * major.sin() + off * minor.sin()]);
                    [e.x0_m + v[0], e.y0_m + v[1]]
                }
                // close to the curve
                2 => {
                    let q = e.point_at(rng.uniform(0.0, 2.0 * PI));
                    [q[0] + rng.uniform(-0.01, 0.01), q[1] + rng.uniform(-0.01, 0.01)]
                }
                _ => [rng.uniform(-12.0, 12.0), rng.uniform(-12.0, 12.0)],
            };
            let f = foot_point(&e, p);
            let bf = brute(&e, p);
            let err = (f.signed_distance_m.abs() - bf).abs();
            worst = worst.max(err);
            assert!(err < 1e-9, "case {i}: eberly {} brute {bf} for {e:?} {p:?}", f.signed_distance_m);
            assert!(e.implicit(f.point).abs() < 1e-9, "foot not on the curve");
            assert_eq!(f.signed_distance_m < 0.0, e.implicit(p) < 0.0 && f.signed_distance_m != 0.0);
        }
        assert!(worst < 1e-9);
    }

    #[test]
    fn tunnel_sized_ellipses_match_brute_force_everywhere() {
        // the Newton fast path: near-circular ellipses, points near the lining,
        // anywhere inside (road, clutter, near the evolute) and outside
        let mut rng = Rng::new(99);
        for i in 0..6000 {
            let a = rng.uniform(3.0, 8.0);
            let b = a * rng.uniform(0.7, 1.45);
            let e = Ellipse::new(rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 1.0), a, b, rng.uniform(-0.7, 0.7)).unwrap();
            let q = e.point_at(rng.uniform(0.0, 2.0 * PI));
            let r = a.max(b);
            let p = match i % 3 {
                0 => [q[0] + rng.uniform(-1.5, 1.5), q[1] + rng.uniform(-1.5, 1.5)],
                1 => [e.x0_m + rng.uniform(-r, r), e.y0_m + rng.uniform(-r, r)],
                _ => {
                    let s = 1.2 * (a * a - b * b).abs() / a.min(b);
                    [e.x0_m + rng.uniform(-s, s), e.y0_m + rng.uniform(-s, s)]
                }
            };
            let f = foot_point(&e, p);
            assert!((f.signed_distance_m.abs() - brute(&e, p)).abs() < 1e-9, "{e:?} {p:?}");
            assert!(e.implicit(f.point).abs() < 1e-12);
        }
    }

    #[test]
    fn circle_distance_is_radial() {
        let e = Ellipse::circle(1.0, -2.0, 3.0).unwrap();
        let d = signed_distance(&e, [1.0 + 5.0, -2.0]);
        assert!((d - 2.0).abs() < 1e-14);
        let d = signed_distance(&e, [1.0, -2.0 + 1.0]);
        assert!((d + 2.0).abs() < 1e-14);
    }
}
