//! The global stage that cannot miss the basin: every control triple
//! (up to 20, widest first) resected in closed form ([`crate::resection`]),
//! each refined by Levenberg-Marquardt; when no resection reaches the noise
//! level, a deterministic grid of positions inside the profile (with the
//! best axis angle for each in closed form) supplies more starts.

use super::problem::Problem;
use super::CalibrationParams;
use crate::model::{Intrinsics, SensorPose};
use crate::resection::resect;
use tunnelrecon_geometry::Profile;

/// The best pose inside the profile and its fitness (control RMSE, m), if any.
pub(super) fn global_start(
    prob: &Problem<'_>,
    cam: &Intrinsics,
    params: &CalibrationParams,
) -> Option<(f64, SensorPose)> {
    let (profile, controls) = (prob.profile, &prob.controls);
    let mut cands: Vec<SensorPose> = Vec::new();
    let n = controls.len();
    let mut triples = Vec::new();
    for a in 0..n {
        for b in a + 1..n {
            for c in b + 1..n {
                triples.push((a, b, c));
            }
        }
    }
    // well-spread triples first
    triples.sort_by(|x, y| {
        let spread = |t: &(usize, usize, usize)| {
            let ps = [controls[t.0].pixel, controls[t.1].pixel, controls[t.2].pixel];
            ps.iter().cloned().fold(f64::NEG_INFINITY, f64::max) - ps.iter().cloned().fold(f64::INFINITY, f64::min)
        };
        spread(y).total_cmp(&spread(x))
    });
    for &(a, b, c) in triples.iter().take(20) {
        let (ta, tb, tc) = (controls[a], controls[b], controls[c]);
        let th = 0.0;
        let pz = SensorPose { x_s_m: 0.0, y_s_m: 0.0, theta_rad: th };
        if let Some(p) = resect(
            ta.target_in_sensor,
            tb.target_in_sensor,
            tc.target_in_sensor,
            cam.beta(&pz, ta.pixel),
            cam.beta(&pz, tb.pixel),
            cam.beta(&pz, tc.pixel),
        ) {
            if p[0].is_finite() && p[1].is_finite() {
                cands.push(SensorPose { x_s_m: p[0], y_s_m: p[1], theta_rad: prob.theta_for(p[0], p[1]) });
            }
        }
    }
    // local stage from every resection; the grid joins when no resection
    // reaches the noise level (a resection on the danger circle, outliers)
    let mut best: Option<(f64, SensorPose)> = None;
    let local = |cands: Vec<SensorPose>, best: &mut Option<(f64, SensorPose)>| {
        for c in cands {
            let p = prob.lm(c);
            let f = prob.fitness(&p);
            if profile.signed_distance_m([p.x_s_m, p.y_s_m]) < 0.0 && best.as_ref().is_none_or(|b| f < b.0) {
                *best = Some((f, p));
            }
        }
    };
    local(cands, &mut best);
    let noise = 3.0 * params.target_sigma_m.hypot(params.target_sigma_m) + 0.005;
    if best.as_ref().is_none_or(|b| b.0 > noise) {
        let bx = params.bounds.unwrap_or_else(|| profile_box(profile, params.min_clearance_m));
        let g = params.grid.max(2);
        let mut scored: Vec<(f64, SensorPose)> = Vec::new();
        for ix in 0..g {
            for iy in 0..g {
                let x = bx[0][0] + (bx[0][1] - bx[0][0]) * (ix as f64 + 0.5) / g as f64;
                let y = bx[1][0] + (bx[1][1] - bx[1][0]) * (iy as f64 + 0.5) / g as f64;
                if profile.signed_distance_m([x, y]) > -params.min_clearance_m {
                    continue;
                }
                let p = SensorPose { x_s_m: x, y_s_m: y, theta_rad: prob.theta_for(x, y) };
                scored.push((prob.fitness(&p), p));
            }
        }
        scored.sort_by(|a, b| a.0.total_cmp(&b.0));
        local(scored.iter().take(4).map(|s| s.1).collect(), &mut best);
    }
    best
}

/// Bounding box of the profile (sampled), shrunk by the clearance.
fn profile_box(profile: &dyn Profile, clearance: f64) -> [[f64; 2]; 2] {
    let (mut xl, mut xh, mut yl, mut yh) = (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
    for k in 0..360 {
        let a = (k as f64).to_radians();
        if let Some(s) = profile.ray_param([0.0, 0.0], [a.cos(), a.sin()]) {
            let (x, y) = (s * a.cos(), s * a.sin());
            xl = xl.min(x);
            xh = xh.max(x);
            yl = yl.min(y);
            yh = yh.max(y);
        }
    }
    [[xl + clearance, xh - clearance], [yl + clearance, yh - clearance]]
}
