//! Calibration of a camera's mounting on the vehicle (6 parameters: lever
//! arm and boresight) from targets anywhere along a whole-run image, with
//! the body's pose of each scan line from the trajectory.
//!
//! # Residuals (no lining model needed)
//! A control target `T` (world) picked at pixel `i` of line `k`: in the
//! camera frame of line `k`, `T_c = (world <- camera(k))^-1 T`. It should lie
//! in the scan plane (`along = T_c.z`, m) and on its pixel's ray
//! (`across = |T_c.xy| * (atan2(T_c.y, T_c.x) - d(i))`, m, `d` the pixel's
//! offset angle). Both are metres at the target.
//!
//! # Weights and uncertainty
//! Each residual's a-priori error: target coordinates `target_sigma_m`, the
//! pick `pick_sigma_px` (times the range per pixel across, the line's step
//! along), the trajectory's position `trajectory_sigma_m` per axis. The
//! trajectory's error is correlated in time (`exp(-dt / trajectory_correlation_s)`),
//! so targets of one group share most of it: the covariance is the sandwich
//! `(J^T W J)^-1 J^T W S W J (J^T W J)^-1` with `S` holding those
//! correlations, not the plain inverse that would count a group's targets
//! as independent. The trajectory's attitude error (`attitude_sigma_deg`,
//! default 0: not modelled) enters `S` the same way when given.
//! [`mount_covariance`] gives each source's share of the covariance.
//!
//! # An a-priori mounting
//! A mounting measured on the vehicle (the lever arm by tape or total
//! station, the boresight from the drawings) enters as six
//! pseudo-observations `p - p_prior` with their own standard deviations
//! ([`MountPrior`]), in the fit and in the sandwich alike (independent of
//! the targets' errors).
//!
//! # Start
//! The targets in the body frame (each at its line's body pose) lie in the
//! camera's scan plane: a plane fit gives the plane, a closed-form
//! resection ([`crate::resection`]) in it the position and `theta`; then
//! Levenberg-Marquardt ([`tunnelrecon_geometry::lsq`]) on all six.

use super::TargetRole;
use crate::line_poses::LinePoses;
use crate::model::Intrinsics;
use crate::trajectory::{Mount, MountedPoses};
use crate::CameraError;
use nalgebra::{DMatrix, Matrix3, Matrix6, Point3, Rotation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};
use tunnelrecon_geometry::lsq::{self, Accept, Damping, LeastSquares, LmParams, NormalEquations, StopRule, Trial};

/// A target of a whole-run image: its pixel and its surveyed world point.
#[derive(Debug, Clone, PartialEq)]
pub struct MountTarget {
    /// id
    pub id: String,
    /// image row = sensor pixel (fractional)
    pub pixel: f64,
    /// image column = scan line (fractional)
    pub line: f64,
    /// world point (m)
    pub world: [f64; 3],
    /// role
    pub role: TargetRole,
}

/// Parameters of [`calibrate_mount`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MountParams {
    /// a-priori error of target coordinates, per axis (default 0.003 m)
    pub target_sigma_m: f64,
    /// a-priori pick error (default 0.5 px)
    pub pick_sigma_px: f64,
    /// a-priori error of the trajectory's position, per axis (default 0.003 m)
    pub trajectory_sigma_m: f64,
    /// correlation time of the trajectory's error (default 1 s)
    pub trajectory_correlation_s: f64,
    /// a control residual above this is an error (default 0.05 m)
    pub max_residual_m: f64,
    /// a standard deviation above these warns of weak geometry (default 5 mm, 0.03 deg)
    pub weak_sd: (f64, f64),
    /// leave-one-out diagnostics (default true)
    pub diagnostics: bool,
    /// a-priori error of the trajectory's attitude, per angle, correlated in
    /// time as its position (default 0: not modelled)
    pub attitude_sigma_deg: f64,
    /// an a-priori mounting with its standard deviations (default none)
    pub prior: Option<MountPrior>,
}

/// An a-priori mounting (measured on the vehicle, or from its drawings)
/// and its standard deviations: six pseudo-observations of the adjustment.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MountPrior {
    /// the measured mounting
    pub mount: Mount,
    /// the lever arm's standard deviations (m, > 0)
    pub lever_arm_sd_m: [f64; 3],
    /// the boresight's standard deviations (deg, > 0)
    pub boresight_sd_deg: [f64; 3],
}

impl MountPrior {
    /// The six standard deviations in the parameters' units (m, rad).
    fn sds(&self) -> [f64; 6] {
        let (l, b) = (self.lever_arm_sd_m, self.boresight_sd_deg.map(f64::to_radians));
        [l[0], l[1], l[2], b[0], b[1], b[2]]
    }
    /// The pseudo-observations' residuals `p - p_prior` (angles wrapped).
    fn residuals(&self, p: &[f64; 6]) -> [f64; 6] {
        let q = point_of(&self.mount);
        let pi = std::f64::consts::PI;
        std::array::from_fn(|k| if k < 3 { p[k] - q[k] } else { (p[k] - q[k] + pi).rem_euclid(2.0 * pi) - pi })
    }
}

impl Default for MountParams {
    fn default() -> Self {
        MountParams {
            target_sigma_m: 0.003,
            pick_sigma_px: 0.5,
            trajectory_sigma_m: 0.003,
            trajectory_correlation_s: 1.0,
            max_residual_m: 0.05,
            weak_sd: (0.005, 0.03),
            diagnostics: true,
            attitude_sigma_deg: 0.0,
            prior: None,
        }
    }
}

/// Standard deviations of a mounting.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MountStd {
    /// of the lever arm (m)
    pub lever_arm_m: [f64; 3],
    /// of the boresight angles (deg)
    pub boresight_deg: [f64; 3],
}

/// One target's residual.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MountResidual {
    /// target id
    pub id: String,
    /// control or check
    pub role: TargetRole,
    /// across the scan line, at the target (m)
    pub across_m: f64,
    /// out of the scan plane (m)
    pub along_m: f64,
}

/// The calibrated mounting of one image.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MountCalibration {
    /// the mounting
    pub mount: Mount,
    /// its standard deviations
    pub std: MountStd,
    /// control RMSE of the residual vectors (m)
    pub rmse_m: f64,
    /// check-target RMSE (m)
    pub check_rmse_m: Option<f64>,
    /// leave-one-out RMSE of the controls (m)
    pub loo_rmse_m: Option<f64>,
    /// every target's residual
    pub residuals: Vec<MountResidual>,
    /// warnings for the user
    pub warnings: Vec<String>,
    /// LM iterations
    pub iterations: usize,
}

fn point_of(m: &Mount) -> [f64; 6] {
    let b = m.boresight_deg.map(f64::to_radians);
    [m.lever_arm_m[0], m.lever_arm_m[1], m.lever_arm_m[2], b[0], b[1], b[2]]
}

fn mount_of(p: &[f64; 6]) -> Mount {
    Mount { lever_arm_m: [p[0], p[1], p[2]], boresight_deg: [p[3], p[4], p[5]].map(f64::to_degrees) }
}

struct Fit<'a> {
    cam: &'a Intrinsics,
    poses: &'a MountedPoses,
    controls: Vec<&'a MountTarget>,
    /// per residual (2 per control, then the prior's 6): 1 / sigma
    weights: Vec<f64>,
    prior: Option<MountPrior>,
    /// each control's own a-priori error (across, along) when given
    /// ([`adjust_mount`]); else the targets' ([`target_sigmas`])
    own: Option<Vec<[f64; 2]>>,
}

/// An observation of [`adjust_mount`]: a pixel <-> world pair (a target
/// or a tie point) with its own a-priori error (across, along; m at the
/// point), the trajectory's share not included (the adjustment adds it,
/// correlated in time).
#[derive(Debug, Clone, PartialEq)]
pub struct MountObservation {
    /// the pixel and its world point (its role: control)
    pub target: MountTarget,
    /// its own a-priori error, across and along (m)
    pub sigma_m: [f64; 2],
}

/// The solution of [`adjust_mount`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MountAdjustment {
    /// the mounting
    pub mount: Mount,
    /// its standard deviations (the sandwich of the module docs)
    pub std: MountStd,
    /// LM iterations
    pub iterations: usize,
}

/// The weighted adjustment of the mounting from observations with their
/// own errors (targets and tie points alike), from `start`; standard
/// deviations by the sandwich of the module docs, the trajectory's error
/// correlated in time. `None` when the normal equations are singular.
pub fn adjust_mount(
    cam: &Intrinsics,
    poses: &MountedPoses,
    obs: &[MountObservation],
    start: Mount,
    params: &MountParams,
) -> Option<MountAdjustment> {
    let own: Vec<[f64; 2]> = obs.iter().map(|o| o.sigma_m).collect();
    let weights = with_prior_weights(own.iter().copied(), params);
    let mut fit = Fit {
        cam,
        poses,
        controls: obs.iter().map(|o| &o.target).collect(),
        weights,
        own: Some(own),
        prior: params.prior,
    };
    let min = solve(&mut fit, &start);
    let mount = mount_of(&min.point);
    let std = mount_std(cam, &poses.with_mount(mount), &fit, params)?;
    Some(MountAdjustment { mount, std, iterations: min.iterations })
}

/// The two residuals of a target under poses (across, along), m: the
/// module docs' `across` and `along`.
pub fn mount_residual(cam: &Intrinsics, poses: &MountedPoses, t: &MountTarget) -> (f64, f64) {
    residual(cam, poses, t)
}

/// A target's a-priori error (across, along; m) without the trajectory's
/// share: its coordinates' and its pick's (module docs).
pub fn target_sigmas(cam: &Intrinsics, poses: &MountedPoses, t: &MountTarget, params: &MountParams) -> [f64; 2] {
    sigmas(cam, poses, t, params).0
}

/// The two residuals of a target under poses (across, along), m.
fn residual(cam: &Intrinsics, poses: &MountedPoses, t: &MountTarget) -> (f64, f64) {
    let iso = poses.world_from_camera(t.line);
    let c = iso.inverse_transform_point(&Point3::from(t.world));
    let rho = c.x.hypot(c.y);
    let pi = std::f64::consts::PI;
    let a = (c.y.atan2(c.x) - cam.offset_angle(t.pixel) + pi).rem_euclid(2.0 * pi) - pi;
    (rho * a, c.z)
}

impl Fit<'_> {
    fn residuals(&self, p: &[f64; 6]) -> Vec<f64> {
        let poses = self.poses.with_mount(mount_of(p));
        let mut r = Vec::with_capacity(2 * self.controls.len());
        for t in &self.controls {
            let (a, b) = residual(self.cam, &poses, t);
            r.push(a);
            r.push(b);
        }
        if let Some(prior) = &self.prior {
            r.extend(prior.residuals(p));
        }
        r
    }
    fn cost(&self, p: &[f64; 6]) -> f64 {
        self.residuals(p).iter().zip(&self.weights).map(|(r, w)| (r * w).powi(2)).sum()
    }
    /// The Jacobian of the residuals by central differences (1e-6 m, 1e-7 rad).
    fn jacobian(&self, p: &[f64; 6]) -> (Vec<f64>, Vec<[f64; 6]>) {
        let r0 = self.residuals(p);
        let mut j = vec![[0.0; 6]; r0.len()];
        for q in 0..6 {
            let h = if q < 3 { 1e-6 } else { 1e-7 };
            let (mut a, mut b) = (*p, *p);
            a[q] += h;
            b[q] -= h;
            let (ra, rb) = (self.residuals(&a), self.residuals(&b));
            for (row, (x, y)) in j.iter_mut().zip(ra.iter().zip(&rb)) {
                row[q] = (x - y) / (2.0 * h);
            }
        }
        (r0, j)
    }
}

impl LeastSquares<6> for Fit<'_> {
    type Point = [f64; 6];
    fn normal_equations(&mut self, p: &[f64; 6]) -> NormalEquations<6> {
        let (r, j) = self.jacobian(p);
        NormalEquations::weighted(&j, &r, &self.weights)
    }
    fn trial(&mut self, p: &[f64; 6], s: &[f64; 6]) -> Option<Trial<[f64; 6]>> {
        let point: [f64; 6] = std::array::from_fn(|q| p[q] + s[q]);
        let step_size = (0..6).map(|q| if q < 3 { s[q].abs() } else { s[q].abs() * 5.0 }).fold(0.0, f64::max);
        Some(Trial { point, cost: self.cost(&point), step_size })
    }
}

const MOUNT_LM: LmParams = LmParams {
    max_iterations: 200,
    lambda_limit: 1e12,
    accept: Accept::Lower,
    stop: StopRule::StepOrRelativeDecrease { step: 1e-10, relative: 1e-14 },
};

/// The a-priori error of each residual (across, along) of a target without
/// the trajectory's share, and the residuals' world directions (for the
/// trajectory's correlated share).
fn sigmas(cam: &Intrinsics, poses: &MountedPoses, t: &MountTarget, p: &MountParams) -> ([f64; 2], [Vector3<f64>; 2]) {
    let iso = poses.world_from_camera(t.line);
    let c = iso.inverse_transform_point(&Point3::from(t.world));
    let rho = c.x.hypot(c.y);
    let dd = (cam.offset_angle(t.pixel + 0.5) - cam.offset_angle(t.pixel - 0.5)).abs();
    let step = (poses.world_from_camera(t.line + 0.5).translation.vector
        - poses.world_from_camera(t.line - 0.5).translation.vector)
        .norm();
    let across = (p.target_sigma_m.powi(2) + (p.pick_sigma_px * rho * dd).powi(2)).sqrt();
    let along = (p.target_sigma_m.powi(2) + (p.pick_sigma_px * step).powi(2)).sqrt();
    // the across direction: perpendicular to the ray in the scan plane; along: camera z
    let u = Vector3::new(-c.y, c.x, 0.0) / rho.max(1e-9);
    ([across, along], [iso.rotation * u, iso.rotation * Vector3::z()])
}

/// The start: the plane of the targets in the body frame and a resection in it.
fn start_mount(cam: &Intrinsics, poses: &MountedPoses, controls: &[&MountTarget]) -> Option<Mount> {
    let tb: Vec<Vector3<f64>> = controls
        .iter()
        .map(|t| poses.body_at_line(t.line).inverse_transform_point(&Point3::from(t.world)).coords)
        .collect();
    let mean = tb.iter().sum::<Vector3<f64>>() / tb.len() as f64;
    let mut cov = Matrix3::zeros();
    for v in &tb {
        let d = v - mean;
        cov += d * d.transpose();
    }
    let eig = cov.symmetric_eigen();
    let k = (0..3).min_by(|&a, &b| eig.eigenvalues[a].total_cmp(&eig.eigenvalues[b]))?;
    let mut n: Vector3<f64> = eig.eigenvectors.column(k).into();
    // camera z points backward (body -x)
    if n.x > 0.0 {
        n = -n;
    }
    let y_ref = (Vector3::z() - n * n.z).normalize();
    let x_ref = y_ref.cross(&n);
    let in_plane: Vec<[f64; 2]> = tb.iter().map(|v| [v.dot(&x_ref), v.dot(&y_ref)]).collect();
    let d: Vec<f64> = controls.iter().map(|t| cam.offset_angle(t.pixel)).collect();
    // the widest triple in offset angle
    let mut idx: Vec<usize> = (0..controls.len()).collect();
    idx.sort_by(|&a, &b| d[a].total_cmp(&d[b]));
    let (a, c) = (idx[0], idx[idx.len() - 1]);
    let mut best: Option<(f64, Mount)> = None;
    for &b in &idx[1..idx.len() - 1] {
        let Some(p) = crate::resection::resect(in_plane[a], in_plane[b], in_plane[c], d[a], d[b], d[c]) else {
            continue;
        };
        let (mut s, mut co) = (0.0, 0.0);
        for (q, x) in in_plane.iter().enumerate() {
            let ang = (x[1] - p[1]).atan2(x[0] - p[0]) - d[q];
            s += ang.sin();
            co += ang.cos();
        }
        let theta = s.atan2(co);
        let xc = x_ref * theta.cos() + y_ref * theta.sin();
        let yc = -x_ref * theta.sin() + y_ref * theta.cos();
        let r = Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[xc, yc, n]));
        let off = mean.dot(&n);
        let lever = x_ref * p[0] + y_ref * p[1] + n * off;
        let m = Mount::from_body_from_camera([lever.x, lever.y, lever.z], &r);
        let poses_m = poses.with_mount(m);
        let cost: f64 = controls
            .iter()
            .map(|t| {
                let (x, y) = residual(cam, &poses_m, t);
                x * x + y * y
            })
            .sum();
        if best.as_ref().is_none_or(|b| cost < b.0) {
            best = Some((cost, m));
        }
    }
    best.map(|b| b.1)
}

/// Calibrate the mounting of `poses` (its mount: the start when `start` is
/// true, else replaced by the plane-and-resection start) from `targets`.
///
/// # Errors
/// Fewer than three controls, no start (the targets all on one line of
/// sight), a control residual above `max_residual_m`.
pub fn calibrate_mount<'a>(
    cam: &'a Intrinsics,
    poses: &'a MountedPoses,
    targets: &'a [MountTarget],
    start: Option<Mount>,
    params: &MountParams,
) -> Result<MountCalibration, CameraError> {
    let controls: Vec<&'a MountTarget> = targets.iter().filter(|t| t.role == TargetRole::Control).collect();
    if controls.len() < 3 {
        return Err(CameraError::TooFewTargets {
            n: controls.len(),
            min: 3,
            unknowns: "mounting (lever arm and boresight, 6 parameters from 2 residuals per target)",
        });
    }
    let start = match start.or(params.prior.map(|p| p.mount)) {
        Some(m) => m,
        None => start_mount(cam, poses, &controls).ok_or(CameraError::SensorOutside {
            x_m: f64::NAN,
            y_m: f64::NAN,
            hint: "no mounting sees the control targets at their pixels: check the targets' pixels, the lines table and the trajectory",
        })?,
    };
    let fit_of = |controls: Vec<&'a MountTarget>, at: &Mount| make_fit(cam, poses, controls, at, params);
    // twice: the weights depend on the ranges, which depend on the mounting
    let mut fit = fit_of(controls.clone(), &start);
    let first = mount_of(&solve(&mut fit, &start).point);
    let mut fit = fit_of(controls.clone(), &first);
    let min = solve(&mut fit, &first);
    let mount = mount_of(&min.point);
    let solved = poses.with_mount(mount);
    let mut residuals = Vec::new();
    for t in targets {
        let (a, b) = residual(cam, &solved, t);
        if t.role == TargetRole::Control && a.hypot(b) > params.max_residual_m {
            return Err(CameraError::TargetOff {
                id: t.id.clone(),
                what: "its residual after the mounting's calibration",
                distance_m: a.hypot(b),
                threshold_m: params.max_residual_m,
            });
        }
        residuals.push(MountResidual { id: t.id.clone(), role: t.role, across_m: a, along_m: b });
    }
    let rms = |v: &[f64]| (!v.is_empty()).then(|| (v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64).sqrt());
    let of_role =
        |role| residuals.iter().filter(|r| r.role == role).map(|r| r.across_m.hypot(r.along_m)).collect::<Vec<_>>();
    let rmse_m = rms(&of_role(TargetRole::Control)).unwrap_or(f64::NAN);
    let check_rmse_m = rms(&of_role(TargetRole::Check));
    let mut warnings = Vec::new();
    let std = mount_std(cam, &solved, &fit, params).unwrap_or_else(|| {
        warnings.push("the targets do not determine the mounting (singular normal equations): add target groups along the run and across the view".into());
        MountStd { lever_arm_m: [f64::NAN; 3], boresight_deg: [f64::NAN; 3] }
    });
    if std.lever_arm_m.iter().any(|s| *s > params.weak_sd.0) || std.boresight_deg.iter().any(|s| *s > params.weak_sd.1)
    {
        // why: without a prior, the trade-off of one wall seen at nearly one
        // depth; with one, what the prior leaves to the targets and the trajectory
        let why = match &params.prior {
            None => "the lever arm and the boresight trade off when the targets lie at similar ranges; targets nearer and further in the view separate them".to_string(),
            Some(p) => format!(
                "with the a-priori mounting (sd up to {:.1} mm / {:.3} deg) the rest is the targets' and the trajectory's error over too few target groups; more groups along the run (or a better trajectory) lower it",
                p.lever_arm_sd_m.iter().fold(0.0f64, |a, b| a.max(*b)) * 1e3,
                p.boresight_sd_deg.iter().fold(0.0f64, |a, b| a.max(*b)),
            ),
        };
        warnings.push(format!(
            "weak geometry: the mounting's standard deviations reach {:.1} mm and {:.3} deg (above {:.1} mm / {:.3} deg): {why}. The pixels' mapping is better determined than the mounting: read the check targets",
            std.lever_arm_m.iter().fold(0.0f64, |a, b| a.max(*b)) * 1e3,
            std.boresight_deg.iter().fold(0.0f64, |a, b| a.max(*b)),
            params.weak_sd.0 * 1e3,
            params.weak_sd.1
        ));
    }
    let loo_rmse_m = (params.diagnostics && controls.len() > 3)
        .then(|| {
            let mut out = Vec::new();
            for q in 0..controls.len() {
                let rest: Vec<&'a MountTarget> =
                    controls.iter().enumerate().filter(|(j, _)| *j != q).map(|(_, t)| *t).collect();
                let mut f = fit_of(rest, &mount);
                let m = mount_of(&solve(&mut f, &mount).point);
                let (a, b) = residual(cam, &poses.with_mount(m), controls[q]);
                out.push(a.hypot(b));
            }
            rms(&out)
        })
        .flatten();
    Ok(MountCalibration {
        mount,
        std,
        rmse_m,
        check_rmse_m,
        loo_rmse_m,
        residuals,
        warnings,
        iterations: min.iterations,
    })
}

/// The weighted problem of `controls` (the weights at the mounting `at`).
fn make_fit<'a>(
    cam: &'a Intrinsics,
    poses: &'a MountedPoses,
    controls: Vec<&'a MountTarget>,
    at: &Mount,
    params: &MountParams,
) -> Fit<'a> {
    let at_poses = poses.with_mount(*at);
    let weights = with_prior_weights(controls.iter().map(|t| sigmas(cam, &at_poses, t, params).0), params);
    Fit { cam, poses, controls, weights, own: None, prior: params.prior }
}

/// The weights (1 / sigma) of the controls' residuals of own errors `own`
/// (the trajectory's share added), then the prior's pseudo-observations'.
fn with_prior_weights(own: impl Iterator<Item = [f64; 2]>, params: &MountParams) -> Vec<f64> {
    let traj2 = params.trajectory_sigma_m.powi(2);
    let mut w: Vec<f64> = own.flat_map(|s| s.map(|x| 1.0 / (x * x + traj2).sqrt())).collect();
    if let Some(prior) = &params.prior {
        w.extend(prior.sds().map(|s| 1.0 / s));
    }
    w
}

fn solve(fit: &mut Fit<'_>, from: &Mount) -> lsq::Minimum<[f64; 6]> {
    let p0 = point_of(from);
    let c0 = fit.cost(&p0);
    lsq::minimise(fit, p0, c0, &mut Damping::default(), &MOUNT_LM)
}

/// The sandwich covariance of a mounting (module docs), of the parameters
/// `[lever x, y, z (m), theta, phi, omega (rad)]`, split by its sources.
#[derive(Debug, Clone, PartialEq)]
pub struct MountCovariance {
    /// the covariance
    pub total: Matrix6<f64>,
    /// each source's share (name, covariance); they sum to `total`:
    /// "target coordinates" and "pick" (or "observations", each with its own
    /// error, [`adjust_mount`]), "trajectory position", "trajectory attitude"
    /// (when `attitude_sigma_deg` > 0), "a-priori mounting" (with a prior)
    pub terms: Vec<(&'static str, Matrix6<f64>)>,
}

impl MountCovariance {
    /// The standard deviations (m, deg).
    pub fn std(&self) -> MountStd {
        let sd: [f64; 6] = std::array::from_fn(|q| self.total[(q, q)].max(0.0).sqrt());
        MountStd { lever_arm_m: [sd[0], sd[1], sd[2]], boresight_deg: [sd[3], sd[4], sd[5]].map(f64::to_degrees) }
    }
    /// The correlation matrix.
    pub fn correlation(&self) -> Matrix6<f64> {
        let c = &self.total;
        Matrix6::from_fn(|a, b| c[(a, b)] / (c[(a, a)] * c[(b, b)]).sqrt())
    }
}

/// The sandwich covariance of the mounting `poses.mount` from the controls
/// of `targets` (weighted at that mounting), split by source: the analysis
/// of what limits a calibration (docs/trajectory.md).
pub fn mount_covariance(
    cam: &Intrinsics,
    poses: &MountedPoses,
    targets: &[MountTarget],
    params: &MountParams,
) -> Option<MountCovariance> {
    let controls = targets.iter().filter(|t| t.role == TargetRole::Control).collect();
    let fit = make_fit(cam, poses, controls, &poses.mount, params);
    covariance(cam, poses, &fit, params)
}

/// A residual row's sources: its independent errors (name, sigma; m), its
/// world direction (for the trajectory's position), its change per radian
/// of the body's attitude about each body axis, its time.
struct Row {
    own: [(&'static str, f64); 2],
    /// the two combined
    sigma: f64,
    dir: Vector3<f64>,
    per_attitude: [f64; 3],
    time: f64,
}

/// The rows of the controls of `fit` under `poses`.
fn rows(cam: &Intrinsics, poses: &MountedPoses, fit: &Fit<'_>, params: &MountParams) -> Vec<Row> {
    let mut out = Vec::with_capacity(2 * fit.controls.len());
    for (q, t) in fit.controls.iter().enumerate() {
        let (s, u) = sigmas(cam, poses, t, params);
        let sigma = fit.own.as_ref().map_or(s, |o| o[q]);
        let own = match fit.own.as_ref() {
            Some(o) => [[("observations", o[q][0]), ("pick", 0.0)], [("observations", o[q][1]), ("pick", 0.0)]],
            None => {
                let ts = params.target_sigma_m;
                let pick = |x: f64| (x * x - ts * ts).max(0.0).sqrt();
                [[("target coordinates", ts), ("pick", pick(s[0]))], [("target coordinates", ts), ("pick", pick(s[1]))]]
            }
        };
        // the body turned by h about its axis a: the target seen turned by -h about the body's origin
        let body = poses.body_at_line(t.line);
        let mut per = [[0.0; 3]; 2];
        for (a, axis) in [Vector3::x_axis(), Vector3::y_axis(), Vector3::z_axis()].iter().enumerate() {
            let h = 1e-6;
            let moved = |h: f64| {
                let local = body.inverse_transform_point(&Point3::from(t.world));
                let w = body * (UnitQuaternion::from_axis_angle(axis, -h) * local);
                residual(cam, poses, &MountTarget { world: [w.x, w.y, w.z], ..(*t).clone() })
            };
            let (p, m) = (moved(h), moved(-h));
            per[0][a] = (p.0 - m.0) / (2.0 * h);
            per[1][a] = (p.1 - m.1) / (2.0 * h);
        }
        let time = poses.time_of_line(t.line);
        for k in 0..2 {
            out.push(Row { own: own[k], sigma: sigma[k], dir: u[k], per_attitude: per[k], time });
        }
    }
    out
}

/// The sandwich covariance of the module docs, by source.
fn covariance(cam: &Intrinsics, poses: &MountedPoses, fit: &Fit<'_>, params: &MountParams) -> Option<MountCovariance> {
    let p = point_of(&poses.mount);
    let (_, j) = fit.jacobian(&p);
    let n = j.len();
    let jm = DMatrix::from_fn(n, 6, |r, c| j[r][c] * fit.weights[r]);
    let a = (jm.transpose() * &jm).try_inverse()?;
    let rows = rows(cam, poses, fit, params);
    let w = &fit.weights;
    let corr = |a: &Row, b: &Row| (-(a.time - b.time).abs() / params.trajectory_correlation_s).exp();
    // each source's S, in the weighted residuals' units
    let mut sources: Vec<(&'static str, DMatrix<f64>)> = Vec::new();
    let mut add = |name: &'static str, s: DMatrix<f64>| match sources.iter_mut().find(|x| x.0 == name) {
        Some(x) => x.1 += s,
        None => sources.push((name, s)),
    };
    for k in 0..2 {
        let name = rows.first().map_or("pick", |r| r.own[k].0);
        add(
            name,
            DMatrix::from_fn(
                n,
                n,
                |a, b| if a == b && a < rows.len() { (rows[a].own[k].1 * w[a]).powi(2) } else { 0.0 },
            ),
        );
    }
    let st2 = params.trajectory_sigma_m.powi(2);
    add(
        "trajectory position",
        DMatrix::from_fn(n, n, |a, b| {
            if a < rows.len() && b < rows.len() {
                st2 * corr(&rows[a], &rows[b]) * rows[a].dir.dot(&rows[b].dir) * w[a] * w[b]
            } else {
                0.0
            }
        }),
    );
    if params.attitude_sigma_deg > 0.0 {
        let sa2 = params.attitude_sigma_deg.to_radians().powi(2);
        add(
            "trajectory attitude",
            DMatrix::from_fn(n, n, |a, b| {
                if a < rows.len() && b < rows.len() {
                    let (pa, pb) = (rows[a].per_attitude, rows[b].per_attitude);
                    sa2 * corr(&rows[a], &rows[b]) * (0..3).map(|q| pa[q] * pb[q]).sum::<f64>() * w[a] * w[b]
                } else {
                    0.0
                }
            }),
        );
    }
    if fit.prior.is_some() {
        // the pseudo-observations' own errors: 1 in the weighted units
        add("a-priori mounting", DMatrix::from_fn(n, n, |a, b| if a == b && a >= rows.len() { 1.0 } else { 0.0 }));
    }
    let sandwich = |s: DMatrix<f64>| {
        let c = &a * (jm.transpose() * s * &jm) * &a;
        Matrix6::from_fn(|r, q| c[(r, q)])
    };
    // the total in one S, each row's own errors combined (as the sds were before the split)
    let sum = sources.iter().filter(|x| x.0.starts_with("trajectory ") || x.0 == "a-priori mounting").fold(
        DMatrix::from_fn(n, n, |a, b| {
            let ind = if a == b && a < rows.len() { rows[a].sigma * rows[b].sigma } else { 0.0 };
            let traj = if a < rows.len() && b < rows.len() {
                st2 * corr(&rows[a], &rows[b]) * rows[a].dir.dot(&rows[b].dir)
            } else {
                0.0
            };
            (ind + traj) * w[a] * w[b]
        }),
        |acc, x| if x.0 == "trajectory position" { acc } else { acc + &x.1 },
    );
    let total = sandwich(sum);
    let terms = sources
        .into_iter()
        .filter(|(name, _)| *name != "pick" || fit.own.is_none())
        .map(|(name, s)| (name, sandwich(s)))
        .collect();
    Some(MountCovariance { total, terms })
}

/// The standard deviations of the sandwich covariance.
fn mount_std(cam: &Intrinsics, poses: &MountedPoses, fit: &Fit<'_>, params: &MountParams) -> Option<MountStd> {
    covariance(cam, poses, fit, params).map(|c| c.std())
}
