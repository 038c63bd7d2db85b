//! Nelder-Mead downhill simplex, the method of Matlab's `fminsearch` that
//! the paper used for its ellipse fit. Kept as the baseline of the
//! benchmarks; tunnelrecon itself fits with [`crate::odf`].
//!
//! # Algorithm
//! J. A. Nelder, R. Mead, "A simplex method for function minimization",
//! The Computer Journal 7(4), 1965, doi:10.1093/comjnl/7.4.308, with the
//! coefficients and the initial simplex of `fminsearch` (Lagarias et al.,
//! SIAM J. Optim. 9(1), 1998, doi:10.1137/S1052623496303470): 5 % steps,
//! 0.00025 for zero components; stop when both the simplex diameter and the
//! spread of function values are below the tolerances.

/// Parameters of [`minimize`].
#[derive(Debug, Clone, Copy)]
pub struct NelderMeadParams {
    /// tolerance on the simplex size (fminsearch TolX, default 1e-4)
    pub tol_x: f64,
    /// tolerance on function values (fminsearch TolFun, default 1e-4)
    pub tol_f: f64,
    /// maximum function evaluations (default 200 * dimension, as fminsearch)
    pub max_evaluations: Option<usize>,
}

impl Default for NelderMeadParams {
    fn default() -> Self {
        NelderMeadParams { tol_x: 1e-4, tol_f: 1e-4, max_evaluations: None }
    }
}

/// Result of [`minimize`].
#[derive(Debug, Clone)]
pub struct NelderMeadResult {
    /// best point
    pub x: Vec<f64>,
    /// function value there
    pub f: f64,
    /// evaluations used
    pub evaluations: usize,
}

/// Minimise `f` from `x0`.
pub fn minimize(mut f: impl FnMut(&[f64]) -> f64, x0: &[f64], params: &NelderMeadParams) -> NelderMeadResult {
    let n = x0.len();
    let max_eval = params.max_evaluations.unwrap_or(200 * n);
    let mut simplex: Vec<Vec<f64>> = vec![x0.to_vec()];
    for i in 0..n {
        let mut v = x0.to_vec();
        v[i] = if v[i] != 0.0 { 1.05 * v[i] } else { 0.00025 };
        simplex.push(v);
    }
    let mut fv: Vec<f64> = simplex.iter().map(|v| f(v)).collect();
    let mut evals = n + 1;
    let (rho, chi, psi, sigma) = (1.0, 2.0, 0.5, 0.5);
    loop {
        let mut idx: Vec<usize> = (0..=n).collect();
        idx.sort_by(|&a, &b| fv[a].total_cmp(&fv[b]));
        simplex = idx.iter().map(|&i| simplex[i].clone()).collect();
        fv = idx.iter().map(|&i| fv[i]).collect();
        let size = simplex[1..]
            .iter()
            .map(|v| v.iter().zip(&simplex[0]).fold(0.0f64, |m, (a, b)| m.max((a - b).abs())))
            .fold(0.0, f64::max);
        let spread = fv[1..].iter().fold(0.0f64, |m, v| m.max((v - fv[0]).abs()));
        if (size <= params.tol_x && spread <= params.tol_f) || evals >= max_eval {
            break;
        }
        let centroid: Vec<f64> = (0..n).map(|j| simplex[..n].iter().map(|v| v[j]).sum::<f64>() / n as f64).collect();
        let along = |t: f64, worst: &[f64]| -> Vec<f64> {
            (0..n).map(|j| centroid[j] + t * (centroid[j] - worst[j])).collect()
        };
        let xr = along(rho, &simplex[n]);
        let fr = f(&xr);
        evals += 1;
        if fr < fv[0] {
            let xe = along(rho * chi, &simplex[n]);
            let fe = f(&xe);
            evals += 1;
            if fe < fr {
                simplex[n] = xe;
                fv[n] = fe;
            } else {
                simplex[n] = xr;
                fv[n] = fr;
            }
        } else if fr < fv[n - 1] {
            simplex[n] = xr;
            fv[n] = fr;
        } else {
            let (xc, fc, outside) = if fr < fv[n] {
                let xc = along(psi * rho, &simplex[n]);
                let fc = f(&xc);
                (xc, fc, true)
            } else {
                let xc = along(-psi, &simplex[n]);
                let fc = f(&xc);
                (xc, fc, false)
            };
            evals += 1;
            if (outside && fc <= fr) || (!outside && fc < fv[n]) {
                simplex[n] = xc;
                fv[n] = fc;
            } else {
                for i in 1..=n {
                    let v: Vec<f64> = (0..n).map(|j| simplex[0][j] + sigma * (simplex[i][j] - simplex[0][j])).collect();
                    fv[i] = f(&v);
                    simplex[i] = v;
                }
                evals += n;
            }
        }
    }
    let best = (0..=n).min_by(|&a, &b| fv[a].total_cmp(&fv[b])).unwrap_or(0);
    NelderMeadResult { x: simplex[best].clone(), f: fv[best], evaluations: evals }
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn rosenbrock_minimum() {
        let r = minimize(
            |x| 100.0 * (x[1] - x[0] * x[0]).powi(2) + (1.0 - x[0]).powi(2),
            &[-1.2, 1.0],
            &NelderMeadParams { tol_x: 1e-10, tol_f: 1e-12, max_evaluations: Some(5000) },
        );
        assert!((r.x[0] - 1.0).abs() < 1e-5 && (r.x[1] - 1.0).abs() < 1e-5, "{:?}", r.x);
    }
}
