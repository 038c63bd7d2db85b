//! Least-squares 3D line: the principal axis of a point set (orthogonal
//! regression by the eigenvector of the largest eigenvalue of the scatter
//! matrix). Used for the tunnel axis through the fitted section centres and
//! for a first axis guess from a cloud.

use crate::linalg::sym_eigen3;
use crate::{GeometryError, P3};

/// A line through `point` with unit `direction`, and the scatter eigenvalues
/// (descending) that tell how line-like the points are.
#[derive(Debug, Clone, Copy)]
pub struct Line3 {
    /// centroid of the points
    pub point: P3,
    /// unit direction
    pub direction: P3,
    /// eigenvalues of the scatter matrix / n, descending (m^2)
    pub eigenvalues: [f64; 3],
}

/// Fit a line to points (optionally weighted). Coordinates are centred on
/// the first point before accumulation to keep precision at UTM scale.
///
/// # Errors
/// Fewer than 2 points or all points coincident.
pub fn fit_line(points: &[P3]) -> Result<Line3, GeometryError> {
    if points.len() < 2 {
        return Err(GeometryError::TooFewPoints { n: points.len(), min: 2 });
    }
    let o = points[0];
    let n = points.len() as f64;
    let mut m = [0.0; 3];
    for p in points {
        for k in 0..3 {
            m[k] += p[k] - o[k];
        }
    }
    let m = m.map(|v| v / n);
    let mut s = [[0.0; 3]; 3];
    for p in points {
        let d = [p[0] - o[0] - m[0], p[1] - o[1] - m[1], p[2] - o[2] - m[2]];
        for r in 0..3 {
            for c in 0..3 {
                s[r][c] += d[r] * d[c] / n;
            }
        }
    }
    let e = sym_eigen3(&s);
    if !(e[0].0 > 0.0) {
        return Err(GeometryError::Degenerate { reason: "all points coincide".into() });
    }
    Ok(Line3 {
        point: [o[0] + m[0], o[1] + m[1], o[2] + m[2]],
        direction: e[0].1,
        eigenvalues: [e[0].0, e[1].0, e[2].0],
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn recovers_an_oblique_line() {
        let d = crate::v3::normalize([3.0, 1.0, 0.03]).unwrap();
        let pts: Vec<P3> = (0..20)
            .map(|k| {
                let t = k as f64;
                [350_000.0 + t * d[0] + 1e-3 * (k % 3) as f64, 4_800_000.0 + t * d[1], 500.0 + t * d[2]]
            })
            .collect();
        let l = fit_line(&pts).unwrap();
        assert!(crate::v3::dot(l.direction, d).abs() > 1.0 - 1e-8);
    }
}
