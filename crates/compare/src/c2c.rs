//! Cloud-to-cloud distance, as CloudCompare's C2C (Girardeau-Montaut et
//! al., "Change detection on points cloud data acquired with a ground laser
//! scanner", ISPRS WG III/3, 2005): for every point of the compared cloud
//! the distance to its nearest reference point, or, with a local model, to
//! the least-squares plane of its `k` nearest reference points. The compared
//! cloud's point order is kept.

use crate::CompareError;
use rayon::prelude::*;
use tunnelrecon_cloud::kdtree::KdTree;
use tunnelrecon_geometry::line_fit::pca;
use tunnelrecon_geometry::P3;

/// The local model of C2C.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LocalModel {
    /// the nearest point (CloudCompare's default)
    None,
    /// the least-squares plane of the `k` nearest reference points
    Plane {
        /// neighbours
        k: usize,
    },
}

/// Parameters of [`c2c`].
#[derive(Debug, Clone, Copy)]
pub struct C2cParams {
    /// the local model
    pub model: LocalModel,
    /// distances above this are reported as this (CloudCompare's "max dist"); none by default
    pub max_distance_m: Option<f64>,
}

impl Default for C2cParams {
    fn default() -> Self {
        C2cParams { model: LocalModel::None, max_distance_m: None }
    }
}

/// Distances of `compared` to `reference` (m), in the compared cloud's order.
///
/// # Errors
/// An empty cloud, a local model with fewer than 3 neighbours, a
/// non-positive maximum distance.
pub fn c2c(reference: &[P3], compared: &[P3], p: &C2cParams) -> Result<Vec<f64>, CompareError> {
    if reference.is_empty() {
        return Err(CompareError::Empty { which: "reference" });
    }
    if let Some(m) = p.max_distance_m {
        if !(m > 0.0) {
            return Err(CompareError::Parameter {
                name: "max distance",
                value: m,
                expected: "a positive distance in metres",
            });
        }
    }
    if let LocalModel::Plane { k } = p.model {
        if k < 3 {
            return Err(CompareError::Parameter {
                name: "k",
                value: k as f64,
                expected: "at least 3 neighbours for a plane",
            });
        }
    }
    let tree = KdTree::new(reference).ok_or(CompareError::Empty { which: "reference" })?;
    Ok(compared
        .par_iter()
        .map(|&q| {
            let d = match p.model {
                LocalModel::None => tree.nearest(q).distance_m,
                LocalModel::Plane { k } => {
                    let nn = tree.nearest_n(q, k);
                    plane_distance(reference, &nn.iter().map(|n| n.index).collect::<Vec<_>>(), q)
                        .unwrap_or(nn[0].distance_m)
                }
            };
            p.max_distance_m.map_or(d, |m| d.min(m))
        })
        .collect())
}

/// Distance of `q` to the least-squares plane of the points `idx`.
fn plane_distance(pts: &[P3], idx: &[usize], q: P3) -> Option<f64> {
    let p = pca(idx.iter().map(|&i| pts[i]))?;
    // a plane needs two clear directions
    (p.axes[1].0 > 1e-12 * p.axes[0].0.max(1e-300)).then(|| {
        let (n, c) = (p.normal(), p.centroid);
        ((q[0] - c[0]) * n[0] + (q[1] - c[1]) * n[1] + (q[2] - c[2]) * n[2]).abs()
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use tunnelrecon_geometry::rng::Rng;

    fn brute(reference: &[P3], q: P3) -> f64 {
        reference
            .iter()
            .map(|p| ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2)).sqrt())
            .fold(f64::INFINITY, f64::min)
    }

    #[test]
    fn equals_brute_force_on_random_and_scan_line_clouds() {
        let mut rng = Rng::new(9);
        let random: Vec<P3> = (0..3000)
            .map(|_| {
                [
                    350_000.0 + rng.uniform(0.0, 10.0),
                    4_800_000.0 + rng.uniform(0.0, 10.0),
                    500.0 + rng.uniform(0.0, 2.0),
                ]
            })
            .collect();
        // scan lines: whole lines of points sharing x and z
        let mut lines = Vec::new();
        for l in 0..30 {
            for k in 0..100 {
                lines.push([350_000.0 + l as f64 * 0.05, 4_800_000.0 + k as f64 * 0.02, 500.0 + (l % 3) as f64 * 0.1]);
            }
        }
        for reference in [random.clone(), lines.clone()] {
            let compared: Vec<P3> = (0..2000)
                .map(|_| {
                    [
                        350_000.0 + rng.uniform(-0.5, 10.5),
                        4_800_000.0 + rng.uniform(-0.5, 10.5),
                        500.0 + rng.uniform(-0.5, 2.5),
                    ]
                })
                .collect();
            let d = c2c(&reference, &compared, &C2cParams::default()).unwrap();
            for (q, dist) in compared.iter().zip(&d) {
                assert_eq!(*dist, brute(&reference, *q), "exact equality with brute force");
            }
        }
        // the plane model measures the offset from a noisy plane, not the point spacing
        let plane: Vec<P3> = (0..10_000).map(|k| [(k % 100) as f64 * 0.02, (k / 100) as f64 * 0.02, 0.0]).collect();
        let q = [[1.011, 1.007, 0.005]];
        let d0 = c2c(&plane, &q, &C2cParams::default()).unwrap()[0];
        let d1 = c2c(&plane, &q, &C2cParams { model: LocalModel::Plane { k: 12 }, ..Default::default() }).unwrap()[0];
        assert!(d0 > 0.006 && (d1 - 0.005).abs() < 1e-12, "{d0} {d1}");
        assert!(c2c(&[], &q, &C2cParams::default()).is_err());
    }
}
