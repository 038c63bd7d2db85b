//! Sensor calibration from a few targets (the paper's section 2.2 and 4.2,
//! done exactly and in milliseconds).
//!
//! Unknowns: the sensor position `(x_s, y_s)` and optical-axis angle
//! `theta` in the section (relative to the block's representative ellipse
//! centre, as the paper's Table 2), and the along-track start `c0` (and the
//! step, when the targets spread far enough along the track).
//!
//! # Objective
//! The paper's fitness: the RMSE, over the control targets, of the distance
//! between each target's section position `(x_T, y_T)` and the point where
//! its pixel's ray meets the profile.
//!
//! # Algorithm
//! 1. **Global stage** that cannot miss the basin: every control triple
//!    (up to 20, widest first) is resected in closed form
//!    ([`crate::resection`]): with known intrinsics three rays fix the
//!    sensor with no search. When no resection reaches the noise level (a
//!    triple near the danger circle, a bad target), a deterministic grid of
//!    positions inside the profile (with the best axis angle for each in
//!    closed form) supplies more starts.
//! 2. **Levenberg-Marquardt** on the 2D residuals (hit point minus target),
//!    with the analytic Jacobian of the ray-profile hits.
//! 3. **Uncertainty**: the covariance of the least-squares estimate under the
//!    a-priori errors of the data, `(J^T J)^-1 J^T S J (J^T J)^-1` with `S`
//!    per target `s_T^2 I + s_px^2 g g^T` (target coordinates with `s_T`,
//!    the pixel pick with `s_px`, `g` the hit point's motion per pixel). It
//!    does not shrink to zero when three controls fit exactly, as a
//!    residual-based estimate would.
//! 4. Along track, `c(k) = c0 + step k` by least squares on the targets'
//!    chainages.
//!
//! The pose itself is weakly determined by targets on one wall seen from a
//! few metres (a shift of the sensor and a turn of its axis nearly cancel);
//! mapping accuracy — read it on check targets — is what matters.

use crate::model::{pixel_on_profile, AngleModel, Intrinsics, Pose};
use crate::resection::resect;
use crate::CameraError;
use serde::Serialize;
use std::time::Instant;
use tunnelrecon_geometry::linalg::inverse3;
use tunnelrecon_geometry::lsq::{try_steps, Damping};
use tunnelrecon_geometry::{Profile, P2};

/// Whether a target calibrates or checks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum TargetRole {
    /// used by the calibration
    Control,
    /// held out: its residual is the accuracy a user should read
    Check,
}

/// A target: its pixel in the image and its position in the block frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Target {
    /// id
    pub id: String,
    /// image row = sensor pixel `i` (fractional)
    pub pixel: f64,
    /// image column = scan line `k` (fractional)
    pub line: f64,
    /// section position relative to the representative ellipse centre (m)
    pub section: P2,
    /// chainage (m)
    pub chainage_m: f64,
    /// role
    pub role: TargetRole,
}

/// Parameters of [`calibrate`].
#[derive(Debug, Clone)]
pub struct CalibrationParams {
    /// a-priori error of target coordinates, per axis (default 0.003 m)
    pub target_sigma_m: f64,
    /// a-priori pick error of target pixels (default 0.5 px)
    pub pick_sigma_px: f64,
    /// the sensor stays at least this far inside the lining (default 0.3 m)
    pub min_clearance_m: f64,
    /// optional box for the sensor: `[[x_min, x_max], [y_min, y_max]]` (m)
    pub bounds: Option<[[f64; 2]; 2]>,
    /// a target further than this from the profile is an error (default 0.15 m)
    pub max_target_offset_m: f64,
    /// a control residual above this after calibration is an error (default 0.05 m)
    pub max_residual_m: f64,
    /// grid of the global stage, per axis (default 24)
    pub grid: usize,
    /// scan lines of the image (for the along-track checks)
    pub lines: u32,
    /// along-track start value (survey.toml `chainage_start_m`)
    pub chainage_start_m: f64,
    /// along-track step value (survey.toml `line_step_m`)
    pub line_step_m: f64,
    /// estimate the step when the targets spread over at least this
    /// fraction of the lines (default 0.25; 2.0 never estimates)
    pub step_min_spread: f64,
    /// also compute the diagnostics: leave-one-out RMSE and the linear
    /// model's gap (default true)
    pub diagnostics: bool,
}

impl Default for CalibrationParams {
    fn default() -> Self {
        CalibrationParams {
            target_sigma_m: 0.003,
            pick_sigma_px: 0.5,
            min_clearance_m: 0.3,
            bounds: None,
            max_target_offset_m: 0.15,
            max_residual_m: 0.05,
            grid: 24,
            lines: 0,
            chainage_start_m: 0.0,
            line_step_m: 0.001,
            step_min_spread: 0.25,
            diagnostics: true,
        }
    }
}

/// One target's residual.
#[derive(Debug, Clone, Serialize)]
pub struct Residual {
    /// target id
    pub id: String,
    /// role
    pub role: TargetRole,
    /// distance between the target and its pixel's ray on the profile (m)
    pub residual_m: f64,
    /// along-track residual: target chainage minus c0 + step k (m)
    pub along_track_m: f64,
    /// where the ray meets the profile (section, m)
    pub hit: P2,
    /// the target's section position (m)
    pub target: P2,
}

/// Standard deviations of the calibrated parameters.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct PoseStd {
    /// of x_s (m)
    pub x_s_m: f64,
    /// of y_s (m)
    pub y_s_m: f64,
    /// of theta (deg)
    pub theta_deg: f64,
    /// of c0 (m)
    pub chainage_start_m: f64,
    /// of the step (m), 0 when not estimated
    pub line_step_m: f64,
}

/// The calibration of one image.
#[derive(Debug, Clone, Serialize)]
pub struct CalibrationResult {
    /// the pose
    pub pose: Pose,
    /// the camera (as used)
    pub camera: Intrinsics,
    /// along-track start (m)
    pub chainage_start_m: f64,
    /// along-track step (m)
    pub line_step_m: f64,
    /// whether the step was estimated (else survey.toml's)
    pub step_estimated: bool,
    /// control RMSE: the paper's fitness (m)
    pub rmse_m: f64,
    /// check-target RMSE (m), if any
    pub check_rmse_m: Option<f64>,
    /// leave-one-out RMSE of the controls (m), with more controls than unknowns
    pub loo_rmse_m: Option<f64>,
    /// every target's residual
    pub residuals: Vec<Residual>,
    /// standard deviations
    pub std: PoseStd,
    /// warnings for the user
    pub warnings: Vec<String>,
    /// fitness evaluations
    pub evaluations: usize,
    /// wall time (ms)
    pub time_ms: f64,
    /// the largest distance on the lining between the pinhole mapping and
    /// the paper's linear model calibrated on the same controls (m)
    pub linear_model_gap_m: f64,
}

struct Problem<'a> {
    profile: &'a dyn Profile,
    cam: Intrinsics,
    controls: Vec<&'a Target>,
    evaluations: std::cell::Cell<usize>,
}

const MISS_PENALTY_M: f64 = 10.0;

impl Problem<'_> {
    fn residuals(&self, p: &Pose) -> Vec<f64> {
        self.evaluations.set(self.evaluations.get() + 1);
        let mut r = Vec::with_capacity(2 * self.controls.len());
        for t in &self.controls {
            match pixel_on_profile(self.profile, &self.cam, p, t.pixel) {
                Ok(h) => {
                    r.push(h[0] - t.section[0]);
                    r.push(h[1] - t.section[1]);
                }
                Err(_) => {
                    r.push(MISS_PENALTY_M);
                    r.push(MISS_PENALTY_M);
                }
            }
        }
        r
    }
    fn fitness(&self, p: &Pose) -> f64 {
        let r = self.residuals(p);
        (r.iter().map(|v| v * v).sum::<f64>() / self.controls.len() as f64).sqrt()
    }
    /// The best axis angle for a position, in closed form: the circular
    /// mean of the angle to each target minus its pixel's offset angle.
    fn theta_for(&self, x: f64, y: f64) -> f64 {
        let (mut s, mut c) = (0.0, 0.0);
        for t in &self.controls {
            let a = (t.section[1] - y).atan2(t.section[0] - x) - self.cam.offset_angle(t.pixel);
            s += a.sin();
            c += a.cos();
        }
        s.atan2(c)
    }
    /// Residuals and their analytic Jacobian: a hit `h = S + t d(beta)` on
    /// the profile moves with a parameter `q` by `dh = dS + t dd + dt d`, and
    /// staying on the curve (`n . dh = 0`, `n` its normal) gives `dt`.
    fn jacobian(&self, p: &Pose) -> (Vec<f64>, Vec<[f64; 3]>) {
        self.evaluations.set(self.evaluations.get() + 1);
        let mut r = Vec::with_capacity(2 * self.controls.len());
        let mut j = Vec::with_capacity(2 * self.controls.len());
        for t in &self.controls {
            let b = self.cam.beta(p, t.pixel);
            let d = [b.cos(), b.sin()];
            let o = [p.x_s_m, p.y_s_m];
            match self.profile.ray_param(o, d) {
                Some(s) => {
                    let h = [o[0] + s * d[0], o[1] + s * d[1]];
                    let n = self.profile.normal_at(h);
                    let nd = n[0] * d[0] + n[1] * d[1];
                    let dd = [-d[1], d[0]]; // d(d)/d(theta)
                    let mut cols = [[0.0; 2]; 3];
                    for (k, (ds, ddir)) in
                        [([1.0, 0.0], [0.0, 0.0]), ([0.0, 1.0], [0.0, 0.0]), ([0.0, 0.0], dd)].iter().enumerate()
                    {
                        let w = [ds[0] + s * ddir[0], ds[1] + s * ddir[1]];
                        let dt = -(n[0] * w[0] + n[1] * w[1]) / nd;
                        cols[k] = [w[0] + dt * d[0], w[1] + dt * d[1]];
                    }
                    r.push(h[0] - t.section[0]);
                    r.push(h[1] - t.section[1]);
                    j.push([cols[0][0], cols[1][0], cols[2][0]]);
                    j.push([cols[0][1], cols[1][1], cols[2][1]]);
                }
                None => {
                    r.push(MISS_PENALTY_M);
                    r.push(MISS_PENALTY_M);
                    j.push([0.0; 3]);
                    j.push([0.0; 3]);
                }
            }
        }
        (r, j)
    }
    fn lm(&self, start: Pose) -> Pose {
        let mut p = start;
        let mut cost: f64 = self.residuals(&p).iter().map(|v| v * v).sum();
        let mut damping = Damping::default();
        for _ in 0..100 {
            let (r, j) = self.jacobian(&p);
            let mut jtj = [[0.0; 3]; 3];
            let mut jtr = [0.0; 3];
            for (row, rv) in j.iter().zip(&r) {
                for a in 0..3 {
                    jtr[a] += row[a] * rv;
                    for b in 0..3 {
                        jtj[a][b] += row[a] * row[b];
                    }
                }
            }
            let accepted = try_steps(&jtj, &jtr, &mut damping, 1e12, |step| {
                let cand =
                    Pose { x_s_m: p.x_s_m + step[0], y_s_m: p.y_s_m + step[1], theta_rad: p.theta_rad + step[2] };
                let c: f64 = self.residuals(&cand).iter().map(|v| v * v).sum();
                (c < cost).then_some((cand, c, step))
            });
            let Some((cand, c, step)) = accepted else { break };
            let small = step[0].abs().max(step[1].abs()).max(step[2].abs() * 5.0) < 1e-10;
            let rel = (cost - c) / cost.max(1e-300);
            p = cand;
            cost = c;
            if small || rel < 1e-12 {
                break;
            }
        }
        p
    }
}

fn rms(v: &[f64]) -> Option<f64> {
    (!v.is_empty()).then(|| (v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64).sqrt())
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

/// Calibrate one image (see the module docs).
///
/// # Errors
/// Fewer than three controls, a target too far from the profile, a
/// solution outside the profile, a control residual above the threshold.
pub fn calibrate(
    profile: &dyn Profile,
    cam: &Intrinsics,
    targets: &[Target],
    params: &CalibrationParams,
) -> Result<CalibrationResult, CameraError> {
    let t0 = Instant::now();
    let controls: Vec<&Target> = targets.iter().filter(|t| t.role == TargetRole::Control).collect();
    if controls.len() < 3 {
        return Err(CameraError::TooFewTargets {
            n: controls.len(),
            min: 3,
            unknowns: "sensor position and axis angle (x_s, y_s, theta)",
        });
    }
    for t in targets {
        let d = profile.signed_distance_m(t.section).abs();
        if d > params.max_target_offset_m {
            return Err(CameraError::TargetOff {
                id: t.id.clone(),
                what: "its distance from the profile",
                distance_m: d,
                threshold_m: params.max_target_offset_m,
            });
        }
    }
    let prob = Problem { profile, cam: *cam, controls: controls.clone(), evaluations: std::cell::Cell::new(0) };
    // global stage
    let mut cands: Vec<Pose> = Vec::new();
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
        let pz = Pose { x_s_m: 0.0, y_s_m: 0.0, theta_rad: th };
        if let Some(p) = resect(
            ta.section,
            tb.section,
            tc.section,
            cam.beta(&pz, ta.pixel),
            cam.beta(&pz, tb.pixel),
            cam.beta(&pz, tc.pixel),
        ) {
            if p[0].is_finite() && p[1].is_finite() {
                cands.push(Pose { x_s_m: p[0], y_s_m: p[1], theta_rad: prob.theta_for(p[0], p[1]) });
            }
        }
    }
    // local stage from every resection; the grid joins when no resection
    // reaches the noise level (a resection on the danger circle, outliers)
    let mut best: Option<(f64, Pose)> = None;
    let local = |cands: Vec<Pose>, best: &mut Option<(f64, Pose)>| {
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
        let mut scored: Vec<(f64, Pose)> = Vec::new();
        for ix in 0..g {
            for iy in 0..g {
                let x = bx[0][0] + (bx[0][1] - bx[0][0]) * (ix as f64 + 0.5) / g as f64;
                let y = bx[1][0] + (bx[1][1] - bx[1][0]) * (iy as f64 + 0.5) / g as f64;
                if profile.signed_distance_m([x, y]) > -params.min_clearance_m {
                    continue;
                }
                let p = Pose { x_s_m: x, y_s_m: y, theta_rad: prob.theta_for(x, y) };
                scored.push((prob.fitness(&p), p));
            }
        }
        scored.sort_by(|a, b| a.0.total_cmp(&b.0));
        local(scored.iter().take(4).map(|s| s.1).collect(), &mut best);
    }
    let Some((rmse, pose)) = best else {
        return Err(CameraError::SensorOutside { x_m: f64::NAN, y_m: f64::NAN, hint: "no solution inside the profile: check pixel_direction, the targets' pixels and the image they belong to" });
    };
    if profile.signed_distance_m([pose.x_s_m, pose.y_s_m]) > -0.5 * params.min_clearance_m {
        return Err(CameraError::SensorOutside { x_m: pose.x_s_m, y_m: pose.y_s_m, hint: "the targets put it at the lining: check pixel_direction, the targets' pixels and the image they belong to" });
    }
    let mut warnings = Vec::new();

    // along track
    let ks: Vec<f64> = targets.iter().map(|t| t.line).collect();
    let k_spread =
        ks.iter().cloned().fold(f64::NEG_INFINITY, f64::max) - ks.iter().cloned().fold(f64::INFINITY, f64::min);
    let est_step = targets.len() >= 3 && params.lines > 0 && k_spread >= params.step_min_spread * params.lines as f64;
    let sc = params.target_sigma_m.hypot(params.pick_sigma_px * params.line_step_m);
    let (c0, step, c0_sd, step_sd) = if est_step {
        let m = targets.len() as f64;
        let km = ks.iter().sum::<f64>() / m;
        let cm = targets.iter().map(|t| t.chainage_m).sum::<f64>() / m;
        let sxx: f64 = ks.iter().map(|k| (k - km).powi(2)).sum();
        let sxy: f64 = targets.iter().map(|t| (t.line - km) * (t.chainage_m - cm)).sum();
        let step = sxy / sxx;
        (cm - step * km, step, sc * (1.0 / m + km * km / sxx).sqrt(), sc / sxx.sqrt())
    } else {
        let step = params.line_step_m;
        let m = targets.len() as f64;
        let c0 = targets.iter().map(|t| t.chainage_m - step * t.line).sum::<f64>() / m;
        (c0, step, sc / m.sqrt(), 0.0)
    };

    // residuals of every target
    let mut residuals = Vec::new();
    for t in targets {
        let hit =
            pixel_on_profile(profile, cam, &pose, t.pixel).map_err(|_| CameraError::RayMisses { pixel: t.pixel })?;
        let r = (hit[0] - t.section[0]).hypot(hit[1] - t.section[1]);
        if t.role == TargetRole::Control && r > params.max_residual_m {
            return Err(CameraError::TargetOff {
                id: t.id.clone(),
                what: "its residual after calibration",
                distance_m: r,
                threshold_m: params.max_residual_m,
            });
        }
        residuals.push(Residual {
            id: t.id.clone(),
            role: t.role,
            residual_m: r,
            along_track_m: t.chainage_m - (c0 + step * t.line),
            hit,
            target: t.section,
        });
    }
    let checks: Vec<f64> = residuals.iter().filter(|r| r.role == TargetRole::Check).map(|r| r.residual_m).collect();

    // uncertainty: sandwich covariance under the a-priori errors
    let (_, j) = prob.jacobian(&pose);
    let mut jtj = [[0.0; 3]; 3];
    for row in &j {
        for a in 0..3 {
            for b in 0..3 {
                jtj[a][b] += row[a] * row[b];
            }
        }
    }
    let mut meat = [[0.0; 3]; 3];
    for (q, t) in controls.iter().enumerate() {
        let h0 = pixel_on_profile(profile, cam, &pose, t.pixel - 0.5).ok();
        let h1 = pixel_on_profile(profile, cam, &pose, t.pixel + 0.5).ok();
        let gvec = match (h0, h1) {
            (Some(a), Some(b)) => [b[0] - a[0], b[1] - a[1]],
            _ => [0.0, 0.0],
        };
        let s2 = params.target_sigma_m * params.target_sigma_m;
        let sp2 = params.pick_sigma_px * params.pick_sigma_px;
        let cov = [
            [s2 + sp2 * gvec[0] * gvec[0], sp2 * gvec[0] * gvec[1]],
            [sp2 * gvec[0] * gvec[1], s2 + sp2 * gvec[1] * gvec[1]],
        ];
        let (r0, r1) = (j[2 * q], j[2 * q + 1]);
        for a in 0..3 {
            for b in 0..3 {
                meat[a][b] +=
                    r0[a] * (cov[0][0] * r0[b] + cov[0][1] * r1[b]) + r1[a] * (cov[1][0] * r0[b] + cov[1][1] * r1[b]);
            }
        }
    }
    let sd = match inverse3(&jtj) {
        Some(inv) => {
            let mut c = [[0.0; 3]; 3];
            for a in 0..3 {
                for b in 0..3 {
                    c[a][b] = (0..3).map(|x| (0..3).map(|y| inv[a][x] * meat[x][y] * inv[y][b]).sum::<f64>()).sum();
                }
            }
            [c[0][0].sqrt(), c[1][1].sqrt(), c[2][2].sqrt()]
        }
        None => {
            warnings.push("the target geometry does not determine the pose (singular normal equations); add targets spread over the view".into());
            [f64::NAN; 3]
        }
    };

    // leave-one-out
    let loo_rmse_m = (n > 3 && params.diagnostics).then(|| {
        let mut d = Vec::new();
        for skip in 0..n {
            let sub = Problem {
                profile,
                cam: *cam,
                controls: controls.iter().enumerate().filter(|(q, _)| *q != skip).map(|(_, t)| *t).collect(),
                evaluations: std::cell::Cell::new(0),
            };
            let p = sub.lm(pose);
            prob.evaluations.set(prob.evaluations.get() + sub.evaluations.get());
            if let Ok(h) = pixel_on_profile(profile, cam, &p, controls[skip].pixel) {
                d.push((h[0] - controls[skip].section[0]).hypot(h[1] - controls[skip].section[1]));
            }
        }
        rms(&d).unwrap_or(f64::NAN)
    });

    // the paper's linear model on the same controls, and its gap to the pinhole
    let linear_model_gap_m = if matches!(cam.model, AngleModel::Pinhole) && params.diagnostics {
        let lin_cam = cam.linearized();
        let lp = Problem { profile, cam: lin_cam, controls: controls.clone(), evaluations: std::cell::Cell::new(0) };
        let lpose = lp.lm(pose);
        let mut gap = 0.0f64;
        for k in 0..=64 {
            let i = cam.pixels as f64 * k as f64 / 64.0;
            if let (Ok(a), Ok(b)) =
                (pixel_on_profile(profile, cam, &pose, i), pixel_on_profile(profile, &lin_cam, &lpose, i))
            {
                gap = gap.max((a[0] - b[0]).hypot(a[1] - b[1]));
            }
        }
        gap
    } else {
        0.0
    };

    // warnings
    if n == 3 {
        warnings.push(format!(
            "exactly determined: 3 control targets for 3 unknowns (x_s, y_s, theta); the fit along the profile is exact by construction, so the control RMSE ({:.1} mm, the targets' distance from the profile) says nothing about the mapping: read check_rmse_m, or add controls",
            rmse * 1e3
        ));
    }
    let px: Vec<f64> = controls.iter().map(|t| t.pixel).collect();
    let pspread = (px.iter().cloned().fold(f64::NEG_INFINITY, f64::max)
        - px.iter().cloned().fold(f64::INFINITY, f64::min))
        / cam.pixels as f64;
    if pspread < 0.3 {
        warnings.push(format!(
            "the control targets cover only {:.0} % of the view (pixels {:.0}-{:.0}): the pose is weakly determined and pixels away from them may be centimetres off (the paper's Cam_01 RW case); spread targets over the whole view",
            pspread * 100.0,
            px.iter().cloned().fold(f64::INFINITY, f64::min),
            px.iter().cloned().fold(f64::NEG_INFINITY, f64::max)
        ));
    }
    if params.lines > 0 && targets.len() >= 2 && k_spread < 0.05 * params.lines as f64 {
        warnings.push(format!(
            "the targets span only {:.0} of {} scan lines: the along-track step is taken from survey.toml ({} m)",
            k_spread, params.lines, params.line_step_m
        ));
    }
    if let Some(b) = params.bounds {
        let near = |v: f64, r: [f64; 2]| (v - r[0]).abs() < 0.01 || (v - r[1]).abs() < 0.01 || v < r[0] || v > r[1];
        if near(pose.x_s_m, b[0]) || near(pose.y_s_m, b[1]) {
            warnings.push(format!(
                "the solution ({:.3}, {:.3}) m is on or outside the configured bounds",
                pose.x_s_m, pose.y_s_m
            ));
        }
    }
    if linear_model_gap_m > 0.005 {
        warnings.push(format!("the paper's linear pixel-angle model, calibrated on the same targets, would place pixels up to {:.1} mm from the pinhole mapping", linear_model_gap_m * 1e3));
    }
    if sd[0].hypot(sd[1]) > 0.02 {
        warnings.push(format!("the sensor position is uncertain by {:.0} mm (1 sigma): the mapping can still be good (check targets), the pose itself is weakly determined", sd[0].hypot(sd[1]) * 1e3));
    }
    Ok(CalibrationResult {
        pose,
        camera: *cam,
        chainage_start_m: c0,
        line_step_m: step,
        step_estimated: est_step,
        rmse_m: rmse,
        check_rmse_m: rms(&checks),
        loo_rmse_m,
        residuals,
        std: PoseStd {
            x_s_m: sd[0],
            y_s_m: sd[1],
            theta_deg: sd[2].to_degrees(),
            chainage_start_m: c0_sd,
            line_step_m: step_sd,
        },
        warnings,
        evaluations: prob.evaluations.get(),
        time_ms: t0.elapsed().as_secs_f64() * 1e3,
        linear_model_gap_m,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Direction;
    use tunnelrecon_geometry::Ellipse;

    #[test]
    fn analytic_jacobian_matches_finite_differences() {
        let e = Ellipse::new(0.0, 0.0, 5.113, 5.168, 0.02).unwrap();
        let cam = Intrinsics { k1: 0.02, ..Intrinsics::pinhole(6144, 7.0, 35.0, Direction::Cw) };
        let pose = Pose { x_s_m: -1.5, y_s_m: 0.9, theta_rad: 2.6 };
        let ts: Vec<Target> = [100.0, 2500.0, 6000.0]
            .iter()
            .enumerate()
            .map(|(k, &i)| Target {
                id: format!("t{k}"),
                pixel: i,
                line: 0.0,
                section: [-4.0, 2.0],
                chainage_m: 0.0,
                role: TargetRole::Control,
            })
            .collect();
        let prob = Problem { profile: &e, cam, controls: ts.iter().collect(), evaluations: std::cell::Cell::new(0) };
        let (r0, j) = prob.jacobian(&pose);
        for k in 0..3 {
            let h = 1e-6;
            let mut a = pose;
            let mut b = pose;
            match k {
                0 => (a.x_s_m, b.x_s_m) = (a.x_s_m + h, b.x_s_m - h),
                1 => (a.y_s_m, b.y_s_m) = (a.y_s_m + h, b.y_s_m - h),
                _ => (a.theta_rad, b.theta_rad) = (a.theta_rad + h, b.theta_rad - h),
            }
            let (ra, rb) = (prob.residuals(&a), prob.residuals(&b));
            for q in 0..r0.len() {
                let fd = (ra[q] - rb[q]) / (2.0 * h);
                assert!((fd - j[q][k]).abs() < 1e-6 * (1.0 + fd.abs()), "param {k} row {q}: {fd} vs {}", j[q][k]);
            }
        }
    }
}
