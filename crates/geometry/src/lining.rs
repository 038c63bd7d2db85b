//! The lining as a surface over (arc, chainage): a profile swept along an
//! alignment.
//!
//! # Why
//! The developed orthophoto, the measurements and a general pixel mapping
//! need one map between the lining's own coordinates — arc length around
//! the profile ([`crate::profile`]'s convention) and chainage along the axis
//! — and the world. Today's lining is [`Prismatic`]: one profile swept along
//! one straight block axis. A measured lining that varies along the
//! chainage, or a curved axis, is another [`LiningSurface`].
//!
//! # Example
//! ```
//! use tunnelrecon_geometry::lining::{LiningSurface, Prismatic, Ray3, SurfacePoint};
//! use tunnelrecon_geometry::{BlockFrame, Ellipse};
//! let frame = BlockFrame::new([350_000.0, 4_800_000.0, 500.0], [1.0, 0.0, 0.0], 0.0).unwrap();
//! let lining = Prismatic::new(Ellipse::circle(0.0, 0.0, 5.0).unwrap().into(), frame);
//! // straight up from the axis at chainage 12 m: the crown, half the perimeter round
//! let hit = lining.cast(&Ray3 { origin_world: [350_012.0, 4_800_000.0, 500.0], dir_world: [0.0, 0.0, 1.0] }).unwrap();
//! assert!((hit.range_m - 5.0).abs() < 1e-12 && (hit.chainage_m - 12.0).abs() < 1e-12);
//! let back = lining.surface_from_world(hit.point_world).unwrap();
//! assert!((back.arc_m - hit.arc_m).abs() < 1e-9);
//! let w = lining.world_from_surface(SurfacePoint { arc_m: hit.arc_m, chainage_m: 12.0 });
//! assert!((w[2] - 505.0).abs() < 1e-9);
//! ```

use crate::alignment::StraightAlignment;
use crate::profile::{Profile, ProfileModel};
use crate::v3::{dot, norm};
use crate::P3;
use std::borrow::Cow;

/// A point of the lining in its own coordinates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SurfacePoint {
    /// arc coordinate around the profile (m)
    pub arc_m: f64,
    /// chainage along the axis (m)
    pub chainage_m: f64,
}

/// A ray in world coordinates; `dir_world` need not be unit length.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ray3 {
    /// where the ray starts (world, m)
    pub origin_world: P3,
    /// its direction (world)
    pub dir_world: P3,
}

/// The first hit of a ray on the lining.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SurfaceHit {
    /// the hit (world, m)
    pub point_world: P3,
    /// outward unit normal there (world)
    pub normal_world: P3,
    /// its arc coordinate (m)
    pub arc_m: f64,
    /// its chainage (m)
    pub chainage_m: f64,
    /// distance from the ray origin (m)
    pub range_m: f64,
}

/// A lining surface over (arc, chainage).
pub trait LiningSurface: Send + Sync {
    /// The cross-section profile at a chainage, in the section coordinates
    /// of the alignment there.
    fn profile_at(&self, chainage_m: f64) -> Cow<'_, ProfileModel>;
    /// The first hit of a ray (from inside) on the lining.
    fn cast(&self, ray: &Ray3) -> Option<SurfaceHit>;
    /// Lining coordinates to world.
    fn world_from_surface(&self, s: SurfacePoint) -> P3;
    /// A world point projected onto the lining (the closest profile point in
    /// its section), in lining coordinates.
    fn surface_from_world(&self, p: P3) -> Option<SurfacePoint>;
    /// Scale of the lining coordinates: `[|dX/d arc|, |dX/d chainage|]`
    /// (1 and 1 where both are true lengths, as on a prismatic lining).
    fn metric_at(&self, s: SurfacePoint) -> [f64; 2];
    /// The prismatic surface, when this is one: lets the fast pixel mapping
    /// (one section point per sensor pixel for the whole image) apply.
    fn as_prismatic(&self) -> Option<&Prismatic> {
        None
    }
    /// The straight axis whose normal sections are exactly
    /// [`LiningSurface::profile_at`] (a lining made of plane sections along
    /// one straight axis, as a block's), when this is one: lets the pixel
    /// mapping cast a whole scan line in 2-D against one section.
    fn sectional_axis(&self) -> Option<&StraightAlignment> {
        None
    }
    /// The lofted lining, when this is one: lets the sectional pixel mapping
    /// cast its fan of rays in closed form ([`crate::fan`]).
    fn as_lofted(&self) -> Option<&crate::Lofted> {
        None
    }
    /// The lining about chainage `chainage_m` as the prism of its profile
    /// there along its centre line's tangent there, when the surface is
    /// swept along a smooth centre line (off the lining by about `d^2 / 2R`
    /// at `d` from the chainage on a curve of radius `R`, plus the
    /// profile's change over `d`): lets the keyed pixel mapping cast a key
    /// line of per-line poses in 2-D.
    fn tangent_prism(&self, _chainage_m: f64) -> Option<Prismatic> {
        None
    }
}

/// One profile swept along one straight axis: today's lining of a block.
#[derive(Debug, Clone, PartialEq)]
pub struct Prismatic {
    /// the profile, block section coordinates
    pub profile: ProfileModel,
    /// the straight axis
    pub alignment: StraightAlignment,
}

impl Prismatic {
    /// The lining of a block.
    pub fn new(profile: ProfileModel, alignment: StraightAlignment) -> Self {
        Prismatic { profile, alignment }
    }
    /// [`LiningSurface::surface_from_world`], which never fails on a prismatic lining.
    pub fn surface_point_of(&self, p: P3) -> SurfacePoint {
        let l = self.alignment.block_from_world(p);
        SurfacePoint { arc_m: self.profile.arc_of([l[0], l[2]]), chainage_m: l[1] }
    }
}

impl LiningSurface for Prismatic {
    fn profile_at(&self, _chainage_m: f64) -> Cow<'_, ProfileModel> {
        Cow::Borrowed(&self.profile)
    }
    fn cast(&self, ray: &Ray3) -> Option<SurfaceHit> {
        let f = &self.alignment;
        let o = f.block_from_world(ray.origin_world);
        let d = [dot(ray.dir_world, f.right), dot(ray.dir_world, f.axis), dot(ray.dir_world, f.up)];
        // a ray (nearly) along the axis never meets the lining
        if !(d[0].hypot(d[2]) > 1e-12 * norm(ray.dir_world)) {
            return None;
        }
        // the section's ray is the projection; its parameter is the 3-D one
        let s = self.profile.ray_param([o[0], o[2]], [d[0], d[2]])?;
        let sec = [o[0] + s * d[0], o[2] + s * d[2]];
        let c = o[1] + s * d[1];
        let n = self.profile.normal_at(sec);
        Some(SurfaceHit {
            point_world: f.world_from_block([sec[0], c, sec[1]]),
            normal_world: [0, 1, 2].map(|k| f.right[k] * n[0] + f.up[k] * n[1]),
            arc_m: self.profile.arc_of(sec),
            chainage_m: c,
            range_m: s * norm(ray.dir_world),
        })
    }
    fn world_from_surface(&self, s: SurfacePoint) -> P3 {
        let (p, _) = self.profile.point_at_arc(s.arc_m);
        self.alignment.world_from_block([p[0], s.chainage_m, p[1]])
    }
    fn surface_from_world(&self, p: P3) -> Option<SurfacePoint> {
        Some(self.surface_point_of(p))
    }
    fn metric_at(&self, _s: SurfacePoint) -> [f64; 2] {
        [1.0, 1.0]
    }
    fn as_prismatic(&self) -> Option<&Prismatic> {
        Some(self)
    }
    fn sectional_axis(&self) -> Option<&StraightAlignment> {
        Some(&self.alignment)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::v3::{add, scale, sub};
    use crate::{BlockFrame, Ellipse};
    use proptest::prelude::*;

    fn lining() -> Prismatic {
        let e = Ellipse::new(0.02, -0.01, 5.113, 5.168, -0.001).unwrap();
        Prismatic::new(e.into(), BlockFrame::new([350_100.0, 4_800_200.0, 512.0], [0.8, 0.6, 0.02], 3.0).unwrap())
    }

    proptest! {
        #[test]
        fn surface_world_round_trip(arc in 0.0..32.0f64, c in -20.0..40.0f64) {
            let l = lining();
            let w = l.world_from_surface(SurfacePoint { arc_m: arc, chainage_m: c });
            let s = l.surface_from_world(w).unwrap();
            prop_assert!((s.arc_m - arc).abs() < 1e-7 && (s.chainage_m - c).abs() < 1e-8, "{s:?}");
            prop_assert_eq!(l.metric_at(s), [1.0, 1.0]);
        }

        #[test]
        fn a_3d_cast_lands_on_the_lining_where_it_says(x in -3.0..3.0f64, y in -3.0..3.0f64, c in 0.0..20.0f64,
                az in -3.2..3.2f64, el in -1.2..1.2f64, len in 0.1..3.0f64) {
            let l = lining();
            let origin = l.alignment.world_from_block([x, c, y]);
            let f = &l.alignment;
            let dir = [0, 1, 2].map(|k| len * (el.cos() * (az.cos() * f.right[k] + az.sin() * f.up[k]) + el.sin() * f.axis[k]));
            let hit = l.cast(&Ray3 { origin_world: origin, dir_world: dir }).unwrap();
            // on the ray, at the range
            let unit = scale(dir, 1.0 / norm(dir));
            let want = add(origin, scale(unit, hit.range_m));
            prop_assert!(norm(sub(want, hit.point_world)) < 1e-8);
            // on the lining, at the (arc, chainage) it reports
            let at = l.world_from_surface(SurfacePoint { arc_m: hit.arc_m, chainage_m: hit.chainage_m });
            prop_assert!(norm(sub(at, hit.point_world)) < 1e-7);
            // leaving through the wall
            prop_assert!(dot(hit.normal_world, dir) > 0.0 && (norm(hit.normal_world) - 1.0).abs() < 1e-12);
            let at_c = l.profile_at(hit.chainage_m);
            prop_assert_eq!(at_c.as_ref(), &l.profile);
        }
    }

    #[test]
    fn a_ray_along_the_axis_misses() {
        let l = lining();
        let o = l.alignment.world_from_block([0.0, 5.0, 0.0]);
        assert!(l.cast(&Ray3 { origin_world: o, dir_world: l.alignment.axis }).is_none());
    }
}
