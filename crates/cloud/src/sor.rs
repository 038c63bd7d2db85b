//! Statistical Outlier Removal, as CloudCompare's SOR filter (after PCL's
//! `StatisticalOutlierRemoval`; R. B. Rusu et al., "Towards 3D point cloud
//! based object maps for household environments", Robotics and Autonomous
//! Systems 56(11), 2008, doi:10.1016/j.robot.2008.08.005).
//!
//! # Algorithm
//! For every point the mean distance to its `k` nearest neighbours (itself
//! excluded) is computed; with `mu` and `sigma` the mean and standard
//! deviation of these means over the cloud, a point is kept when its mean
//! distance is at most `mu + n_sigma * sigma`.

use crate::kdtree::KdTree;
use rayon::prelude::*;

/// Parameters of [`sor`].
#[derive(Debug, Clone, Copy)]
pub struct SorParams {
    /// neighbours per point (CloudCompare default 6)
    pub k: usize,
    /// standard-deviation multiplier (CloudCompare default 1.0)
    pub n_sigma: f64,
}

impl Default for SorParams {
    fn default() -> Self {
        SorParams { k: 6, n_sigma: 1.0 }
    }
}

/// Flags of the points to keep, and the threshold used (m).
pub fn sor(points: &[[f64; 3]], params: &SorParams) -> (Vec<bool>, f64) {
    if points.len() <= params.k || params.k == 0 {
        return (vec![true; points.len()], f64::INFINITY);
    }
    // more points than k >= 1: the tree is never empty, and if it were, every point stays
    let Some(tree) = KdTree::new(points) else { return (vec![true; points.len()], f64::INFINITY) };
    let means: Vec<f64> = points
        .par_iter()
        .map(|&p| {
            let nn = tree.nearest_n(p, params.k + 1);
            // drop one zero-distance entry: the point itself (duplicates stay)
            let s: f64 = nn.iter().skip(1).map(|n| n.distance_m).sum();
            s / params.k as f64
        })
        .collect();
    let n = means.len() as f64;
    let mu = means.iter().sum::<f64>() / n;
    let var = means.iter().map(|m| (m - mu).powi(2)).sum::<f64>() / (n - 1.0).max(1.0);
    let thr = mu + params.n_sigma * var.sqrt();
    (means.iter().map(|&m| m <= thr).collect(), thr)
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn isolated_points_go_dense_points_stay() {
        let mut pts = Vec::new();
        for i in 0..30 {
            for j in 0..30 {
                pts.push([i as f64 * 0.01, j as f64 * 0.01, 0.0]);
            }
        }
        pts.push([5.0, 5.0, 5.0]);
        pts.push([-3.0, 0.0, 1.0]);
        let (keep, thr) = sor(&pts, &SorParams::default());
        assert!(!keep[900] && !keep[901]);
        assert!(keep[..900].iter().filter(|&&k| k).count() > 850);
        assert!(thr > 0.01 && thr < 1.0);
    }
}
