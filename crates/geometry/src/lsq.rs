//! Damped least squares: the one Levenberg-Marquardt step rule and the one
//! driver loop ([`minimise`]) that the ellipse fit ([`crate::odf`]), the
//! robust section fit ([`crate::robust`]), the design placement and the
//! camera calibration share.
//!
//! # Algorithm
//! K. Levenberg, "A method for the solution of certain non-linear problems
//! in least squares", Quart. Appl. Math. 2 (1944) 164-168,
//! doi:10.1090/qam/10666; D. W. Marquardt, "An algorithm for least-squares
//! estimation of nonlinear parameters", J. SIAM 11 (1963) 431-441,
//! doi:10.1137/0111030. The step solves `(J^T J + lambda diag(J^T J)) dq =
//! -J^T r` (Marquardt's scaling, each diagonal floored at 1e-12 so that a
//! parameter the data do not see cannot make the system singular); an
//! accepted step divides `lambda` by 10 (floored at 1e-12), a rejected one
//! multiplies it by 10.
//!
//! # One driver, one documented stop rule
//! [`minimise`] is the Levenberg-Marquardt loop: normal equations at the
//! current point, [`try_steps`] until a damped step is accepted
//! ([`Accept`]), then the [`StopRule`]. Its callers:
//!
//! | caller | accept | stop rule | iterations, lambda limit |
//! |---|---|---|---|
//! | camera calibration (`calibrate/problem.rs`, the pose LM) | [`Accept::Lower`] | [`StopRule::StepOrRelativeDecrease`] `{ step: 1e-10, relative: 1e-12 }` (step: max(dx, dy, 5 dtheta)) | 100, 1e12 |
//! | robust section fit, the final plain-MSE polish ([`crate::robust`]) | [`Accept::NotHigher`] | [`StopRule::StepOrDecreaseOfNewCost`] `{ step: 1e-8, relative: 1e-10 }` (step at the lining, m) | 50, 1e10 (inclusive) |
//!
//! Each caller's results are bit for bit what its own loop gave (same
//! arithmetic, same order of evaluations; the calibration's residual
//! evaluation count is unchanged: `camera`'s and `profile`'s tests and the
//! demo's outputs, `scripts/same-results.sh`).
//!
//! # Why three loops stay their own
//! - The orthogonal-distance ellipse fit ([`crate::odf::fit`]) counts every
//!   damping attempt as an iteration (its `OdfFit::iterations`, printed by
//!   `fit-ellipse` and in profile.json), stops on a *rejected* step that is
//!   already below `step_tolerance`, stops when lambda passes 1e12 after a
//!   rejection (but a singular system then is an error) and reports
//!   [`GeometryError::NoConvergence`](crate::GeometryError) after
//!   `max_iterations` attempts. Driving it by accepted steps would change
//!   its published iteration counts and, on the edge cases, its ellipse;
//!   it shares [`Damping`] instead.
//! - The robust fit's reweighting rounds ([`crate::robust`]) and the
//!   design placement (`crate::design::place`) are iteratively reweighted
//!   least squares: every round new Tukey weights from new residuals, then
//!   one damped step, with an error when the last round still moves. A
//!   weight change is not a step of one cost function, so they are not
//!   [`minimise`]; they share [`try_steps`].

use crate::linalg::solve_spd;

/// Lambda before the first step (1e-3).
pub const LAMBDA_START: f64 = 1e-3;

/// The damping state of one Levenberg-Marquardt run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Damping {
    /// the current damping factor
    pub lambda: f64,
}

impl Default for Damping {
    fn default() -> Self {
        Damping { lambda: LAMBDA_START }
    }
}

impl Damping {
    /// The step of the damped normal equations `jtj dq = -jtr`, `None` when
    /// the damped system is not positive definite.
    pub fn step<const N: usize>(&self, jtj: &[[f64; N]; N], jtr: &[f64; N]) -> Option<[f64; N]> {
        let mut a = *jtj;
        for k in 0..N {
            a[k][k] += self.lambda * jtj[k][k].max(1e-12);
        }
        solve_spd(&a, &jtr.map(|v| -v))
    }
    /// A step was accepted: trust the model more.
    pub fn accepted(&mut self) {
        self.lambda = (self.lambda * 0.1).max(1e-12);
    }
    /// A step was rejected (or the system was singular): damp more.
    pub fn rejected(&mut self) {
        self.lambda *= 10.0;
    }
}

/// Damp until `accept` takes a step: solve, offer the step, and on refusal
/// damp more, while `lambda < lambda_limit`. Returns what `accept` returned
/// for the accepted step, `None` when no damping helps (a minimum).
pub fn try_steps<const N: usize, T>(
    jtj: &[[f64; N]; N],
    jtr: &[f64; N],
    damping: &mut Damping,
    lambda_limit: f64,
    mut accept: impl FnMut([f64; N]) -> Option<T>,
) -> Option<T> {
    while damping.lambda < lambda_limit {
        let Some(step) = damping.step(jtj, jtr) else {
            damping.rejected();
            continue;
        };
        if let Some(t) = accept(step) {
            damping.accepted();
            return Some(t);
        }
        damping.rejected();
    }
    None
}

/// The normal equations of a least-squares problem at a point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NormalEquations<const N: usize> {
    /// `J^T J` (weighted)
    pub jtj: [[f64; N]; N],
    /// `J^T r` (weighted)
    pub jtr: [f64; N],
    /// the cost at the point when the normal equations give it (the steps
    /// are then accepted against it); `None` keeps the cost of the last
    /// accepted step (or the start cost)
    pub cost: Option<f64>,
}

impl<const N: usize> NormalEquations<N> {
    /// Of the Jacobian's rows `j`, the residuals `r` and their weights `w`
    /// (1 / sigma): `J^T W^2 J`, `J^T W^2 r`, the cost `sum (w r)^2`.
    pub fn weighted<R: AsRef<[f64]>>(j: &[R], r: &[f64], w: &[f64]) -> NormalEquations<N> {
        let mut jtj = [[0.0; N]; N];
        let mut jtr = [0.0; N];
        let mut cost = 0.0;
        for ((row, rv), w) in j.iter().zip(r).zip(w) {
            let (row, w2) = (row.as_ref(), w * w);
            cost += w2 * rv * rv;
            for a in 0..N {
                jtr[a] += w2 * row[a] * rv;
                for b in 0..N {
                    jtj[a][b] += w2 * row[a] * row[b];
                }
            }
        }
        NormalEquations { jtj, jtr, cost: Some(cost) }
    }
}

/// A trial point: the current point moved by a damped step.
#[derive(Debug, Clone, PartialEq)]
pub struct Trial<P> {
    /// the moved point
    pub point: P,
    /// its cost
    pub cost: f64,
    /// the step's size in the problem's own measure (metres at the
    /// lining, a scaled maximum of the parameter changes), for the [`StopRule`]
    pub step_size: f64,
}

/// A least-squares problem for [`minimise`]: the parameters are a
/// `Point` (the parameters and anything derived from them that the normal
/// equations reuse), moved by steps of `N` numbers.
pub trait LeastSquares<const N: usize> {
    /// the parameters (and what is cached with them)
    type Point;
    /// The normal equations at `at`.
    fn normal_equations(&mut self, at: &Self::Point) -> NormalEquations<N>;
    /// `from` moved by `step`, with its cost and step size; `None` when
    /// the step leaves the model's domain (the step is rejected).
    fn trial(&mut self, from: &Self::Point, step: &[f64; N]) -> Option<Trial<Self::Point>>;
}

/// Which trial steps are accepted.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum Accept {
    /// a trial whose cost is strictly below the current cost
    Lower,
    /// a trial whose cost is not above the current cost
    NotHigher,
}

impl Accept {
    fn accepts(self, trial: f64, current: f64) -> bool {
        match self {
            Accept::Lower => trial < current,
            Accept::NotHigher => trial <= current,
        }
    }
}

/// When [`minimise`] stops after an accepted step (it also stops when no
/// damping makes a step acceptable, and after `max_iterations` steps).
/// `before` is the cost the step was accepted against, `after` the
/// trial's cost.
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub enum StopRule {
    /// `step_size < step` or `(before - after) / max(before, 1e-300) <
    /// relative`; the normal equations at the new point are computed only
    /// if the loop goes on.
    StepOrRelativeDecrease {
        /// the step size below which the step is negligible
        step: f64,
        /// the relative cost decrease below which the cost has settled
        relative: f64,
    },
    /// `step_size < step` or `before - after <= relative * new`, `new`
    /// the cost of the normal equations at the new point (computed before
    /// the test; the trial's own cost where they give none).
    StepOrDecreaseOfNewCost {
        /// the step size below which the step is negligible
        step: f64,
        /// the cost decrease, relative to the new cost, at or below which
        /// the cost has settled
        relative: f64,
    },
}

/// The loop's settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LmParams {
    /// accepted steps at most
    pub max_iterations: usize,
    /// damping stops (no step accepted) once lambda reaches this
    pub lambda_limit: f64,
    /// which trials are accepted
    pub accept: Accept,
    /// when to stop after an accepted step
    pub stop: StopRule,
}

/// Why [`minimise`] stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum Stopped {
    /// the [`StopRule`] held after an accepted step
    Settled,
    /// no damping made a step acceptable: a minimum (or a point the model
    /// cannot leave)
    NoDescent,
    /// `max_iterations` steps were accepted
    MaxIterations,
}

/// The end of a [`minimise`] run.
#[derive(Debug, Clone, PartialEq)]
pub struct Minimum<P> {
    /// the last accepted point (the start if none was)
    pub point: P,
    /// its cost
    pub cost: f64,
    /// accepted steps
    pub iterations: usize,
    /// why the loop stopped
    pub stopped: Stopped,
}

/// Levenberg-Marquardt from `start` (of cost `start_cost`, used while the
/// normal equations give none), damping with (and leaving in) `damping`:
/// each iteration takes the normal equations at the current point, damps
/// until a trial is accepted ([`try_steps`]), moves there and applies
/// the [`StopRule`].
///
/// # Example
/// ```
/// use tunnelrecon_geometry::lsq::*;
/// // r(q) = (q0 - 3, 2 (q1 + 1)): the minimum is (3, -1), cost 0
/// struct Quad;
/// impl LeastSquares<2> for Quad {
///     type Point = [f64; 2];
///     fn normal_equations(&mut self, q: &[f64; 2]) -> NormalEquations<2> {
///         let r = [q[0] - 3.0, 2.0 * (q[1] + 1.0)];
///         NormalEquations { jtj: [[1.0, 0.0], [0.0, 4.0]], jtr: [r[0], 2.0 * r[1]], cost: Some(r[0] * r[0] + r[1] * r[1]) }
///     }
///     fn trial(&mut self, q: &[f64; 2], s: &[f64; 2]) -> Option<Trial<[f64; 2]>> {
///         let p = [q[0] + s[0], q[1] + s[1]];
///         let cost = (p[0] - 3.0).powi(2) + (2.0 * (p[1] + 1.0)).powi(2);
///         Some(Trial { point: p, cost, step_size: s[0].abs().max(s[1].abs()) })
///     }
/// }
/// let params = LmParams {
///     max_iterations: 50,
///     lambda_limit: 1e12,
///     accept: Accept::Lower,
///     stop: StopRule::StepOrRelativeDecrease { step: 1e-12, relative: 1e-12 },
/// };
/// let m = minimise(&mut Quad, [0.0, 0.0], f64::NAN, &mut Damping::default(), &params);
/// assert!((m.point[0] - 3.0).abs() < 1e-9 && (m.point[1] + 1.0).abs() < 1e-9, "{m:?}");
/// ```
pub fn minimise<const N: usize, L: LeastSquares<N>>(
    problem: &mut L,
    start: L::Point,
    start_cost: f64,
    damping: &mut Damping,
    params: &LmParams,
) -> Minimum<L::Point> {
    let (mut point, mut cost) = (start, start_cost);
    // the normal equations at `point`, when already computed
    let mut normal: Option<NormalEquations<N>> = None;
    for it in 1..=params.max_iterations {
        let n = match normal.take() {
            Some(n) => n,
            None => {
                let n = problem.normal_equations(&point);
                cost = n.cost.unwrap_or(cost);
                n
            }
        };
        let before = cost;
        let accept = params.accept;
        let trial = try_steps(&n.jtj, &n.jtr, damping, params.lambda_limit, |step| {
            problem.trial(&point, &step).filter(|t| accept.accepts(t.cost, before))
        });
        let Some(t) = trial else {
            return Minimum { point, cost, iterations: it - 1, stopped: Stopped::NoDescent };
        };
        point = t.point;
        let settled = match params.stop {
            StopRule::StepOrRelativeDecrease { step, relative } => {
                cost = t.cost;
                t.step_size < step || (before - t.cost) / before.max(1e-300) < relative
            }
            StopRule::StepOrDecreaseOfNewCost { step, relative } => {
                let n = problem.normal_equations(&point);
                cost = n.cost.unwrap_or(t.cost);
                normal = Some(n);
                t.step_size < step || before - t.cost <= relative * cost
            }
        };
        if settled {
            return Minimum { point, cost, iterations: it, stopped: Stopped::Settled };
        }
    }
    Minimum { point, cost, iterations: params.max_iterations, stopped: Stopped::MaxIterations }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Rosenbrock's valley as residuals `(10 (y - x^2), 1 - x)`: the loop
    /// reaches the known minimum (1, 1) from the classic start (-1.2, 1).
    #[test]
    fn finds_rosenbrocks_minimum() {
        let res = |q: [f64; 2]| [10.0 * (q[1] - q[0] * q[0]), 1.0 - q[0]];
        let cost = |q: [f64; 2]| res(q).iter().map(|r| r * r).sum::<f64>();
        let (mut q, mut d) = ([-1.2, 1.0], Damping::default());
        for _ in 0..200 {
            let r = res(q);
            let j = [[-20.0 * q[0], 10.0], [-1.0, 0.0]];
            let mut jtj = [[0.0; 2]; 2];
            let mut jtr = [0.0; 2];
            for (row, rv) in j.iter().zip(r) {
                for a in 0..2 {
                    jtr[a] += row[a] * rv;
                    for b in 0..2 {
                        jtj[a][b] += row[a] * row[b];
                    }
                }
            }
            let c0 = cost(q);
            let Some(next) = try_steps(&jtj, &jtr, &mut d, 1e12, |s| {
                let cand = [q[0] + s[0], q[1] + s[1]];
                (cost(cand) < c0).then_some(cand)
            }) else {
                break;
            };
            q = next;
        }
        assert!((q[0] - 1.0).abs() < 1e-8 && (q[1] - 1.0).abs() < 1e-8, "{q:?}");
    }

    /// `y = a exp(b t)` on noisy samples: residuals and Jacobian rows.
    struct Exp {
        t: Vec<f64>,
        y: Vec<f64>,
        normals: usize,
        trials: usize,
    }

    impl Exp {
        fn new() -> Self {
            let t: Vec<f64> = (0..40).map(|i| i as f64 * 0.05).collect();
            // a fixed, irregular "noise" so that the cost does not reach 0
            let y =
                t.iter().enumerate().map(|(i, t)| 2.5 * (-1.3 * t).exp() + 0.01 * ((i * 7919) % 13) as f64).collect();
            Exp { t, y, normals: 0, trials: 0 }
        }
        fn residuals(&self, q: &[f64; 2]) -> Vec<f64> {
            self.t.iter().zip(&self.y).map(|(t, y)| q[0] * (q[1] * t).exp() - y).collect()
        }
        /// the cost summed forwards (the trials') or backwards (the normal
        /// equations'), so that the rules must read the right one
        fn cost(&self, q: &[f64; 2], backwards: bool) -> f64 {
            let r = self.residuals(q);
            if backwards {
                r.iter().rev().map(|v| v * v).sum()
            } else {
                r.iter().map(|v| v * v).sum()
            }
        }
        fn normal(&self, q: &[f64; 2]) -> ([[f64; 2]; 2], [f64; 2]) {
            let (mut jtj, mut jtr) = ([[0.0; 2]; 2], [0.0; 2]);
            for (t, r) in self.t.iter().zip(self.residuals(q)) {
                let row = [(q[1] * t).exp(), q[0] * t * (q[1] * t).exp()];
                for a in 0..2 {
                    jtr[a] += row[a] * r;
                    for b in 0..2 {
                        jtj[a][b] += row[a] * row[b];
                    }
                }
            }
            (jtj, jtr)
        }
    }

    /// [`minimise`]'s problem over [`Exp`]; `normal_cost` selects the
    /// robust polish's convention (the normal equations give the cost).
    struct ExpLs(Exp, bool);

    impl LeastSquares<2> for ExpLs {
        type Point = [f64; 2];
        fn normal_equations(&mut self, q: &[f64; 2]) -> NormalEquations<2> {
            self.0.normals += 1;
            let (jtj, jtr) = self.0.normal(q);
            NormalEquations { jtj, jtr, cost: self.1.then(|| self.0.cost(q, true)) }
        }
        fn trial(&mut self, q: &[f64; 2], s: &[f64; 2]) -> Option<Trial<[f64; 2]>> {
            self.0.trials += 1;
            let p = [q[0] + s[0], q[1] + s[1]];
            Some(Trial { point: p, cost: self.0.cost(&p, false), step_size: s[0].abs().max(s[1].abs() * 5.0) })
        }
    }

    /// The driver against the two loops it replaced, written out as they
    /// were (camera calibration's pose LM; the robust fit's polish): the
    /// same point, bit for bit, from the same number of evaluations, for
    /// tolerances from loose to unreachable.
    #[test]
    fn minimise_is_the_loops_it_replaced_bit_for_bit() {
        for (step_tol, rel_tol, start) in
            [(1e-10, 1e-12, [1.0, -0.5]), (1e-3, 1e-4, [5.0, 0.3]), (0.0, 0.0, [0.1, -3.0])]
        {
            // the calibration's loop: cost from the trials, normal at the top
            let mut x = Exp::new();
            let (mut p, mut d) = (start, Damping::default());
            let mut cost = x.cost(&p, false);
            for _ in 0..100 {
                x.normals += 1;
                let (jtj, jtr) = x.normal(&p);
                let accepted = try_steps(&jtj, &jtr, &mut d, 1e12, |s| {
                    x.trials += 1;
                    let cand = [p[0] + s[0], p[1] + s[1]];
                    let c = x.cost(&cand, false);
                    (c < cost).then_some((cand, c, s))
                });
                let Some((cand, c, s)) = accepted else { break };
                let small = s[0].abs().max(s[1].abs() * 5.0) < step_tol;
                let rel = (cost - c) / cost.max(1e-300);
                p = cand;
                cost = c;
                if small || rel < rel_tol {
                    break;
                }
            }
            let mut ls = ExpLs(Exp::new(), false);
            let c0 = ls.0.cost(&start, false);
            let params = LmParams {
                max_iterations: 100,
                lambda_limit: 1e12,
                accept: Accept::Lower,
                stop: StopRule::StepOrRelativeDecrease { step: step_tol, relative: rel_tol },
            };
            let mut d2 = Damping::default();
            let m = minimise(&mut ls, start, c0, &mut d2, &params);
            assert_eq!(m.point.map(f64::to_bits), p.map(f64::to_bits), "{m:?} vs {p:?}");
            assert_eq!((m.cost.to_bits(), d2.lambda.to_bits()), (cost.to_bits(), d.lambda.to_bits()));
            assert_eq!((ls.0.normals, ls.0.trials), (x.normals, x.trials));

            // the polish's loop: cost from the normal equations, recomputed after each step
            let mut x = Exp::new();
            let (mut p, mut d) = (start, Damping::default());
            x.normals += 1;
            let (mut jtj, mut jtr) = x.normal(&p);
            let mut ncost = x.cost(&p, true);
            for _ in 0..50 {
                let accepted = try_steps(&jtj, &jtr, &mut d, 1e10f64.next_up(), |s| {
                    x.trials += 1;
                    let cand = [p[0] + s[0], p[1] + s[1]];
                    let c = x.cost(&cand, false);
                    (c <= ncost).then_some((cand, s[0].abs().max(s[1].abs() * 5.0), c))
                });
                let Some((cand, moved, c)) = accepted else { break };
                let improvement = ncost - c;
                p = cand;
                x.normals += 1;
                (jtj, jtr) = x.normal(&p);
                ncost = x.cost(&p, true);
                if moved < step_tol || improvement <= rel_tol * ncost {
                    break;
                }
            }
            let mut ls = ExpLs(Exp::new(), true);
            let params = LmParams {
                max_iterations: 50,
                lambda_limit: 1e10f64.next_up(),
                accept: Accept::NotHigher,
                stop: StopRule::StepOrDecreaseOfNewCost { step: step_tol, relative: rel_tol },
            };
            let mut d2 = Damping::default();
            let m = minimise(&mut ls, start, f64::NAN, &mut d2, &params);
            assert_eq!(m.point.map(f64::to_bits), p.map(f64::to_bits), "{m:?} vs {p:?}");
            assert_eq!((m.cost.to_bits(), d2.lambda.to_bits()), (ncost.to_bits(), d.lambda.to_bits()));
            assert_eq!((ls.0.normals, ls.0.trials), (x.normals, x.trials));
        }
    }

    /// The three ways out: settled, no descent, out of iterations.
    #[test]
    fn minimise_says_why_it_stopped() {
        let run = |max_iterations: usize, step: f64| {
            let params = LmParams {
                max_iterations,
                lambda_limit: 1e12,
                accept: Accept::Lower,
                stop: StopRule::StepOrRelativeDecrease { step, relative: 0.0 },
            };
            let mut ls = ExpLs(Exp::new(), false);
            let c0 = ls.0.cost(&[1.0, -0.5], false);
            minimise(&mut ls, [1.0, -0.5], c0, &mut Damping::default(), &params)
        };
        let m = run(2, 0.0);
        assert_eq!((m.stopped, m.iterations), (Stopped::MaxIterations, 2));
        let m = run(1000, 0.0);
        assert_eq!(m.stopped, Stopped::NoDescent, "{m:?}");
        // at the minimum the gradient vanishes: J^T r = 0 to rounding
        // (a billionth of the start's)
        let (g, g0) = (Exp::new().normal(&m.point).1, Exp::new().normal(&[1.0, -0.5]).1);
        assert!(g[0].hypot(g[1]) < 1e-9 * g0[0].hypot(g0[1]), "{g:?} {g0:?}");
        let m = run(1000, 1e-3);
        assert_eq!(m.stopped, Stopped::Settled);
        assert!(m.iterations >= 1);
    }

    #[test]
    fn the_schedule_and_the_damped_system() {
        let mut d = Damping::default();
        d.rejected();
        assert_eq!(d.lambda, 1e-3 * 10.0);
        d.lambda = 1e-12;
        d.accepted();
        assert_eq!(d.lambda, 1e-12);
        // (J^T J + lambda diag) dq = -g on a diagonal system: dq = -g / (1 + lambda) d
        let d = Damping { lambda: 1.0 };
        let s = d.step(&[[2.0, 0.0], [0.0, 4.0]], &[2.0, 4.0]).unwrap();
        assert!((s[0] + 0.5).abs() < 1e-15 && (s[1] + 0.5).abs() < 1e-15, "{s:?}");
        // a zero diagonal is floored, not singular
        assert!(d.step(&[[0.0, 0.0], [0.0, 1.0]], &[0.0, 1.0]).is_some());
        // nothing accepted: None once lambda passes the limit
        let mut d = Damping::default();
        assert_eq!(try_steps(&[[1.0]], &[1.0], &mut d, 1.0, |_| None::<()>), None);
        assert!(d.lambda >= 1.0);
    }
}
