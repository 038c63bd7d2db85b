//! The tunnel axis: the first guess from the cloud's subsample, and the
//! helpers of the axis/section iteration (orientation, rebasing, how far
//! an axis moved at the lining).

use crate::ProfileError;
use tunnelrecon_geometry::line_fit::fit_line;
use tunnelrecon_geometry::v3::{dot, sub};
use tunnelrecon_geometry::{BlockFrame, P3};

pub(crate) fn orient(dir: P3, like: P3) -> P3 {
    if dot(dir, like) < 0.0 {
        [-dir[0], -dir[1], -dir[2]]
    } else {
        dir
    }
}

/// East-positive (north if exactly north-south) orientation of a first axis.
pub(crate) fn east_positive(d: P3) -> P3 {
    if d[0] < -1e-12 || (d[0].abs() <= 1e-12 && d[1] < 0.0) {
        [-d[0], -d[1], -d[2]]
    } else {
        d
    }
}

pub(crate) fn sub3(a: P3, b: P3) -> P3 {
    sub(a, b)
}

pub(crate) fn project_on_line(p: P3, point: P3, d: P3) -> P3 {
    let t = dot(sub(p, point), d);
    [point[0] + t * d[0], point[1] + t * d[1], point[2] + t * d[2]]
}

pub(crate) fn spread_along(points: &[P3], d: P3) -> f64 {
    let cs: Vec<f64> = points.iter().map(|p| dot(sub(*p, points[0]), d)).collect();
    cs.iter().cloned().fold(f64::NEG_INFINITY, f64::max) - cs.iter().cloned().fold(f64::INFINITY, f64::min)
}

/// Move a frame's origin to the lowest chainage of the subsample, chainage 0 there.
pub(crate) fn rebase(f: &BlockFrame, sub: &[P3]) -> BlockFrame {
    let cmin = sub.iter().map(|&p| f.chainage(p)).fold(f64::INFINITY, f64::min);
    let mut g = f.with_origin_at(cmin);
    g.chainage_at_origin_m = 0.0;
    g
}

/// Largest displacement between two frames' section coordinates of points
/// within `radius` of the axis over `length` (m).
pub(crate) fn axis_shift_m(a: &BlockFrame, b: &BlockFrame, radius: f64, length: f64) -> f64 {
    let mut worst = 0.0f64;
    for c in [0.0, length] {
        for (x, y) in [(0.0, 0.0), (radius, 0.0), (-radius, 0.0), (0.0, radius), (0.0, -radius)] {
            let w = a.world_from_block([x, a.chainage_at_origin_m + c, y]);
            let l = b.block_from_world(w);
            let back = a.block_from_world(w);
            worst = worst.max((l[0] - back[0]).abs()).max((l[2] - back[2]).abs()).max((l[1] - back[1]).abs());
        }
    }
    worst
}

/// The first axis guess: the principal direction of the cloud in 3D when
/// the cloud is clearly elongated (it then carries the slope), else the
/// principal horizontal direction.
pub(crate) fn first_axis(sub: &[P3]) -> Result<(P3, P3), ProfileError> {
    if let Ok(line) = fit_line(sub) {
        if line.eigenvalues[0] > 2.0 * line.eigenvalues[1] && line.direction[2].abs() < 0.5 {
            return Ok((line.point, east_positive(line.direction)));
        }
    }
    horizontal_principal(sub)
}

pub(crate) fn horizontal_principal(sub: &[P3]) -> Result<(P3, P3), ProfileError> {
    let o = sub[0];
    let n = sub.len() as f64;
    let (mut mx, mut my, mut mz) = (0.0, 0.0, 0.0);
    for p in sub {
        mx += p[0] - o[0];
        my += p[1] - o[1];
        mz += p[2] - o[2];
    }
    mx /= n;
    my /= n;
    mz /= n;
    let (mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0);
    for p in sub {
        let (dx, dy) = (p[0] - o[0] - mx, p[1] - o[1] - my);
        sxx += dx * dx;
        sxy += dx * dy;
        syy += dy * dy;
    }
    let ang = 0.5 * (2.0 * sxy).atan2(sxx - syy);
    let lmax = 0.5 * (sxx + syy) + (0.25 * (sxx - syy).powi(2) + sxy * sxy).sqrt();
    let lmin = sxx + syy - lmax;
    if !(lmax > 1.2 * lmin) {
        return Err(ProfileError::Axis {
            reason: "the cloud is not elongated horizontally (a block shorter than the tunnel is wide?); give [axis] start and end in survey.toml".into(),
        });
    }
    let d = east_positive([ang.cos(), ang.sin(), 0.0]);
    Ok(([o[0] + mx, o[1] + my, o[2] + mz], d))
}
