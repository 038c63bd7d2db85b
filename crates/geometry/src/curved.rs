//! A curved tunnel axis: a smooth 3-D centre line through given points,
//! chainage as its 3-D arc length, sections normal to it.
//!
//! # Model
//! The points `Q_0 .. Q_n` (world, in order along the tunnel; e.g. section
//! centres every few metres, or the rows of an alignment file) are
//! interpolated by a cubic spline per coordinate in the cumulative chord
//! length `u`, with parabolic run-out ends (the second derivative of the
//! first and last segments equals that of their neighbours), so that a
//! circular arc or a helix keeps its curvature up to its ends instead of
//! straightening there as a natural spline does. Chainage is the spline's
//! arc length (5-point Gauss-Legendre per segment, Newton for its
//! inverse) from `chainage_start_m` at `Q_0`.
//!
//! The section frame at a chainage: `tangent` the unit derivative, `right`
//! horizontal (`tangent x z`, normalised), `up = right x tangent` (tilted
//! with the grade), as [`crate::BlockFrame`] for a straight axis. A world
//! point's station is its closest point on the centre line (Newton on
//! `(S(u) - p) . S'(u) = 0` in the segments near it); points beyond
//! `max_offset_m` from the axis, or whose foot would lie before the first
//! or after the last point, have none.
//!
//! # Algorithm
//! Cubic spline interpolation: C. de Boor, *A Practical Guide to Splines*
//! (Springer, rev. ed. 2001), ch. IV (the tridiagonal system for the
//! second derivatives; "parabolic run-out" end conditions in e.g. W. H.
//! Press et al., *Numerical Recipes*, 3rd ed., sec. 3.3). Gauss-Legendre
//! nodes and weights: Abramowitz & Stegun, Table 25.4.
//!
//! # Example
//! ```
//! use tunnelrecon_geometry::alignment::{Alignment, Station};
//! use tunnelrecon_geometry::curved::CurvedAlignment;
//! // a horizontal curve of R = 300 m, points every 2 m of arc
//! let r = 300.0;
//! let pts: Vec<[f64; 3]> = (0..=100)
//!     .map(|i| { let t = i as f64 * 2.0 / r; [350_000.0 + r * t.sin(), 4_800_000.0 + r * (1.0 - t.cos()), 500.0] })
//!     .collect();
//! let a = CurvedAlignment::new(&pts, 1000.0, 20.0).unwrap();
//! // the chainage is the arc length: 200 m of curve
//! assert!((a.chainage_end_m() - 1200.0).abs() < 1e-6);
//! let w = a.world_from_station(Station { chainage_m: 1100.0, x_m: 1.5, y_m: 2.0 });
//! let s = a.station_from_world(w).unwrap();
//! assert!((s.chainage_m - 1100.0).abs() < 1e-9 && (s.x_m - 1.5).abs() < 1e-9);
//! ```

use crate::alignment::{Alignment, SectionFrame, Station};
use crate::v3::{add, cross, dot, norm, normalize, scale, sub};
use crate::{GeometryError, P3};
use std::collections::HashMap;

/// The largest turn of the centre line at one given point (deg): a larger
/// one is a kink (or points out of order), not a tunnel's curve.
pub const MAX_TURN_DEG: f64 = 5.0;

/// 5-point Gauss-Legendre on [-1, 1].
const GL_X: [f64; 5] =
    [0.0, -0.538_469_310_105_683, 0.538_469_310_105_683, -0.906_179_845_938_664, 0.906_179_845_938_664];
const GL_W: [f64; 5] =
    [0.568_888_888_888_889, 0.478_628_670_499_366, 0.478_628_670_499_366, 0.236_926_885_056_189, 0.236_926_885_056_189];

/// A smooth 3-D tunnel axis through given points (see the module docs).
#[derive(Debug, Clone)]
pub struct CurvedAlignment {
    /// `Q_0` (world): every other coordinate is relative to it
    origin_world: P3,
    /// the points relative to `origin_world`
    q: Vec<P3>,
    /// cumulative chord length at each point (the spline parameter)
    u: Vec<f64>,
    /// second derivatives of the spline at each point, per coordinate
    m: Vec<P3>,
    /// arc length at each point from `Q_0`
    s: Vec<f64>,
    chainage_start_m: f64,
    max_offset_m: f64,
    /// segments near each cell of a horizontal grid (for the closest point)
    grid: HashMap<(i64, i64), Vec<usize>>,
    cell_m: f64,
}

impl CurvedAlignment {
    /// The centre line through `points_world` (in order along the tunnel),
    /// chainage `chainage_start_m` at the first; stations are found for
    /// world points within `max_offset_m` of it.
    ///
    /// # Errors
    /// Fewer than 2 points, a non-finite coordinate, a repeated point, a
    /// turn over [`MAX_TURN_DEG`] at a point (each naming the point's
    /// index), a vertical tangent, or a non-positive `max_offset_m`.
    pub fn new(points_world: &[P3], chainage_start_m: f64, max_offset_m: f64) -> Result<Self, GeometryError> {
        let n = points_world.len();
        if n < 2 {
            return Err(GeometryError::TooFewPoints { n, min: 2 });
        }
        if !(max_offset_m > 0.0 && max_offset_m.is_finite()) {
            return Err(GeometryError::InvalidParameter {
                name: "max_offset_m",
                value: max_offset_m,
                expected: "a positive distance (m)",
            });
        }
        if let Some(index) = points_world.iter().position(|p| !p.iter().all(|v| v.is_finite())) {
            return Err(GeometryError::NonFinite { index });
        }
        let origin_world = points_world[0];
        let q: Vec<P3> = points_world.iter().map(|p| sub(*p, origin_world)).collect();
        let mut u = vec![0.0; n];
        for i in 1..n {
            let h = norm(sub(q[i], q[i - 1]));
            if !(h > 1e-6) {
                return Err(GeometryError::BadVertex {
                    index: i,
                    reason: format!("repeats point {} (within 1 um)", i - 1),
                });
            }
            u[i] = u[i - 1] + h;
        }
        for i in 1..n - 1 {
            let (a, b) = (sub(q[i], q[i - 1]), sub(q[i + 1], q[i]));
            let turn = (dot(a, b) / (norm(a) * norm(b))).clamp(-1.0, 1.0).acos().to_degrees();
            if turn > MAX_TURN_DEG {
                return Err(GeometryError::BadVertex {
                    index: i,
                    reason: format!(
                        "the axis turns by {turn:.1} deg here (at most {MAX_TURN_DEG} deg): a kink, or a point out of order"
                    ),
                });
            }
        }
        let m = second_derivatives(&q, &u);
        let mut a = CurvedAlignment {
            origin_world,
            q,
            u,
            m,
            s: vec![0.0; n],
            chainage_start_m,
            max_offset_m,
            grid: HashMap::new(),
            cell_m: 1.0,
        };
        for j in 0..n - 1 {
            a.s[j + 1] = a.s[j] + a.arc_in_segment(j, a.u[j + 1]);
        }
        for j in 0..n - 1 {
            for t in [a.u[j], 0.5 * (a.u[j] + a.u[j + 1]), a.u[j + 1]] {
                let d = a.derivative(j, t);
                if d[0].hypot(d[1]) <= 1e-9 * norm(d) {
                    return Err(GeometryError::Degenerate { reason: format!("the axis is vertical at point {j}") });
                }
            }
        }
        a.build_grid();
        Ok(a)
    }

    /// The chainage of each given point (the first's plus the 3-D arc length to it).
    pub fn point_chainages_m(&self) -> Vec<f64> {
        self.s.iter().map(|s| self.chainage_start_m + s).collect()
    }

    /// Chainage of the first point.
    pub fn chainage_start_m(&self) -> f64 {
        self.chainage_start_m
    }

    /// Chainage of the last point.
    pub fn chainage_end_m(&self) -> f64 {
        self.chainage_start_m + self.s[self.s.len() - 1]
    }

    /// The centre line's point at `chainage_m` (clamped to the ends).
    pub fn point_at(&self, chainage_m: f64) -> P3 {
        let (j, t) = self.param_of(chainage_m);
        add(self.origin_world, self.value(j, t))
    }

    /// Curvature (1/m) at `chainage_m`: 1/R of a horizontal curve.
    pub fn curvature_at(&self, chainage_m: f64) -> f64 {
        let (j, t) = self.param_of(chainage_m);
        let (d, dd) = (self.derivative(j, t), self.second(j, t));
        norm(cross(d, dd)) / norm(d).powi(3)
    }

    fn coefs(&self, j: usize, t: f64) -> (f64, f64, f64) {
        let h = self.u[j + 1] - self.u[j];
        ((self.u[j + 1] - t) / h, (t - self.u[j]) / h, h)
    }

    fn value(&self, j: usize, t: f64) -> P3 {
        let (a, b, h) = self.coefs(j, t);
        let c = h * h / 6.0;
        [0, 1, 2].map(|k| {
            a * self.q[j][k]
                + b * self.q[j + 1][k]
                + ((a * a * a - a) * self.m[j][k] + (b * b * b - b) * self.m[j + 1][k]) * c
        })
    }

    fn derivative(&self, j: usize, t: f64) -> P3 {
        let (a, b, h) = self.coefs(j, t);
        [0, 1, 2].map(|k| {
            (self.q[j + 1][k] - self.q[j][k]) / h
                + ((1.0 - 3.0 * a * a) * self.m[j][k] + (3.0 * b * b - 1.0) * self.m[j + 1][k]) * h / 6.0
        })
    }

    fn second(&self, j: usize, t: f64) -> P3 {
        let (a, b, _) = self.coefs(j, t);
        [0, 1, 2].map(|k| a * self.m[j][k] + b * self.m[j + 1][k])
    }

    /// Arc length from the start of segment `j` to parameter `t` in it.
    fn arc_in_segment(&self, j: usize, t: f64) -> f64 {
        let (lo, half) = (self.u[j], 0.5 * (t - self.u[j]));
        GL_X.iter().zip(GL_W).map(|(x, w)| w * norm(self.derivative(j, lo + half * (1.0 + x)))).sum::<f64>() * half
    }

    /// Segment and spline parameter at chainage `chainage_m` (clamped).
    fn param_of(&self, chainage_m: f64) -> (usize, f64) {
        let s = (chainage_m - self.chainage_start_m).clamp(0.0, self.s[self.s.len() - 1]);
        let j = self.s.partition_point(|&x| x <= s).clamp(1, self.s.len() - 1) - 1;
        let (s0, s1) = (self.s[j], self.s[j + 1]);
        let mut t = self.u[j] + (self.u[j + 1] - self.u[j]) * (s - s0) / (s1 - s0);
        for _ in 0..8 {
            let f = s0 + self.arc_in_segment(j, t) - s;
            let step = f / norm(self.derivative(j, t));
            t = (t - step).clamp(self.u[j], self.u[j + 1]);
            if step.abs() < 1e-13 * (1.0 + self.u[j + 1]) {
                break;
            }
        }
        (j, t)
    }

    fn frame_at(&self, j: usize, t: f64) -> (P3, P3, P3, P3) {
        let d = self.derivative(j, t);
        let tangent = scale(d, 1.0 / norm(d));
        // horizontal; not vertical by construction
        let right = normalize([tangent[1], -tangent[0], 0.0]).unwrap_or([1.0, 0.0, 0.0]);
        let up = cross(right, tangent);
        (add(self.origin_world, self.value(j, t)), tangent, right, up)
    }

    fn cell(&self, x: f64, y: f64) -> (i64, i64) {
        ((x / self.cell_m).floor() as i64, (y / self.cell_m).floor() as i64)
    }

    fn build_grid(&mut self) {
        let longest = self.u.windows(2).map(|w| w[1] - w[0]).fold(0.0, f64::max);
        self.cell_m = longest.max(self.max_offset_m).max(1.0);
        let mut grid: HashMap<(i64, i64), Vec<usize>> = HashMap::new();
        for j in 0..self.q.len() - 1 {
            // the segment's box (the spline stays within a few mm of its
            // chord at tunnel radii) widened by the reach
            let pad = self.max_offset_m + 0.1 * (self.u[j + 1] - self.u[j]);
            let (a, b) = (self.q[j], self.q[j + 1]);
            let (c0, c1) = (
                self.cell(a[0].min(b[0]) - pad, a[1].min(b[1]) - pad),
                self.cell(a[0].max(b[0]) + pad, a[1].max(b[1]) + pad),
            );
            for cx in c0.0..=c1.0 {
                for cy in c0.1..=c1.1 {
                    grid.entry((cx, cy)).or_default().push(j);
                }
            }
        }
        self.grid = grid;
    }

    /// Distance of local point `p` to the chord of segment `j`.
    fn chord_distance(&self, j: usize, p: P3) -> f64 {
        let (a, b) = (self.q[j], self.q[j + 1]);
        let ab = sub(b, a);
        let f = (dot(sub(p, a), ab) / dot(ab, ab)).clamp(0.0, 1.0);
        norm(sub(p, add(a, scale(ab, f))))
    }

    /// The same centre line with chainage `chainage_start_m` at its first point.
    pub fn with_chainage_start(mut self, chainage_start_m: f64) -> Self {
        self.chainage_start_m = chainage_start_m;
        self
    }

    /// The closest point of segment `j` to local point `p`: (parameter, squared distance).
    fn closest_in_segment(&self, j: usize, p: P3) -> (f64, f64) {
        let (a, b) = (self.q[j], self.q[j + 1]);
        let ab = sub(b, a);
        let f = (dot(sub(p, a), ab) / dot(ab, ab)).clamp(0.0, 1.0);
        let mut t = self.u[j] + f * (self.u[j + 1] - self.u[j]);
        for _ in 0..12 {
            let (r, d, dd) = (sub(self.value(j, t), p), self.derivative(j, t), self.second(j, t));
            let g = dot(r, d);
            let gp = dot(d, d) + dot(r, dd);
            if !(gp > 0.0) {
                break;
            }
            let next = (t - g / gp).clamp(self.u[j], self.u[j + 1]);
            let done = (next - t).abs() < 1e-12 * (1.0 + self.u[j + 1]);
            t = next;
            if done {
                break;
            }
        }
        let r = sub(self.value(j, t), p);
        (t, dot(r, r))
    }
}

/// Second derivatives of the cubic spline through `q` at parameters `u`,
/// parabolic run-out ends (`M_0 = M_1`, `M_n = M_{n-1}`).
fn second_derivatives(q: &[P3], u: &[f64]) -> Vec<P3> {
    let n = q.len() - 1;
    let mut m = vec![[0.0; 3]; n + 1];
    if n < 2 {
        return m;
    }
    let h: Vec<f64> = u.windows(2).map(|w| w[1] - w[0]).collect();
    // unknowns M_1 .. M_{n-1}: sub/diag/super and right-hand sides (Thomas)
    let k = n - 1;
    let mut diag = vec![0.0; k];
    let mut sup = vec![0.0; k];
    let mut sub_ = vec![0.0; k];
    let mut rhs = vec![[0.0; 3]; k];
    for r in 0..k {
        let i = r + 1;
        diag[r] = 2.0 * (h[i - 1] + h[i]);
        if r > 0 {
            sub_[r] = h[i - 1];
        } else {
            diag[r] += h[i - 1]; // M_0 = M_1
        }
        if r + 1 < k {
            sup[r] = h[i];
        } else {
            diag[r] += h[i]; // M_n = M_{n-1}
        }
        rhs[r] = [0, 1, 2].map(|c| 6.0 * ((q[i + 1][c] - q[i][c]) / h[i] - (q[i][c] - q[i - 1][c]) / h[i - 1]));
    }
    for r in 1..k {
        let w = sub_[r] / diag[r - 1];
        diag[r] -= w * sup[r - 1];
        let prev = rhs[r - 1];
        for (c, v) in rhs[r].iter_mut().enumerate() {
            *v -= w * prev[c];
        }
    }
    let mut x = vec![[0.0; 3]; k];
    for r in (0..k).rev() {
        let next = if r + 1 < k { x[r + 1] } else { [0.0; 3] };
        x[r] = [0, 1, 2].map(|c| (rhs[r][c] - sup[r] * next[c]) / diag[r]);
    }
    m[1..n].copy_from_slice(&x);
    m[0] = m[1];
    m[n] = m[n - 1];
    m
}

impl Alignment for CurvedAlignment {
    /// `None` beyond `max_offset_m` of the axis or off its ends.
    fn station_from_world(&self, p: P3) -> Option<Station> {
        let l = sub(p, self.origin_world);
        let cands = self.grid.get(&self.cell(l[0], l[1]))?;
        // the spline stays within 0.1 h of each chord (see `build_grid`):
        // only segments whose chord is that near the nearest chord can hold
        // the closest point, so Newton runs on one or two of them
        let chord: Vec<(usize, f64)> = cands.iter().map(|&j| (j, self.chord_distance(j, l))).collect();
        let h = |j: usize| self.u[j + 1] - self.u[j];
        let &(k, nearest) = chord.iter().min_by(|a, b| a.1.total_cmp(&b.1))?;
        let (j, t, d2) = chord
            .iter()
            .filter(|&&(j, d)| d <= nearest + 0.1 * (h(j) + h(k)) + 1e-9)
            .map(|&(j, _)| {
                let (t, d2) = self.closest_in_segment(j, l);
                (j, t, d2)
            })
            .min_by(|a, b| a.2.total_cmp(&b.2))?;
        if d2 > self.max_offset_m * self.max_offset_m {
            return None;
        }
        let (o, tangent, right, up) = self.frame_at(j, t);
        let r = sub(p, o);
        // a foot clamped at an end of the centre line with the point beyond it
        let along = dot(r, tangent);
        let last = self.q.len() - 2;
        if (j == 0 && t <= self.u[0] && along < -1e-9) || (j == last && t >= self.u[last + 1] && along > 1e-9) {
            return None;
        }
        Some(Station {
            chainage_m: self.chainage_start_m + self.s[j] + self.arc_in_segment(j, t),
            x_m: dot(r, right),
            y_m: dot(r, up),
        })
    }
    fn world_from_station(&self, s: Station) -> P3 {
        let (j, t) = self.param_of(s.chainage_m);
        let (o, _, right, up) = self.frame_at(j, t);
        add(o, add(scale(right, s.x_m), scale(up, s.y_m)))
    }
    fn section_frame(&self, chainage_m: f64) -> SectionFrame {
        let (j, t) = self.param_of(chainage_m);
        let (origin_world, tangent, right, up) = self.frame_at(j, t);
        SectionFrame { origin_world, tangent, right, up }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::alignment::StraightAlignment;
    use proptest::prelude::*;

    const E0: P3 = [350_000.0, 4_800_000.0, 500.0];

    /// A helix: horizontal curve of radius `r`, rising `grade` per metre of
    /// horizontal arc; the point at horizontal arc `a`.
    fn helix(r: f64, grade: f64, a: f64) -> P3 {
        let t = a / r;
        [E0[0] + r * t.sin(), E0[1] + r * (1.0 - t.cos()), E0[2] + grade * a]
    }

    fn helix_alignment(r: f64, grade: f64, spacing: f64, length: f64) -> CurvedAlignment {
        let n = (length / spacing).round() as usize;
        let pts: Vec<P3> = (0..=n).map(|i| helix(r, grade, i as f64 * spacing)).collect();
        CurvedAlignment::new(&pts, 100.0, 15.0).unwrap()
    }

    #[test]
    fn chainage_is_the_3d_arc_length_of_a_helix() {
        // R = 150 m (the tightest of issue 15) with a 3 % grade, points every 5 m
        let (r, g) = (150.0, 0.03);
        let a = helix_alignment(r, g, 5.0, 200.0);
        let k = (1.0 + g * g).sqrt(); // 3-D arc per horizontal metre
        assert!((a.chainage_end_m() - 100.0 - 200.0 * k).abs() < 2e-4, "{}", a.chainage_end_m());
        for h in [0.0, 1.3, 37.0, 100.0, 163.2, 199.0] {
            let truth = helix(r, g, h);
            let s = a.station_from_world(truth).unwrap();
            // 2 mm per 100 m is issue 15's bound; the spline does far better
            assert!((s.chainage_m - 100.0 - h * k).abs() < 1e-4, "at {h}: {}", s.chainage_m);
            assert!(s.x_m.hypot(s.y_m) < 1e-4, "at {h}: off the axis by {} m", s.x_m.hypot(s.y_m));
            // the section is normal to the true tangent (within 0.05 deg; here far less)
            let f = a.section_frame(s.chainage_m);
            let t = h / r;
            let true_tangent = normalize([t.cos(), t.sin(), g]).unwrap();
            let angle = dot(f.tangent, true_tangent).clamp(-1.0, 1.0).acos();
            assert!(angle < 1e-5, "at {h}: {angle:e} rad");
            assert!(f.right[2] == 0.0 && (dot(f.up, f.tangent)).abs() < 1e-12);
            // the curvature: exact inside, the run-out's within a few % at the ends
            let kappa = a.curvature_at(s.chainage_m) * r * k * k;
            let tol = if (5.0..=195.0).contains(&h) { 1e-3 } else { 0.05 };
            assert!((kappa - 1.0).abs() < tol, "at {h}: curvature {kappa} of the true one");
        }
    }

    #[test]
    fn a_point_off_the_axis_has_its_offsets_in_the_normal_section() {
        let (r, g) = (300.0, -0.01);
        let a = helix_alignment(r, g, 2.0, 120.0);
        let k = (1.0 + g * g).sqrt();
        let h = 61.7;
        let t = h / r;
        let o = helix(r, g, h);
        let tangent = normalize([t.cos(), t.sin(), g]).unwrap();
        let right = normalize([tangent[1], -tangent[0], 0.0]).unwrap();
        let up = cross(right, tangent);
        // outside (right of a left-hand curve) and inside of the curve, 1.8 m up
        for x in [4.5, -4.5] {
            let p = add(o, add(scale(right, x), scale(up, 1.8)));
            let s = a.station_from_world(p).unwrap();
            assert!(
                (s.chainage_m - 100.0 - h * k).abs() < 1e-4 && (s.x_m - x).abs() < 1e-4 && (s.y_m - 1.8).abs() < 1e-4
            );
            let back = a.world_from_station(s);
            assert!(norm(sub(back, p)) < 1e-9);
        }
    }

    #[test]
    fn a_straight_axis_gives_the_straight_alignment() {
        let dir = normalize([0.6, 0.8, 0.02]).unwrap();
        let pts: Vec<P3> = (0..=20).map(|i| add(E0, scale(dir, i as f64 * 3.0))).collect();
        let a = CurvedAlignment::new(&pts, 50.0, 10.0).unwrap();
        let b = StraightAlignment::new(E0, dir, 50.0).unwrap();
        for (c, x, y) in [(51.0, 2.0, -1.0), (80.5, -4.0, 3.0), (109.0, 0.0, 0.0)] {
            let st = Station { chainage_m: c, x_m: x, y_m: y };
            let (pa, pb) = (a.world_from_station(st), b.world_from_station(st));
            assert!(norm(sub(pa, pb)) < 1e-9, "{pa:?} vs {pb:?}");
            let sa = a.station_from_world(pb).unwrap();
            assert!((sa.chainage_m - c).abs() < 1e-9 && (sa.x_m - x).abs() < 1e-9 && (sa.y_m - y).abs() < 1e-9);
        }
    }

    #[test]
    fn off_the_ends_or_too_far_is_no_station() {
        let a = helix_alignment(300.0, 0.0, 2.0, 60.0);
        assert!(a.station_from_world(helix(300.0, 0.0, -0.5)).is_none());
        assert!(a.station_from_world(helix(300.0, 0.0, 60.5)).is_none());
        let p = helix(300.0, 0.0, 30.0);
        assert!(a.station_from_world([p[0], p[1], p[2] + 20.0]).is_none());
        assert!(a.station_from_world([p[0] + 1.0e4, p[1], p[2]]).is_none());
    }

    #[test]
    fn bad_points_are_named() {
        let mut pts: Vec<P3> = (0..10).map(|i| helix(300.0, 0.0, i as f64 * 2.0)).collect();
        assert!(matches!(CurvedAlignment::new(&pts[..1], 0.0, 10.0), Err(GeometryError::TooFewPoints { n: 1, .. })));
        pts[4] = pts[3];
        assert!(matches!(CurvedAlignment::new(&pts, 0.0, 10.0), Err(GeometryError::BadVertex { index: 4, .. })));
        pts[4] = helix(300.0, 0.0, 8.0);
        pts[6][1] += 1.0; // a 1 m step across the axis: a kink at 5 and 6
        match CurvedAlignment::new(&pts, 0.0, 10.0) {
            Err(GeometryError::BadVertex { index: 5, reason }) => assert!(reason.contains("turns by"), "{reason}"),
            other => panic!("{other:?}"),
        }
        pts[6][1] -= 1.0;
        pts[2][1] = f64::NAN;
        assert!(matches!(CurvedAlignment::new(&pts, 0.0, 10.0), Err(GeometryError::NonFinite { index: 2 })));
        pts[2] = helix(300.0, 0.0, 4.0);
        assert!(CurvedAlignment::new(&pts, 0.0, 0.0).is_err());
        assert!(CurvedAlignment::new(&pts, 0.0, 10.0).is_ok());
    }

    proptest! {
        /// The grid and the chord pruning against brute force: Newton in every segment.
        #[test]
        fn the_pruned_closest_point_is_the_brute_force_one(c in 100.5..290.0f64, x in -8.0..8.0f64, y in -6.0..6.0f64) {
            // R = 150 m, uneven spacing (3 and 7 m): the pruning bound mixes segment lengths
            let mut h = 0.0;
            let mut pts = Vec::new();
            for i in 0..40 {
                pts.push(helix(150.0, 0.03, h));
                h += if i % 3 == 0 { 7.0 } else { 3.0 };
            }
            let a = CurvedAlignment::new(&pts, 100.0, 15.0).unwrap();
            let w = a.world_from_station(Station { chainage_m: c, x_m: x, y_m: y });
            let s = a.station_from_world(w).unwrap();
            let l = sub(w, a.origin_world);
            let (j, t, _) = (0..a.q.len() - 1)
                .map(|j| { let (t, d2) = a.closest_in_segment(j, l); (j, t, d2) })
                .min_by(|p, q| p.2.total_cmp(&q.2))
                .unwrap();
            let brute = a.chainage_start_m + a.s[j] + a.arc_in_segment(j, t);
            prop_assert!((s.chainage_m - brute).abs() < 1e-9, "{} vs {brute}", s.chainage_m);
        }

        #[test]
        fn station_world_round_trip(c in 100.0..190.0f64, x in -6.0..6.0f64, y in -3.0..6.0f64) {
            let a = helix_alignment(200.0, 0.02, 4.0, 92.0);
            let w = a.world_from_station(Station { chainage_m: c, x_m: x, y_m: y });
            let s = a.station_from_world(w).unwrap();
            prop_assert!((s.chainage_m - c).abs() < 1e-8 && (s.x_m - x).abs() < 1e-8 && (s.y_m - y).abs() < 1e-8,
                "{s:?} vs ({c}, {x}, {y})");
        }
    }
}
