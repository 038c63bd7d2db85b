//! The common design shapes from their design parameters: the horseshoe and
//! the 3- and 5-centre polycentric arches, symmetric about the design axis,
//! each with an invert arc (closed) or without (open).
//!
//! # Geometry
//! All three are one chain of tangent arcs: the crown arc of radius `R1`
//! about the design axis `(0, 0)` between the polar angles `j1` and
//! `180 deg - j1`; below each junction the next arc (radius `R2`, then `R3`)
//! is tangent to the one above, so its centre lies on the line from the
//! junction through the centre above, at `c_next = c + (R - R_next) (cos j,
//! sin j)`; the lowest (wall) arc ends at the feet, at the height
//! `foot_y_m`. The invert, when given, is an arc of radius `invert_radius_m`
//! through both feet sagging below them (centre on the axis above the feet);
//! it meets the walls in a kink, reported by [`DesignProfile::joints`].
//! - [`horseshoe`]: a semicircular crown (`j1 = 0`) and walls of
//!   `wall_radius_m` tangent at the springing, continuing below it (wider
//!   than the crown's radius, they draw the walls in toward the feet).
//! - [`polycentric3`]: crown and side arcs meeting at `junction_deg`.
//! - [`polycentric5`]: crown, haunch and wall arcs meeting at
//!   `crown_junction_deg` and `wall_junction_deg`.

use super::{DesignProfile, DesignTemplate, Element};
use crate::{GeometryError, P2};
use serde::{Deserialize, Serialize};
use std::f64::consts::{FRAC_PI_2, PI};

/// Design parameters of a horseshoe (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct HorseshoeParams {
    /// radius of the semicircular crown about the design axis (m)
    pub crown_radius_m: f64,
    /// radius of the walls, tangent to the crown at the springing (m)
    pub wall_radius_m: f64,
    /// height of the feet, below the design axis (m, negative)
    pub foot_y_m: f64,
    /// radius of the invert arc through the feet; `None`: open (no invert)
    pub invert_radius_m: Option<f64>,
}

/// Design parameters of a 3-centre polycentric arch (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Polycentric3Params {
    /// radius of the crown arc about the design axis (m)
    pub crown_radius_m: f64,
    /// radius of the side arcs (m)
    pub side_radius_m: f64,
    /// polar angle of the crown-to-side junctions above the horizontal (deg, in (-90, 90))
    pub junction_deg: f64,
    /// height of the feet (m), below the junctions
    pub foot_y_m: f64,
    /// radius of the invert arc through the feet; `None`: open (no invert)
    pub invert_radius_m: Option<f64>,
}

/// Design parameters of a 5-centre polycentric arch (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Polycentric5Params {
    /// radius of the crown arc about the design axis (m)
    pub crown_radius_m: f64,
    /// radius of the haunch arcs (m)
    pub haunch_radius_m: f64,
    /// radius of the wall arcs (m)
    pub wall_radius_m: f64,
    /// polar angle of the crown-to-haunch junctions (deg, in (-90, 90))
    pub crown_junction_deg: f64,
    /// polar angle of the haunch-to-wall junctions (deg, below `crown_junction_deg`)
    pub wall_junction_deg: f64,
    /// height of the feet (m), below the wall junctions
    pub foot_y_m: f64,
    /// radius of the invert arc through the feet; `None`: open (no invert)
    pub invert_radius_m: Option<f64>,
}

/// A horseshoe template (crown semicircle, walls, optional invert).
///
/// # Errors
/// A non-positive or non-finite radius, feet the walls cannot reach, an
/// invert radius smaller than the half-width at the feet.
pub fn horseshoe(p: &HorseshoeParams) -> Result<DesignProfile, GeometryError> {
    arch(&[p.crown_radius_m, p.wall_radius_m], &[0.0], p.foot_y_m, p.invert_radius_m)
}

/// A 3-centre polycentric template.
///
/// # Errors
/// As [`horseshoe`], and a junction angle outside (-90, 90) degrees.
pub fn polycentric3(p: &Polycentric3Params) -> Result<DesignProfile, GeometryError> {
    check_angle("junction_deg", p.junction_deg, 90.0)?;
    arch(&[p.crown_radius_m, p.side_radius_m], &[p.junction_deg.to_radians()], p.foot_y_m, p.invert_radius_m)
}

/// A 5-centre polycentric template.
///
/// # Errors
/// As [`polycentric3`], and a wall junction not below the crown junction.
pub fn polycentric5(p: &Polycentric5Params) -> Result<DesignProfile, GeometryError> {
    check_angle("crown_junction_deg", p.crown_junction_deg, 90.0)?;
    check_angle("wall_junction_deg", p.wall_junction_deg, p.crown_junction_deg)?;
    arch(
        &[p.crown_radius_m, p.haunch_radius_m, p.wall_radius_m],
        &[p.crown_junction_deg.to_radians(), p.wall_junction_deg.to_radians()],
        p.foot_y_m,
        p.invert_radius_m,
    )
}

fn check_angle(name: &'static str, v: f64, below_deg: f64) -> Result<(), GeometryError> {
    if v.is_finite() && v > -90.0 && v < below_deg && v < 90.0 {
        Ok(())
    } else {
        Err(GeometryError::InvalidParameter {
            name,
            value: v,
            expected: "a junction angle above -90 deg, below 90 deg and below the junction above it",
        })
    }
}

fn positive(name: &'static str, v: f64) -> Result<f64, GeometryError> {
    if v > 0.0 && v.is_finite() {
        Ok(v)
    } else {
        Err(GeometryError::InvalidParameter { name, value: v, expected: "a positive, finite radius (m)" })
    }
}

/// The symmetric chain of tangent arcs of the module docs: `radii` from the
/// crown down, `junctions` (rad, decreasing) between them.
fn arch(radii: &[f64], junctions: &[f64], foot_y_m: f64, invert: Option<f64>) -> Result<DesignProfile, GeometryError> {
    for &r in radii {
        positive("radius_m", r)?;
    }
    if !foot_y_m.is_finite() {
        return Err(GeometryError::InvalidParameter { name: "foot_y_m", value: foot_y_m, expected: "a finite height" });
    }
    // centres of the right-hand arcs, crown first
    let mut centres: Vec<P2> = vec![[0.0, 0.0]];
    for (k, &j) in junctions.iter().enumerate() {
        let (c, d) = (centres[k], radii[k] - radii[k + 1]);
        centres.push([c[0] + d * j.cos(), c[1] + d * j.sin()]);
    }
    let (cw, rw) = (centres[radii.len() - 1], radii[radii.len() - 1]);
    let j_low = junctions[junctions.len() - 1];
    let v = (foot_y_m - cw[1]) / rw;
    let foot_angle = if v.abs() <= 1.0 { v.asin() } else { f64::NAN };
    let foot_x = cw[0] + rw * foot_angle.cos();
    let junction_y = cw[1] + rw * j_low.sin();
    if !(foot_angle >= -FRAC_PI_2 && foot_y_m < junction_y - 1e-6 && foot_x > 1e-3) {
        return Err(GeometryError::InvalidParameter {
            name: "foot_y_m",
            value: foot_y_m,
            expected: "feet the walls reach: below the lowest junction, not below the wall arc's bottom, \
                       right of the axis",
        });
    }
    let arc = |c: P2, r: f64, from: f64, to: f64| Element::Arc {
        centre_m: c,
        radius_m: r,
        from_deg: from.to_degrees(),
        to_deg: to.to_degrees(),
    };
    // right side upward (wall first), the crown, the left side downward
    let mut lower: Vec<f64> = junctions.to_vec();
    lower.push(foot_angle);
    let mut element = Vec::new();
    for k in (1..radii.len()).rev() {
        element.push(arc(centres[k], radii[k], lower[k], junctions[k - 1]));
    }
    element.push(arc([0.0, 0.0], radii[0], junctions[0], PI - junctions[0]));
    for k in 1..radii.len() {
        element.push(arc([-centres[k][0], centres[k][1]], radii[k], PI - junctions[k - 1], PI - lower[k]));
    }
    if let Some(ri) = invert {
        positive("invert_radius_m", ri)?;
        if ri <= foot_x {
            return Err(GeometryError::InvalidParameter {
                name: "invert_radius_m",
                value: ri,
                expected: "an invert radius larger than the half-width at the feet",
            });
        }
        let cy = foot_y_m + (ri * ri - foot_x * foot_x).sqrt();
        let right = (foot_y_m - cy).atan2(foot_x);
        element.push(arc([0.0, cy], ri, -PI - right, right));
    }
    DesignProfile::new(DesignTemplate { closed: invert.is_some(), element })
}
