//! Uncertainty of the pose: the covariance of the least-squares estimate
//! under the a-priori errors of the data, `(J^T J)^-1 J^T S J (J^T J)^-1`
//! with `S` per target `s_T^2 I + s_px^2 g g^T` (target coordinates with
//! `s_T`, the pixel pick with `s_px`, `g` the hit point's motion per pixel).
//! It does not shrink to zero when three controls fit exactly, as a
//! residual-based estimate would.

use super::problem::Problem;
use super::CalibrationParams;
use crate::model::{pixel_on_profile, SensorPose};
use tunnelrecon_geometry::linalg::inverse3;

/// Standard deviations of `(x_s, y_s, theta)` (m, m, rad), `None` when the
/// normal equations are singular (the targets do not determine the pose).
pub(super) fn pose_sd(prob: &Problem<'_>, pose: SensorPose, params: &CalibrationParams) -> Option<[f64; 3]> {
    let (cam, controls) = (&prob.cam, &prob.controls);
    let (_, j) = prob.jacobian(&pose);
    let mut jtj = [[0.0; 3]; 3];
    for row in &j {
        for a in 0..3 {
            for b in 0..3 {
                jtj[a][b] += row[a] * row[b];
            }
        }
    }
    let mut meat = [[0.0; 3]; 3];
    for (q, t) in controls.iter().enumerate() {
        let h0 = pixel_on_profile(t.section, cam, &pose, t.pixel - 0.5).ok();
        let h1 = pixel_on_profile(t.section, cam, &pose, t.pixel + 0.5).ok();
        let gvec = match (h0, h1) {
            (Some(a), Some(b)) => [b[0] - a[0], b[1] - a[1]],
            _ => [0.0, 0.0],
        };
        let s2 = params.target_sigma_m * params.target_sigma_m;
        let sp2 = params.pick_sigma_px * params.pick_sigma_px;
        let cov = [
            [s2 + sp2 * gvec[0] * gvec[0], sp2 * gvec[0] * gvec[1]],
            [sp2 * gvec[0] * gvec[1], s2 + sp2 * gvec[1] * gvec[1]],
        ];
        let (r0, r1) = (j[2 * q], j[2 * q + 1]);
        for a in 0..3 {
            for b in 0..3 {
                meat[a][b] +=
                    r0[a] * (cov[0][0] * r0[b] + cov[0][1] * r1[b]) + r1[a] * (cov[1][0] * r0[b] + cov[1][1] * r1[b]);
            }
        }
    }
    let inv = inverse3(&jtj)?;
    let mut c = [[0.0; 3]; 3];
    for a in 0..3 {
        for b in 0..3 {
            c[a][b] = (0..3).map(|x| (0..3).map(|y| inv[a][x] * meat[x][y] * inv[y][b]).sum::<f64>()).sum();
        }
    }
    Some([c[0][0].sqrt(), c[1][1].sqrt(), c[2][2].sqrt()])
}
