//! The twin's design-like linings, each a closed [`Chain`] of lines and arcs
//! at every chainage: 3- and 5-centre polycentric arches with an invert, a
//! design with known over- and under-break, and a masonry lining whose
//! shape drifts along the tunnel (crown rise, bulges, a niche, a lay-by).
//!
//! Written here and not taken from `tunnelrecon-geometry` so that the twin
//! stays an independent oracle of the pipeline's design and measured models.
//!
//! # Polycentric arches
//! Symmetric, tangent-continuous chains of circular arcs. The crown arc's
//! centre is the design origin; each arc `i` ends at the polar angle
//! `junction_i` of its outward normal, where the next arc starts with the
//! same normal, so the next centre is `c_{i+1} = c_i + (r_i - r_{i+1}) n(junction_i)`.
//! The invert's radius is what puts its centre on the vertical axis:
//! `r_inv = r_last + c_last.x / cos(junction_last)` — the arch closes by
//! construction.
//!
//! # Masonry
//! A semicircular vault of `crown_radius_m` on vertical walls down to a flat
//! floor below the road. Along the chainage: the springline rises by
//! `rise.amount_m` (a smoothstep between `rise.from_m` and `rise.to_m`); one
//! wall steps out by the lay-by's width (smoothstep tapers); a box niche is
//! cut into the other wall; bulges are trapezoid patches whose depth follows
//! a raised cosine along the chainage.

use crate::chain::{push_patched, Chain, Patch, Seg};
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// A symmetric polycentric arch with an invert, from its design parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "centres")]
pub enum Polycentric {
    /// crown arc, two side arcs, invert
    #[serde(rename = "3")]
    Three {
        /// crown radius (m), centre at the design origin
        crown_radius_m: f64,
        /// side-wall radius (m)
        side_radius_m: f64,
        /// normal angle of the crown/side junctions above horizontal (deg)
        crown_junction_deg: f64,
        /// normal angle of the side/invert junctions (deg, negative: below)
        invert_junction_deg: f64,
    },
    /// crown arc, two wall arcs, two corner arcs, invert
    #[serde(rename = "5")]
    Five {
        /// crown radius (m), centre at the design origin
        crown_radius_m: f64,
        /// wall radius (m)
        wall_radius_m: f64,
        /// corner radius (m), between wall and invert
        corner_radius_m: f64,
        /// normal angle of the crown/wall junctions (deg)
        crown_junction_deg: f64,
        /// normal angle of the wall/corner junctions (deg)
        wall_junction_deg: f64,
        /// normal angle of the corner/invert junctions (deg)
        invert_junction_deg: f64,
    },
}

/// The arcs of the right half of an arch, crown first, invert last.
#[derive(Debug, Clone, PartialEq)]
pub struct ArchArcs {
    /// centres (design frame, m)
    pub centres: Vec<[f64; 2]>,
    /// radii (m)
    pub radii_m: Vec<f64>,
    /// normal angles of the junctions (rad), one fewer than the arcs
    pub junctions_rad: Vec<f64>,
}

impl Polycentric {
    fn radii_and_junctions(&self) -> (Vec<f64>, Vec<f64>) {
        match *self {
            Polycentric::Three { crown_radius_m, side_radius_m, crown_junction_deg, invert_junction_deg } => {
                (vec![crown_radius_m, side_radius_m], vec![crown_junction_deg, invert_junction_deg])
            }
            Polycentric::Five {
                crown_radius_m,
                wall_radius_m,
                corner_radius_m,
                crown_junction_deg,
                wall_junction_deg,
                invert_junction_deg,
            } => (
                vec![crown_radius_m, wall_radius_m, corner_radius_m],
                vec![crown_junction_deg, wall_junction_deg, invert_junction_deg],
            ),
        }
    }

    /// The arcs (right half), the invert's radius solved so that the arch closes.
    ///
    /// # Errors
    /// A message naming the parameter when the junctions do not descend from
    /// the crown (90 deg) to below the invert junction (> -90 deg), a radius
    /// is not positive, or the invert cannot close the arch.
    pub fn arcs(&self) -> Result<ArchArcs, String> {
        let (mut radii, junctions_deg) = self.radii_and_junctions();
        if let Some(r) = radii.iter().find(|r| !(r.is_finite() && **r > 0.0)) {
            return Err(format!("polycentric lining: radius {r} m is not positive"));
        }
        let mut last = 90.0;
        for j in &junctions_deg {
            if !(j.is_finite() && *j < last && *j > -90.0) {
                return Err(format!(
                    "polycentric lining: junction {j} deg must lie below the previous one ({last} deg) and above -90 deg"
                ));
            }
            last = *j;
        }
        let junctions: Vec<f64> = junctions_deg.iter().map(|d| d.to_radians()).collect();
        let mut centres = vec![[0.0, 0.0]];
        for (i, &j) in junctions.iter().enumerate().take(radii.len() - 1) {
            let c = centres[i];
            let k = radii[i] - radii[i + 1];
            centres.push([c[0] + k * j.cos(), c[1] + k * j.sin()]);
        }
        let (cl, rl, jl) = (centres[radii.len() - 1], radii[radii.len() - 1], junctions[junctions.len() - 1]);
        let r_inv = rl + cl[0] / jl.cos();
        if !(r_inv > 0.0) || r_inv > 1e3 {
            return Err(format!(
                "polycentric lining: the invert cannot close the arch (its radius would be {r_inv:.3} m); change invert_junction_deg"
            ));
        }
        let k = rl - r_inv;
        centres.push([0.0, cl[1] + k * jl.sin()]);
        radii.push(r_inv);
        Ok(ArchArcs { centres, radii_m: radii, junctions_rad: junctions })
    }
}

/// A displacement of the design's lining, for the design twin: positive
/// `depth_m` is over-break (outward), negative under-break.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Break {
    /// +1: on the right half's arc `arc`, -1: on the left half's
    pub side: i32,
    /// which arc of the half, 0 = crown (then `side` says which half of it), 1 = the next ...
    pub arc: usize,
    /// where the first ramp starts, along the arc from its lower end (m)
    pub start_m: f64,
    /// length of the full-depth plateau along the design arc (m)
    pub plateau_m: f64,
    /// length of each ramp along the design arc (m)
    pub ramp_m: f64,
    /// displacement (m): + over-break, - under-break
    pub depth_m: f64,
}

/// A polycentric design placed in the section, with a known over- and under-break.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DesignLining {
    /// the design template
    pub design: Polycentric,
    /// section coordinates of the design origin (the crown centre) (m)
    pub placement_m: [f64; 2],
    /// rotation of the design about its origin (rad, counter-clockwise)
    pub rotation_rad: f64,
    /// the over-break
    pub over_break: Break,
    /// the under-break
    pub under_break: Break,
}

/// Which surface of the masonry lining a bulge is on.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Site {
    /// the right wall; the bulge's centre at height `centre` (section y, m)
    RightWall,
    /// the left wall; centre at height `centre` (m)
    LeftWall,
    /// the vault; centre at polar angle `centre` (deg) about the vault's centre
    Vault,
}

/// A local bump of the masonry lining.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Bulge {
    /// the surface
    pub site: Site,
    /// its centre on the surface: height (m) on a wall, polar angle (deg) on the vault
    pub centre: f64,
    /// extent along the lining, ramps included (m); ramps are a quarter each
    pub arc_m: f64,
    /// chainage of its centre (m)
    pub chainage_m: f64,
    /// extent along the chainage (m), a raised cosine
    pub length_m: f64,
    /// peak displacement (m): + outward, - inward
    pub depth_m: f64,
}

/// A box recess in a wall.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Niche {
    /// +1 right wall, -1 left wall
    pub side: i32,
    /// first chainage (m)
    pub from_m: f64,
    /// last chainage (m)
    pub to_m: f64,
    /// height of its floor (section y, m)
    pub bottom_y_m: f64,
    /// its height (m)
    pub height_m: f64,
    /// its depth into the wall (m)
    pub depth_m: f64,
}

/// A wall stepping out over a stretch of the tunnel.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Layby {
    /// +1 right wall, -1 left wall
    pub side: i32,
    /// chainage where the taper out starts (m)
    pub from_m: f64,
    /// chainage where the taper in ends (m)
    pub to_m: f64,
    /// length of each taper (m)
    pub taper_m: f64,
    /// how far the wall moves out (m)
    pub width_m: f64,
}

/// The springline's rise along the tunnel.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Rise {
    /// total rise (m)
    pub amount_m: f64,
    /// chainage where it starts (m)
    pub from_m: f64,
    /// chainage where it is complete (m)
    pub to_m: f64,
}

/// A masonry lining whose shape drifts along the chainage.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MasonryLining {
    /// radius of the semicircular vault (m)
    pub crown_radius_m: f64,
    /// springline height at chainage `rise.from_m` (section y, m)
    pub springline_y_m: f64,
    /// the floor below the road, the walls' foot (section y, m)
    pub foot_y_m: f64,
    /// the springline's rise along the chainage
    pub rise: Rise,
    /// the bulges
    pub bulges: [Bulge; 3],
    /// the niche
    pub niche: Niche,
    /// the lay-by
    pub layby: Layby,
}

/// 0 below 0, 1 above 1, `3t^2 - 2t^3` between.
fn smoothstep(t: f64) -> f64 {
    let t = t.clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

impl Rise {
    /// The rise at chainage `c` (m).
    pub fn at(&self, c: f64) -> f64 {
        self.amount_m * smoothstep((c - self.from_m) / (self.to_m - self.from_m))
    }
}

impl Layby {
    /// How far the wall is out at chainage `c` (m).
    pub fn width_at(&self, c: f64) -> f64 {
        let up = smoothstep((c - self.from_m) / self.taper_m);
        let down = smoothstep((self.to_m - c) / self.taper_m);
        self.width_m * up.min(down)
    }
}

impl Bulge {
    /// Its depth at chainage `c` (m).
    pub fn depth_at(&self, c: f64) -> f64 {
        let u = (c - self.chainage_m) / self.length_m;
        if u.abs() >= 0.5 {
            0.0
        } else {
            self.depth_m * 0.5 * (1.0 + (2.0 * PI * u).cos())
        }
    }
}

impl MasonryLining {
    /// Springline height at chainage `c` (m).
    pub fn springline_at(&self, c: f64) -> f64 {
        self.springline_y_m + self.rise.at(c)
    }

    /// The crown's height at chainage `c` without bulges (m).
    pub fn crown_y_at(&self, c: f64) -> f64 {
        self.springline_at(c) + self.crown_radius_m
    }

    /// The lining at chainage `c`, counter-clockwise from the floor's middle.
    pub fn chain_at(&self, c: f64) -> Chain {
        self.chain_with(c, true)
    }

    /// The lining at chainage `c` as if it had no niche: the line the
    /// walkway's kerb and the road follow past a niche's mouth.
    pub fn chain_without_niche_at(&self, c: f64) -> Chain {
        self.chain_with(c, false)
    }

    fn chain_with(&self, c: f64, with_niche: bool) -> Chain {
        let r = self.crown_radius_m;
        let ys = self.springline_at(c);
        let yf = self.foot_y_m;
        let out = |side: i32| if self.layby.side == side { self.layby.width_at(c) } else { 0.0 };
        let (xr, xl) = (r + out(1), -(r + out(-1)));
        let niche_on = with_niche && (self.niche.from_m..=self.niche.to_m).contains(&c);
        let mut ch = Chain::default();
        ch.push(Seg::Line { p0: [0.0, yf], p1: [xr, yf] });
        // right wall, upwards: a patch starts at its distance above the foot
        let mut right = Vec::new();
        let mut left = Vec::new();
        let mut vault = Vec::new();
        for b in &self.bulges {
            let d = b.depth_at(c);
            if d == 0.0 {
                continue;
            }
            let ramp = 0.25 * b.arc_m;
            let plateau = 0.5 * b.arc_m;
            match b.site {
                Site::RightWall => right.push(Patch {
                    start_m: b.centre - 0.5 * b.arc_m - yf,
                    plateau_m: plateau,
                    ramp_m: ramp,
                    depth_m: d,
                }),
                Site::LeftWall => left.push(Patch {
                    start_m: ys - (b.centre + 0.5 * b.arc_m),
                    plateau_m: plateau,
                    ramp_m: ramp,
                    depth_m: d,
                }),
                Site::Vault => vault.push(Patch {
                    start_m: r * b.centre.to_radians() - 0.5 * b.arc_m,
                    plateau_m: plateau,
                    ramp_m: ramp,
                    depth_m: d,
                }),
            }
        }
        if niche_on {
            let n = &self.niche;
            let (list, start) = if n.side == 1 {
                (&mut right, n.bottom_y_m - yf)
            } else {
                (&mut left, ys - (n.bottom_y_m + n.height_m))
            };
            list.push(Patch { start_m: start, plateau_m: n.height_m, ramp_m: 0.0, depth_m: n.depth_m });
        }
        for l in [&mut right, &mut left, &mut vault] {
            l.sort_by(|a, b| a.start_m.total_cmp(&b.start_m));
        }
        push_patched(&mut ch, Seg::Line { p0: [xr, yf], p1: [xr, ys] }, &right);
        ch.line_to([r, ys]);
        push_patched(&mut ch, Seg::Arc { centre: [0.0, ys], radius_m: r, a0_rad: 0.0, sweep_rad: PI }, &vault);
        ch.line_to([xl, ys]);
        push_patched(&mut ch, Seg::Line { p0: [xl, ys], p1: [xl, yf] }, &left);
        ch.line_to([0.0, yf]);
        ch
    }
}

/// The arch of `arcs`, counter-clockwise from the invert's bottom, with
/// `breaks` cut into it (each keyed by (side, arc)).
pub fn arch_chain(arcs: &ArchArcs, breaks: &[Break]) -> Chain {
    let n = arcs.radii_m.len();
    let inv = n - 1;
    let mut ch = Chain::default();
    let patches = |side: i32, arc: usize, len: f64, from_low_end: bool| -> Vec<Patch> {
        let mut v: Vec<Patch> = breaks
            .iter()
            .filter(|b| b.side == side && b.arc == arc)
            .map(|b| Patch {
                // the chain runs upwards on the right, downwards on the left
                start_m: if from_low_end { b.start_m } else { len - b.start_m - b.plateau_m - 2.0 * b.ramp_m },
                plateau_m: b.plateau_m,
                ramp_m: b.ramp_m,
                depth_m: b.depth_m,
            })
            .collect();
        v.sort_by(|a, b| a.start_m.total_cmp(&b.start_m));
        v
    };
    let arc = |i: usize, from: f64, to: f64, centre: [f64; 2]| Seg::Arc {
        centre,
        radius_m: arcs.radii_m[i],
        a0_rad: from,
        sweep_rad: to - from,
    };
    let j = |i: usize| arcs.junctions_rad[i];
    // the invert's right half
    let s = arc(inv, -0.5 * PI, j(inv - 1), arcs.centres[inv]);
    let l = s.length_m();
    push_patched(&mut ch, s, &patches(1, inv, l, true));
    // right arcs, low to high (the crown's right half is arc 0)
    for i in (0..inv).rev() {
        let top = if i == 0 { 0.5 * PI } else { j(i - 1) };
        let s = arc(i, j(i), top, arcs.centres[i]);
        let l = s.length_m();
        push_patched(&mut ch, s, &patches(1, i, l, true));
    }
    // left arcs, high to low, mirrored
    for i in 0..inv {
        let top = if i == 0 { 0.5 * PI } else { j(i - 1) };
        let c = arcs.centres[i];
        let s = arc(i, PI - top, PI - j(i), [-c[0], c[1]]);
        let l = s.length_m();
        push_patched(&mut ch, s, &patches(-1, i, l, false));
    }
    let s = arc(inv, PI - j(inv - 1), 1.5 * PI, arcs.centres[inv]);
    let l = s.length_m();
    push_patched(&mut ch, s, &patches(-1, inv, l, false));
    ch
}

impl DesignLining {
    /// The built lining (design, breaks, placement) in section coordinates.
    ///
    /// # Errors
    /// The design's own (see [`Polycentric::arcs`]).
    pub fn chain(&self) -> Result<Chain, String> {
        Ok(arch_chain(&self.design.arcs()?, &[self.over_break, self.under_break])
            .placed(self.placement_m, self.rotation_rad))
    }

    /// The design alone, placed, in section coordinates.
    ///
    /// # Errors
    /// The design's own.
    pub fn design_chain(&self) -> Result<Chain, String> {
        Ok(arch_chain(&self.design.arcs()?, &[]).placed(self.placement_m, self.rotation_rad))
    }

    /// Over- and under-break areas per section (m^2, both positive): the
    /// area between the design and the lining with only that break.
    ///
    /// # Errors
    /// The design's own.
    pub fn break_areas_m2(&self) -> Result<(f64, f64), String> {
        let arcs = self.design.arcs()?;
        let a0 = arch_chain(&arcs, &[]).area_m2();
        let over = arch_chain(&arcs, &[self.over_break]).area_m2() - a0;
        let under = a0 - arch_chain(&arcs, &[self.under_break]).area_m2();
        Ok((over, under))
    }
}
