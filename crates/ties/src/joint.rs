//! One adjustment of several images' mountings together (issue 16, part
//! 3 with part 2's observations): each image's image-to-cloud ties (those
//! [`crate::calibrate_with_ties`] accepted, at its re-estimated tie sigma,
//! the trajectory's error added as there) and the image-to-image ties of
//! each pair ([`crate::pairs`]), all in one Levenberg-Marquardt
//! (`geometry::lsq::minimise`, `6 x images` parameters): the mountings of
//! both images of a pair move.
//!
//! The residual of an image-to-image tie: pixel `a` of A cast with A's
//! mounting on the lining, that point's residual in B at pixel `b` (across
//! and along at the point, as a target's: `mount_residual`). Its error is
//! the matching's alone: the two images are taken from one body at
//! nearly one time, so the trajectory's error cancels. Three rounds: adjust,
//! re-estimate the pair ties' sigma from their residuals (1.4826 MAD),
//! reject beyond 3 sigma (`outlier`); a last adjustment.
//!
//! Standard deviations: `sqrt(diag((J^T W J)^-1))` times the largest of
//! the images' tie-correlation factors; not the per-image sandwich (the
//! trajectory's correlated share is not propagated here): indicative only.

use crate::adjust::{TieCalibration, TypeResiduals};
use crate::matching::{ray, Tie, TieStatus};
use crate::pairs::PairTie;
use crate::raster::Surface;
use nalgebra::DMatrix;
use tunnelrecon_camera::calibrate::mount::{mount_residual, target_sigmas, MountParams, MountStd, MountTarget};
use tunnelrecon_camera::trajectory::{Mount, MountedPoses};
use tunnelrecon_camera::{Intrinsics, TargetRole};
use tunnelrecon_geometry::lsq::{self, Accept, Damping, LeastSquares, LmParams, NormalEquations, StopRule, Trial};

/// One image of the joint adjustment.
#[derive(Debug, Clone)]
pub struct JointImage<'a> {
    /// the image
    pub id: &'a str,
    /// its camera
    pub cam: &'a Intrinsics,
    /// its poses (any mounting: the adjustment's own replaces it)
    pub poses: &'a MountedPoses,
    /// its own calibration by image-to-cloud ties (the start, the ties' sigma and correlation)
    pub own: &'a TieCalibration,
    /// its targets (controls adjusted, weighted by their a-priori error as
    /// in its own calibration, [`JointParams::mount`]; checks only reported)
    pub targets: &'a [MountTarget],
}

/// The image-to-image ties between images `a` and `b` (indices).
#[derive(Debug, Clone, PartialEq)]
pub struct PairSet {
    /// image A
    pub a: usize,
    /// image B
    pub b: usize,
    /// the ties (status and residuals updated)
    pub ties: Vec<PairTie>,
}

/// Parameters of [`adjust_jointly`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointParams {
    /// the trajectory's a-priori error on an image-to-cloud tie (m, default 0.003)
    pub trajectory_sigma_m: f64,
    /// rejection beyond this many sigma (default 3)
    pub reject_sigmas: f64,
    /// rounds (default 3)
    pub rounds: usize,
    /// fewer accepted image-to-image ties in a pair: the pair is not used (default 10)
    pub min_pair_ties: usize,
    /// the targets' a-priori errors (`target_sigmas`; default `MountParams::default()`)
    pub mount: MountParams,
}

impl Default for JointParams {
    fn default() -> Self {
        JointParams {
            trajectory_sigma_m: 0.003,
            reject_sigmas: 3.0,
            rounds: 3,
            min_pair_ties: 10,
            mount: MountParams::default(),
        }
    }
}

/// The joint solution.
#[derive(Debug, Clone, PartialEq)]
pub struct JointCalibration {
    /// per image (the input order): the mounting
    pub mounts: Vec<Mount>,
    /// per image: its standard deviations (indicative: module docs)
    pub std: Vec<MountStd>,
    /// per image: the residuals of its image-to-cloud ties (`tie`) and of
    /// its targets (`target`, `check target`, where it has them), then per
    /// pair used (`image-image`, named `A/B`)
    pub residuals: Vec<(String, TypeResiduals)>,
    /// per pair: accepted and matched image-to-image ties, their re-estimated sigma (m)
    pub pairs: Vec<(usize, usize, f64)>,
    /// warnings (a pair with too few ties)
    pub warnings: Vec<String>,
    /// LM iterations of the last adjustment
    pub iterations: usize,
}

fn point_of<const N: usize>(mounts: &[Mount]) -> [f64; N] {
    let mut p = [0.0; N];
    for (m, mount) in mounts.iter().enumerate() {
        for q in 0..3 {
            p[6 * m + q] = mount.lever_arm_m[q];
            p[6 * m + 3 + q] = mount.boresight_deg[q].to_radians();
        }
    }
    p
}

/// Image `m`'s mounting in the parameter vector `p`.
pub(crate) fn mount_of(p: &[f64], m: usize) -> Mount {
    Mount {
        lever_arm_m: [0, 1, 2].map(|q| p[6 * m + q]),
        boresight_deg: [0, 1, 2].map(|q| p[6 * m + 3 + q].to_degrees()),
    }
}

fn mounts_of(p: &[f64], n: usize) -> Vec<Mount> {
    (0..n).map(|m| mount_of(p, m)).collect()
}

fn target(pixel: f64, line: f64, world: [f64; 3]) -> MountTarget {
    MountTarget { id: String::new(), pixel, line, world, role: TargetRole::Control }
}

/// The residual of an image-to-image tie (m, across and along in B); zero
/// when the ray of `a` misses the lining.
pub fn pair_residual(
    (cam_a, poses_a): (&Intrinsics, &MountedPoses),
    (cam_b, poses_b): (&Intrinsics, &MountedPoses),
    surface: &dyn Surface,
    t: &PairTie,
) -> [f64; 2] {
    residual_in_b(cam_b, poses_b, t, cast_from_a(cam_a, poses_a, surface, t))
}

/// Pixel `a` of a pair tie cast with A's poses on the lining.
fn cast_from_a(cam_a: &Intrinsics, poses_a: &MountedPoses, surface: &dyn Surface, t: &PairTie) -> Option<[f64; 3]> {
    let (o, d) = ray(cam_a, poses_a, t.tie.pixel, t.tie.line);
    surface.cast(o, d)
}

/// The residual in B of a pair tie's cast point `w` (zero without one).
pub(crate) fn residual_in_b(cam_b: &Intrinsics, poses_b: &MountedPoses, t: &PairTie, w: Option<[f64; 3]>) -> [f64; 2] {
    w.map_or([0.0; 2], |w| {
        let (x, y) = mount_residual(cam_b, poses_b, &target(t.b.0, t.b.1, w));
        [x, y]
    })
}

/// The observations in use.
struct Problem<'a> {
    images: &'a [JointImage<'a>],
    surface: &'a dyn Surface,
    /// per image: its used cloud ties (pixel, line, world)
    cloud: Vec<Vec<MountTarget>>,
    /// per image: its controls
    controls: Vec<Vec<MountTarget>>,
    /// per pair: (a, b, its used ties)
    pairs: Vec<(usize, usize, Vec<PairTie>)>,
    /// per residual: 1 / sigma
    weights: Vec<f64>,
}

impl Problem<'_> {
    fn residuals(&self, p: &[f64]) -> Vec<f64> {
        let mounts = mounts_of(p, self.images.len());
        let poses: Vec<MountedPoses> = self.images.iter().zip(&mounts).map(|(im, m)| im.poses.with_mount(*m)).collect();
        let mut r = Vec::with_capacity(self.weights.len());
        for (m, ts) in self.cloud.iter().enumerate() {
            for t in ts {
                let (a, b) = mount_residual(self.images[m].cam, &poses[m], t);
                r.extend([a, b]);
            }
        }
        for (m, ts) in self.controls.iter().enumerate() {
            for t in ts {
                let (a, b) = mount_residual(self.images[m].cam, &poses[m], t);
                r.extend([a, b]);
            }
        }
        for (a, b, ts) in &self.pairs {
            let (ia, ib) = (&self.images[*a], &self.images[*b]);
            for t in ts {
                r.extend(pair_residual((ia.cam, &poses[*a]), (ib.cam, &poses[*b]), self.surface, t));
            }
        }
        r
    }
    fn cost(&self, p: &[f64]) -> f64 {
        self.residuals(p).iter().zip(&self.weights).map(|(r, w)| (r * w).powi(2)).sum()
    }
    /// The residuals that depend on image `m`'s mounting, with its poses
    /// `pm` and the others' `poses` (`casts`: the pair ties' cast points
    /// under `poses`), and their rows: its cloud ties, its controls, the
    /// pair ties where it is A (cast again) or B (the cast point kept).
    fn residuals_of(
        &self,
        m: usize,
        pm: &MountedPoses,
        poses: &[MountedPoses],
        casts: &[Vec<Option<[f64; 3]>>],
    ) -> (Vec<usize>, Vec<f64>) {
        let (mut rows, mut r) = (Vec::new(), Vec::new());
        let cam = self.images[m].cam;
        let mut row = 0;
        for (k, ts) in self.cloud.iter().chain(&self.controls).enumerate() {
            for t in ts {
                if k % self.images.len() == m {
                    let (a, b) = mount_residual(cam, pm, t);
                    rows.extend([row, row + 1]);
                    r.extend([a, b]);
                }
                row += 2;
            }
        }
        for ((a, b, ts), cs) in self.pairs.iter().zip(casts) {
            if *a != m && *b != m {
                row += 2 * ts.len();
                continue;
            }
            let (ia, ib) = (&self.images[*a], &self.images[*b]);
            let pb = if *b == m { pm } else { &poses[*b] };
            for (t, c) in ts.iter().zip(cs) {
                let w = if *a == m { cast_from_a(ia.cam, pm, self.surface, t) } else { *c };
                rows.extend([row, row + 1]);
                r.extend(residual_in_b(ib.cam, pb, t, w));
                row += 2;
            }
        }
        (rows, r)
    }
    /// The Jacobian by central differences (1e-6 m, 1e-7 rad), row-major
    /// `rows x n`; image `m`'s columns from [`Self::residuals_of`] (the
    /// other rows do not depend on them: their differences are exactly 0).
    fn jacobian(&self, p: &[f64]) -> (Vec<f64>, Vec<Vec<f64>>) {
        let r0 = self.residuals(p);
        let poses: Vec<MountedPoses> =
            self.images.iter().enumerate().map(|(m, im)| im.poses.with_mount(mount_of(p, m))).collect();
        let casts: Vec<Vec<Option<[f64; 3]>>> = self
            .pairs
            .iter()
            .map(|(a, _, ts)| {
                ts.iter().map(|t| cast_from_a(self.images[*a].cam, &poses[*a], self.surface, t)).collect()
            })
            .collect();
        let mut j = vec![vec![0.0; p.len()]; r0.len()];
        for q in 0..p.len() {
            let m = q / 6;
            let h = if q % 6 < 3 { 1e-6 } else { 1e-7 };
            let (mut a, mut b) = (p.to_vec(), p.to_vec());
            a[q] += h;
            b[q] -= h;
            let at = |x: &[f64]| self.residuals_of(m, &self.images[m].poses.with_mount(mount_of(x, m)), &poses, &casts);
            let ((rows, ra), (_, rb)) = (at(&a), at(&b));
            for (&row, (x, y)) in rows.iter().zip(ra.iter().zip(&rb)) {
                j[row][q] = (x - y) / (2.0 * h);
            }
        }
        (r0, j)
    }
}

impl<const N: usize> LeastSquares<N> for Problem<'_> {
    type Point = [f64; N];
    fn normal_equations(&mut self, p: &[f64; N]) -> NormalEquations<N> {
        let (r, j) = self.jacobian(p);
        NormalEquations::weighted(&j, &r, &self.weights)
    }
    fn trial(&mut self, p: &[f64; N], s: &[f64; N]) -> Option<Trial<[f64; N]>> {
        let point: [f64; N] = std::array::from_fn(|q| p[q] + s[q]);
        let step_size = (0..N).map(|q| if q % 6 < 3 { s[q].abs() } else { s[q].abs() * 5.0 }).fold(0.0, f64::max);
        Some(Trial { point, cost: self.cost(&point), step_size })
    }
}

const JOINT_LM: LmParams = LmParams {
    max_iterations: 100,
    lambda_limit: 1e12,
    accept: Accept::Lower,
    stop: StopRule::StepOrRelativeDecrease { step: 1e-9, relative: 1e-12 },
};

pub(crate) fn rms2(v: &[[f64; 2]]) -> [f64; 2] {
    let n = v.len().max(1) as f64;
    [0, 1].map(|q| (v.iter().map(|r| r[q] * r[q]).sum::<f64>() / n).sqrt())
}

/// The mountings of `images` (`N = 6 x images`) from their image-to-cloud
/// ties `cloud[m]` (the accepted ones; their residuals replaced by the
/// joint solution's) and the image-to-image ties of `pairs` (status and
/// residuals updated), from each image's own calibration. `None` when
/// `N` is not `6 x images`, an image has no own ties, or the normal
/// equations are singular.
pub fn adjust_jointly<const N: usize>(
    images: &[JointImage<'_>],
    cloud: &mut [Vec<Tie>],
    pairs: &mut [PairSet],
    surface: &dyn Surface,
    params: &JointParams,
) -> Option<JointCalibration> {
    if N != 6 * images.len() || cloud.len() != images.len() {
        return None;
    }
    let traj = params.trajectory_sigma_m;
    let used_cloud: Vec<Vec<usize>> =
        cloud.iter().map(|ts| (0..ts.len()).filter(|&j| ts[j].status == TieStatus::Accepted).collect()).collect();
    let targets: Vec<Vec<MountTarget>> = cloud
        .iter()
        .zip(&used_cloud)
        .map(|(ts, u)| u.iter().map(|&j| target(ts[j].pixel, ts[j].line, ts[j].world)).collect())
        .collect();
    let controls: Vec<Vec<MountTarget>> = images
        .iter()
        .map(|im| im.targets.iter().filter(|t| t.role == TargetRole::Control).cloned().collect())
        .collect();
    // the targets' weights at each image's own solution (as its own calibration's)
    let control_weights: Vec<f64> = images
        .iter()
        .zip(&controls)
        .flat_map(|(im, ts)| {
            let at = im.poses.with_mount(im.own.mount);
            ts.iter()
                .flat_map(move |t| target_sigmas(im.cam, &at, t, &params.mount).map(|s| 1.0 / s))
                .collect::<Vec<_>>()
        })
        .collect();
    let mut warnings = Vec::new();
    let mut point: [f64; N] = point_of(&images.iter().map(|im| im.own.mount).collect::<Vec<_>>());
    let mut pair_sigma: Vec<f64> =
        pairs.iter().map(|ps| ps.ties.first().map_or(0.002, |t| t.tie.sigma_obs_m)).collect();
    let mut last = None;
    for round in 0..=params.rounds {
        // the used pair ties (the pairs with enough)
        let used: Vec<Vec<usize>> = pairs
            .iter()
            .map(|ps| (0..ps.ties.len()).filter(|&j| ps.ties[j].tie.status == TieStatus::Accepted).collect())
            .collect();
        let mut weights = Vec::new();
        for (m, ts) in targets.iter().enumerate() {
            let s = images[m].own.tie_sigma_m;
            let w = 1.0 / (s * s + traj * traj).sqrt();
            weights.extend(std::iter::repeat_n(w, 2 * ts.len()));
        }
        weights.extend(&control_weights);
        let mut problem_pairs = Vec::new();
        for (q, ps) in pairs.iter().enumerate() {
            if used[q].len() < params.min_pair_ties {
                continue;
            }
            weights.extend(std::iter::repeat_n(1.0 / pair_sigma[q], 2 * used[q].len()));
            problem_pairs.push((ps.a, ps.b, used[q].iter().map(|&j| ps.ties[j].clone()).collect::<Vec<_>>()));
        }
        let mut problem = Problem {
            images,
            surface,
            cloud: targets.clone(),
            controls: controls.clone(),
            pairs: problem_pairs,
            weights,
        };
        let c0 = problem.cost(&point);
        let min = lsq::minimise(&mut problem, point, c0, &mut Damping::default(), &JOINT_LM);
        point = min.point;
        let mounts = mounts_of(&point, images.len());
        let poses: Vec<MountedPoses> = images.iter().zip(&mounts).map(|(im, m)| im.poses.with_mount(*m)).collect();
        // the pair ties' residuals, sigma, rejection
        for (q, ps) in pairs.iter_mut().enumerate() {
            if used[q].len() < params.min_pair_ties {
                // not adjusted: no residuals, no rejection
                continue;
            }
            let (ia, ib) = (&images[ps.a], &images[ps.b]);
            let res: Vec<(usize, [f64; 2])> = used[q]
                .iter()
                .map(|&j| (j, pair_residual((ia.cam, &poses[ps.a]), (ib.cam, &poses[ps.b]), surface, &ps.ties[j])))
                .collect();
            if round == params.rounds {
                for (j, r) in &res {
                    ps.ties[*j].tie.residual_m = Some(*r);
                }
                continue;
            }
            let mut abs: Vec<f64> = res.iter().flat_map(|(_, r)| [r[0].abs(), r[1].abs()]).collect();
            if abs.is_empty() {
                continue;
            }
            abs.sort_by(f64::total_cmp);
            pair_sigma[q] = (1.4826 * abs[abs.len() / 2]).max(2.5e-4);
            let limit = params.reject_sigmas * pair_sigma[q];
            for (j, r) in &res {
                if r[0].abs().max(r[1].abs()) > limit {
                    ps.ties[*j].tie.status = TieStatus::Outlier;
                }
            }
        }
        if round == params.rounds {
            last = Some((min.iterations, problem, mounts, poses));
        }
    }
    let (iterations, problem, mounts, poses) = last?;
    // the cloud ties' residuals under the joint solution
    let mut residuals = Vec::new();
    for (m, (ts, u)) in cloud.iter_mut().zip(&used_cloud).enumerate() {
        let mut v = Vec::new();
        for (&j, t) in u.iter().zip(&targets[m]) {
            let (a, b) = mount_residual(images[m].cam, &poses[m], t);
            ts[j].residual_m = Some([a, b]);
            v.push([a, b]);
        }
        residuals.push((images[m].id.to_string(), TypeResiduals { kind: "tie", n: v.len(), rms_m: rms2(&v) }));
        for (kind, role) in [("target", TargetRole::Control), ("check target", TargetRole::Check)] {
            let v: Vec<[f64; 2]> = images[m]
                .targets
                .iter()
                .filter(|t| t.role == role)
                .map(|t| {
                    let (a, b) = mount_residual(images[m].cam, &poses[m], t);
                    [a, b]
                })
                .collect();
            if !v.is_empty() {
                residuals.push((images[m].id.to_string(), TypeResiduals { kind, n: v.len(), rms_m: rms2(&v) }));
            }
        }
    }
    let mut pair_counts = Vec::new();
    for (q, ps) in pairs.iter().enumerate() {
        let accepted = ps.ties.iter().filter(|t| t.tie.status == TieStatus::Accepted).count();
        pair_counts.push((accepted, ps.ties.len(), pair_sigma[q]));
        let name = format!("{}/{}", images[ps.a].id, images[ps.b].id);
        if accepted < params.min_pair_ties {
            let (lo, hi) = ps.ties.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), t| {
                (a.min(t.tie.chainage_m), b.max(t.tie.chainage_m))
            });
            let range =
                if lo.is_finite() { format!(" at chainages {lo:.1}-{hi:.1} m") } else { " (no patch matched)".into() };
            warnings.push(format!(
                "images {name}: {accepted} of {} image-to-image ties accepted{range} (at least {} needed): the pair is not used",
                ps.ties.len(),
                params.min_pair_ties
            ));
            continue;
        }
        let v: Vec<[f64; 2]> = ps.ties.iter().filter_map(|t| t.tie.residual_m).collect();
        residuals.push((name, TypeResiduals { kind: "image-image", n: v.len(), rms_m: rms2(&v) }));
    }
    // indicative standard deviations
    let (_, j) = problem.jacobian(&point);
    let jm = DMatrix::from_fn(j.len(), N, |r, c| j[r][c] * problem.weights[r]);
    let cov = (jm.transpose() * &jm).try_inverse()?;
    let inflate = images.iter().map(|im| im.own.tie_correlation.1).fold(1.0, f64::max);
    let std = (0..images.len())
        .map(|m| MountStd {
            lever_arm_m: [0, 1, 2].map(|q| cov[(6 * m + q, 6 * m + q)].max(0.0).sqrt() * inflate),
            boresight_deg: [0, 1, 2]
                .map(|q| cov[(6 * m + 3 + q, 6 * m + 3 + q)].max(0.0).sqrt().to_degrees() * inflate),
        })
        .collect();
    Some(JointCalibration { mounts, std, residuals, pairs: pair_counts, warnings, iterations })
}
