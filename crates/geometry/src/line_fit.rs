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

/// Principal axes of a point set: centroid and the eigenvalues (descending)
/// and unit eigenvectors of its scatter matrix / n. The PCA behind the
/// tunnel axis, M3C2 normals and local planes.
#[derive(Debug, Clone, Copy)]
pub struct Pca {
    /// centroid
    pub centroid: P3,
    /// `(eigenvalue, eigenvector)`, eigenvalues descending (m^2)
    pub axes: [(f64, P3); 3],
}

impl Pca {
    /// The direction of least spread: a plane's normal.
    pub fn normal(&self) -> P3 {
        self.axes[2].1
    }
}

/// PCA of the points (at least one). Coordinates are centred on the first
/// point before accumulation to keep precision at UTM scale.
pub fn pca<I: Iterator<Item = P3> + Clone>(points: I) -> Option<Pca> {
    let mut it = points.clone();
    let o = it.next()?;
    let (mut m, mut n) = ([0.0; 3], 0.0);
    for p in points.clone() {
        for k in 0..3 {
            m[k] += p[k] - o[k];
        }
        n += 1.0;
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
    Some(Pca { centroid: [o[0] + m[0], o[1] + m[1], o[2] + m[2]], axes: sym_eigen3(&s) })
}

/// Fit a line to points: the centroid and the principal direction.
///
/// # Errors
/// Fewer than 2 points or all points coincident.
pub fn fit_line(points: &[P3]) -> Result<Line3, GeometryError> {
    if points.len() < 2 {
        return Err(GeometryError::TooFewPoints { n: points.len(), min: 2 });
    }
    let p = pca(points.iter().copied()).ok_or(GeometryError::TooFewPoints { n: 0, min: 2 })?;
    if !(p.axes[0].0 > 0.0) {
        return Err(GeometryError::Degenerate { reason: "all points coincide".into() });
    }
    Ok(Line3 { point: p.centroid, direction: p.axes[0].1, eigenvalues: [p.axes[0].0, p.axes[1].0, p.axes[2].0] })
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
