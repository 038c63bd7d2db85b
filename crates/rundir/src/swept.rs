//! The run's lining swept along its centre line (docs/trajectory.md): the
//! curved axis's `polyline_world` of profile.json, or the blocks' straight
//! axes end to end, not the blocks' chords (which are up to `L^2 / 8R` off
//! the lining, 0.17 m at R = 300 m). Whole-run images land on it, and their
//! developed orthos are developed on it.
//!
//! At chainage `c` the blocks' profiles (their representative sections: on
//! a curved axis their centres are relative to the centre line) blended
//! between the blocks' middles, in the centre line's section frame at `c`
//! (`right` horizontal, `up = right x tangent`). A ray is cast by fixed
//! point on the chainage: the lining taken as the prism along the tangent
//! at `c`, the hit's own station the next `c`, until it moves less than
//! 1 nm (the hit then lies on its own section's profile, exactly: the
//! twin's renderer casts the same way, `sim::vehicle::cast_world`).

use crate::{RunDir, RunDirError};
use std::borrow::Cow;
use std::path::Path;
use tunnelrecon_geometry::alignment::{Alignment, Station};
use tunnelrecon_geometry::curved::CurvedAlignment;
use tunnelrecon_geometry::lining::{LiningSurface, Prismatic, Ray3, SurfaceHit, SurfacePoint};
use tunnelrecon_geometry::v3::{add, dot, norm, scale, sub};
use tunnelrecon_geometry::{BlockFrame, Ellipse, Profile, ProfileModel, P3};

/// `lining.surface` of a sidecar whose ortho is developed on the swept lining.
pub const SURFACE: &str = "swept";

/// Iterations of the chainage's fixed point at most.
const CAST_ITERATIONS: usize = 30;
/// The chainage's fixed point stops below this move (m).
const CAST_TOLERANCE_M: f64 = 1e-9;

/// The run's lining swept along its centre line (see the module docs).
#[derive(Debug, Clone)]
pub struct SweptLining {
    axis: CurvedAlignment,
    /// `(chainage_start_m, chainage_end_m, profile)` per profiled block, in chainage order
    blocks: Vec<(f64, f64, ProfileModel)>,
}

impl SweptLining {
    /// The lining of run folder `run_dir` (its profile.json).
    ///
    /// # Errors
    /// profile.json missing or malformed; no profiled block; a centre line
    /// that does not make a smooth axis (named by profile.json).
    pub fn of_run(run_dir: &Path) -> Result<SweptLining, RunDirError> {
        let run = RunDir::new(run_dir);
        let record = run.load_profile()?;
        let path = run.profile_json();
        let geoms = record.block_geometries(&path)?;
        let bad = |problem: String| RunDirError::Inconsistent { path: path.clone(), key: "blocks".into(), problem };
        if geoms.is_empty() {
            return Err(bad("no profiled block: the whole-run image has no lining to land on".into()));
        }
        let mut blocks: Vec<(f64, f64, ProfileModel)> =
            geoms.iter().map(|(b, _, p)| (b.chainage_start_m, b.chainage_end_m, p.clone())).collect();
        blocks.sort_by(|a, b| a.0.total_cmp(&b.0));
        let (points, c0): (Vec<P3>, f64) = if record.axis.is_curved() {
            let p = &record.axis.polyline_world;
            (p.iter().map(|r| [r[1], r[2], r[3]]).collect(), p.first().map_or(0.0, |r| r[0]))
        } else {
            // the blocks' straight axes end to end, a point a metre
            let mut pts = Vec::new();
            let mut sorted: Vec<_> = geoms.iter().collect();
            sorted.sort_by(|a, b| a.0.chainage_start_m.total_cmp(&b.0.chainage_start_m));
            let first = sorted.first().map_or(0.0, |g| g.0.chainage_start_m);
            for (b, frame, _) in &sorted {
                let n = (b.chainage_end_m - b.chainage_start_m).ceil().max(1.0) as usize;
                for j in 0..n {
                    let c = b.chainage_start_m + (b.chainage_end_m - b.chainage_start_m) * j as f64 / n as f64;
                    pts.push(frame.world_from_block([0.0, c, 0.0]));
                }
            }
            if let Some((b, frame, _)) = sorted.last() {
                pts.push(frame.world_from_block([0.0, b.chainage_end_m, 0.0]));
            }
            (pts, first)
        };
        let axis = CurvedAlignment::new(&points, c0, 20.0).map_err(|e| bad(format!("the centre line: {e}")))?;
        Ok(SweptLining { axis, blocks })
    }

    /// The centre line.
    pub fn axis(&self) -> &CurvedAlignment {
        &self.axis
    }

    /// The section frame at `c`; beyond the centre line's ends, its end
    /// frame moved along the end's tangent (the axis extended straight: an
    /// image's first and last lines see a little past the cloud).
    pub fn frame(&self, c: f64) -> tunnelrecon_geometry::alignment::SectionFrame {
        let (c0, c1) = (self.axis.chainage_start_m(), self.axis.chainage_end_m());
        let cc = c.clamp(c0, c1);
        let mut f = self.axis.section_frame(cc);
        f.origin_world = add(f.origin_world, scale(f.tangent, c - cc));
        f
    }

    /// A world point's station; beyond the centre line's ends, on the axis
    /// extended straight ([`SweptLining::frame`]).
    fn station(&self, p: P3) -> Option<Station> {
        if let Some(s) = self.axis.station_from_world(p) {
            return Some(s);
        }
        let (c0, c1) = (self.axis.chainage_start_m(), self.axis.chainage_end_m());
        [c0, c1].into_iter().find_map(|c| {
            let f = self.axis.section_frame(c);
            let r = sub(p, f.origin_world);
            let along = dot(r, f.tangent);
            let beyond = if c == c0 { along <= 0.0 } else { along >= 0.0 };
            (beyond && norm(r) < 50.0).then(|| Station {
                chainage_m: c + along,
                x_m: dot(r, f.right),
                y_m: dot(r, f.up),
            })
        })
    }

    /// The profile at chainage `c`: ellipses blended linearly in their
    /// parameters between the blocks' middles (continuous along the run, so
    /// that the keyed mapping interpolates across a block's end), constant
    /// beyond the first and last middles; another model: its block's.
    fn profile(&self, c: f64) -> Cow<'_, ProfileModel> {
        let mid = |i: usize| 0.5 * (self.blocks[i].0 + self.blocks[i].1);
        let n = self.blocks.len();
        let j = (0..n).take_while(|&i| mid(i) <= c).count();
        if j == 0 || j == n {
            return Cow::Borrowed(&self.blocks[j.saturating_sub(1)].2);
        }
        let (a, b) = (&self.blocks[j - 1].2, &self.blocks[j].2);
        let (Some(ea), Some(eb)) = (a.as_ellipse(), b.as_ellipse()) else {
            let i = self.blocks.partition_point(|b| b.1 <= c).min(n - 1);
            return Cow::Borrowed(&self.blocks[i].2);
        };
        let t = (c - mid(j - 1)) / (mid(j) - mid(j - 1));
        let l = |x: f64, y: f64| x + t * (y - x);
        match Ellipse::new(
            l(ea.x0_m, eb.x0_m),
            l(ea.y0_m, eb.y0_m),
            l(ea.a_m, eb.a_m),
            l(ea.b_m, eb.b_m),
            l(ea.phi_rad, eb.phi_rad),
        ) {
            Ok(e) => Cow::Owned(e.into()),
            Err(_) => Cow::Borrowed(a),
        }
    }
}

impl LiningSurface for SweptLining {
    fn profile_at(&self, chainage_m: f64) -> Cow<'_, ProfileModel> {
        self.profile(chainage_m)
    }
    fn cast(&self, ray: &Ray3) -> Option<SurfaceHit> {
        let mut c = self.station(ray.origin_world)?.chainage_m;
        let d = ray.dir_world;
        for _ in 0..CAST_ITERATIONS {
            let f = self.frame(c);
            let o = sub(ray.origin_world, f.origin_world);
            let (o2, d2) = ([dot(o, f.right), dot(o, f.up)], [dot(d, f.right), dot(d, f.up)]);
            let p = self.profile(c);
            let s = p.ray_param(o2, d2)?;
            let hit = add(ray.origin_world, scale(d, s));
            let st = self.station(hit)?;
            let moved = (st.chainage_m - c).abs();
            c = st.chainage_m;
            if moved < CAST_TOLERANCE_M {
                let sec = [st.x_m, st.y_m];
                let n = p.normal_at(sec);
                let f = self.frame(c);
                return Some(SurfaceHit {
                    point_world: hit,
                    normal_world: [0, 1, 2].map(|k| f.right[k] * n[0] + f.up[k] * n[1]),
                    arc_m: p.arc_of(sec),
                    chainage_m: c,
                    range_m: s * norm(d),
                });
            }
        }
        None
    }
    fn world_from_surface(&self, s: SurfacePoint) -> P3 {
        let (p, _) = self.profile(s.chainage_m).point_at_arc(s.arc_m);
        let f = self.frame(s.chainage_m);
        [0, 1, 2].map(|k| f.origin_world[k] + f.right[k] * p[0] + f.up[k] * p[1])
    }
    fn surface_from_world(&self, p: P3) -> Option<SurfacePoint> {
        let st = self.station(p)?;
        Some(SurfacePoint { arc_m: self.profile(st.chainage_m).arc_of([st.x_m, st.y_m]), chainage_m: st.chainage_m })
    }
    fn tangent_prism(&self, chainage_m: f64) -> Option<Prismatic> {
        let f = self.frame(chainage_m);
        let axis = BlockFrame {
            origin_world: f.origin_world,
            axis: f.tangent,
            right: f.right,
            up: f.up,
            chainage_at_origin_m: chainage_m,
        };
        Some(Prismatic::new(self.profile(chainage_m).into_owned(), axis))
    }
    fn metric_at(&self, s: SurfacePoint) -> [f64; 2] {
        let h = 1e-3;
        let d = |a: SurfacePoint, b: SurfacePoint| norm(sub(self.world_from_surface(a), self.world_from_surface(b)));
        let at = |da: f64, dc: f64| SurfacePoint { arc_m: s.arc_m + da, chainage_m: s.chainage_m + dc };
        [d(at(h, 0.0), at(-h, 0.0)) / (2.0 * h), d(at(0.0, h), at(0.0, -h)) / (2.0 * h)]
    }
}
