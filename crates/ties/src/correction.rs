//! A smooth correction of the body's position along the run, estimated
//! with every image's mounting from the ties (issue 16, part 3's option;
//! docs/ties.md, "A smooth correction of the trajectory").
//!
//! The cloud is the reference (adjusted to control); the INS position is
//! not. All images hang from one body, so a body-position error moves
//! every image's ties at that time alike: knots every `knot_s` over the
//! images' time span, three world components each, linear in time between
//! them; the corrected body position is the INS position plus
//! `correction(t)`. Moving the body by `c` moves each camera by `c` with
//! its attitude unchanged, so an image-to-cloud tie's residual under the
//! corrected trajectory is its residual at the world point `w - c(t)`
//! (exact: `mount_residual` transforms the point into the camera).
//!
//! The prior is the INS's stated error model, a first-order Gauss-Markov
//! process: `x_0 ~ N(0, s^2)`, `x_{k+1} - rho x_k ~ N(0, s^2 (1 - rho^2))`,
//! `rho = exp(-knot_s / tau)`, per axis. These rows also fix the near-null
//! space between a constant correction and the lever arms.
//!
//! The cloud ties are weighted by their own sigma alone (the image's
//! re-estimated `tie_sigma_m`, which is the ties' scatter less the
//! trajectory's share): the trajectory's error is estimated now, not added
//! to them as [`crate::joint`] and [`crate::adjust`] do. Controls keep
//! their a-priori error (`target_sigmas`, without the trajectory's share,
//! as in the joint adjustment). Image-to-image ties: pixel `a` cast from
//! A's corrected ray on the lining, its residual in B at B's corrected
//! pose.
//!
//! The solver: Gauss-Newton on the dense normal equations (`6 x images +
//! 3 x knots` unknowns, ~100 on the 200 m run; the const-generic
//! `geometry::lsq` driver's `N x N` arrays do not fit that on the stack),
//! a step halved until the cost falls. The ties' statuses are kept as
//! their own (or joint) calibration left them: no new rejection. Each row
//! touches one image's six mounting columns and the two knots around its
//! line's time (`d(residual)/d(body)` by central differences on the
//! point, times the interpolation weights), so the normal equations are
//! accumulated row by row.
//!
//! Standard deviations: `sqrt(diag(N^-1))` times the largest of the
//! images' tie-correlation factors, as [`crate::joint`]: indicative.

use crate::adjust::TypeResiduals;
use crate::joint::{mount_of, residual_in_b, rms2, JointImage, PairSet};
use crate::matching::{Tie, TieStatus};
use crate::raster::Surface;
use nalgebra::{DMatrix, DVector};
use tunnelrecon_camera::calibrate::mount::{mount_residual, target_sigmas, MountParams, MountStd, MountTarget};
use tunnelrecon_camera::trajectory::{Mount, MountedPoses};
use tunnelrecon_camera::{LinePoses, TargetRole};
use tunnelrecon_geometry::v3::{add, sub};

/// Parameters of [`adjust_with_correction`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CorrectionParams {
    /// knot spacing (s, default 0.5)
    pub knot_s: f64,
    /// the INS position's sd per axis (m, default 0.003: `JointParams::trajectory_sigma_m`)
    pub sigma_m: f64,
    /// the INS error's correlation time (s, default 1)
    pub tau_s: f64,
    /// Gauss-Newton iterations at most (default 10)
    pub iterations: usize,
    /// the targets' a-priori errors (default `MountParams::default()`)
    pub mount: MountParams,
}

impl Default for CorrectionParams {
    fn default() -> Self {
        CorrectionParams { knot_s: 0.5, sigma_m: 0.003, tau_s: 1.0, iterations: 10, mount: MountParams::default() }
    }
}

/// The body-position correction: knot `k` at `t0_s + k knot_s`, linear
/// between knots, the end knots' values beyond them.
#[derive(Debug, Clone, PartialEq)]
pub struct TrajectoryCorrection {
    /// the first knot's time (s)
    pub t0_s: f64,
    /// knot spacing (s)
    pub knot_s: f64,
    /// per knot the correction (world x, y, z; m)
    pub knots: Vec<[f64; 3]>,
    /// per knot its standard deviation (m; indicative: module docs)
    pub sd_m: Vec<[f64; 3]>,
}

impl TrajectoryCorrection {
    /// The knot before `t` and the weights of it and the next (the end
    /// knots' values beyond the ends).
    fn weights(&self, t: f64) -> (usize, f64, f64) {
        let n = self.knots.len();
        if n < 2 {
            return (0, 1.0, 0.0);
        }
        let u = ((t - self.t0_s) / self.knot_s).clamp(0.0, (n - 1) as f64);
        let k = (u.floor() as usize).min(n - 2);
        let f = u - k as f64;
        (k, 1.0 - f, f)
    }
    /// The correction at time `t` (m; zero without knots).
    pub fn at(&self, t: f64) -> [f64; 3] {
        if self.knots.is_empty() {
            return [0.0; 3];
        }
        let (k, a, b) = self.weights(t);
        let next = self.knots.get(k + 1).copied().unwrap_or([0.0; 3]);
        [0, 1, 2].map(|q| a * self.knots[k][q] + b * next[q])
    }
}

/// The solution.
#[derive(Debug, Clone, PartialEq)]
pub struct CorrectedCalibration {
    /// per image (the input order): the mounting on the corrected trajectory
    pub mounts: Vec<Mount>,
    /// per image: its standard deviations (indicative)
    pub std: Vec<MountStd>,
    /// the correction
    pub correction: TrajectoryCorrection,
    /// per image: the residuals of its image-to-cloud ties (`tie`) and
    /// targets (`target`, `check target`); per pair (`image-image`, `A/B`)
    pub residuals: Vec<(String, TypeResiduals)>,
    /// Gauss-Newton iterations
    pub iterations: usize,
}

/// One row pair's contribution: its residuals (2), per residual the
/// derivatives by the mounting of one or two images (image, 6 values) and
/// by the body position at one or two times (time, 3 values).
struct Row {
    r: [f64; 2],
    w: [f64; 2],
    mount: Vec<(usize, [[f64; 6]; 2])>,
    body: Vec<(f64, [[f64; 3]; 2])>,
}

const H_LEVER: f64 = 1e-6;
const H_ANGLE: f64 = 1e-7;
const H_BODY: f64 = 1e-6;

fn shifted(t: &MountTarget, c: [f64; 3]) -> MountTarget {
    MountTarget { world: sub(t.world, c), ..t.clone() }
}

/// An image-to-image tie's residual with image A's body moved by `ca`
/// and B's by `cb`: A's ray from its moved origin cast on the lining, the
/// point's residual in B at its moved pose (the point moved by `-cb`).
fn pair_residual_moved(
    (ia, pa, ca): (&JointImage<'_>, &MountedPoses, [f64; 3]),
    (ib, pb, cb): (&JointImage<'_>, &MountedPoses, [f64; 3]),
    surface: &dyn Surface,
    t: &crate::pairs::PairTie,
) -> [f64; 2] {
    residual_in_b(ib.cam, pb, t, pair_cast_moved(ia, pa, ca, surface, t).map(|h| sub(h, cb)))
}

/// A's ray of an image-to-image tie from its origin moved by `ca`, cast on
/// the lining (what [`pair_residual_moved`] casts; kept when only B moves).
fn pair_cast_moved(
    ia: &JointImage<'_>,
    pa: &MountedPoses,
    ca: [f64; 3],
    surface: &dyn Surface,
    t: &crate::pairs::PairTie,
) -> Option<[f64; 3]> {
    let (o, d) = crate::matching::ray(ia.cam, pa, t.tie.pixel, t.tie.line);
    surface.cast(add(o, ca), d)
}

/// The observations, fixed over the iterations.
struct Problem<'a> {
    images: &'a [JointImage<'a>],
    surface: &'a dyn Surface,
    /// per image: its used cloud ties and their weight
    cloud: Vec<(Vec<MountTarget>, f64)>,
    /// per image: its controls and their weights (across, along)
    controls: Vec<Vec<(MountTarget, [f64; 2])>>,
    /// pairs: (a, b, accepted ties, weight)
    pairs: Vec<(usize, usize, Vec<crate::pairs::PairTie>, f64)>,
}

impl Problem<'_> {
    /// The poses of every image at `p`, and per image its poses with each
    /// mounting parameter moved by `+h` and `-h`.
    fn poses(&self, p: &[f64]) -> (Vec<MountedPoses>, Vec<Vec<[MountedPoses; 2]>>) {
        let at: Vec<MountedPoses> =
            self.images.iter().enumerate().map(|(m, im)| im.poses.with_mount(mount_of(p, m))).collect();
        let moved = self
            .images
            .iter()
            .enumerate()
            .map(|(m, im)| {
                (0..6)
                    .map(|q| {
                        let h = if q < 3 { H_LEVER } else { H_ANGLE };
                        [h, -h].map(|d| {
                            let mut x = p.to_vec();
                            x[6 * m + q] += d;
                            im.poses.with_mount(mount_of(&x, m))
                        })
                    })
                    .collect()
            })
            .collect();
        (at, moved)
    }

    /// Every row at `p` with correction `c` (derivatives when `moved`).
    fn rows(
        &self,
        poses: &[MountedPoses],
        moved: Option<&[Vec<[MountedPoses; 2]>]>,
        c: &TrajectoryCorrection,
    ) -> Vec<Row> {
        let mut out = Vec::new();
        for (m, im) in self.images.iter().enumerate() {
            let obs = self.cloud[m].0.iter().map(|t| (t, [self.cloud[m].1; 2]));
            let ctl = self.controls[m].iter().map(|(t, w)| (t, *w));
            for (t, w) in obs.chain(ctl) {
                let time = poses[m].time_of_line(t.line);
                let cw = c.at(time);
                let res = |pm: &MountedPoses, d: [f64; 3]| {
                    let (a, b) = mount_residual(im.cam, pm, &shifted(t, add(cw, d)));
                    [a, b]
                };
                let r = res(&poses[m], [0.0; 3]);
                let (mut dm, mut db) = ([[0.0; 6]; 2], [[0.0; 3]; 2]);
                if let Some(moved) = moved {
                    for q in 0..6 {
                        let h = if q < 3 { H_LEVER } else { H_ANGLE };
                        let (a, b) = (res(&moved[m][q][0], [0.0; 3]), res(&moved[m][q][1], [0.0; 3]));
                        for i in 0..2 {
                            dm[i][q] = (a[i] - b[i]) / (2.0 * h);
                        }
                    }
                    for q in 0..3 {
                        let mut d = [0.0; 3];
                        d[q] = H_BODY;
                        let a = res(&poses[m], d);
                        d[q] = -H_BODY;
                        let b = res(&poses[m], d);
                        for i in 0..2 {
                            db[i][q] = (a[i] - b[i]) / (2.0 * H_BODY);
                        }
                    }
                }
                out.push(Row { r, w, mount: vec![(m, dm)], body: vec![(time, db)] });
            }
        }
        for (a, b, ts, w) in &self.pairs {
            let (ia, ib) = (&self.images[*a], &self.images[*b]);
            for t in ts {
                let (ta, tb) = (poses[*a].time_of_line(t.tie.line), poses[*b].time_of_line(t.b.1));
                let (ca, cb) = (c.at(ta), c.at(tb));
                // A's ray from its corrected origin; the point's residual in B at B's corrected pose
                let res = |pa: &MountedPoses, pb: &MountedPoses, da: [f64; 3], db: [f64; 3]| {
                    pair_residual_moved((ia, pa, add(ca, da)), (ib, pb, add(cb, db)), self.surface, t)
                };
                let r = res(&poses[*a], &poses[*b], [0.0; 3], [0.0; 3]);
                let (mut dma, mut dmb, mut dba, mut dbb) = ([[0.0; 6]; 2], [[0.0; 6]; 2], [[0.0; 3]; 2], [[0.0; 3]; 2]);
                if let Some(moved) = moved {
                    // B's columns: A's cast at A's pose is the same in every one
                    let hit_a = pair_cast_moved(ia, &poses[*a], add(ca, [0.0; 3]), self.surface, t);
                    let res_b = |pb: &MountedPoses, db: [f64; 3]| {
                        residual_in_b(ib.cam, pb, t, hit_a.map(|h| sub(h, add(cb, db))))
                    };
                    for q in 0..6 {
                        let h = if q < 3 { H_LEVER } else { H_ANGLE };
                        let z = [0.0; 3];
                        let (x, y) = (res(&moved[*a][q][0], &poses[*b], z, z), res(&moved[*a][q][1], &poses[*b], z, z));
                        let (u, v) = (res_b(&moved[*b][q][0], z), res_b(&moved[*b][q][1], z));
                        for i in 0..2 {
                            dma[i][q] = (x[i] - y[i]) / (2.0 * h);
                            dmb[i][q] = (u[i] - v[i]) / (2.0 * h);
                        }
                    }
                    for q in 0..3 {
                        let mut d = [0.0; 3];
                        d[q] = H_BODY;
                        let e = d.map(|x| -x);
                        let z = [0.0; 3];
                        let (x, y) = (res(&poses[*a], &poses[*b], d, z), res(&poses[*a], &poses[*b], e, z));
                        let (u, v) = (res_b(&poses[*b], d), res_b(&poses[*b], e));
                        for i in 0..2 {
                            dba[i][q] = (x[i] - y[i]) / (2.0 * H_BODY);
                            dbb[i][q] = (u[i] - v[i]) / (2.0 * H_BODY);
                        }
                    }
                }
                out.push(Row { r, w: [*w; 2], mount: vec![(*a, dma), (*b, dmb)], body: vec![(ta, dba), (tb, dbb)] });
            }
        }
        out
    }
}

/// The prior rows of the knots (whitened): per axis `x_0 / s` and
/// `(x_{k+1} - rho x_k) / (s sqrt(1 - rho^2))`; as (coefficients by knot, value).
fn prior_rows(knots: &[[f64; 3]], p: &CorrectionParams) -> Vec<(Vec<(usize, f64)>, f64)> {
    let rho = (-p.knot_s / p.tau_s).exp();
    let s1 = p.sigma_m * (1.0 - rho * rho).sqrt();
    let mut rows = Vec::new();
    for q in 0..3 {
        rows.push((vec![(q, 1.0 / p.sigma_m)], knots[0][q] / p.sigma_m));
        for k in 0..knots.len().saturating_sub(1) {
            rows.push((
                vec![(3 * (k + 1) + q, 1.0 / s1), (3 * k + q, -rho / s1)],
                (knots[k + 1][q] - rho * knots[k][q]) / s1,
            ));
        }
    }
    rows
}

fn cost(rows: &[Row], knots: &[[f64; 3]], p: &CorrectionParams) -> f64 {
    let obs: f64 = rows.iter().map(|r| (r.r[0] * r.w[0]).powi(2) + (r.r[1] * r.w[1]).powi(2)).sum();
    obs + prior_rows(knots, p).iter().map(|(_, v)| v * v).sum::<f64>()
}

/// The normal equations `(J^T W J, J^T W r)` of `rows` and the prior.
fn normal(
    rows: &[Row],
    c: &TrajectoryCorrection,
    n_mount: usize,
    p: &CorrectionParams,
) -> (DMatrix<f64>, DVector<f64>) {
    let n = n_mount + 3 * c.knots.len();
    let (mut a, mut g) = (DMatrix::<f64>::zeros(n, n), DVector::<f64>::zeros(n));
    for row in rows {
        for i in 0..2 {
            // the row's nonzero columns and values (weighted)
            let mut cols: Vec<(usize, f64)> = Vec::with_capacity(18);
            for (m, d) in &row.mount {
                cols.extend((0..6).map(|q| (6 * m + q, d[i][q] * row.w[i])));
            }
            for (t, d) in &row.body {
                let (k, wa, wb) = c.weights(*t);
                for q in 0..3 {
                    cols.push((n_mount + 3 * k + q, d[i][q] * wa * row.w[i]));
                    if c.knots.len() > 1 {
                        cols.push((n_mount + 3 * (k + 1) + q, d[i][q] * wb * row.w[i]));
                    }
                }
            }
            let r = row.r[i] * row.w[i];
            for &(x, vx) in &cols {
                g[x] += vx * r;
                for &(y, vy) in &cols {
                    a[(x, y)] += vx * vy;
                }
            }
        }
    }
    for (coef, v) in prior_rows(&c.knots, p) {
        for &(x, vx) in &coef {
            g[n_mount + x] += vx * v;
            for &(y, vy) in &coef {
                a[(n_mount + x, n_mount + y)] += vx * vy;
            }
        }
    }
    (a, g)
}

/// The mountings of `images` and the body-position correction from each
/// image's accepted image-to-cloud ties `cloud[m]` (their residuals
/// replaced by the solution's), its controls, and the accepted ties of
/// `pairs` (each with its sigma, m), from mountings `start`. `None` when
/// the inputs' lengths differ, there are no images, or the normal
/// equations are singular.
pub fn adjust_with_correction(
    images: &[JointImage<'_>],
    start: &[Mount],
    cloud: &mut [Vec<Tie>],
    pairs: &[(PairSet, f64)],
    surface: &dyn Surface,
    params: &CorrectionParams,
) -> Option<CorrectedCalibration> {
    if images.is_empty() || start.len() != images.len() || cloud.len() != images.len() {
        return None;
    }
    let target = |pixel, line, world| MountTarget { id: String::new(), pixel, line, world, role: TargetRole::Control };
    let used: Vec<Vec<usize>> =
        cloud.iter().map(|ts| (0..ts.len()).filter(|&j| ts[j].status == TieStatus::Accepted).collect()).collect();
    let problem = Problem {
        images,
        surface,
        cloud: images
            .iter()
            .zip(cloud.iter().zip(&used))
            .map(|(im, (ts, u))| {
                (u.iter().map(|&j| target(ts[j].pixel, ts[j].line, ts[j].world)).collect(), 1.0 / im.own.tie_sigma_m)
            })
            .collect(),
        controls: images
            .iter()
            .zip(start)
            .map(|(im, m)| {
                let at = im.poses.with_mount(*m);
                im.targets
                    .iter()
                    .filter(|t| t.role == TargetRole::Control)
                    .map(|t| (t.clone(), target_sigmas(im.cam, &at, t, &params.mount).map(|s| 1.0 / s)))
                    .collect()
            })
            .collect(),
        pairs: pairs
            .iter()
            .map(|(ps, s)| {
                let ts = ps.ties.iter().filter(|t| t.tie.status == TieStatus::Accepted).cloned().collect();
                (ps.a, ps.b, ts, 1.0 / s)
            })
            .collect(),
    };
    // the knots over the images' time span
    let (mut t0, mut t1) = (f64::INFINITY, f64::NEG_INFINITY);
    for im in images {
        let l = im.poses.lines();
        for t in [im.poses.time_of_line(l.start), im.poses.time_of_line(l.end)] {
            (t0, t1) = (t0.min(t), t1.max(t));
        }
    }
    let n_knots = ((t1 - t0) / params.knot_s).ceil().max(1.0) as usize + 1;
    let mut corr =
        TrajectoryCorrection { t0_s: t0, knot_s: params.knot_s, knots: vec![[0.0; 3]; n_knots], sd_m: Vec::new() };
    let n_mount = 6 * images.len();
    let mut p: Vec<f64> = start
        .iter()
        .flat_map(|m| {
            [0, 1, 2].map(|q| m.lever_arm_m[q]).into_iter().chain([0, 1, 2].map(|q| m.boresight_deg[q].to_radians()))
        })
        .collect();
    let mut iterations = 0;
    let mut a_last = None;
    for it in 0..params.iterations {
        let (at, moved) = problem.poses(&p);
        let rows = problem.rows(&at, Some(&moved), &corr);
        let c0 = cost(&rows, &corr.knots, params);
        let (a, g) = normal(&rows, &corr, n_mount, params);
        let step = a.clone().cholesky()?.solve(&(-g));
        a_last = Some(a);
        iterations = it + 1;
        // halve the step until the cost falls
        let mut f = 1.0;
        let mut moved_on = false;
        for _ in 0..8 {
            let x: Vec<f64> = (0..n_mount).map(|q| p[q] + f * step[q]).collect();
            let mut c = corr.clone();
            for (k, kn) in c.knots.iter_mut().enumerate() {
                for q in 0..3 {
                    kn[q] += f * step[n_mount + 3 * k + q];
                }
            }
            let at: Vec<MountedPoses> =
                problem.images.iter().enumerate().map(|(m, im)| im.poses.with_mount(mount_of(&x, m))).collect();
            let c1 = cost(&problem.rows(&at, None, &c), &c.knots, params);
            if c1 <= c0 {
                (p, corr) = (x, c);
                moved_on = true;
                break;
            }
            f *= 0.5;
        }
        let size = (0..n_mount)
            .map(|q| if q % 6 < 3 { step[q].abs() } else { step[q].abs() * 5.0 })
            .chain((n_mount..step.len()).map(|q| step[q].abs()))
            .fold(0.0, f64::max);
        if !moved_on || f * size < 1e-8 {
            break;
        }
    }
    let cov = a_last?.try_inverse()?;
    let inflate = images.iter().map(|im| im.own.tie_correlation.1).fold(1.0, f64::max);
    let sd = |q: usize| cov[(q, q)].max(0.0).sqrt() * inflate;
    corr.sd_m = (0..corr.knots.len()).map(|k| [0, 1, 2].map(|q| sd(n_mount + 3 * k + q))).collect();
    let mounts: Vec<Mount> = (0..images.len()).map(|m| mount_of(&p, m)).collect();
    let std = (0..images.len())
        .map(|m| MountStd {
            lever_arm_m: [0, 1, 2].map(|q| sd(6 * m + q)),
            boresight_deg: [0, 1, 2].map(|q| sd(6 * m + 3 + q).to_degrees()),
        })
        .collect();
    // the residuals under the solution
    let poses: Vec<MountedPoses> = images.iter().zip(&mounts).map(|(im, m)| im.poses.with_mount(*m)).collect();
    let mut residuals = Vec::new();
    for (m, im) in images.iter().enumerate() {
        let res = |t: &MountTarget| {
            let (a, b) = mount_residual(im.cam, &poses[m], &shifted(t, corr.at(poses[m].time_of_line(t.line))));
            [a, b]
        };
        let mut v = Vec::new();
        for (&j, t) in used[m].iter().zip(&problem.cloud[m].0) {
            let r = res(t);
            cloud[m][j].residual_m = Some(r);
            v.push(r);
        }
        residuals.push((im.id.to_string(), TypeResiduals { kind: "tie", n: v.len(), rms_m: rms2(&v) }));
        for (kind, role) in [("target", TargetRole::Control), ("check target", TargetRole::Check)] {
            let v: Vec<[f64; 2]> = im.targets.iter().filter(|t| t.role == role).map(res).collect();
            if !v.is_empty() {
                residuals.push((im.id.to_string(), TypeResiduals { kind, n: v.len(), rms_m: rms2(&v) }));
            }
        }
    }
    for (a, b, ts, _) in &problem.pairs {
        let (ia, ib) = (&images[*a], &images[*b]);
        let v: Vec<[f64; 2]> = ts
            .iter()
            .map(|t| {
                let ca = corr.at(poses[*a].time_of_line(t.tie.line));
                let cb = corr.at(poses[*b].time_of_line(t.b.1));
                pair_residual_moved((ia, &poses[*a], ca), (ib, &poses[*b], cb), surface, t)
            })
            .collect();
        let name = format!("{}/{}", ia.id, ib.id);
        residuals.push((name, TypeResiduals { kind: "image-image", n: v.len(), rms_m: rms2(&v) }));
    }
    Some(CorrectedCalibration { mounts, std, correction: corr, residuals, iterations })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_correction_is_linear_between_knots_and_flat_beyond_them() {
        let c = TrajectoryCorrection {
            t0_s: 10.0,
            knot_s: 0.5,
            knots: vec![[0.0, 1.0, 2.0], [1.0, 1.0, 0.0], [3.0, 0.0, 0.0]],
            sd_m: Vec::new(),
        };
        assert_eq!(c.at(10.25), [0.5, 1.0, 1.0]);
        assert_eq!(c.at(10.75), [2.0, 0.5, 0.0]);
        assert_eq!(c.at(9.0), [0.0, 1.0, 2.0]);
        assert_eq!(c.at(12.0), [3.0, 0.0, 0.0]);
        assert_eq!(c.at(11.0), [3.0, 0.0, 0.0]);
    }

    /// The prior's rows are the Gauss-Markov process's whitening: for a
    /// stationary path its cost per knot is ~1 per axis.
    #[test]
    fn the_prior_rows_whiten_a_gauss_markov_path() {
        let p = CorrectionParams::default();
        let rho = (-p.knot_s / p.tau_s).exp();
        // a seeded path of the process (a fixed LCG, Box-Muller)
        let mut s = 12345u64;
        let mut u = || {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            ((s >> 11) as f64 + 0.5) / (1u64 << 53) as f64
        };
        let mut g = || (-2.0 * u().ln()).sqrt() * (2.0 * std::f64::consts::PI * u()).cos();
        let mut knots = vec![[0.0; 3]; 4000];
        knots[0] = [g() * p.sigma_m, g() * p.sigma_m, g() * p.sigma_m];
        for k in 1..knots.len() {
            for q in 0..3 {
                knots[k][q] = rho * knots[k - 1][q] + p.sigma_m * (1.0 - rho * rho).sqrt() * g();
            }
        }
        let c = cost(&[], &knots, &p) / (3.0 * knots.len() as f64);
        assert!((c - 1.0).abs() < 0.05, "{c}");
    }
}
