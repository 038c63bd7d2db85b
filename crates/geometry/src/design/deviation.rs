//! Deviation of a measured lining from its placed design: per point the
//! signed distance from the design lining (over-break positive: the
//! measured lining lies outside the design), the over- and under-break
//! areas between the two curves, and the worst points.
//!
//! # Algorithm
//! Each measured point is projected onto the design lining (its closest
//! point; an open template's chord is not lining): its deviation is the
//! signed distance, its arc the foot's arc coordinate. The area between the
//! curves is integrated along the design's arc: with the measured curve as
//! the normal offset `d(s)` of the design, the area between them is
//! `integral (d + kappa d^2 / 2) ds` (`kappa` the design's curvature: an
//! offset outward of a convex arc of radius `R` sweeps the annulus
//! `((R + d)^2 - R^2) / 2` per radian), split into its positive (over-break)
//! and negative (under-break) parts. The points are sorted by arc and the
//! integrand taken as linear between consecutive points (split where `d`
//! changes sign); pairs further apart than `max_gap_m` of arc (a hole in the
//! data) are left out, and `covered_arc_m` says over how much arc the areas
//! are. Pass the measured lining curve (ordered and dense, e.g. a point
//! every 2 cm) or the section's lining points; the order does not matter.

use super::DesignProfile;
use crate::profile::Profile;
use crate::{GeometryError, P2};
use serde::{Deserialize, Serialize};

/// Parameters of [`deviation`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DeviationParams {
    /// consecutive points (by arc) further apart than this are a hole,
    /// not integrated (m of design arc; default 0.5)
    pub max_gap_m: f64,
    /// deviations within `+/- on_design_band_m` count as on the design in
    /// the areas (m; default 0: every deviation counts). The noise of a
    /// lining about its design (+/- 2 mm) integrated over 20 m of arc is
    /// 0.01 m^2 of "over-break" and as much "under-break": pass the
    /// placement's inlier band ([`super::Placement::scale_m`] times its
    /// `inlier_sigmas`) so that the areas are the breaks'. The points'
    /// deviations and the worst point are not affected.
    #[serde(default)]
    pub on_design_band_m: f64,
}

impl Default for DeviationParams {
    fn default() -> Self {
        DeviationParams { max_gap_m: 0.5, on_design_band_m: 0.0 }
    }
}

/// The deviation of one point.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PointDeviation {
    /// arc coordinate of the point's foot on the design (m)
    pub arc_m: f64,
    /// signed distance from the design lining (m, over-break positive)
    pub deviation_m: f64,
}

/// The deviation of a measured lining from its design (see the module docs).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Deviation {
    /// per point, in the order given
    pub per_point: Vec<PointDeviation>,
    /// area between the curves where the lining is outside the design (m^2)
    pub over_break_area_m2: f64,
    /// area between the curves where the lining is inside the design (m^2, positive)
    pub under_break_area_m2: f64,
    /// design arc over which the areas are integrated (m)
    pub covered_arc_m: f64,
    /// the point of largest |deviation|
    pub worst: PointDeviation,
    /// the point of largest over-break, if any point is outside
    pub max_over_break: Option<PointDeviation>,
    /// the point of largest under-break, if any point is inside
    pub max_under_break: Option<PointDeviation>,
}

/// The deviation of `lining_points_m` (section frame, m) from `placed`.
///
/// # Errors
/// A non-finite point, fewer than 2 points, or a non-positive `max_gap_m`.
pub fn deviation(
    placed: &DesignProfile,
    lining_points_m: &[P2],
    params: &DeviationParams,
) -> Result<Deviation, GeometryError> {
    if let Some(i) = lining_points_m.iter().position(|p| !(p[0].is_finite() && p[1].is_finite())) {
        return Err(GeometryError::NonFinite { index: i });
    }
    if lining_points_m.len() < 2 {
        return Err(GeometryError::TooFewPoints { n: lining_points_m.len(), min: 2 });
    }
    if !(params.on_design_band_m >= 0.0 && params.on_design_band_m.is_finite()) {
        return Err(GeometryError::InvalidParameter {
            name: "on_design_band_m",
            value: params.on_design_band_m,
            expected: "a band of zero or more metres",
        });
    }
    if !(params.max_gap_m > 0.0) {
        return Err(GeometryError::InvalidParameter {
            name: "max_gap_m",
            value: params.max_gap_m,
            expected: "a positive arc length (m)",
        });
    }
    let per_point: Vec<PointDeviation> = lining_points_m
        .iter()
        .filter_map(|&p| {
            let (d, f) = placed.lining_foot(p)?;
            Some(PointDeviation { arc_m: placed.arc_of_foot(&f), deviation_m: d })
        })
        .collect();
    let mut sorted = per_point.clone();
    sorted.sort_by(|a, b| a.arc_m.total_cmp(&b.arc_m));
    let per = placed.perimeter_m();
    let mut pairs: Vec<(PointDeviation, PointDeviation, f64)> =
        sorted.windows(2).map(|w| (w[0], w[1], w[1].arc_m - w[0].arc_m)).collect();
    if placed.is_closed() {
        // the pair across the arc origin
        if let (Some(&first), Some(&last)) = (sorted.first(), sorted.last()) {
            pairs.push((last, first, first.arc_m + per - last.arc_m));
        }
    }
    let (mut over, mut under, mut covered) = (0.0, 0.0, 0.0);
    for (a, b, ds) in pairs {
        if ds > params.max_gap_m || ds <= 0.0 {
            continue;
        }
        covered += ds;
        let kappa = placed.curvature_at((a.arc_m + 0.5 * ds).rem_euclid(per));
        let band = params.on_design_band_m;
        let f = |d: f64| if d.abs() <= band { 0.0 } else { d + 0.5 * kappa * d * d };
        let (fa, fb) = (f(a.deviation_m), f(b.deviation_m));
        if fa * fb >= 0.0 {
            let area = 0.5 * (fa + fb) * ds;
            if fa + fb >= 0.0 {
                over += area;
            } else {
                under -= area;
            }
        } else {
            // split where the deviation changes sign
            let t = fa / (fa - fb);
            let (part_a, part_b) = (0.5 * fa * t * ds, 0.5 * fb * (1.0 - t) * ds);
            for part in [part_a, part_b] {
                if part >= 0.0 {
                    over += part;
                } else {
                    under -= part;
                }
            }
        }
    }
    let by = |key: fn(&PointDeviation) -> f64| per_point.iter().copied().max_by(|a, b| key(a).total_cmp(&key(b)));
    let worst = by(|p| p.deviation_m.abs()).ok_or(GeometryError::TooFewPoints { n: 0, min: 2 })?;
    Ok(Deviation {
        over_break_area_m2: over,
        under_break_area_m2: under,
        covered_arc_m: covered,
        worst,
        max_over_break: by(|p| p.deviation_m).filter(|p| p.deviation_m > 0.0),
        max_under_break: by(|p| -p.deviation_m).filter(|p| p.deviation_m < 0.0),
        per_point,
    })
}
