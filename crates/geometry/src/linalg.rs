//! Small dense linear algebra: what the fits need, no more.

/// Solve `A x = b` for a small symmetric positive (semi)definite `A` by
/// Cholesky; `None` if `A` is not positive definite.
pub fn solve_spd<const N: usize>(a: &[[f64; N]; N], b: &[f64; N]) -> Option<[f64; N]> {
    let mut l = [[0.0; N]; N];
    for i in 0..N {
        for j in 0..=i {
            let mut s = a[i][j];
            for k in 0..j {
                s -= l[i][k] * l[j][k];
            }
            if i == j {
                if !(s > 0.0) || !s.is_finite() {
                    return None;
                }
                l[i][i] = s.sqrt();
            } else {
                l[i][j] = s / l[j][j];
            }
        }
    }
    let mut y = [0.0; N];
    for i in 0..N {
        let mut s = b[i];
        for k in 0..i {
            s -= l[i][k] * y[k];
        }
        y[i] = s / l[i][i];
    }
    let mut x = [0.0; N];
    for i in (0..N).rev() {
        let mut s = y[i];
        for k in i + 1..N {
            s -= l[k][i] * x[k];
        }
        x[i] = s / l[i][i];
    }
    Some(x)
}

/// Inverse of a small symmetric positive definite matrix.
pub fn inverse_spd<const N: usize>(a: &[[f64; N]; N]) -> Option<[[f64; N]; N]> {
    let mut inv = [[0.0; N]; N];
    for j in 0..N {
        let mut e = [0.0; N];
        e[j] = 1.0;
        let col = solve_spd(a, &e)?;
        for i in 0..N {
            inv[i][j] = col[i];
        }
    }
    Some(inv)
}

/// Inverse of a 3x3 matrix, `None` if singular.
pub fn inverse3(m: &[[f64; 3]; 3]) -> Option<[[f64; 3]; 3]> {
    let c = |r0: usize, c0: usize, r1: usize, c1: usize| m[r0][c0] * m[r1][c1] - m[r0][c1] * m[r1][c0];
    let cof = [
        [c(1, 1, 2, 2), -c(1, 0, 2, 2), c(1, 0, 2, 1)],
        [-c(0, 1, 2, 2), c(0, 0, 2, 2), -c(0, 0, 2, 1)],
        [c(0, 1, 1, 2), -c(0, 0, 1, 2), c(0, 0, 1, 1)],
    ];
    let det = m[0][0] * cof[0][0] + m[0][1] * cof[0][1] + m[0][2] * cof[0][2];
    let scale = m.iter().flatten().fold(0.0f64, |s, v| s.max(v.abs()));
    if !(det.abs() > 1e-14 * scale.powi(3)) || !det.is_finite() {
        return None;
    }
    let mut inv = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            inv[i][j] = cof[j][i] / det;
        }
    }
    Some(inv)
}

/// Real eigenvalues of a general 3x3 matrix (roots of its characteristic
/// cubic, polished by Newton), with one eigenvector each.
///
/// nalgebra has no general (non-symmetric) eigen-solver; Halir-Flusser needs
/// exactly this one.
pub fn real_eigen3(m: &[[f64; 3]; 3]) -> Vec<(f64, [f64; 3])> {
    // characteristic polynomial: l^3 - tr l^2 + c2 l - det
    let tr = m[0][0] + m[1][1] + m[2][2];
    let c2 = m[0][0] * m[1][1] - m[0][1] * m[1][0] + m[0][0] * m[2][2] - m[0][2] * m[2][0] + m[1][1] * m[2][2]
        - m[1][2] * m[2][1];
    let det = m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1]) - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
        + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]);
    let mut roots = cubic_real_roots(-tr, c2, -det);
    for r in roots.iter_mut() {
        for _ in 0..3 {
            let f = ((*r - tr) * *r + c2) * *r - det;
            let df = (3.0 * *r - 2.0 * tr) * *r + c2;
            if df != 0.0 {
                *r -= f / df;
            }
        }
    }
    roots
        .into_iter()
        .filter_map(|l| {
            let a = [[m[0][0] - l, m[0][1], m[0][2]], [m[1][0], m[1][1] - l, m[1][2]], [m[2][0], m[2][1], m[2][2] - l]];
            let cands = [cross(a[0], a[1]), cross(a[0], a[2]), cross(a[1], a[2])];
            let best = cands.into_iter().max_by(|x, y| norm2(*x).total_cmp(&norm2(*y)))?;
            let n = norm2(best).sqrt();
            (n > 0.0).then(|| (l, [best[0] / n, best[1] / n, best[2] / n]))
        })
        .collect()
}

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}
fn norm2(a: [f64; 3]) -> f64 {
    a[0] * a[0] + a[1] * a[1] + a[2] * a[2]
}

/// Real roots of `x^3 + a x^2 + b x + c`.
fn cubic_real_roots(a: f64, b: f64, c: f64) -> Vec<f64> {
    let q = (a * a - 3.0 * b) / 9.0;
    let r = (2.0 * a * a * a - 9.0 * a * b + 27.0 * c) / 54.0;
    let q3 = q * q * q;
    if r * r < q3 {
        let th = (r / q3.sqrt()).clamp(-1.0, 1.0).acos();
        let sq = -2.0 * q.sqrt();
        (0..3).map(|k| sq * ((th + 2.0 * std::f64::consts::PI * k as f64) / 3.0).cos() - a / 3.0).collect()
    } else {
        let aa = -r.signum() * (r.abs() + (r * r - q3).sqrt()).cbrt();
        let bb = if aa != 0.0 { q / aa } else { 0.0 };
        vec![aa + bb - a / 3.0]
    }
}

/// Eigen-decomposition of a symmetric 3x3 matrix by cyclic Jacobi rotations:
/// eigenvalues in descending order with their unit eigenvectors.
pub fn sym_eigen3(m: &[[f64; 3]; 3]) -> [(f64, [f64; 3]); 3] {
    let mut a = *m;
    let mut v = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    for _ in 0..64 {
        let off = a[0][1].powi(2) + a[0][2].powi(2) + a[1][2].powi(2);
        if off < 1e-30 * (a[0][0].powi(2) + a[1][1].powi(2) + a[2][2].powi(2)).max(1e-300) {
            break;
        }
        for (p, q) in [(0, 1), (0, 2), (1, 2)] {
            if a[p][q].abs() < 1e-300 {
                continue;
            }
            let theta = (a[q][q] - a[p][p]) / (2.0 * a[p][q]);
            let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
            let t = if theta == 0.0 { 1.0 } else { t };
            let c = 1.0 / (t * t + 1.0).sqrt();
            let s = t * c;
            for k in 0..3 {
                let (akp, akq) = (a[k][p], a[k][q]);
                a[k][p] = c * akp - s * akq;
                a[k][q] = s * akp + c * akq;
            }
            for k in 0..3 {
                let (apk, aqk) = (a[p][k], a[q][k]);
                a[p][k] = c * apk - s * aqk;
                a[q][k] = s * apk + c * aqk;
            }
            for row in v.iter_mut() {
                let (vkp, vkq) = (row[p], row[q]);
                row[p] = c * vkp - s * vkq;
                row[q] = s * vkp + c * vkq;
            }
        }
    }
    let mut out = [0, 1, 2].map(|k| (a[k][k], [v[0][k], v[1][k], v[2][k]]));
    out.sort_by(|x, y| y.0.total_cmp(&x.0));
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spd_solve_and_inverse() {
        let a = [[4.0, 1.0, 0.5], [1.0, 3.0, 0.2], [0.5, 0.2, 2.0]];
        let x = solve_spd(&a, &[1.0, 2.0, 3.0]).unwrap();
        for i in 0..3 {
            let r: f64 = (0..3).map(|j| a[i][j] * x[j]).sum::<f64>() - [1.0, 2.0, 3.0][i];
            assert!(r.abs() < 1e-14);
        }
        let inv = inverse_spd(&a).unwrap();
        let inv3 = inverse3(&a).unwrap();
        for i in 0..3 {
            for j in 0..3 {
                assert!((inv[i][j] - inv3[i][j]).abs() < 1e-14);
            }
        }
        assert!(solve_spd(&[[1.0, 2.0], [2.0, 1.0]], &[1.0, 1.0]).is_none());
    }

    #[test]
    fn eigen_of_known_matrices() {
        // non-symmetric with eigenvalues 1, 2, 3
        let m = [[2.0, 1.0, 0.0], [0.0, 3.0, 0.0], [1.0, 0.0, 1.0]];
        let mut ev: Vec<f64> = real_eigen3(&m).iter().map(|x| x.0).collect();
        ev.sort_by(f64::total_cmp);
        for (got, want) in ev.iter().zip([1.0, 2.0, 3.0]) {
            assert!((got - want).abs() < 1e-12);
        }
        for (l, v) in real_eigen3(&m) {
            for i in 0..3 {
                let mv: f64 = (0..3).map(|j| m[i][j] * v[j]).sum();
                assert!((mv - l * v[i]).abs() < 1e-10);
            }
        }
        let s = [[2.0, 1.0, 0.0], [1.0, 2.0, 0.0], [0.0, 0.0, 5.0]];
        let e = sym_eigen3(&s);
        assert!((e[0].0 - 5.0).abs() < 1e-12 && (e[1].0 - 3.0).abs() < 1e-12 && (e[2].0 - 1.0).abs() < 1e-12);
        assert!((e[1].1[0].abs() - 0.5f64.sqrt()).abs() < 1e-12);
    }
}
