//! The developed orthophoto of a lofted (measured) lining, and its
//! stitching along the chainage.
//!
//! # Developed coordinates
//! Columns are chainage at `resolution_m`, as for the ellipse
//! ([`crate::ortho`]). Rows are the *developed arc* `u` (m): arc length along
//! the section's own curve at the column's chainage ([`Lofted::section_at`],
//! the counter-clockwise arc of [`LiningPolyline`]), measured from the
//! section's *crown*: the point where the curve crosses the vertical through
//! the block axis (the first hit of the ray from the section origin straight
//! up). So `u > 0` runs over the left wall to the left foot, `u < 0` over the
//! right wall to the right foot; row 0 is on the left wall, as in the
//! ellipse's ortho: `u = arc_origin_m - (row + 0.5) resolution_m`.
//!
//! # Scale
//! Along a column the rows are true lengths on that section's curve. Where
//! the curve length changes along the chainage the feet move in `u`: rows
//! beyond a shorter section's foot are no data (0). A row is a line of
//! constant `u`, so along it the distance on the lining is the chainage
//! step times `sqrt(1 + |d(x, y)/dc|^2)` at fixed `u` (a few 1e-5 above 1
//! where the crown height changes by decimetres over tens of metres); the
//! sidecar records the curve lengths and the feet's `u` range.
//!
//! # Inverse mapping
//! Every output pixel `(u, c)`: the section point at `u` of the curve at
//! chainage `c`, the ray from the owning image's sensor to it in the
//! section plane gives its pixel angle and so sensor pixel `i` through the
//! camera model; the chainage gives scan line `k`; the image is sampled
//! bilinearly at `(i, k)`. A point another part of the curve hides from the
//! sensor (inside a niche) is no data for that image: where the curve folds
//! back as seen from the sensor (the only view angles at which a ray meets it
//! more than once), the ray is cast and must first meet the curve at the
//! point.
//!
//! Per pixel this costs no trigonometry: the camera's pixel of the ray
//! direction ([`PixelOfDirection`]: `tan` of the angle from the optical axis
//! as a ratio of a cross and a dot product), the folded angles turned into
//! ranges of sensor pixels once per column and image (only a pixel in one
//! takes the angle test and the cast), the section point walked along the
//! curve from the previous row's. A band's columns are rendered
//! [`COLUMNS_TOGETHER`] at a time, row by row, so that neighbouring scan
//! lines share the source images' cache lines.
//!
//! # Stitching
//! Footprints change along the track with the sections, so the ownership
//! is an [`AlongAssignment`]: at knots every [`KNOT_STEP_M`] of chainage
//! every image's sensor pixels are cast on the section there and
//! [`crate::stitch::assign_arcs`] places the seams; between knots the seams
//! move linearly. Across a seam the two images are blended over `feather_m`.
//!
//! # Memory
//! The ortho is rendered a band of 256 columns at a time, every row of
//! them: all the block's images that own some part are held in memory (the
//! ellipse path holds two neighbours).

use crate::ortho::{
    bilinear, on_16_bit, quantised, write_column_tiles, OrthoGeometry, OrthoParams, OrthoResult, PreviewSums,
};
use crate::stitch::{assign_arcs, AlongAssignment, PixelArcs};
use crate::{ReconError, Sensor};
use rayon::prelude::*;
use std::path::Path;
use std::sync::Arc;
use tunnelrecon_camera::PixelOfDirection;
use tunnelrecon_geometry::{LiningPolyline, Lofted, Profile, P2, P3};
use tunnelrecon_raster::{BitDepth, Raster, TiledTiffWriter};

/// Ortho columns rendered together, row by row (their scan lines share the
/// source images' cache lines).
const COLUMNS_TOGETHER: usize = 16;

/// Chainage step between the knots of the stitching (m).
pub const KNOT_STEP_M: f64 = 0.25;

/// A point hidden from a sensor: the ray's first hit is farther than this
/// (m) from it.
const HIDDEN_M: f64 = 1e-4;

/// One section's curve with its developed-arc origin.
#[derive(Debug, Clone)]
pub struct DevelopedSection {
    /// the curve (block-frame section coordinates)
    pub curve: LiningPolyline,
    /// the curve's arc coordinate of the crown (m)
    pub crown_arc_m: f64,
}

impl DevelopedSection {
    /// The curve with its crown: `None` when the vertical from the section
    /// origin (the axis) up does not meet the lining (an axis outside it).
    pub fn new(curve: LiningPolyline) -> Option<Self> {
        if !curve.contains([0.0, 0.0]) {
            return None;
        }
        let crown_arc_m = curve.cast([0.0, 0.0], [0.0, 1.0])?.arc_m;
        Some(DevelopedSection { curve, crown_arc_m })
    }
    /// The section of `lining` at chainage `c_m`.
    pub fn of(lining: &Lofted, c_m: f64) -> Option<Self> {
        Self::new(lining.section_at(c_m))
    }
    /// Developed arcs of the right and the left foot (m): the lining is
    /// `right..left`.
    pub fn feet_m(&self) -> (f64, f64) {
        let (lo, hi) = self.curve.lining_arcs_m();
        (lo - self.crown_arc_m, hi - self.crown_arc_m)
    }
    /// The section point at developed arc `u_m`, `None` beyond the feet.
    pub fn point(&self, u_m: f64) -> Option<P2> {
        let (lo, hi) = self.feet_m();
        (u_m >= lo && u_m <= hi).then(|| self.curve.point_at_arc(u_m + self.crown_arc_m).0)
    }
    /// [`DevelopedSection::point`] for arcs visited in order, walking from
    /// the segment `hint` of the previous call (the same point).
    pub fn point_near(&self, u_m: f64, hint: &mut usize) -> Option<P2> {
        let (lo, hi) = self.feet_m();
        (u_m >= lo && u_m <= hi).then(|| self.curve.point_at_arc_near(u_m + self.crown_arc_m, hint).0)
    }
    /// The developed arc of the curve's point closest to `p`.
    pub fn arc_of(&self, p: P2) -> f64 {
        let s = self.curve.arc_of(p);
        // arcs on the invert chord past the origin wrap: keep the lining's range continuous
        let (lo, _) = self.curve.lining_arcs_m();
        let s = if s < 0.5 * lo { s + self.curve.perimeter_m() } else { s };
        s - self.crown_arc_m
    }
    /// Length of the lining curve, foot to foot (m).
    pub fn length_m(&self) -> f64 {
        let (lo, hi) = self.curve.lining_arcs_m();
        hi - lo
    }
}

/// The geometry of a lofted lining's orthophoto: ortho pixel <->
/// (developed arc, chainage) <-> world (see the module docs).
#[derive(Debug, Clone)]
pub struct LoftedOrthoGeometry {
    /// pixel size (m)
    pub resolution_m: f64,
    /// chainage at the outer edge of column 0 (m)
    pub chainage_origin_m: f64,
    /// developed arc at the outer edge of row 0 (m); arcs decrease with the row
    pub arc_origin_m: f64,
    /// the lining, in its block frame
    pub lining: Arc<Lofted>,
}

impl LoftedOrthoGeometry {
    /// Developed arc and chainage of ortho pixel (row, col), fractional
    /// allowed (integers are pixel centres).
    pub fn arc_chainage(&self, row: f64, col: f64) -> (f64, f64) {
        (self.arc_origin_m - (row + 0.5) * self.resolution_m, self.chainage_origin_m + (col + 0.5) * self.resolution_m)
    }
    /// Ortho pixel (row, col) of a developed arc and chainage.
    pub fn pixel_of(&self, u_m: f64, c_m: f64) -> (f64, f64) {
        ((self.arc_origin_m - u_m) / self.resolution_m - 0.5, (c_m - self.chainage_origin_m) / self.resolution_m - 0.5)
    }
    /// World point of ortho pixel (row, col); `None` beyond the feet.
    pub fn pixel_to_world(&self, row: f64, col: f64) -> Option<P3> {
        let (u, c) = self.arc_chainage(row, col);
        let p = DevelopedSection::of(&self.lining, c)?.point(u)?;
        Some(self.lining.alignment().world_from_block([p[0], c, p[1]]))
    }
    /// Ortho pixel (row, col) of a world point (projected onto the curve at
    /// its chainage).
    pub fn world_to_pixel(&self, w: P3) -> Option<(f64, f64)> {
        let l = self.lining.alignment().block_from_world(w);
        let u = DevelopedSection::of(&self.lining, l[1])?.arc_of([l[0], l[2]]);
        Some(self.pixel_of(u, l[1]))
    }
    /// The lining's scale at a pixel, `[along the arc, along the chainage]`:
    /// 1 (rows are true arc lengths of the section), and `sqrt(1 + |d(x,
    /// y)/dc|^2)` at fixed developed arc by central differences over +-5 mm.
    pub fn metric_at(&self, row: f64, col: f64) -> Option<[f64; 2]> {
        let (u, c) = self.arc_chainage(row, col);
        let h = 0.005;
        let p = DevelopedSection::of(&self.lining, c - h)?.point(u)?;
        let q = DevelopedSection::of(&self.lining, c + h)?.point(u)?;
        let rate = (q[0] - p[0]).hypot(q[1] - p[1]) / (2.0 * h);
        Some([1.0, (1.0 + rate * rate).sqrt()])
    }
}

/// The geometry of either orthophoto: what measurements on it read.
#[derive(Debug, Clone)]
pub enum OrthoSurface {
    /// one profile swept along the block axis (the ellipse model)
    Prismatic(Box<OrthoGeometry>),
    /// a lofted lining (the measured and design models)
    Lofted(LoftedOrthoGeometry),
    /// a lining swept along a curved centre line (whole-run images)
    Swept(crate::ortho_swept::SweptOrthoGeometry),
}

impl From<OrthoGeometry> for OrthoSurface {
    fn from(g: OrthoGeometry) -> Self {
        OrthoSurface::Prismatic(Box::new(g))
    }
}

impl From<LoftedOrthoGeometry> for OrthoSurface {
    fn from(g: LoftedOrthoGeometry) -> Self {
        OrthoSurface::Lofted(g)
    }
}

impl OrthoSurface {
    /// Pixel size (m).
    pub fn resolution_m(&self) -> f64 {
        match self {
            OrthoSurface::Prismatic(g) => g.resolution_m,
            OrthoSurface::Lofted(g) => g.resolution_m,
            OrthoSurface::Swept(g) => g.resolution_m,
        }
    }
    /// Arc and chainage of a pixel.
    pub fn arc_chainage(&self, row: f64, col: f64) -> (f64, f64) {
        match self {
            OrthoSurface::Prismatic(g) => g.arc_chainage(row, col),
            OrthoSurface::Lofted(g) => g.arc_chainage(row, col),
            OrthoSurface::Swept(g) => g.arc_chainage(row, col),
        }
    }
    /// Pixel of an arc and chainage.
    pub fn pixel_of(&self, arc_m: f64, c_m: f64) -> (f64, f64) {
        match self {
            OrthoSurface::Prismatic(g) => {
                ((g.arc_origin_m - arc_m) / g.resolution_m - 0.5, (c_m - g.chainage_origin_m) / g.resolution_m - 0.5)
            }
            OrthoSurface::Lofted(g) => g.pixel_of(arc_m, c_m),
            OrthoSurface::Swept(g) => g.pixel_of(arc_m, c_m),
        }
    }
    /// World point of a pixel (`None` beyond a lofted section's feet).
    pub fn pixel_to_world(&self, row: f64, col: f64) -> Option<P3> {
        match self {
            OrthoSurface::Prismatic(g) => Some(g.pixel_to_world(row, col)),
            OrthoSurface::Lofted(g) => g.pixel_to_world(row, col),
            OrthoSurface::Swept(g) => Some(g.pixel_to_world(row, col)),
        }
    }
    /// Pixel of a world point.
    pub fn world_to_pixel(&self, w: P3) -> Option<(f64, f64)> {
        match self {
            OrthoSurface::Prismatic(g) => Some(g.world_to_pixel(w)),
            OrthoSurface::Lofted(g) => g.world_to_pixel(w),
            OrthoSurface::Swept(g) => g.world_to_pixel(w),
        }
    }
}

/// A calibrated image looking at the sections of a lofted lining.
#[derive(Debug, Clone)]
pub struct SectionView<'a> {
    /// the calibrated image (its record's profile is not used)
    pub sensor: &'a Sensor,
    /// its scan lines
    pub lines: u32,
}

/// One image at one section: the view angles at which the curve folds back
/// as seen from the sensor (only a ray at such an angle meets it more than
/// once, so only a point seen at one can be hidden).
struct ViewAt<'a, 'b> {
    view: &'b SectionView<'a>,
    origin: P2,
    folds: Folds,
    /// the camera's pixel of a ray direction at this pose
    to_pixel: PixelOfDirection,
    /// sensor pixels whose rays may be at a folded angle (merged, sorted);
    /// `None`: any may (a span too wide to map)
    fold_pixels: Option<Vec<[f64; 2]>>,
}

impl<'a> SectionView<'a> {
    /// The sensor's position in block section coordinates.
    fn origin(&self) -> P2 {
        let p = &self.sensor.pose;
        self.sensor.sensor_frame().block_from_sensor([p.x_s_m, p.y_s_m])
    }
    /// Whether scan line `k` (fractional) is within the image.
    fn has_line(&self, k: f64) -> bool {
        k >= -0.5 && k <= self.lines as f64 - 0.5
    }
    fn at<'b>(&'b self, sec: &DevelopedSection) -> ViewAt<'a, 'b> {
        let o = self.origin();
        let folds = Folds::new(sec.curve.points_m(), o);
        let (cam, pose) = (&self.sensor.camera, &self.sensor.pose);
        let fold_pixels = folds.pixel_ranges(|e| cam.pixel_of(pose, pose.theta_rad + e), pose.theta_rad);
        ViewAt { view: self, origin: o, folds, to_pixel: PixelOfDirection::new(cam, pose), fold_pixels }
    }
    /// The sensor pixel (fractional) that sees section point `p` of
    /// `sec`'s curve, if it is in the view and not hidden.
    pub fn pixel_of_section(&self, sec: &DevelopedSection, p: P2) -> Option<f64> {
        self.at(sec).pixel(&sec.curve, p)
    }
    /// Every sensor pixel cast on the section: developed arcs and
    /// footprints of the pixels that meet the lining (`None` when fewer
    /// than two do).
    pub fn pixel_arcs(&self, sec: &DevelopedSection) -> Option<(Vec<f64>, Vec<f64>)> {
        let cam = &self.sensor.camera;
        let o = self.origin();
        let hit = |i: f64| {
            let b = cam.beta(&self.sensor.pose, i);
            sec.curve.cast(o, [b.cos(), b.sin()])
        };
        let (mut arcs, mut fps) = (Vec::new(), Vec::new());
        for i in 0..cam.pixels {
            let (Some(h), Some(a), Some(b)) = (hit(i as f64), hit(i as f64 - 0.5), hit(i as f64 + 0.5)) else {
                continue;
            };
            arcs.push(h.arc_m - sec.crown_arc_m);
            fps.push((b.point[0] - a.point[0]).hypot(b.point[1] - a.point[1]));
        }
        (arcs.len() >= 2).then_some((arcs, fps))
    }
}

impl SectionView<'_> {
    /// The developed arc every sensor pixel sees on the section (NaN where
    /// its ray misses the lining): the rows a block cloud keeps at one
    /// chainage.
    pub fn developed_arcs(&self, sec: &DevelopedSection) -> Vec<f64> {
        let cam = &self.sensor.camera;
        let o = self.origin();
        (0..cam.pixels)
            .map(|i| {
                let b = cam.beta(&self.sensor.pose, i as f64);
                sec.curve.cast(o, [b.cos(), b.sin()]).map_or(f64::NAN, |h| h.arc_m - sec.crown_arc_m)
            })
            .collect()
    }
}

impl ViewAt<'_, '_> {
    fn pixel(&self, curve: &LiningPolyline, p: P2) -> Option<f64> {
        let d = [p[0] - self.origin[0], p[1] - self.origin[1]];
        let i = self.to_pixel.pixel(d)?;
        if !(i >= -0.5 && i <= self.view.sensor.camera.pixels as f64 - 0.5) {
            return None;
        }
        let may_fold = self.fold_pixels.as_ref().is_none_or(|r| {
            let k = r.partition_point(|x| x[1] < i);
            k < r.len() && r[k][0] <= i
        });
        if may_fold && self.folds.contains(p) {
            let hit = curve.cast(self.origin, d)?;
            if (hit.range_m - d[0].hypot(d[1])).abs() > HIDDEN_M {
                return None;
            }
        }
        Some(i)
    }
}

/// The view angles of an open curve (foot to foot) seen from `o` at which
/// it folds back. Seen from inside, the curve runs clockwise (its vertices'
/// angles decrease from the left foot to the right one); a ray at angle `a`
/// meets it once plus twice for every segment running the other way whose
/// angular span holds `a` (Jordan: the curve and its chord close around
/// `o`). So a point whose angle no such span holds is in view.
#[derive(Debug, Clone)]
struct Folds {
    o: P2,
    /// the left foot's angle; others are unwrapped below it, within 2 pi
    a0: f64,
    /// merged spans `[lo, hi]` (unwrapped angles) of the backward segments
    spans: Vec<[f64; 2]>,
}

impl Folds {
    fn new(pts: &[P2], o: P2) -> Self {
        let pi = std::f64::consts::PI;
        let ang = |p: &P2| (p[1] - o[1]).atan2(p[0] - o[0]);
        let a0 = pts.first().map_or(0.0, ang);
        let mut spans: Vec<[f64; 2]> = Vec::new();
        let mut a = a0;
        for w in pts.windows(2) {
            let d = (ang(&w[1]) - ang(&w[0]) + pi).rem_euclid(2.0 * pi) - pi;
            if d >= 0.0 {
                spans.push([a, a + d]);
            }
            a += d;
        }
        Folds { o, a0, spans: merged(spans) }
    }
    /// The sensor pixels of the rays at folded angles, a superset, as merged
    /// sorted ranges: `pixel_of(e)` is the pixel of the ray at `e` from the
    /// optical axis `theta`, monotone over the half plane in front. `None`
    /// when a span is too wide to map (then every pixel is checked).
    fn pixel_ranges(&self, pixel_of: impl Fn(f64) -> Option<f64>, theta: f64) -> Option<Vec<[f64; 2]>> {
        let (pi, half) = (std::f64::consts::PI, std::f64::consts::FRAC_PI_2);
        // well past the 1e-12 rad slack of `contains` and the rounding of a pixel's angle
        let slack = 1e-9;
        let mut out: Vec<[f64; 2]> = Vec::with_capacity(self.spans.len());
        for sp in &self.spans {
            let width = sp[1] - sp[0];
            if width > half {
                return None;
            }
            // the span from the optical axis: [e0, e0 + width] with e0 in [-pi, pi); its copies
            // 2 pi away lie behind the camera (width <= pi / 2)
            let e0 = (sp[0] - theta + pi).rem_euclid(2.0 * pi) - pi;
            let (a, b) = ((e0 - slack).max(-half + 1e-9), (e0 + width + slack).min(half - 1e-9));
            if a > b {
                continue;
            }
            let (pa, pb) = (pixel_of(a)?, pixel_of(b)?);
            let pad = 1e-6 * (1.0 + pa.abs().max(pb.abs()));
            out.push([pa.min(pb) - pad, pa.max(pb) + pad]);
        }
        Some(merged(out))
    }
    /// Whether a ray from the sensor to `p` is at a folded angle.
    fn contains(&self, p: P2) -> bool {
        if self.spans.is_empty() {
            return false;
        }
        let a = (p[1] - self.o[1]).atan2(p[0] - self.o[0]);
        let a = self.a0 - (self.a0 - a).rem_euclid(2.0 * std::f64::consts::PI);
        // slack for the rounding of the angles of points on a span's ends
        let k = self.spans.partition_point(|s| s[1] < a - 1e-12);
        k < self.spans.len() && self.spans[k][0] <= a + 1e-12
    }
}

/// Closed ranges sorted and merged where they overlap or touch.
fn merged(mut ranges: Vec<[f64; 2]>) -> Vec<[f64; 2]> {
    ranges.sort_by(|x, y| x[0].total_cmp(&y[0]));
    let mut out: Vec<[f64; 2]> = Vec::with_capacity(ranges.len());
    for r in ranges {
        match out.last_mut() {
            Some(m) if r[0] <= m[1] => m[1] = m[1].max(r[1]),
            _ => out.push(r),
        }
    }
    out
}

/// The stitching of a block's images on a lofted lining: an assignment at
/// knots every [`KNOT_STEP_M`] from `chainage_m[0]` to `chainage_m[1]` (both
/// ends included), each over the images whose scan lines reach the knot,
/// clipped to the lining above `floor_y_m` (the road) when given.
pub fn assign_along(
    views: &[SectionView],
    lining: &Lofted,
    chainage_m: [f64; 2],
    floor_y_m: Option<f64>,
) -> AlongAssignment {
    let (c0, c1) = (chainage_m[0], chainage_m[1].max(chainage_m[0]));
    let n = ((c1 - c0) / KNOT_STEP_M).ceil().max(1.0) as usize;
    let knots: Vec<f64> = (0..=n).map(|q| (c0 + q as f64 * KNOT_STEP_M).min(c1)).collect();
    let out: Vec<Option<(f64, crate::stitch::Assignment)>> = knots
        .par_iter()
        .map(|&c| {
            let sec = DevelopedSection::of(lining, c)?;
            type Tables = Vec<(Vec<f64>, Vec<f64>)>;
            let (idx, tables): (Vec<usize>, Tables) = views
                .iter()
                .enumerate()
                .filter(|(_, v)| v.has_line(v.sensor.line_of_chainage(c)))
                .filter_map(|(m, v)| v.pixel_arcs(&sec).map(|t| (m, t)))
                .unzip();
            if idx.is_empty() {
                return None;
            }
            let arcs: Vec<PixelArcs> =
                tables.iter().map(|(a, f)| PixelArcs { arc_m: a.as_slice(), footprint_m: f.as_slice() }).collect();
            let mut asg = assign_arcs(&arcs, 0.001);
            for x in asg.intervals.iter_mut() {
                x.2 = idx[x.2];
            }
            for s in asg.seams.iter_mut() {
                (s.below, s.above) = (idx[s.below], idx[s.above]);
            }
            if let Some((lo, hi)) = floor_y_m.and_then(|y| sec.curve.arcs_above(y)) {
                asg.clip(lo - sec.crown_arc_m, hi - sec.crown_arc_m);
            }
            Some((c, asg))
        })
        .collect();
    AlongAssignment { knots: out.into_iter().flatten().collect() }
}

impl OrthoParams {
    /// The parameters of the orthophoto of a lofted lining that covers a
    /// block's images: the chainage extent as [`OrthoParams::covering`]
    /// (every scan line within `chainage_limits_m`), the developed-arc
    /// extent every knot's assignment covers. Origins are multiples of
    /// `resolution_m`; `feather_m` 0.02 and `preview_max_px` 4096.
    ///
    /// # Errors
    /// No image, no knot, a resolution that is not a positive length.
    pub fn covering_lofted(
        views: &[SectionView],
        along: &AlongAssignment,
        chainage_limits_m: [f64; 2],
        resolution_m: f64,
        bit_depth: BitDepth,
    ) -> Result<OrthoParams, ReconError> {
        if !(resolution_m > 0.0 && resolution_m.is_finite()) {
            return Err(ReconError::Invalid(format!(
                "ortho resolution {resolution_m} m: must be a positive length in metres"
            )));
        }
        let [c_lo, c_hi] = chainage_extent(views, chainage_limits_m)?;
        let (s_lo, s_hi) = along
            .knots
            .iter()
            .flat_map(|(_, a)| a.intervals.iter())
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), x| (l.min(x.0), h.max(x.1)));
        OrthoParams::of_extent(resolution_m, [c_lo, c_hi], [s_lo, s_hi], bit_depth).ok_or_else(|| {
            ReconError::Invalid(format!(
                "the images cover no part of the lofted lining (chainage {c_lo} .. {c_hi} m, developed arc {s_lo} .. {s_hi} m; {} knots)",
                along.knots.len()
            ))
        })
    }

    /// The parameters of an ortho over chainages `chainage_m` and arcs
    /// `arc_m` (low, high) at `resolution_m`: the chainage origin floored
    /// and the arc origin ceiled to a multiple of it (neighbouring blocks'
    /// grids line up); `feather_m` 0.02, `preview_max_px` 4096. `None` for
    /// an extent that is not finite.
    pub fn of_extent(resolution_m: f64, chainage_m: [f64; 2], arc_m: [f64; 2], bit_depth: BitDepth) -> Option<Self> {
        let res = resolution_m;
        let ([c_lo, c_hi], [s_lo, s_hi]) = (chainage_m, arc_m);
        let c0 = (c_lo / res).floor() * res;
        let a0 = (s_hi / res).ceil() * res;
        [c0, c_hi, a0, s_lo].iter().all(|v| v.is_finite()).then(|| OrthoParams {
            resolution_m: res,
            feather_m: 0.02,
            chainage_origin_m: c0,
            width: ((c_hi - c0) / res).ceil().max(1.0) as u32,
            arc_origin_m: a0,
            height: ((a0 - s_lo) / res).ceil().max(1.0) as u32,
            bit_depth,
            preview_max_px: 4096,
        })
    }
}

/// The chainage range of the images' scan lines (outer edges) within `limits_m`.
///
/// # Errors
/// No image.
pub fn chainage_extent(views: &[SectionView], limits_m: [f64; 2]) -> Result<[f64; 2], ReconError> {
    if views.is_empty() {
        return Err(ReconError::Invalid("an orthophoto needs at least one image".into()));
    }
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in views {
        let (a, b) = (v.sensor.chainage_of_line(-0.5), v.sensor.chainage_of_line(v.lines as f64 - 0.5));
        lo = lo.min(a.min(b));
        hi = hi.max(a.max(b));
    }
    Ok([lo.max(limits_m[0]), hi.min(limits_m[1])])
}

/// What the sections of a lofted ortho are like over its columns (for the
/// sidecar): curve lengths and the feet's developed arcs.
#[derive(Debug, Clone, Copy, serde::Serialize, serde::Deserialize, PartialEq)]
pub struct DevelopedExtent {
    /// shortest curve, foot to foot (m)
    pub curve_length_min_m: f64,
    /// longest curve (m)
    pub curve_length_max_m: f64,
    /// the left foot's developed arc: lowest, highest (m)
    pub left_foot_arc_m: [f64; 2],
    /// the right foot's developed arc: lowest, highest (m)
    pub right_foot_arc_m: [f64; 2],
    /// largest along-chainage scale at fixed developed arc,
    /// `sqrt(1 + |d(x, y)/dc|^2)`, sampled at every knot at 21 arcs foot to foot
    pub chainage_scale_max: f64,
    /// columns whose section has no crown (no data)
    pub columns_without_section: u32,
    /// smallest along-chainage scale at fixed arc (a swept lining's inner
    /// wall of a curve, below 1); absent for a lofted lining
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub chainage_scale_min: Option<f64>,
}

/// The largest along-chainage scale at fixed developed arc at chainage
/// `c_m`, `sqrt(1 + |d(x, y)/dc|^2)`, by central differences over +-5 mm
/// at 21 arcs from foot to foot (those all three sections hold).
fn chainage_scale(lining: &Lofted, c_m: f64) -> f64 {
    let h = 0.005;
    let (Some(a), Some(b)) = (DevelopedSection::of(lining, c_m - h), DevelopedSection::of(lining, c_m + h)) else {
        return 1.0;
    };
    let ((ra, la), (rb, lb)) = (a.feet_m(), b.feet_m());
    let (lo, hi) = (ra.max(rb), la.min(lb));
    (0..=20)
        .filter_map(|q| {
            let u = lo + (hi - lo) * q as f64 / 20.0;
            let (p, r) = (a.point(u)?, b.point(u)?);
            let rate = (r[0] - p[0]).hypot(r[1] - p[1]) / (2.0 * h);
            Some((1.0 + rate * rate).sqrt())
        })
        .fold(1.0, f64::max)
}

/// Render the orthophoto of a lofted lining to `path` (see the module
/// docs). `load(m)` loads image `m` of `views` (the block's, in order) once.
/// Returns the result and the developed extent of the columns.
///
/// # Errors
/// Loading an image, writing the TIFF.
#[allow(clippy::too_many_arguments)]
pub fn render_lofted(
    path: &Path,
    views: &[SectionView],
    lining: &Lofted,
    along: &AlongAssignment,
    p: &OrthoParams,
    load: &dyn Fn(usize) -> Result<Raster, ReconError>,
    progress: &dyn Fn(u32, u32),
) -> Result<(OrthoResult, DevelopedExtent), ReconError> {
    let tile = 256u32;
    let mut w =
        TiledTiffWriter::create(path, p.width, p.height, tile, p.bit_depth, "tunnelrecon developed orthophoto")?;
    let (nx, ny) = w.tiles();
    let mut rasters: Vec<Option<Raster>> = (0..views.len()).map(|_| None).collect();
    for m in along.images() {
        if m < views.len() {
            rasters[m] = Some(load(m)?);
        }
    }
    let mut prev = PreviewSums::new(p);
    let scale = p.bit_depth.max_value();
    let height = p.height as usize;
    let mut covered = 0u64;
    let mut ext = DevelopedExtent {
        curve_length_min_m: f64::INFINITY,
        curve_length_max_m: f64::NEG_INFINITY,
        left_foot_arc_m: [f64::INFINITY, f64::NEG_INFINITY],
        right_foot_arc_m: [f64::INFINITY, f64::NEG_INFINITY],
        chainage_scale_max: 1.0,
        columns_without_section: 0,
        chainage_scale_min: None,
    };
    for tx in 0..nx {
        let cols: Vec<u32> = (tx * tile..((tx + 1) * tile).min(p.width)).collect();
        // one column: its samples, pixels with data, and its section's length and feet
        type Column = (Vec<u16>, u64, Option<(f64, (f64, f64))>);
        // a few neighbouring columns at a time, row by row: their scan lines are neighbours in
        // the images, so one cache line of a source row serves them all (a column alone walks
        // its image across the rows, a cache miss per sample)
        let columns: Vec<Column> = cols
            .par_chunks(COLUMNS_TOGETHER)
            .flat_map_iter(|chunk| {
                // per column: its section and stitching, each image's view of it and scan line there
                struct Col<'v, 's> {
                    sec: DevelopedSection,
                    asg: crate::stitch::Assignment,
                    at: Vec<Option<(ViewAt<'v, 's>, f64)>>,
                    segment: usize,
                    out: Vec<u16>,
                    n: u64,
                }
                let mut state: Vec<Option<Col>> = chunk
                    .iter()
                    .map(|&col| {
                        let c = p.chainage_origin_m + (col as f64 + 0.5) * p.resolution_m;
                        let (sec, asg) = (DevelopedSection::of(lining, c)?, along.at(c)?);
                        let at = views
                            .iter()
                            .enumerate()
                            .map(|(m, v)| {
                                let k = v.sensor.line_of_chainage(c);
                                (rasters[m].is_some() && v.has_line(k)).then(|| (v.at(&sec), k))
                            })
                            .collect();
                        Some(Col { sec, asg, at, segment: 0, out: vec![0u16; height], n: 0 })
                    })
                    .collect();
                for row in 0..height {
                    let u = p.arc_origin_m - (row as f64 + 0.5) * p.resolution_m;
                    for col in state.iter_mut().flatten() {
                        let Some(pt) = col.sec.point_near(u, &mut col.segment) else { continue };
                        let (mut acc, mut wsum) = (0.0, 0.0);
                        for (m, wt) in col.asg.weights(u, p.feather_m) {
                            let (Some((view, k)), Some(r)) = (&col.at[m], &rasters[m]) else { continue };
                            let Some(i) = view.pixel(&col.sec.curve, pt) else { continue };
                            if let Some(val) = bilinear(r, i, *k) {
                                acc += wt * on_16_bit(r, val);
                                wsum += wt;
                            }
                        }
                        if wsum > 0.0 {
                            col.out[row] = quantised(acc / wsum, scale);
                            col.n += 1;
                        }
                    }
                }
                state
                    .into_iter()
                    .map(|c| match c {
                        Some(c) => {
                            let info = Some((c.sec.length_m(), c.sec.feet_m()));
                            (c.out, c.n, info)
                        }
                        None => (vec![0u16; height], 0, None),
                    })
                    .collect::<Vec<Column>>()
            })
            .collect();
        for (q, (data, n, info)) in columns.iter().enumerate() {
            covered += n;
            match info {
                Some((len, (right, left))) => {
                    ext.curve_length_min_m = ext.curve_length_min_m.min(*len);
                    ext.curve_length_max_m = ext.curve_length_max_m.max(*len);
                    ext.left_foot_arc_m = [ext.left_foot_arc_m[0].min(*left), ext.left_foot_arc_m[1].max(*left)];
                    ext.right_foot_arc_m = [ext.right_foot_arc_m[0].min(*right), ext.right_foot_arc_m[1].max(*right)];
                }
                None => ext.columns_without_section += 1,
            }
            prev.add_column(cols[q], data, scale);
        }
        let data: Vec<&[u16]> = columns.iter().map(|c| c.0.as_slice()).collect();
        write_column_tiles(&mut w, tx, ny, tile, &data, height)?;
        progress(cols.last().map_or(0, |c| c + 1), p.width);
    }
    w.finish()?;
    for (c, _) in &along.knots {
        ext.chainage_scale_max = ext.chainage_scale_max.max(chainage_scale(lining, *c));
    }
    let preview = prev.preview();
    let (pw, ph) = (prev.pw, prev.ph);
    Ok((
        OrthoResult {
            covered_fraction: covered as f64 / (p.width as f64 * p.height as f64),
            preview_width: pw,
            preview_height: ph,
            preview,
        },
        ext,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use tunnelrecon_geometry::{BlockFrame, Profile};

    /// A finely sampled circular arch of radius `r_m` about the axis, from
    /// 0.2 rad below the left springing to as far below the right one.
    fn arch(r_m: f64) -> LiningPolyline {
        let n = 4000;
        LiningPolyline::new(
            (0..=n)
                .map(|k| {
                    let a = std::f64::consts::FRAC_PI_2 + 1.77 * (1.0 - 2.0 * k as f64 / n as f64);
                    [r_m * a.cos(), r_m * a.sin()]
                })
                .collect(),
        )
        .unwrap()
    }

    fn geometry() -> LoftedOrthoGeometry {
        let frame = BlockFrame::new([351_020.0, 4_812_030.0, 480.0], [0.6, 0.8, 0.01], 100.0).unwrap();
        // the radius grows 0.5 m over 10 m of chainage
        let lining = Lofted::new(frame, vec![(100.0, arch(5.0)), (105.0, arch(5.2)), (110.0, arch(5.5))]).unwrap();
        LoftedOrthoGeometry {
            resolution_m: 0.001,
            chainage_origin_m: 99.0,
            arc_origin_m: 9.0,
            lining: Arc::new(lining),
        }
    }

    #[test]
    fn pixel_world_pixel_round_trips_on_the_lining() {
        let g = geometry();
        let mut n = 0;
        for (q, col) in [0.0, 1234.5, 5999.25, 7777.0, 10999.0, 11999.5].iter().enumerate() {
            for row in [10.0, 2000.3, 8999.0, 12345.6, 17000.0] {
                let Some(w) = g.pixel_to_world(row + q as f64, *col) else { continue };
                let (r2, c2) = g.world_to_pixel(w).unwrap();
                // 1e-6 m is a milli-pixel at 1 mm/px
                assert!((r2 - row - q as f64).abs() * g.resolution_m < 1e-6, "row {row}: {r2}");
                assert!((c2 - col).abs() * g.resolution_m < 1e-6, "col {col}: {c2}");
                // on the lining: the lofted surface's own closest point is the point itself
                let l = g.lining.alignment().block_from_world(w);
                let d = g.lining.section_at(l[1]).signed_distance_m([l[0], l[2]]);
                assert!(d.abs() < 1e-6, "{d} m off the lining");
                n += 1;
            }
        }
        assert!(n >= 25, "{n} pixels on the lining");
    }

    #[test]
    fn developed_arcs_are_true_lengths_from_the_crown_of_each_section() {
        // the closed form: on a circle of radius r the developed arc u is the point at angle pi/2 + u / r
        let g = geometry();
        for c in [99.5, 100.0, 102.5, 105.0, 107.0, 110.0, 111.0] {
            let r = if c <= 100.0 {
                5.0
            } else if c <= 105.0 {
                5.0 + 0.2 * (c - 100.0) / 5.0
            } else if c <= 110.0 {
                5.2 + 0.3 * (c - 105.0) / 5.0
            } else {
                5.5
            };
            let sec = DevelopedSection::of(&g.lining, c).unwrap();
            let (right, left) = sec.feet_m();
            assert!((left - 1.77 * r).abs() < 1e-5 && (right + 1.77 * r).abs() < 1e-5, "c {c}: feet {right} {left}");
            assert!((sec.length_m() - 3.54 * r).abs() < 1e-5);
            for u in [-8.0, -3.1, 0.0, 0.7, 4.4, 8.0] {
                let Some(p) = sec.point(u) else {
                    assert!(u.abs() > 1.77 * r, "c {c}: no point at {u}");
                    continue;
                };
                let a = std::f64::consts::FRAC_PI_2 + u / r;
                // the polyline's sagitta between 4000 vertices is 1 um
                assert!((p[0] - r * a.cos()).hypot(p[1] - r * a.sin()) < 1e-5, "c {c} u {u}: {p:?}");
                assert!((sec.arc_of(p) - u).abs() < 1e-9);
            }
        }
        // beyond the feet: no data
        let (_, left) = DevelopedSection::of(&g.lining, 100.0).unwrap().feet_m();
        let (row, col) = g.pixel_of(left + 0.01, 100.0);
        assert!(g.pixel_to_world(row, col).is_none());
    }

    #[test]
    fn the_chainage_scale_is_the_closed_form_of_a_widening_circle() {
        // between 100 and 105 m the radius grows 0.04 m/m; at fixed developed
        // arc u the point r (-sin(u/r), cos(u/r)) moves at 0.04 sqrt(1 + (u/r)^2)
        let g = geometry();
        let r = 5.1;
        for u in [0.0, 2.0, -5.0, 8.0] {
            let (row, col) = g.pixel_of(u, 102.5);
            let m = g.metric_at(row, col).unwrap();
            let rate = 0.04 * (1.0 + (u / r) * (u / r)).sqrt();
            assert_eq!(m[0], 1.0);
            assert!((m[1] - (1.0 + rate * rate).sqrt()).abs() < 1e-6, "u {u}: {m:?}");
        }
        // the largest scale is at the feet (|u| = 1.77 r): between the closed form there and at |u| = 8 m
        let at = |u: f64| (1.0 + 0.0016 * (1.0 + (u / r) * (u / r))).sqrt();
        let k = chainage_scale(&g.lining, 102.5);
        assert!(k <= at(1.77 * r) + 1e-9 && k >= at(8.0), "{k}: {} .. {}", at(8.0), at(1.77 * r));
    }

    #[test]
    fn the_inverse_mapping_finds_the_pixel_that_the_3d_cast_sent_there() {
        // the oracle: the general per-pixel 3-D cast of the pixel mapping
        use crate::mapping::cast_pixel;
        use tunnelrecon_camera::Direction;
        let g = geometry();
        for d in [Direction::Ccw, Direction::Cw] {
            let mut s = crate::mapping::tests::sensor(-1.5, 1.0, 159.0, d);
            s.profile = tunnelrecon_geometry::ProfileModel::Measured(arch(5.0));
            s.frame = *g.lining.alignment();
            s.chainage_start_m = 101.0;
            let view = SectionView { sensor: &s, lines: 4000 };
            let mut n = 0;
            for i in [0.0, 17.5, 300.0, 511.25, 767.0] {
                for k in [0.0, 1234.0, 2500.5, 3999.0] {
                    let hit = cast_pixel(&s.camera, &s.poses(), g.lining.as_ref(), i, k).unwrap();
                    let (row, col) = g.world_to_pixel(hit.point_world).unwrap();
                    let (u, c) = g.arc_chainage(row, col);
                    assert!((c - s.chainage_of_line(k)).abs() < 1e-9, "sections are normal to the axis");
                    let sec = DevelopedSection::of(&g.lining, c).unwrap();
                    let i2 = view.pixel_of_section(&sec, sec.point(u).unwrap()).unwrap();
                    assert!((i2 - i).abs() < 1e-6, "{d:?} ({i}, {k}): pixel {i2}");
                    let w = g.pixel_to_world(row, col).unwrap();
                    let e = (0..3).map(|q| (w[q] - hit.point_world[q]).powi(2)).sum::<f64>().sqrt();
                    assert!(e < 1e-6, "{e} m");
                    n += 1;
                }
            }
            assert_eq!(n, 20);
        }
    }

    #[test]
    fn the_fold_prefilter_and_the_direction_pixel_change_no_pixel() {
        // the oracle: the pixel of the ray's angle and a brute-force cast of every point
        // (hidden when the ray's first hit is elsewhere), on a lining with a deep niche and a
        // wiggly measured-like wall, seen from sensors all round, both directions, both models
        use tunnelrecon_camera::Direction;
        let mut pts = vec![[-2.0, -1.0], [-2.0, 0.0], [-3.0, 0.0], [-3.0, 0.5], [-2.0, 0.5], [-2.0, 2.0]];
        pts.extend((1..200).map(|j| [-2.0 + 4.0 * j as f64 / 200.0, 2.0 + 0.003 * (j as f64 * 1.7).sin()]));
        pts.extend([[2.0, 2.0], [2.0, -1.0]]);
        let sec = DevelopedSection::new(LiningPolyline::new(pts).unwrap()).unwrap();
        let (lo, hi) = sec.feet_m();
        let (mut checked, mut hidden) = (0, 0);
        for (x, y, theta) in
            [(1.0, 0.8, 160.0), (1.5, -0.5, 120.0), (-1.0, 1.0, 200.0), (0.0, 0.0, 90.0), (1.2, 1.5, 185.0)]
        {
            for d in [Direction::Ccw, Direction::Cw] {
                let mut s = crate::mapping::tests::sensor(x, y, theta, d);
                s.profile = tunnelrecon_geometry::ProfileModel::Measured(sec.curve.clone());
                for linear in [false, true] {
                    if linear {
                        s.camera = s.camera.linearized();
                    }
                    let view = SectionView { sensor: &s, lines: 10 };
                    let at = view.at(&sec);
                    let o = view.origin();
                    for q in 1..20000 {
                        let p = sec.point(lo + (hi - lo) * q as f64 / 20000.0).unwrap();
                        let d2 = [p[0] - o[0], p[1] - o[1]];
                        let reference = s.camera.pixel_of(&s.pose, d2[1].atan2(d2[0])).filter(|&i| {
                            i >= -0.5 && i <= s.camera.pixels as f64 - 0.5 && {
                                let h = sec.curve.cast(o, d2);
                                h.is_some_and(|h| (h.range_m - d2[0].hypot(d2[1])).abs() <= HIDDEN_M)
                            }
                        });
                        let got = at.pixel(&sec.curve, p);
                        match (reference, got) {
                            (Some(a), Some(b)) => assert!((a - b).abs() < 1e-9, "{a} vs {b}"),
                            (None, None) => {}
                            _ => panic!(
                                "sensor ({x}, {y}, {theta}) {d:?} linear {linear}: {p:?}: {reference:?} vs {got:?}"
                            ),
                        }
                        checked += got.is_some() as usize;
                        hidden +=
                            (s.camera.pixel_of(&s.pose, d2[1].atan2(d2[0])).is_some_and(|i| (0.0..767.0).contains(&i))
                                && reference.is_none()) as usize;
                    }
                }
            }
        }
        assert!(checked > 50_000 && hidden > 500, "{checked} seen, {hidden} hidden");
    }

    #[test]
    fn a_point_is_hidden_only_where_the_curve_folds_back() {
        // a square lining with a deep niche in its left wall
        let pts = vec![
            [-2.0, -1.0],
            [-2.0, 0.0],
            [-3.0, 0.0],
            [-3.0, 0.5],
            [-2.0, 0.5],
            [-2.0, 2.0],
            [2.0, 2.0],
            [2.0, -1.0],
        ];
        let curve = LiningPolyline::new(pts.clone()).unwrap();
        let sec = DevelopedSection::new(curve).unwrap();
        // the crown at (0, 2); 2 m to the right foot, 2 + 1.5 + 1 + 0.5 + 1 + 1 m to the left one
        assert_eq!(sec.feet_m(), (-5.0, 7.0));
        // from the right of the axis the niche folds back (its far wall runs towards the sensor)
        let o = [1.0, 0.8];
        let folds = Folds::new(&pts, o);
        assert_eq!(folds.spans.len(), 1);
        assert!(Folds::new(&[[-2.0, -1.0], [-2.0, 2.0], [2.0, 2.0], [2.0, -1.0]], o).spans.is_empty());
        // the niche's ceiling hides behind the wall above its mouth; its back wall is in view
        let hidden = [-2.5, 0.5];
        let seen = [-3.0, 0.2];
        let first = |p: P2| {
            let d = [p[0] - o[0], p[1] - o[1]];
            sec.curve.cast(o, d).is_some_and(|h| (h.range_m - d[0].hypot(d[1])).abs() < HIDDEN_M)
        };
        assert!(!first(hidden) && first(seen));
        // the brute-force oracle: on a fine walk along the curve, a point is
        // hidden only at a folded angle
        let (lo, hi) = sec.feet_m();
        let mut hidden_seen = 0;
        for q in 1..20000 {
            let u = lo + (hi - lo) * q as f64 / 20000.0;
            let p = sec.point(u).unwrap();
            if !first(p) {
                assert!(folds.contains(p), "u {u}: hidden outside the folds");
                hidden_seen += 1;
            }
            if !folds.contains(p) {
                assert!(first(p), "u {u}");
            }
        }
        assert!(hidden_seen > 100, "{hidden_seen}");
    }
}
