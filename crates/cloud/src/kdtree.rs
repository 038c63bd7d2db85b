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

    /// Visit every indexed point within `radius_m` of `p`, in no particular
    /// order, as its index and its offset from `from` (no allocation: the
    /// offsets come from the tree's own copy of the points, which is also
    /// kinder to the cache than indexing the caller's slice). Offsets from
    /// one `from` are bit-identical across queries.
    pub fn for_each_within(&self, p: [f64; 3], radius_m: f64, from: [f64; 3], mut f: impl FnMut(usize, [f64; 3])) {
        let o = self.local(from);
        self.tree
            .query(&self.local(p))
            .within::<SquaredEuclidean<f64>>(radius_m * radius_m)
            .unsorted()
            .with_points()
            .without_distances()
            .visit(|r| f(r.item as usize, [r.point[0] - o[0], r.point[1] - o[1], r.point[2] - o[2]]));
    }
}

impl KdTree {
    /// The moments of the indexed points within `radius_m` of `c`: their
    /// count, their mean offset from `c` and their (population) covariance,
    /// accumulated in the visitor relative to `c` (nothing is allocated).
    /// The normals of M3C2 and the planes of ICP are its smallest axis.
    pub fn moments_within(&self, c: [f64; 3], radius_m: f64) -> (usize, [f64; 3], [[f64; 3]; 3]) {
        let (mut n, mut m, mut s) = (0usize, [0.0; 3], [[0.0; 3]; 3]);
        self.for_each_within(c, radius_m, c, |_, d| {
            n += 1;
            for i in 0..3 {
                m[i] += d[i];
                for j in i..3 {
                    s[i][j] += d[i] * d[j];
                }
            }
        });
        if n == 0 {
            return (0, m, s);
        }
        let nf = n as f64;
        let m = m.map(|v| v / nf);
        let mut cov = [[0.0; 3]; 3];
        for i in 0..3 {
            for j in i..3 {
                cov[i][j] = s[i][j] / nf - m[i] * m[j];
                cov[j][i] = cov[i][j];
            }
        }
        (n, m, cov)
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
        // the visitor sees exactly the points of a brute-force ball, with their offsets
        for _ in 0..200 {
            let q = [350_000.0 + rng.uniform(0.0, 0.8), 4_800_000.0 + rng.uniform(0.0, 1.0), 501.0];
            let mut a: Vec<usize> =
                (0..pts.len()).filter(|&i| (0..3).map(|k| (pts[i][k] - q[k]).powi(2)).sum::<f64>() <= 0.49).collect();
            let mut b = Vec::new();
            tree.for_each_within(q, 0.7, q, |i, d| {
                let e = [pts[i][0] - q[0], pts[i][1] - q[1], pts[i][2] - q[2]];
                assert!((0..3).all(|k| (d[k] - e[k]).abs() < 1e-9));
                b.push(i);
            });
            a.sort_unstable();
            b.sort_unstable();
            assert_eq!(a, b);
            assert!(!a.is_empty());
        }
        // the moments of a ball equal the brute force's
        let q = [350_000.3, 4_800_000.4, 501.2];
        let ball: Vec<[f64; 3]> = pts
            .iter()
            .filter(|p| (0..3).map(|k| (p[k] - q[k]).powi(2)).sum::<f64>() <= 0.36)
            .map(|p| [p[0] - q[0], p[1] - q[1], p[2] - q[2]])
            .collect();
        let (n, m, cov) = tree.moments_within(q, 0.6);
        assert_eq!(n, ball.len());
        let nf = n as f64;
        for i in 0..3 {
            let mi = ball.iter().map(|p| p[i]).sum::<f64>() / nf;
            assert!((m[i] - mi).abs() < 1e-9);
            for j in 0..3 {
                let mj = ball.iter().map(|p| p[j]).sum::<f64>() / nf;
                let c = ball.iter().map(|p| (p[i] - mi) * (p[j] - mj)).sum::<f64>() / nf;
                assert!((cov[i][j] - c).abs() < 1e-9, "{i} {j}");
            }
        }
        assert_eq!(tree.moments_within([0.0; 3], 1.0).0, 0);
        let k = tree.nearest_n(pts[17], 5);
        assert_eq!(k[0].distance_m, 0.0);
        assert!(k.windows(2).all(|w| w[0].distance_m <= w[1].distance_m));
    }
}
