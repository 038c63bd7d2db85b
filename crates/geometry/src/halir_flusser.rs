//! Direct least-squares ellipse fit (algebraic distance with the ellipse
//! constraint `4AC - B^2 = 1`).
//!
//! # Algorithm
//! R. Halir and J. Flusser, "Numerically stable direct least squares fitting
//! of ellipses", WSCG 1998 — the stable form of A. Fitzgibbon, M. Pilu and
//! R. Fisher, "Direct least square fitting of ellipses", IEEE TPAMI 21(5),
//! 1999, doi:10.1109/34.765658. The scatter matrix is split into quadratic
//! and linear blocks, the linear part eliminated, and the reduced 3x3
//! generalized eigenproblem solved directly; of its eigenvectors exactly one
//! satisfies the ellipse constraint. Points are centred and scaled first.
//!
//! The algebraic fit is biased (it favours small, flat ellipses for noisy
//! partial arcs); tunnelrecon uses it only as the start of the
//! orthogonal-distance fit in [`crate::odf`].

use crate::linalg::{inverse3, real_eigen3};
use crate::{Ellipse, GeometryError, P2};

/// Fit an ellipse to at least 5 points. Weights (optional) scale each
/// point's algebraic residual.
///
/// # Errors
/// Too few points, non-finite coordinates, or a point set that no ellipse
/// fits (collinear points, a hyperbola-like spread).
pub fn fit(points: &[P2]) -> Result<Ellipse, GeometryError> {
    fit_weighted(points, None)
}

/// [`fit`] with per-point weights.
pub fn fit_weighted(points: &[P2], weights: Option<&[f64]>) -> Result<Ellipse, GeometryError> {
    if points.len() < 5 {
        return Err(GeometryError::TooFewPoints { n: points.len(), min: 5 });
    }
    if let Some(i) = points.iter().position(|p| !(p[0].is_finite() && p[1].is_finite())) {
        return Err(GeometryError::NonFinite { index: i });
    }
    let w = |i: usize| weights.map_or(1.0, |w| w[i]);
    let wsum: f64 = (0..points.len()).map(w).sum();
    let (mut mx, mut my) = (0.0, 0.0);
    for (i, p) in points.iter().enumerate() {
        mx += w(i) * p[0];
        my += w(i) * p[1];
    }
    mx /= wsum;
    my /= wsum;
    let mut scale = 0.0;
    for (i, p) in points.iter().enumerate() {
        scale += w(i) * ((p[0] - mx).powi(2) + (p[1] - my).powi(2));
    }
    let scale = (scale / wsum).sqrt();
    if !(scale > 0.0) {
        return Err(GeometryError::Degenerate { reason: "all points coincide".into() });
    }
    let (mut s1, mut s2, mut s3) = ([[0.0; 3]; 3], [[0.0; 3]; 3], [[0.0; 3]; 3]);
    for (i, p) in points.iter().enumerate() {
        let (x, y) = ((p[0] - mx) / scale, (p[1] - my) / scale);
        let d1 = [x * x, x * y, y * y];
        let d2 = [x, y, 1.0];
        let wi = w(i);
        for r in 0..3 {
            for c in 0..3 {
                s1[r][c] += wi * d1[r] * d1[c];
                s2[r][c] += wi * d1[r] * d2[c];
                s3[r][c] += wi * d2[r] * d2[c];
            }
        }
    }
    let s3i = inverse3(&s3).ok_or_else(|| GeometryError::Degenerate { reason: "points are collinear".into() })?;
    // T = -S3^-1 S2^T
    let mut t = [[0.0; 3]; 3];
    for r in 0..3 {
        for c in 0..3 {
            t[r][c] = -(0..3).map(|k| s3i[r][k] * s2[c][k]).sum::<f64>();
        }
    }
    // M = S1 + S2 T, then C1^-1 M
    let mut m = s1;
    for r in 0..3 {
        for c in 0..3 {
            m[r][c] += (0..3).map(|k| s2[r][k] * t[k][c]).sum::<f64>();
        }
    }
    let m = [
        [m[2][0] / 2.0, m[2][1] / 2.0, m[2][2] / 2.0],
        [-m[1][0], -m[1][1], -m[1][2]],
        [m[0][0] / 2.0, m[0][1] / 2.0, m[0][2] / 2.0],
    ];
    let a1 = real_eigen3(&m)
        .into_iter()
        .map(|(_, v)| v)
        .filter(|v| 4.0 * v[0] * v[2] - v[1] * v[1] > 0.0)
        .max_by(|x, y| (4.0 * x[0] * x[2] - x[1] * x[1]).total_cmp(&(4.0 * y[0] * y[2] - y[1] * y[1])))
        .ok_or_else(|| GeometryError::Degenerate { reason: "no ellipse fits these points".into() })?;
    let a2: Vec<f64> = (0..3).map(|r| (0..3).map(|k| t[r][k] * a1[k]).sum()).collect();
    let local = Ellipse::from_conic([a1[0], a1[1], a1[2], a2[0], a2[1], a2[2]])?;
    Ellipse::new(local.x0_m * scale + mx, local.y0_m * scale + my, local.a_m * scale, local.b_m * scale, local.phi_rad)
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn exact_points_give_exact_ellipse() {
        let truth = Ellipse::new(350.0, -12.0, 5.113, 5.168, 0.05).unwrap();
        let pts: Vec<P2> = (0..40).map(|k| truth.point_at(0.3 + k as f64 * 0.1)).collect();
        let e = fit(&pts).unwrap();
        assert!((e.a_m - truth.a_m).abs() < 1e-8 && (e.b_m - truth.b_m).abs() < 1e-8);
        assert!((e.x0_m - truth.x0_m).abs() < 1e-8 && (e.phi_rad - truth.phi_rad).abs() < 1e-6);
    }
    #[test]
    fn collinear_points_are_an_error() {
        let pts: Vec<P2> = (0..10).map(|k| [k as f64, 2.0 * k as f64]).collect();
        assert!(fit(&pts).is_err());
        assert!(matches!(fit(&pts[..3]), Err(GeometryError::TooFewPoints { .. })));
    }
}
