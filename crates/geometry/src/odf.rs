//! Orthogonal-distance least-squares ellipse fit.
//!
//! Minimises `sum_i w_i d_i^2`, `d_i` the Euclidean distance of point i to
//! the ellipse (the paper's MSE, eq. 3), over centre, semi-axes and rotation.
//!
//! # Algorithm
//! S. J. Ahn, W. Rauh, H.-J. Warnecke, "Least-squares orthogonal distances
//! fitting of circle, sphere, ellipse, hyperbola, and parabola", Pattern
//! Recognition 34 (2001) 2283-2303, doi:10.1016/S0031-3203(00)00152-7:
//! Gauss-Newton on the orthogonal distances with the foot points computed
//! exactly (here by Eberly's method, [`crate::distance`]). At the foot point
//! the derivative of the distance with respect to the foot's curve parameter
//! vanishes, so the Jacobian row of point i is `-n_i . dX_e/dparam`, `n_i`
//! the outward normal. A Levenberg-Marquardt damping keeps the steps safe
//! when the start is poor or a ~ b makes the rotation weakly determined.

use crate::distance::FootSolver;
use crate::linalg::inverse_spd;
use crate::lsq::Damping;
use crate::{Ellipse, GeometryError, P2};
use rayon::prelude::*;

/// Parameters of [`fit`].
#[derive(Debug, Clone, Copy)]
pub struct OdfParams {
    /// maximum Levenberg-Marquardt iterations (default 100)
    pub max_iterations: usize,
    /// stop when the largest parameter step is below this (m; the rotation
    /// counts as its displacement at the lining; default 1e-10)
    pub step_tolerance: f64,
}

impl Default for OdfParams {
    fn default() -> Self {
        OdfParams { max_iterations: 100, step_tolerance: 1e-10 }
    }
}

/// Result of an orthogonal-distance fit.
#[derive(Debug, Clone, Copy)]
pub struct OdfFit {
    /// the fitted ellipse (SPEC.md convention)
    pub ellipse: Ellipse,
    /// weighted mean squared orthogonal distance (m^2)
    pub mse_m2: f64,
    /// iterations used
    pub iterations: usize,
    /// standard deviations of `[x0, y0, a, b, phi]` from the Gauss-Newton
    /// covariance `sigma^2 (J^T W J)^-1` (m, m, m, m, rad); NaN when singular
    pub std: [f64; 5],
}

/// Normal equations `(J^T W J, J^T W d, sum w d^2, sum w)`.
pub(crate) type Normal = ([[f64; 5]; 5], [f64; 5], f64, f64);

/// Points per parallel work unit. Partial sums are added in chunk order, so
/// the result is the same whatever the number of threads.
const CHUNK: usize = 1024;

/// Signed distance of `p` and its Jacobian row with respect to
/// `[x0, y0, a, b, phi]`.
fn row(e: &Ellipse, solver: &FootSolver, sphi: f64, cphi: f64, p: P2) -> (f64, [f64; 5]) {
    let f = solver.foot(p);
    let [fu, fv] = f.local;
    let nl = [cphi * f.normal[0] + sphi * f.normal[1], -sphi * f.normal[0] + cphi * f.normal[1]];
    (
        f.signed_distance_m,
        [-f.normal[0], -f.normal[1], -nl[0] * fu / e.a_m, -nl[1] * fv / e.b_m, -(nl[0] * -fv + nl[1] * fu)],
    )
}

fn add_row(n: &mut Normal, w: f64, d: f64, j: &[f64; 5]) {
    for r in 0..5 {
        n.1[r] += w * j[r] * d;
        for c in 0..=r {
            n.0[r][c] += w * j[r] * j[c];
        }
    }
    n.2 += w * d * d;
    n.3 += w;
}

fn sum_parts(parts: Vec<Normal>) -> Normal {
    let mut n: Normal = ([[0.0; 5]; 5], [0.0; 5], 0.0, 0.0);
    for (pj, pr, pc, pw) in parts {
        for r in 0..5 {
            n.1[r] += pr[r];
            for c in 0..=r {
                n.0[r][c] += pj[r][c];
            }
        }
        n.2 += pc;
        n.3 += pw;
    }
    for r in 0..5 {
        for c in r + 1..5 {
            n.0[r][c] = n.0[c][r];
        }
    }
    n
}

fn normal_equations(e: &Ellipse, points: &[P2], weights: Option<&[f64]>) -> Normal {
    let (sphi, cphi) = e.phi_rad.sin_cos();
    let solver = FootSolver::new(e);
    let parts: Vec<Normal> = points
        .par_chunks(CHUNK)
        .enumerate()
        .map(|(k, pts)| {
            let mut n: Normal = ([[0.0; 5]; 5], [0.0; 5], 0.0, 0.0);
            for (i, &p) in pts.iter().enumerate() {
                let w = weights.map_or(1.0, |w| w[k * CHUNK + i]);
                if w != 0.0 {
                    let (d, j) = row(e, &solver, sphi, cphi, p);
                    add_row(&mut n, w, d, &j);
                }
            }
            n
        })
        .collect();
    sum_parts(parts)
}

/// Distances and Jacobian rows of every point at one ellipse, so that
/// reweighting schemes can recompute weights and normal equations without
/// another pass over the foot points.
pub(crate) struct Evaluation {
    /// signed orthogonal distances (m)
    pub(crate) distances_m: Vec<f64>,
    rows: Vec<[f64; 5]>,
}

/// Evaluate every point at `e` (in parallel, in order).
pub(crate) fn evaluate(e: &Ellipse, points: &[P2]) -> Evaluation {
    let (sphi, cphi) = e.phi_rad.sin_cos();
    let solver = FootSolver::new(e);
    let (distances_m, rows): (Vec<f64>, Vec<[f64; 5]>) =
        points.par_iter().map(|&p| row(e, &solver, sphi, cphi, p)).unzip();
    Evaluation { distances_m, rows }
}

/// Normal equations of an evaluation under weights.
pub(crate) fn accumulate(ev: &Evaluation, weights: &[f64]) -> Normal {
    let parts: Vec<Normal> = ev
        .rows
        .par_chunks(CHUNK)
        .zip(ev.distances_m.par_chunks(CHUNK))
        .zip(weights.par_chunks(CHUNK))
        .map(|((rows, ds), ws)| {
            let mut n: Normal = ([[0.0; 5]; 5], [0.0; 5], 0.0, 0.0);
            for ((j, d), w) in rows.iter().zip(ds).zip(ws) {
                if *w != 0.0 {
                    add_row(&mut n, *w, *d, j);
                }
            }
            n
        })
        .collect();
    sum_parts(parts)
}

/// An ellipse moved by a parameter step `[dx0, dy0, da, db, dphi]`, if still valid.
pub(crate) fn apply_step(e: &Ellipse, s: &[f64; 5]) -> Option<Ellipse> {
    let c = Ellipse {
        x0_m: e.x0_m + s[0],
        y0_m: e.y0_m + s[1],
        a_m: e.a_m + s[2],
        b_m: e.b_m + s[3],
        phi_rad: e.phi_rad + s[4],
    };
    (c.a_m > 0.0 && c.b_m > 0.0 && c.a_m.is_finite() && c.b_m.is_finite() && c.x0_m.is_finite() && c.y0_m.is_finite())
        .then_some(c)
}

/// Largest displacement of a step at the lining (m): the rotation counts
/// as its arc at the longer semi-axis.
pub(crate) fn step_size_m(e: &Ellipse, s: &[f64; 5]) -> f64 {
    [s[0], s[1], s[2], s[3], s[4] * e.a_m.max(e.b_m)].iter().fold(0.0f64, |m, v| m.max(v.abs()))
}

/// Standard deviations of `[x0, y0, a, b, phi]` from normal equations.
pub(crate) fn std_from(n: &Normal, n_eff: usize) -> [f64; 5] {
    let dof = (n_eff as f64 - 5.0).max(1.0);
    let sigma2 = n.2 / n.3 * n_eff as f64 / dof;
    match inverse_spd(&n.0) {
        Some(inv) => {
            let k = n.3 / n_eff as f64;
            [0, 1, 2, 3, 4].map(|i| (sigma2 * inv[i][i] * k).sqrt())
        }
        None => [f64::NAN; 5],
    }
}

/// Signed orthogonal distances of all points (in parallel, in order).
pub fn residuals(e: &Ellipse, points: &[P2]) -> Vec<f64> {
    let solver = FootSolver::new(e);
    points.par_iter().map(|&p| solver.foot(p).signed_distance_m).collect()
}

/// Weighted mean squared orthogonal distance of the points to `e`.
pub fn mse(e: &Ellipse, points: &[P2], weights: Option<&[f64]>) -> f64 {
    let (_, _, cost, wsum) = normal_equations(e, points, weights);
    cost / wsum
}

/// Orthogonal-distance fit from a starting ellipse.
///
/// # Errors
/// Fewer than 5 points (or weighted points), a start that collapses the
/// ellipse, or no convergence within `max_iterations`.
pub fn fit(
    points: &[P2],
    weights: Option<&[f64]>,
    start: Ellipse,
    params: &OdfParams,
) -> Result<OdfFit, GeometryError> {
    let n_eff = match weights {
        Some(w) => w.iter().filter(|&&x| x > 0.0).count(),
        None => points.len(),
    };
    if n_eff < 5 {
        return Err(GeometryError::TooFewPoints { n: n_eff, min: 5 });
    }
    let mut e = start;
    let mut damping = Damping::default();
    let mut n = normal_equations(&e, points, weights);
    for it in 1..=params.max_iterations {
        let Some(step) = damping.step(&n.0, &n.1) else {
            damping.rejected();
            if damping.lambda > 1e12 {
                return Err(GeometryError::Degenerate { reason: "normal equations are singular".into() });
            }
            continue;
        };
        let max_step = step_size_m(&e, &step);
        if let Some(cand) = apply_step(&e, &step) {
            let nc = normal_equations(&cand, points, weights);
            if nc.2 <= n.2 {
                let improvement = n.2 - nc.2;
                e = cand;
                n = nc;
                damping.accepted();
                // converged: the step is negligible, or the cost no longer
                // changes in its 10th digit (steps of ~1e-5 standard deviations)
                if max_step < params.step_tolerance || improvement <= 1e-10 * n.2.max(1e-300) {
                    return Ok(finish(e, &n, n_eff, it));
                }
                continue;
            }
        }
        if max_step < params.step_tolerance {
            return Ok(finish(e, &n, n_eff, it));
        }
        damping.rejected();
        if damping.lambda > 1e12 {
            return Ok(finish(e, &n, n_eff, it));
        }
    }
    Err(GeometryError::NoConvergence {
        iterations: params.max_iterations,
        reason: "Levenberg-Marquardt step still large".into(),
    })
}

fn finish(e: Ellipse, n: &Normal, n_eff: usize, iterations: usize) -> OdfFit {
    let mut std = std_from(n, n_eff);
    let (e, swapped) = e.normalized_with_swap();
    if swapped {
        std.swap(2, 3);
    }
    OdfFit { ellipse: e, mse_m2: n.2 / n.3, iterations, std }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::halir_flusser;

    /// W. Gander, G. H. Golub, R. Strebel, "Least-squares fitting of circles
    /// and ellipses", BIT 34 (1994) 558-578, doi:10.1007/BF01934268; the
    /// same eight points and orthogonal-distance solution are Ahn et al.
    /// (2001), Table 2: centre (2.6996, 3.8160), a 6.5187, b 3.0319,
    /// rotation 0.3596 rad.
    #[test]
    fn gander_golub_strebel_eight_points() {
        let pts: Vec<P2> =
            [(1.0, 7.0), (2.0, 6.0), (5.0, 8.0), (7.0, 7.0), (9.0, 5.0), (3.0, 7.0), (6.0, 2.0), (8.0, 4.0)]
                .iter()
                .map(|&(x, y)| [x, y])
                .collect();
        let start = halir_flusser::fit(&pts).unwrap();
        let f = fit(&pts, None, start, &OdfParams::default()).unwrap();
        let e = f.ellipse;
        // our convention reports the axis nearest horizontal as `a`
        let (major, minor) = (e.a_m.max(e.b_m), e.a_m.min(e.b_m));
        let rot = if e.a_m >= e.b_m { e.phi_rad } else { e.phi_rad + std::f64::consts::FRAC_PI_2 };
        assert!((e.x0_m - 2.6996).abs() < 1e-3, "x0 {}", e.x0_m);
        assert!((e.y0_m - 3.8160).abs() < 1e-3, "y0 {}", e.y0_m);
        assert!((major - 6.5187).abs() < 1e-3, "major {major}");
        assert!((minor - 3.0319).abs() < 1e-3, "minor {minor}");
        assert!((rot - 0.3596).abs() < 1e-3, "rot {rot}");
    }

    #[test]
    fn recovers_truth_from_noisy_partial_arc() {
        let truth = Ellipse::new(0.2, 1.1, 5.113, 5.168, -0.001).unwrap();
        let mut rng = crate::rng::Rng::new(1);
        let pts: Vec<P2> = (0..5000)
            .map(|_| {
                let t = rng.uniform(-0.6, std::f64::consts::PI + 0.6);
                let p = truth.point_at(t);
                let n = truth.normal_at(t);
                let d = rng.gauss(0.0, 0.004);
                [p[0] + d * n[0], p[1] + d * n[1]]
            })
            .collect();
        let start = Ellipse::circle(0.0, 0.0, 4.0).unwrap();
        let f = fit(&pts, None, start, &OdfParams::default()).unwrap();
        let e = f.ellipse;
        for (got, want, s) in [
            (e.a_m, truth.a_m, f.std[2]),
            (e.b_m, truth.b_m, f.std[3]),
            (e.x0_m, truth.x0_m, f.std[0]),
            (e.y0_m, truth.y0_m, f.std[1]),
        ] {
            assert!((got - want).abs() < 0.001, "{got} vs {want}");
            assert!((got - want).abs() < 5.0 * s, "error beyond 5 sigma: {got} {want} {s}");
        }
        assert!((f.mse_m2.sqrt() - 0.004).abs() < 0.0003);
    }
}
