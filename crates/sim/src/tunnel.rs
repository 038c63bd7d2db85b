//! The true tunnel geometry, written apart from `tunnelrecon-geometry`.
//!
//! A straight axis at any azimuth and slope (UTM-sized coordinates), or a
//! curved centre line ([`crate::centre_line`]: section coordinates are then
//! in the section normal to it at each chainage, the 3-D arc length), and a
//! lining that is either an ellipse or a three-centre horseshoe (a crown
//! arc and two wider side arcs, tangent where they meet — the paper's
//! tunnels are horseshoes, so the ellipse model's own error shows). The
//! lining's size drifts a few millimetres along the tunnel.
//!
//! Surface coordinates: chainage `c` and arc length `sigma` (m) counter-
//! clockwise along the *mean* (undrifted) profile from its bottom (the
//! invert, below the road), so the visible lining — right wall, crown, left
//! wall — is one increasing range. Features are placed in
//! `(sigma, c)`; the drift (<= a few mm on a 5 m radius) changes their
//! metric size by less than 0.1 %.

use crate::centre_line::Curve;
use crate::chain::{Chain, Seg};
use crate::linings::{DesignLining, MasonryLining, Polycentric};
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// The lining's shape.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Shape {
    /// ellipse with semi-axes `a_m` (horizontal) and `b_m` (vertical)
    Ellipse {
        /// horizontal semi-axis (m)
        a_m: f64,
        /// vertical semi-axis (m)
        b_m: f64,
    },
    /// three-centre horseshoe: crown arc of radius `crown_radius_m` about
    /// the centre above polar angle `junction_deg` (both sides), side arcs of
    /// radius `side_radius_m` below, tangent to the crown at the junctions
    Horseshoe {
        /// crown radius (m)
        crown_radius_m: f64,
        /// side-wall radius (m), larger than the crown's
        side_radius_m: f64,
        /// polar angle of the junctions above horizontal (deg)
        junction_deg: f64,
    },
    /// a 3- or 5-centre polycentric arch with an invert (see [`crate::linings`])
    Polycentric {
        /// the design parameters
        arch: Polycentric,
        /// section coordinates of the crown arc's centre (m)
        crown_centre_m: [f64; 2],
    },
    /// a polycentric design, placed, with a known over- and under-break
    Design {
        /// the design, its placement and its breaks
        design: DesignLining,
    },
    /// a masonry lining whose shape drifts along the chainage
    Masonry {
        /// its parameters
        masonry: MasonryLining,
    },
}

impl Shape {
    /// Check the lining's parameters.
    ///
    /// # Errors
    /// A message naming the parameter that makes the lining impossible.
    pub fn validate(&self) -> Result<(), String> {
        match self {
            Shape::Ellipse { .. } | Shape::Horseshoe { .. } => Ok(()),
            Shape::Polycentric { arch, .. } => arch.arcs().map(|_| ()),
            Shape::Design { design } => {
                let arcs = design.design.arcs()?;
                for (name, b) in [("over_break", design.over_break), ("under_break", design.under_break)] {
                    let Some(&r) = arcs.radii_m.get(b.arc) else {
                        return Err(format!("design lining: {name}.arc {} does not exist", b.arc));
                    };
                    let top = if b.arc == 0 { 0.5 * PI } else { arcs.junctions_rad[b.arc - 1] };
                    let bottom = arcs.junctions_rad.get(b.arc).copied().unwrap_or(-0.5 * PI);
                    let len = r * (top - bottom);
                    let end = b.start_m + b.plateau_m + 2.0 * b.ramp_m;
                    if b.start_m < 0.0 || end > len || b.side.abs() != 1 {
                        return Err(format!(
                            "design lining: {name} ends {end:.3} m along an arc of {len:.3} m (or its side is not +1/-1)"
                        ));
                    }
                }
                Ok(())
            }
            Shape::Masonry { masonry: m } => {
                if !(m.crown_radius_m > 0.0 && m.foot_y_m < m.springline_y_m && m.rise.to_m > m.rise.from_m) {
                    return Err("masonry lining: crown_radius_m must be positive, foot_y_m below springline_y_m, rise.to_m after rise.from_m".into());
                }
                if m.niche.bottom_y_m < m.foot_y_m || m.niche.bottom_y_m + m.niche.height_m > m.springline_y_m {
                    return Err("masonry lining: the niche must lie between the foot and the springline".into());
                }
                if m.layby.taper_m <= 0.0 || 2.0 * m.layby.taper_m > m.layby.to_m - m.layby.from_m {
                    return Err(
                        "masonry lining: layby.taper_m must be positive and fit twice between from_m and to_m".into()
                    );
                }
                Ok(())
            }
        }
    }
}

/// A ray's first hit on the lining.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hit {
    /// distance along the (unit) ray (m)
    pub range_m: f64,
    /// section coordinates of the hit
    pub point: [f64; 2],
    /// outward unit normal there
    pub normal: [f64; 2],
    /// arc coordinate (m)
    pub sigma_m: f64,
}

/// The true cross-section at one chainage: its best description as an
/// ellipse (exact for the elliptical lining) in section coordinates.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TrueSection {
    /// chainage (m)
    pub chainage_m: f64,
    /// horizontal semi-axis (m); for the horseshoe, its half-width at centre height
    pub a_m: f64,
    /// vertical semi-axis (m); for the horseshoe, its crown height
    pub b_m: f64,
    /// rotation (rad)
    pub phi_rad: f64,
    /// centre x (m)
    pub x0_m: f64,
    /// centre y (m)
    pub y0_m: f64,
    /// the centre in world coordinates
    pub center_world: [f64; 3],
}

/// The semi-axes of the paper's Table 1 ellipse (m): the presets' elliptical
/// lining, and what `truth.json` has always written as `tunnel.a_m`/`b_m`
/// beside a horseshoe (unused there; kept so the file's bytes do not change).
pub const PAPER_TABLE_1_SEMI_AXES_M: (f64, f64) = (5.113, 5.168);

/// A straight tunnel.
///
/// In `truth/truth.json` it keeps schema 1's layout (`a_m`, `b_m`,
/// `horseshoe`: null or the horseshoe) through [`TunnelRecord`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(from = "TunnelRecord", into = "TunnelRecord")]
pub struct TrueTunnel {
    /// world position of chainage 0 on the axis (the lining's centre)
    pub origin_world: [f64; 3],
    /// azimuth of the axis, counter-clockwise from east (rad)
    pub azimuth_rad: f64,
    /// slope of the axis (rad, positive climbing)
    pub slope_rad: f64,
    /// the lining at its mean size (the drift is added along the tunnel)
    pub shape: Shape,
    /// rotation of the ellipse (rad)
    pub phi_rad: f64,
    /// amplitude of the drift of the lining's size along the tunnel (m)
    pub drift_m: f64,
    /// wavelength of the drift (m)
    pub drift_wavelength_m: f64,
    /// length (m)
    pub length_m: f64,
    /// road level, section y (m)
    pub road_y_m: f64,
    /// a curved centre line (`azimuth_rad`, `slope_rad` then give its heading
    /// and grade at chainage 0); `None`: the straight axis
    pub curve: Option<Curve>,
}

/// [`TrueTunnel`] as `truth.json` (schema 1) stores it: the ellipse's
/// semi-axes always, and the horseshoe, if it is one, beside them.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TunnelRecord {
    /// world position of chainage 0 on the axis (the lining's centre)
    pub origin_world: [f64; 3],
    /// azimuth of the axis, counter-clockwise from east (rad)
    pub azimuth_rad: f64,
    /// slope of the axis (rad, positive climbing)
    pub slope_rad: f64,
    /// mean horizontal semi-axis of the ellipse (m); for a horseshoe the
    /// Table 1 ellipse's, unused
    pub a_m: f64,
    /// mean vertical semi-axis of the ellipse (m); for a horseshoe the
    /// Table 1 ellipse's, unused
    pub b_m: f64,
    /// rotation of the ellipse (rad)
    pub phi_rad: f64,
    /// amplitude of the drift of the lining's size along the tunnel (m)
    pub drift_m: f64,
    /// wavelength of the drift (m)
    pub drift_wavelength_m: f64,
    /// length (m)
    pub length_m: f64,
    /// road level, section y (m)
    pub road_y_m: f64,
    /// the lining when it is not the ellipse of `a_m`, `b_m`
    pub horseshoe: Option<Shape>,
    /// the lining when it is neither the ellipse nor the horseshoe (a
    /// polycentric arch, a design with breaks, a masonry lining); absent otherwise
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lining: Option<Shape>,
    /// the curved centre line; absent for a straight tunnel
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub curve: Option<Curve>,
}

impl From<TunnelRecord> for TrueTunnel {
    fn from(r: TunnelRecord) -> Self {
        TrueTunnel {
            origin_world: r.origin_world,
            azimuth_rad: r.azimuth_rad,
            slope_rad: r.slope_rad,
            shape: r.lining.or(r.horseshoe).unwrap_or(Shape::Ellipse { a_m: r.a_m, b_m: r.b_m }),
            phi_rad: r.phi_rad,
            drift_m: r.drift_m,
            drift_wavelength_m: r.drift_wavelength_m,
            length_m: r.length_m,
            road_y_m: r.road_y_m,
            curve: r.curve,
        }
    }
}

impl From<TrueTunnel> for TunnelRecord {
    fn from(t: TrueTunnel) -> Self {
        let ((a_m, b_m), horseshoe, lining) = match t.shape {
            Shape::Ellipse { a_m, b_m } => ((a_m, b_m), None, None),
            Shape::Horseshoe { .. } => (PAPER_TABLE_1_SEMI_AXES_M, Some(t.shape), None),
            Shape::Polycentric { .. } | Shape::Design { .. } | Shape::Masonry { .. } => {
                (PAPER_TABLE_1_SEMI_AXES_M, None, Some(t.shape))
            }
        };
        TunnelRecord {
            origin_world: t.origin_world,
            azimuth_rad: t.azimuth_rad,
            slope_rad: t.slope_rad,
            a_m,
            b_m,
            phi_rad: t.phi_rad,
            drift_m: t.drift_m,
            drift_wavelength_m: t.drift_wavelength_m,
            length_m: t.length_m,
            road_y_m: t.road_y_m,
            horseshoe,
            lining,
            curve: t.curve,
        }
    }
}

/// The mean lining, resolved once per call from [`Shape`].
#[derive(Debug, Clone, Copy)]
enum MeanLining {
    /// semi-axes (m)
    Ellipse(f64, f64),
    Horseshoe(Horseshoe),
    /// a chain of lines and arcs, built per chainage by [`TrueTunnel::chain_at`]
    Chain,
}

/// Arc-length table of the mean ellipse: sigma at evenly spaced parametric angles.
#[derive(Debug, Clone)]
pub struct ArcTable {
    t0: f64,
    dt: f64,
    sigma: Vec<f64>,
}

impl ArcTable {
    fn ellipse(a: f64, b: f64) -> Self {
        // sigma(t) from the bottom, t = -pi/2, once around; Simpson on a fine grid
        let n = 1 << 15;
        let t0 = -0.5 * PI;
        let dt = 2.0 * PI / n as f64;
        let speed = |t: f64| ((a * t.sin()).powi(2) + (b * t.cos()).powi(2)).sqrt();
        let mut sigma = vec![0.0; n + 1];
        for k in 1..=n {
            let (t1, t2) = (t0 + (k - 1) as f64 * dt, t0 + k as f64 * dt);
            sigma[k] = sigma[k - 1] + dt / 6.0 * (speed(t1) + 4.0 * speed(0.5 * (t1 + t2)) + speed(t2));
        }
        ArcTable { t0, dt, sigma }
    }
    /// The horseshoe's and the chains' arc lengths are closed-form; their table is never read.
    fn unused() -> Self {
        ArcTable { t0: 0.0, dt: 0.0, sigma: Vec::new() }
    }
    fn sigma_of(&self, t: f64) -> f64 {
        let t = (t - self.t0).rem_euclid(2.0 * PI) + self.t0;
        let x = (t - self.t0) / self.dt;
        let k = (x.floor() as usize).min(self.sigma.len() - 2);
        let f = x - k as f64;
        self.sigma[k] + f * (self.sigma[k + 1] - self.sigma[k])
    }
    fn t_of(&self, sigma: f64) -> f64 {
        let k = self.sigma.partition_point(|&s| s < sigma).clamp(1, self.sigma.len() - 1);
        let (s0, s1) = (self.sigma[k - 1], self.sigma[k]);
        self.t0 + (k as f64 - 1.0 + (sigma - s0) / (s1 - s0)) * self.dt
    }
}

impl TrueTunnel {
    /// Unit vectors (axis, right, up) of the true frame; of a curved tunnel,
    /// its frame at chainage 0 (see [`TrueTunnel::frame_at`]).
    pub fn basis(&self) -> ([f64; 3], [f64; 3], [f64; 3]) {
        if let Some(curve) = self.curve {
            let f = curve.at(self.origin_world, self.azimuth_rad, self.slope_rad, 0.0);
            return (f.axis, f.right, f.up);
        }
        let (sa, ca) = self.azimuth_rad.sin_cos();
        let (ss, cs) = self.slope_rad.sin_cos();
        let axis = [ca * cs, sa * cs, ss];
        // up: +Z made orthogonal to the axis, i.e. tilted back by the slope
        let up = [-ca * ss, -sa * ss, cs];
        // right = axis x up
        let right =
            [axis[1] * up[2] - axis[2] * up[1], axis[2] * up[0] - axis[0] * up[2], axis[0] * up[1] - axis[1] * up[0]];
        (axis, right, up)
    }

    /// The centre line's point and the section frame (axis, right, up) at
    /// chainage `c` (3-D arc length along a curved centre line).
    pub fn frame_at(&self, c: f64) -> ([f64; 3], [f64; 3], [f64; 3], [f64; 3]) {
        match self.curve {
            Some(curve) => {
                let f = curve.at(self.origin_world, self.azimuth_rad, self.slope_rad, c);
                (f.point, f.axis, f.right, f.up)
            }
            None => {
                let (a, r, u) = self.basis();
                ([0, 1, 2].map(|k| self.origin_world[k] + a[k] * c), a, r, u)
            }
        }
    }

    /// Section coordinates `(x, c, y)` to world: the point `x` right and
    /// `y` up of the centre line in the section normal to it at chainage `c`.
    pub fn to_world(&self, x: f64, c: f64, y: f64) -> [f64; 3] {
        if self.curve.is_some() {
            let (o, _, r, u) = self.frame_at(c);
            return [0, 1, 2].map(|k| o[k] + r[k] * x + u[k] * y);
        }
        let (a, r, u) = self.basis();
        [0, 1, 2].map(|k| self.origin_world[k] + a[k] * c + r[k] * x + u[k] * y)
    }

    /// World to section coordinates `(x, c, y)`; on a curved centre line the
    /// section through the point is found by iteration (points within a
    /// few tens of metres of the centre line; the radius is hundreds).
    pub fn to_section(&self, p: [f64; 3]) -> [f64; 3] {
        let dot = |d: [f64; 3], v: [f64; 3]| d[0] * v[0] + d[1] * v[1] + d[2] * v[2];
        if let Some(curve) = self.curve {
            let rel = |o: [f64; 3]| [p[0] - o[0], p[1] - o[1], p[2] - o[2]];
            let k = 1.0 / curve.horizontal_radius_m;
            let mut c = dot(rel(self.origin_world), self.basis().0);
            for _ in 0..100 {
                let (o, a, r, _) = self.frame_at(c);
                let d = rel(o);
                // Newton on (p - o(c)) . a(c) = 0: the foot moves along the
                // tangent, faster on the outside of the curve
                let step = dot(d, a) / (1.0 + k * dot(d, r)).max(0.1);
                c += step;
                if step.abs() < 1e-12 {
                    break;
                }
            }
            let (o, _, r, u) = self.frame_at(c);
            let d = rel(o);
            return [dot(d, r), c, dot(d, u)];
        }
        let (a, r, u) = self.basis();
        let d = [p[0] - self.origin_world[0], p[1] - self.origin_world[1], p[2] - self.origin_world[2]];
        [dot(d, r), dot(d, a), dot(d, u)]
    }

    /// Relative size change of the lining at chainage `c` (a and b drift by
    /// `drift_m` with incommensurate phases).
    fn drift(&self, c: f64) -> (f64, f64) {
        let w = 2.0 * PI * c / self.drift_wavelength_m;
        (self.drift_m * w.sin(), self.drift_m * (0.7 * w).cos())
    }

    fn mean_lining(&self) -> MeanLining {
        match self.shape {
            Shape::Ellipse { a_m, b_m } => MeanLining::Ellipse(a_m, b_m),
            Shape::Horseshoe { crown_radius_m, side_radius_m, junction_deg } => MeanLining::Horseshoe(Horseshoe {
                crown: crown_radius_m,
                side: side_radius_m,
                junction: junction_deg.to_radians(),
            }),
            Shape::Polycentric { .. } | Shape::Design { .. } | Shape::Masonry { .. } => MeanLining::Chain,
        }
    }

    /// The ellipse of mean semi-axes `(a_m, b_m)` at chainage `c` (semi-axes with drift).
    fn ellipse_at(&self, a_m: f64, b_m: f64, c: f64) -> (f64, f64) {
        let (da, db) = self.drift(c);
        (a_m + da, b_m + db)
    }

    /// The true section at chainage `c`.
    pub fn section(&self, c: f64) -> TrueSection {
        let (a, b) = match self.mean_lining() {
            MeanLining::Ellipse(a_m, b_m) => self.ellipse_at(a_m, b_m, c),
            MeanLining::Horseshoe(mean) => {
                let w = self.horseshoe_at(mean, c);
                (w.half_width(), w.crown)
            }
            MeanLining::Chain => {
                let ch = self.chain_at(c);
                let reach = |d: [f64; 2]| ch.cast([0.0, 0.0], d).map_or(0.0, |h| h.range_m);
                (reach([1.0, 0.0]), reach([0.0, 1.0]))
            }
        };
        TrueSection {
            chainage_m: c,
            a_m: a,
            b_m: b,
            phi_rad: self.phi_rad,
            x0_m: 0.0,
            y0_m: 0.0,
            center_world: self.to_world(0.0, c, 0.0),
        }
    }

    /// An arc-length table for [`TrueTunnel::lining_at_sigma`] and [`TrueTunnel::cast`].
    pub fn arc_table(&self) -> ArcTable {
        match self.mean_lining() {
            MeanLining::Ellipse(a_m, b_m) => ArcTable::ellipse(a_m, b_m),
            MeanLining::Horseshoe(_) | MeanLining::Chain => ArcTable::unused(),
        }
    }

    /// The mean horseshoe drifted to chainage `c`.
    fn horseshoe_at(&self, mean: Horseshoe, c: f64) -> Horseshoe {
        let (d, _) = self.drift(c);
        Horseshoe { crown: mean.crown + d, side: mean.side + d, junction: mean.junction }
    }

    /// Point of the lining at parametric angle `t` and chainage `c`, and the
    /// outward unit normal there, in section coordinates (the elliptical
    /// lining; for the horseshoe `t` is the polar angle about the crown centre;
    /// for the chains, `t / 2 pi` of the way round from the bottom).
    pub fn lining_point(&self, c: f64, t: f64) -> ([f64; 2], [f64; 2]) {
        let (a, b) = match self.mean_lining() {
            MeanLining::Ellipse(a_m, b_m) => self.ellipse_at(a_m, b_m, c),
            MeanLining::Horseshoe(mean) => return self.horseshoe_at(mean, c).point_at_angle(t),
            MeanLining::Chain => {
                let ch = self.chain_at(c);
                return ch.point_at_sigma(t.rem_euclid(2.0 * PI) / (2.0 * PI) * ch.length_m());
            }
        };
        let (sp, cp) = self.phi_rad.sin_cos();
        let (u, v) = (a * t.cos(), b * t.sin());
        let p = [u * cp - v * sp, u * sp + v * cp];
        let (nu, nv) = (t.cos() / a, t.sin() / b);
        let l = nu.hypot(nv);
        (p, [(nu * cp - nv * sp) / l, (nu * sp + nv * cp) / l])
    }

    /// Arc coordinate `sigma` (m) of the lining point at parametric angle `t`
    /// and chainage `c` (the inverse of [`TrueTunnel::lining_at_sigma`] in `t`:
    /// the `t` of [`TrueTunnel::lining_point`]).
    pub fn sigma_at_angle(&self, table: &ArcTable, c: f64, t: f64) -> f64 {
        match self.mean_lining() {
            MeanLining::Ellipse(..) => table.sigma_of(t),
            MeanLining::Horseshoe(mean) => mean.sigma_of_angle(t),
            MeanLining::Chain => t.rem_euclid(2.0 * PI) / (2.0 * PI) * self.chain_at(c).length_m(),
        }
    }

    /// The world point `w` developed on the true elliptical lining:
    /// `(sigma, chainage, offset)`, the offset along the outward normal from
    /// the nearest lining point of its section (m). `None` off the ellipse
    /// shapes (the curve presets' lining).
    pub fn develop(&self, table: &ArcTable, w: [f64; 3]) -> Option<[f64; 3]> {
        let MeanLining::Ellipse(a_m, b_m) = self.mean_lining() else { return None };
        let [x, c, y] = self.to_section(w);
        let (a, b) = self.ellipse_at(a_m, b_m, c);
        let (sp, cp) = self.phi_rad.sin_cos();
        let (u, v) = (x * cp + y * sp, -x * sp + y * cp);
        let mut t = (v / b).atan2(u / a);
        // Newton on (P(t) - q) . P'(t) = 0
        for _ in 0..6 {
            let (st, ct) = t.sin_cos();
            let (px, py) = (a * ct - u, b * st - v);
            let (dx, dy) = (-a * st, b * ct);
            let f = px * dx + py * dy;
            let fp = dx * dx + dy * dy - px * a * ct - py * b * st;
            t -= f / fp;
        }
        let (q, n) = self.lining_point(c, t);
        Some([table.sigma_of(t), c, (x - q[0]) * n[0] + (y - q[1]) * n[1]])
    }

    /// Point and normal of the lining at arc coordinate `sigma` (m).
    pub fn lining_at_sigma(&self, table: &ArcTable, c: f64, sigma: f64) -> ([f64; 2], [f64; 2]) {
        match self.mean_lining() {
            MeanLining::Ellipse(..) => self.lining_point(c, table.t_of(sigma)),
            MeanLining::Horseshoe(mean) => self.horseshoe_at(mean, c).point_at_angle(mean.angle_of_sigma(sigma)),
            MeanLining::Chain => self.chain_at(c).point_at_sigma(sigma),
        }
    }

    /// Half-width of the lining at height `y` (section coordinates), for the
    /// road and kerbs.
    pub fn half_width_at(&self, c: f64, y: f64) -> f64 {
        match self.mean_lining() {
            MeanLining::Ellipse(a_m, b_m) => {
                let (a, b) = self.ellipse_at(a_m, b_m, c);
                let q = 1.0 - (y / b).powi(2);
                a * q.max(0.0).sqrt()
            }
            MeanLining::Horseshoe(mean) => {
                let h = self.horseshoe_at(mean, c);
                let o = [0.0, y];
                h.cast(o, [1.0, 0.0]).map_or(0.0, |(s, _, _)| s)
            }
            MeanLining::Chain => self.chain_at(c).cast([0.0, y], [1.0, 0.0]).map_or(0.0, |h| h.range_m),
        }
    }

    /// Half-width of the lining at height `y` towards the left wall: the
    /// same as [`TrueTunnel::half_width_at`] but for the chains, which need
    /// not be symmetric (a lay-by, a niche).
    pub fn half_width_at_left(&self, c: f64, y: f64) -> f64 {
        match self.mean_lining() {
            MeanLining::Chain => self.chain_at(c).cast([0.0, y], [-1.0, 0.0]).map_or(0.0, |h| h.range_m),
            MeanLining::Ellipse(..) | MeanLining::Horseshoe(_) => self.half_width_at(c, y),
        }
    }

    /// The half-widths `(left, right)` at height `y` of the line that the
    /// kerbs, the road and the cable tray follow: each wall's own (a lay-by
    /// or a placed design is not symmetric), but straight past a niche's
    /// mouth (a walkway does not step into a refuge niche).
    pub fn walkway_half_widths(&self, c: f64, y: f64) -> (f64, f64) {
        match self.shape {
            Shape::Masonry { masonry } => {
                let ch = masonry.chain_without_niche_at(c);
                let hw = |dx: f64| ch.cast([0.0, y], [dx, 0.0]).map_or(0.0, |h| h.range_m);
                (hw(-1.0), hw(1.0))
            }
            _ => (self.half_width_at_left(c, y), self.half_width_at(c, y)),
        }
    }

    /// First hit of the ray `origin + s dir` (s > 0, `dir` unit) on the
    /// lining at chainage `c`.
    pub fn cast(&self, table: &ArcTable, c: f64, origin: [f64; 2], dir: [f64; 2]) -> Option<Hit> {
        match self.mean_lining() {
            MeanLining::Ellipse(a_m, b_m) => {
                let (a, b) = self.ellipse_at(a_m, b_m, c);
                let (sp, cp) = self.phi_rad.sin_cos();
                let o = [origin[0] * cp + origin[1] * sp, -origin[0] * sp + origin[1] * cp];
                let d = [dir[0] * cp + dir[1] * sp, -dir[0] * sp + dir[1] * cp];
                let (ou, ov, du, dv) = (o[0] / a, o[1] / b, d[0] / a, d[1] / b);
                let qa = du * du + dv * dv;
                let qb = 2.0 * (ou * du + ov * dv);
                let qc = ou * ou + ov * ov - 1.0;
                let disc = qb * qb - 4.0 * qa * qc;
                if disc < 0.0 {
                    return None;
                }
                let sq = disc.sqrt();
                let (s0, s1) = ((-qb - sq) / (2.0 * qa), (-qb + sq) / (2.0 * qa));
                let s = if s0 > 1e-9 {
                    s0
                } else if s1 > 1e-9 {
                    s1
                } else {
                    return None;
                };
                let p = [origin[0] + s * dir[0], origin[1] + s * dir[1]];
                let pl = [o[0] + s * d[0], o[1] + s * d[1]];
                let t = (pl[1] / b).atan2(pl[0] / a);
                let (_, n) = self.lining_point(c, t);
                Some(Hit { range_m: s, point: p, normal: n, sigma_m: table.sigma_of(t) })
            }
            MeanLining::Horseshoe(mean) => {
                let h = self.horseshoe_at(mean, c);
                let (s, p, ang) = h.cast(origin, dir)?;
                let (_, n) = h.point_at_angle(ang);
                Some(Hit { range_m: s, point: p, normal: n, sigma_m: mean.sigma_of_angle(ang) })
            }
            MeanLining::Chain => {
                let h = self.chain_at(c).cast(origin, dir)?;
                Some(Hit { range_m: h.range_m, point: h.point, normal: h.normal, sigma_m: h.sigma_m })
            }
        }
    }

    /// The lining at chainage `c` as a closed chain of lines and arcs,
    /// counter-clockwise from its bottom (sigma's origin), for the
    /// polycentric, design and masonry linings; empty for the ellipse and
    /// the horseshoe (and for a design that [`Shape::validate`] rejects).
    pub fn chain_at(&self, c: f64) -> Chain {
        match self.shape {
            Shape::Polycentric { arch, crown_centre_m } => {
                arch.arcs().map(|a| crate::linings::arch_chain(&a, &[]).placed(crown_centre_m, 0.0)).unwrap_or_default()
            }
            Shape::Design { design } => design.chain().unwrap_or_default(),
            Shape::Masonry { masonry } => masonry.chain_at(c),
            Shape::Ellipse { .. } | Shape::Horseshoe { .. } => Chain::default(),
        }
    }

    /// Signed distance of the section point `q` (section x, y) at chainage
    /// `c` to the true lining there, in the section plane (m; positive
    /// outside, i.e. in the rock). Exact for the horseshoe and the chains;
    /// for the ellipse to machine precision by bisection (Eberly's
    /// root of the foot-point equation), for points nearer the lining than
    /// its smaller semi-axis.
    pub fn lining_distance_m(&self, c: f64, q: [f64; 2]) -> f64 {
        match self.mean_lining() {
            MeanLining::Ellipse(a_m, b_m) => {
                let (a, b) = self.ellipse_at(a_m, b_m, c);
                let (sp, cp) = self.phi_rad.sin_cos();
                let local = [q[0] * cp + q[1] * sp, -q[0] * sp + q[1] * cp];
                ellipse_signed_distance(a, b, local)
            }
            MeanLining::Horseshoe(mean) => {
                let h = self.horseshoe_at(mean, c);
                let ch = h.arcs();
                let (d, sigma) = ch.nearest(q);
                let (p, n) = ch.point_at_sigma(sigma);
                d.copysign((q[0] - p[0]) * n[0] + (q[1] - p[1]) * n[1])
            }
            MeanLining::Chain => self.chain_at(c).signed_distance_m(q),
        }
    }

    /// Signed distance of a world point to the true lining, in the section
    /// plane through it (m; positive outside): see [`TrueTunnel::lining_distance_m`].
    pub fn distance_to_lining_m(&self, p_world: [f64; 3]) -> f64 {
        let [x, c, y] = self.to_section(p_world);
        self.lining_distance_m(c, [x, y])
    }

    /// The chainages where the true section changes abruptly, each with the
    /// section on either side: a masonry niche's two ends (its box is cut
    /// square to the chainage); none for the other linings, whose sections
    /// change smoothly along the chainage (or not at all).
    pub fn section_steps(&self) -> Vec<SectionStep> {
        match self.shape {
            Shape::Masonry { masonry } => {
                let n = masonry.niche;
                vec![
                    SectionStep {
                        chainage_m: n.from_m,
                        before: masonry.chain_without_niche_at(n.from_m),
                        after: masonry.chain_at(n.from_m),
                    },
                    SectionStep {
                        chainage_m: n.to_m,
                        before: masonry.chain_at(n.to_m),
                        after: masonry.chain_without_niche_at(n.to_m),
                    },
                ]
            }
            _ => Vec::new(),
        }
    }

    /// Signed distance of a world point to the true lining's surface in 3D
    /// (m; positive outside, the sign of [`TrueTunnel::distance_to_lining_m`]):
    /// the distance in the section plane through the point, or, where a
    /// [`SectionStep`] is nearer along the chainage than that, the distance
    /// to the surface in the step's plane: its two sections and the face
    /// between them (a niche's side wall), which no section holds. The
    /// in-plane distance alone is the distance to the surface only where
    /// the section changes smoothly along the chainage: 16 mm before a
    /// niche's mouth, a point on the niche's back wall is 0.5 m from the
    /// section there. `steps` is [`TrueTunnel::section_steps`].
    pub fn distance_to_surface_m(&self, p_world: [f64; 3], steps: &[SectionStep]) -> f64 {
        let [x, c, y] = self.to_section(p_world);
        let q = [x, y];
        let d = self.lining_distance_m(c, q);
        let mut best = d.abs();
        for s in steps {
            let along = (c - s.chainage_m).abs();
            if along >= best {
                continue;
            }
            // inside one section and not the other: on the face between them
            let across = if s.before.contains(q) != s.after.contains(q) {
                0.0
            } else {
                s.before.nearest(q).0.min(s.after.nearest(q).0)
            };
            best = best.min(along.hypot(across));
        }
        best.copysign(d)
    }
}

/// An abrupt change of the true section along the chainage (see
/// [`TrueTunnel::section_steps`]).
#[derive(Debug, Clone)]
pub struct SectionStep {
    /// where (m)
    pub chainage_m: f64,
    /// the section just before it
    pub before: Chain,
    /// the section from it on
    pub after: Chain,
}

/// Signed distance of `p` (ellipse frame) to the ellipse of semi-axes `a`, `b`.
fn ellipse_signed_distance(a: f64, b: f64, p: [f64; 2]) -> f64 {
    let (x, y) = (p[0].abs(), p[1].abs());
    // foot = (a^2 x / (t + a^2), b^2 y / (t + b^2)) where
    // G(t) = (a x / (t + a^2))^2 + (b y / (t + b^2))^2 - 1 = 0, G decreasing
    let g = |t: f64| (a * x / (t + a * a)).powi(2) + (b * y / (t + b * b)).powi(2) - 1.0;
    let mut lo = -(a * a).min(b * b);
    let mut hi = a.max(b) * x.hypot(y) + 1.0;
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            break;
        }
        if g(mid) > 0.0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let t = 0.5 * (lo + hi);
    let foot = [a * a * x / (t + a * a), b * b * y / (t + b * b)];
    let d = (x - foot[0]).hypot(y - foot[1]);
    if (x / a).powi(2) + (y / b).powi(2) < 1.0 {
        -d
    } else {
        d
    }
}

/// A horseshoe at one chainage. Angles are polar angles about the crown
/// centre; the side arcs' centres lie on the lines through the junctions.
#[derive(Debug, Clone, Copy)]
struct Horseshoe {
    crown: f64,
    side: f64,
    junction: f64,
}

impl Horseshoe {
    /// Centre of the right (side = +1) or left (-1) wall arc.
    fn side_centre(&self, side: f64) -> [f64; 2] {
        let k = self.crown - self.side;
        [side * k * self.junction.cos(), k * self.junction.sin()]
    }
    /// The three arcs as a chain (right wall, crown, left wall; open below).
    fn arcs(&self) -> Chain {
        let j = self.junction;
        let mut ch = Chain::default();
        ch.push(Seg::Arc {
            centre: self.side_centre(1.0),
            radius_m: self.side,
            a0_rad: -0.5 * PI,
            sweep_rad: j + 0.5 * PI,
        });
        ch.push(Seg::Arc { centre: [0.0, 0.0], radius_m: self.crown, a0_rad: j, sweep_rad: PI - 2.0 * j });
        ch.push(Seg::Arc {
            centre: self.side_centre(-1.0),
            radius_m: self.side,
            a0_rad: PI - j,
            sweep_rad: j + 0.5 * PI,
        });
        ch
    }
    fn half_width(&self) -> f64 {
        // at centre height (y = 0), on the right side arc
        let c = self.side_centre(1.0);
        c[0] + (self.side * self.side - c[1] * c[1]).sqrt()
    }
    /// Which arc a polar direction (angle about the crown centre) belongs to.
    fn arc_of(&self, ang: f64) -> i32 {
        let a = (ang + PI).rem_euclid(2.0 * PI) - PI; // (-pi, pi]
        if a >= self.junction && a <= PI - self.junction {
            0
        } else if a.abs() < PI / 2.0 {
            1
        } else {
            -1
        }
    }
    /// Point and outward normal at the lining point seen from the crown
    /// centre in direction `ang`... for the side arcs, `ang` is the angle of
    /// the point about the side centre (continuous with the crown's at the
    /// junctions).
    fn point_at_angle(&self, ang: f64) -> ([f64; 2], [f64; 2]) {
        let (s, c) = ang.sin_cos();
        match self.arc_of(ang) {
            0 => ([self.crown * c, self.crown * s], [c, s]),
            side => {
                let o = self.side_centre(side as f64);
                ([o[0] + self.side * c, o[1] + self.side * s], [c, s])
            }
        }
    }
    /// Arc length from the bottom of the right wall arc, counter-clockwise.
    fn sigma_of_angle(&self, ang: f64) -> f64 {
        let a = (ang + PI).rem_euclid(2.0 * PI) - PI;
        let j = self.junction;
        let right_side = self.side * (j + 0.5 * PI);
        match self.arc_of(a) {
            1 => self.side * (a + 0.5 * PI),
            0 => right_side + self.crown * (a - j),
            _ => right_side + self.crown * (PI - 2.0 * j) + self.side * (a - (PI - j)).rem_euclid(2.0 * PI),
        }
    }
    fn angle_of_sigma(&self, sigma: f64) -> f64 {
        let j = self.junction;
        let right_side = self.side * (j + 0.5 * PI);
        let crown_len = self.crown * (PI - 2.0 * j);
        if sigma < right_side {
            sigma / self.side - 0.5 * PI
        } else if sigma <= right_side + crown_len {
            j + (sigma - right_side) / self.crown
        } else {
            PI - j + (sigma - right_side - crown_len) / self.side
        }
    }
    /// First hit: (range, point, angle).
    fn cast(&self, o: [f64; 2], d: [f64; 2]) -> Option<(f64, [f64; 2], f64)> {
        let mut best: Option<(f64, [f64; 2], f64)> = None;
        for (arc, centre, r) in [
            (0, [0.0, 0.0], self.crown),
            (1, self.side_centre(1.0), self.side),
            (-1, self.side_centre(-1.0), self.side),
        ] {
            let oc = [o[0] - centre[0], o[1] - centre[1]];
            let b = oc[0] * d[0] + oc[1] * d[1];
            let c = oc[0] * oc[0] + oc[1] * oc[1] - r * r;
            let disc = b * b - c;
            if disc < 0.0 {
                continue;
            }
            let sq = disc.sqrt();
            for s in [-b - sq, -b + sq] {
                if s <= 1e-9 {
                    continue;
                }
                let p = [o[0] + s * d[0], o[1] + s * d[1]];
                let ang = (p[1] - centre[1]).atan2(p[0] - centre[0]);
                if self.arc_of(ang) == arc && best.is_none_or(|(bs, _, _)| s < bs) {
                    best = Some((s, p, ang));
                }
            }
        }
        best
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tunnel(shape: Shape) -> TrueTunnel {
        TrueTunnel {
            origin_world: [1.0, 2.0, 3.0],
            azimuth_rad: 0.5,
            slope_rad: 0.01,
            shape,
            phi_rad: -0.001,
            drift_m: 0.003,
            drift_wavelength_m: 37.0,
            length_m: 40.0,
            road_y_m: -2.0,
            curve: None,
        }
    }

    #[test]
    fn truth_json_keeps_schema_1_tunnel_layout_for_both_linings() {
        let e = tunnel(Shape::Ellipse { a_m: 5.0, b_m: 5.25 });
        let text = serde_json::to_string(&e).unwrap();
        assert_eq!(
            text,
            r#"{"origin_world":[1.0,2.0,3.0],"azimuth_rad":0.5,"slope_rad":0.01,"a_m":5.0,"b_m":5.25,"phi_rad":-0.001,"drift_m":0.003,"drift_wavelength_m":37.0,"length_m":40.0,"road_y_m":-2.0,"horseshoe":null}"#
        );
        assert_eq!(serde_json::from_str::<TrueTunnel>(&text).unwrap(), e);

        let h = tunnel(Shape::Horseshoe { crown_radius_m: 5.15, side_radius_m: 6.6, junction_deg: 12.0 });
        let text = serde_json::to_string(&h).unwrap();
        assert_eq!(
            text,
            r#"{"origin_world":[1.0,2.0,3.0],"azimuth_rad":0.5,"slope_rad":0.01,"a_m":5.113,"b_m":5.168,"phi_rad":-0.001,"drift_m":0.003,"drift_wavelength_m":37.0,"length_m":40.0,"road_y_m":-2.0,"horseshoe":{"kind":"horseshoe","crown_radius_m":5.15,"side_radius_m":6.6,"junction_deg":12.0}}"#
        );
        assert_eq!(serde_json::from_str::<TrueTunnel>(&text).unwrap(), h);
    }

    #[test]
    fn the_horseshoe_ignores_the_ellipse_numbers_it_used_to_carry() {
        // the section of a horseshoe is its own half-width and crown, whatever a_m/b_m say
        let h = tunnel(Shape::Horseshoe { crown_radius_m: 5.15, side_radius_m: 6.6, junction_deg: 12.0 });
        let s = h.section(0.0);
        assert!((s.b_m - (5.15 + 0.0)).abs() < 1e-12, "crown {}", s.b_m);
        assert!(s.a_m > 5.15 && s.a_m < 6.6, "half-width {}", s.a_m);
    }

    #[test]
    fn next_to_a_niches_end_the_surface_is_the_niches_in_3d_not_the_section_planes() {
        // the masonry twin's niche: left wall, 15.0-16.5 m, 0.5 m deep, y from -2 to 0
        use crate::survey::{Lining, Preset, Scenario};
        let t = Scenario::preset(Preset::Small, Lining::Masonry, 1).tunnel;
        let steps = t.section_steps();
        assert_eq!(steps.iter().map(|s| s.chainage_m).collect::<Vec<_>>(), [15.0, 16.5]);
        let both = |x: f64, c: f64, y: f64| {
            let w = t.to_world(x, c, y);
            (t.distance_to_lining_m(w), t.distance_to_surface_m(w, &steps))
        };
        // on the niche's back wall 16 mm before its mouth: 0.5 m behind the
        // section's wall there, 16 mm from the niche in 3D (outside)
        let (plane, surface) = both(-4.9, 15.0 - 0.016, -1.0);
        assert!((plane - 0.5).abs() < 1e-6 && (surface - 0.016).abs() < 1e-6, "{plane} {surface}");
        // in the niche's mouth 1 cm past its end: on the face's plane (the
        // niche's side wall), 1 cm off it; the section has no niche there
        let (plane, surface) = both(-4.65, 16.5 + 0.01, -1.0);
        assert!((plane - 0.25).abs() < 1e-6 && (surface - 0.01).abs() < 1e-6, "{plane} {surface}");
        // above the niche's ceiling, 2 cm before it: the ceiling's corner
        let (_, surface) = both(-4.65, 15.0 - 0.02, 0.03);
        assert!((surface - 0.02f64.hypot(0.03)).abs() < 1e-6, "{surface}");
        // inside the lining, 5 mm from the wall, 10 mm before the niche: the wall, in the plane
        let (plane, surface) = both(-4.395, 15.0 - 0.01, -1.0);
        assert!((plane + 0.005).abs() < 1e-6 && (plane - surface).abs() < 1e-12, "{plane} {surface}");
        // away from the niche both are the same (world coordinates at UTM
        // magnitudes: 1e-6 m), and the other linings have no steps
        let (plane, surface) = both(-4.3, 10.0, -1.0);
        assert!(plane == surface && (plane + 0.1).abs() < 1e-6, "{plane} {surface}");
        assert!(Scenario::preset(Preset::Small, Lining::Design, 1).tunnel.section_steps().is_empty());
    }
}
