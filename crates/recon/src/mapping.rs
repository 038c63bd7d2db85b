//! Every pixel of an image to 3D, fast.
//!
//! The profile is the block's (one per block), so sensor pixel `i` sees the
//! same section point `(x_i, y_i)` on every scan line; only the chainage
//! `c(k) = c0 + step k` changes. A pixel's world point is therefore
//! `A_k + W_i` with `W_i = right x_i + up y_i` per row and
//! `A_k = origin + axis (c(k) - c_origin)` per column: three additions per
//! pixel once the rows are cast. World coordinates are formed relative to
//! the frame origin and added last, in f64.
//!
//! A lining that changes along the tunnel but is still made of plane
//! sections along the block's straight axis (a measured lining, lofted
//! between its curves) keeps the poses' structure: every scan line lies in
//! one section, so a line casts its pixels in 2-D against the one profile at
//! its chainage (the *sectional* form, one profile per line instead of one
//! per image). On a lofted lining (the measured model) the lines of one
//! stretch between two sections share one table: each pixel's ray is the
//! same on every line and the curve's vertices are linear in the chainage,
//! so [`tunnelrecon_geometry::fan`] casts it in closed form against the few
//! segments it can meet (some 10 ns a pixel instead of some 300 ns plus
//! 250 us a line). Anything else (trajectories, curved axes) casts each pixel's
//! ray in 3-D ([`cast_pixel`]), the oracle of both fast forms; smooth
//! per-line poses (a vehicle's trajectory, [`LinePoses::smooth`]) cast every
//! pixel on key lines only, up to 64 lines apart, and interpolate each
//! pixel's point linearly between them (the *keyed* form: the step halves
//! until the interpolation is within 0.05 mm of the cast at the middle lines
//! of a sample of stretches and pixels).

use crate::sensor::section_of_pixel;
use crate::{ReconError, Sensor};
use rayon::prelude::*;
use std::sync::Arc;
use tunnelrecon_camera::line_poses::ray_in_camera;
use tunnelrecon_camera::model::pixel_on_profile;
use tunnelrecon_camera::{BlockLinear, Intrinsics, LinePoses};
use tunnelrecon_cloud::PointChunk;
use tunnelrecon_geometry::lining::{LiningSurface, Ray3, SurfaceHit};
use tunnelrecon_geometry::v3::{norm, sub};
use tunnelrecon_geometry::{FanStretch, Lofted, Profile, ProfileModel, RayFan, P3};

/// The per-row and per-column terms of an image's mapping.
pub struct ImageMapping {
    /// section point of every sensor pixel (block frame, m; on scan line 0
    /// for general poses and the sectional form); NaN where the pixel's ray
    /// passes the feet of an open (measured) lining on that line
    pub section: Vec<[f64; 2]>,
    /// arc coordinate of every sensor pixel along the profile (m), the
    /// [`Profile`] convention: counter-clockwise from the invert; NaN as
    /// `section`
    pub arc_m: Vec<f64>,
    /// footprint of every sensor pixel along the profile (m); NaN as
    /// `section` (and beside such a pixel)
    pub footprint_m: Vec<f64>,
    lines: Lines,
    /// pixels
    pub pixels: u32,
}

/// How a scan line's points follow from the rows.
enum Lines {
    /// `A_k + W_i`: block-linear poses on a prismatic lining
    Linear(Linear),
    /// block-linear poses on a lining of plane sections along the same
    /// axis: each scan line cast in 2-D against the section at its chainage
    Sectional(Box<Sectional>),
    /// every pixel cast on its own through the poses onto the surface
    General(General),
    /// smooth per-line poses: every pixel cast on key lines, linear between
    Keyed(Box<Keyed>),
}

/// The keyed form: the general cast on key lines — every `step`-th line,
/// the last, and the line nearest each of the poses' knots
/// ([`LinePoses::knots`]: a trajectory's rows, where its linear pieces
/// meet) — each pixel's point linear in the line between; `step` is the
/// largest power of two up to [`KEY_STEP_MAX`] at which the interpolation
/// stays within [`KEY_TOLERANCE_M`] of the cast at the middle lines of a
/// sample of stretches and pixels. Between two knots the pose is one
/// linear piece, so a trajectory's noise (rough from row to row) does not
/// break the interpolation; a key line is cast in 2-D against the prism
/// along the lining there ([`LiningSurface::as_prismatic`], or
/// [`LiningSurface::tangent_prism`] at the station of the line's middle
/// pixel on a swept lining).
struct Keyed {
    general: General,
    /// the key lines, increasing (the image's first and last among them)
    keys: Vec<u32>,
    step: u32,
    /// the key lines' points, `keys.len()` x pixels (NaN where a ray misses)
    points: Vec<P3>,
    pixels: u32,
}

/// The keyed form's largest step (lines).
const KEY_STEP_MAX: u32 = 64;
/// The keyed form's interpolation tolerance (m).
const KEY_TOLERANCE_M: f64 = 5e-5;

/// Scan line `k` of `general`'s poses cast in 2-D against the prism `p`
/// (its section plane's coordinates: the ray's direction split into the
/// section and the axis).
fn cast_line_in_prism(general: &General, p: &tunnelrecon_geometry::lining::Prismatic, k: u32, pixels: u32) -> Vec<P3> {
    let f = &p.alignment;
    let iso = general.poses.world_from_camera(k as f64);
    let o = iso.translation.vector;
    let ob = f.block_from_world([o.x, o.y, o.z]);
    let dot = |d: &nalgebra::Vector3<f64>, e: P3| d.x * e[0] + d.y * e[1] + d.z * e[2];
    (0..pixels)
        .map(|i| {
            let d = iso.rotation * ray_in_camera(&general.camera, i as f64);
            let (dx, dc, dy) = (dot(&d, f.right), dot(&d, f.axis), dot(&d, f.up));
            let n2 = dx.hypot(dy);
            match p.profile.ray_param([ob[0], ob[2]], [dx / n2, dy / n2]) {
                Some(s) => {
                    let t = s / n2;
                    f.world_from_block([ob[0] + t * dx, ob[1] + t * dc, ob[2] + t * dy])
                }
                None => [f64::NAN; 3],
            }
        })
        .collect()
}

impl Keyed {
    fn build(general: General, pixels: u32) -> Keyed {
        let r = general.poses.lines();
        let (first, last) = (r.start.max(0.0).ceil() as u32, (r.end - 1.0).max(0.0).floor() as u32);
        // on a prismatic lining a key line's pixels are cast in 2-D in the block's section, on
        // a swept one in the section of the tangent prism at the line's middle pixel (the
        // general cast stays the oracle of the interpolation's check)
        let prism = general.surface.as_prismatic().cloned();
        let cast_line = |k: u32| -> Vec<P3> {
            if let Some(p) = &prism {
                return cast_line_in_prism(&general, p, k, pixels);
            }
            let local = general.hit(pixels / 2, k).and_then(|h| general.surface.tangent_prism(h.chainage_m));
            match local {
                Some(p) => cast_line_in_prism(&general, &p, k, pixels),
                None => (0..pixels).map(|i| general.world(i, k)).collect(),
            }
        };
        let cast_keys = |keys: &[u32]| -> Vec<P3> { keys.par_iter().flat_map_iter(|&k| cast_line(k)).collect() };
        let knots: Vec<u32> = general
            .poses
            .knots()
            .into_iter()
            .filter(|x| x.is_finite())
            .map(|x| x.round().clamp(first as f64, last as f64) as u32)
            .collect();
        let keys_of = |step: u32| {
            let mut keys: Vec<u32> = (first..=last).step_by(step as usize).collect();
            keys.push(last);
            keys.extend(&knots);
            keys.sort_unstable();
            keys.dedup();
            keys
        };
        let mut step = KEY_STEP_MAX;
        loop {
            let keys = keys_of(step);
            let points = cast_keys(&keys);
            let k = Keyed { general: general.clone(), keys, step, points, pixels };
            if step == 1 || k.worst_sampled_m() <= KEY_TOLERANCE_M {
                return k;
            }
            step /= 2;
        }
    }
    /// The largest distance between the interpolation and the cast at the
    /// middle line of every 8th stretch, every 32nd pixel.
    fn worst_sampled_m(&self) -> f64 {
        let n = self.keys.len().saturating_sub(1);
        let sample: Vec<(usize, u32)> =
            (0..n).step_by(8).flat_map(|j| (0..self.pixels).step_by(32).map(move |i| (j, i))).collect();
        sample
            .into_par_iter()
            .filter_map(|(j, i)| {
                let (a, b) = (self.keys[j], self.keys[j + 1]);
                (b > a + 1).then(|| {
                    let k = (a + b) / 2;
                    let (p, q) = (self.world(i, k), self.general.world(i, k));
                    if p[0].is_nan() || q[0].is_nan() {
                        0.0
                    } else {
                        norm(sub(p, q))
                    }
                })
            })
            .reduce(|| 0.0, f64::max)
    }
    /// The stretch of line `k` (its first key line's index) and the fraction along it.
    #[inline]
    fn stretch(&self, k: u32) -> (usize, f64) {
        let j = self.keys.partition_point(|&x| x <= k).saturating_sub(1);
        let j = j.min(self.keys.len().saturating_sub(2));
        let (a, b) = (self.keys[j], self.keys[j + 1]);
        (j, (k as f64 - a as f64) / (b - a).max(1) as f64)
    }
    #[inline]
    fn at(&self, (j, f): (usize, f64), i: u32) -> P3 {
        let n = self.pixels as usize;
        let (p, q) = (self.points[j * n + i as usize], self.points[(j + 1) * n + i as usize]);
        [p[0] + f * (q[0] - p[0]), p[1] + f * (q[1] - p[1]), p[2] + f * (q[2] - p[2])]
    }
    fn world(&self, i: u32, k: u32) -> P3 {
        self.at(self.stretch(k), i)
    }
}

struct Linear {
    row_world: Vec<P3>,
    origin_world: P3,
    axis: P3,
    chainage_at_origin_m: f64,
    chainage_start_m: f64,
    line_step_m: f64,
}

struct Sectional {
    camera: Intrinsics,
    poses: BlockLinear,
    surface: Arc<dyn LiningSurface>,
    /// every pixel's ray (block section coordinates), when the surface is lofted
    fan: Option<RayFan>,
}

#[derive(Clone)]
struct General {
    camera: Intrinsics,
    poses: Arc<dyn LinePoses>,
    surface: Arc<dyn LiningSurface>,
}

/// Per-line poses of a vehicle driving along `frame`'s axis at 11 m/s from
/// chainage `c0_m`, `lines` scan lines `step_m` apart, swaying 50 mm and
/// rolling and pitching 0.3 deg (periods 23 m, 1.7 s, 2.3 s), its INS at
/// 200 Hz, the camera mounted at `mount`: the poses of the benchmark and
/// the keyed form's tests.
///
/// # Panics
/// Never for a valid frame (the rows are increasing by construction).
pub fn demo_trajectory_poses(
    frame: &tunnelrecon_geometry::BlockFrame,
    c0_m: f64,
    lines: u32,
    step_m: f64,
    mount: tunnelrecon_camera::trajectory::Mount,
) -> tunnelrecon_camera::trajectory::MountedPoses {
    use tunnelrecon_camera::trajectory::{LineTable, MountedPoses, Trajectory, TrajectoryRow};
    let v = 11.0;
    let (t0, t1) = (c0_m / v - 0.5, (c0_m + step_m * lines as f64) / v + 0.5);
    let a = frame.axis;
    let heading = a[0].atan2(a[1]).to_degrees();
    let pitch0 = a[2].asin().to_degrees();
    let rows: Vec<TrajectoryRow> = (0..((t1 - t0) * 200.0).ceil() as usize)
        .map(|j| {
            let t = t0 + j as f64 / 200.0;
            let c = v * t;
            let sway = 0.05 * (2.0 * std::f64::consts::PI * c / 23.0).sin();
            TrajectoryRow {
                time_s: t,
                position: frame.world_from_block([sway, c, -1.0]),
                roll_deg: 0.3 * (2.0 * std::f64::consts::PI * t / 1.7).sin(),
                pitch_deg: pitch0 + 0.3 * (2.0 * std::f64::consts::PI * t / 2.3).cos(),
                heading_deg: heading,
            }
        })
        .collect();
    #[allow(clippy::expect_used)]
    let trajectory = std::sync::Arc::new(Trajectory::new(rows).expect("increasing rows"));
    let table = vec![(0.0, c0_m / v), (lines as f64, (c0_m + step_m * lines as f64) / v)];
    #[allow(clippy::expect_used)]
    let times = LineTable::new(table, "time_s").expect("increasing rows");
    #[allow(clippy::expect_used)]
    MountedPoses::new(trajectory, times, mount, lines).expect("covered")
}

/// The general (slow) path: sensor pixel `i` at scan line `k` cast from the
/// camera's world pose onto the lining. It is the oracle of the fast path
/// and the path for poses or linings that vary along the image.
pub fn cast_pixel(
    camera: &Intrinsics,
    poses: &dyn LinePoses,
    surface: &dyn LiningSurface,
    i: f64,
    k: f64,
) -> Option<SurfaceHit> {
    let iso = poses.world_from_camera(k);
    let d = iso.rotation * ray_in_camera(camera, i);
    let o = iso.translation.vector;
    surface.cast(&Ray3 { origin_world: [o.x, o.y, o.z], dir_world: [d.x, d.y, d.z] })
}

impl ImageMapping {
    /// Cast every sensor pixel of `s` onto its profile.
    ///
    /// # Errors
    /// A pixel whose ray misses the profile (named).
    pub fn new(s: &Sensor) -> Result<Self, ReconError> {
        Self::from_parts(&s.image, &s.camera, Arc::new(s.poses()), Arc::new(s.surface()))
    }

    /// The mapping of image `image` taken with `camera` at `poses` of the
    /// lining `surface`: the fast `A_k + W_i` form when the poses are
    /// block-linear on a prismatic lining of the same block, else the
    /// general per-pixel cast ([`cast_pixel`]).
    ///
    /// # Errors
    /// A pixel whose ray misses the lining (named; on scan line 0 for
    /// general poses).
    pub fn from_parts(
        image: &str,
        camera: &Intrinsics,
        poses: Arc<dyn LinePoses>,
        surface: Arc<dyn LiningSurface>,
    ) -> Result<Self, ReconError> {
        let n = camera.pixels;
        let fast = match (poses.as_block_linear(), surface.as_prismatic()) {
            (Some(b), Some(p)) if b.world_from_block == p.alignment => Some((b.clone(), p.clone())),
            _ => None,
        };
        let sectional = match (poses.as_block_linear(), surface.sectional_axis()) {
            (Some(b), Some(axis)) if fast.is_none() && b.world_from_block == *axis => Some(b.clone()),
            _ => None,
        };
        if let Some(b) = sectional {
            let fan = match surface.as_lofted() {
                Some(_) => Some(pixel_fan(image, camera, &b)?),
                None => None,
            };
            return Sectional { camera: *camera, poses: b, surface, fan }.mapping(image);
        }
        let Some((b, lining)) = fast else {
            let miss = |i: u32| ReconError::RayMisses { image: image.to_string(), pixel: i };
            let k0 = poses.lines().start;
            let at = |i: f64| cast_pixel(camera, poses.as_ref(), surface.as_ref(), i, k0);
            let hits: Vec<SurfaceHit> =
                (0..n).into_par_iter().map(|i| at(i as f64).ok_or_else(|| miss(i))).collect::<Result<_, _>>()?;
            let edges: Vec<P3> = (0..=n)
                .into_par_iter()
                .map(|e| at(e as f64 - 0.5).map(|h| h.point_world).ok_or_else(|| miss(e.saturating_sub(1))))
                .collect::<Result<_, _>>()?;
            let section = hits.iter().map(|h| surface.profile_at(h.chainage_m).point_at_arc(h.arc_m).0).collect();
            let footprint_m = edges.windows(2).map(|w| norm(sub(w[1], w[0]))).collect();
            let general = General { camera: *camera, poses, surface };
            let r = general.poses.lines();
            let lines = if general.poses.smooth() && r.end.is_finite() && r.end - r.start >= 2.0 {
                Lines::Keyed(Box::new(Keyed::build(general, n)))
            } else {
                Lines::General(general)
            };
            return Ok(ImageMapping {
                section,
                arc_m: hits.iter().map(|h| h.arc_m).collect(),
                footprint_m,
                lines,
                pixels: n,
            });
        };
        let in_sensor = b.sensor_frame.profile_in_sensor(&lining.profile);
        let cast = |i: f64| section_of_pixel(image, camera, &b, &in_sensor, i);
        let edges: Vec<[f64; 2]> = (0..=n).into_par_iter().map(|e| cast(e as f64 - 0.5)).collect::<Result<_, _>>()?;
        let section: Vec<[f64; 2]> = (0..n).into_par_iter().map(|i| cast(i as f64)).collect::<Result<_, _>>()?;
        let arc_m: Vec<f64> = section.par_iter().map(|p| lining.profile.arc_of(*p)).collect();
        let footprint_m: Vec<f64> =
            (0..n as usize).map(|i| (edges[i + 1][0] - edges[i][0]).hypot(edges[i + 1][1] - edges[i][1])).collect();
        let f = &b.world_from_block;
        let row_world: Vec<P3> =
            section.iter().map(|p| [0, 1, 2].map(|k| f.right[k] * p[0] + f.up[k] * p[1])).collect();
        Ok(ImageMapping {
            section,
            arc_m,
            footprint_m,
            lines: Lines::Linear(Linear {
                row_world,
                origin_world: f.origin_world,
                axis: f.axis,
                chainage_at_origin_m: f.chainage_at_origin_m,
                chainage_start_m: b.chainage_start_m,
                line_step_m: b.line_step_m,
            }),
            pixels: n,
        })
    }

    /// Whether the fast `A_k + W_i` form applies.
    pub fn is_linear(&self) -> bool {
        matches!(self.lines, Lines::Linear(_))
    }

    /// Whether every pixel is cast on its own (neither the `A_k + W_i` nor
    /// the sectional form applies): orders of magnitude slower.
    pub fn is_general(&self) -> bool {
        matches!(self.lines, Lines::General(_))
    }

    /// The keyed form's step (lines between cast key lines), when the poses
    /// are smooth per-line poses (a trajectory).
    pub fn key_step(&self) -> Option<u32> {
        match &self.lines {
            Lines::Keyed(k) => Some(k.step),
            _ => None,
        }
    }

    /// The keyed form's number of cast key lines, when the poses are
    /// smooth per-line poses.
    pub fn key_lines(&self) -> Option<usize> {
        match &self.lines {
            Lines::Keyed(k) => Some(k.keys.len()),
            _ => None,
        }
    }

    /// World point of pixel (row `i`, column `k`); NaN where a general
    /// pixel's ray misses the lining.
    pub fn world(&self, i: u32, k: u32) -> P3 {
        match &self.lines {
            Lines::Linear(l) => l.world(i, k),
            Lines::Sectional(sec) => sec.line(k).point(i, false),
            Lines::General(g) => g.world(i, k),
            Lines::Keyed(g) => g.world(i, k),
        }
    }

    /// Local `(x, c, y)` of pixel (row `i`, column `k`): block coordinates
    /// (for general poses, the lining's section and chainage coordinates).
    pub fn local(&self, i: u32, k: u32) -> P3 {
        match &self.lines {
            Lines::Linear(l) => {
                let p = self.section[i as usize];
                [p[0], l.chainage_start_m + l.line_step_m * k as f64, p[1]]
            }
            Lines::Sectional(sec) => sec.line(k).point(i, true),
            Lines::General(g) => g.local(i, k),
            Lines::Keyed(g) => g.general.local(i, k),
        }
    }

    /// Map scan lines `k0..k1` — every `every`-th row and line, the rows
    /// where `keep(i)` — into `chunk` (cleared first), one scan line after
    /// another, with intensities from `intensity(i, k)` and the `image_row`
    /// and `image_col` columns.
    #[allow(clippy::too_many_arguments)]
    pub fn fill(
        &self,
        k0: u32,
        k1: u32,
        every: u32,
        keep: &(dyn Fn(u32) -> bool + Sync),
        local: bool,
        intensity: &(dyn Fn(u32, u32) -> u16 + Sync),
        chunk: &mut PointChunk,
        rows: &mut Vec<f64>,
        cols: &mut Vec<f64>,
    ) {
        let every = every.max(1);
        let kept: Vec<u32> = (0..self.pixels).step_by(every as usize).filter(|&i| keep(i)).collect();
        let first = k0.div_ceil(every) * every;
        let lines: Vec<u32> = (first..k1).step_by(every as usize).collect();
        let n = kept.len() * lines.len();
        chunk.x.resize(n, 0.0);
        chunk.y.resize(n, 0.0);
        chunk.z.resize(n, 0.0);
        chunk.intensity.resize(n, 0);
        rows.resize(n, 0.0);
        cols.resize(n, 0.0);
        let m = kept.len().max(1);
        let out =
            Columns { x: &mut chunk.x, y: &mut chunk.y, z: &mut chunk.z, intensity: &mut chunk.intensity, rows, cols };
        // one loop per form, so that the fast one stays as tight as before
        match (&self.lines, local) {
            (Lines::Linear(l), false) => out.fill(m, &kept, &lines, intensity, |i, k| l.world(i, k)),
            (Lines::Sectional(sec), local) => match (&sec.fan, sec.surface.as_lofted()) {
                (Some(fan), Some(lofted)) => sec.fill_lofted(out, lofted, fan, m, &kept, &lines, local, intensity),
                _ => out.fill_per_line(m, &kept, &lines, intensity, |k| {
                    let line = sec.line(k);
                    move |i| line.point(i, local)
                }),
            },
            (_, true) => out.fill(m, &kept, &lines, intensity, |i, k| self.local(i, k)),
            (Lines::General(g), false) => out.fill(m, &kept, &lines, intensity, |i, k| g.world(i, k)),
            (Lines::Keyed(g), false) => out.fill_per_line(m, &kept, &lines, intensity, |k| {
                // the line's two key rows, sliced once
                let (j, f) = g.stretch(k);
                let n = g.pixels as usize;
                let (pa, pb) = (&g.points[j * n..(j + 1) * n], &g.points[(j + 1) * n..(j + 2) * n]);
                move |i| {
                    let (p, q) = (pa[i as usize], pb[i as usize]);
                    [p[0] + f * (q[0] - p[0]), p[1] + f * (q[1] - p[1]), p[2] + f * (q[2] - p[2])]
                }
            }),
        }
    }
}

impl Linear {
    fn world(&self, i: u32, k: u32) -> P3 {
        let dc = self.chainage_start_m + self.line_step_m * k as f64 - self.chainage_at_origin_m;
        let w = self.row_world[i as usize];
        [
            self.origin_world[0] + self.axis[0] * dc + w[0],
            self.origin_world[1] + self.axis[1] * dc + w[1],
            self.origin_world[2] + self.axis[2] * dc + w[2],
        ]
    }
}

/// One scan line of the sectional form: the section at its chainage, in
/// the sensor frame.
struct SectionalLine<'a> {
    form: &'a Sectional,
    chainage_m: f64,
    in_sensor: ProfileModel,
}

impl Sectional {
    fn line(&self, k: u32) -> SectionalLine<'_> {
        let chainage_m = self.poses.chainage_of_line(k as f64);
        let in_sensor = self.poses.sensor_frame.profile_in_sensor(&self.surface.profile_at(chainage_m));
        SectionalLine { form: self, chainage_m, in_sensor }
    }
    /// The per-pixel tables of the mapping at the image's first scan line.
    /// A measured lining is open below its feet: a pixel whose ray passes
    /// them (a camera that also sees the road) has NaN entries; an image
    /// none of whose pixels meets the lining is an error.
    fn mapping(self, image: &str) -> Result<ImageMapping, ReconError> {
        let n = self.camera.pixels;
        let k0 = self.poses.lines.start.max(0.0) as u32;
        let (section, arc_m, footprint_m) = {
            let first = self.line(k0);
            let cast = |i: f64| {
                section_of_pixel(image, &self.camera, &self.poses, &first.in_sensor, i).unwrap_or([f64::NAN; 2])
            };
            let edges: Vec<[f64; 2]> = (0..=n).into_par_iter().map(|e| cast(e as f64 - 0.5)).collect();
            let section: Vec<[f64; 2]> = (0..n).into_par_iter().map(|i| cast(i as f64)).collect();
            if section.iter().all(|p| p[0].is_nan()) {
                return Err(ReconError::RayMisses { image: image.to_string(), pixel: 0 });
            }
            let profile = self.surface.profile_at(first.chainage_m);
            let arc_m: Vec<f64> =
                section.par_iter().map(|p| if p[0].is_nan() { f64::NAN } else { profile.arc_of(*p) }).collect();
            let footprint_m: Vec<f64> =
                (0..n as usize).map(|i| (edges[i + 1][0] - edges[i][0]).hypot(edges[i + 1][1] - edges[i][1])).collect();
            (section, arc_m, footprint_m)
        };
        Ok(ImageMapping { section, arc_m, footprint_m, lines: Lines::Sectional(Box::new(self)), pixels: n })
    }
}

/// Every sensor pixel's ray of block-linear poses, in block section
/// coordinates: the same on every scan line.
fn pixel_fan(image: &str, camera: &Intrinsics, b: &BlockLinear) -> Result<RayFan, ReconError> {
    let origin = b.sensor_frame.block_from_sensor([b.pose.x_s_m, b.pose.y_s_m]);
    let dirs = (0..camera.pixels)
        .map(|i| {
            let (s, c) = camera.beta(&b.pose, i as f64).sin_cos();
            [c, s]
        })
        .collect();
    RayFan::new(origin, dirs).map_err(|e| ReconError::Invalid(format!("image {image}: the pixels' rays: {e}")))
}

/// Scan lines per fan table on a lofted lining: the shorter the range, the
/// less a segment sweeps and the fewer segments a ray may meet (a table of
/// 6 144 rays costs some 0.3 ms, 64 lines of them some 4 ms to map).
const GROUP_LINES: u32 = 64;

impl Sectional {
    /// [`ImageMapping::fill`] on a lofted lining: the lines grouped by the
    /// stretch between two sections they fall in (at most [`GROUP_LINES`]
    /// a group), one fan table per group, each line in one tight loop.
    #[allow(clippy::too_many_arguments)]
    fn fill_lofted(
        &self,
        out: Columns<'_>,
        lofted: &Lofted,
        fan: &RayFan,
        m: usize,
        kept: &[u32],
        lines: &[u32],
        local: bool,
        intensity: &(dyn Fn(u32, u32) -> u16 + Sync),
    ) {
        let chainage = |k: u32| self.poses.chainage_of_line(k as f64);
        // runs of lines in one stretch, at most GROUP_LINES long: (first line, last line)
        let mut groups: Vec<(u32, u32)> = Vec::new();
        for &k in lines {
            match groups.last_mut() {
                Some(g)
                    if k - g.0 < GROUP_LINES && lofted.stretch_of(chainage(g.1)) == lofted.stretch_of(chainage(k)) =>
                {
                    g.1 = k
                }
                _ => groups.push((k, k)),
            }
        }
        let tables: Vec<Option<FanStretch<'_>>> =
            groups.par_iter().map(|&(a, b)| lofted.fan_stretch(fan, chainage(a), chainage(b)).ok()).collect();
        let frame = &self.poses.world_from_block;
        out.x
            .par_chunks_mut(m)
            .zip(out.y.par_chunks_mut(m))
            .zip(out.z.par_chunks_mut(m))
            .zip(out.intensity.par_chunks_mut(m))
            .zip(out.rows.par_chunks_mut(m))
            .zip(out.cols.par_chunks_mut(m))
            .zip(lines.par_iter())
            .for_each(|((((((x, y), z), it), r), col), &k)| {
                let g = groups.partition_point(|gr| gr.0 <= k).saturating_sub(1);
                let c = chainage(k);
                match tables.get(g).and_then(Option::as_ref) {
                    Some(t) => t.at(c).for_each(kept, |q, p| {
                        let v = match p {
                            Some(p) if local => [p[0], c, p[1]],
                            Some(p) => frame.world_from_block([p[0], c, p[1]]),
                            None => [f64::NAN; 3],
                        };
                        x[q] = v[0];
                        y[q] = v[1];
                        z[q] = v[2];
                    }),
                    None => {
                        let line = self.line(k);
                        for (q, &i) in kept.iter().enumerate() {
                            let v = line.point(i, local);
                            x[q] = v[0];
                            y[q] = v[1];
                            z[q] = v[2];
                        }
                    }
                }
                for (q, &i) in kept.iter().enumerate() {
                    it[q] = intensity(i, k);
                    r[q] = i as f64;
                    col[q] = k as f64;
                }
            });
    }
}

impl SectionalLine<'_> {
    /// World (or block, when `local`) point of sensor pixel `i`; NaN where
    /// its ray misses the section (past the foot of an open lining).
    fn point(&self, i: u32, local: bool) -> P3 {
        let f = self.form;
        let Ok(p) = pixel_on_profile(&self.in_sensor, &f.camera, &f.poses.pose, i as f64) else {
            return [f64::NAN; 3];
        };
        let q = f.poses.sensor_frame.block_from_sensor(p);
        let l = [q[0], self.chainage_m, q[1]];
        if local {
            l
        } else {
            f.poses.world_from_block.world_from_block(l)
        }
    }
}

impl General {
    fn hit(&self, i: u32, k: u32) -> Option<SurfaceHit> {
        cast_pixel(&self.camera, self.poses.as_ref(), self.surface.as_ref(), i as f64, k as f64)
    }
    fn world(&self, i: u32, k: u32) -> P3 {
        self.hit(i, k).map_or([f64::NAN; 3], |h| h.point_world)
    }
    fn local(&self, i: u32, k: u32) -> P3 {
        self.hit(i, k).map_or([f64::NAN; 3], |h| {
            let p = self.surface.profile_at(h.chainage_m).point_at_arc(h.arc_m).0;
            [p[0], h.chainage_m, p[1]]
        })
    }
}

/// The output columns of [`ImageMapping::fill`].
struct Columns<'a> {
    x: &'a mut Vec<f64>,
    y: &'a mut Vec<f64>,
    z: &'a mut Vec<f64>,
    intensity: &'a mut Vec<u16>,
    rows: &'a mut Vec<f64>,
    cols: &'a mut Vec<f64>,
}

impl Columns<'_> {
    /// [`Columns::fill`] with a per-line setup: `line(k)` gives the point of
    /// each row of scan line `k`.
    fn fill_per_line<L: Fn(u32) -> P3>(
        self,
        m: usize,
        kept: &[u32],
        lines: &[u32],
        intensity: &(dyn Fn(u32, u32) -> u16 + Sync),
        line: impl Fn(u32) -> L + Sync,
    ) {
        self.x
            .par_chunks_mut(m)
            .zip(self.y.par_chunks_mut(m))
            .zip(self.z.par_chunks_mut(m))
            .zip(self.intensity.par_chunks_mut(m))
            .zip(self.rows.par_chunks_mut(m))
            .zip(self.cols.par_chunks_mut(m))
            .zip(lines.par_iter())
            .for_each(|((((((x, y), z), it), r), c), &k)| {
                let point = line(k);
                for (q, &i) in kept.iter().enumerate() {
                    let p = point(i);
                    x[q] = p[0];
                    y[q] = p[1];
                    z[q] = p[2];
                    it[q] = intensity(i, k);
                    r[q] = i as f64;
                    c[q] = k as f64;
                }
            });
    }

    /// One scan line per parallel task, `m` kept rows each.
    fn fill(
        self,
        m: usize,
        kept: &[u32],
        lines: &[u32],
        intensity: &(dyn Fn(u32, u32) -> u16 + Sync),
        point: impl Fn(u32, u32) -> P3 + Sync,
    ) {
        self.x
            .par_chunks_mut(m)
            .zip(self.y.par_chunks_mut(m))
            .zip(self.z.par_chunks_mut(m))
            .zip(self.intensity.par_chunks_mut(m))
            .zip(self.rows.par_chunks_mut(m))
            .zip(self.cols.par_chunks_mut(m))
            .zip(lines.par_iter())
            .for_each(|((((((x, y), z), it), r), c), &k)| {
                for (q, &i) in kept.iter().enumerate() {
                    let p = point(i, k);
                    x[q] = p[0];
                    y[q] = p[1];
                    z[q] = p[2];
                    it[q] = intensity(i, k);
                    r[q] = i as f64;
                    c[q] = k as f64;
                }
            });
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use tunnelrecon_camera::{Direction, Intrinsics, SensorPose};
    use tunnelrecon_geometry::{BlockFrame, Ellipse};

    pub(crate) fn sensor(x: f64, y: f64, theta_deg: f64, direction: Direction) -> Sensor {
        Sensor {
            image: "t".into(),
            camera: Intrinsics { k1: 0.01, ..Intrinsics::pinhole(768, 56.0, 35.0, direction) },
            pose: SensorPose { x_s_m: x, y_s_m: y, theta_rad: theta_deg.to_radians() },
            chainage_start_m: 3.0,
            line_step_m: 0.002,
            profile: Ellipse::new(0.02, -0.01, 5.113, 5.168, -0.001).unwrap().into(),
            frame: BlockFrame::new([350_100.0, 4_800_200.0, 512.0], [0.8, 0.6, 0.02], 0.0).unwrap(),
        }
    }

    #[test]
    fn fast_mapping_equals_the_per_pixel_ray_cast() {
        for d in [Direction::Ccw, Direction::Cw] {
            let s = sensor(-1.5, 1.0, 159.0, d);
            let m = ImageMapping::new(&s).unwrap();
            for (i, k) in [(0u32, 0u32), (255, 17), (767, 999), (100, 5000)] {
                let fast = m.world(i, k);
                let slow = s.pixel_to_world(i as f64, k as f64).unwrap();
                for q in 0..3 {
                    assert!((fast[q] - slow[q]).abs() < 1e-9, "{d:?} ({i}, {k}): {fast:?} vs {slow:?}");
                }
                let l = m.local(i, k);
                let back = s.frame.world_from_block(l);
                assert!((0..3).all(|q| (back[q] - slow[q]).abs() < 1e-9));
            }
            // arc coordinates are monotone along the sensor line
            let inc = m.arc_m[1] > m.arc_m[0];
            assert!(m.arc_m.windows(2).all(|w| (w[1] > w[0]) == inc));
            // the inverse: section point -> pixel
            let p = m.section[300];
            assert!((s.pixel_of_section(p).unwrap() - 300.0).abs() < 1e-6);
        }
    }

    #[test]
    fn fill_covers_every_kept_pixel_once() {
        let s = sensor(1.7, 0.6, 32.0, Direction::Ccw);
        let m = ImageMapping::new(&s).unwrap();
        let (mut c, mut r, mut k) = (PointChunk::default(), Vec::new(), Vec::new());
        m.fill(10, 30, 4, &|i| i % 8 == 0, false, &|i, k| (i + k) as u16, &mut c, &mut r, &mut k);
        // rows 0, 8, ..., 760 (multiples of 4 and of 8) and lines 12, 16, ..., 28
        assert_eq!(c.len(), 96 * 5);
        assert_eq!((r[0], k[0], r[95], k[95], k[96]), (0.0, 12.0, 760.0, 12.0, 16.0));
        assert_eq!(c.intensity[1], 8 + 12);
        let w = m.world(760, 28);
        assert_eq!(c.point(c.len() - 1), w);
    }
}

#[cfg(test)]
mod general_tests {
    use super::tests::sensor;
    use super::*;
    use proptest::prelude::*;
    use std::ops::Range;
    use tunnelrecon_camera::Direction;
    use tunnelrecon_geometry::nalgebra::Isometry3;

    /// The same poses with the fast path hidden: what a trajectory would give.
    struct Opaque(tunnelrecon_camera::BlockLinear);
    impl LinePoses for Opaque {
        fn lines(&self) -> Range<f64> {
            self.0.lines()
        }
        fn world_from_camera(&self, line: f64) -> Isometry3<f64> {
            self.0.world_from_camera(line)
        }
    }

    #[test]
    fn the_general_path_gives_the_fast_paths_points() {
        for d in [Direction::Ccw, Direction::Cw] {
            let s = sensor(-1.5, 1.0, 159.0, d);
            let fast = ImageMapping::new(&s).unwrap();
            assert!(fast.is_linear());
            let slow =
                ImageMapping::from_parts(&s.image, &s.camera, Arc::new(Opaque(s.poses())), Arc::new(s.surface()))
                    .unwrap();
            assert!(!slow.is_linear());
            for (i, k) in [(0u32, 0u32), (255, 17), (767, 999), (100, 5000), (400, 19_999)] {
                let (a, b) = (fast.world(i, k), slow.world(i, k));
                assert!((0..3).all(|q| (a[q] - b[q]).abs() < 1e-9), "{d:?} ({i}, {k}): {a:?} vs {b:?}");
                let (a, b) = (fast.local(i, k), slow.local(i, k));
                assert!((0..3).all(|q| (a[q] - b[q]).abs() < 1e-9), "{d:?} ({i}, {k}): {a:?} vs {b:?}");
            }
            for i in [0usize, 300, 767] {
                assert!((fast.arc_m[i] - slow.arc_m[i]).abs() < 1e-9);
                assert!((fast.footprint_m[i] - slow.footprint_m[i]).abs() < 1e-9);
                assert!((fast.section[i][0] - slow.section[i][0]).abs() < 1e-9);
            }
            // fill runs the general form too
            let (mut c1, mut r1, mut k1) = (PointChunk::default(), Vec::new(), Vec::new());
            let (mut c2, mut r2, mut k2) = (PointChunk::default(), Vec::new(), Vec::new());
            fast.fill(10, 20, 3, &|_| true, false, &|_, _| 0, &mut c1, &mut r1, &mut k1);
            slow.fill(10, 20, 3, &|_| true, false, &|_, _| 0, &mut c2, &mut r2, &mut k2);
            assert_eq!((c1.len(), &r1, &k1), (c2.len(), &r2, &k2));
            assert!(c1.x.iter().zip(&c2.x).all(|(a, b)| (a - b).abs() < 1e-9));
        }
    }

    #[test]
    fn the_keyed_form_follows_the_cast_of_a_swaying_trajectory() {
        // oracle: the general per-pixel cast at every sampled line
        let s = sensor(-1.5, 1.0, 159.0, Direction::Ccw);
        let mount =
            tunnelrecon_camera::trajectory::Mount { lever_arm_m: [0.5, 1.5, 2.0], boresight_deg: [159.0, 0.2, -0.3] };
        let poses = Arc::new(demo_trajectory_poses(&s.frame, 3.0, 5000, 0.002, mount));
        let keyed = ImageMapping::from_parts(&s.image, &s.camera, poses.clone(), Arc::new(s.surface())).unwrap();
        let step = keyed.key_step().unwrap();
        assert!(step > 1, "the interpolation is used: step {step}");
        let mut worst = 0.0f64;
        for k in (0..5000).step_by(37) {
            for i in (0..768).step_by(29) {
                let a = keyed.world(i, k);
                let b = cast_pixel(&s.camera, poses.as_ref(), &s.surface(), i as f64, k as f64).unwrap().point_world;
                worst = worst.max(norm(sub(a, b)));
            }
        }
        assert!(worst < 1e-4, "keyed form {worst} m off the cast (step {step})");
        // fill gives the same points
        let (mut c, mut r, mut kk) = (PointChunk::default(), Vec::new(), Vec::new());
        keyed.fill(100, 103, 1, &|_| true, false, &|_, _| 0, &mut c, &mut r, &mut kk);
        assert_eq!(c.len(), 3 * 768);
        assert_eq!([c.x[5], c.y[5], c.z[5]], keyed.world(5, 100));
    }

    /// The poses without their knots: the keyed form of before.
    struct NoKnots(tunnelrecon_camera::trajectory::MountedPoses);
    impl LinePoses for NoKnots {
        fn lines(&self) -> Range<f64> {
            self.0.lines()
        }
        fn world_from_camera(&self, line: f64) -> Isometry3<f64> {
            self.0.world_from_camera(line)
        }
        fn smooth(&self) -> bool {
            true
        }
    }

    #[test]
    fn the_keyed_form_keys_a_noisy_ins_trajectory_at_its_rows() {
        use tunnelrecon_camera::trajectory::{MountedPoses, Trajectory, TrajectoryRow};
        // an INS's noise on the swaying trajectory: a seeded random walk per 200 Hz row,
        // 0.29 mm and 0.0005 deg a row (rough from row to row, as the twin's)
        let s = sensor(-1.5, 1.0, 159.0, Direction::Ccw);
        let mount =
            tunnelrecon_camera::trajectory::Mount { lever_arm_m: [0.5, 1.5, 2.0], boresight_deg: [159.0, 0.2, -0.3] };
        let smooth = demo_trajectory_poses(&s.frame, 3.0, 5000, 0.002, mount);
        let mut state = 7u64;
        let mut rnd = move || {
            state = state.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
            (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        let mut walk = [0.0f64; 5];
        let rows: Vec<TrajectoryRow> = smooth
            .trajectory
            .rows()
            .iter()
            .map(|r| {
                for (q, w) in walk.iter_mut().enumerate() {
                    *w += rnd() * if q < 3 { 1.0e-3 } else { 1.7e-3 };
                }
                TrajectoryRow {
                    position: [r.position[0] + walk[0], r.position[1] + walk[1], r.position[2] + walk[2]],
                    roll_deg: r.roll_deg + walk[3],
                    pitch_deg: r.pitch_deg + walk[4],
                    ..*r
                }
            })
            .collect();
        let noisy =
            MountedPoses::new(Arc::new(Trajectory::new(rows).unwrap()), smooth.times.clone(), mount, 5000).unwrap();
        let poses = Arc::new(noisy.clone());
        let keyed = ImageMapping::from_parts(&s.image, &s.camera, poses.clone(), Arc::new(s.surface())).unwrap();
        let mut worst = 0.0f64;
        for k in (0..5000).step_by(13) {
            for i in (0..768).step_by(29) {
                let a = keyed.world(i, k);
                let b = cast_pixel(&s.camera, poses.as_ref(), &s.surface(), i as f64, k as f64).unwrap().point_world;
                worst = worst.max(norm(sub(a, b)));
            }
        }
        let keys = keyed.key_lines().unwrap();
        assert!(worst < 1e-4, "keyed form {worst} m off the cast ({keys} key lines)");
        // the rows are 27 lines apart: about one key line each, not every line
        let rows_in = noisy.knots().len();
        assert!(rows_in > 150 && keys < rows_in + 5000 / 64 + 2, "{keys} key lines, {rows_in} knots");
        // without its knots the interpolation misses the tolerance until it casts most lines
        let before =
            ImageMapping::from_parts(&s.image, &s.camera, Arc::new(NoKnots(noisy)), Arc::new(s.surface())).unwrap();
        assert!(before.key_lines().unwrap() > 2 * keys, "before: {:?} key lines", before.key_lines());
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]
        /// pixel -> section -> pixel, and the section point lies on the profile
        #[test]
        fn pixel_section_round_trip(x in -2.5..2.5f64, y in -1.0..2.5f64, theta in 0.0..360.0f64,
                i in -0.5..767.5f64, ccw in any::<bool>()) {
            let s = sensor(x, y, theta, if ccw { Direction::Ccw } else { Direction::Cw });
            let p = s.section_of_pixel(i).unwrap();
            prop_assert!(s.profile.signed_distance_m(p).abs() < 1e-9);
            let back = s.pixel_of_section(p).unwrap();
            prop_assert!((back - i).abs() < 1e-6, "{i} -> {p:?} -> {back}");
            // and the general cast finds the same point
            let hit = cast_pixel(&s.camera, &s.poses(), &s.surface(), i, 7.0).unwrap();
            let w = s.pixel_to_world(i, 7.0).unwrap();
            // world coordinates at map magnitudes: a few ulps of 4.8e6 m
            prop_assert!((0..3).all(|q| (hit.point_world[q] - w[q]).abs() < 1e-8));
        }
    }
}

#[cfg(test)]
mod sectional_tests {
    use super::tests::sensor;
    use super::*;
    use std::borrow::Cow;
    use std::ops::Range;
    use tunnelrecon_camera::Direction;
    use tunnelrecon_geometry::lining::SurfacePoint;
    use tunnelrecon_geometry::nalgebra::Isometry3;
    use tunnelrecon_geometry::{BlockFrame, Ellipse};

    /// Circles about the axis whose radius grows 0.5 m over 20 m: a lining
    /// of plane sections that changes along the tunnel, with an exact cast.
    struct Flared(BlockFrame);
    fn radius_at(c: f64) -> f64 {
        5.0 + 0.025 * c
    }
    impl LiningSurface for Flared {
        fn profile_at(&self, c: f64) -> Cow<'_, ProfileModel> {
            Cow::Owned(Ellipse::circle(0.0, 0.0, radius_at(c)).unwrap().into())
        }
        fn cast(&self, ray: &Ray3) -> Option<SurfaceHit> {
            let f = &self.0;
            let o = f.block_from_world(ray.origin_world);
            let d = [
                tunnelrecon_geometry::v3::dot(ray.dir_world, f.right),
                tunnelrecon_geometry::v3::dot(ray.dir_world, f.axis),
                tunnelrecon_geometry::v3::dot(ray.dir_world, f.up),
            ];
            assert!(d[1].abs() < 1e-12, "the test casts in section planes only");
            let p = self.profile_at(o[1]);
            let s = p.ray_param([o[0], o[2]], [d[0], d[2]])?;
            let sec = [o[0] + s * d[0], o[2] + s * d[2]];
            Some(SurfaceHit {
                point_world: f.world_from_block([sec[0], o[1], sec[1]]),
                normal_world: [0.0; 3],
                arc_m: p.arc_of(sec),
                chainage_m: o[1],
                range_m: s * norm(ray.dir_world),
            })
        }
        fn world_from_surface(&self, s: SurfacePoint) -> P3 {
            let p = self.profile_at(s.chainage_m).point_at_arc(s.arc_m).0;
            self.0.world_from_block([p[0], s.chainage_m, p[1]])
        }
        fn surface_from_world(&self, _p: P3) -> Option<SurfacePoint> {
            None
        }
        fn metric_at(&self, _s: SurfacePoint) -> [f64; 2] {
            [1.0, 1.0]
        }
        fn sectional_axis(&self) -> Option<&BlockFrame> {
            Some(&self.0)
        }
    }

    struct Opaque(tunnelrecon_camera::BlockLinear);
    impl LinePoses for Opaque {
        fn lines(&self) -> Range<f64> {
            self.0.lines()
        }
        fn world_from_camera(&self, line: f64) -> Isometry3<f64> {
            self.0.world_from_camera(line)
        }
    }

    #[test]
    fn each_scan_line_on_its_own_section_is_the_per_pixel_cast() {
        for d in [Direction::Ccw, Direction::Cw] {
            let s = sensor(-1.5, 1.0, 159.0, d);
            let surface = Arc::new(Flared(s.frame));
            let sec = ImageMapping::from_parts(&s.image, &s.camera, Arc::new(s.poses()), surface.clone()).unwrap();
            assert!(matches!(sec.lines, Lines::Sectional(_)));
            let gen = ImageMapping::from_parts(&s.image, &s.camera, Arc::new(Opaque(s.poses())), surface).unwrap();
            assert!(matches!(gen.lines, Lines::General(_)));
            for (i, k) in [(0u32, 0u32), (255, 17), (767, 999), (100, 5000), (400, 19_999)] {
                let (a, b) = (sec.world(i, k), gen.world(i, k));
                assert!((0..3).all(|q| (a[q] - b[q]).abs() < 1e-9), "{d:?} ({i}, {k}): {a:?} vs {b:?}");
                let (a, b) = (sec.local(i, k), gen.local(i, k));
                assert!((0..3).all(|q| (a[q] - b[q]).abs() < 1e-9), "{d:?} ({i}, {k}): {a:?} vs {b:?}");
                // on the circle of its chainage
                let r = a[0].hypot(a[2]);
                assert!((r - radius_at(a[1])).abs() < 1e-9);
            }
            // the lining flares: scan line 19 999 (40 m on) hits 1 m further out than line 0
            let (p0, p1) = (sec.local(300, 0), sec.local(300, 19_999));
            assert!((p1[0].hypot(p1[2]) - p0[0].hypot(p0[2]) - 0.025 * 0.002 * 19_999.0).abs() < 1e-9);
            for i in [0usize, 300, 767] {
                assert!((sec.arc_m[i] - gen.arc_m[i]).abs() < 1e-9);
                assert!((sec.footprint_m[i] - gen.footprint_m[i]).abs() < 1e-9);
            }
            let (mut c1, mut r1, mut k1) = (PointChunk::default(), Vec::new(), Vec::new());
            let (mut c2, mut r2, mut k2) = (PointChunk::default(), Vec::new(), Vec::new());
            for local in [false, true] {
                sec.fill(10, 20, 3, &|_| true, local, &|_, _| 0, &mut c1, &mut r1, &mut k1);
                gen.fill(10, 20, 3, &|_| true, local, &|_, _| 0, &mut c2, &mut r2, &mut k2);
                assert_eq!((c1.len(), &r1, &k1), (c2.len(), &r2, &k2));
                for (a, b) in [(&c1.x, &c2.x), (&c1.y, &c2.y), (&c1.z, &c2.z)] {
                    let worst = a.iter().zip(b).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
                    // world coordinates at map magnitudes: a few ulps of 4.8e6 m
                    assert!(worst < 1e-8, "local {local}: {worst}");
                }
            }
        }
    }
}

#[cfg(test)]
pub(crate) mod lofted_tests {
    use super::tests::sensor;
    use super::*;
    use crate::Sensor;
    use std::f64::consts::PI;
    use std::ops::Range;
    use tunnelrecon_camera::Direction;
    use tunnelrecon_geometry::nalgebra::Isometry3;
    use tunnelrecon_geometry::{BlockFrame, LiningPolyline};

    struct Opaque(tunnelrecon_camera::BlockLinear);
    impl LinePoses for Opaque {
        fn lines(&self) -> Range<f64> {
            self.0.lines()
        }
        fn world_from_camera(&self, line: f64) -> Isometry3<f64> {
            self.0.world_from_camera(line)
        }
    }

    /// A masonry-like section of `n` vertices: an arch of radius 5 m whose
    /// crown rises by `rise_m`, a bulge of `bulge_m` low on the left wall,
    /// two niches `depth_m` deep (0.12 rad wide, nearly radial sides) at
    /// bearings `niche_rad` and `niche_rad + 1.8`, a 1 cm ripple; feet
    /// 0.3 rad below the springing.
    pub(crate) fn masonry(rise_m: f64, bulge_m: f64, niche_rad: f64, depth_m: f64, n: usize) -> LiningPolyline {
        let step = |x: f64| (x / 0.002 + 0.5).clamp(0.0, 1.0);
        let niche = |a: f64, at: f64| step(a - (at - 0.06)) * step((at + 0.06) - a);
        LiningPolyline::new(
            (0..n)
                .map(|i| {
                    let a = PI + 0.3 - (PI + 0.6) * i as f64 / (n - 1) as f64;
                    let r = 5.0
                        + rise_m * a.sin().max(0.0).powi(4)
                        + bulge_m * (-((a - 2.9) / 0.2).powi(2)).exp()
                        + depth_m * (niche(a, niche_rad) + niche(a, niche_rad + 1.8))
                        + 0.01 * (9.0 * a).sin();
                    [r * a.cos(), 0.3 + r * a.sin()]
                })
                .collect(),
        )
        .unwrap()
    }

    /// Sections every 0.5 m from chainage 3.3 to 6.8 m (the image's lines
    /// 0..2100 at 2 mm start and end on held sections): the niches move
    /// along the wall and deepen, the bulge grows, the crown rises.
    fn lining(frame: BlockFrame, n: usize) -> Lofted {
        let sections = (0..8)
            .map(|s| {
                let f = s as f64;
                let wobble = 0.03 * (1.3 * f).sin();
                (3.3 + 0.5 * f, masonry(0.02 * f, 0.03 + 0.01 * f, 0.4 + 0.02 * f + wobble, 0.2 + 0.02 * f, n))
            })
            .collect();
        Lofted::new(frame, sections).unwrap()
    }

    fn filled(m: &ImageMapping, lines: u32, local: bool) -> PointChunk {
        let (mut c, mut r, mut k) = (PointChunk::default(), Vec::new(), Vec::new());
        m.fill(0, lines, 1, &|_| true, local, &|_, _| 0, &mut c, &mut r, &mut k);
        c
    }

    #[test]
    fn the_closed_form_is_todays_sectional_form_and_the_3d_cast_on_a_masonry_lining() {
        let lines = 2100u32;
        for (x, y, theta, d) in [(-1.5, 1.0, 159.0, Direction::Ccw), (1.7, 0.6, 32.0, Direction::Cw)] {
            let s = sensor(x, y, theta, d);
            let surface: Arc<dyn LiningSurface> = Arc::new(lining(s.frame, 1000));
            let fast = ImageMapping::from_parts(&s.image, &s.camera, Arc::new(s.poses()), surface.clone()).unwrap();
            let mut today =
                ImageMapping::from_parts(&s.image, &s.camera, Arc::new(s.poses()), surface.clone()).unwrap();
            let Lines::Sectional(sec) = &mut today.lines else { panic!("not sectional") };
            assert!(sec.fan.is_some());
            sec.fan = None;
            // every pixel of every line, block and world coordinates
            for local in [true, false] {
                let (a, b) = (filled(&fast, lines, local), filled(&today, lines, local));
                assert_eq!(a.len(), 768 * lines as usize);
                let (mut worst, mut misses) = (0.0f64, 0);
                for q in 0..a.len() {
                    let (p, r) = (a.point(q), b.point(q));
                    assert_eq!(p[0].is_nan(), r[0].is_nan(), "{d:?} local {local}: point {q}: {p:?} vs {r:?}");
                    if p[0].is_nan() {
                        misses += 1;
                        continue;
                    }
                    worst = worst.max((0..3).map(|j| (p[j] - r[j]).abs()).fold(0.0, f64::max));
                }
                // world coordinates of some 4.8e6 m: one ulp is 9.3e-10 m
                assert!(worst <= 1e-9, "{d:?} local {local}: worst {worst} m");
                assert!(misses < a.len() / 10, "{misses} misses");
            }
            // the general per-pixel 3-D cast, on a sample of every line's pixels; near the world
            // origin, since at UTM size the world round trip alone moves a grazing hit by 1e-8 m
            let s = Sensor { frame: BlockFrame::new([0.0; 3], [0.8, 0.6, 0.02], 0.0).unwrap(), ..s };
            let surface: Arc<dyn LiningSurface> = Arc::new(lining(s.frame, 1000));
            let fast = ImageMapping::from_parts(&s.image, &s.camera, Arc::new(s.poses()), surface.clone()).unwrap();
            let general = ImageMapping::from_parts(&s.image, &s.camera, Arc::new(Opaque(s.poses())), surface).unwrap();
            assert!(matches!(general.lines, Lines::General(_)));
            let a = filled(&fast, lines, true);
            let mut worst = 0.0f64;
            for k in (0..lines).step_by(3) {
                for i in (k % 11..768).step_by(11) {
                    let (p, r) = (a.point((k * 768 + i) as usize), general.local(i, k));
                    assert_eq!(p[0].is_nan(), r[0].is_nan(), "({i}, {k}): {p:?} vs {r:?}");
                    if !p[0].is_nan() {
                        worst = worst.max((0..3).map(|j| (p[j] - r[j]).abs()).fold(0.0, f64::max));
                    }
                }
            }
            assert!(worst <= 1e-9, "{d:?}: worst {worst} m against the 3-D cast");
        }
    }
}
