//! What a real tunnel cloud holds besides its lining, and what the paper's
//! cleaned clouds did not: catenary wires, a cable bundle on a wall, lamps,
//! and a portal beyond which the lining stops and the scanner sees terrain.
//!
//! Each object is an exact outline in the section (a circle for a wire or
//! a bundle, a box for a lamp, a polyline for the ground), so the
//! profile scanner can ray-cast it (it occludes the lining behind it) and
//! the MLS can sample it. Sizes are a railway's: a contact wire 5.3 m and
//! its messenger 5.9 m above the rails on the centre line (12 mm wires), a
//! cable bundle of 8 cm diameter 3 cm off the right wall, 1.2 m above the
//! road, lamps every 12 m under the vault.

use crate::chain::{Chain, Seg};
use crate::mls::PointKind;
use crate::tunnel::{ArcTable, TrueTunnel};
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// Which clutter a simulated cloud holds (all off by default).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Clutter {
    /// the contact wire and its messenger on the centre line
    pub catenary: bool,
    /// a cable bundle off the right wall
    pub cables: bool,
    /// lamps under the vault
    pub lamps: bool,
    /// chainage of the portal (m): beyond it no lining, only terrain
    pub portal_m: Option<f64>,
}

/// Height of the contact wire above the road (m).
pub const CONTACT_WIRE_ABOVE_ROAD_M: f64 = 5.3;
/// Height of the messenger wire above the road (m).
pub const MESSENGER_ABOVE_ROAD_M: f64 = 5.9;
/// Radius of both wires (m).
pub const WIRE_RADIUS_M: f64 = 0.006;
/// Height of the cable bundle's centre above the road (m).
pub const CABLE_ABOVE_ROAD_M: f64 = 1.2;
/// Radius of the cable bundle (m).
pub const CABLE_RADIUS_M: f64 = 0.04;
/// Gap between the bundle and the wall (m).
pub const CABLE_GAP_M: f64 = 0.03;
const LAMP_EVERY_M: f64 = 12.0;
const LAMP_LENGTH_M: f64 = 0.6;
const LAMP_X_M: f64 = -1.2;
const LAMP_WIDTH_M: f64 = 0.4;
const LAMP_HEIGHT_M: f64 = 0.12;
const LAMP_DROP_M: f64 = 0.3;
/// Beyond the portal: half-width of the level ground (m).
pub const GROUND_HALF_WIDTH_M: f64 = 6.5;
const SLOPE_RAD: f64 = 35.0 * PI / 180.0;
const SLOPE_RUN_M: f64 = 10.0;

impl Clutter {
    /// Whether chainage `c` lies beyond the portal.
    pub fn beyond_portal(&self, c: f64) -> bool {
        self.portal_m.is_some_and(|p| c >= p)
    }

    /// The clutter objects at chainage `c` (none beyond the portal), each a
    /// closed outline in section coordinates.
    pub fn objects_at(&self, t: &TrueTunnel, table: &ArcTable, c: f64) -> Vec<(PointKind, Chain)> {
        let mut v = Vec::new();
        if self.beyond_portal(c) {
            return v;
        }
        let circle = |centre: [f64; 2], r: f64| {
            let mut ch = Chain::default();
            ch.push(Seg::Arc { centre, radius_m: r, a0_rad: -0.5 * PI, sweep_rad: 2.0 * PI });
            ch
        };
        if self.catenary {
            for h in [CONTACT_WIRE_ABOVE_ROAD_M, MESSENGER_ABOVE_ROAD_M] {
                v.push((PointKind::Catenary, circle([0.0, t.road_y_m + h], WIRE_RADIUS_M)));
            }
        }
        if self.cables {
            let y = t.road_y_m + CABLE_ABOVE_ROAD_M;
            let x = t.half_width_at(c, y) - CABLE_GAP_M - CABLE_RADIUS_M;
            v.push((PointKind::Cable, circle([x, y], CABLE_RADIUS_M)));
        }
        if self.lamps && c.rem_euclid(LAMP_EVERY_M) < LAMP_LENGTH_M {
            let top = t.cast(table, c, [LAMP_X_M, 0.0], [0.0, 1.0]).map_or(0.0, |h| h.point[1]) - LAMP_DROP_M;
            let (x0, x1, y0) = (LAMP_X_M - 0.5 * LAMP_WIDTH_M, LAMP_X_M + 0.5 * LAMP_WIDTH_M, top - LAMP_HEIGHT_M);
            let mut ch = Chain::default();
            ch.push(Seg::Line { p0: [x0, y0], p1: [x1, y0] });
            ch.line_to([x1, top]);
            ch.line_to([x0, top]);
            ch.line_to([x0, y0]);
            v.push((PointKind::Lamp, ch));
        }
        v
    }
}

/// The ground beyond the portal, left to right: slopes rising at 35 deg
/// from the edges of a level strip at road level.
pub fn terrain(t: &TrueTunnel) -> Chain {
    let (w, r, y) = (GROUND_HALF_WIDTH_M, SLOPE_RUN_M, t.road_y_m);
    let top = y + r * SLOPE_RAD.tan();
    let mut ch = Chain::default();
    ch.push(Seg::Line { p0: [-(w + r), top], p1: [-w, y] });
    ch.line_to([w, y]);
    ch.line_to([w + r, top]);
    ch
}

/// The road between the walls at chainage `c`, as a line.
pub fn road(t: &TrueTunnel, c: f64) -> Chain {
    let y = t.road_y_m;
    let (xl, xr) = (t.half_width_at_left(c, y), t.half_width_at(c, y));
    let mut ch = Chain::default();
    ch.push(Seg::Line { p0: [-xl, y], p1: [xr, y] });
    ch
}
