//! Placement of a design template on the measured points of one section:
//! the offset (and optionally the rotation) that fits the lining best.
//!
//! # Why translation only by default
//! Design sections are set out on the tunnel axis, upright: the template's
//! rotation is known (zero in the section frame) and only where the axis
//! really lies is measured. A free rotation would absorb a real asymmetric
//! deformation of the lining into the placement and hide it from the
//! deviation; `PlaceParams::rotation` allows it for surveys whose section
//! frame is not levelled.
//!
//! # Algorithm
//! Robust orthogonal-distance fit of the rigid placement: iteratively
//! reweighted least squares with Tukey's biweight on the signed distances of
//! the points from the lining (the chord of an open template excluded), the
//! scale re-estimated each round by the MAD of the residuals near the
//! lining (floored at `min_scale_m`), one damped Gauss-Newton step per round
//! ([`crate::lsq`], accepted when it lowers the weighted cost) — the scheme
//! of [`crate::robust`] with the placement's two or three parameters. The
//! derivatives are closed-form: moving the curve by `dt` changes a signed
//! distance by `-n . dt`, turning it by `dphi` about the design axis `o` by
//! `-n . perp(q - o) dphi` (`q` the foot, `n` its outward normal). Points
//! far inside (cables, catenary, vehicles) and far outside get zero weight,
//! so they do not pull the design; neither do real over- and under-breaks
//! deeper than a few scale units, which is what [`super::deviation`] is
//! then to measure. Shallow ones (within a few scale units, e.g. the long
//! flanks of a gentle under-break) do count: in the tests, +80 mm and -30 mm
//! breaks with sharp (0.2 m) ramps move the placement by 0.07 mm, the same
//! with raised-cosine flanks 1-1.5 m long by 1.2 mm.
//!
//! Start: the template's current placement moved so that the centre of the
//! points' box (0.5 % and 99.5 % percentiles in x) is over the template's,
//! and the points' top (99.5 % in y) at the template's crown — the crown is
//! the part of a section that is nearly always measured, where the invert is
//! often under the track bed.
//!
//! Reference: P. J. Huber, "Robust Statistics", Wiley 1981; the biweight:
//! A. E. Beaton, J. W. Tukey, Technometrics 16 (1974) 147-185,
//! doi:10.1080/00401706.1974.10489171.

use super::DesignProfile;
use crate::lsq::{self, Damping};
use crate::profile::Profile;
use crate::{linalg, stats, GeometryError, P2};
use serde::{Deserialize, Serialize};

/// Parameters of [`place`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PlaceParams {
    /// fit the rotation as well as the offset (default `false`: see the module docs)
    pub rotation: bool,
    /// Tukey biweight constant in scale units (default 4.685)
    pub tukey_c: f64,
    /// floor of the residual scale, the sensor's best noise (default 1 mm)
    pub min_scale_m: f64,
    /// inliers (for `rms_m`) are within this many scale units (default 3)
    pub inlier_sigmas: f64,
    /// fewest points, and fewest inliers, accepted (default 20)
    pub min_points: usize,
    /// most reweighting rounds, one damped Gauss-Newton step each (default 200)
    pub max_rounds: usize,
}

impl Default for PlaceParams {
    fn default() -> Self {
        PlaceParams {
            rotation: false,
            tukey_c: 4.685,
            min_scale_m: 1e-3,
            inlier_sigmas: 3.0,
            min_points: 20,
            max_rounds: 200,
        }
    }
}

/// The best placement of a template on a section's points.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Placement {
    /// where the design axis lies in the section frame (m)
    pub offset_m: P2,
    /// the template's rotation (rad, counter-clockwise; 0 unless fitted)
    pub rotation_rad: f64,
    /// standard deviations of `offset_m` (m), from the inliers' rms and the
    /// placement's normal equations
    pub std_offset_m: P2,
    /// standard deviation of `rotation_rad` (rad; 0 when the rotation is not fitted)
    pub std_rotation_rad: f64,
    /// rms distance of the inliers from the placed lining (m)
    pub rms_m: f64,
    /// the robust residual scale at the end (m)
    pub scale_m: f64,
    /// points given
    pub n_points: usize,
    /// points within `inlier_sigmas` scale units of the lining
    pub n_inliers: usize,
    /// reweighting rounds done
    pub rounds: usize,
    /// the placed template
    pub profile: DesignProfile,
}

/// Place `template` on `points_m` (section frame, m): see the module docs.
///
/// # Errors
/// A non-finite point, fewer points or inliers than `min_points`, a fit
/// still moving after `max_rounds`, or inliers that do not fix the
/// placement (e.g. a free rotation of a circular template).
pub fn place(template: &DesignProfile, points_m: &[P2], params: &PlaceParams) -> Result<Placement, GeometryError> {
    if let Some(i) = points_m.iter().position(|p| !(p[0].is_finite() && p[1].is_finite())) {
        return Err(GeometryError::NonFinite { index: i });
    }
    let min = params.min_points.max(3);
    if points_m.len() < min {
        return Err(GeometryError::TooFewPoints { n: points_m.len(), min });
    }
    let xs: Vec<f64> = points_m.iter().map(|p| p[0]).collect();
    let ys: Vec<f64> = points_m.iter().map(|p| p[1]).collect();
    let pct = |v: &[f64], q: f64| stats::percentile(v, q).unwrap_or(0.0);
    let [[xl, xh], [yl, yh]] = template.bounding_box();
    let o = template.offset_m();
    let start = [
        o[0] + 0.5 * (pct(&xs, 0.5) + pct(&xs, 99.5)) - 0.5 * (xl + xh),
        o[1] + pct(&ys, 99.5) - yh,
        template.rotation_rad(),
    ];
    // the lever of a rotation step at the lining, for the step size
    let reach_m = (xh - xl).max(yh - yl);
    let mut q = start;
    let mut profile = template.placed_unchecked([q[0], q[1]], q[2]);
    let mut ev = evaluate(&profile, points_m, false);
    let mut scale = stats::mad_sigma(&ev.residuals).unwrap_or(1.0).max(params.min_scale_m);
    let mut rounds = 0;
    // the offset first; a free rotation only from the converged offset and
    // scale (turned from the crude start while the scale is still wide, the
    // template swung onto half-weighted breaks: 38 mrad on the design twin)
    let passes: &[bool] = if params.rotation { &[false, true] } else { &[false] };
    for &rotation in passes {
        ev = evaluate(&profile, points_m, rotation);
        let mut damping = Damping::default();
        for round in 1..=params.max_rounds {
            rounds += 1;
            if round > 1 || rotation {
                let c = params.tukey_c * scale;
                let near: Vec<f64> = ev.residuals.iter().copied().filter(|r| r.abs() < c).collect();
                if near.len() < min {
                    return Err(GeometryError::TooFewPoints { n: near.len(), min });
                }
                scale = stats::mad_sigma(&near).unwrap_or(scale).max(params.min_scale_m);
            }
            let c = params.tukey_c * scale;
            let weights: Vec<f64> = ev
                .residuals
                .iter()
                .map(|r| {
                    let u = r / c;
                    if u.abs() < 1.0 {
                        (1.0 - u * u).powi(2)
                    } else {
                        0.0
                    }
                })
                .collect();
            let (jtj, jtr, cost) = normal_equations(&ev, &weights);
            let step = lsq::try_steps(&jtj, &jtr, &mut damping, 1e10, |dq| {
                let cand = [q[0] + dq[0], q[1] + dq[1], q[2] + dq[2]];
                let p = template.placed_unchecked([cand[0], cand[1]], cand[2]);
                let e = evaluate(&p, points_m, rotation);
                let c_new: f64 = e.residuals.iter().zip(&weights).map(|(r, w)| w * r * r).sum();
                (c_new <= cost).then_some((cand, p, e, dq[0].hypot(dq[1]) + dq[2].abs() * reach_m))
            });
            match step {
                None => break,
                Some((cand, p, e, moved)) => {
                    q = cand;
                    profile = p;
                    ev = e;
                    if moved < 1e-7 && round > 2 {
                        break;
                    }
                    if round == params.max_rounds {
                        return Err(GeometryError::NoConvergence {
                            iterations: rounds,
                            reason: format!("the design placement still moves by {moved:.2e} m"),
                        });
                    }
                }
            }
        }
    }
    let cut = params.inlier_sigmas * scale;
    let inliers: Vec<f64> = ev.residuals.iter().copied().filter(|r| r.abs() <= cut).collect();
    if inliers.len() < min {
        return Err(GeometryError::TooFewPoints { n: inliers.len(), min });
    }
    let rms_m = (inliers.iter().map(|r| r * r).sum::<f64>() / inliers.len() as f64).sqrt();
    // standard deviations: rms^2 (J^T J)^-1 over the inliers
    let hard: Vec<f64> = ev.residuals.iter().map(|r| if r.abs() <= cut { 1.0 } else { 0.0 }).collect();
    let (jtj, _, _) = normal_equations(&ev, &hard);
    // the rms lever of a rotation at the lining: nil for a template concentric with its axis
    let rotation_seen = (jtj[2][2] / inliers.len() as f64).sqrt() > 1e-6 * reach_m;
    let std = if params.rotation && !rotation_seen {
        None
    } else if params.rotation {
        linalg::inverse_spd(&jtj).map(|c| [c[0][0].sqrt(), c[1][1].sqrt(), c[2][2].sqrt()])
    } else {
        linalg::inverse_spd(&[[jtj[0][0], jtj[0][1]], [jtj[1][0], jtj[1][1]]])
            .map(|c| [c[0][0].sqrt(), c[1][1].sqrt(), 0.0])
    }
    .ok_or_else(|| GeometryError::Degenerate {
        reason: "the lining points do not fix the design's placement (a free rotation of a template \
                 concentric with its axis?)"
            .into(),
    })?;
    Ok(Placement {
        offset_m: [q[0], q[1]],
        rotation_rad: q[2],
        std_offset_m: [rms_m * std[0], rms_m * std[1]],
        std_rotation_rad: rms_m * std[2],
        rms_m,
        scale_m: scale,
        n_points: points_m.len(),
        n_inliers: inliers.len(),
        rounds,
        profile,
    })
}

/// Residuals and their derivatives by (offset x, offset y, rotation).
struct Evaluation {
    residuals: Vec<f64>,
    jacobian: Vec<[f64; 3]>,
}

fn evaluate(profile: &DesignProfile, points: &[P2], rotation: bool) -> Evaluation {
    let o = profile.offset_m();
    let mut residuals = Vec::with_capacity(points.len());
    let mut jacobian = Vec::with_capacity(points.len());
    for &p in points {
        let Some((r, f)) = profile.lining_foot(p) else {
            continue;
        };
        let n = f.normal;
        let lever = [-(f.point[1] - o[1]), f.point[0] - o[0]];
        let d_rot = if rotation { -(n[0] * lever[0] + n[1] * lever[1]) } else { 0.0 };
        residuals.push(r);
        jacobian.push([-n[0], -n[1], d_rot]);
    }
    Evaluation { residuals, jacobian }
}

fn normal_equations(ev: &Evaluation, weights: &[f64]) -> ([[f64; 3]; 3], [f64; 3], f64) {
    let (mut jtj, mut jtr, mut cost) = ([[0.0; 3]; 3], [0.0; 3], 0.0);
    for ((j, r), w) in ev.jacobian.iter().zip(&ev.residuals).zip(weights) {
        cost += w * r * r;
        for a in 0..3 {
            jtr[a] += w * j[a] * r;
            for b in 0..3 {
                jtj[a][b] += w * j[a] * j[b];
            }
        }
    }
    (jtj, jtr, cost)
}
