//! A lining lofted through measured sections: the [`LiningSurface`] of the
//! measured model (SPEC.md, "Lining models": a lining curve every
//! `section_spacing_m`, interpolated along the chainage).
//!
//! # Interpolation along the chainage
//! Between two sections at chainages `c0 < c1` both curves are resampled at
//! the same arc *fractions* (the union of the fractions of both curves'
//! vertices, so each resampled curve is its section exactly), and the curve
//! at `c = c0 + t (c1 - c0)` is vertex by vertex `(1 - t) A_j + t B_j`. A
//! feature that moves along the arc between sections (a niche, the edge of a
//! lay-by) so moves smoothly instead of fading out at one place and in at
//! another. Fractions closer than 10 nm of arc merge. Outside the first and
//! the last section the end section is held (a prism), so a ray or a point
//! just beyond the data still has a lining.
//!
//! The interpolated curves are not checked one by one (that would cost a
//! self-intersection test per scan line): [`Lofted::new`] checks the curve
//! halfway between each pair of neighbours, which catches sections too
//! unlike each other to interpolate (reversed, rotated, jumbled).
//!
//! # Casting a 3-D ray
//! A ray's section projection is cast against the curve at the chainage of
//! the current guess, which gives a new ray parameter and so a new chainage;
//! the iteration `s <- F(s)` is accelerated by the secant on `F(s) - s` and
//! stops when the chainage moves less than 0.1 nm. A ray in a section plane
//! needs one cast (exact); an oblique one a few. Each step interpolates one
//! curve and scans its segments (O(vertices), some 10-20 us for 1 500: one
//! query does not pay for the curve's grid); the pixel mapping of a scan line
//! should instead take [`Lofted::section_at`] once and cast all its rays in
//! 2-D through the grid. [`LiningSurface::surface_from_world`] scans likewise:
//! project many points of one chainage through `section_at` too.
//!
//! # Example
//! ```
//! use tunnelrecon_geometry::lining::{LiningSurface, Ray3};
//! use tunnelrecon_geometry::{BlockFrame, LiningPolyline, Lofted};
//! // an arch from 0.16 rad below the left springing to as far below the right one
//! let arch = |r: f64| LiningPolyline::new((0..=60).map(|k| {
//!     let a = std::f64::consts::FRAC_PI_2 + 1.73 * (1.0 - k as f64 / 30.0);
//!     [r * a.cos(), r * a.sin()]
//! }).collect()).unwrap();
//! let frame = BlockFrame::new([350_000.0, 4_800_000.0, 500.0], [1.0, 0.0, 0.0], 0.0).unwrap();
//! let lining = Lofted::new(frame, vec![(0.0, arch(5.0)), (10.0, arch(5.5))]).unwrap();
//! // straight up from the axis at chainage 4 m: radius 5.2 m, interpolated
//! let hit = lining.cast(&Ray3 { origin_world: [350_004.0, 4_800_000.0, 500.0], dir_world: [0.0, 0.0, 1.0] }).unwrap();
//! assert!((hit.range_m - 5.2).abs() < 1e-9 && (hit.chainage_m - 4.0).abs() < 1e-12);
//! ```

use crate::alignment::StraightAlignment;
use crate::lining::{LiningSurface, Ray3, SurfaceHit, SurfacePoint};
use crate::polyline::{length, lerp, LiningPolyline, REPEATED_M};
use crate::profile::{Profile, ProfileModel};
use crate::v3::{dot, norm};
use crate::{GeometryError, P2, P3};
use std::borrow::Cow;

/// Arc fractions of two sections closer than this (m of arc) merge.
const MERGE_M: f64 = 1e-8;
/// The 3-D cast stops when the chainage moves less than this (m).
const CONVERGED_M: f64 = 1e-10;
/// ... or gives up (`None`) after this many section casts.
const MAX_CASTS: usize = 64;

/// Measured sections at increasing chainages along one straight axis, the
/// surface between them interpolated (see the module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct Lofted {
    alignment: StraightAlignment,
    chainages_m: Vec<f64>,
    sections: Vec<LiningPolyline>,
    /// per interval `k`: sections `k` and `k + 1` resampled at the same arc fractions
    pairs: Vec<(Vec<P2>, Vec<P2>)>,
}

/// Where a chainage falls.
pub(crate) enum Span {
    /// on or beyond an end section: that section, held
    Held(usize),
    /// between sections `k` and `k + 1`, at fraction `t`
    Between(usize, f64),
}

/// Cumulative arc length at each vertex of an open polyline.
fn cumulative_m(p: &[P2]) -> Vec<f64> {
    let mut s = 0.0;
    std::iter::once(0.0)
        .chain(p.windows(2).map(|w| {
            s += length([w[1][0] - w[0][0], w[1][1] - w[0][1]]);
            s
        }))
        .collect()
}

/// The open polyline `p` at the arc fractions `f` (increasing, 0 to 1).
fn resample(p: &[P2], f: &[f64]) -> Vec<P2> {
    let cum = cumulative_m(p);
    let total = cum[cum.len() - 1];
    let mut k = 0;
    f.iter()
        .map(|&x| {
            let s = x * total;
            while k + 2 < p.len() && cum[k + 1] < s {
                k += 1;
            }
            lerp(p[k], p[k + 1], ((s - cum[k]) / (cum[k + 1] - cum[k])).clamp(0.0, 1.0))
        })
        .collect()
}

/// Both sections at the union of their vertices' arc fractions.
fn resample_pair(a: &[P2], b: &[P2]) -> (Vec<P2>, Vec<P2>) {
    let (ca, cb) = (cumulative_m(a), cumulative_m(b));
    let (la, lb) = (ca[ca.len() - 1], cb[cb.len() - 1]);
    let mut all: Vec<f64> = ca.iter().map(|s| s / la).chain(cb.iter().map(|s| s / lb)).collect();
    all.sort_by(f64::total_cmp);
    let tol = MERGE_M / la.min(lb);
    let mut f = vec![0.0];
    for x in all {
        if x - f[f.len() - 1] >= tol && 1.0 - x >= tol {
            f.push(x);
        }
    }
    f.push(1.0);
    (resample(a, &f), resample(b, &f))
}

/// The curve at fraction `t` between the resampled pair, vertex by vertex
/// (a vertex that lands on its predecessor is dropped).
fn interpolate(pair: &(Vec<P2>, Vec<P2>), t: f64) -> Vec<P2> {
    let mut out: Vec<P2> = Vec::with_capacity(pair.0.len());
    for (a, b) in pair.0.iter().zip(&pair.1) {
        let p = lerp(*a, *b, t);
        if out.last().is_none_or(|q| length([p[0] - q[0], p[1] - q[1]]) > REPEATED_M) {
            out.push(p);
        }
    }
    out
}

impl Lofted {
    /// The lining through `sections` (chainage in m, the curve in the
    /// section coordinates of `alignment` there).
    ///
    /// # Errors
    /// No section; a chainage that is not finite or not after the one
    /// before; neighbours whose halfway curve is not a valid lining.
    pub fn new(alignment: StraightAlignment, sections: Vec<(f64, LiningPolyline)>) -> Result<Self, GeometryError> {
        if sections.is_empty() {
            return Err(GeometryError::Degenerate { reason: "a lofted lining needs at least one section".into() });
        }
        for (i, (c, _)) in sections.iter().enumerate() {
            if !c.is_finite() {
                return Err(GeometryError::BadSection { index: i, reason: format!("chainage {c} is not finite") });
            }
            if i > 0 && !(*c > sections[i - 1].0) {
                return Err(GeometryError::BadSection {
                    index: i,
                    reason: format!(
                        "chainage {c} m is not after section {}'s {} m: give the sections in increasing chainage",
                        i - 1,
                        sections[i - 1].0
                    ),
                });
            }
        }
        let (chainages_m, sections): (Vec<f64>, Vec<LiningPolyline>) = sections.into_iter().unzip();
        let pairs: Vec<_> = sections.windows(2).map(|w| resample_pair(w[0].points_m(), w[1].points_m())).collect();
        for (k, pair) in pairs.iter().enumerate() {
            LiningPolyline::new(interpolate(pair, 0.5)).map_err(|e| GeometryError::BadSection {
                index: k + 1,
                reason: format!(
                    "halfway from section {k} the interpolated curve is not a lining ({e}): \
                     the two sections are too unlike each other to interpolate"
                ),
            })?;
        }
        Ok(Lofted { alignment, chainages_m, sections, pairs })
    }

    /// The straight axis whose section coordinates the curves use.
    pub fn alignment(&self) -> &StraightAlignment {
        &self.alignment
    }

    /// The chainages of the sections (m, increasing).
    pub fn chainages_m(&self) -> &[f64] {
        &self.chainages_m
    }

    /// The sections (as given).
    pub(crate) fn sections_ref(&self) -> &[LiningPolyline] {
        &self.sections
    }

    /// Interval `k`'s two sections resampled at the same arc fractions.
    pub(crate) fn pair(&self, k: usize) -> (&[P2], &[P2]) {
        (&self.pairs[k].0, &self.pairs[k].1)
    }

    pub(crate) fn span(&self, chainage_m: f64) -> Span {
        let last = self.chainages_m.len() - 1;
        if !(chainage_m > self.chainages_m[0]) {
            return Span::Held(0);
        }
        if !(chainage_m < self.chainages_m[last]) {
            return Span::Held(last);
        }
        let k = self.chainages_m.partition_point(|&c| c <= chainage_m) - 1;
        let (c0, c1) = (self.chainages_m[k], self.chainages_m[k + 1]);
        Span::Between(k, (chainage_m - c0) / (c1 - c0))
    }

    /// The lining curve at a chainage (section coordinates): a section, or
    /// the interpolation between two, in O(vertices). Cast a scan line's
    /// rays against it in 2-D.
    pub fn section_at(&self, chainage_m: f64) -> LiningPolyline {
        match self.span(chainage_m) {
            Span::Held(i) => self.sections[i].clone(),
            Span::Between(k, t) => LiningPolyline::from_valid(interpolate(&self.pairs[k], t)),
        }
    }

    /// How the section point at fixed arc moves with the chainage,
    /// `d(x, y)/d chainage` (arc in `[0, perimeter)`; zero where a section is held).
    fn point_rate(&self, s: SurfacePoint) -> P2 {
        let Span::Between(k, t) = self.span(s.chainage_m) else {
            return [0.0, 0.0];
        };
        let (a, b) = &self.pairs[k];
        let dc = self.chainages_m[k + 1] - self.chainages_m[k];
        // the closed ring of profile.rs's convention: chord midpoint, right foot, ..., left foot
        let n = a.len();
        let at = |p: &[P2], j: usize| if j == 0 { lerp(p[0], p[n - 1], 0.5) } else { p[n - j] };
        let r = |j: usize| lerp(at(a, j), at(b, j), t);
        let dr = |j: usize| {
            let (p, q) = (at(a, j), at(b, j));
            [(q[0] - p[0]) / dc, (q[1] - p[1]) / dc]
        };
        let m = n + 1;
        let len = |j: usize| {
            let (p, q) = (r(j), r((j + 1) % m));
            length([q[0] - p[0], q[1] - p[1]])
        };
        let per: f64 = (0..m).map(len).sum();
        let arc = s.arc_m.rem_euclid(per);
        // p = R_j + (arc - S_j) u_j, so dp = dR_j - dS_j u_j + (arc - S_j) du_j
        let (mut s_j, mut ds_j) = (0.0, 0.0);
        for j in 0..m {
            let l = len(j);
            if l == 0.0 {
                continue;
            }
            let (p, q) = (r(j), r((j + 1) % m));
            let u = [(q[0] - p[0]) / l, (q[1] - p[1]) / l];
            let (d0, d1) = (dr(j), dr((j + 1) % m));
            let de = [d1[0] - d0[0], d1[1] - d0[1]];
            let dl = u[0] * de[0] + u[1] * de[1];
            if arc <= s_j + l || j == m - 1 {
                let w = arc - s_j;
                let du = [(de[0] - dl * u[0]) / l, (de[1] - dl * u[1]) / l];
                return [d0[0] - ds_j * u[0] + w * du[0], d0[1] - ds_j * u[1] + w * du[1]];
            }
            s_j += l;
            ds_j += dl;
        }
        [0.0, 0.0]
    }
}

impl LiningSurface for Lofted {
    /// The curve of [`Lofted::section_at`] as the measured model.
    fn profile_at(&self, chainage_m: f64) -> Cow<'_, ProfileModel> {
        Cow::Owned(ProfileModel::Measured(self.section_at(chainage_m)))
    }
    /// See the module docs; `None` when the ray first meets an invert
    /// chord, misses, runs along the axis, or does not converge in 64 casts
    /// (a ray grazing a lining that changes fast along the chainage).
    fn cast(&self, ray: &Ray3) -> Option<SurfaceHit> {
        let f = &self.alignment;
        let o = f.block_from_world(ray.origin_world);
        let d = [dot(ray.dir_world, f.right), dot(ray.dir_world, f.axis), dot(ray.dir_world, f.up)];
        if !(d[0].hypot(d[2]) > 1e-12 * norm(ray.dir_world)) {
            return None;
        }
        let (o2, d2) = ([o[0], o[2]], [d[0], d[2]]);
        let mut s = 0.0;
        let mut previous: Option<(f64, f64)> = None;
        for _ in 0..MAX_CASTS {
            let c = o[1] + s * d[1];
            let hit = self.section_at(c).cast_by_scan(o2, d2)?;
            let f_s = hit.range_m / d2[0].hypot(d2[1]);
            let phi = f_s - s;
            if (phi * d[1]).abs() <= CONVERGED_M {
                let chainage_m = o[1] + f_s * d[1];
                // the surface normal: across the section's tangent and the arc line's tangent along the chainage
                let rate = self.point_rate(SurfacePoint { arc_m: hit.arc_m, chainage_m: c });
                let n = hit.normal;
                let along = -(n[0] * rate[0] + n[1] * rate[1]);
                let l = (1.0 + along * along).sqrt();
                return Some(SurfaceHit {
                    point_world: f.world_from_block([hit.point[0], chainage_m, hit.point[1]]),
                    normal_world: [0, 1, 2].map(|k| (f.right[k] * n[0] + f.axis[k] * along + f.up[k] * n[1]) / l),
                    arc_m: hit.arc_m,
                    chainage_m,
                    range_m: f_s * norm(ray.dir_world),
                });
            }
            let secant = match previous {
                Some((s0, phi0)) if phi != phi0 => s - phi * (s - s0) / (phi - phi0),
                _ => f_s,
            };
            previous = Some((s, phi));
            s = if secant.is_finite() && secant > 0.0 { secant } else { f_s };
        }
        None
    }
    fn world_from_surface(&self, s: SurfacePoint) -> P3 {
        let (p, _) = self.section_at(s.chainage_m).point_at_arc(s.arc_m);
        self.alignment.world_from_block([p[0], s.chainage_m, p[1]])
    }
    /// The closest point of the curve at the point's chainage.
    fn surface_from_world(&self, p: P3) -> Option<SurfacePoint> {
        let l = self.alignment.block_from_world(p);
        Some(SurfacePoint { arc_m: self.section_at(l[1]).arc_of_by_scan([l[0], l[2]]), chainage_m: l[1] })
    }
    /// `[1, sqrt(1 + |d(x, y)/d chainage|^2)]`: the arc is a true length in
    /// every section; along the chainage a fixed arc moves across the
    /// section where the curve changes (arc in `[0, perimeter)`).
    fn metric_at(&self, s: SurfacePoint) -> [f64; 2] {
        let r = self.point_rate(s);
        [1.0, (1.0 + r[0] * r[0] + r[1] * r[1]).sqrt()]
    }
    /// The sections are normal to one straight axis: a scan line casts in
    /// 2-D against [`LiningSurface::profile_at`] (that is, [`Lofted::section_at`]).
    fn sectional_axis(&self) -> Option<&StraightAlignment> {
        Some(&self.alignment)
    }
    fn as_lofted(&self) -> Option<&Lofted> {
        Some(self)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lining::Prismatic;
    use crate::v3::{add, scale, sub};
    use crate::BlockFrame;
    use proptest::prelude::*;
    use std::f64::consts::PI;

    fn frame() -> BlockFrame {
        BlockFrame::new([350_100.0, 4_800_200.0, 512.0], [0.8, 0.6, 0.02], 3.0).unwrap()
    }

    /// A wavy arch of radius about `r_m` about the axis, feet 0.3 rad below the springing.
    fn wavy(r_m: f64, phase: f64, n: usize) -> LiningPolyline {
        LiningPolyline::new(
            (0..n)
                .map(|i| {
                    let a = PI + 0.3 - (PI + 0.6) * i as f64 / (n - 1) as f64;
                    let r = r_m * (1.0 + 0.04 * (3.0 * a + phase).sin() + 0.01 * (8.0 * a).cos());
                    [r * a.cos(), 0.4 + r * a.sin()]
                })
                .collect(),
        )
        .unwrap()
    }

    /// A circle of radius `r_m` about the axis sampled at the same `n` angles whatever the radius.
    fn circle(r_m: f64, n: usize) -> LiningPolyline {
        LiningPolyline::new(
            (0..n)
                .map(|i| {
                    let a = PI + 0.4 - (PI + 0.8) * i as f64 / (n - 1) as f64;
                    [r_m * a.cos(), r_m * a.sin()]
                })
                .collect(),
        )
        .unwrap()
    }

    fn ray(f: &BlockFrame, x: f64, c: f64, y: f64, az: f64, el: f64) -> Ray3 {
        Ray3 {
            origin_world: f.world_from_block([x, c, y]),
            dir_world: [0, 1, 2]
                .map(|k| el.cos() * (az.cos() * f.right[k] + az.sin() * f.up[k]) + el.sin() * f.axis[k]),
        }
    }

    /// The first root of the signed distance along the ray, each point
    /// against the curve at its own chainage: marching in 2 mm steps, then bisection.
    fn brute_cast(l: &Lofted, r: &Ray3) -> f64 {
        let f = l.alignment();
        let g = |s: f64| {
            let b = f.block_from_world(add(r.origin_world, scale(r.dir_world, s)));
            l.section_at(b[1]).signed_distance_m([b[0], b[2]])
        };
        let step = 2e-3 / norm(r.dir_world);
        let mut s = 0.0;
        while g(s + step) < 0.0 {
            s += step;
            assert!(s < 1e4, "the ray never leaves");
        }
        let (mut lo, mut hi) = (s, s + step);
        for _ in 0..80 {
            let mid = 0.5 * (lo + hi);
            if g(mid) < 0.0 {
                lo = mid
            } else {
                hi = mid
            }
        }
        0.5 * (lo + hi) * norm(r.dir_world)
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]
        #[test]
        fn two_identical_sections_are_the_prismatic_lining(x in -1.5..1.5f64, y in -0.5..1.5f64, c in -6.0..18.0f64,
                az in 0.3..2.8f64, el in -1.2..1.2f64, arc in 0.0..30.0f64, cs in -6.0..18.0f64) {
            let p = wavy(5.0, 0.7, 150);
            let lofted = Lofted::new(frame(), vec![(2.0, p.clone()), (12.0, p.clone())]).unwrap();
            let prism = Prismatic::new(ProfileModel::Measured(p), frame());
            let r = ray(&frame(), x, c, y, az, el);
            let (a, b) = (lofted.cast(&r).unwrap(), prism.cast(&r).unwrap());
            prop_assert!(norm(sub(a.point_world, b.point_world)) < 1e-9, "{a:?} vs {b:?}");
            prop_assert!(norm(sub(a.normal_world, b.normal_world)) < 1e-9, "{a:?} vs {b:?}");
            prop_assert!((a.arc_m - b.arc_m).abs() < 1e-9 && (a.chainage_m - b.chainage_m).abs() < 1e-9);
            prop_assert!((a.range_m - b.range_m).abs() < 1e-9);
            let sp = SurfacePoint { arc_m: arc, chainage_m: cs };
            let (wa, wb) = (lofted.world_from_surface(sp), prism.world_from_surface(sp));
            prop_assert!(norm(sub(wa, wb)) < 1e-9);
            let (ba, bb) = (lofted.surface_from_world(wa).unwrap(), prism.surface_from_world(wb).unwrap());
            prop_assert!((ba.arc_m - bb.arc_m).abs() < 1e-9 && (ba.chainage_m - bb.chainage_m).abs() < 1e-9);
            prop_assert!(lofted.metric_at(sp) == [1.0, 1.0]);
            prop_assert_eq!(lofted.sectional_axis(), prism.sectional_axis());
        }

        #[test]
        fn between_concentric_circles_the_radius_is_interpolated(c in -2.0..9.0f64, j in 1..119usize,
                el in -1.0..1.0f64, x in -0.8..0.8f64, y in -0.8..0.8f64, az in 0.2..2.9f64) {
            let (r0, r1, c0, c1) = (4.0, 4.6, 2.0, 5.0);
            // near the world origin: at UTM size the world round trip alone costs 1e-9 m
            let frame = || BlockFrame::new([0.0; 3], [0.8, 0.6, 0.02], 3.0).unwrap();
            let lofted = Lofted::new(frame(), vec![(c0 + 3.0, circle(r0, 120)), (c1 + 3.0, circle(r1, 120))]).unwrap();
            let radius = |c: f64| r0 + (r1 - r0) * ((c - 3.0 - c0) / (c1 - c0)).clamp(0.0, 1.0);
            // from the axis toward a vertex of the circles: the hit is a vertex of the curve at its chainage
            let a = PI + 0.4 - (PI + 0.8) * j as f64 / 119.0;
            for el in [0.0, el] {
                let hit = lofted.cast(&ray(&frame(), 0.0, c + 3.0, 0.0, a, el)).unwrap();
                let b = frame().block_from_world(hit.point_world);
                prop_assert!((b[0].hypot(b[2]) - radius(b[1])).abs() < 1e-9, "el {el}: {b:?} vs {}", radius(b[1]));
            }
            // any ray: the brute-force root along it
            let r = ray(&frame(), x, c + 3.0, y, az, el);
            let hit = lofted.cast(&r).unwrap();
            let want = brute_cast(&lofted, &r);
            prop_assert!((hit.range_m - want).abs() < 1e-7, "{} vs {want}", hit.range_m);
        }
    }

    #[test]
    fn a_ray_through_a_vertex_does_not_slip_between_its_segments() {
        // found by the concentric-circle property: rounding put the crossing
        // just past the end of both segments that meet at the vertex
        let frame = BlockFrame::new([0.0; 3], [0.8, 0.6, 0.02], 3.0).unwrap();
        let lofted = Lofted::new(frame, vec![(5.0, circle(4.0, 120)), (8.0, circle(4.6, 120))]).unwrap();
        let a = PI + 0.4 - (PI + 0.8) * 8.0 / 119.0;
        let hit = lofted.cast(&ray(&frame, 0.0, 5.309226852709502 + 3.0, 0.0, a, 0.0)).unwrap();
        // beyond the last section (chainage 8 m): its circle, held
        assert!((hit.range_m - 4.6).abs() < 1e-9, "{}", hit.range_m);
    }

    #[test]
    fn oblique_casts_between_unlike_sections_find_the_first_root() {
        let lofted = Lofted::new(
            frame(),
            vec![(0.0, wavy(5.0, 0.0, 90)), (0.5, wavy(5.1, 0.5, 130)), (1.0, wavy(4.9, 1.5, 70))],
        )
        .unwrap();
        let mut worst: f64 = 0.0;
        for k in 0..40 {
            let (az, el) = (0.3 + 0.06 * k as f64, -0.9 + 0.045 * k as f64);
            let r = ray(&frame(), 0.3, 0.4, 0.2, az, el);
            let hit = lofted.cast(&r).unwrap();
            worst = worst.max((hit.range_m - brute_cast(&lofted, &r)).abs());
            // on the ray, and on the lining where it says
            let on = lofted.world_from_surface(SurfacePoint { arc_m: hit.arc_m, chainage_m: hit.chainage_m });
            assert!(norm(sub(on, hit.point_world)) < 1e-8);
            assert!(dot(hit.normal_world, r.dir_world) > 0.0);
        }
        assert!(worst < 1e-7, "worst {worst} m from the brute-force root");
    }

    #[test]
    fn metric_and_normal_agree_with_finite_differences() {
        // near the world origin, so that differences of world points keep their digits
        let local = BlockFrame::new([0.0; 3], [0.8, 0.6, 0.02], 0.0).unwrap();
        let lofted = Lofted::new(local, vec![(0.0, wavy(5.0, 0.0, 90)), (2.0, wavy(5.3, 0.9, 130))]).unwrap();
        let h = 1e-6;
        for (arc, c) in [(6.0, 0.7), (9.5, 1.2), (14.0, 0.1), (20.0, 1.9)] {
            let w = |a: f64, c: f64| lofted.world_from_surface(SurfacePoint { arc_m: a, chainage_m: c });
            let along = scale(sub(w(arc, c + h), w(arc, c - h)), 0.5 / h);
            let across = scale(sub(w(arc + h, c), w(arc - h, c)), 0.5 / h);
            let [m_arc, m_c] = lofted.metric_at(SurfacePoint { arc_m: arc, chainage_m: c });
            assert!(
                (norm(along) - m_c).abs() < 1e-6 && (norm(across) - m_arc).abs() < 1e-6,
                "{m_c} vs {}",
                norm(along)
            );
            assert!(m_c > 1.0001, "the sections differ, so the metric is not 1: {m_c}");
            // a ray from the axis to this point: the normal is across both tangents
            let f = lofted.alignment();
            let o = f.world_from_block([0.0, c, 0.4]);
            let hit = lofted.cast(&Ray3 { origin_world: o, dir_world: sub(w(arc, c), o) }).unwrap();
            assert!((hit.arc_m - arc).abs() < 1e-7 && (hit.chainage_m - c).abs() < 1e-9);
            assert!(
                dot(hit.normal_world, along).abs() < 1e-6 * norm(along) && dot(hit.normal_world, across).abs() < 1e-6
            );
        }
    }

    #[test]
    fn beyond_the_ends_the_end_sections_hold() {
        let (a, b) = (wavy(5.0, 0.0, 90), wavy(5.3, 0.9, 130));
        let lofted = Lofted::new(frame(), vec![(0.0, a.clone()), (2.0, b.clone())]).unwrap();
        assert_eq!(lofted.section_at(-5.0), a);
        assert_eq!(lofted.section_at(0.0), a);
        assert_eq!(lofted.section_at(2.0), b);
        assert_eq!(lofted.section_at(f64::NAN), a);
        assert_eq!(lofted.metric_at(SurfacePoint { arc_m: 3.0, chainage_m: 7.0 }), [1.0, 1.0]);
        // the resampled sections are the sections: at t = 0+ the curve is the first one
        let near = lofted.section_at(1e-12);
        for s in [0.5, 4.0, 11.0, 20.0] {
            let (p, q) = (near.point_at_arc(s).0, a.point_at_arc(s).0);
            assert!((p[0] - q[0]).hypot(p[1] - q[1]) < 1e-9);
        }
        let one = Lofted::new(frame(), vec![(4.0, a.clone())]).unwrap();
        assert_eq!(one.section_at(100.0), a);
    }

    #[test]
    fn bad_sections_are_refused_by_index() {
        let a = wavy(5.0, 0.0, 40);
        let e = |s: Vec<(f64, LiningPolyline)>| Lofted::new(frame(), s).unwrap_err().to_string();
        assert!(e(vec![]).contains("at least one section"));
        let msg = e(vec![(0.0, a.clone()), (1.0, a.clone()), (1.0, a.clone())]);
        assert!(msg.starts_with("section 2: chainage 1 m is not after section 1's 1 m"), "{msg}");
        assert!(e(vec![(f64::NAN, a.clone())]).starts_with("section 0: chainage NaN"));
        // the same lining upside down: halfway, every vertex is the centre
        let square = LiningPolyline::new(vec![[-1.0, 0.0], [-1.0, 1.0], [1.0, 1.0], [1.0, 0.0]]).unwrap();
        let flipped = LiningPolyline::new(vec![[1.0, 1.0], [1.0, 0.0], [-1.0, 0.0], [-1.0, 1.0]]).unwrap();
        let msg = e(vec![(0.0, square), (1.0, flipped)]);
        assert!(msg.starts_with("section 1: halfway from section 0") && msg.contains("too unlike"), "{msg}");
    }
}
