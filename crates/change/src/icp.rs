//! Robust point-to-plane ICP of one epoch's cloud to another's, on what did
//! not change.
//!
//! # Algorithm
//! Chen & Medioni's point-to-plane ICP (Y. Chen, G. Medioni, "Object
//! modelling by registration of multiple range images", Image Vision
//! Comput. 10 (1992) 145-155, doi:10.1016/0262-8856(92)90066-C), linearised
//! about the moving sample's centroid, with iteratively reweighted least
//! squares: Tukey's biweight of each residual over `tukey_c` times its
//! robust scale (1.4826 MAD). The reference planes are the PCA planes of
//! the reference within `normal_radius_m` (through the neighbourhood's
//! centroid, so the reference's own noise averages out).
//!
//! Changed regions: a 10 mm bulge is down-weighted by the biweight, but a
//! 4 mm ovalisation of a whole block is not (it is within the noise point
//! by point) and would pull the registration by about a millimetre. So the
//! residuals are also averaged in cubes of `patch_m` of the reference
//! frame: a patch whose mean residual is beyond `max(stable_floor_m, 4 x
//! its standard error)` has changed, and its points are left out of the
//! next round. Rounds repeat until the set of stable patches is the same.
//!
//! Degeneracy: a straight, prismatic tunnel does not fix the translation
//! along its axis (and a nearly circular lining alone hardly fixes the roll
//! about it; the road does). The 6 x 6 normal matrix (rotations scaled by
//! the sample's rms radius) is solved in its eigenbasis; directions whose
//! eigenvalue is below `degenerate_ratio` of the largest are not moved
//! (J. Zhang, M. Kaess, S. Singh, "On degeneracy of optimization-based
//! state estimation problems", ICRA 2016, doi:10.1109/ICRA.2016.7487211)
//! and are reported in [`Registration::unconstrained`].

use crate::ChangeError;
use nalgebra::{Matrix6, SymmetricEigen, Vector6};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use tunnelrecon_cloud::kdtree::KdTree;
use tunnelrecon_geometry::linalg::sym_eigen3;
use tunnelrecon_geometry::serde_f64::nan_if_null;
use tunnelrecon_geometry::P3;

/// Parameters of [`register`].
#[derive(Debug, Clone, PartialEq)]
pub struct IcpParams {
    /// radius of the reference planes (m), default 0.12
    pub normal_radius_m: f64,
    /// the moving cloud is thinned on a voxel grid of this spacing (m), default 0.08
    pub sample_spacing_m: f64,
    /// correspondences farther than this are left out (m), default 0.2
    pub max_distance_m: f64,
    /// Tukey's constant (times the robust scale), default 4.685
    pub tukey_c: f64,
    /// iterations per round, default 30
    pub max_iterations: usize,
    /// a step moving no point more than this ends a round (m), default 1e-6
    pub tolerance_m: f64,
    /// side of the patches whose mean residual tells change (m), default 1.0
    pub patch_m: f64,
    /// a patch whose mean residual exceeds this (m) has changed (and 4 standard errors), default 0.001
    pub stable_floor_m: f64,
    /// rounds of stable-patch selection, default 4
    pub max_rounds: usize,
    /// eigenvalues below this share of the largest are degenerate directions, default 1e-3
    pub degenerate_ratio: f64,
}

impl Default for IcpParams {
    fn default() -> Self {
        IcpParams {
            normal_radius_m: 0.12,
            sample_spacing_m: 0.08,
            max_distance_m: 0.2,
            tukey_c: 4.685,
            max_iterations: 30,
            tolerance_m: 1e-6,
            patch_m: 1.0,
            stable_floor_m: 0.001,
            max_rounds: 4,
            degenerate_ratio: 1e-3,
        }
    }
}

/// The registration of the moving cloud to the reference:
/// `p_reference = rotation p_moving + translation_m`.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Registration {
    /// rotation matrix, rows
    pub rotation: [[f64; 3]; 3],
    /// translation (world, m)
    pub translation_m: [f64; 3],
    /// the rotation's angle (rad)
    #[serde(deserialize_with = "nan_if_null")]
    pub angle_rad: f64,
    /// rms of the point-to-plane residuals on the stable patches, weighted (m)
    #[serde(deserialize_with = "nan_if_null")]
    pub rms_m: f64,
    /// robust scale of the residuals (1.4826 MAD, m)
    #[serde(deserialize_with = "nan_if_null")]
    pub robust_scale_m: f64,
    /// rms of the stable patches' mean residuals (m): the alignment error
    /// at the scale of a patch (it holds the patch means' own noise and any
    /// change below the patch threshold too):
    /// an upper bound of the registration error
    #[serde(deserialize_with = "nan_if_null")]
    pub patch_rms_m: f64,
    /// the spread of the stable patches' means beyond their own noise
    /// (1.4826 MAD, the median standard error removed in quadrature, m):
    /// the registration error that the level of detection adds
    #[serde(deserialize_with = "nan_if_null")]
    pub registration_error_m: f64,
    /// sampled moving points
    pub n_samples: usize,
    /// of those, with a correspondence on a stable patch and weight > 0
    pub n_used: usize,
    /// patches with data, and those found changed
    pub n_patches: usize,
    /// patches left out as changed
    pub n_changed_patches: usize,
    /// iterations in all rounds
    pub iterations: usize,
    /// rounds of stable-patch selection
    pub rounds: usize,
    /// whether the stable patches settled within `max_rounds`
    pub converged: bool,
    /// the directions the data do not fix: unit 6-vectors (rotation
    /// rad x rms radius, translation m) in world axes, with their share of
    /// the largest eigenvalue
    pub unconstrained: Vec<Unconstrained>,
    /// standard deviations of the translation (m) and the rotation (rad)
    /// in world axes, from the normal matrix and the rms residual
    pub std_translation_m: [f64; 3],
    /// see `std_translation_m`
    pub std_rotation_rad: [f64; 3],
    /// the translation along the axis that the clouds leave unconstrained,
    /// fixed afterwards from the two epochs' orthophotos (m, added to
    /// `translation_m` along the reference's axis; the median over the
    /// blocks of the texture's shift along the chainage beyond the clouds'
    /// registration); `None`: left as surveyed
    #[serde(default)]
    pub axial_from_orthos_m: Option<f64>,
}

/// A direction of the motion that the data do not fix.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Unconstrained {
    /// rotation part (scaled by the rms radius, m) and translation part (m), unit length
    pub direction: [f64; 6],
    /// its eigenvalue over the largest
    #[serde(deserialize_with = "nan_if_null")]
    pub ratio: f64,
}

impl Registration {
    /// The registered point.
    pub fn apply(&self, p: P3) -> P3 {
        let r = &self.rotation;
        [0, 1, 2].map(|i| r[i][0] * p[0] + r[i][1] * p[1] + r[i][2] * p[2] + self.translation_m[i])
    }

    /// The inverse of [`apply`](Self::apply): B's world point of A's
    /// (`p_B = R^T (p_A - t)`).
    pub fn apply_inverse(&self, w: P3) -> P3 {
        let r = &self.rotation;
        let d = [0, 1, 2].map(|k| w[k] - self.translation_m[k]);
        [0, 1, 2].map(|i| r[0][i] * d[0] + r[1][i] * d[1] + r[2][i] * d[2])
    }

    /// Fix the translation along B's axis that the clouds leave free:
    /// B's texture lies `shift_m` further along B's axis `axis_b` (unit,
    /// world) than the clouds put it, so the registration becomes
    /// `p_A = R (x - shift_m a_B) + t`; recorded in
    /// [`axial_from_orthos_m`](Self::axial_from_orthos_m) as `-shift_m`.
    pub fn fix_axial(&mut self, shift_m: f64, axis_b: P3) {
        let rab = [0, 1, 2].map(|i| (0..3).map(|j| self.rotation[i][j] * axis_b[j]).sum::<f64>());
        for k in 0..3 {
            self.translation_m[k] -= shift_m * rab[k];
        }
        self.axial_from_orthos_m = Some(-shift_m);
    }

    /// The largest distance (m) the registration moves any of `points`.
    pub fn largest_move_m(&self, points: impl IntoIterator<Item = P3>) -> f64 {
        points
            .into_iter()
            .map(|w| {
                let q = self.apply(w);
                (0..3).map(|k| (q[k] - w[k]).powi(2)).sum::<f64>().sqrt()
            })
            .fold(0.0, f64::max)
    }
}

impl Unconstrained {
    /// The share of this direction that is a translation along `axis`
    /// (unit, world): the squared cosine of its translation part with the
    /// axis (1 for a pure slide along it, 0 across it or for a rotation).
    pub fn axial_share(&self, axis: P3) -> f64 {
        let along: f64 = (0..3).map(|k| self.direction[3 + k] * axis[k]).sum();
        along * along
    }
}

fn rodrigues(w: [f64; 3]) -> [[f64; 3]; 3] {
    let th = (w[0] * w[0] + w[1] * w[1] + w[2] * w[2]).sqrt();
    if th < 1e-300 {
        return [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    }
    let [x, y, z] = w.map(|v| v / th);
    let (s, c) = th.sin_cos();
    let k = 1.0 - c;
    [
        [c + x * x * k, x * y * k - z * s, x * z * k + y * s],
        [y * x * k + z * s, c + y * y * k, y * z * k - x * s],
        [z * x * k - y * s, z * y * k + x * s, c + z * z * k],
    ]
}

fn mat_mul(a: &[[f64; 3]; 3], b: &[[f64; 3]; 3]) -> [[f64; 3]; 3] {
    let mut m = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            m[i][j] = (0..3).map(|k| a[i][k] * b[k][j]).sum();
        }
    }
    m
}

fn mat_vec(a: &[[f64; 3]; 3], v: [f64; 3]) -> [f64; 3] {
    [0, 1, 2].map(|i| a[i][0] * v[0] + a[i][1] * v[1] + a[i][2] * v[2])
}

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}

/// The angle of a rotation matrix (rad).
pub fn rotation_angle(r: &[[f64; 3]; 3]) -> f64 {
    // atan2 of |axis| and cos: accurate for small angles, unlike acos
    let s = 0.5 * ((r[2][1] - r[1][2]).powi(2) + (r[0][2] - r[2][0]).powi(2) + (r[1][0] - r[0][1]).powi(2)).sqrt();
    let c = 0.5 * (r[0][0] + r[1][1] + r[2][2] - 1.0);
    s.atan2(c)
}

/// A reference plane: a point of it (the neighbourhood's centroid) and its unit normal.
#[derive(Clone, Copy)]
struct Plane {
    point: P3,
    normal: P3,
}

fn plane_at(tree: &KdTree, c: P3, r: f64) -> Option<Plane> {
    let (n, m, cov) = tree.moments_within(c, r);
    if n < 6 {
        return None;
    }
    let axes = sym_eigen3(&cov);
    // a plane, not a line or a blob: the two largest spreads well above the smallest
    (axes[1].0 > 4.0 * axes[2].0.max(0.0))
        .then(|| Plane { point: [c[0] + m[0], c[1] + m[1], c[2] + m[2]], normal: axes[2].1 })
}

/// A moving point's correspondence: where the motion puts it, the
/// reference plane's normal there and the point-to-plane residual.
struct Corr {
    q: P3,
    normal: P3,
    r: f64,
}

fn correspond(
    tree: &KdTree,
    reference: &[P3],
    rot: &[[f64; 3]; 3],
    tr: [f64; 3],
    s: P3,
    normal_radius_m: f64,
    max_distance_m: f64,
) -> Option<Corr> {
    let m = mat_vec(rot, s);
    let q = [0, 1, 2].map(|i| m[i] + tr[i]);
    let nn = tree.nearest(q);
    if nn.distance_m > max_distance_m {
        return None;
    }
    let pl = plane_at(tree, reference[nn.index], normal_radius_m)?;
    let r = (0..3).map(|k| pl.normal[k] * (q[k] - pl.point[k])).sum::<f64>();
    Some(Corr { q, normal: pl.normal, r })
}

fn median(v: &mut [f64]) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Register `moving` to `reference` (see the module doc).
///
/// # Errors
/// An empty cloud, parameters out of range, too few correspondences
/// (fewer than a tenth of the sampled points near the reference's
/// surfaces: clouds that do not overlap, `ChangeError::NoOverlap`).
pub fn register(reference: &[P3], moving: &[P3], p: &IcpParams) -> Result<Registration, ChangeError> {
    for (name, v) in [
        ("normal radius", p.normal_radius_m),
        ("sample spacing", p.sample_spacing_m),
        ("max distance", p.max_distance_m),
        ("patch size", p.patch_m),
        ("Tukey constant", p.tukey_c),
    ] {
        if !(v > 0.0 && v.is_finite()) {
            return Err(ChangeError::Parameter { name, value: v, expected: "a positive number" });
        }
    }
    let tree = KdTree::new(reference).ok_or(ChangeError::Empty { which: "reference" })?;
    if moving.is_empty() {
        return Err(ChangeError::Empty { which: "compared" });
    }
    let sample = crate::voxel_subsample(moving, p.sample_spacing_m);
    let n = sample.len() as f64;
    let centre = [0, 1, 2].map(|k| sample.iter().map(|q| q[k]).sum::<f64>() / n);
    let scale_m = (sample.iter().map(|q| (0..3).map(|k| (q[k] - centre[k]).powi(2)).sum::<f64>()).sum::<f64>() / n)
        .sqrt()
        .max(1e-3);
    let patch_of = |q: P3| [0, 1, 2].map(|k| ((q[k] - centre[k]) / p.patch_m).floor() as i64);
    let mut rot = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    let mut tr = [0.0; 3];
    let mut changed: std::collections::HashSet<[i64; 3]> = Default::default();
    let (mut iterations, mut rounds) = (0, 0);
    let mut last = None;
    let mut unconstrained = Vec::new();
    let mut h_last = Matrix6::zeros();
    while rounds < p.max_rounds {
        rounds += 1;
        for _ in 0..p.max_iterations {
            iterations += 1;
            let corr: Vec<Option<Corr>> = sample
                .par_iter()
                .map(|&s| correspond(&tree, reference, &rot, tr, s, p.normal_radius_m, p.max_distance_m))
                .collect();
            let mut abs: Vec<f64> =
                corr.iter().flatten().filter(|c| !changed.contains(&patch_of(c.q))).map(|c| c.r.abs()).collect();
            if abs.len() < 50.max(sample.len() / 10) {
                return Err(ChangeError::NoOverlap { used: abs.len(), sampled: sample.len() });
            }
            let scale = (1.4826 * median(&mut abs)).max(1e-5);
            let cut = p.tukey_c * scale;
            let mut h = Matrix6::<f64>::zeros();
            let mut g = Vector6::<f64>::zeros();
            let (mut sw, mut swr2, mut used) = (0.0, 0.0, 0usize);
            for c in corr.iter().flatten() {
                let r = c.r;
                if changed.contains(&patch_of(c.q)) || r.abs() >= cut {
                    continue;
                }
                let w = (1.0 - (r / cut).powi(2)).powi(2);
                let lever = [0, 1, 2].map(|k| (c.q[k] - centre[k]) / scale_m);
                let a = cross(lever, c.normal);
                let jv = Vector6::new(a[0], a[1], a[2], c.normal[0], c.normal[1], c.normal[2]);
                h += w * jv * jv.transpose();
                g += w * r * jv;
                sw += w;
                swr2 += w * r * r;
                used += 1;
            }
            let eig = SymmetricEigen::new(h);
            let lmax = eig.eigenvalues.iter().cloned().fold(0.0, f64::max);
            let mut step = Vector6::<f64>::zeros();
            unconstrained.clear();
            for k in 0..6 {
                let l = eig.eigenvalues[k];
                let v = eig.eigenvectors.column(k).into_owned();
                if l > p.degenerate_ratio * lmax {
                    step -= v * (v.dot(&g) / l);
                } else {
                    let mut d = [0.0; 6];
                    d.copy_from_slice(v.as_slice());
                    unconstrained.push(Unconstrained { direction: d, ratio: l / lmax.max(1e-300) });
                }
            }
            h_last = h;
            let w = [step[0] / scale_m, step[1] / scale_m, step[2] / scale_m];
            let dr = rodrigues(w);
            // q' = dR (q - c) + c + dt
            rot = mat_mul(&dr, &rot);
            let tc = [0, 1, 2].map(|i| tr[i] - centre[i]);
            let rt = mat_vec(&dr, tc);
            tr = [0, 1, 2].map(|i| rt[i] + centre[i] + step[3 + i]);
            let moved = (step[0].powi(2) + step[1].powi(2) + step[2].powi(2)).sqrt()
                + (step[3].powi(2) + step[4].powi(2) + step[5].powi(2)).sqrt();
            last = Some((scale, (swr2 / sw.max(1e-300)).sqrt(), used, sample.len()));
            if moved < p.tolerance_m {
                break;
            }
        }
        // the patches' mean residuals at the current motion
        let mut sums: HashMap<[i64; 3], (f64, f64, usize)> = HashMap::new();
        let corr: Vec<Option<Corr>> = sample
            .par_iter()
            .map(|&s| correspond(&tree, reference, &rot, tr, s, p.normal_radius_m, p.max_distance_m))
            .collect();
        let scale = last.map_or(0.0, |l| l.0);
        for c in corr.iter().flatten() {
            let r = c.r;
            if r.abs() < p.tukey_c * scale {
                let e = sums.entry(patch_of(c.q)).or_insert((0.0, 0.0, 0));
                e.0 += r;
                e.1 += r * r;
                e.2 += 1;
            }
        }
        let mut now: std::collections::HashSet<[i64; 3]> = Default::default();
        let mut keys: Vec<&[i64; 3]> = sums.keys().collect();
        keys.sort();
        for k in keys {
            let (s, s2, m) = sums[k];
            if m < 5 {
                continue;
            }
            let mean = s / m as f64;
            let sd = ((s2 / m as f64 - mean * mean).max(0.0) * m as f64 / (m as f64 - 1.0)).sqrt();
            if mean.abs() > p.stable_floor_m.max(4.0 * sd / (m as f64).sqrt()) {
                now.insert(*k);
            }
        }
        // settled: at most 1 % of the patches changed their verdict
        let flips = now.symmetric_difference(&changed).count();
        // (a round that first leaves patches out is never the last: its motion still held them)
        let converged = flips * 100 <= sums.len().max(1) && !(rounds == 1 && !now.is_empty());
        let done = converged || rounds == p.max_rounds;
        changed = now;
        if done {
            // the stable patches' means, their spread beyond their own noise
            let mut means = Vec::new();
            let mut se2 = Vec::new();
            // in key order: the float sums below are the same bytes run to run
            let mut keys: Vec<&[i64; 3]> = sums.keys().collect();
            keys.sort();
            for k in keys {
                let v = &sums[k];
                if v.2 >= 20 && !changed.contains(k) {
                    let (m, n) = (v.0 / v.2 as f64, v.2 as f64);
                    means.push(m);
                    se2.push(((v.1 / n - m * m).max(0.0) * n / (n - 1.0)) / n);
                }
            }
            let patch_rms = (means.iter().map(|m| m * m).sum::<f64>() / means.len().max(1) as f64).sqrt();
            let spread = 1.4826 * median(&mut means.iter().map(|m| m.abs()).collect::<Vec<f64>>());
            let noise2 = median(&mut se2);
            let registration_error = (spread * spread - noise2).max(0.0).sqrt();
            let (scale, rms, used, n_samples) = last.unwrap_or((f64::NAN, f64::NAN, 0, 0));
            // covariance of the step: rms^2 H^-1 on the constrained directions
            let eig = SymmetricEigen::new(h_last);
            let lmax = eig.eigenvalues.iter().cloned().fold(0.0, f64::max);
            let mut var = [0.0; 6];
            for k in 0..6 {
                let l = eig.eigenvalues[k];
                if l > p.degenerate_ratio * lmax {
                    let v = eig.eigenvectors.column(k);
                    for i in 0..6 {
                        var[i] += v[i] * v[i] / l;
                    }
                }
            }
            let s2 = rms * rms;
            return Ok(Registration {
                rotation: rot,
                translation_m: tr,
                angle_rad: rotation_angle(&rot),
                rms_m: rms,
                robust_scale_m: scale,
                patch_rms_m: patch_rms,
                registration_error_m: registration_error,
                n_samples,
                n_used: used,
                n_patches: sums.len(),
                n_changed_patches: changed.len(),
                iterations,
                rounds,
                converged,
                unconstrained,
                std_translation_m: [3, 4, 5].map(|i| (s2 * var[i]).sqrt()),
                std_rotation_rad: [0, 1, 2].map(|i| (s2 * var[i]).sqrt() / scale_m),
                axial_from_orthos_m: None,
            });
        }
    }
    Err(ChangeError::Parameter { name: "rounds", value: 0.0, expected: "at least one round" })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn registration(w: [f64; 3], t: [f64; 3]) -> Registration {
        Registration {
            rotation: rodrigues(w),
            translation_m: t,
            angle_rad: 0.0,
            rms_m: 0.0,
            robust_scale_m: 0.0,
            patch_rms_m: 0.0,
            registration_error_m: 0.0,
            n_samples: 0,
            n_used: 0,
            n_patches: 0,
            n_changed_patches: 0,
            iterations: 0,
            rounds: 0,
            converged: true,
            unconstrained: Vec::new(),
            std_translation_m: [0.0; 3],
            std_rotation_rad: [0.0; 3],
            axial_from_orthos_m: None,
        }
    }

    #[test]
    fn the_inverse_undoes_the_registration() {
        let r = registration([0.01, -0.02, 0.3], [1.5, -2.0, 0.25]);
        for p in [[0.0, 0.0, 0.0], [10.0, -3.0, 2.0], [-250.0, 40.0, 7.5]] {
            let back = r.apply_inverse(r.apply(p));
            for k in 0..3 {
                assert!((back[k] - p[k]).abs() < 1e-12, "{back:?} {p:?}");
            }
            // and the other way round
            let fwd = r.apply(r.apply_inverse(p));
            for k in 0..3 {
                assert!((fwd[k] - p[k]).abs() < 1e-12, "{fwd:?} {p:?}");
            }
        }
        // a quarter turn about z and a shift, by hand: p_B = R^T (p_A - t)
        let q = registration([0.0, 0.0, std::f64::consts::FRAC_PI_2], [1.0, 2.0, 3.0]);
        let b = q.apply_inverse([1.0, 3.0, 3.0]);
        for (got, want) in b.iter().zip([1.0, 0.0, 0.0]) {
            assert!((got - want).abs() < 1e-15, "{b:?}");
        }
    }

    #[test]
    fn fixing_the_axial_shift_moves_b_back_along_its_own_axis() {
        let mut r = registration([0.0, 0.0, std::f64::consts::FRAC_PI_2], [1.0, 2.0, 3.0]);
        let before = r.clone();
        let axis_b = [1.0, 0.0, 0.0];
        r.fix_axial(0.004, axis_b);
        assert_eq!(r.axial_from_orthos_m, Some(-0.004));
        // p_A = R (x - d a_B) + t for any x
        for x in [[0.0, 0.0, 0.0], [5.0, -1.0, 2.0]] {
            let want = before.apply([x[0] - 0.004, x[1], x[2]]);
            let got = r.apply(x);
            for k in 0..3 {
                assert!((got[k] - want[k]).abs() < 1e-12, "{got:?} {want:?}");
            }
        }
        // R a_B = +y here: the translation lost 4 mm in y
        assert!((r.translation_m[1] - 1.996).abs() < 1e-15 && r.translation_m[0] == 1.0, "{:?}", r.translation_m);
    }

    #[test]
    fn the_largest_move_is_the_farthest_points_distance() {
        // a pure translation moves every point by its length
        let r = registration([0.0; 3], [0.003, 0.004, 0.0]);
        assert!((r.largest_move_m([[0.0; 3], [100.0, 0.0, 0.0]]) - 0.005).abs() < 1e-15);
        assert_eq!(r.largest_move_m(std::iter::empty()), 0.0);
        // a small turn about z through the origin moves a point at x = 100 m by the chord 2 * 100 * sin(a / 2)
        let a = 1e-4;
        let t = registration([0.0, 0.0, a], [0.0; 3]);
        let want = 2.0 * 100.0 * (a / 2.0).sin();
        let got = t.largest_move_m([[1.0, 0.0, 0.0], [100.0, 0.0, 0.0], [-50.0, 0.0, 0.0]]);
        assert!((got - want).abs() < 1e-12, "{got} {want}");
    }

    #[test]
    fn the_axial_share_of_a_direction_is_its_translation_along_the_axis_squared() {
        let s = 0.5f64.sqrt();
        let u = |direction| Unconstrained { direction, ratio: 0.0 };
        let axis = [0.0, 1.0, 0.0];
        assert_eq!(u([0.0, 0.0, 0.0, 0.0, 1.0, 0.0]).axial_share(axis), 1.0);
        assert_eq!(u([0.0, 0.0, 0.0, 0.0, -1.0, 0.0]).axial_share(axis), 1.0);
        assert_eq!(u([0.0, 1.0, 0.0, 0.0, 0.0, 0.0]).axial_share(axis), 0.0);
        assert_eq!(u([0.0, 0.0, 0.0, 1.0, 0.0, 0.0]).axial_share(axis), 0.0);
        // half a roll about the axis, half a slide along it
        assert!((u([0.0, s, 0.0, 0.0, s, 0.0]).axial_share(axis) - 0.5).abs() < 1e-15);
    }
}
