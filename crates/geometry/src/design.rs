//! Design templates: a tunnel's design cross-section as a chain of straight
//! lines and circular arcs, as a [`Profile`]; its placement on a measured
//! section ([`place`]) and the deviation of the measured lining from it
//! ([`deviation`]: over-break positive, over- and under-break areas).
//!
//! # Why lines and arcs
//! Tunnel designs are drawn as arcs of a few radii (the crown, the haunches,
//! the walls, the invert) and straight pieces, and site engineers read them
//! off the drawing as centre, radius and angles. Any horseshoe or 3-/5-centre
//! polycentric profile is such a chain, and every question the pipeline
//! asks (distance, ray hit, arc length) has a closed form per element, so a
//! design is exact where a sampled polyline would only be close.
//!
//! # The template format (`[profile.design]` of survey.toml)
//! Section coordinates: x right, y up, metres, looking along increasing
//! chainage; the origin `(0, 0)` is the design axis (the point of the drawing
//! that is set out on the tunnel axis, e.g. the crown centre). Elements are
//! listed **counter-clockwise**: from the right foot up the right wall, over
//! the crown, down the left wall, then (closed templates) back along the
//! invert. Each element is a `line` (`from_m`, `to_m`) or an `arc` (`centre_m`,
//! `radius_m`, `from_deg`, `to_deg`: polar angles about the centre,
//! counter-clockwise from +x; `to_deg > from_deg` runs counter-clockwise,
//! `to_deg < from_deg` clockwise, at most 360 degrees).
//!
//! ```toml
//! [profile.design]
//! closed = false            # no invert: closed by the chord between the feet (default true)
//! [[profile.design.element]]  # right wall
//! kind = "arc"
//! centre_m = [-1.0, 0.0]
//! radius_m = 6.0
//! from_deg = -30.0
//! to_deg = 0.0
//! [[profile.design.element]]  # crown
//! kind = "arc"
//! centre_m = [0.0, 0.0]
//! radius_m = 5.0
//! from_deg = 0.0
//! to_deg = 180.0
//! [[profile.design.element]]  # left wall
//! kind = "arc"
//! centre_m = [1.0, 0.0]
//! radius_m = 6.0
//! from_deg = 180.0
//! to_deg = 210.0
//! ```
//!
//! (the horseshoe of [`horseshoe`] with `crown_radius_m = 5`,
//! `wall_radius_m = 6`, `foot_y_m = -3`). [`DesignProfile::new`] checks it
//! once: every number finite, radii positive, sweeps in `(0, 360]` degrees,
//! lines longer than 0.1 mm; consecutive elements meet (the end of one is the
//! start of the next within [`MEET_TOLERANCE_M`], 0.1 mm), and a closed
//! template's last element meets its first; the chain runs counter-clockwise
//! (positive area) and does not turn back on itself; a closed template holds
//! its design axis. The errors name the element, counted from 1 in the
//! order of the file, and the gap: "element 3 (arc) does not meet element 2
//! (line): gap 12.4 mm". Tangent continuity is not required (a horseshoe's
//! wall meets its invert in a kink); the tangent turn at every joint is
//! reported as data ([`DesignProfile::joints`]). Self-intersection (e.g. a
//! wall crossing the invert) is not checked: draw the template as drawn.
//! Gaps below the tolerance are kept as given (a ray may pass a 0.1 mm gap).
//!
//! # Arc convention
//! The one of [`crate::profile`]: arc length counter-clockwise from the
//! invert origin. For a closed template the origin is the point of the curve
//! straight below the design axis (in the template's frame); for an open one
//! (no invert, SPEC "open lining") the curve is closed by the chord between
//! the feet, the origin is the chord's midpoint (as for the measured lining),
//! and a ray whose first hit is on the chord gets no hit
//! ([`Profile::ray_param`] is `None`): the track bed is not lining.
//!
//! # Placement
//! A [`DesignProfile`] carries its placement in the section frame: the
//! template's frame moved by `offset_m` and turned by `rotation_rad`
//! (counter-clockwise, about the design axis). The record form
//! (serde) is the template as given plus the placement, so a record reads
//! back to the same curve (the derived pieces are rebuilt, not stored).

mod deviation;
mod place;
mod shapes;

pub use deviation::{deviation, Deviation, DeviationParams, PointDeviation};
pub use place::{place, PlaceParams, Placement};
pub use shapes::{horseshoe, polycentric3, polycentric5, HorseshoeParams, Polycentric3Params, Polycentric5Params};

use crate::profile::Profile;
use crate::{GeometryError, P2};
use serde::{Deserialize, Serialize};
use std::f64::consts::{PI, TAU};

/// Largest gap between consecutive elements that still counts as meeting (m; 0.1 mm).
pub const MEET_TOLERANCE_M: f64 = 1e-4;

/// Slack of the ray tests at an element's ends (rad, and as a fraction of a
/// line), so that a ray through a joint cannot slip between two elements.
const END_SLACK: f64 = 1e-12;

/// A design template as survey.toml gives it (`[profile.design]`): see the
/// module docs. Checked into a [`DesignProfile`] by [`DesignProfile::new`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DesignTemplate {
    /// `true` (default): the elements close on themselves (the invert is
    /// drawn); `false`: an open lining, closed by the chord between the feet
    #[serde(default = "closed_by_default")]
    pub closed: bool,
    /// the elements, counter-clockwise from the right foot
    pub element: Vec<Element>,
}

fn closed_by_default() -> bool {
    true
}

/// One element of a [`DesignTemplate`], in the template's frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "lowercase")]
pub enum Element {
    /// a straight line from `from_m` to `to_m`
    Line {
        /// start (m)
        from_m: P2,
        /// end (m)
        to_m: P2,
    },
    /// a circular arc about `centre_m` from the polar angle `from_deg` to
    /// `to_deg` (degrees, counter-clockwise from +x; decreasing runs clockwise)
    Arc {
        /// centre (m)
        centre_m: P2,
        /// radius (m)
        radius_m: f64,
        /// polar angle of the start (deg)
        from_deg: f64,
        /// polar angle of the end (deg)
        to_deg: f64,
    },
}

impl Element {
    /// `"line"` or `"arc"`, as the `kind` key spells it.
    pub fn kind(&self) -> &'static str {
        match self {
            Element::Line { .. } => "line",
            Element::Arc { .. } => "arc",
        }
    }

    /// The checked segment, or what is wrong with the element.
    fn segment(&self) -> Result<Seg, String> {
        match *self {
            Element::Line { from_m, to_m } => {
                if !(finite(from_m) && finite(to_m)) {
                    return Err(format!("has a non-finite coordinate: from_m = {from_m:?}, to_m = {to_m:?}"));
                }
                let len = dist(from_m, to_m);
                if len <= MEET_TOLERANCE_M {
                    return Err(format!("is {:.3} mm long: a line needs two distinct ends", len * 1e3));
                }
                Ok(Seg::Line { a: from_m, b: to_m })
            }
            Element::Arc { centre_m, radius_m, from_deg, to_deg } => {
                if !(finite(centre_m) && from_deg.is_finite() && to_deg.is_finite() && radius_m.is_finite()) {
                    return Err(format!(
                        "has a non-finite value: centre_m = {centre_m:?}, radius_m = {radius_m}, \
                         from_deg = {from_deg}, to_deg = {to_deg}"
                    ));
                }
                if radius_m <= 0.0 {
                    return Err(format!("has radius_m = {radius_m}: the radius must be positive"));
                }
                let sweep_deg = to_deg - from_deg;
                if sweep_deg == 0.0 || sweep_deg.abs() > 360.0 {
                    return Err(format!(
                        "sweeps {sweep_deg} deg (from_deg = {from_deg}, to_deg = {to_deg}): \
                         an arc sweeps more than 0 and at most 360 deg"
                    ));
                }
                Ok(Seg::Arc { c: centre_m, r: radius_m, t0: from_deg.to_radians(), sweep: sweep_deg.to_radians() })
            }
        }
    }
}

/// Where two consecutive elements meet: the tangent turn there, as data
/// (0 where the design is tangent-continuous, e.g. crown to haunch; a kink,
/// e.g. a horseshoe's wall to its invert, turns by tens of degrees).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Joint {
    /// the element that starts here, counted from 1
    pub element: usize,
    /// arc coordinate of the joint (m)
    pub arc_m: f64,
    /// turn of the tangent from the previous element to this one (rad,
    /// counter-clockwise positive: positive at a convex kink)
    pub turn_rad: f64,
}

/// A checked design template, placed in a section frame: a [`Profile`].
///
/// Serialized as the template's keys (`closed`, `element`) beside the
/// placement (`offset_m`, `rotation_rad`); reading checks the template again.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "DesignRecord", into = "DesignRecord")]
pub struct DesignProfile {
    template: DesignTemplate,
    offset_m: P2,
    rotation_rad: f64,
    /// the pieces in the template's frame, in arc order from the arc origin
    local: Vec<Piece>,
    /// the same, placed in the section frame
    pieces: Vec<Piece>,
    perimeter_m: f64,
    area_m2: f64,
    joints: Vec<Joint>,
}

/// The record form of a [`DesignProfile`].
#[derive(Serialize, Deserialize)]
struct DesignRecord {
    #[serde(default = "closed_by_default")]
    closed: bool,
    element: Vec<Element>,
    #[serde(default)]
    offset_m: P2,
    #[serde(default)]
    rotation_rad: f64,
}

impl TryFrom<DesignRecord> for DesignProfile {
    type Error = GeometryError;
    fn try_from(r: DesignRecord) -> Result<Self, GeometryError> {
        DesignProfile::new(DesignTemplate { closed: r.closed, element: r.element })?.placed(r.offset_m, r.rotation_rad)
    }
}

impl From<DesignProfile> for DesignRecord {
    fn from(d: DesignProfile) -> Self {
        DesignRecord {
            closed: d.template.closed,
            element: d.template.element,
            offset_m: d.offset_m,
            rotation_rad: d.rotation_rad,
        }
    }
}

impl DesignProfile {
    /// Check a template (see the module docs) into a profile, unplaced
    /// (the section frame is the template's frame).
    ///
    /// # Errors
    /// [`GeometryError::DesignElement`] naming the element (from 1), its
    /// kind and the problem (gap in mm, bad radius, non-finite value);
    /// [`GeometryError::DesignTemplate`] for no elements, a clockwise chain,
    /// an open template whose feet coincide, or a closed one that does not
    /// hold its design axis.
    pub fn new(template: DesignTemplate) -> Result<Self, GeometryError> {
        let els = &template.element;
        if els.is_empty() {
            return Err(GeometryError::DesignTemplate {
                problem: "no elements: give [[profile.design.element]] tables (kind = \"line\" or \"arc\")".into(),
            });
        }
        let named =
            |i: usize, problem: String| GeometryError::DesignElement { element: i + 1, kind: els[i].kind(), problem };
        let segs =
            els.iter().enumerate().map(|(i, e)| e.segment().map_err(|m| named(i, m))).collect::<Result<Vec<_>, _>>()?;
        let n = segs.len();
        for i in 1..n {
            let gap = dist(segs[i - 1].end(), segs[i].start());
            if gap > MEET_TOLERANCE_M {
                return Err(named(i, format!("does not meet element {i} ({}): gap {} mm", els[i - 1].kind(), mm(gap))));
            }
        }
        let closing_gap = dist(segs[n - 1].end(), segs[0].start());
        if template.closed && closing_gap > MEET_TOLERANCE_M {
            return Err(named(
                n - 1,
                format!(
                    "does not meet element 1 ({}): gap {} mm (a closed template ends where it starts; \
                     set closed = false for a lining without invert)",
                    els[0].kind(),
                    mm(closing_gap)
                ),
            ));
        }
        if !template.closed && closing_gap <= MEET_TOLERANCE_M {
            return Err(GeometryError::DesignTemplate {
                problem: "the open template's feet coincide: set closed = true".into(),
            });
        }
        // the joints and their turns, in element order
        let mut turns = Vec::new();
        let pairs = if template.closed { n } else { n - 1 };
        for k in 1..=pairs {
            let (prev, next) = (&segs[k - 1], &segs[k % n]);
            let (t1, t2) = (tangent(prev.normal_end()), tangent(next.normal_start()));
            let turn = cross(t1, t2).atan2(dot(t1, t2));
            if turn.abs() > PI - 1e-3 {
                return Err(named(
                    k % n,
                    format!("turns back on element {k} ({}): turn {:.2} deg", els[k - 1].kind(), turn.to_degrees()),
                ));
            }
            turns.push((k % n, turn));
        }
        // the closed curve: the elements, and the chord of an open template
        let mut pieces: Vec<Piece> = segs.iter().enumerate().map(|(i, s)| Piece::new(*s, Some(i))).collect();
        if !template.closed {
            pieces.push(Piece::new(Seg::Line { a: segs[n - 1].end(), b: segs[0].start() }, None));
        }
        let area_m2: f64 = pieces.iter().map(|p| p.seg.area_term()).sum();
        if !(area_m2 > 0.0) {
            return Err(GeometryError::DesignTemplate {
                problem: format!(
                    "the elements run clockwise (signed area {area_m2:.3} m^2): list them counter-clockwise, \
                     from the right foot over the crown to the left foot"
                ),
            });
        }
        let mut element_start_arc = Vec::with_capacity(pieces.len());
        let mut arc = 0.0;
        for p in &pieces {
            element_start_arc.push(arc);
            arc += p.len_m;
        }
        let perimeter_m = arc;
        set_vertex_normals(&mut pieces);
        // the arc origin: below the design axis (closed), the chord's midpoint (open)
        let (k, s) = if template.closed {
            let axis = [0.0, 0.0];
            let inside = foot(&pieces, axis, false).is_some_and(|f| f.signed_m(axis) < 0.0);
            let hit = if inside { first_hit(&pieces, axis, [0.0, -1.0]) } else { None };
            let Some((_, k, s)) = hit else {
                return Err(GeometryError::DesignTemplate {
                    problem: "the design axis (0, 0) is not inside the closed template: give the element \
                              coordinates relative to the point that is set out on the tunnel axis"
                        .into(),
                });
            };
            (k, s)
        } else {
            (n, 0.5 * pieces[n].len_m)
        };
        let origin_arc = element_start_arc[k] + s;
        let local = split_at(&pieces, k, s);
        let joints = turns
            .into_iter()
            .map(|(e, turn_rad)| Joint {
                element: e + 1,
                arc_m: (element_start_arc[e] - origin_arc).rem_euclid(perimeter_m),
                turn_rad,
            })
            .collect();
        Ok(DesignProfile {
            template,
            offset_m: [0.0, 0.0],
            rotation_rad: 0.0,
            pieces: local.clone(),
            local,
            perimeter_m,
            area_m2,
            joints,
        })
    }

    /// The same template placed with its design axis at `offset_m` (section
    /// frame, m) and turned by `rotation_rad` (counter-clockwise about the
    /// design axis); the placement replaces the current one.
    ///
    /// # Errors
    /// A non-finite offset or rotation.
    pub fn placed(&self, offset_m: P2, rotation_rad: f64) -> Result<Self, GeometryError> {
        if !(finite(offset_m) && rotation_rad.is_finite()) {
            return Err(GeometryError::InvalidParameter {
                name: "offset_m/rotation_rad",
                value: f64::NAN,
                expected: "a finite placement of the design template",
            });
        }
        Ok(self.placed_unchecked(offset_m, rotation_rad))
    }

    fn placed_unchecked(&self, offset_m: P2, rotation_rad: f64) -> Self {
        let (sin, cos) = rotation_rad.sin_cos();
        let mut pieces: Vec<Piece> = self
            .local
            .iter()
            .map(|p| Piece { seg: p.seg.transformed(offset_m, cos, sin, rotation_rad), ..*p })
            .collect();
        set_vertex_normals(&mut pieces);
        DesignProfile { offset_m, rotation_rad, pieces, ..self.clone() }
    }

    /// The same curve moved by `d_m` (section frame, m): how a profile is
    /// carried into another section frame (`ProfileModel::translated`).
    pub fn translated(&self, d_m: P2) -> Self {
        self.placed_unchecked([self.offset_m[0] + d_m[0], self.offset_m[1] + d_m[1]], self.rotation_rad)
    }

    /// The template as given.
    pub fn template(&self) -> &DesignTemplate {
        &self.template
    }

    /// Where the design axis (the template's origin) lies in the section frame (m).
    pub fn offset_m(&self) -> P2 {
        self.offset_m
    }

    /// The template's rotation in the section frame (rad, counter-clockwise).
    pub fn rotation_rad(&self) -> f64 {
        self.rotation_rad
    }

    /// Whether the template is closed (has an invert).
    pub fn is_closed(&self) -> bool {
        self.template.closed
    }

    /// The joints between consecutive elements with their tangent turns
    /// (an open template has none at its feet).
    pub fn joints(&self) -> &[Joint] {
        &self.joints
    }

    /// Area enclosed by the design (m^2; an open template's up to the chord).
    pub fn area_m2(&self) -> f64 {
        self.area_m2
    }

    /// The arc range `(lo, hi)` of the lining itself: the whole perimeter
    /// for a closed template, the elements without the chord for an open one.
    pub fn lining_arcs(&self) -> (f64, f64) {
        if self.template.closed {
            return (0.0, self.perimeter_m);
        }
        let half_chord = self.pieces[0].len_m;
        (half_chord, self.perimeter_m - half_chord)
    }

    /// Signed distance (m, positive outside) of `p` from the lining itself
    /// (without an open template's chord), and the arc of its foot there.
    fn lining_foot(&self, p: P2) -> Option<(f64, Foot)> {
        foot(&self.pieces, p, true).map(|f| (f.signed_m(p), f))
    }

    /// Curvature (1/m, positive where the lining is convex) at an arc.
    fn curvature_at(&self, arc_m: f64) -> f64 {
        self.pieces[self.piece_at(arc_m)].seg.curvature()
    }

    fn piece_at(&self, arc_m: f64) -> usize {
        self.pieces.partition_point(|p| p.arc0_m <= arc_m).saturating_sub(1)
    }

    fn arc_of_foot(&self, f: &Foot) -> f64 {
        let s = self.pieces[f.piece].arc0_m + f.s_m;
        if s >= self.perimeter_m {
            s - self.perimeter_m
        } else {
            s
        }
    }
}

impl Profile for DesignProfile {
    fn signed_distance_m(&self, p: P2) -> f64 {
        foot(&self.pieces, p, false).map_or(f64::NAN, |f| f.signed_m(p))
    }
    fn ray_param(&self, origin: P2, dir: P2) -> Option<f64> {
        let (s, k, _) = first_hit(&self.pieces, origin, dir)?;
        self.pieces[k].element.map(|_| s)
    }
    fn normal_at(&self, p: P2) -> P2 {
        foot(&self.pieces, p, false).map_or([f64::NAN; 2], |f| f.normal)
    }
    fn arc_of(&self, p: P2) -> f64 {
        foot(&self.pieces, p, false).map_or(f64::NAN, |f| self.arc_of_foot(&f))
    }
    fn point_at_arc(&self, arc_m: f64) -> (P2, P2) {
        let s = arc_m.rem_euclid(self.perimeter_m);
        let p = &self.pieces[self.piece_at(s)];
        p.seg.at((s - p.arc0_m).clamp(0.0, p.len_m))
    }
    fn perimeter_m(&self) -> f64 {
        self.perimeter_m
    }
    fn bounding_box(&self) -> [[f64; 2]; 2] {
        let mut b = [[f64::INFINITY, f64::NEG_INFINITY]; 2];
        for p in &self.pieces {
            p.seg.extend_box(&mut b);
        }
        b
    }
    fn arcs_above(&self, floor_y_m: f64) -> Option<(f64, f64)> {
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for p in &self.pieces {
            p.seg.crossings_y(floor_y_m, |s| {
                let a = p.arc0_m + s;
                lo = lo.min(a);
                hi = hi.max(a);
            });
        }
        (lo < hi).then_some((lo, hi))
    }
}

/// One element (or a part of it, or the chord) in arc order.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Piece {
    seg: Seg,
    /// arc coordinate of its start (m)
    arc0_m: f64,
    len_m: f64,
    /// index of its element in the template, `None` for the chord
    element: Option<usize>,
    /// outward pseudo-normal at its start (the mean of the two normals
    /// meeting there): the sign of distances whose foot is that vertex
    vertex_normal: P2,
}

impl Piece {
    fn new(seg: Seg, element: Option<usize>) -> Self {
        Piece { seg, arc0_m: 0.0, len_m: seg.len(), element, vertex_normal: [0.0; 2] }
    }
}

fn set_vertex_normals(pieces: &mut [Piece]) {
    let n = pieces.len();
    for k in 0..n {
        let (a, b) = (pieces[(k + n - 1) % n].seg.normal_end(), pieces[k].seg.normal_start());
        let m = [a[0] + b[0], a[1] + b[1]];
        let l = m[0].hypot(m[1]);
        pieces[k].vertex_normal = [m[0] / l, m[1] / l];
    }
}

/// The pieces in arc order from the point at `s` (m) along piece `k`:
/// piece `k` split there (unless `s` is at one of its ends), arcs from 0.
fn split_at(pieces: &[Piece], k: usize, s: f64) -> Vec<Piece> {
    let n = pieces.len();
    let eps = 1e-9;
    let mut out = Vec::with_capacity(n + 1);
    let (first, last) = if s <= eps {
        (k, None)
    } else if s >= pieces[k].len_m - eps {
        ((k + 1) % n, None)
    } else {
        let (a, b) = pieces[k].seg.split(s);
        out.push(Piece::new(b, pieces[k].element));
        ((k + 1) % n, Some(Piece::new(a, pieces[k].element)))
    };
    for j in 0..n {
        let i = (first + j) % n;
        if last.is_some() && i == k {
            continue;
        }
        out.push(pieces[i]);
    }
    out.extend(last);
    let mut arc = 0.0;
    for p in &mut out {
        p.arc0_m = arc;
        arc += p.len_m;
    }
    set_vertex_normals(&mut out);
    out
}

/// The closest point of the curve (or of the lining alone) to a point.
#[derive(Debug, Clone, Copy)]
struct Foot {
    dist_m: f64,
    point: P2,
    /// outward normal there (the vertex pseudo-normal at a piece's end)
    normal: P2,
    piece: usize,
    /// arc along the piece (m)
    s_m: f64,
}

impl Foot {
    fn signed_m(&self, p: P2) -> f64 {
        let d = (p[0] - self.point[0]) * self.normal[0] + (p[1] - self.point[1]) * self.normal[1];
        if d < 0.0 {
            -self.dist_m
        } else {
            self.dist_m
        }
    }
}

fn foot(pieces: &[Piece], p: P2, lining_only: bool) -> Option<Foot> {
    let n = pieces.len();
    let mut best: Option<Foot> = None;
    for (k, pc) in pieces.iter().enumerate() {
        if lining_only && pc.element.is_none() {
            continue;
        }
        let (d, s, feature) = pc.seg.foot(p);
        if best.is_some_and(|b| b.dist_m <= d) {
            continue;
        }
        let (point, n_seg) = pc.seg.at(s);
        let normal = match feature {
            Feature::Interior => n_seg,
            Feature::Start => pc.vertex_normal,
            Feature::End => pieces[(k + 1) % n].vertex_normal,
        };
        best = Some(Foot { dist_m: d, point, normal, piece: k, s_m: s });
    }
    best
}

/// The first hit `(ray parameter, piece, arc along the piece)` of the ray
/// `origin + s dir`, `s > 0`.
fn first_hit(pieces: &[Piece], origin: P2, dir: P2) -> Option<(f64, usize, f64)> {
    let mut best: Option<(f64, usize, f64)> = None;
    for (k, pc) in pieces.iter().enumerate() {
        pc.seg.ray(origin, dir, |s, along| {
            if s > 0.0 && best.is_none_or(|b| s < b.0) {
                best = Some((s, k, along));
            }
        });
    }
    best
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Feature {
    Interior,
    Start,
    End,
}

/// A line from `a` to `b`, or an arc about `c` of radius `r` from the polar
/// angle `t0` through the signed `sweep` (rad, counter-clockwise positive).
#[derive(Debug, Clone, Copy, PartialEq)]
enum Seg {
    Line { a: P2, b: P2 },
    Arc { c: P2, r: f64, t0: f64, sweep: f64 },
}

impl Seg {
    fn len(&self) -> f64 {
        match *self {
            Seg::Line { a, b } => dist(a, b),
            Seg::Arc { r, sweep, .. } => r * sweep.abs(),
        }
    }

    /// Point and outward normal (right of the direction of travel) at arc `s` along it.
    fn at(&self, s: f64) -> (P2, P2) {
        match *self {
            Seg::Line { a, b } => {
                let l = dist(a, b);
                let t = s / l;
                ([a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])], [(b[1] - a[1]) / l, -(b[0] - a[0]) / l])
            }
            Seg::Arc { c, r, t0, sweep } => {
                let sg = sweep.signum();
                let (sin, cos) = (t0 + sg * s / r).sin_cos();
                ([c[0] + r * cos, c[1] + r * sin], [sg * cos, sg * sin])
            }
        }
    }

    fn start(&self) -> P2 {
        self.at(0.0).0
    }
    fn end(&self) -> P2 {
        self.at(self.len()).0
    }
    fn normal_start(&self) -> P2 {
        self.at(0.0).1
    }
    fn normal_end(&self) -> P2 {
        self.at(self.len()).1
    }

    /// Curvature (1/m): positive for a counter-clockwise (convex) arc.
    fn curvature(&self) -> f64 {
        match *self {
            Seg::Line { .. } => 0.0,
            Seg::Arc { r, sweep, .. } => sweep.signum() / r,
        }
    }

    /// The arc along the arc segment of the polar angle `phi`, `None` outside it.
    fn along_arc(t0: f64, sweep: f64, r: f64, phi: f64) -> Option<f64> {
        let u = ((phi - t0) * sweep.signum()).rem_euclid(TAU);
        (u <= sweep.abs()).then_some(r * u)
    }

    /// Distance to the closest point, its arc along the segment, and which
    /// part of the segment it is.
    fn foot(&self, p: P2) -> (f64, f64, Feature) {
        match *self {
            Seg::Line { a, b } => {
                let e = [b[0] - a[0], b[1] - a[1]];
                let l2 = dot(e, e);
                let t = ((p[0] - a[0]) * e[0] + (p[1] - a[1]) * e[1]) / l2;
                let l = l2.sqrt();
                if t <= 0.0 {
                    (dist(p, a), 0.0, Feature::Start)
                } else if t >= 1.0 {
                    (dist(p, b), l, Feature::End)
                } else {
                    (cross(e, [p[0] - a[0], p[1] - a[1]]).abs() / l, t * l, Feature::Interior)
                }
            }
            Seg::Arc { c, r, t0, sweep } => {
                let v = [p[0] - c[0], p[1] - c[1]];
                let rho = v[0].hypot(v[1]);
                if let Some(s) = Seg::along_arc(t0, sweep, r, v[1].atan2(v[0])) {
                    return ((rho - r).abs(), s, Feature::Interior);
                }
                let (ds, de) = (dist(p, self.start()), dist(p, self.end()));
                if ds <= de {
                    (ds, 0.0, Feature::Start)
                } else {
                    (de, self.len(), Feature::End)
                }
            }
        }
    }

    /// Calls `hit(s, along)` for each intersection `origin + s dir` with the
    /// segment (`along`: arc along the segment), any sign of `s`.
    fn ray(&self, o: P2, d: P2, mut hit: impl FnMut(f64, f64)) {
        match *self {
            Seg::Line { a, b } => {
                let e = [b[0] - a[0], b[1] - a[1]];
                let den = cross(d, e);
                if den == 0.0 {
                    return;
                }
                let w = [a[0] - o[0], a[1] - o[1]];
                let (s, t) = (cross(w, e) / den, cross(w, d) / den);
                if (-END_SLACK..=1.0 + END_SLACK).contains(&t) {
                    hit(s, t.clamp(0.0, 1.0) * dot(e, e).sqrt());
                }
            }
            Seg::Arc { c, r, t0, sweep } => {
                let oc = [o[0] - c[0], o[1] - c[1]];
                let (qa, qb, qc) = (dot(d, d), dot(oc, d), dot(oc, oc) - r * r);
                let disc = qb * qb - qa * qc;
                if qa == 0.0 || disc < 0.0 {
                    return;
                }
                let q = -(qb + qb.signum() * disc.sqrt());
                let roots = if q != 0.0 { [q / qa, qc / q] } else { [0.0, 0.0] };
                let len = self.len();
                for s in roots {
                    let v = [oc[0] + s * d[0], oc[1] + s * d[1]];
                    let u = ((v[1].atan2(v[0]) - t0) * sweep.signum()).rem_euclid(TAU);
                    let along = if u <= sweep.abs() {
                        r * u
                    } else if u <= sweep.abs() + END_SLACK {
                        len
                    } else if u >= TAU - END_SLACK {
                        0.0
                    } else {
                        continue;
                    };
                    hit(s, along);
                }
            }
        }
    }

    /// Calls `at(s)` for each arc `s` along the segment where it crosses the height `y`.
    fn crossings_y(&self, y: f64, mut at: impl FnMut(f64)) {
        match *self {
            Seg::Line { a, b } => {
                if a[1] != b[1] {
                    let t = (y - a[1]) / (b[1] - a[1]);
                    if (0.0..=1.0).contains(&t) {
                        at(t * dist(a, b));
                    }
                }
            }
            Seg::Arc { c, r, t0, sweep } => {
                let v = (y - c[1]) / r;
                if v.abs() <= 1.0 {
                    let phi = v.asin();
                    for ang in [phi, PI - phi] {
                        if let Some(s) = Seg::along_arc(t0, sweep, r, ang) {
                            at(s);
                        }
                    }
                }
            }
        }
    }

    fn extend_box(&self, b: &mut [[f64; 2]; 2]) {
        let mut add = |p: P2| {
            for k in 0..2 {
                b[k][0] = b[k][0].min(p[k]);
                b[k][1] = b[k][1].max(p[k]);
            }
        };
        add(self.start());
        add(self.end());
        if let Seg::Arc { c, r, t0, sweep } = *self {
            for (k, off) in [[r, 0.0], [0.0, r], [-r, 0.0], [0.0, -r]].into_iter().enumerate() {
                if Seg::along_arc(t0, sweep, r, k as f64 * 0.5 * PI).is_some() {
                    add([c[0] + off[0], c[1] + off[1]]);
                }
            }
        }
    }

    /// The segment turned by the angle `rot` (`cos`, `sin`) and moved by `o`.
    fn transformed(&self, o: P2, cos: f64, sin: f64, rot: f64) -> Seg {
        let m = |p: P2| [o[0] + cos * p[0] - sin * p[1], o[1] + sin * p[0] + cos * p[1]];
        match *self {
            Seg::Line { a, b } => Seg::Line { a: m(a), b: m(b) },
            Seg::Arc { c, r, t0, sweep } => Seg::Arc { c: m(c), r, t0: t0 + rot, sweep },
        }
    }

    /// The two parts before and after arc `s` along it (`0 < s < len`).
    fn split(&self, s: f64) -> (Seg, Seg) {
        match *self {
            Seg::Line { a, b } => {
                let m = self.at(s).0;
                (Seg::Line { a, b: m }, Seg::Line { a: m, b })
            }
            Seg::Arc { c, r, t0, sweep } => {
                let first = sweep.signum() * s / r;
                (Seg::Arc { c, r, t0, sweep: first }, Seg::Arc { c, r, t0: t0 + first, sweep: sweep - first })
            }
        }
    }

    /// Its part of the enclosed area: `1/2 integral (x dy - y dx)` along it.
    fn area_term(&self) -> f64 {
        match *self {
            Seg::Line { a, b } => 0.5 * cross(a, b),
            Seg::Arc { c, r, t0, sweep } => {
                let t1 = t0 + sweep;
                0.5 * (r * c[0] * (t1.sin() - t0.sin()) - r * c[1] * (t1.cos() - t0.cos()) + r * r * sweep)
            }
        }
    }
}

/// A gap in millimetres for a message: one decimal, two below 1 mm (so that
/// a gap just above the 0.1 mm tolerance does not read as 0.1).
fn mm(gap_m: f64) -> String {
    if gap_m < 1e-3 {
        format!("{:.2}", gap_m * 1e3)
    } else {
        format!("{:.1}", gap_m * 1e3)
    }
}

fn finite(p: P2) -> bool {
    p[0].is_finite() && p[1].is_finite()
}
fn dist(a: P2, b: P2) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}
fn dot(a: P2, b: P2) -> f64 {
    a[0] * b[0] + a[1] * b[1]
}
fn cross(a: P2, b: P2) -> f64 {
    a[0] * b[1] - a[1] * b[0]
}
/// The direction of travel from an outward normal (the normal is its right).
fn tangent(n: P2) -> P2 {
    [-n[1], n[0]]
}

#[cfg(test)]
mod tests;
