//! M3C2: multiscale model-to-model cloud comparison.
//!
//! # Algorithm
//! D. Lague, N. Brodu, J. Leroux, "Accurate 3D comparison of complex
//! topography with terrestrial laser scanner: application to the Rangitikei
//! canyon (N-Z)", ISPRS J. Photogramm. Remote Sens. 82 (2013) 10-26,
//! doi:10.1016/j.isprsjprs.2013.04.009. At each core point: the normal of
//! the reference points within `normal_radius` (PCA: the eigenvector of the
//! smallest eigenvalue), oriented toward the tunnel axis (a tunnel's normals
//! must not be oriented to +Z); in a cylinder of `cylinder_radius` around
//! that normal, at most `max_depth` along it, the points of each cloud are
//! projected on the normal; the distance is the mean of the compared minus
//! the mean of the reference (py4dgeo's sign, epoch 1 = reference), and
//! `LoD95 = 1.96 (sqrt(s1^2/n1 + s2^2/n2) + reg)` with `s` the sample
//! standard deviations of the projections. A core point whose cylinder
//! misses either cloud has no distance (NaN), never zero.
//!
//! All lengths are radii and half-lengths (CloudCompare's dialog asks for
//! diameters: its "normal scale" and "projection scale" are twice ours).

use crate::CompareError;
use rayon::prelude::*;
use serde::Serialize;
use tunnelrecon_cloud::kdtree::KdTree;
use tunnelrecon_cloud::{ExtraDim, ExtraType};
use tunnelrecon_geometry::linalg::sym_eigen3;
use tunnelrecon_geometry::v3::{dot, sub};
use tunnelrecon_geometry::P3;

/// Which way the normals point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Orientation {
    /// toward the nearest point of the line `point + t direction` (the tunnel axis)
    TowardAxis {
        /// a point of the axis
        point: P3,
        /// its direction
        direction: P3,
    },
    /// toward a point
    TowardPoint(P3),
}

/// How a cylinder's points become one distance.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Aggregate {
    /// mean and standard deviation (Lague et al.; py4dgeo's default)
    MeanStd,
    /// median and interquartile range / 1.349 (robust)
    MedianIqr,
}

/// Parameters of [`m3c2`]. The defaults suit a tunnel lining compared
/// with an MLS cloud of ~2 cm spacing (the paper's Fig. 12); set
/// `orientation` to the tunnel's axis.
#[derive(Debug, Clone, PartialEq)]
pub struct M3c2Params {
    /// radii of the normal estimation (m): one radius, or several for
    /// multi-scale normals (Lague et al. 2013, 4.1.2): at each core point the
    /// normal of the radius where the reference is most planar, planarity
    /// `(l2 - l3) / l1` of the covariance eigenvalues `l1 >= l2 >= l3`
    /// (py4dgeo's criterion; on a tie the first radius listed); default `[0.1]`
    pub normal_radii_m: Vec<f64>,
    /// radius of the projection cylinder (m), default 0.05
    pub cylinder_radius_m: f64,
    /// half-length of the cylinder along the normal (m), default 0.3
    pub max_depth_m: f64,
    /// registration error added to the level of detection (m), default 0
    pub registration_error_m: f64,
    /// normal orientation; default toward the world origin, which is right
    /// for no tunnel: give its axis ([`Orientation::TowardAxis`])
    pub orientation: Orientation,
    /// aggregation, default [`Aggregate::MeanStd`]
    pub aggregate: Aggregate,
}

impl Default for M3c2Params {
    fn default() -> Self {
        M3c2Params {
            normal_radii_m: vec![0.1],
            cylinder_radius_m: 0.05,
            max_depth_m: 0.3,
            registration_error_m: 0.0,
            orientation: Orientation::TowardPoint([0.0; 3]),
            aggregate: Aggregate::MeanStd,
        }
    }
}

/// The default spacing of the core points (m): the compared or reference
/// cloud thinned by [`subsample`] every 10 cm.
pub const DEFAULT_CORE_SPACING_M: f64 = 0.1;

/// One core point's result.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct M3c2Point {
    /// M3C2 distance (m), NaN without data
    pub distance_m: f64,
    /// level of detection at 95 % (m)
    pub lod95_m: f64,
    /// reference points in the cylinder
    pub n1: u32,
    /// compared points in the cylinder
    pub n2: u32,
    /// the normal
    pub normal: P3,
    /// the normal radius used (m), NaN without a normal
    pub normal_radius_m: f64,
    /// |distance| > LoD95
    pub significant: bool,
    /// spread of the reference projections (m)
    pub spread1_m: f64,
    /// spread of the compared projections (m)
    pub spread2_m: f64,
}

/// The per-core-point dimensions of an M3C2 output cloud, in the order of
/// [`output_columns`]: the names PDAL's filters.m3c2 and CloudCompare give
/// them (`m3c2_distance`, `lod95`, `n1`, `n2`, `nx`, `ny`, `nz`,
/// `significant`) and the normal radius used.
pub fn output_dims() -> Vec<ExtraDim> {
    vec![
        ExtraDim::new("m3c2_distance", ExtraType::F64, "M3C2 distance (m)"),
        ExtraDim::new("lod95", ExtraType::F64, "level of detection 95% (m)"),
        ExtraDim::new("n1", ExtraType::U32, "reference points in cylinder"),
        ExtraDim::new("n2", ExtraType::U32, "compared points in cylinder"),
        ExtraDim::new("nx", ExtraType::F32, "normal x"),
        ExtraDim::new("ny", ExtraType::F32, "normal y"),
        ExtraDim::new("nz", ExtraType::F32, "normal z"),
        ExtraDim::new("significant", ExtraType::U8, "|distance| > lod95"),
        ExtraDim::new("normal_radius", ExtraType::F32, "normal radius used (m)"),
    ]
}

/// The values of [`output_dims`] for every core point's result, one column
/// per dimension (the distance first).
pub fn output_columns(r: &[M3c2Point]) -> Vec<Vec<f64>> {
    let col = |f: &dyn Fn(&M3c2Point) -> f64| r.iter().map(f).collect::<Vec<f64>>();
    vec![
        col(&|x| x.distance_m),
        col(&|x| x.lod95_m),
        col(&|x| x.n1 as f64),
        col(&|x| x.n2 as f64),
        col(&|x| x.normal[0]),
        col(&|x| x.normal[1]),
        col(&|x| x.normal[2]),
        col(&|x| x.significant as u8 as f64),
        col(&|x| x.normal_radius_m),
    ]
}

/// Core points: the reference subsampled on a voxel grid of `spacing_m`,
/// the first point of each voxel in the cloud's order (deterministic).
pub fn subsample(points: &[P3], spacing_m: f64) -> Vec<P3> {
    let mut v = VoxelSubsample::new(spacing_m);
    for p in points {
        v.push(*p);
    }
    v.points
}

/// A voxel-grid subsample built while streaming: the first point of each
/// voxel of `spacing` (grid anchored at the first point), so a cloud of
/// hundreds of millions of points thins to what the grid keeps without
/// being held in memory.
pub struct VoxelSubsample {
    spacing: f64,
    origin: Option<P3>,
    seen: std::collections::HashSet<[i64; 3], std::hash::BuildHasherDefault<VoxelHasher>>,
    /// the kept points, in stream order
    pub points: Vec<P3>,
}

impl VoxelSubsample {
    /// An empty subsample at `spacing_m`.
    pub fn new(spacing_m: f64) -> Self {
        VoxelSubsample { spacing: spacing_m, origin: None, seen: Default::default(), points: Vec::new() }
    }
    /// Offer one point.
    pub fn push(&mut self, p: P3) {
        let o = *self.origin.get_or_insert(p);
        let key = [0, 1, 2].map(|k| ((p[k] - o[k]) / self.spacing).floor() as i64);
        if self.seen.insert(key) {
            self.points.push(p);
        }
    }
}

/// A fast hash for voxel keys (multiply-rotate, as rustc's FxHash): the
/// keys are small integers, not adversarial input.
#[derive(Default)]
pub struct VoxelHasher(u64);

impl std::hash::Hasher for VoxelHasher {
    fn finish(&self) -> u64 {
        self.0
    }
    fn write(&mut self, bytes: &[u8]) {
        for b in bytes {
            self.write_u64(u64::from(*b));
        }
    }
    fn write_i64(&mut self, v: i64) {
        self.write_u64(v as u64);
    }
    fn write_u64(&mut self, v: u64) {
        self.0 = (self.0.rotate_left(5) ^ v).wrapping_mul(0x51_7c_c1_b7_27_22_0a_95);
    }
}

/// The normal of the reference points within `r` of `c`: the smallest
/// principal axis of their covariance ([`KdTree::moments_within`]).
/// Returns the normal and the planarity `(l2 - l3) / l1`.
fn normal_at(tree: &KdTree, c: P3, r: f64) -> Option<(P3, f64)> {
    let (n, _, cov) = tree.moments_within(c, r);
    if n < 3 {
        return None;
    }
    let axes = sym_eigen3(&cov);
    (axes[1].0 > 0.0).then(|| (axes[2].1, (axes[1].0 - axes[2].0.max(0.0)) / axes[0].0))
}

/// The normal of the most planar of the radii (the first on a tie).
fn multiscale_normal(tree: &KdTree, c: P3, radii: &[f64]) -> Option<(P3, f64)> {
    let mut best: Option<(P3, f64, f64)> = None;
    for &r in radii {
        if let Some((n, planarity)) = normal_at(tree, c, r) {
            if best.is_none_or(|b| planarity > b.2) {
                best = Some((n, r, planarity));
            }
        }
    }
    best.map(|(n, r, _)| (n, r))
}

fn aggregate(v: &mut [f64], how: Aggregate) -> (f64, f64) {
    let n = v.len() as f64;
    match how {
        Aggregate::MeanStd => {
            let m = v.iter().sum::<f64>() / n;
            let var = if v.len() > 1 { v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0) } else { 0.0 };
            (m, var.sqrt())
        }
        Aggregate::MedianIqr => {
            v.sort_by(f64::total_cmp);
            let q = |p: f64| tunnelrecon_geometry::stats::percentile_sorted(v, p);
            (q(50.0), (q(75.0) - q(25.0)) / 1.349)
        }
    }
}

/// The projections on the normal of the points in the cylinder of radius
/// `r` and half-length `depth` around the normal through `c`. A long
/// cylinder is searched as slabs of about its radius (fewer candidates than
/// one big sphere); each slab keeps the half-open range of `along` it
/// covers, so every point counts once and the result is the textbook
/// cylinder `|along| <= depth`, `radial <= r`.
fn cylinder(tree: &KdTree, c: P3, n: P3, r: f64, depth: f64, out: &mut Vec<f64>) {
    out.clear();
    let slabs = (depth / r).ceil().max(1.0) as usize;
    let h = depth / slabs as f64; // half-thickness of a slab
    for k in 0..slabs {
        let mid = -depth + (2 * k + 1) as f64 * h;
        let (lo, hi) = (mid - h, mid + h);
        let last = k + 1 == slabs;
        let q = [c[0] + mid * n[0], c[1] + mid * n[1], c[2] + mid * n[2]];
        // offsets from c, the same bits in every slab, so a point on a slab
        // boundary lands in exactly one
        tree.for_each_within(q, (r * r + h * h).sqrt(), c, |_, d| {
            let along = dot(d, n);
            let radial2 = dot(d, d) - along * along;
            let in_slab = along >= lo && (along < hi || (last && along <= hi));
            if in_slab && along.abs() <= depth && radial2 <= r * r {
                out.push(along);
            }
        });
    }
}

/// M3C2 distances at the core points, in their order.
///
/// # Errors
/// Empty clouds, non-positive radii.
pub fn m3c2(reference: &[P3], compared: &[P3], core: &[P3], p: &M3c2Params) -> Result<Vec<M3c2Point>, CompareError> {
    if p.normal_radii_m.is_empty() {
        return Err(CompareError::Parameter {
            name: "normal radius",
            value: f64::NAN,
            expected: "at least one normal radius",
        });
    }
    for (name, v) in p
        .normal_radii_m
        .iter()
        .map(|&r| ("normal radius", r))
        .chain([("cylinder radius", p.cylinder_radius_m), ("max depth", p.max_depth_m)])
    {
        if !(v > 0.0 && v.is_finite()) {
            return Err(CompareError::Parameter {
                name,
                value: v,
                expected: "a positive radius in metres (radii, not CloudCompare's diameters)",
            });
        }
    }
    if !(p.registration_error_m >= 0.0) {
        return Err(CompareError::Parameter {
            name: "registration error",
            value: p.registration_error_m,
            expected: "zero or a positive distance in metres",
        });
    }
    let t1 = KdTree::new(reference).ok_or(CompareError::Empty { which: "reference" })?;
    let t2 = KdTree::new(compared).ok_or(CompareError::Empty { which: "compared" })?;
    if core.is_empty() {
        return Err(CompareError::Empty { which: "core-point" });
    }
    Ok(core
        .par_iter()
        .map_init(
            || (Vec::new(), Vec::new()),
            |(a, b), &c| {
                let Some((mut n, used)) = multiscale_normal(&t1, c, &p.normal_radii_m) else {
                    return M3c2Point {
                        distance_m: f64::NAN,
                        lod95_m: f64::NAN,
                        n1: 0,
                        n2: 0,
                        normal: [f64::NAN; 3],
                        normal_radius_m: f64::NAN,
                        significant: false,
                        spread1_m: f64::NAN,
                        spread2_m: f64::NAN,
                    };
                };
                let toward = match p.orientation {
                    Orientation::TowardPoint(q) => sub(q, c),
                    Orientation::TowardAxis { point, direction } => {
                        let t = dot(sub(c, point), direction) / dot(direction, direction);
                        sub([point[0] + t * direction[0], point[1] + t * direction[1], point[2] + t * direction[2]], c)
                    }
                };
                if dot(n, toward) < 0.0 {
                    n = n.map(|v| -v);
                }
                cylinder(&t1, c, n, p.cylinder_radius_m, p.max_depth_m, a);
                cylinder(&t2, c, n, p.cylinder_radius_m, p.max_depth_m, b);
                let (n1, n2) = (a.len() as u32, b.len() as u32);
                if n1 == 0 || n2 == 0 {
                    return M3c2Point {
                        distance_m: f64::NAN,
                        lod95_m: f64::NAN,
                        n1,
                        n2,
                        normal: n,
                        normal_radius_m: used,
                        significant: false,
                        spread1_m: f64::NAN,
                        spread2_m: f64::NAN,
                    };
                }
                let (m1, s1) = aggregate(a, p.aggregate);
                let (m2, s2) = aggregate(b, p.aggregate);
                let d = m2 - m1;
                let lod = 1.96 * ((s1 * s1 / n1 as f64 + s2 * s2 / n2 as f64).sqrt() + p.registration_error_m);
                M3c2Point {
                    distance_m: d,
                    lod95_m: lod,
                    n1,
                    n2,
                    normal: n,
                    normal_radius_m: used,
                    significant: d.abs() > lod,
                    spread1_m: s1,
                    spread2_m: s2,
                }
            },
        )
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn output_columns_follow_output_dims() {
        let p = M3c2Point {
            distance_m: 0.004,
            lod95_m: 0.001,
            n1: 12,
            n2: 9,
            normal: [0.0, 0.6, 0.8],
            normal_radius_m: 0.1,
            significant: true,
            spread1_m: 0.0,
            spread2_m: 0.0,
        };
        let cols = output_columns(&[p, M3c2Point { significant: false, distance_m: f64::NAN, ..p }]);
        let dims = output_dims();
        assert_eq!(cols.len(), dims.len());
        let at = |name: &str| &cols[dims.iter().position(|d| d.name == name).unwrap()];
        assert_eq!(at("m3c2_distance")[0], 0.004);
        assert!(at("m3c2_distance")[1].is_nan());
        assert_eq!((at("n1")[0], at("n2")[0], at("nz")[0]), (12.0, 9.0, 0.8));
        assert_eq!(at("significant"), &vec![1.0, 0.0]);
        assert_eq!(at("normal_radius")[1], 0.1);
    }
    use tunnelrecon_geometry::rng::Rng;

    /// A cylinder-shaped "tunnel" of radius 5 m; the compared cloud is the
    /// same surface moved 5 mm toward the axis.
    #[test]
    fn recovers_a_known_offset_with_normals_toward_the_axis() {
        let mut rng = Rng::new(4);
        let ring = |r: f64, rng: &mut Rng| -> Vec<P3> {
            (0..40_000)
                .map(|_| {
                    let a = rng.uniform(0.0, std::f64::consts::PI);
                    let z = rng.uniform(0.0, 4.0);
                    let rr = r + rng.gauss(0.0, 0.002);
                    [rr * a.cos(), z, rr * a.sin()]
                })
                .collect()
        };
        let reference = ring(5.0, &mut rng);
        let compared = ring(4.995, &mut rng);
        let core = subsample(&reference, 0.5);
        let p = M3c2Params {
            normal_radii_m: vec![0.3],
            cylinder_radius_m: 0.15,
            max_depth_m: 0.5,
            registration_error_m: 0.0,
            orientation: Orientation::TowardAxis { point: [0.0; 3], direction: [0.0, 1.0, 0.0] },
            aggregate: Aggregate::MeanStd,
        };
        let r = m3c2(&reference, &compared, &core, &p).unwrap();
        let good: Vec<(&M3c2Point, &P3)> = r.iter().zip(&core).filter(|(x, _)| x.distance_m.is_finite()).collect();
        assert!(good.len() > core.len() * 9 / 10);
        for (x, c) in &good {
            // moved toward the axis, along the inward normal: +5 mm
            assert!((x.distance_m - 0.005).abs() < 0.0015, "{}", x.distance_m);
            assert!(x.lod95_m > 0.0 && x.lod95_m < 0.002);
            // the normal points inward, toward the axis (the y line)
            let l = c[0].hypot(c[2]);
            let inward = -(x.normal[0] * c[0] + x.normal[2] * c[2]) / l;
            assert!(inward > 0.99, "normal {:?} at {c:?}", x.normal);
        }
        let good: Vec<&M3c2Point> = good.into_iter().map(|(x, _)| x).collect();
        let mean: f64 = good.iter().map(|x| x.distance_m).sum::<f64>() / good.len() as f64;
        assert!((mean - 0.005).abs() < 0.0002, "{mean}");
        // the slab search is the textbook cylinder: brute force agrees
        for (x, c) in r.iter().zip(&core).take(200) {
            if !x.distance_m.is_finite() {
                continue;
            }
            let n = x.normal;
            let count = reference
                .iter()
                .filter(|q| {
                    let d = sub(**q, *c);
                    let a = dot(d, n);
                    a.abs() <= p.max_depth_m && dot(d, d) - a * a <= p.cylinder_radius_m * p.cylinder_radius_m
                })
                .count();
            assert_eq!(count as u32, x.n1);
        }
        // a core point far from both clouds has no data, not zero
        let far = m3c2(&reference, &compared, &[[0.0, 2.0, 0.0]], &p).unwrap();
        assert!(far[0].distance_m.is_nan() && far[0].n1 == 0);
        assert!(m3c2(&reference, &compared, &core, &M3c2Params { cylinder_radius_m: 0.0, ..p.clone() }).is_err());
        assert!(m3c2(&reference, &compared, &core, &M3c2Params { normal_radii_m: vec![], ..p.clone() }).is_err());
        assert!(m3c2(&reference, &compared, &core, &M3c2Params { normal_radii_m: vec![0.3, -1.0], ..p }).is_err());
    }

    /// Multi-scale normals: on a plane with a step, the small radius sees
    /// the step's corner as a crease and the large one averages it away;
    /// where the plane is flat and rough at small scale, the larger radius is
    /// more planar. The chosen radius is, by brute force, the one of highest
    /// planarity.
    #[test]
    fn multiscale_normal_picks_the_most_planar_radius() {
        let mut rng = Rng::new(9);
        // a plane z = 0 roughened at a 2 cm wavelength
        let pts: Vec<P3> = (0..60_000)
            .map(|_| {
                let (x, y) = (rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 1.0));
                [x, y, 0.004 * (x * 300.0).sin() + rng.gauss(0.0, 0.0005)]
            })
            .collect();
        let tree = KdTree::new(&pts).unwrap();
        let radii = [0.01, 0.05, 0.2];
        for c in [[0.0, 0.0, 0.0], [0.3, -0.2, 0.0], [-0.5, 0.5, 0.0]] {
            let (n, r) = multiscale_normal(&tree, c, &radii).unwrap();
            let brute = |r: f64| {
                let nb: Vec<P3> = pts
                    .iter()
                    .filter(|p| (0..3).map(|k| (p[k] - c[k]).powi(2)).sum::<f64>() <= r * r)
                    .copied()
                    .collect();
                let a = tunnelrecon_geometry::line_fit::pca(nb.into_iter()).unwrap().axes;
                (a[1].0 - a[2].0) / a[0].0
            };
            let best = radii.iter().copied().max_by(|a, b| brute(*a).total_cmp(&brute(*b))).unwrap();
            assert_eq!(r, best);
            assert_eq!(r, 0.2, "the widest radius smooths the roughness");
            assert!(n[2].abs() > 0.999, "{n:?}");
        }
    }
}
