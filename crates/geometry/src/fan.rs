//! A fan of 2-D rays cast against a [`Lofted`] lining at many chainages:
//! the sectional pixel mapping's fast path.
//!
//! # Why
//! A line-scan camera on block-linear poses casts the same fan of rays (one
//! origin, one direction per sensor pixel, section coordinates) on every
//! scan line; only the curve changes, with the chainage. Taking
//! [`Lofted::section_at`] per line and casting each ray through its grid
//! costs some 250 us per line plus ~300 ns per ray.
//!
//! # The closed form
//! Between two sections every vertex of the curve is linear in the fraction
//! `t` ([`Lofted`]'s interpolation: `V_j(t) = A_j + t (B_j - A_j)`), so for a
//! fixed ray `o + s d` and segment `P(t) Q(t)` the three cross products of
//! the crossing test are polynomials in `t`:
//! `den = cross(d, Q - P)` and `nu = cross(P - o, d)` linear,
//! `ns = cross(P - o, Q - P)` quadratic; the crossing is at
//! `s = ns / den`, `u = nu / den` (the test of the curve's own cast).
//!
//! # Which segments a ray can meet
//! Over a range of chainages `[c_lo, c_hi]` inside one interval the segment
//! `j` sweeps a bilinear patch whose points are convex combinations of its
//! four corners (its ends at `t_lo` and `t_hi`). Seen from the origin, the
//! corners' bearings lie in a wedge narrower than a half turn (else the
//! origin is within reach of the moving curve and the fan falls back to the
//! per-chainage curve); a ray can cross the segment anywhere in the range
//! only if its bearing is in that wedge (padded by 1e-9 rad against
//! rounding). So [`Lofted::fan_stretch`] lists, per ray, the segments whose
//! wedge holds it (each with its seven polynomial coefficients), and
//! [`FanAt::point`] takes the first crossing among them: the first crossing
//! among all segments, in a handful of multiply-adds. No tracking and no
//! heuristics: a niche that shadows part of the wall or a segment that
//! hands over to its neighbour is just more than one candidate.
//!
//! Two differences from the curve of [`Lofted::section_at`], both below a
//! nanometre: the interpolated curve drops a vertex that lands within 1 nm
//! of its predecessor (here every resampled vertex stays), and the
//! polynomials are expanded (rounding of some 1e-15 m).
//!
//! On a held end section (before the first or after the last) the curve
//! does not change: each ray is cast once through that section's grid.

use crate::lofted::{Lofted, Span};
use crate::polyline::LiningPolyline;
use crate::profile::Profile;
use crate::{GeometryError, P2};

/// Bearings within this (rad) of a wedge count as in it.
const PAD_RAD: f64 = 1e-9;
/// How far (a fraction of the segment) a ray may pass beyond a segment's
/// end and still hit it: the curve's own cast's slack.
const U_SLACK: f64 = 1e-12;

fn cross(a: P2, b: P2) -> f64 {
    a[0] * b[1] - a[1] * b[0]
}
fn sub(a: P2, b: P2) -> P2 {
    [a[0] - b[0], a[1] - b[1]]
}

/// Rays from one origin in section coordinates (m): one per sensor pixel.
#[derive(Debug, Clone)]
pub struct RayFan {
    origin: P2,
    dirs: Vec<P2>,
    /// the direction bearings are measured from (unit)
    reference: P2,
    /// ray indices by increasing bearing
    order: Vec<u32>,
    /// their bearings from `reference` (rad, in `[-pi, pi]`), increasing
    bearings: Vec<f64>,
}

impl RayFan {
    /// The rays `origin + s dirs[i]`, `s > 0`.
    ///
    /// # Errors
    /// No ray; a non-finite origin or direction; a zero direction.
    pub fn new(origin: P2, dirs: Vec<P2>) -> Result<Self, GeometryError> {
        if dirs.is_empty() {
            return Err(GeometryError::Degenerate { reason: "a ray fan needs at least one ray".into() });
        }
        if !(origin[0].is_finite() && origin[1].is_finite()) {
            return Err(GeometryError::NonFinite { index: 0 });
        }
        if let Some(index) = dirs.iter().position(|d| !(d[0].is_finite() && d[1].is_finite())) {
            return Err(GeometryError::NonFinite { index });
        }
        if let Some(i) = dirs.iter().position(|d| d[0] == 0.0 && d[1] == 0.0) {
            return Err(GeometryError::Degenerate { reason: format!("ray {i} has a zero direction") });
        }
        let unit = |d: P2| {
            let l = d[0].hypot(d[1]);
            [d[0] / l, d[1] / l]
        };
        let sum = dirs.iter().fold([0.0, 0.0], |s, d| {
            let u = unit(*d);
            [s[0] + u[0], s[1] + u[1]]
        });
        let reference = if sum[0].hypot(sum[1]) > 1e-6 * dirs.len() as f64 { unit(sum) } else { unit(dirs[0]) };
        let bearing = |d: P2| cross(reference, d).atan2(reference[0] * d[0] + reference[1] * d[1]);
        let mut order: Vec<u32> = (0..dirs.len() as u32).collect();
        order.sort_by(|&a, &b| bearing(dirs[a as usize]).total_cmp(&bearing(dirs[b as usize])));
        let bearings = order.iter().map(|&i| bearing(dirs[i as usize])).collect();
        Ok(RayFan { origin, dirs, reference, order, bearings })
    }

    /// The number of rays.
    pub fn len(&self) -> usize {
        self.dirs.len()
    }

    /// Whether the fan has no ray (never: [`RayFan::new`] refuses that).
    pub fn is_empty(&self) -> bool {
        self.dirs.is_empty()
    }

    /// The origin (section coordinates, m).
    pub fn origin(&self) -> P2 {
        self.origin
    }

    /// The bearing of `v` from the fan's reference direction (rad).
    fn bearing(&self, v: P2) -> f64 {
        cross(self.reference, v).atan2(self.reference[0] * v[0] + self.reference[1] * v[1])
    }

    /// The positions in `order` of the rays whose bearing is in `[lo, hi]`.
    fn between(&self, lo: f64, hi: f64) -> std::ops::Range<usize> {
        self.bearings.partition_point(|&b| b < lo)..self.bearings.partition_point(|&b| b <= hi)
    }

    /// The ray's point at the first hit of `curve`, if any (its grid).
    fn cast_on(&self, curve: &LiningPolyline, i: usize) -> Option<P2> {
        let (o, d) = (self.origin, self.dirs[i]);
        let s = curve.ray_param(o, d)?;
        Some([o[0] + s * d[0], o[1] + s * d[1]])
    }
}

/// One segment a ray may meet over the stretch: the crossing test's
/// polynomials in `t` (see the module docs).
#[derive(Debug, Clone, Copy)]
struct Candidate {
    /// `den = den[0] + t den[1]`
    den: [f64; 2],
    /// `nu = nu[0] + t nu[1]`
    nu: [f64; 2],
    /// `ns = ns[0] + t (ns[1] + t ns[2])`
    ns: [f64; 3],
    /// a half of the invert chord: a first hit there is no point
    chord: bool,
}

/// The fan over a range of chainages inside one stretch of a [`Lofted`]
/// lining (one interval between sections, or one held end section), from
/// [`Lofted::fan_stretch`]; [`FanStretch::at`] gives one chainage's points.
#[derive(Debug)]
pub struct FanStretch<'a> {
    lofted: &'a Lofted,
    fan: &'a RayFan,
    stretch: usize,
    kind: Kind,
}

#[derive(Debug)]
enum Kind {
    /// a held end section: each ray's point
    Held(Vec<Option<P2>>),
    /// between sections `c0 < c1`, valid for `t` in `[t_lo, t_hi]`: ray `i`'s
    /// candidates are `cand[start[i]..start[i + 1]]`
    Between { c0: f64, c1: f64, t_lo: f64, t_hi: f64, start: Vec<u32>, cand: Vec<Candidate> },
    /// the origin is within reach of the moving curve: the curve of each chainage
    PerChainage,
}

/// The fan at one chainage: [`FanAt::point`] per ray.
#[derive(Debug)]
pub struct FanAt<'a>(At<'a>);

#[derive(Debug)]
enum At<'a> {
    /// the closed form at fraction `t` between two sections
    Between { t: f64, start: &'a [u32], cand: &'a [Candidate], fan: &'a RayFan },
    /// a held section's points, the same at every chainage
    Held(&'a [Option<P2>]),
    /// the curve at this chainage, cast through its grid
    Curve(LiningPolyline, &'a RayFan),
}

impl Lofted {
    /// Which stretch a chainage falls in: 0 on or before the first section,
    /// `k + 1` from section `k` up to (not including) section `k + 1`, the
    /// number of sections on or after the last one. Within one stretch the
    /// curve is one linear family ([`Lofted::fan_stretch`]).
    pub fn stretch_of(&self, chainage_m: f64) -> usize {
        match self.span(chainage_m) {
            Span::Held(0) => 0,
            Span::Held(_) => self.chainages_m().len(),
            Span::Between(k, _) => k + 1,
        }
    }

    /// The fan's points for chainages `c_lo..=c_hi` of one stretch (see the
    /// module docs); building it costs O(segments + candidates).
    ///
    /// # Errors
    /// `c_lo` and `c_hi` in different stretches ([`Lofted::stretch_of`]), or
    /// `c_lo > c_hi`.
    pub fn fan_stretch<'a>(&'a self, fan: &'a RayFan, c_lo: f64, c_hi: f64) -> Result<FanStretch<'a>, GeometryError> {
        if self.stretch_of(c_lo) != self.stretch_of(c_hi) || !(c_lo <= c_hi) {
            return Err(GeometryError::Degenerate {
                reason: format!("chainages {c_lo} and {c_hi} m are not an increasing range of one stretch"),
            });
        }
        let kind = match (self.span(c_lo), self.span(c_hi)) {
            (Span::Held(i), _) => {
                let curve = &self.sections_ref()[i];
                Kind::Held((0..fan.len()).map(|r| fan.cast_on(curve, r)).collect())
            }
            (Span::Between(k, t_lo), Span::Between(_, t_hi)) => self.between(fan, k, t_lo, t_hi),
            // unreachable: one stretch is one span
            (Span::Between(..), Span::Held(_)) => Kind::PerChainage,
        };
        Ok(FanStretch { lofted: self, fan, stretch: self.stretch_of(c_lo), kind })
    }

    /// The candidate table of interval `k` for `t` in `[t_lo, t_hi]`.
    fn between(&self, fan: &RayFan, k: usize, t_lo: f64, t_hi: f64) -> Kind {
        let (a, b) = self.pair(k);
        // the closed ring of the curve's convention: chord midpoint, right foot, ..., left foot
        let ring = |p: &[P2]| -> Vec<P2> {
            let n = p.len();
            let mid = [p[0][0] + 0.5 * (p[n - 1][0] - p[0][0]), p[0][1] + 0.5 * (p[n - 1][1] - p[0][1])];
            std::iter::once(mid).chain(p.iter().rev().copied()).collect()
        };
        let (ra, rb) = (ring(a), ring(b));
        let m = ra.len();
        let o = fan.origin;
        let at = |j: usize, t: f64| {
            let (p, q) = (ra[j % m], rb[j % m]);
            [p[0] + t * (q[0] - p[0]), p[1] + t * (q[1] - p[1])]
        };
        let mut pairs: Vec<(u32, u32)> = Vec::new();
        for j in 0..m {
            let corners = [at(j, t_lo), at(j + 1, t_lo), at(j, t_hi), at(j + 1, t_hi)].map(|c| sub(c, o));
            let r = corners.iter().fold([0.0, 0.0], |s, c| [s[0] + c[0], s[1] + c[1]]);
            if !(r[0].hypot(r[1]) > 0.0) {
                return Kind::PerChainage;
            }
            let rel = corners.map(|c| cross(r, c).atan2(r[0] * c[0] + r[1] * c[1]));
            let (lo, hi) = rel.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &v| (l.min(v), h.max(v)));
            if !(hi - lo < std::f64::consts::PI - 1e-6) {
                // the patch may hold the origin: no wedge
                return Kind::PerChainage;
            }
            let base = fan.bearing(r);
            let (lo, hi) = (base + lo - PAD_RAD, base + hi + PAD_RAD);
            let tau = 2.0 * std::f64::consts::PI;
            let pieces = if lo < -std::f64::consts::PI {
                [(lo + tau, f64::INFINITY), (f64::NEG_INFINITY, hi)]
            } else if hi > std::f64::consts::PI {
                [(lo, f64::INFINITY), (f64::NEG_INFINITY, hi - tau)]
            } else {
                [(lo, hi), (1.0, 0.0)]
            };
            for (l, h) in pieces {
                if l <= h {
                    for q in fan.between(l, h) {
                        pairs.push((fan.order[q], j as u32));
                    }
                }
            }
        }
        // per ray, in segment order
        let n = fan.len();
        let mut start = vec![0u32; n + 1];
        for &(i, _) in &pairs {
            start[i as usize + 1] += 1;
        }
        for i in 0..n {
            start[i + 1] += start[i];
        }
        let mut fill = start.clone();
        let mut seg = vec![0u32; pairs.len()];
        for &(i, j) in &pairs {
            seg[fill[i as usize] as usize] = j;
            fill[i as usize] += 1;
        }
        let mut cand = Vec::with_capacity(seg.len());
        for i in 0..n {
            let d = fan.dirs[i];
            for &j in &seg[start[i] as usize..start[i + 1] as usize] {
                let j = j as usize;
                let (pa, pb, qa, qb) = (ra[j], rb[j], ra[(j + 1) % m], rb[(j + 1) % m]);
                let (w0, dw) = (sub(pa, o), sub(pb, pa));
                let e0 = sub(qa, pa);
                let de = sub(sub(qb, qa), dw);
                cand.push(Candidate {
                    den: [cross(d, e0), cross(d, de)],
                    nu: [cross(w0, d), cross(dw, d)],
                    ns: [cross(w0, e0), cross(w0, de) + cross(dw, e0), cross(dw, de)],
                    chord: j == 0 || j == m - 1,
                });
            }
        }
        let (c0, c1) = (self.chainages_m()[k], self.chainages_m()[k + 1]);
        Kind::Between { c0, c1, t_lo, t_hi, start, cand }
    }
}

impl FanStretch<'_> {
    /// The fan at chainage `c` (inside the range the stretch was built for;
    /// elsewhere the curve at `c`, cast through its grid: exact, slow).
    pub fn at(&self, c: f64) -> FanAt<'_> {
        let curve = || FanAt(At::Curve(self.lofted.section_at(c), self.fan));
        match &self.kind {
            Kind::Held(points) if self.lofted.stretch_of(c) == self.stretch => FanAt(At::Held(points)),
            Kind::Between { c0, c1, t_lo, t_hi, start, cand } => {
                // the fraction as the lining computes it
                let t = (c - c0) / (c1 - c0);
                if t >= *t_lo && t <= *t_hi && c >= *c0 && c < *c1 {
                    FanAt(At::Between { t, start, cand, fan: self.fan })
                } else {
                    curve()
                }
            }
            _ => curve(),
        }
    }

    /// How many candidate segments the rays have in all (a held section
    /// or the per-chainage fallback: 0).
    pub fn candidates(&self) -> usize {
        match &self.kind {
            Kind::Between { cand, .. } => cand.len(),
            _ => 0,
        }
    }
}

impl FanAt<'_> {
    /// Ray `i`'s first hit on the lining (section coordinates, m); `None`
    /// where it first meets the invert chord or misses.
    #[inline]
    pub fn point(&self, i: usize) -> Option<P2> {
        match &self.0 {
            At::Between { t, start, cand, fan } => between_point(*t, start, cand, fan, i),
            At::Held(points) => points[i],
            At::Curve(curve, fan) => fan.cast_on(curve, i),
        }
    }

    /// `f(q, point(rays[q]))` for every `q`: [`FanAt::point`] with the
    /// choice of form made once, for a tight loop.
    #[inline]
    pub fn for_each(&self, rays: &[u32], mut f: impl FnMut(usize, Option<P2>)) {
        match &self.0 {
            At::Between { t, start, cand, fan } => {
                for (q, &i) in rays.iter().enumerate() {
                    f(q, between_point(*t, start, cand, fan, i as usize));
                }
            }
            At::Held(points) => {
                for (q, &i) in rays.iter().enumerate() {
                    f(q, points[i as usize]);
                }
            }
            At::Curve(curve, fan) => {
                for (q, &i) in rays.iter().enumerate() {
                    f(q, fan.cast_on(curve, i as usize));
                }
            }
        }
    }
}

/// The first crossing among ray `i`'s candidates at fraction `t`.
#[inline(always)]
fn between_point(t: f64, start: &[u32], cand: &[Candidate], fan: &RayFan, i: usize) -> Option<P2> {
    // the closest crossing as (|ns|, |den|, chord): s = |ns| / |den|, compared
    // without dividing (one division per ray, for the point)
    let mut best: Option<(f64, f64, bool)> = None;
    for c in &cand[start[i] as usize..start[i + 1] as usize] {
        let den = c.den[0] + t * c.den[1];
        let nu = c.nu[0] + t * c.nu[1];
        let ns = c.ns[0] + t * (c.ns[1] + t * c.ns[2]);
        let slack = U_SLACK * den.abs();
        let crossing = if den > 0.0 {
            ns > 0.0 && nu >= -slack && nu <= den + slack
        } else {
            den < 0.0 && ns < 0.0 && nu <= slack && nu >= den - slack
        };
        if crossing {
            let (a, b) = (ns.abs(), den.abs());
            if best.is_none_or(|(bn, bd, _)| a * bd < bn * b) {
                best = Some((a, b, c.chord));
            }
        }
    }
    let (ns, den, chord) = best?;
    if chord {
        return None;
    }
    let s = ns / den;
    let (o, d) = (fan.origin, fan.dirs[i]);
    Some([o[0] + s * d[0], o[1] + s * d[1]])
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::BlockFrame;
    use proptest::prelude::*;
    use std::f64::consts::PI;

    /// A masonry-like section of `n` vertices: an arch of radius `r_m` whose
    /// crown rises by `rise_m`, a bulge of `bulge_m` on the left wall and a
    /// niche `depth_m` deep at bearing `niche_rad` (0.12 rad wide, its sides
    /// nearly radial: 2 mrad), feet 0.3 rad below the springing.
    pub(crate) fn masonry(
        r_m: f64,
        rise_m: f64,
        bulge_m: f64,
        niche_rad: f64,
        depth_m: f64,
        n: usize,
    ) -> LiningPolyline {
        let step = |x: f64| (x / 0.002 + 0.5).clamp(0.0, 1.0);
        LiningPolyline::new(
            (0..n)
                .map(|i| {
                    let a = PI + 0.3 - (PI + 0.6) * i as f64 / (n - 1) as f64;
                    let niche = step(a - (niche_rad - 0.06)) * step((niche_rad + 0.06) - a);
                    let r = r_m
                        + rise_m * a.sin().max(0.0).powi(4)
                        + bulge_m * (-((a - 2.6) / 0.2).powi(2)).exp()
                        + depth_m * niche
                        + 0.01 * (9.0 * a).sin();
                    [r * a.cos(), 0.3 + r * a.sin()]
                })
                .collect(),
        )
        .unwrap()
    }

    /// Four sections 0.5 m apart: the niche moves 0.05 rad along the wall
    /// and deepens, the bulge grows, the crown rises.
    pub(crate) fn masonry_lining(n: usize) -> Lofted {
        let frame = BlockFrame::new([0.0; 3], [0.8, 0.6, 0.02], 0.0).unwrap();
        let sections = (0..4)
            .map(|s| {
                let f = s as f64;
                (2.0 + 0.5 * f, masonry(5.0, 0.04 * f, 0.03 + 0.02 * f, 0.35 + 0.05 * f, 0.25 + 0.03 * f, n))
            })
            .collect();
        Lofted::new(frame, sections).unwrap()
    }

    /// `m` rays over `fov_rad` about bearing `theta`.
    fn fan(o: P2, theta: f64, fov_rad: f64, m: usize) -> RayFan {
        RayFan::new(
            o,
            (0..m)
                .map(|i| theta - 0.5 * fov_rad + fov_rad * i as f64 / (m - 1) as f64)
                .map(|b| [b.cos(), b.sin()])
                .collect(),
        )
        .unwrap()
    }

    /// The oracle: the curve of `section_at`, cast through its grid.
    fn oracle(l: &Lofted, f: &RayFan, c: f64, i: usize) -> Option<P2> {
        f.cast_on(&l.section_at(c), i)
    }

    fn worst_against_oracle(l: &Lofted, f: &RayFan, c_lo: f64, c_hi: f64, lines: usize) -> f64 {
        let st = l.fan_stretch(f, c_lo, c_hi).unwrap();
        let mut worst: f64 = 0.0;
        for q in 0..lines {
            let c = c_lo + (c_hi - c_lo) * q as f64 / (lines - 1).max(1) as f64;
            let at = st.at(c);
            for i in 0..f.len() {
                match (at.point(i), oracle(l, f, c, i)) {
                    (Some(a), Some(b)) => worst = worst.max((a[0] - b[0]).hypot(a[1] - b[1])),
                    (None, None) => {}
                    (a, b) => panic!("chainage {c} ray {i}: {a:?} vs {b:?}"),
                }
            }
        }
        worst
    }

    #[test]
    fn the_closed_form_is_the_interpolated_curves_cast_through_a_niche_that_shadows() {
        let l = masonry_lining(1000);
        // low on the right, looking up at the right wall's niche: the wall above its lower side
        // hides part of it (a ray that leaves the tunnel there crosses the curve 3 times)
        let f = fan([2.5, -0.5], 1.0, 1.6, 768);
        let (mut shadowed, mut handovers) = (0, 0);
        for c in [2.1, 2.37, 3.3] {
            let curve = l.section_at(c);
            for i in 0..f.len() {
                // crossings of the whole curve along the ray: 3 or more is a ray into the shadow's edge region
                let (o, d) = (f.origin, f.dirs[i]);
                let ring: Vec<P2> = curve.points_m().to_vec();
                let crossings = ring
                    .windows(2)
                    .filter(|w| {
                        let e = sub(w[1], w[0]);
                        let den = cross(d, e);
                        let wv = sub(w[0], o);
                        den != 0.0 && cross(wv, e) / den > 0.0 && (0.0..=1.0).contains(&(cross(wv, d) / den))
                    })
                    .count();
                shadowed += (crossings >= 3) as usize;
            }
        }
        assert!(shadowed > 5, "the test fan must see the niche's shadow: {shadowed} rays");
        for (c_lo, c_hi) in [(2.0001, 2.4999), (2.5, 2.99), (3.2, 3.45), (2.7, 2.7)] {
            let st = l.fan_stretch(&f, c_lo, c_hi).unwrap();
            handovers += st.candidates() - f.len();
            let worst = worst_against_oracle(&l, &f, c_lo, c_hi, 30);
            assert!(worst < 1e-9, "{c_lo}..{c_hi}: {worst} m");
        }
        assert!(handovers > 100, "rays with more than one candidate: {handovers}");
        // held ends: the end sections
        assert_eq!(worst_against_oracle(&l, &f, 3.5, 9.0, 5), 0.0);
        assert_eq!(worst_against_oracle(&l, &f, -4.0, 2.0, 5), 0.0);
        // outside the range it was built for: the curve at that chainage, still exact
        let st = l.fan_stretch(&f, 2.01, 2.1).unwrap();
        let (a, b) = (st.at(2.3).point(300), oracle(&l, &f, 2.3, 300));
        assert_eq!(a, b);
    }

    #[test]
    fn a_range_across_a_section_is_refused() {
        let l = masonry_lining(100);
        let f = fan([0.0, 0.5], 1.5, 1.0, 10);
        assert_eq!(l.stretch_of(1.0), 0);
        assert_eq!(l.stretch_of(2.0), 0);
        assert_eq!(l.stretch_of(2.2), 1);
        assert_eq!(l.stretch_of(2.5), 2);
        assert_eq!(l.stretch_of(3.5), 4);
        let e = l.fan_stretch(&f, 2.2, 2.6).unwrap_err().to_string();
        assert!(e.contains("one stretch"), "{e}");
        assert!(l.fan_stretch(&f, 2.4, 2.3).is_err());
        assert!(RayFan::new([0.0, 0.0], vec![]).is_err());
        assert!(RayFan::new([0.0, 0.0], vec![[0.0, 0.0]]).is_err());
        assert!(RayFan::new([f64::NAN, 0.0], vec![[1.0, 0.0]]).is_err());
    }

    #[test]
    fn an_origin_the_curve_sweeps_over_falls_back_to_each_chainages_curve() {
        // concentric circles 4 m to 4.6 m: an origin at radius 4.3 m is crossed by the curve
        let circle = |r: f64| {
            LiningPolyline::new(
                (0..200)
                    .map(|i| PI + 0.4 - (PI + 0.8) * i as f64 / 199.0)
                    .map(|a| [r * a.cos(), r * a.sin()])
                    .collect(),
            )
            .unwrap()
        };
        let frame = BlockFrame::new([0.0; 3], [1.0, 0.0, 0.0], 0.0).unwrap();
        let l = Lofted::new(frame, vec![(0.0, circle(4.0)), (1.0, circle(4.6))]).unwrap();
        let f = fan([0.0, 4.3], 1.5, 2.0, 50);
        let st = l.fan_stretch(&f, 0.1, 0.9).unwrap();
        assert_eq!(st.candidates(), 0, "the per-chainage fallback");
        assert!(worst_against_oracle(&l, &f, 0.1, 0.9, 9) == 0.0);
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(24))]
        #[test]
        fn any_fan_inside_gets_the_oracles_points(x in -2.0..2.0f64, y in -0.5..2.5f64, theta in -3.2..3.2f64,
                fov in 0.1..2.6f64, k in 0usize..3, a in 0.0..1.0f64, b in 0.0..1.0f64) {
            let l = masonry_lining(300);
            let f = fan([x, y], theta, fov, 200);
            let c0 = 2.0 + 0.5 * k as f64;
            let (lo, hi) = (a.min(b), a.max(b));
            let worst = worst_against_oracle(&l, &f, c0 + 0.4999 * lo, c0 + 0.4999 * hi, 8);
            prop_assert!(worst < 1e-9, "{worst}");
        }
    }
}
