//! The lining-profile contract: what every cross-section model offers the
//! later stages (calibration, pixel mapping, the developed orthophoto, the
//! lining floor).
//!
//! # Why one contract
//! Calibration casts pixel rays onto the profile, the pixel mapping and the
//! orthophoto turn section points into arc coordinates and back, and the
//! run folder records the arc range above the road. When every consumer
//! asks a [`Profile`] instead of an ellipse's five numbers, a polycentric
//! (horseshoe) or measured profile is a new implementation here, not a
//! change in twenty files.
//!
//! # Arc convention (one for all models)
//! The arc coordinate `arc_m` is the arc length (m) counter-clockwise from
//! the profile's *invert origin*, so the visible lining (right wall, crown,
//! left wall) is one increasing range in `[0, perimeter_m)`. For the
//! ellipse the origin is the point at parametric angle `-pi/2` (the bottom
//! of the `b` axis, the lowest point when `phi = 0`); the numbers are
//! bit-identical to the arc coordinates of earlier runs.
//!
//! # Example
//! ```
//! use tunnelrecon_geometry::{Ellipse, Profile};
//! let e = Ellipse::new(0.0, 1.0, 5.113, 5.168, 0.0).unwrap();
//! let p: &dyn Profile = &e;
//! // a ray straight up from the centre hits the crown at b = 5.168 m
//! let hit = p.cast([0.0, 1.0], [0.0, 1.0]).unwrap();
//! assert!((hit.range_m - 5.168).abs() < 1e-12);
//! assert!((hit.arc_m - 0.5 * p.perimeter_m()).abs() < 1e-9);
//! // arc coordinates and points are inverse
//! let (q, _normal) = p.point_at_arc(3.0);
//! assert!((p.arc_of(q) - 3.0).abs() < 1e-9);
//! ```

use crate::design::DesignProfile;
use crate::distance::foot_point;
use crate::polyline::LiningPolyline;
use crate::{Ellipse, P2};
use serde::{Deserialize, Serialize};
use std::f64::consts::{FRAC_PI_2, PI};

/// The first hit of a ray on a profile.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RayHit {
    /// distance from the ray origin to the hit (m; `|dir|` times the ray parameter)
    pub range_m: f64,
    /// the hit, section coordinates (m)
    pub point: P2,
    /// outward unit normal of the profile at the hit
    pub normal: P2,
    /// arc coordinate of the hit (m, the module's convention)
    pub arc_m: f64,
}

/// A closed cross-section curve in section coordinates `(x, y)` (metres).
pub trait Profile: Send + Sync {
    /// Signed orthogonal distance (m), positive outside.
    fn signed_distance_m(&self, p: P2) -> f64;
    /// Whether `p` is strictly inside.
    fn contains(&self, p: P2) -> bool {
        self.signed_distance_m(p) < 0.0
    }
    /// Ray parameter `s > 0` of the first intersection of `origin + s*dir`
    /// with the curve (`dir` need not be unit length). The cheap part of
    /// [`Profile::cast`], for hot loops that need only the hit.
    fn ray_param(&self, origin: P2, dir: P2) -> Option<f64>;
    /// Outward unit normal at a point of the curve (the gradient direction
    /// of its implicit function there), for analytic derivatives of ray hits.
    fn normal_at(&self, p: P2) -> P2;
    /// Arc coordinate (m) of the curve point closest to `p`.
    fn arc_of(&self, p: P2) -> f64;
    /// The curve point at arc coordinate `arc_m` and its outward unit normal.
    fn point_at_arc(&self, arc_m: f64) -> (P2, P2);
    /// Length of the closed curve (m): the range of the arc coordinate.
    fn perimeter_m(&self) -> f64;
    /// Axis-aligned bounding box `[[x_min, x_max], [y_min, y_max]]` (m).
    fn bounding_box(&self) -> [[f64; 2]; 2];
    /// The arc range `(lo, hi)` of the curve above the height `floor_y_m`
    /// (the crown side), `None` when the floor misses the curve.
    fn arcs_above(&self, floor_y_m: f64) -> Option<(f64, f64)>;
    /// `n + 1` points around the closed curve (the last repeats the first),
    /// for figures: by default at equal arc steps from the arc origin.
    fn outline(&self, n: usize) -> Vec<P2> {
        let per = self.perimeter_m();
        (0..=n).map(|k| self.point_at_arc(per * k as f64 / n.max(1) as f64).0).collect()
    }
    /// First hit of the ray `origin + s*dir`, `s > 0`: range, point, normal, arc.
    fn cast(&self, origin: P2, dir: P2) -> Option<RayHit> {
        let s = self.ray_param(origin, dir)?;
        let point = [origin[0] + s * dir[0], origin[1] + s * dir[1]];
        Some(RayHit {
            range_m: s * dir[0].hypot(dir[1]),
            point,
            normal: self.normal_at(point),
            arc_m: self.arc_of(point),
        })
    }
}

/// The ellipse parameter of the arc origin (the bottom of the `b` axis).
const ELLIPSE_ARC_ORIGIN: f64 = -FRAC_PI_2;

impl Profile for Ellipse {
    fn signed_distance_m(&self, p: P2) -> f64 {
        foot_point(self, p).signed_distance_m
    }
    fn ray_param(&self, origin: P2, dir: P2) -> Option<f64> {
        Ellipse::intersect_ray(self, origin, dir)
    }
    fn normal_at(&self, p: P2) -> P2 {
        let [u, v] = self.to_local(p);
        let n = [u / (self.a_m * self.a_m), v / (self.b_m * self.b_m)];
        let l = n[0].hypot(n[1]);
        self.rotate_from_local([n[0] / l, n[1] / l])
    }
    fn arc_of(&self, p: P2) -> f64 {
        let mut u = self.param_of(p);
        if u < ELLIPSE_ARC_ORIGIN {
            u += 2.0 * PI;
        }
        self.arc_length(ELLIPSE_ARC_ORIGIN, u)
    }
    fn point_at_arc(&self, arc_m: f64) -> (P2, P2) {
        let t = self.param_at_arc(ELLIPSE_ARC_ORIGIN, arc_m);
        (self.point_at(t), Ellipse::normal_at(self, t))
    }
    fn perimeter_m(&self) -> f64 {
        self.arc_length(ELLIPSE_ARC_ORIGIN, ELLIPSE_ARC_ORIGIN + 2.0 * PI)
    }
    fn bounding_box(&self) -> [[f64; 2]; 2] {
        let (s, c) = self.phi_rad.sin_cos();
        let hx = (self.a_m * c).hypot(self.b_m * s);
        let hy = (self.a_m * s).hypot(self.b_m * c);
        [[self.x0_m - hx, self.x0_m + hx], [self.y0_m - hy, self.y0_m + hy]]
    }
    /// The ellipse at equal parametric steps from `t = 0` (the figures of
    /// earlier runs: `n = 360` gives `point_at(k.to_radians())` exactly).
    fn outline(&self, n: usize) -> Vec<P2> {
        let n_f = n.max(1) as f64;
        (0..=n).map(|k| self.point_at((k as f64 * 360.0 / n_f).to_radians())).collect()
    }
    fn arcs_above(&self, floor_y_m: f64) -> Option<(f64, f64)> {
        // y(u) = y0 + a cos u sin(phi) + b sin u cos(phi) = y0 + R sin(u + d)
        let (p, q) = (self.a_m * self.phi_rad.sin(), self.b_m * self.phi_rad.cos());
        let r = p.hypot(q);
        let v = (floor_y_m - self.y0_m) / r;
        if !(-1.0..1.0).contains(&v) {
            return None;
        }
        let d = p.atan2(q);
        let s1 = self.arc_of(self.point_at(v.asin() - d));
        let s2 = self.arc_of(self.point_at(PI - v.asin() - d));
        Some((s1.min(s2), s1.max(s2)))
    }
}

/// A profile as the run folder's records store it: the model's name in the
/// `model` key beside its own fields (`{"model": "ellipse", "x0_m": ...}`).
///
/// Every method of [`Profile`] delegates to the model, so a consumer that
/// takes a `ProfileModel` gets new models without a change.
///
/// Records written before the `model` key existed hold the ellipse's five
/// fields alone; they load as the ellipse (see the `Deserialize` impl).
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "model", rename_all = "lowercase")]
#[non_exhaustive]
pub enum ProfileModel {
    /// the ellipse of [`crate::ellipse`]
    Ellipse(Ellipse),
    /// the measured lining curve of [`crate::polyline`]
    /// (`{"model": "measured", "points_m": [[x, y], ...]}`)
    Measured(LiningPolyline),
    /// a design template of lines and arcs of [`crate::design`], placed in
    /// the section (`{"model": "design", "closed": .., "element": [..],
    /// "offset_m": [x, y], "rotation_rad": ..}`)
    Design(Box<DesignProfile>),
}

impl ProfileModel {
    /// The ellipse, when the model is one.
    pub fn as_ellipse(&self) -> Option<&Ellipse> {
        match self {
            ProfileModel::Ellipse(e) => Some(e),
            ProfileModel::Measured(_) | ProfileModel::Design(_) => None,
        }
    }

    /// The measured lining curve, when the model is one.
    pub fn as_measured(&self) -> Option<&LiningPolyline> {
        match self {
            ProfileModel::Measured(p) => Some(p),
            ProfileModel::Ellipse(_) | ProfileModel::Design(_) => None,
        }
    }

    /// The placed design template, when the model is one.
    pub fn as_design(&self) -> Option<&DesignProfile> {
        match self {
            ProfileModel::Design(d) => Some(d),
            ProfileModel::Ellipse(_) | ProfileModel::Measured(_) => None,
        }
    }

    /// The model's reference centre (section coordinates, m): the origin of
    /// the sensor frame (see [`crate::frame::SensorFrame::centred_on`]).
    ///
    /// The ellipse's centre; for the measured curve `[0, 0]`: its points are
    /// in the block's section frame, origin on the axis, and SPEC.md puts the
    /// sensor coordinates of the measured model in that frame. A curve has
    /// no centre of its own, so [`ProfileModel::translated`] moves its points
    /// but not this origin.
    pub fn centre(&self) -> P2 {
        match self {
            ProfileModel::Ellipse(e) => e.centre(),
            // the design's points are in the block's section frame too
            ProfileModel::Measured(_) | ProfileModel::Design(_) => [0.0, 0.0],
        }
    }

    /// The same curve moved by `d_m` (section coordinates, m): how a profile
    /// is carried into another section frame (see [`crate::frame::SensorFrame`]).
    pub fn translated(&self, d_m: P2) -> ProfileModel {
        match self {
            ProfileModel::Ellipse(e) => {
                ProfileModel::Ellipse(Ellipse { x0_m: e.x0_m + d_m[0], y0_m: e.y0_m + d_m[1], ..*e })
            }
            ProfileModel::Measured(p) => ProfileModel::Measured(p.translated(d_m)),
            ProfileModel::Design(d) => ProfileModel::Design(Box::new(d.translated(d_m))),
        }
    }

    fn inner(&self) -> &dyn Profile {
        match self {
            ProfileModel::Ellipse(e) => e,
            ProfileModel::Measured(p) => p,
            ProfileModel::Design(d) => d.as_ref(),
        }
    }
}

/// The names of the `model` key, for the error on an unknown one.
const MODELS: &[&str] = &["ellipse", "measured", "design"];

impl<'de> Deserialize<'de> for ProfileModel {
    /// Dispatches on the `model` key wherever it stands in the map; a record
    /// without it (written before the key existed) is the ellipse. A new
    /// model is one arm here and its name in `MODELS`.
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        use serde::de::Error;
        let (model, body) = buffer::Value::deserialize(d)?.take_key("model").map_err(D::Error::custom)?;
        let model = match model {
            None => None,
            Some(buffer::Value::Str(m)) => Some(m),
            Some(_) => return Err(D::Error::custom("the `model` key must be a string such as \"ellipse\"")),
        };
        let r = match model.as_deref() {
            None | Some("ellipse") => Ellipse::deserialize(body).map(ProfileModel::Ellipse),
            Some("measured") => LiningPolyline::deserialize(body).map(ProfileModel::Measured),
            Some("design") => DesignProfile::deserialize(body).map(|d| ProfileModel::Design(Box::new(d))),
            Some(other) => return Err(D::Error::unknown_variant(other, MODELS)),
        };
        r.map_err(D::Error::custom)
    }
}

/// A self-describing copy of a record, so that a map can be read once and
/// handed to the model its `model` key names (serde keeps its own such
/// buffer private).
mod buffer {
    use serde::de::value::{Error, MapDeserializer, SeqDeserializer};
    use serde::de::{self, IntoDeserializer, Visitor};
    use std::fmt;

    /// Any value of a self-describing format.
    pub(super) enum Value {
        Unit,
        Bool(bool),
        U64(u64),
        I64(i64),
        F64(f64),
        Str(String),
        Seq(Vec<Value>),
        Map(Vec<(Value, Value)>),
    }

    impl Value {
        /// The value of key `key` taken out of a map, and the map without it.
        pub(super) fn take_key(self, key: &str) -> Result<(Option<Value>, Value), String> {
            let Value::Map(mut entries) = self else {
                return Err("a profile is a map of its model's fields".into());
            };
            let at = entries.iter().position(|(k, _)| matches!(k, Value::Str(s) if s == key));
            Ok((at.map(|i| entries.remove(i).1), Value::Map(entries)))
        }
    }

    impl<'de> de::Deserialize<'de> for Value {
        fn deserialize<D: de::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
            d.deserialize_any(ValueVisitor)
        }
    }

    struct ValueVisitor;

    impl<'de> Visitor<'de> for ValueVisitor {
        type Value = Value;
        fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
            f.write_str("any value")
        }
        fn visit_bool<E>(self, v: bool) -> Result<Value, E> {
            Ok(Value::Bool(v))
        }
        fn visit_u64<E>(self, v: u64) -> Result<Value, E> {
            Ok(Value::U64(v))
        }
        fn visit_i64<E>(self, v: i64) -> Result<Value, E> {
            Ok(Value::I64(v))
        }
        fn visit_f64<E>(self, v: f64) -> Result<Value, E> {
            Ok(Value::F64(v))
        }
        fn visit_str<E>(self, v: &str) -> Result<Value, E> {
            Ok(Value::Str(v.to_owned()))
        }
        fn visit_unit<E>(self) -> Result<Value, E> {
            Ok(Value::Unit)
        }
        fn visit_none<E>(self) -> Result<Value, E> {
            Ok(Value::Unit)
        }
        fn visit_some<D: de::Deserializer<'de>>(self, d: D) -> Result<Value, D::Error> {
            de::Deserialize::deserialize(d)
        }
        fn visit_seq<A: de::SeqAccess<'de>>(self, mut a: A) -> Result<Value, A::Error> {
            let mut v = Vec::new();
            while let Some(x) = a.next_element()? {
                v.push(x);
            }
            Ok(Value::Seq(v))
        }
        fn visit_map<A: de::MapAccess<'de>>(self, mut a: A) -> Result<Value, A::Error> {
            let mut v = Vec::new();
            while let Some(kv) = a.next_entry()? {
                v.push(kv);
            }
            Ok(Value::Map(v))
        }
    }

    impl<'de> de::Deserializer<'de> for Value {
        type Error = Error;
        fn deserialize_any<V: Visitor<'de>>(self, v: V) -> Result<V::Value, Error> {
            match self {
                Value::Unit => v.visit_unit(),
                Value::Bool(b) => v.visit_bool(b),
                Value::U64(x) => v.visit_u64(x),
                Value::I64(x) => v.visit_i64(x),
                Value::F64(x) => v.visit_f64(x),
                Value::Str(s) => v.visit_string(s),
                Value::Seq(s) => v.visit_seq(SeqDeserializer::new(s.into_iter())),
                Value::Map(m) => v.visit_map(MapDeserializer::new(m.into_iter())),
            }
        }
        fn deserialize_option<V: Visitor<'de>>(self, v: V) -> Result<V::Value, Error> {
            match self {
                Value::Unit => v.visit_none(),
                other => v.visit_some(other),
            }
        }
        serde::forward_to_deserialize_any! {
            bool i8 i16 i32 i64 i128 u8 u16 u32 u64 u128 f32 f64 char str string bytes byte_buf unit
            unit_struct newtype_struct seq tuple tuple_struct map struct enum identifier ignored_any
        }
    }

    impl<'de> IntoDeserializer<'de, Error> for Value {
        type Deserializer = Value;
        fn into_deserializer(self) -> Value {
            self
        }
    }
}

impl From<Ellipse> for ProfileModel {
    fn from(e: Ellipse) -> Self {
        ProfileModel::Ellipse(e)
    }
}

impl Profile for ProfileModel {
    fn signed_distance_m(&self, p: P2) -> f64 {
        self.inner().signed_distance_m(p)
    }
    fn contains(&self, p: P2) -> bool {
        self.inner().contains(p)
    }
    fn ray_param(&self, origin: P2, dir: P2) -> Option<f64> {
        self.inner().ray_param(origin, dir)
    }
    fn normal_at(&self, p: P2) -> P2 {
        self.inner().normal_at(p)
    }
    fn arc_of(&self, p: P2) -> f64 {
        self.inner().arc_of(p)
    }
    fn point_at_arc(&self, arc_m: f64) -> (P2, P2) {
        self.inner().point_at_arc(arc_m)
    }
    fn perimeter_m(&self) -> f64 {
        self.inner().perimeter_m()
    }
    fn bounding_box(&self) -> [[f64; 2]; 2] {
        self.inner().bounding_box()
    }
    fn arcs_above(&self, floor_y_m: f64) -> Option<(f64, f64)> {
        self.inner().arcs_above(floor_y_m)
    }
    fn outline(&self, n: usize) -> Vec<P2> {
        self.inner().outline(n)
    }
    fn cast(&self, origin: P2, dir: P2) -> Option<RayHit> {
        self.inner().cast(origin, dir)
    }
}

/// The property suite every [`Profile`] implementation must pass: arc and
/// point are inverse, points at an arc lie on the curve with a unit outward
/// normal, casts from inside land on the curve at the arc they report, the
/// bounding box holds the curve tightly and the floor range ends at the floor.
///
/// Call it from a proptest over the model's parameters (see the tests of
/// this module); `inside` must be a point strictly inside the profile.
///
/// # Errors
/// The first property that fails, with the numbers.
pub fn check_profile_contract(p: &dyn Profile, inside: P2, arc_m: f64, ray_rad: f64) -> Result<(), String> {
    macro_rules! ensure {
        ($c:expr, $($m:tt)+) => {
            if !$c {
                return Err(format!($($m)+));
            }
        };
    }
    let per = p.perimeter_m();
    ensure!(per > 0.0 && per.is_finite(), "perimeter {per}");
    let s = arc_m.rem_euclid(per);
    // arc -> point -> arc
    let (q, n) = p.point_at_arc(s);
    ensure!(p.signed_distance_m(q).abs() < 1e-9, "point at arc {s} is {} m off", p.signed_distance_m(q));
    ensure!((n[0].hypot(n[1]) - 1.0).abs() < 1e-12, "normal {n:?} is not unit");
    let back = p.arc_of(q);
    let d = (back - s).abs();
    ensure!(d.min(per - d) < 1e-7, "arc {s} -> {q:?} -> {back}");
    // the normal points outward: a step along it leaves the profile
    let (out, inn) = ([q[0] + 1e-3 * n[0], q[1] + 1e-3 * n[1]], [q[0] - 1e-3 * n[0], q[1] - 1e-3 * n[1]]);
    ensure!(!p.contains(out) && p.contains(inn), "normal {n:?} at {q:?} is not outward");
    let o = p.arc_of(p.point_at_arc(0.0).0);
    ensure!(o.min(per - o) < 1e-7, "the arc origin maps to arc {o}");
    // a cast from inside hits the curve at the arc it reports
    ensure!(p.contains(inside), "{inside:?} is not inside");
    let dir = [ray_rad.cos(), ray_rad.sin()];
    let Some(hit) = p.cast(inside, dir) else {
        return Err(format!("the ray from {inside:?} toward {dir:?} misses"));
    };
    ensure!(p.signed_distance_m(hit.point).abs() < 1e-9, "hit {:?} is off the curve", hit.point);
    let want = [inside[0] + hit.range_m * dir[0], inside[1] + hit.range_m * dir[1]];
    ensure!((want[0] - hit.point[0]).hypot(want[1] - hit.point[1]) < 1e-9, "range {} disagrees", hit.range_m);
    let (at_arc, n_at_arc) = p.point_at_arc(hit.arc_m);
    ensure!((at_arc[0] - hit.point[0]).hypot(at_arc[1] - hit.point[1]) < 1e-7, "hit arc {} is off", hit.arc_m);
    ensure!((n_at_arc[0] - hit.normal[0]).hypot(n_at_arc[1] - hit.normal[1]) < 1e-6, "hit normal disagrees");
    ensure!(hit.normal[0] * dir[0] + hit.normal[1] * dir[1] > 0.0, "the ray does not leave through the wall");
    // the box holds every point and is tight
    let [[xl, xh], [yl, yh]] = p.bounding_box();
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for k in 0..720 {
        let (r, _) = p.point_at_arc(per * k as f64 / 720.0);
        ensure!(r[0] >= xl - 1e-9 && r[0] <= xh + 1e-9 && r[1] >= yl - 1e-9 && r[1] <= yh + 1e-9, "{r:?} off the box");
        for a in 0..2 {
            lo[a] = lo[a].min(r[a]);
            hi[a] = hi[a].max(r[a]);
        }
    }
    let slack = per / 720.0;
    ensure!((lo[0] - xl).abs() < slack && (hi[0] - xh).abs() < slack, "box x {xl}..{xh} vs {lo:?}..{hi:?}");
    ensure!((lo[1] - yl).abs() < slack && (hi[1] - yh).abs() < slack, "box y {yl}..{yh} vs {lo:?}..{hi:?}");
    // the floor range: both ends at the floor, the middle above it
    let floor = yl + 0.3 * (yh - yl);
    let Some((a0, a1)) = p.arcs_above(floor) else {
        return Err(format!("the floor {floor} inside the box misses the curve"));
    };
    ensure!(a0 < a1, "floor range {a0}..{a1}");
    for end in [a0, a1] {
        let y = p.point_at_arc(end).0[1];
        ensure!((y - floor).abs() < 1e-7, "floor range end {end} at y {y}, not {floor}");
    }
    ensure!(p.point_at_arc(0.5 * (a0 + a1)).0[1] > floor, "the middle of the floor range is below the floor");
    ensure!(p.arcs_above(yh + 1.0).is_none() && p.arcs_above(yl - 1.0).is_none(), "a floor off the box cuts");
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn ellipse_through_the_trait() {
        let e = Ellipse::new(0.0, 1.0, 5.113, 5.168, 0.0).unwrap();
        let p: &dyn Profile = &e;
        assert!(p.contains([0.0, 1.0]));
        let s = p.ray_param([0.0, 1.0], [0.0, 1.0]).unwrap();
        assert!((s - 5.168).abs() < 1e-12);
        // the arc origin is the invert: the lowest point of an upright ellipse
        let (bottom, n) = p.point_at_arc(0.0);
        assert!((bottom[0]).abs() < 1e-12 && (bottom[1] - (1.0 - 5.168)).abs() < 1e-12);
        assert!((n[1] + 1.0).abs() < 1e-12);
        // counter-clockwise: the right wall (+x) comes first
        assert!(p.point_at_arc(1.0).0[0] > 0.0);
    }

    #[test]
    fn the_arc_convention_is_the_one_of_earlier_runs() {
        // the arc coordinate as recon::mapping::arc_of computed it, written out
        let e = Ellipse::new(0.02, -0.01, 5.113, 5.168, -0.001).unwrap();
        for p in [[3.0, 4.0], [-4.0, -1.0], [0.5, -5.2], [-0.5, -5.2]] {
            let mut u = e.param_of(p);
            if u < -FRAC_PI_2 {
                u += 2.0 * PI;
            }
            assert_eq!(e.arc_of(p).to_bits(), e.arc_length(-FRAC_PI_2, u).to_bits());
        }
        let s = 7.25;
        assert_eq!(e.point_at_arc(s).0, e.point_at(e.param_at_arc(-FRAC_PI_2, s)));
    }

    #[test]
    fn the_floor_range_is_the_closed_form_of_earlier_runs() {
        // pinned by the run-folder test of the survey crate: lining_arc_m
        let e = Ellipse::new(0.02, -0.3, 5.113, 5.168, 0.01).unwrap();
        let (lo, hi) = e.arcs_above(-1.9).unwrap();
        for s in [lo, hi] {
            assert!((e.point_at_arc(s).0[1] + 1.9).abs() < 1e-9);
        }
        let crown = e.arc_of([0.02, -0.3 + 5.168]);
        assert!(lo < crown && crown < hi);
        assert!(e.arcs_above(-9.0).is_none());
    }

    #[test]
    fn a_design_model_stores_its_name_reads_back_and_delegates() {
        use crate::design::{horseshoe, HorseshoeParams};
        let d = horseshoe(&HorseshoeParams {
            crown_radius_m: 4.2,
            wall_radius_m: 8.4,
            foot_y_m: -1.6,
            invert_radius_m: Some(12.0),
        })
        .unwrap()
        .placed([0.03, -0.02], 0.0)
        .unwrap();
        let m = ProfileModel::Design(Box::new(d.clone()));
        let json = serde_json::to_string(&m).unwrap();
        assert!(json.starts_with("{\"model\":\"design\""), "{json}");
        let back: ProfileModel = serde_json::from_str(&json).unwrap();
        let back = back.as_design().unwrap();
        assert_eq!(m.centre(), [0.0, 0.0]);
        for a in [0.3f64, 1.7, 3.0, 4.4] {
            let dir = [a.cos(), a.sin()];
            let (h0, h1) = (m.cast([0.0, 0.5], dir).unwrap(), back.cast([0.0, 0.5], dir).unwrap());
            let h2 = d.cast([0.0, 0.5], dir).unwrap();
            assert_eq!(h0.range_m, h2.range_m);
            assert!((h0.range_m - h1.range_m).abs() < 1e-12 && (h0.arc_m - h1.arc_m).abs() < 1e-12);
        }
        let bad = json.replace("\"radius_m\":4.2", "\"radius_m\":0.0");
        assert!(serde_json::from_str::<ProfileModel>(&bad).is_err());
    }

    #[test]
    fn the_model_delegates_bit_for_bit_and_stores_its_name() {
        let e = Ellipse::new(0.02, -0.01, 5.113, 5.168, -0.001).unwrap();
        let m = ProfileModel::from(e);
        let p = [1.0, 2.0];
        assert_eq!(m.arc_of(p).to_bits(), e.arc_of(p).to_bits());
        assert_eq!(m.cast(p, [0.3, 0.9]), e.cast(p, [0.3, 0.9]));
        let json = serde_json::to_string(&m).unwrap();
        assert!(json.starts_with(r#"{"model":"ellipse","x0_m":0.02"#), "{json}");
        let back = serde_json::from_str::<ProfileModel>(&json).unwrap();
        let b = back.as_ellipse().unwrap();
        assert!((b.phi_rad - e.phi_rad).abs() < 1e-17 && (b.a_m, b.x0_m) == (e.a_m, e.x0_m));
        assert!(serde_json::from_str::<ProfileModel>(r#"{"model":"horseshoe"}"#).is_err());
        // a record written before the `model` key: the ellipse, the same bits
        let old = serde_json::to_string(&e).unwrap();
        assert!(!old.contains("model"), "{old}");
        assert_eq!(serde_json::from_str::<ProfileModel>(&old).unwrap(), back);
        let bad = old.replace("{", r#"{"model":"horseshoe","#);
        let msg = serde_json::from_str::<ProfileModel>(&bad).unwrap_err().to_string();
        assert!(msg.contains("horseshoe") && msg.contains("ellipse"), "{msg}");
        let missing = old.replace(r#""a_m""#, r#""A_m""#);
        assert!(serde_json::from_str::<ProfileModel>(&missing).unwrap_err().to_string().contains("a_m"));
        // translation into a frame centred on the ellipse gives exact zeros
        let c = m.translated([-e.x0_m, -e.y0_m]);
        assert_eq!(c.as_ellipse().unwrap(), &Ellipse { x0_m: 0.0, y0_m: 0.0, ..e });
    }

    #[test]
    fn the_measured_model_round_trips_and_dispatches_wherever_the_key_stands() {
        let pts = vec![[-2.0, -1.0], [-2.0, 2.0], [0.0, 3.0], [2.0, 2.0], [2.0, -1.0]];
        let m = ProfileModel::Measured(LiningPolyline::new(pts.clone()).unwrap());
        let json = serde_json::to_string(&m).unwrap();
        assert_eq!(json, r#"{"model":"measured","points_m":[[-2.0,-1.0],[-2.0,2.0],[0.0,3.0],[2.0,2.0],[2.0,-1.0]]}"#);
        let back = serde_json::from_str::<ProfileModel>(&json).unwrap();
        assert_eq!(back, m);
        assert_eq!(back.as_measured().unwrap().points_m(), &pts[..]);
        assert!(back.as_ellipse().is_none() && back.centre() == [0.0, 0.0]);
        // the key after the fields, and through a serde_json::Value (sorted keys)
        let late = r#"{"points_m":[[-2,-1],[-2,2],[0,3],[2,2],[2,-1]],"model":"measured"}"#;
        assert_eq!(serde_json::from_str::<ProfileModel>(late).unwrap(), m);
        let v: serde_json::Value = serde_json::from_str(&json).unwrap();
        assert_eq!(serde_json::from_value::<ProfileModel>(v).unwrap(), m);
        let e = Ellipse::new(0.02, -0.01, 5.113, 5.168, -0.001).unwrap();
        let v = serde_json::to_value(ProfileModel::from(e)).unwrap();
        assert_eq!(serde_json::from_value::<ProfileModel>(v).unwrap().as_ellipse(), Some(&e));
        // a bad measured record names what is wrong
        let bad = r#"{"model":"measured","points_m":[[-2,-1],[0,3],[0,3],[2,-1]]}"#;
        let msg = serde_json::from_str::<ProfileModel>(bad).unwrap_err().to_string();
        assert!(msg.contains("vertex 2") && msg.contains("repeats vertex 1"), "{msg}");
        let msg = serde_json::from_str::<ProfileModel>(r#"{"model":"measured"}"#).unwrap_err().to_string();
        assert!(msg.contains("points_m"), "{msg}");
        let msg = serde_json::from_str::<ProfileModel>(r#"{"model":7,"a_m":1}"#).unwrap_err().to_string();
        assert!(msg.contains("must be a string"), "{msg}");
        let msg = serde_json::from_str::<ProfileModel>(r#"{"model":"egg"}"#).unwrap_err().to_string();
        assert!(msg.contains("egg") && msg.contains("`ellipse`, `measured`, `design`"), "{msg}");
        let msg = serde_json::from_str::<ProfileModel>(r#"{"model":"design"}"#).unwrap_err().to_string();
        assert!(msg.contains("missing field `element`"), "{msg}");
        // moved into another frame: the points move, the model stays
        let t = m.translated([1.0, -0.5]);
        assert_eq!(t.as_measured().unwrap().points_m()[2], [1.0, 2.5]);
    }

    #[test]
    fn outline_of_the_ellipse_is_the_figure_of_earlier_runs() {
        let e = Ellipse::new(0.0, 0.0, 5.113, 5.168, -0.001).unwrap();
        let old: Vec<P2> = (0..=360).map(|k| e.point_at((k as f64).to_radians())).collect();
        assert_eq!(ProfileModel::from(e).outline(360), old);
        // the default sampler: equal arc steps, closed, on the curve
        struct ByArc(Ellipse);
        impl Profile for ByArc {
            fn signed_distance_m(&self, p: P2) -> f64 {
                self.0.signed_distance_m(p)
            }
            fn ray_param(&self, o: P2, d: P2) -> Option<f64> {
                Profile::ray_param(&self.0, o, d)
            }
            fn normal_at(&self, p: P2) -> P2 {
                Profile::normal_at(&self.0, p)
            }
            fn arc_of(&self, p: P2) -> f64 {
                self.0.arc_of(p)
            }
            fn point_at_arc(&self, s: f64) -> (P2, P2) {
                self.0.point_at_arc(s)
            }
            fn perimeter_m(&self) -> f64 {
                self.0.perimeter_m()
            }
            fn bounding_box(&self) -> [[f64; 2]; 2] {
                self.0.bounding_box()
            }
            fn arcs_above(&self, y: f64) -> Option<(f64, f64)> {
                self.0.arcs_above(y)
            }
        }
        let pts = ByArc(e).outline(8);
        assert_eq!(pts.len(), 9);
        let step = e.perimeter_m() / 8.0;
        for w in pts.windows(2) {
            assert!(e.signed_distance_m(w[1]).abs() < 1e-9);
            let (s0, s1) = (e.arc_of(w[0]), e.arc_of(w[1]));
            assert!(((s1 - s0).rem_euclid(e.perimeter_m()) - step).abs() < 1e-6, "{s0} {s1}");
        }
        assert!((pts[0][0] - pts[8][0]).hypot(pts[0][1] - pts[8][1]) < 1e-9);
    }

    fn ellipse() -> impl Strategy<Value = Ellipse> {
        (-3.0..3.0f64, -3.0..3.0f64, 2.0..8.0f64, 0.7..1.4f64, -3.2..3.2f64)
            .prop_map(|(x0, y0, a, r, phi)| Ellipse::new(x0, y0, a, a * r, phi).unwrap())
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]
        #[test]
        fn ellipse_meets_the_profile_contract(e in ellipse(), s in -50.0..50.0f64, ray in -3.2..3.2f64,
                                              f in -0.5..0.5f64) {
            let inside = [e.x0_m + f * e.a_m.min(e.b_m), e.y0_m - 0.5 * f * e.a_m.min(e.b_m)];
            prop_assert_eq!(check_profile_contract(&e, inside, s, ray), Ok(()));
            prop_assert_eq!(check_profile_contract(&ProfileModel::from(e), inside, s, ray), Ok(()));
        }

        #[test]
        fn normalized_is_idempotent_and_keeps_the_curve(x0 in -5.0..5.0f64, y0 in -5.0..5.0f64,
                a in 0.5..8.0f64, b in 0.5..8.0f64, phi in -20.0..20.0f64, t in -4.0..4.0f64) {
            let raw = Ellipse { x0_m: x0, y0_m: y0, a_m: a, b_m: b, phi_rad: phi };
            let n = raw.normalized();
            // idempotent up to the rounding of the angle reduction (phi - pi + pi)
            let m = n.normalized();
            prop_assert_eq!((m.x0_m, m.y0_m, m.a_m, m.b_m), (n.x0_m, n.y0_m, n.a_m, n.b_m));
            prop_assert!((m.phi_rad - n.phi_rad).abs() < 1e-14);
            prop_assert!(n.phi_rad > -std::f64::consts::FRAC_PI_4 && n.phi_rad <= std::f64::consts::FRAC_PI_4);
            prop_assert!(n.implicit(raw.point_at(t)).abs() < 1e-9);
        }
    }
}
