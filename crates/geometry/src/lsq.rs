//! Damped least squares: the one Levenberg-Marquardt step rule that the
//! ellipse fit ([`crate::odf`]), the robust section fit ([`crate::robust`])
//! and the camera calibration share.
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
//! # Why the callers keep their own loops
//! The three callers stop on different rules (a step size at the lining, a
//! relative cost change, reweighting rounds in between) and those rules are
//! part of their published results; what they share, bit for bit, is the
//! damped system and the damping schedule here. [`try_steps`] is the inner
//! "damp until a step is accepted" loop two of them use.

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
