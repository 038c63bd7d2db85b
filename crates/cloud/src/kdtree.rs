//! Nearest-neighbour search over a 3D cloud: kiddo's `ImmutableKdTree`
//! (sound on scan lines, where many points share a coordinate; kiddo's
//! mutable tree is not). Coordinates are shifted to a local origin first so
//! that distances keep full f64 precision at UTM scale.

use kiddo::{ImmutableKdTree, SquaredEuclidean};
use std::num::NonZero;

/// A static kd-tree over points, queried by index.
pub struct KdTree {
    tree: ImmutableKdTree<f64, 3>,
    origin: [f64; 3],
    n: usize,
}

/// A neighbour: index into the indexed points and Euclidean distance (m).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Neighbour {
    /// index of the point
    pub index: usize,
    /// distance (m)
    pub distance_m: f64,
}

impl KdTree {
    /// Build over `points` (at least one).
    pub fn new(points: &[[f64; 3]]) -> Option<Self> {
        let origin = *points.first()?;
        let local: Vec<[f64; 3]> =
            points.iter().map(|p| [p[0] - origin[0], p[1] - origin[1], p[2] - origin[2]]).collect();
        let tree = ImmutableKdTree::new_from_slice(&local).ok()?;
        Some(KdTree { tree, origin, n: points.len() })
    }

    /// Number of indexed points.
    pub fn len(&self) -> usize {
        self.n
    }

    /// Whether no points are indexed (never: construction needs one).
    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    fn local(&self, p: [f64; 3]) -> [f64; 3] {
        [p[0] - self.origin[0], p[1] - self.origin[1], p[2] - self.origin[2]]
    }

    /// The nearest indexed point.
    pub fn nearest(&self, p: [f64; 3]) -> Neighbour {
        let r = self.tree.query(&self.local(p)).nearest_one::<SquaredEuclidean<f64>>().execute();
        Neighbour { index: r.item as usize, distance_m: r.distance.sqrt() }
    }

    /// The `k` nearest indexed points, closest first.
    pub fn nearest_n(&self, p: [f64; 3], k: usize) -> Vec<Neighbour> {
        let Some(k) = NonZero::new(k.min(self.n)) else {
            return Vec::new();
        };
        self.tree
            .query(&self.local(p))
            .nearest_n::<SquaredEuclidean<f64>>(k)
            .execute()
            .into_iter()
            .map(|r| Neighbour { index: r.item as usize, distance_m: r.distance.sqrt() })
            .collect()
    }

    /// All indexed points within `radius_m`, in no particular order.
    pub fn within(&self, p: [f64; 3], radius_m: f64) -> Vec<Neighbour> {
        self.tree
            .query(&self.local(p))
            .within::<SquaredEuclidean<f64>>(radius_m * radius_m)
            .unsorted()
            .execute()
            .into_iter()
            .map(|r| Neighbour { index: r.item as usize, distance_m: r.distance.sqrt() })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tunnelrecon_geometry::rng::Rng;

    fn brute(points: &[[f64; 3]], q: [f64; 3]) -> f64 {
        points
            .iter()
            .map(|p| ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2)).sqrt())
            .fold(f64::INFINITY, f64::min)
    }

    #[test]
    fn nearest_equals_brute_force_on_scan_lines() {
        let mut rng = Rng::new(5);
        // scan lines: many points share x (and z) exactly
        let mut pts = Vec::new();
        for line in 0..40 {
            for k in 0..100 {
                pts.push([350_000.0 + line as f64 * 0.02, 4_800_000.0 + k as f64 * 0.01, 500.0 + (k % 7) as f64 * 0.5]);
            }
        }
        let tree = KdTree::new(&pts).unwrap();
        for _ in 0..2000 {
            let q = [
                350_000.0 + rng.uniform(-0.1, 0.9),
                4_800_000.0 + rng.uniform(-0.1, 1.1),
                500.0 + rng.uniform(-0.5, 3.5),
            ];
            let n = tree.nearest(q);
            assert_eq!(n.distance_m, brute(&pts, q));
        }
        let k = tree.nearest_n(pts[17], 5);
        assert_eq!(k[0].distance_m, 0.0);
        assert!(k.windows(2).all(|w| w[0].distance_m <= w[1].distance_m));
    }
}
