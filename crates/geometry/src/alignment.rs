//! The tunnel axis as an alignment: world <-> station (chainage, x, y), and
//! the section frame at a chainage.
//!
//! # Why an interface
//! Slicing, calibration, the pixel mapping and M3C2's normals all ask "where
//! along the tunnel, and where in its section, is this point?". Today's
//! answer is one straight axis per block ([`StraightAlignment`], the block
//! frame of SPEC.md); a curved axis (polyline, clothoid, LandXML) answers the
//! same questions through this trait.
//!
//! # Example
//! ```
//! use tunnelrecon_geometry::alignment::{Alignment, Station, StraightAlignment};
//! let a = StraightAlignment::new([350_000.0, 4_800_000.0, 500.0], [0.0, 1.0, 0.0], 100.0).unwrap();
//! // north-going axis: right is east, chainage grows with northing
//! let s = a.station_from_world([350_001.5, 4_800_010.0, 502.0]).unwrap();
//! assert_eq!((s.x_m, s.chainage_m, s.y_m), (1.5, 110.0, 2.0));
//! let w = a.world_from_station(s);
//! assert_eq!(w, [350_001.5, 4_800_010.0, 502.0]);
//! ```

use crate::frame::BlockFrame;
use crate::P3;

/// A point in alignment coordinates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Station {
    /// along the axis (m)
    pub chainage_m: f64,
    /// horizontal offset in the section, positive to the right looking toward increasing chainage (m)
    pub x_m: f64,
    /// height in the section, up (m)
    pub y_m: f64,
}

/// The section frame at one chainage: its origin on the axis and its unit
/// vectors, world coordinates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SectionFrame {
    /// the axis point at this chainage
    pub origin_world: P3,
    /// unit tangent of the axis (toward increasing chainage)
    pub tangent: P3,
    /// unit right vector (horizontal)
    pub right: P3,
    /// unit up vector
    pub up: P3,
}

/// A tunnel axis: world <-> station, section frames along it.
pub trait Alignment: Send + Sync {
    /// World point to station; `None` where the point has no unique foot on
    /// the axis (off the ends of a curved one).
    fn station_from_world(&self, p: P3) -> Option<Station>;
    /// Station to world point.
    fn world_from_station(&self, s: Station) -> P3;
    /// The section frame at a chainage.
    fn section_frame(&self, chainage_m: f64) -> SectionFrame;
    /// The straight alignment, when this is one: lets the fast paths (the
    /// `A_k + W_i` pixel mapping) apply.
    fn as_straight(&self) -> Option<&StraightAlignment> {
        None
    }
}

/// One straight axis: today's block frame under its alignment name.
pub type StraightAlignment = BlockFrame;

impl Alignment for BlockFrame {
    fn station_from_world(&self, p: P3) -> Option<Station> {
        let l = self.block_from_world(p);
        Some(Station { chainage_m: l[1], x_m: l[0], y_m: l[2] })
    }
    fn world_from_station(&self, s: Station) -> P3 {
        self.world_from_block([s.x_m, s.chainage_m, s.y_m])
    }
    fn section_frame(&self, chainage_m: f64) -> SectionFrame {
        SectionFrame {
            origin_world: self.world_from_block([0.0, chainage_m, 0.0]),
            tangent: self.axis,
            right: self.right,
            up: self.up,
        }
    }
    fn as_straight(&self) -> Option<&StraightAlignment> {
        Some(self)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::v3::{cross, dot};
    use proptest::prelude::*;

    proptest! {
        #[test]
        fn station_world_round_trip_and_frames(ax in -1.0..1.0f64, ay in 0.2..1.0f64, az in -0.2..0.2f64,
                c0 in -100.0..100.0f64, x in -8.0..8.0f64, c in -30.0..30.0f64, y in -8.0..8.0f64) {
            let a = StraightAlignment::new([350_100.0, 4_800_200.0, 512.0], [ax, ay, az], c0).unwrap();
            let s = Station { chainage_m: c0 + c, x_m: x, y_m: y };
            let back = a.station_from_world(a.world_from_station(s)).unwrap();
            prop_assert!((back.chainage_m - s.chainage_m).abs() < 1e-8);
            prop_assert!((back.x_m - x).abs() < 1e-8 && (back.y_m - y).abs() < 1e-8);
            // the section frame is right-handed (right x tangent = up) and its origin has x = y = 0
            let f = a.section_frame(s.chainage_m);
            let u = cross(f.right, f.tangent);
            prop_assert!((dot(u, f.up) - 1.0).abs() < 1e-12);
            let o = a.station_from_world(f.origin_world).unwrap();
            prop_assert!(o.x_m.abs() < 1e-8 && o.y_m.abs() < 1e-8 && (o.chainage_m - s.chainage_m).abs() < 1e-8);
            prop_assert!(a.as_straight().is_some());
        }
    }
}
