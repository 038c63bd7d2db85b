//! The measured lining curve of one section as a [`Profile`]: an open
//! polyline from the foot of the left wall over the crown to the foot of the
//! right wall, in section coordinates (x right, y up, metres), as
//! `profile.json` `lining[].points_m` stores it (SPEC.md, "Lining models").
//!
//! # Why
//! Real linings (horseshoe, polycentric, masonry with niches and lay-bys)
//! are not ellipses; with `model = "measured"` the LiDAR lining itself is the
//! projection surface. Every consumer asks the [`Profile`] contract, so this
//! curve serves calibration, the pixel mapping and the ortho unchanged.
//!
//! # Closing the curve; the arc origin
//! The lining is open (no invert). The curve is closed by the straight
//! *invert chord* between the two feet, so that inside, outside and the
//! signed distance are defined. The arc origin is the chord's midpoint;
//! counter-clockwise from there (the convention of [`crate::profile`]) the
//! arc runs along the right half of the chord to the right foot, up the right
//! wall, over the crown, down the left wall to the left foot and back along
//! the left half of the chord. So the measured lining is the one increasing
//! interval [`LiningPolyline::lining_arcs_m`] = `(chord/2, chord/2 + length)`.
//! A ray whose first hit is on the chord gets `None` from
//! [`Profile::ray_param`] and [`Profile::cast`]: the pixel sees the track bed
//! or the road below the foot of the wall (SPEC.md: counted, not an error).
//!
//! # Index
//! The pixel mapping casts once per pixel, so the segments sit in a uniform
//! grid (each segment in every cell its box touches). The cell side is half
//! the geometric mean of the curve's extent and its mean segment length, so a
//! ray crosses about as many cells as a cell holds segments. A ray walks the
//! cells it crosses (Amanatides & Woo 1987, "A fast voxel traversal
//! algorithm for ray tracing", Eurographics), leaps across the empty square
//! around a cell far from the curve (a chessboard distance transform of the
//! cells), and stops in the first cell that holds a hit; the closest point
//! searches rings of cells around the point. On a 1 500-vertex lining a cast
//! from inside costs about 5 cells and 21 segment tests (some 300 ns, against
//! the ellipse's 55 ns on the same machine).
//! The grid is built on the first query, so a curve used only through
//! [`Profile::point_at_arc`] costs O(vertices).
//!
//! # Signed distance
//! The distance to the closest segment, signed by the closest point's
//! pseudo-normal (the segment's normal, or at a vertex the sum of its two
//! segments' normals: Baerentzen & Aanaes 2005, doi:10.1109/TVCG.2005.49),
//! which is right at reflex corners (niches) where a segment's side is not.
//!
//! # Example
//! ```
//! use tunnelrecon_geometry::polyline::LiningPolyline;
//! use tunnelrecon_geometry::Profile;
//! // a square-ish lining: left foot, two crown corners, right foot
//! let p = LiningPolyline::new(vec![[-2.0, 0.0], [-2.0, 3.0], [2.0, 3.0], [2.0, 0.0]]).unwrap();
//! assert_eq!(p.lining_arcs_m(), (2.0, 12.0)); // half the 4 m chord, then 3 + 4 + 3 m of lining
//! let hit = p.cast([0.0, 1.0], [0.0, 1.0]).unwrap(); // straight up to the crown
//! assert!((hit.range_m - 2.0).abs() < 1e-12 && (hit.arc_m - 7.0).abs() < 1e-12);
//! assert!(p.cast([0.0, 1.0], [0.0, -1.0]).is_none()); // down onto the invert chord
//! ```

use crate::profile::{Profile, RayHit};
use crate::{GeometryError, P2};
use serde::{Deserialize, Serialize};
use std::sync::OnceLock;

/// Consecutive vertices closer than this (m) count as repeated.
pub(crate) const REPEATED_M: f64 = 1e-9;

/// The measured lining curve of one section, closed by its invert chord
/// (see the module docs for the arc convention).
#[derive(Debug, Clone, Deserialize)]
#[serde(try_from = "PolylineRecord")]
pub struct LiningPolyline {
    /// the vertices as given: left foot -> crown -> right foot
    points_m: Vec<P2>,
    /// the closed curve counter-clockwise from the arc origin:
    /// `[chord midpoint, right foot, ..., left foot]`; segment `k` runs from
    /// `ring[k]` to `ring[(k + 1) % ring.len()]`, so the first and the last
    /// segment are the two halves of the chord
    ring: Vec<P2>,
    /// arc coordinate of `ring[k]`; one more entry, the perimeter
    arc_m: Vec<f64>,
    /// outward unit normal of segment `k`
    normal: Vec<P2>,
    bbox: [[f64; 2]; 2],
    /// boxed, so that the curve stays small inside `ProfileModel`
    grid: OnceLock<Box<SegmentGrid>>,
}

/// The record's form: `{"points_m": [[x, y], ...]}`.
#[derive(Deserialize)]
struct PolylineRecord {
    points_m: Vec<P2>,
}

impl Serialize for LiningPolyline {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        #[derive(Serialize)]
        struct Record<'a> {
            points_m: &'a [P2],
        }
        Record { points_m: &self.points_m }.serialize(s)
    }
}

impl TryFrom<PolylineRecord> for LiningPolyline {
    type Error = GeometryError;
    fn try_from(r: PolylineRecord) -> Result<Self, GeometryError> {
        LiningPolyline::new(r.points_m)
    }
}

impl PartialEq for LiningPolyline {
    /// The same vertices (everything else is derived from them).
    fn eq(&self, other: &Self) -> bool {
        self.points_m == other.points_m
    }
}

fn sub(a: P2, b: P2) -> P2 {
    [a[0] - b[0], a[1] - b[1]]
}
fn cross(a: P2, b: P2) -> f64 {
    a[0] * b[1] - a[1] * b[0]
}
fn dot(a: P2, b: P2) -> f64 {
    a[0] * b[0] + a[1] * b[1]
}
/// `|v|` by `sqrt`: libm's `hypot` (safe against overflow that metres never
/// reach) costs more than the rest of building a curve.
pub(crate) fn length(v: P2) -> f64 {
    (v[0] * v[0] + v[1] * v[1]).sqrt()
}
pub(crate) fn lerp(a: P2, b: P2, t: f64) -> P2 {
    [a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])]
}

impl LiningPolyline {
    /// [`Profile::point_at_arc`] for arcs visited in order (a column of an
    /// ortho): `hint` is the segment of the previous call and is walked
    /// from instead of searched for. The same point and normal, bit for bit.
    pub fn point_at_arc_near(&self, arc_m: f64, hint: &mut usize) -> (P2, P2) {
        let s = arc_m.rem_euclid(self.perimeter_m());
        let m = self.ring.len();
        // the segment `point_at_arc` picks: the last k in 1..m with arc_m[k] <= s, or 0
        let mut k = (*hint).min(m - 1);
        while k < m - 1 && self.arc_m[k + 1] <= s {
            k += 1;
        }
        while k > 0 && !(self.arc_m[k] <= s) {
            k -= 1;
        }
        *hint = k;
        self.at_arc_on(k, s)
    }

    fn at_arc_on(&self, k: usize, s: f64) -> (P2, P2) {
        let (a, b) = self.segment(k);
        let u = (s - self.arc_m[k]) / (self.arc_m[k + 1] - self.arc_m[k]);
        (lerp(a, b, u), self.normal[k])
    }

    /// The lining curve through `points_m`, ordered left foot -> crown ->
    /// right foot (section coordinates, m).
    ///
    /// # Errors
    /// Fewer than 3 points; a non-finite coordinate; consecutive vertices
    /// closer than 1 nm; feet that coincide; a curve that, closed by its
    /// invert chord, folds back, crosses itself or the chord (named vertex),
    /// runs from the right foot to the left (reversed) or encloses no area.
    pub fn new(points_m: Vec<P2>) -> Result<Self, GeometryError> {
        let n = points_m.len();
        if n < 3 {
            return Err(GeometryError::TooFewPoints { n, min: 3 });
        }
        if let Some(index) = points_m.iter().position(|p| !(p[0].is_finite() && p[1].is_finite())) {
            return Err(GeometryError::NonFinite { index });
        }
        for i in 1..n {
            let d = sub(points_m[i], points_m[i - 1]);
            if d[0].hypot(d[1]) <= REPEATED_M {
                return Err(GeometryError::BadVertex {
                    index: i,
                    reason: format!("repeats vertex {} (closer than 1 nm); drop one of them", i - 1),
                });
            }
        }
        let feet = sub(points_m[n - 1], points_m[0]);
        if feet[0].hypot(feet[1]) <= REPEATED_M {
            return Err(GeometryError::BadVertex {
                index: n - 1,
                reason: "the feet coincide (the last vertex is the first); give the lining open, foot to foot".into(),
            });
        }
        let p = LiningPolyline::from_valid(points_m);
        p.check_simple()?;
        let twice_area: f64 = (0..p.ring.len()).map(|k| cross(p.ring[k], p.ring[(k + 1) % p.ring.len()])).sum();
        if !(twice_area > 0.0) {
            return Err(GeometryError::Degenerate {
                reason: format!(
                    "the lining polyline closed by its invert chord has signed area {:.6} m^2: it must run \
                     left foot -> crown -> right foot (reverse the points if they run right to left)",
                    -0.5 * twice_area
                ),
            });
        }
        Ok(p)
    }

    /// The curve through vertices already known to be valid (or derived
    /// from valid ones: a translation, an interpolation between sections).
    pub(crate) fn from_valid(points_m: Vec<P2>) -> Self {
        let n = points_m.len();
        let mid = lerp(points_m[0], points_m[n - 1], 0.5);
        let ring: Vec<P2> = std::iter::once(mid).chain(points_m.iter().rev().copied()).collect();
        let m = ring.len();
        let mut arc_m = Vec::with_capacity(m + 1);
        let mut normal = Vec::with_capacity(m);
        let mut s = 0.0;
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        for k in 0..m {
            let e = sub(ring[(k + 1) % m], ring[k]);
            let l = length(e);
            arc_m.push(s);
            s += l;
            normal.push([e[1] / l, -e[0] / l]);
            for a in 0..2 {
                lo[a] = lo[a].min(ring[k][a]);
                hi[a] = hi[a].max(ring[k][a]);
            }
        }
        arc_m.push(s);
        LiningPolyline { points_m, ring, arc_m, normal, bbox: [[lo[0], hi[0]], [lo[1], hi[1]]], grid: OnceLock::new() }
    }

    /// The vertices as given: left foot -> crown -> right foot (m).
    pub fn points_m(&self) -> &[P2] {
        &self.points_m
    }

    /// The arc range of the measured lining (right foot, left foot), m; the
    /// rest of the perimeter is the invert chord.
    pub fn lining_arcs_m(&self) -> (f64, f64) {
        (self.arc_m[1], self.arc_m[self.ring.len() - 1])
    }

    /// The same curve moved by `d_m` (section coordinates, m).
    pub fn translated(&self, d_m: P2) -> LiningPolyline {
        LiningPolyline::from_valid(self.points_m.iter().map(|p| [p[0] + d_m[0], p[1] + d_m[1]]).collect())
    }

    fn grid(&self) -> &SegmentGrid {
        self.grid.get_or_init(|| Box::new(SegmentGrid::new(&self.ring, self.bbox, self.perimeter_m())))
    }

    fn segment(&self, k: usize) -> (P2, P2) {
        (self.ring[k], self.ring[(k + 1) % self.ring.len()])
    }

    fn is_chord(&self, k: usize) -> bool {
        k == 0 || k == self.ring.len() - 1
    }

    /// The closest point: its segment, the fraction along it, the squared distance.
    fn closest(&self, p: P2) -> (usize, f64, f64) {
        self.grid().closest(p)
    }

    /// The first crossing of the ray: ray parameter, segment, fraction along it.
    fn first_hit(&self, origin: P2, dir: P2) -> Option<(f64, usize, f64)> {
        self.grid().first_hit(origin, dir)
    }

    /// [`Profile::cast`] by a scan of every segment, without the grid: for
    /// one query on a curve made for it (a lofted lining's 3-D cast), where
    /// building the grid would cost more than the scan.
    pub(crate) fn cast_by_scan(&self, origin: P2, dir: P2) -> Option<RayHit> {
        let mut best: Option<(f64, usize, f64)> = None;
        for k in 0..self.ring.len() {
            let (a, b) = self.segment(k);
            if let Some((s, u)) = ray_crossing(origin, dir, a, sub(b, a)) {
                if best.is_none_or(|b| s < b.0) {
                    best = Some((s, k, u));
                }
            }
        }
        self.hit_of(origin, dir, best?)
    }

    /// [`Profile::arc_of`] by a scan of every segment (see [`Self::cast_by_scan`]).
    pub(crate) fn arc_of_by_scan(&self, p: P2) -> f64 {
        let (mut k, mut t, mut d2) = (0, 0.0, f64::INFINITY);
        for j in 0..self.ring.len() {
            let (a, b) = self.segment(j);
            let (tj, dj) = closest_on(p, a, sub(b, a));
            if dj < d2 {
                (k, t, d2) = (j, tj, dj);
            }
        }
        self.arc_on(k, t)
    }

    /// The hit `(s, k, u)` as the profile reports it: none on the chord.
    fn hit_of(&self, origin: P2, dir: P2, (s, k, u): (f64, usize, f64)) -> Option<RayHit> {
        if self.is_chord(k) {
            return None;
        }
        Some(RayHit {
            range_m: s * length(dir),
            point: [origin[0] + s * dir[0], origin[1] + s * dir[1]],
            normal: self.normal[k],
            arc_m: self.arc_on(k, u),
        })
    }

    /// The arc coordinate of the point at fraction `u` of segment `k`.
    fn arc_on(&self, k: usize, u: f64) -> f64 {
        let s = self.arc_m[k] + u * (self.arc_m[k + 1] - self.arc_m[k]);
        if s >= self.perimeter_m() {
            s - self.perimeter_m()
        } else {
            s
        }
    }

    /// Refuses folds and crossings of the closed curve, naming the vertex.
    fn check_simple(&self) -> Result<(), GeometryError> {
        let (m, n) = (self.ring.len(), self.points_m.len());
        // polyline order of ring segment k: segment i joins vertices i and
        // i + 1; the chord (both halves) comes last, as i = n - 1
        let order = |k: usize| if self.is_chord(k) { n - 1 } else { n - 1 - k };
        let name = |i: usize| {
            if i == n - 1 {
                format!("the invert chord (vertex {} to vertex 0)", n - 1)
            } else {
                format!("segment {i}-{}", i + 1)
            }
        };
        // at ring vertex k (polyline vertex n - k), segments k - 1 and k
        for k in 1..m {
            let (a, b) = self.segment(k - 1);
            let (_, c) = self.segment(k);
            let (e0, e1) = (sub(b, a), sub(c, b));
            if cross(e0, e1) == 0.0 && dot(e0, e1) < 0.0 {
                return Err(GeometryError::BadVertex {
                    index: n - k,
                    reason: "the curve folds back on itself here".into(),
                });
            }
        }
        let mut worst: Option<(usize, usize)> = None;
        self.grid().for_each_pair(|k, l| {
            let adjacent = (k + 1) % m == l || (l + 1) % m == k;
            if k == l || adjacent || (self.is_chord(k) && self.is_chord(l)) {
                return;
            }
            let ((a, b), (c, d)) = (self.segment(k), self.segment(l));
            if segments_touch(a, b, c, d) {
                let (i, j) = (order(k).min(order(l)), order(k).max(order(l)));
                if worst.is_none_or(|w| (j, i) < (w.1, w.0)) {
                    worst = Some((i, j));
                }
            }
        });
        match worst {
            None => Ok(()),
            Some((i, j)) => {
                let index = if j == n - 1 { i } else { j };
                let other = if j == n - 1 { name(j) } else { name(i) };
                Err(GeometryError::BadVertex {
                    index,
                    reason: format!("{} crosses {other}: the lining must not cross itself", name(index)),
                })
            }
        }
    }
}

/// Whether the closed segments `ab` and `cd` share a point.
fn segments_touch(a: P2, b: P2, c: P2, d: P2) -> bool {
    let o = |p: P2, q: P2, r: P2| cross(sub(q, p), sub(r, p));
    let (o1, o2, o3, o4) = (o(a, b, c), o(a, b, d), o(c, d, a), o(c, d, b));
    let within = |p: P2, q: P2, r: P2| {
        r[0] >= p[0].min(q[0]) && r[0] <= p[0].max(q[0]) && r[1] >= p[1].min(q[1]) && r[1] <= p[1].max(q[1])
    };
    (o1.signum() * o2.signum() < 0.0 && o3.signum() * o4.signum() < 0.0)
        || (o1 == 0.0 && within(a, b, c))
        || (o2 == 0.0 && within(a, b, d))
        || (o3 == 0.0 && within(c, d, a))
        || (o4 == 0.0 && within(c, d, b))
}

impl Profile for LiningPolyline {
    fn signed_distance_m(&self, p: P2) -> f64 {
        let (k, t, d2) = self.closest(p);
        if d2 == 0.0 {
            return 0.0;
        }
        let m = self.ring.len();
        let n = self.normal[k];
        let pseudo = if t <= 0.0 {
            let q = self.normal[(k + m - 1) % m];
            [n[0] + q[0], n[1] + q[1]]
        } else if t >= 1.0 {
            let q = self.normal[(k + 1) % m];
            [n[0] + q[0], n[1] + q[1]]
        } else {
            n
        };
        let (a, b) = self.segment(k);
        let d = d2.sqrt();
        if dot(sub(p, lerp(a, b, t)), pseudo) > 0.0 {
            d
        } else {
            -d
        }
    }
    /// The ray's first crossing of the lining; `None` when it first meets
    /// the invert chord (the ray passes the foot of the wall) or misses.
    fn ray_param(&self, origin: P2, dir: P2) -> Option<f64> {
        let (s, k, _) = self.first_hit(origin, dir)?;
        (!self.is_chord(k)).then_some(s)
    }
    /// The normal of the segment that [`Profile::point_at_arc`] gives for
    /// the point's arc coordinate.
    fn normal_at(&self, p: P2) -> P2 {
        self.point_at_arc(self.arc_of(p)).1
    }
    fn arc_of(&self, p: P2) -> f64 {
        let (k, t, _) = self.closest(p);
        self.arc_on(k, t)
    }
    fn point_at_arc(&self, arc_m: f64) -> (P2, P2) {
        let s = arc_m.rem_euclid(self.perimeter_m());
        let m = self.ring.len();
        let k = (self.arc_m[1..m].partition_point(|&a| a <= s)).min(m - 1);
        self.at_arc_on(k, s)
    }
    fn perimeter_m(&self) -> f64 {
        self.arc_m[self.ring.len()]
    }
    fn bounding_box(&self) -> [[f64; 2]; 2] {
        self.bbox
    }
    /// The arc range of the measured lining above the floor: from where the
    /// right wall first rises above it (or the right foot, when that is
    /// above) to where the left wall last drops to it (or the left foot).
    /// `None` when the floor is not within the curve's height.
    fn arcs_above(&self, floor_y_m: f64) -> Option<(f64, f64)> {
        let [_, [y_lo, y_hi]] = self.bbox;
        if !(floor_y_m >= y_lo && floor_y_m < y_hi) {
            return None;
        }
        let last = self.ring.len() - 1; // the left foot; ring[1] is the right foot
        let y = |k: usize| self.ring[k][1];
        let cut = |k: usize| self.arc_on(k, (floor_y_m - y(k)) / (y(k + 1) - y(k)));
        let lo = if y(1) > floor_y_m {
            self.arc_m[1]
        } else {
            let k = (1..last).find(|&k| y(k) <= floor_y_m && y(k + 1) > floor_y_m)?;
            cut(k)
        };
        let hi = if y(last) > floor_y_m {
            self.arc_m[last]
        } else {
            let k = (1..last).rev().find(|&k| y(k) > floor_y_m && y(k + 1) <= floor_y_m)?;
            cut(k)
        };
        Some((lo, hi))
    }
    /// The first hit on the lining (`None` on the invert chord, as
    /// [`Profile::ray_param`]), its normal and arc from the segment hit.
    fn cast(&self, origin: P2, dir: P2) -> Option<RayHit> {
        self.hit_of(origin, dir, self.first_hit(origin, dir)?)
    }
}

/// The crossing `(s, u)` of the ray `o + s d` (`s > 0`) with the segment
/// `a + u e`: `s = cross(w, e) / den`, `u = cross(w, d) / den`, divided only
/// for a crossing; `u` may miss `[0, 1]` by a rounding, so that a ray through
/// a vertex cannot slip between its two segments.
#[inline]
fn ray_crossing(o: P2, d: P2, a: P2, e: P2) -> Option<(f64, f64)> {
    let den = cross(d, e);
    let w = sub(a, o);
    let (ns, nu) = (cross(w, e), cross(w, d));
    let slack = U_SLACK * den.abs();
    let crossing = if den > 0.0 {
        ns > 0.0 && nu >= -slack && nu <= den + slack
    } else {
        den < 0.0 && ns < 0.0 && nu <= slack && nu >= den - slack
    };
    crossing.then(|| (ns / den, (nu / den).clamp(0.0, 1.0)))
}

/// The closest point of the segment `a + t e` to `p`: `(t, squared distance)`.
#[inline]
fn closest_on(p: P2, a: P2, e: P2) -> (f64, f64) {
    let t = (dot(sub(p, a), e) / dot(e, e)).clamp(0.0, 1.0);
    let q = [p[0] - a[0] - t * e[0], p[1] - a[1] - t * e[1]];
    (t, dot(q, q))
}

/// One segment as a cell stores it: its index, start and direction
/// (copied per cell, so that a cell's segments lie together in memory).
#[derive(Debug, Clone, Copy)]
struct Seg {
    k: u32,
    a: P2,
    e: P2,
}

/// Segments in a uniform grid of square cells (compressed rows: the
/// segments of cell `c` are `seg[start[c]..start[c + 1]]`).
#[derive(Debug, Clone)]
struct SegmentGrid {
    min: P2,
    cell_m: f64,
    nx: usize,
    ny: usize,
    start: Vec<u32>,
    seg: Vec<Seg>,
    /// per cell, how many cells away (Chebyshev) the nearest cell with a
    /// segment is: a ray leaps across the empty square around it
    empty_r: Vec<u32>,
}

/// How far (a fraction of the segment) a ray may pass beyond a segment's
/// end and still hit it: rounding, where two segments meet.
const U_SLACK: f64 = 1e-12;

/// At most this many cells along an axis.
const MAX_CELLS_PER_AXIS: f64 = 256.0;
/// The cell side relative to the geometric mean of extent and segment
/// length (measured on a 1 500-vertex lining: 0.25 to 1 cost the same, 2 more).
const CELL_FACTOR: f64 = 0.5;

impl SegmentGrid {
    fn new(ring: &[P2], bbox: [[f64; 2]; 2], perimeter_m: f64) -> Self {
        let m = ring.len();
        let (w, h) = (bbox[0][1] - bbox[0][0], bbox[1][1] - bbox[1][0]);
        let extent = w.max(h);
        let cell_m = ((extent * perimeter_m / m as f64).sqrt() * CELL_FACTOR).max(extent / MAX_CELLS_PER_AXIS);
        let (nx, ny) = ((w / cell_m) as usize + 1, (h / cell_m) as usize + 1);
        let mut g =
            SegmentGrid { min: [bbox[0][0], bbox[1][0]], cell_m, nx, ny, start: vec![], seg: vec![], empty_r: vec![] };
        // a segment goes into every cell its box (padded against rounding) touches
        let pad = 1e-9 * cell_m;
        let boxes: Vec<_> = (0..m)
            .map(|k| {
                let (a, b) = (ring[k], ring[(k + 1) % m]);
                let lo = g.cell_of([a[0].min(b[0]) - pad, a[1].min(b[1]) - pad]);
                (lo, g.cell_of([a[0].max(b[0]) + pad, a[1].max(b[1]) + pad]))
            })
            .collect();
        let cells_of = |k: usize| {
            let ((i0, j0), (i1, j1)) = boxes[k];
            (j0..=j1).flat_map(move |j| (i0..=i1).map(move |i| j * nx + i))
        };
        let mut start = vec![0u32; nx * ny + 1];
        for k in 0..m {
            for c in cells_of(k) {
                start[c + 1] += 1;
            }
        }
        for c in 0..nx * ny {
            start[c + 1] += start[c];
        }
        let mut seg = vec![Seg { k: 0, a: [0.0; 2], e: [0.0; 2] }; start[nx * ny] as usize];
        let mut fill = start.clone();
        for k in 0..m {
            let (a, b) = (ring[k], ring[(k + 1) % m]);
            for c in cells_of(k) {
                seg[fill[c] as usize] = Seg { k: k as u32, a, e: sub(b, a) };
                fill[c] += 1;
            }
        }
        // the chessboard distance transform, two passes (exact for this metric)
        let mut r: Vec<u32> = (0..nx * ny).map(|c| if start[c + 1] > start[c] { 0 } else { u32::MAX / 2 }).collect();
        for j in 0..ny {
            for i in 0..nx {
                let mut v = r[j * nx + i];
                for (di, dj) in [(-1, 0), (-1, -1), (0, -1), (1, -1)] {
                    let (a, b) = (i as i64 + di, j as i64 + dj);
                    if a >= 0 && (a as usize) < nx && b >= 0 {
                        v = v.min(r[b as usize * nx + a as usize] + 1);
                    }
                }
                r[j * nx + i] = v;
            }
        }
        for j in (0..ny).rev() {
            for i in (0..nx).rev() {
                let mut v = r[j * nx + i];
                for (di, dj) in [(1, 0), (1, 1), (0, 1), (-1, 1)] {
                    let (a, b) = (i as i64 + di, j as i64 + dj);
                    if a >= 0 && (a as usize) < nx && (b as usize) < ny {
                        v = v.min(r[b as usize * nx + a as usize] + 1);
                    }
                }
                r[j * nx + i] = v;
            }
        }
        g.start = start;
        g.seg = seg;
        g.empty_r = r;
        g
    }

    /// The cell holding `p`, clamped to the grid.
    #[inline]
    fn cell_of(&self, p: P2) -> (usize, usize) {
        let (i, j) = self.cell_unclamped(p);
        (i.clamp(0, self.nx as i64 - 1) as usize, j.clamp(0, self.ny as i64 - 1) as usize)
    }

    #[inline]
    fn cell_unclamped(&self, p: P2) -> (i64, i64) {
        // floor without libm's call (the hot loops' bottleneck on plain x86-64)
        let floor = |v: f64| {
            let t = v as i64;
            t - ((t as f64) > v) as i64
        };
        let inv = 1.0 / self.cell_m;
        (floor((p[0] - self.min[0]) * inv), floor((p[1] - self.min[1]) * inv))
    }

    fn in_cell(&self, i: usize, j: usize) -> &[Seg] {
        let c = j * self.nx + i;
        &self.seg[self.start[c] as usize..self.start[c + 1] as usize]
    }

    /// Every pair of segments that share a cell (a pair may come twice).
    fn for_each_pair(&self, mut f: impl FnMut(usize, usize)) {
        for c in 0..self.nx * self.ny {
            let s = &self.seg[self.start[c] as usize..self.start[c + 1] as usize];
            for (x, p) in s.iter().enumerate() {
                for q in &s[x + 1..] {
                    f(p.k as usize, q.k as usize);
                }
            }
        }
    }

    /// The closest point: segment, fraction along it, squared distance.
    fn closest(&self, p: P2) -> (usize, f64, f64) {
        let mut best = (0, 0.0, f64::INFINITY);
        let visit = |best: &mut (usize, f64, f64), i: usize, j: usize| {
            for s in self.in_cell(i, j) {
                let (t, d2) = closest_on(p, s.a, s.e);
                if d2 < best.2 {
                    *best = (s.k as usize, t, d2);
                }
            }
        };
        let (ci, cj) = self.cell_unclamped(p);
        // how far p is from the border of its own cell: every cell of ring r
        // (r >= 1) is at least that plus r - 1 cells away
        let (fx, fy) = (p[0] - self.min[0] - ci as f64 * self.cell_m, p[1] - self.min[1] - cj as f64 * self.cell_m);
        let border = fx.min(self.cell_m - fx).min(fy).min(self.cell_m - fy).max(0.0);
        let (nx, ny) = (self.nx as i64, self.ny as i64);
        let outside = |v: i64, n: i64| if v < 0 { -v } else { (v - n + 1).max(0) };
        let r0 = outside(ci, nx).max(outside(cj, ny));
        let r_max = ci.max(nx - 1 - ci).max(cj).max(ny - 1 - cj);
        for r in r0..=r_max {
            if r >= 1 && best.2.sqrt() <= border + (r - 1) as f64 * self.cell_m {
                break;
            }
            let (i0, i1) = ((ci - r).max(0), (ci + r).min(nx - 1));
            let (j0, j1) = ((cj - r).max(0), (cj + r).min(ny - 1));
            for j in [cj - r, cj + r] {
                if (0..ny).contains(&j) {
                    for i in i0..=i1 {
                        visit(&mut best, i as usize, j as usize);
                    }
                }
                if r == 0 {
                    break;
                }
            }
            for i in [ci - r, ci + r] {
                if r > 0 && (0..nx).contains(&i) {
                    for j in (j0.max(cj - r + 1))..=(j1.min(cj + r - 1)) {
                        visit(&mut best, i as usize, j as usize);
                    }
                }
            }
        }
        best
    }

    /// The first crossing of the ray `o + s d`, `s > 0`: ray parameter,
    /// segment, fraction along it.
    fn first_hit(&self, o: P2, d: P2) -> Option<(f64, usize, f64)> {
        if !(o.iter().chain(&d).all(|v| v.is_finite()) && (d[0] != 0.0 || d[1] != 0.0)) {
            return None;
        }
        // the ray's parameter range within the grid's box
        let (mut s_in, mut s_out) = (0.0f64, f64::INFINITY);
        let size = [self.nx as f64 * self.cell_m, self.ny as f64 * self.cell_m];
        for a in 0..2 {
            if d[a] == 0.0 {
                if o[a] < self.min[a] || o[a] > self.min[a] + size[a] {
                    return None;
                }
            } else {
                let (t0, t1) = ((self.min[a] - o[a]) / d[a], (self.min[a] + size[a] - o[a]) / d[a]);
                s_in = s_in.max(t0.min(t1));
                s_out = s_out.min(t0.max(t1));
            }
        }
        if !(s_in <= s_out) {
            return None;
        }
        let (mut i, mut j) = self.cell_of([o[0] + s_in * d[0], o[1] + s_in * d[1]]);
        // multiplications instead of divisions in the walk
        let inv_d = [1.0 / d[0], 1.0 / d[1]];
        let next = |a: usize, c: usize| {
            if d[a] > 0.0 {
                (self.min[a] + (c + 1) as f64 * self.cell_m - o[a]) * inv_d[a]
            } else if d[a] < 0.0 {
                (self.min[a] + c as f64 * self.cell_m - o[a]) * inv_d[a]
            } else {
                f64::INFINITY
            }
        };
        let (mut tx, mut ty) = (next(0, i), next(1, j));
        let (dtx, dty) = (self.cell_m * inv_d[0].abs(), self.cell_m * inv_d[1].abs());
        let mut best: Option<(f64, usize, f64)> = None;
        loop {
            for g in self.in_cell(i, j) {
                if let Some((s, u)) = ray_crossing(o, d, g.a, g.e) {
                    if best.is_none_or(|b| s < b.0) {
                        best = Some((s, g.k as usize, u));
                    }
                }
            }
            let exit = tx.min(ty);
            if best.is_some_and(|b| b.0 <= exit) || exit > s_out {
                return best;
            }
            let leap = self.empty_r[j * self.nx + i] as f64 - 1.0;
            if leap >= 1.0 {
                // every cell within `leap` of this one is empty: go to where the ray leaves that square
                let bound = |a: usize, c: usize| {
                    let side = if d[a] > 0.0 { c as f64 + 1.0 + leap } else { c as f64 - leap };
                    if d[a] == 0.0 {
                        f64::INFINITY
                    } else {
                        (self.min[a] + side * self.cell_m - o[a]) * inv_d[a]
                    }
                };
                let s = bound(0, i).min(bound(1, j));
                if s > s_out {
                    return best;
                }
                (i, j) = self.cell_of([o[0] + s * d[0], o[1] + s * d[1]]);
                (tx, ty) = (next(0, i), next(1, j));
                continue;
            }
            // step into the neighbour the ray enters first; leaving the grid ends the walk
            let (c, n, t, dt, a) =
                if tx < ty { (&mut i, self.nx, &mut tx, dtx, 0) } else { (&mut j, self.ny, &mut ty, dty, 1) };
            if d[a] > 0.0 && *c + 1 < n {
                *c += 1;
            } else if d[a] < 0.0 && *c > 0 {
                *c -= 1;
            } else {
                return best;
            }
            *t += dt;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::profile::check_profile_contract;
    use proptest::prelude::*;
    use std::f64::consts::PI;

    #[test]
    fn the_walked_point_at_arc_is_the_searched_one_bit_for_bit() {
        // a wiggly arch: arcs visited down, up, and jumping, with ties on vertices
        let pts: Vec<P2> = (0..=400)
            .map(|j| {
                // from the left foot over the crown to the right one
                let t = PI + 0.3 - (PI + 0.6) * j as f64 / 400.0;
                let r = 5.0 + 0.004 * (37.0 * t).sin();
                [r * t.cos(), r * t.sin()]
            })
            .collect();
        let c = LiningPolyline::new(pts).unwrap();
        let p = c.perimeter_m();
        let mut arcs: Vec<f64> = (0..5000).map(|j| p * (1.0 - j as f64 / 5000.0)).collect();
        arcs.extend((0..3000).map(|j| p * j as f64 / 3000.0));
        arcs.extend(c.arc_m.iter().copied());
        arcs.extend((0..500).map(|j| (j as f64 * 7.31) % (1.3 * p) - 0.1 * p));
        let mut hint = 0;
        for a in arcs {
            assert_eq!(c.point_at_arc_near(a, &mut hint), c.point_at_arc(a), "arc {a}");
        }
    }

    /// A smooth star-shaped lining about `c`: radius `r(theta)` with a few
    /// harmonics, from the left foot (angle pi + foot) over the crown to the
    /// right foot (angle -foot), `n` vertices.
    fn star(c: P2, r_m: f64, amp: [f64; 3], foot_rad: f64, n: usize) -> Vec<P2> {
        (0..n)
            .map(|i| {
                let th = PI + foot_rad - (PI + 2.0 * foot_rad) * i as f64 / (n - 1) as f64;
                let r = r_m
                    * (1.0 + amp[0] * (2.0 * th).sin() + amp[1] * (3.0 * th + 1.0).cos() + amp[2] * (7.0 * th).sin());
                [c[0] + r * th.cos(), c[1] + r * th.sin()]
            })
            .collect()
    }

    fn brute_first_hit(p: &LiningPolyline, o: P2, d: P2) -> Option<(f64, usize)> {
        let mut best: Option<(f64, usize)> = None;
        for k in 0..p.ring.len() {
            let (a, b) = p.segment(k);
            let e = sub(b, a);
            let den = cross(d, e);
            if den == 0.0 {
                continue;
            }
            let w = sub(a, o);
            let (s, u) = (cross(w, e) / den, cross(w, d) / den);
            if s > 0.0 && (0.0..=1.0).contains(&u) && best.is_none_or(|b| s < b.0) {
                best = Some((s, k));
            }
        }
        best
    }

    fn brute_distance(p: &LiningPolyline, q: P2) -> f64 {
        (0..p.ring.len())
            .map(|k| {
                let (a, b) = p.segment(k);
                let e = sub(b, a);
                let t = (dot(sub(q, a), e) / dot(e, e)).clamp(0.0, 1.0);
                let v = sub(q, lerp(a, b, t));
                dot(v, v).sqrt()
            })
            .fold(f64::INFINITY, f64::min)
    }

    /// Even-odd rule against every edge: the oracle of the sign.
    fn brute_inside(p: &LiningPolyline, q: P2) -> bool {
        let mut inside = false;
        for k in 0..p.ring.len() {
            let (a, b) = p.segment(k);
            if (a[1] > q[1]) != (b[1] > q[1]) && q[0] < a[0] + (q[1] - a[1]) / (b[1] - a[1]) * (b[0] - a[0]) {
                inside = !inside;
            }
        }
        inside
    }

    fn a_star() -> impl Strategy<Value = (P2, LiningPolyline)> {
        (
            -3.0..3.0f64,
            -3.0..3.0f64,
            2.0..7.0f64,
            -0.06..0.06f64,
            -0.06..0.06f64,
            -0.02..0.02f64,
            0.05..0.6f64,
            3..400usize,
        )
            .prop_map(|(x, y, r, a0, a1, a2, foot, n)| {
                ([x, y], LiningPolyline::new(star([x, y], r, [a0, a1, a2], foot, n)).unwrap())
            })
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]
        #[test]
        fn a_star_shaped_lining_meets_the_profile_contract((c, p) in a_star(), s in -80.0..80.0f64, f in 0.02..0.98f64) {
            // a ray from the star's centre toward a point of the lining hits the lining, not the chord
            let (lo, hi) = p.lining_arcs_m();
            let q = p.point_at_arc(lo + f * (hi - lo)).0;
            let ray = (q[1] - c[1]).atan2(q[0] - c[0]);
            prop_assert_eq!(check_profile_contract(&p, c, s, ray), Ok(()));
            prop_assert_eq!(check_profile_contract(&crate::ProfileModel::Measured(p.clone()), c, s, ray), Ok(()));
        }

        #[test]
        fn the_index_finds_what_a_linear_scan_finds((c, p) in a_star(), ox in -0.9..0.9f64, oy in -0.9..0.9f64,
                ray in -3.2..3.2f64, qx in -1.5..1.5f64, qy in -1.5..1.5f64) {
            let [[xl, xh], [yl, yh]] = p.bounding_box();
            let o = [c[0] + ox * 0.5 * (xh - xl), c[1] + oy * 0.5 * (yh - yl)];
            let d = [ray.cos(), ray.sin()];
            let got = p.first_hit(o, d).map(|(s, k, _)| (s, k));
            let want = brute_first_hit(&p, o, d);
            match (got, want) {
                (Some(g), Some(w)) => prop_assert!((g.0 - w.0).abs() < 1e-12, "{g:?} vs {w:?}"),
                (g, w) => prop_assert_eq!(g, w),
            }
            prop_assert_eq!(p.cast_by_scan(o, d), p.cast(o, d));
            let q = [c[0] + qx * (xh - xl), c[1] + qy * (yh - yl)];
            prop_assert!((p.arc_of_by_scan(q) - p.arc_of(q)).abs() < 1e-9);
            let sd = p.signed_distance_m(q);
            prop_assert!((sd.abs() - brute_distance(&p, q)).abs() < 1e-12, "{sd} vs {}", brute_distance(&p, q));
            prop_assert_eq!(sd < 0.0, brute_inside(&p, q), "sign at {:?}: {}", q, sd);
        }
    }

    /// A horseshoe: crown semicircle of radius r about the origin, walls
    /// arcs of radius 2r tangent to it at (+-r, 0), down to the feet at y = -h.
    struct Horseshoe {
        r: f64,
        h: f64,
    }

    impl Horseshoe {
        fn wall_rad(&self) -> f64 {
            (self.h / (2.0 * self.r)).asin()
        }
        /// the vertices, about `step_m` apart along the curve
        fn points(&self, step_m: f64) -> Vec<P2> {
            let (r, big, w) = (self.r, 2.0 * self.r, self.wall_rad());
            let nw = (big * w / step_m).ceil() as usize;
            let nc = (PI * r / step_m).ceil() as usize;
            let mut pts = vec![];
            // left wall: centre (r - 2r, 0) mirrored = (+r, 0); from the foot up
            for i in 0..nw {
                let a = PI + w - w * i as f64 / nw as f64;
                pts.push([r + big * a.cos(), big * a.sin()]);
            }
            for i in 0..nc {
                let a = PI - PI * i as f64 / nc as f64;
                pts.push([r * a.cos(), r * a.sin()]);
            }
            for i in 0..=nw {
                let a = -w * i as f64 / nw as f64;
                pts.push([-r + big * a.cos(), big * a.sin()]);
            }
            pts
        }
        /// the closed-form arc of a crown point at polar angle a (0..pi)
        fn crown_arc(&self, a: f64) -> f64 {
            let foot_x = -self.r + 2.0 * self.r * self.wall_rad().cos();
            foot_x + 2.0 * self.r * self.wall_rad() + self.r * a
        }
    }

    #[test]
    fn a_finely_sampled_horseshoe_has_the_closed_form_arc_and_hits() {
        let hs = Horseshoe { r: 4.2, h: 1.6 };
        let p = LiningPolyline::new(hs.points(0.01)).unwrap();
        let (w, big) = (hs.wall_rad(), 2.0 * hs.r);
        // arc lengths: the chord, each wall, the crown
        let (lo, hi) = p.lining_arcs_m();
        let foot_x = -hs.r + big * w.cos();
        assert!((lo - foot_x).abs() < 1e-12);
        let lining_m = 2.0 * big * w + PI * hs.r;
        assert!((hi - lo - lining_m).abs() < 1e-3, "lining {} vs {lining_m}", hi - lo);
        let mut worst_arc: f64 = 0.0;
        let mut worst_hit: f64 = 0.0;
        for k in 0..=180 {
            let a = PI * k as f64 / 180.0;
            // a ray from the crown centre at polar angle a: the circle of radius r
            let hit = p.cast([0.0, 0.0], [a.cos(), a.sin()]).unwrap();
            worst_hit = worst_hit.max((hit.range_m - hs.r).abs());
            worst_arc = worst_arc.max((hit.arc_m - hs.crown_arc(a)).abs());
        }
        assert!(worst_hit < 1e-5 && worst_arc < 1e-3, "hit {worst_hit} m, arc {worst_arc} m");
        // rays from (0, -1) onto the right wall: the circle of radius 2r about (-r, 0)
        for k in 0..20 {
            let g = -0.08 + 0.01 * k as f64;
            let (o, d) = ([0.0, -1.0], [g.cos(), g.sin()]);
            let w_o = [o[0] + hs.r, o[1]];
            let b = dot(w_o, d);
            let s = -b + (b * b - dot(w_o, w_o) + big * big).sqrt();
            let hit = p.cast(o, d).unwrap();
            assert!((hit.range_m - s).abs() < 1e-5, "wall ray {g}: {} vs {s}", hit.range_m);
            assert!(hit.normal[0] > 0.98);
        }
        // below the feet the ray meets the invert chord: no point
        assert!(p.cast([0.0, 0.0], [0.3, -1.0]).is_none());
        assert!(p.ray_param([0.0, -1.0], [-1.0, -0.2]).is_none());
        // the floor range at y = -1: both walls cut at the closed form
        let (f0, f1) = p.arcs_above(-1.0).unwrap();
        let cut_rad = (1.0 / big).asin();
        assert!((f0 - (foot_x + big * (w - cut_rad))).abs() < 1e-3, "{f0}");
        assert!((f1 - (lo + lining_m - big * (w - cut_rad))).abs() < 1e-3, "{f1}");
        // below the feet the whole lining is above the floor; off the curve, none
        let (b0, b1) = p.arcs_above(p.bounding_box()[1][0]).unwrap();
        assert!((b0 - lo).abs() < 1e-12 && (b1 - hi).abs() < 1e-12, "{b0} {b1} vs {lo} {hi}");
        assert!(p.arcs_above(-hs.h - 0.01).is_none() && p.arcs_above(hs.r).is_none());
    }

    #[test]
    fn bad_polylines_are_refused_by_vertex() {
        let e = |pts: Vec<P2>| LiningPolyline::new(pts).unwrap_err();
        assert_eq!(e(vec![[0.0, 0.0], [1.0, 1.0]]), GeometryError::TooFewPoints { n: 2, min: 3 });
        assert_eq!(e(vec![[-1.0, 0.0], [0.0, f64::NAN], [1.0, 0.0]]), GeometryError::NonFinite { index: 1 });
        let msg = e(vec![[-1.0, 0.0], [0.0, 1.0], [0.0, 1.0], [1.0, 0.0]]).to_string();
        assert!(msg.contains("vertex 2") && msg.contains("repeats vertex 1"), "{msg}");
        let msg = e(vec![[-1.0, 0.0], [0.0, 1.0], [1.0, 1.0], [-1.0, 0.0]]).to_string();
        assert!(msg.contains("vertex 3") && msg.contains("feet coincide"), "{msg}");
        // a loop: segment 3-4 comes back across segment 1-2
        let msg = e(vec![[-2.0, 0.0], [-2.0, 2.0], [0.0, 3.0], [1.0, 2.0], [-1.0, 2.8], [2.0, 0.0]]).to_string();
        assert!(msg.starts_with("vertex 3: segment 3-4 crosses segment 1-2"), "{msg}");
        // a wall dipping below the chord
        let msg = e(vec![[-2.0, 0.0], [-1.0, 2.0], [1.0, 2.0], [1.5, -1.0], [2.0, 0.0]]).to_string();
        assert!(msg.contains("vertex 2: segment 2-3 crosses the invert chord"), "{msg}");
        let msg = e(vec![[-2.0, 0.0], [0.0, 2.0], [0.0, 1.0], [0.0, 3.0], [2.0, 0.0]]).to_string();
        assert!(msg.starts_with("vertex 2: the curve folds back"), "{msg}");
        // right foot first: reversed
        let msg = e(vec![[2.0, 0.0], [0.0, 2.0], [-2.0, 0.0]]).to_string();
        assert!(msg.contains("left foot -> crown -> right foot"), "{msg}");
    }

    #[test]
    fn serde_is_the_points_and_validates() {
        let p = LiningPolyline::new(vec![[-2.0, 0.0], [-2.0, 3.0], [2.0, 3.0], [2.0, 0.0]]).unwrap();
        let json = serde_json::to_string(&p).unwrap();
        assert_eq!(json, r#"{"points_m":[[-2.0,0.0],[-2.0,3.0],[2.0,3.0],[2.0,0.0]]}"#);
        assert_eq!(serde_json::from_str::<LiningPolyline>(&json).unwrap(), p);
        let bad = serde_json::from_str::<LiningPolyline>(r#"{"points_m":[[0,0],[1,1]]}"#).unwrap_err().to_string();
        assert!(bad.contains("too few points"), "{bad}");
    }

    #[test]
    fn translation_moves_every_answer() {
        let p = LiningPolyline::new(star([0.0, 0.0], 5.0, [0.03, -0.02, 0.01], 0.3, 90)).unwrap();
        let d = [0.7, -1.3];
        let t = p.translated(d);
        let (o, dir) = ([0.2, 0.5], [0.3, 0.8]);
        let (a, b) = (p.cast(o, dir).unwrap(), t.cast([o[0] + d[0], o[1] + d[1]], dir).unwrap());
        assert!((a.range_m - b.range_m).abs() < 1e-12 && (a.arc_m - b.arc_m).abs() < 1e-12);
        assert!((a.point[0] + d[0] - b.point[0]).abs() < 1e-12 && (a.point[1] + d[1] - b.point[1]).abs() < 1e-12);
    }
}
