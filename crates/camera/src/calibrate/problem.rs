//! The calibration's least-squares problem: the residuals of the control
//! targets (hit point minus target, section metres), their analytic
//! Jacobian, and the Levenberg-Marquardt run on them ([`tunnelrecon_geometry::lsq`]).

use super::Target;
use crate::model::{pixel_on_profile, Intrinsics, SensorPose};
use tunnelrecon_geometry::lsq::{self, Accept, Damping, LeastSquares, LmParams, NormalEquations, StopRule, Trial};
use tunnelrecon_geometry::Profile;

/// A control target and the lining's profile in its section (one profile
/// for every target on a prismatic lining; the profile at the target's
/// chainage on a lining that changes along the tunnel).
#[derive(Clone, Copy)]
pub(super) struct Control<'a> {
    pub(super) target: &'a Target,
    pub(super) section: &'a dyn Profile,
}

impl std::ops::Deref for Control<'_> {
    type Target = Target;
    fn deref(&self) -> &Target {
        self.target
    }
}

/// The control targets of one image under one camera and profile.
pub(super) struct Problem<'a> {
    /// the profile that bounds the sensor (inside tests, the grid's box)
    pub(super) profile: &'a dyn Profile,
    pub(super) cam: Intrinsics,
    pub(super) controls: Vec<Control<'a>>,
    /// residual evaluations so far (the result reports them)
    pub(super) evaluations: std::cell::Cell<usize>,
}

const MISS_PENALTY_M: f64 = 10.0;

impl Problem<'_> {
    pub(super) fn residuals(&self, p: &SensorPose) -> Vec<f64> {
        self.evaluations.set(self.evaluations.get() + 1);
        let mut r = Vec::with_capacity(2 * self.controls.len());
        for t in &self.controls {
            match pixel_on_profile(t.section, &self.cam, p, t.pixel) {
                Ok(h) => {
                    r.push(h[0] - t.target_in_sensor[0]);
                    r.push(h[1] - t.target_in_sensor[1]);
                }
                Err(_) => {
                    r.push(MISS_PENALTY_M);
                    r.push(MISS_PENALTY_M);
                }
            }
        }
        r
    }
    pub(super) fn fitness(&self, p: &SensorPose) -> f64 {
        let r = self.residuals(p);
        (r.iter().map(|v| v * v).sum::<f64>() / self.controls.len() as f64).sqrt()
    }
    /// The best axis angle for a position, in closed form: the circular
    /// mean of the angle to each target minus its pixel's offset angle.
    pub(super) fn theta_for(&self, x: f64, y: f64) -> f64 {
        let (mut s, mut c) = (0.0, 0.0);
        for t in &self.controls {
            let a = (t.target_in_sensor[1] - y).atan2(t.target_in_sensor[0] - x) - self.cam.offset_angle(t.pixel);
            s += a.sin();
            c += a.cos();
        }
        s.atan2(c)
    }
    /// Residuals and their analytic Jacobian: a hit `h = S + t d(beta)` on
    /// the profile moves with a parameter `q` by `dh = dS + t dd + dt d`, and
    /// staying on the curve (`n . dh = 0`, `n` its normal) gives `dt`.
    pub(super) fn jacobian(&self, p: &SensorPose) -> (Vec<f64>, Vec<[f64; 3]>) {
        self.evaluations.set(self.evaluations.get() + 1);
        let mut r = Vec::with_capacity(2 * self.controls.len());
        let mut j = Vec::with_capacity(2 * self.controls.len());
        for t in &self.controls {
            let b = self.cam.beta(p, t.pixel);
            let d = [b.cos(), b.sin()];
            let o = [p.x_s_m, p.y_s_m];
            match t.section.ray_param(o, d) {
                Some(s) => {
                    let h = [o[0] + s * d[0], o[1] + s * d[1]];
                    let n = t.section.normal_at(h);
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
                    r.push(h[0] - t.target_in_sensor[0]);
                    r.push(h[1] - t.target_in_sensor[1]);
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
    pub(super) fn lm(&self, start: SensorPose) -> SensorPose {
        let cost: f64 = self.residuals(&start).iter().map(|v| v * v).sum();
        lsq::minimise(&mut PoseFit(self), start, cost, &mut Damping::default(), &POSE_LM).point
    }
}

/// The pose LM's settings: strictly lower costs; stop when no coordinate
/// moves by 1e-10 m (the angle weighted by 5 m, about the lining's
/// distance) or the cost falls by less than 1e-12 of itself.
const POSE_LM: LmParams = LmParams {
    max_iterations: 100,
    lambda_limit: 1e12,
    accept: Accept::Lower,
    stop: StopRule::StepOrRelativeDecrease { step: 1e-10, relative: 1e-12 },
};

/// The pose of one image as a least-squares problem for [`lsq::minimise`].
struct PoseFit<'p, 'a>(&'p Problem<'a>);

impl LeastSquares<3> for PoseFit<'_, '_> {
    type Point = SensorPose;
    fn normal_equations(&mut self, p: &SensorPose) -> NormalEquations<3> {
        let (r, j) = self.0.jacobian(p);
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
        // the cost is the last accepted trial's (the residuals are not summed twice)
        NormalEquations { jtj, jtr, cost: None }
    }
    fn trial(&mut self, p: &SensorPose, step: &[f64; 3]) -> Option<Trial<SensorPose>> {
        let point = SensorPose { x_s_m: p.x_s_m + step[0], y_s_m: p.y_s_m + step[1], theta_rad: p.theta_rad + step[2] };
        let cost: f64 = self.0.residuals(&point).iter().map(|v| v * v).sum();
        Some(Trial { point, cost, step_size: step[0].abs().max(step[1].abs()).max(step[2].abs() * 5.0) })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::calibrate::TargetRole;
    use crate::Direction;
    use tunnelrecon_geometry::Ellipse;

    #[test]
    fn analytic_jacobian_matches_finite_differences() {
        let e = Ellipse::new(0.0, 0.0, 5.113, 5.168, 0.02).unwrap();
        let cam = Intrinsics { k1: 0.02, ..Intrinsics::pinhole(6144, 7.0, 35.0, Direction::Cw) };
        let pose = SensorPose { x_s_m: -1.5, y_s_m: 0.9, theta_rad: 2.6 };
        let ts: Vec<Target> = [100.0, 2500.0, 6000.0]
            .iter()
            .enumerate()
            .map(|(k, &i)| Target {
                id: format!("t{k}"),
                pixel: i,
                line: 0.0,
                target_in_sensor: [-4.0, 2.0],
                chainage_m: 0.0,
                role: TargetRole::Control,
            })
            .collect();
        let controls = ts.iter().map(|target| Control { target, section: &e }).collect();
        let prob = Problem { profile: &e, cam, controls, evaluations: std::cell::Cell::new(0) };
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
