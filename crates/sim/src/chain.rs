//! Chains of straight lines and circular arcs: the exact geometry behind the
//! twin's design-like linings (polycentric arches, masonry with niches and
//! lay-bys, over- and under-break patches) and its clutter.
//!
//! Why lines and arcs: every operation the twin needs is closed-form on them —
//! the first hit of a ray (line/line or line/circle), the nearest point of a
//! point (a projection), the arc length and the enclosed area (Green's
//! theorem, `A = 1/2 \oint x dy - y dx`) — so the truth is exact, not a
//! sampled approximation of itself. A chain is traversed counter-clockwise
//! (for a lining: from the invert's bottom up the right wall, over the crown,
//! down the left wall); the outward normal is to the right of the direction
//! of travel.

use std::f64::consts::PI;

/// Below this, a ray parameter counts as the ray's own origin (m).
const RAY_EPS_M: f64 = 1e-9;

/// One piece of a chain, in section coordinates (m).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Seg {
    /// the straight line from `p0` to `p1`
    Line {
        /// start
        p0: [f64; 2],
        /// end
        p1: [f64; 2],
    },
    /// the circular arc about `centre` from polar angle `a0_rad` through
    /// `sweep_rad` (positive counter-clockwise)
    Arc {
        /// centre
        centre: [f64; 2],
        /// radius (m)
        radius_m: f64,
        /// polar angle of the start (rad)
        a0_rad: f64,
        /// signed sweep (rad)
        sweep_rad: f64,
    },
}

fn cross(a: [f64; 2], b: [f64; 2]) -> f64 {
    a[0] * b[1] - a[1] * b[0]
}

fn sub(a: [f64; 2], b: [f64; 2]) -> [f64; 2] {
    [a[0] - b[0], a[1] - b[1]]
}

fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

impl Seg {
    /// Length (m).
    pub fn length_m(&self) -> f64 {
        match *self {
            Seg::Line { p0, p1 } => dist(p0, p1),
            Seg::Arc { radius_m, sweep_rad, .. } => radius_m * sweep_rad.abs(),
        }
    }

    /// Point and outward unit normal (right of the direction of travel) at
    /// distance `s_m` from the start.
    pub fn point_at(&self, s_m: f64) -> ([f64; 2], [f64; 2]) {
        match *self {
            Seg::Line { p0, p1 } => {
                let l = dist(p0, p1);
                let t = [(p1[0] - p0[0]) / l, (p1[1] - p0[1]) / l];
                ([p0[0] + t[0] * s_m, p0[1] + t[1] * s_m], [t[1], -t[0]])
            }
            Seg::Arc { centre, radius_m, a0_rad, sweep_rad } => {
                let sign = sweep_rad.signum();
                let (s, c) = (a0_rad + sign * s_m / radius_m).sin_cos();
                ([centre[0] + radius_m * c, centre[1] + radius_m * s], [sign * c, sign * s])
            }
        }
    }

    /// The piece between `s0_m` and `s1_m` from the start.
    pub fn sub(&self, s0_m: f64, s1_m: f64) -> Seg {
        match *self {
            Seg::Line { .. } => Seg::Line { p0: self.point_at(s0_m).0, p1: self.point_at(s1_m).0 },
            Seg::Arc { centre, radius_m, a0_rad, sweep_rad } => {
                let sign = sweep_rad.signum();
                Seg::Arc {
                    centre,
                    radius_m,
                    a0_rad: a0_rad + sign * s0_m / radius_m,
                    sweep_rad: sign * (s1_m - s0_m) / radius_m,
                }
            }
        }
    }

    /// The piece from `s0_m` to `s1_m` moved `depth_m` along its outward
    /// normal (a parallel line, a concentric arc).
    pub fn offset(&self, s0_m: f64, s1_m: f64, depth_m: f64) -> Seg {
        match self.sub(s0_m, s1_m) {
            Seg::Line { p0, p1 } => {
                let (_, n) = self.point_at(s0_m);
                Seg::Line {
                    p0: [p0[0] + depth_m * n[0], p0[1] + depth_m * n[1]],
                    p1: [p1[0] + depth_m * n[0], p1[1] + depth_m * n[1]],
                }
            }
            Seg::Arc { centre, radius_m, a0_rad, sweep_rad } => {
                Seg::Arc { centre, radius_m: radius_m + sweep_rad.signum() * depth_m, a0_rad, sweep_rad }
            }
        }
    }

    /// Every crossing of the ray `o + s d` (s > 0, `d` unit) with this piece:
    /// (ray parameter s, distance along the piece).
    pub fn hits(&self, o: [f64; 2], d: [f64; 2], out: &mut Vec<(f64, f64)>) {
        match *self {
            Seg::Line { p0, p1 } => {
                let e = sub(p1, p0);
                let den = cross(d, e);
                if den.abs() < 1e-15 {
                    return;
                }
                let w = sub(p0, o);
                let s = cross(w, e) / den;
                let u = cross(w, d) / den;
                if s > RAY_EPS_M && (0.0..=1.0).contains(&u) {
                    out.push((s, u * dist(p0, p1)));
                }
            }
            Seg::Arc { centre, radius_m, a0_rad, sweep_rad } => {
                let oc = sub(o, centre);
                let b = oc[0] * d[0] + oc[1] * d[1];
                let disc = b * b - (oc[0] * oc[0] + oc[1] * oc[1] - radius_m * radius_m);
                if disc < 0.0 {
                    return;
                }
                let sq = disc.sqrt();
                for s in [-b - sq, -b + sq] {
                    if s <= RAY_EPS_M {
                        continue;
                    }
                    let p = [oc[0] + s * d[0], oc[1] + s * d[1]];
                    if let Some(along) = arc_along(p, radius_m, a0_rad, sweep_rad) {
                        out.push((s, along));
                    }
                }
            }
        }
    }

    /// Distance of `q` to this piece and the distance along it of the
    /// nearest point.
    pub fn nearest(&self, q: [f64; 2]) -> (f64, f64) {
        match *self {
            Seg::Line { p0, p1 } => {
                let e = sub(p1, p0);
                let l2 = e[0] * e[0] + e[1] * e[1];
                let w = sub(q, p0);
                let u = ((w[0] * e[0] + w[1] * e[1]) / l2).clamp(0.0, 1.0);
                (dist(q, [p0[0] + u * e[0], p0[1] + u * e[1]]), u * l2.sqrt())
            }
            Seg::Arc { centre, radius_m, a0_rad, sweep_rad } => {
                let p = sub(q, centre);
                let r = p[0].hypot(p[1]);
                if let Some(along) = arc_along(p, r.max(1e-300), a0_rad, sweep_rad) {
                    return ((r - radius_m).abs(), along);
                }
                let l = self.length_m();
                let (d0, d1) = (dist(q, self.point_at(0.0).0), dist(q, self.point_at(l).0));
                if d0 <= d1 {
                    (d0, 0.0)
                } else {
                    (d1, l)
                }
            }
        }
    }

    /// `1/2 \int x dy - y dx` along the piece (its share of the enclosed area, m^2).
    fn area_term(&self) -> f64 {
        match *self {
            Seg::Line { p0, p1 } => 0.5 * cross(p0, p1),
            Seg::Arc { centre: [cx, cy], radius_m: r, a0_rad, sweep_rad } => {
                let a1 = a0_rad + sweep_rad;
                0.5 * (cx * r * (a1.sin() - a0_rad.sin()) - cy * r * (a1.cos() - a0_rad.cos()) + r * r * sweep_rad)
            }
        }
    }
}

/// Distance along an arc of the point `p` (relative to the centre, at the
/// arc's radius `r`), if its polar angle is within the arc.
fn arc_along(p: [f64; 2], r: f64, a0_rad: f64, sweep_rad: f64) -> Option<f64> {
    let ang = p[1].atan2(p[0]);
    let off = (sweep_rad.signum() * (ang - a0_rad)).rem_euclid(2.0 * PI);
    // a full circle takes every angle; a tiny tolerance keeps the joints
    let tol = 1e-12;
    if off <= sweep_rad.abs() + tol {
        Some(off.min(sweep_rad.abs()) * r)
    } else if off >= 2.0 * PI - tol {
        Some(0.0)
    } else {
        None
    }
}

/// A ray's first hit on a chain.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ChainHit {
    /// distance along the (unit) ray (m)
    pub range_m: f64,
    /// the hit point
    pub point: [f64; 2],
    /// outward unit normal there
    pub normal: [f64; 2],
    /// arc length from the chain's start (m)
    pub sigma_m: f64,
}

/// Pieces joined end to start, with their arc lengths from the chain's start.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Chain {
    segs: Vec<Seg>,
    start_m: Vec<f64>,
    length_m: f64,
}

impl Chain {
    /// Append a piece (zero-length pieces are dropped).
    pub fn push(&mut self, s: Seg) {
        let l = s.length_m();
        if l <= 1e-12 {
            return;
        }
        self.segs.push(s);
        self.start_m.push(self.length_m);
        self.length_m += l;
    }

    /// Append the straight line from the current end to `p`.
    pub fn line_to(&mut self, p: [f64; 2]) {
        if let Some(end) = self.end() {
            self.push(Seg::Line { p0: end, p1: p });
        }
    }

    /// The end of the last piece.
    pub fn end(&self) -> Option<[f64; 2]> {
        self.segs.last().map(|s| s.point_at(s.length_m()).0)
    }

    /// The pieces.
    pub fn segs(&self) -> &[Seg] {
        &self.segs
    }

    /// Total length (m).
    pub fn length_m(&self) -> f64 {
        self.length_m
    }

    /// Point and outward normal at arc length `sigma_m` (wrapped around, as for a closed chain).
    pub fn point_at_sigma(&self, sigma_m: f64) -> ([f64; 2], [f64; 2]) {
        if self.segs.is_empty() {
            return ([0.0, 0.0], [0.0, 1.0]);
        }
        let s = sigma_m.rem_euclid(self.length_m);
        let k = self.start_m.partition_point(|&x| x <= s).saturating_sub(1);
        self.segs[k].point_at(s - self.start_m[k])
    }

    /// First hit of the ray `o + s d` (s > 0, `d` unit).
    pub fn cast(&self, o: [f64; 2], d: [f64; 2]) -> Option<ChainHit> {
        let mut best: Option<(f64, usize, f64)> = None;
        let mut hits = Vec::with_capacity(2);
        for (k, seg) in self.segs.iter().enumerate() {
            hits.clear();
            seg.hits(o, d, &mut hits);
            for &(s, along) in &hits {
                if best.is_none_or(|(bs, _, _)| s < bs) {
                    best = Some((s, k, along));
                }
            }
        }
        let (s, k, along) = best?;
        let (_, normal) = self.segs[k].point_at(along);
        Some(ChainHit {
            range_m: s,
            point: [o[0] + s * d[0], o[1] + s * d[1]],
            normal,
            sigma_m: self.start_m[k] + along,
        })
    }

    /// Distance of `q` to the chain and the arc length of its nearest point.
    pub fn nearest(&self, q: [f64; 2]) -> (f64, f64) {
        let mut best = (f64::INFINITY, 0.0);
        for (k, seg) in self.segs.iter().enumerate() {
            let (d, along) = seg.nearest(q);
            if d < best.0 {
                best = (d, self.start_m[k] + along);
            }
        }
        best
    }

    /// Whether `q` is enclosed by the (closed) chain: the parity of the
    /// crossings of a ray from `q` (a direction no joint lies on).
    pub fn contains(&self, q: [f64; 2]) -> bool {
        let d = [0.612_372_435_695_794_5, 0.790_569_415_042_094_9];
        let mut hits = Vec::new();
        for seg in &self.segs {
            seg.hits(q, d, &mut hits);
        }
        hits.len() % 2 == 1
    }

    /// Signed distance of `q` to the (closed) chain: positive outside.
    pub fn signed_distance_m(&self, q: [f64; 2]) -> f64 {
        let (d, _) = self.nearest(q);
        if self.contains(q) {
            -d
        } else {
            d
        }
    }

    /// Enclosed area of the (closed, counter-clockwise) chain (m^2).
    pub fn area_m2(&self) -> f64 {
        self.segs.iter().map(Seg::area_term).sum()
    }

    /// The largest gap between a piece's end and the next piece's start
    /// (and, with `closed`, between the last end and the first start) (m).
    pub fn max_gap_m(&self, closed: bool) -> f64 {
        let n = self.segs.len();
        let pairs = if closed { n } else { n.saturating_sub(1) };
        (0..pairs)
            .map(|k| {
                let a = &self.segs[k];
                let b = &self.segs[(k + 1) % n];
                dist(a.point_at(a.length_m()).0, b.point_at(0.0).0)
            })
            .fold(0.0, f64::max)
    }

    /// The chain moved by `rotation_rad` about the origin, then by `shift`.
    pub fn placed(&self, shift: [f64; 2], rotation_rad: f64) -> Chain {
        let (s, c) = rotation_rad.sin_cos();
        let tf = |p: [f64; 2]| [c * p[0] - s * p[1] + shift[0], s * p[0] + c * p[1] + shift[1]];
        let mut out = Chain::default();
        for seg in &self.segs {
            out.push(match *seg {
                Seg::Line { p0, p1 } => Seg::Line { p0: tf(p0), p1: tf(p1) },
                Seg::Arc { centre, radius_m, a0_rad, sweep_rad } => {
                    Seg::Arc { centre: tf(centre), radius_m, a0_rad: a0_rad + rotation_rad, sweep_rad }
                }
            });
        }
        out
    }
}

/// A local displacement of one piece along its outward normal: a plateau of
/// `plateau_m` at `depth_m` (positive outward), reached over straight ramps
/// of `ramp_m` (0: faces square to the piece, as a niche's), starting
/// `start_m` along the piece.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Patch {
    /// distance along the piece where the first ramp begins (m)
    pub start_m: f64,
    /// length of the plateau, measured along the piece (m)
    pub plateau_m: f64,
    /// length of each ramp, measured along the piece (m)
    pub ramp_m: f64,
    /// displacement of the plateau along the outward normal (m)
    pub depth_m: f64,
}

/// Append `seg` to `chain` with `patches` (sorted by `start_m`, not
/// overlapping, inside the piece) cut into it.
pub fn push_patched(chain: &mut Chain, seg: Seg, patches: &[Patch]) {
    let mut at = 0.0;
    for p in patches.iter().filter(|p| p.depth_m != 0.0) {
        chain.push(seg.sub(at, p.start_m));
        let (q0, _) = seg.point_at(p.start_m);
        chain.push(Seg::Line { p0: q0, p1: offset_point(&seg, p.start_m + p.ramp_m, p.depth_m) });
        let top = seg.offset(p.start_m + p.ramp_m, p.start_m + p.ramp_m + p.plateau_m, p.depth_m);
        chain.push(top);
        at = p.start_m + 2.0 * p.ramp_m + p.plateau_m;
        chain.push(Seg::Line { p0: offset_point(&seg, at - p.ramp_m, p.depth_m), p1: seg.point_at(at).0 });
    }
    chain.push(seg.sub(at, seg.length_m()));
}

fn offset_point(seg: &Seg, s_m: f64, depth_m: f64) -> [f64; 2] {
    let (q, n) = seg.point_at(s_m);
    [q[0] + depth_m * n[0], q[1] + depth_m * n[1]]
}

#[cfg(test)]
mod tests {
    use super::*;

    fn square_with_notch() -> Chain {
        // the unit-2 square, ccw from (0,-1), with a 0.25-deep notch in its right side
        let mut c = Chain::default();
        c.push(Seg::Line { p0: [0.0, -1.0], p1: [1.0, -1.0] });
        push_patched(
            &mut c,
            Seg::Line { p0: [1.0, -1.0], p1: [1.0, 1.0] },
            &[Patch { start_m: 0.5, plateau_m: 0.5, ramp_m: 0.25, depth_m: -0.25 }],
        );
        c.line_to([-1.0, 1.0]);
        c.line_to([-1.0, -1.0]);
        c.line_to([0.0, -1.0]);
        c
    }

    #[test]
    fn the_notched_square_is_closed_and_has_its_area() {
        let c = square_with_notch();
        assert!(c.max_gap_m(true) < 1e-12);
        // 4 minus the trapezoid (0.5 + 1.0) / 2 * 0.25
        assert!((c.area_m2() - (4.0 - 0.1875)).abs() < 1e-12, "{}", c.area_m2());
    }

    #[test]
    fn a_circle_of_arcs_has_pi_r_squared_and_casts_exactly() {
        let mut c = Chain::default();
        c.push(Seg::Arc { centre: [0.5, 0.2], radius_m: 2.0, a0_rad: -0.5 * PI, sweep_rad: 1.2 });
        c.push(Seg::Arc { centre: [0.5, 0.2], radius_m: 2.0, a0_rad: -0.5 * PI + 1.2, sweep_rad: 2.0 * PI - 1.2 });
        assert!(c.max_gap_m(true) < 1e-12);
        assert!((c.area_m2() - PI * 4.0).abs() < 1e-12);
        let h = c.cast([0.5, 0.2], [0.6, 0.8]).unwrap();
        assert!((h.range_m - 2.0).abs() < 1e-12);
        assert!(c.contains([0.5, 0.2]) && !c.contains([2.6, 0.2]));
        assert!((c.signed_distance_m([3.0, 0.2]) - 0.5).abs() < 1e-12);
    }
}
