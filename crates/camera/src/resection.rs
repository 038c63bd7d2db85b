//! Closed-form 2D resection (the Snellius-Pothenot problem): the position
//! of a point from the directions in which it sees three known points.
//!
//! # Algorithm
//! Two circles: the points that see the chord AB under the directed angle
//! `g_ab = beta_B - beta_A` lie on one circle through A and B (inscribed
//! angle theorem; the directed angle modulo pi fixes the whole circle), and
//! likewise for BC. Both pass through B; the sought point is their other
//! intersection, the mirror image of B in the line of the two centres. This
//! is equivalent to Tienstra's formula and, like every resection, fails on
//! the "danger circle" through A, B and C (then the two circles coincide).
//! With known intrinsics the directed angles between the rays of three
//! target pixels do not depend on the optical-axis angle, so this gives the
//! sensor position with no search; the axis angle follows from any ray.

use tunnelrecon_geometry::P2;

/// Centre of the circle through `a` and `b` on which the directed angle
/// from (P -> a) to (P -> b) is `g` (mod pi).
fn centre(a: P2, b: P2, g: f64) -> Option<P2> {
    let (s, c) = g.sin_cos();
    if s.abs() < 1e-9 {
        return None;
    }
    let m = [0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1])];
    let h = [0.5 * (b[0] - a[0]), 0.5 * (b[1] - a[1])];
    // the centre sees the half chord under the angle g: offset along the
    // left normal of a -> b by |h| cot g
    let k = c / s;
    Some([m[0] - k * h[1], m[1] + k * h[0]])
}

/// The point that sees `a`, `b`, `c` in the directions `beta_a`, `beta_b`,
/// `beta_c` (rad, any common origin); `None` on the danger circle or for
/// collinear configurations.
pub fn resect(a: P2, b: P2, c: P2, beta_a: f64, beta_b: f64, beta_c: f64) -> Option<P2> {
    let o1 = centre(a, b, beta_b - beta_a)?;
    let o2 = centre(b, c, beta_c - beta_b)?;
    let d = [o2[0] - o1[0], o2[1] - o1[1]];
    let l2 = d[0] * d[0] + d[1] * d[1];
    let scale = (b[0] - a[0]).hypot(b[1] - a[1]).max((c[0] - b[0]).hypot(c[1] - b[1]));
    if l2 < 1e-16 * scale * scale {
        return None;
    }
    // mirror b in the line o1 + t d
    let t = ((b[0] - o1[0]) * d[0] + (b[1] - o1[1]) * d[1]) / l2;
    let f = [o1[0] + t * d[0], o1[1] + t * d[1]];
    let p = [2.0 * f[0] - b[0], 2.0 * f[1] - b[1]];
    // p == b means the circles touch at b only: no solution
    ((p[0] - b[0]).hypot(p[1] - b[1]) > 1e-9 * scale).then_some(p)
}

#[cfg(test)]
mod tests {
    use super::*;
    use tunnelrecon_geometry::rng::Rng;

    #[test]
    fn recovers_random_points_from_their_directions() {
        let mut rng = Rng::new(4);
        let mut solved = 0;
        for _ in 0..10_000 {
            let pts: Vec<P2> = (0..4).map(|_| [rng.uniform(-5.0, 5.0), rng.uniform(-5.0, 5.0)]).collect();
            let (p, a, b, c) = (pts[0], pts[1], pts[2], pts[3]);
            let dir = |q: P2| (q[1] - p[1]).atan2(q[0] - p[0]) + 0.7; // unknown common offset
            let Some(got) = resect(a, b, c, dir(a), dir(b), dir(c)) else { continue };
            // near the danger circle the solution is ill-conditioned: skip those
            let cc = circumcentre(a, b, c);
            let r = (a[0] - cc[0]).hypot(a[1] - cc[1]);
            let near = ((p[0] - cc[0]).hypot(p[1] - cc[1]) - r).abs() < 0.05 * r;
            if !near {
                assert!((got[0] - p[0]).hypot(got[1] - p[1]) < 1e-7, "{p:?} vs {got:?}");
                solved += 1;
            }
        }
        assert!(solved > 8000, "{solved}");
    }

    fn circumcentre(a: P2, b: P2, c: P2) -> P2 {
        let d = 2.0 * (a[0] * (b[1] - c[1]) + b[0] * (c[1] - a[1]) + c[0] * (a[1] - b[1]));
        let (a2, b2, c2) = (a[0] * a[0] + a[1] * a[1], b[0] * b[0] + b[1] * b[1], c[0] * c[0] + c[1] * c[1]);
        [
            (a2 * (b[1] - c[1]) + b2 * (c[1] - a[1]) + c2 * (a[1] - b[1])) / d,
            (a2 * (c[0] - b[0]) + b2 * (a[0] - c[0]) + c2 * (b[0] - a[0])) / d,
        ]
    }
}
