//! The inverse of an image with per-line poses ([`LinePoses`]): for a
//! world point on the lining, the scan line whose camera plane holds it and
//! the sensor pixel that sees it (docs/trajectory.md, "The inverse of a
//! whole-run image").
//!
//! # The scan line
//! The point's camera-frame `z` (out of the scan plane, m) at line `k`,
//! `z(k) = e_z . R(k)^T (w - t(k))`, is monotone in `k` near the point (the
//! camera sweeps past it) and, between two of the poses' knots, the pose is
//! one linear piece (position linear, attitude one slerp), so `z` is nearly
//! linear there: a secant from a guess (the previous row's line, or the
//! line of the point's chainage) meets `|dk| < 1e-7` line in 2-4 steps.
//! When the secant leaves the image's lines or does not settle, the line
//! is bracketed on the knots (a sign change of `z` between two knots,
//! found by bisection over them) and the secant restarted inside the
//! bracket, kept in it by bisection (regula falsi, Illinois).
//!
//! # The pixel
//! The in-plane angle `atan2(y, x)` of the point in that line's camera
//! frame through the camera model ([`Intrinsics::pixel_of`]); `None` behind
//! the camera or outside the sensor (`-0.5 .. pixels - 0.5`).
//!
//! # Occlusion
//! As the lofted ortho's rule ([`crate::ortho_lofted`]): where the lining's
//! section there is not convex (a measured or design profile), the ray from
//! the projection centre to the point is cast and must first meet the
//! lining within 0.1 mm of the point; an ellipse seen from inside hides
//! nothing.

use nalgebra::{Isometry3, Point3};
use tunnelrecon_camera::{Intrinsics, LinePoses, SensorPose};
use tunnelrecon_geometry::lining::{LiningSurface, Ray3};
use tunnelrecon_geometry::P3;

/// A point is hidden when the ray's first hit is farther than this (m) from it.
const HIDDEN_M: f64 = 1e-4;
/// The secant stops below this step (lines).
const LINE_TOLERANCE: f64 = 1e-7;
/// A point this close to a line's camera plane (m) is on it.
const ON_PLANE_M: f64 = 1e-9;
/// A point this close to an end line's plane (m; 2e-4 line at a 5 mm step)
/// is on it.
const ON_END_M: f64 = 1e-6;
/// Secant steps at most before the bracketed search.
const SECANT_STEPS: usize = 12;

/// The point `w` in the camera frame of line `k`.
fn in_camera(poses: &dyn LinePoses, w: P3, k: f64) -> nalgebra::Point3<f64> {
    let iso: Isometry3<f64> = poses.world_from_camera(k);
    iso.inverse_transform_point(&Point3::from(w))
}

/// The (fractional) scan line whose camera plane holds world point `w`,
/// from a first guess `guess` (see the module docs); `None` when no line
/// of the image's (`poses.lines()` within `lines`) holds it.
pub fn line_of_world(poses: &dyn LinePoses, lines: std::ops::Range<f64>, w: P3, guess: f64) -> Option<f64> {
    let r = poses.lines();
    // a micro-line of slack: a point cast on the first or last line may sit a hair beyond it
    let (lo, hi) = (r.start.max(lines.start) - 1e-5, r.end.min(lines.end) + 1e-5);
    if !(hi > lo) {
        return None;
    }
    let z = |k: f64| in_camera(poses, w, k).z;
    // the secant from the guess
    let mut k0 = guess.clamp(lo, hi);
    let mut k1 = if k0 + 1.0 <= hi { k0 + 1.0 } else { k0 - 1.0 };
    let (mut z0, mut z1) = (z(k0), z(k1));
    for _ in 0..SECANT_STEPS {
        if z1 == z0 {
            break;
        }
        let k2 = k1 - z1 * (k1 - k0) / (z1 - z0);
        if !k2.is_finite() || k2 < lo - 1.0 || k2 > hi + 1.0 {
            break;
        }
        let clamped = k2 < lo - LINE_TOLERANCE || k2 > hi + LINE_TOLERANCE;
        (k0, z0) = (k1, z1);
        k1 = k2.clamp(lo, hi);
        z1 = z(k1);
        if (k1 - k0).abs() < LINE_TOLERANCE || (z1.abs() < ON_PLANE_M && !clamped) {
            // settled on the plane, not held at an end of the lines by the clamp
            if !clamped {
                return Some(k1);
            }
            break;
        }
    }
    bracketed(poses, &z, lo, hi)
}

/// The line of `z = 0` bracketed on the knots (and the ends): bisection
/// over them for a sign change, then regula falsi (Illinois) inside.
fn bracketed(poses: &dyn LinePoses, z: &dyn Fn(f64) -> f64, lo: f64, hi: f64) -> Option<f64> {
    // z changes sign once along the image (the camera passes the point once): bisection over the knots
    // a point on an end line (within a micrometre of its plane: poses held constant past the
    // ends cannot place it closer) is on it, whatever the sign
    let (za, zb) = (z(lo), z(hi));
    if za.abs() < ON_END_M {
        return Some(lo);
    }
    if zb.abs() < ON_END_M {
        return Some(hi);
    }
    if za.signum() == zb.signum() {
        return None;
    }
    let mut pts: Vec<f64> = vec![lo];
    pts.extend(poses.knots().into_iter().filter(|&k| k > lo && k < hi));
    pts.push(hi);
    let (mut a, mut b) = (0usize, pts.len() - 1);
    while b - a > 1 {
        let m = (a + b) / 2;
        if z(pts[m]).signum() == za.signum() {
            a = m;
        } else {
            b = m;
        }
    }
    let (mut ka, mut kb) = (pts[a], pts[b]);
    let (mut fa, mut fb) = (z(ka), z(kb));
    let mut side = 0i8;
    for _ in 0..100 {
        let k = (ka * fb - kb * fa) / (fb - fa);
        let f = z(k);
        if (kb - ka).abs() < LINE_TOLERANCE || f == 0.0 {
            return Some(k);
        }
        if f.signum() == fa.signum() {
            (ka, fa) = (k, f);
            if side == -1 {
                fb *= 0.5;
            }
            side = -1;
        } else {
            (kb, fb) = (k, f);
            if side == 1 {
                fa *= 0.5;
            }
            side = 1;
        }
        if (kb - ka).abs() < LINE_TOLERANCE {
            return Some(0.5 * (ka + kb));
        }
    }
    Some(0.5 * (ka + kb))
}

/// The sensor pixel `(i, k)` (fractional; `i` the sensor pixel, `k` the
/// scan line) that sees world point `w`, from a first guess of its line;
/// `None` outside the image (its lines `0 .. lines`, its pixels) or, with
/// `occluder`, hidden from the camera (see the module docs).
pub fn pixel_of_world(
    cam: &Intrinsics,
    poses: &dyn LinePoses,
    lines: u32,
    occluder: Option<&dyn LiningSurface>,
    w: P3,
    guess: f64,
) -> Option<(f64, f64)> {
    let k = line_of_world(poses, -0.5..lines as f64 - 0.5, w, guess)?;
    let iso = poses.world_from_camera(k);
    Some((pixel_in(cam, &iso, occluder, w)?, k))
}

/// The pixel of `w` in the scan plane of the camera at `iso`, `None`
/// outside the sensor or hidden.
fn pixel_in(cam: &Intrinsics, iso: &Isometry3<f64>, occluder: Option<&dyn LiningSurface>, w: P3) -> Option<f64> {
    let v = iso.inverse_transform_point(&Point3::from(w));
    let axis = SensorPose { x_s_m: 0.0, y_s_m: 0.0, theta_rad: 0.0 };
    let i = cam.pixel_of(&axis, v.y.atan2(v.x))?;
    if !(i >= -0.5 && i <= cam.pixels as f64 - 0.5) {
        return None;
    }
    if let Some(l) = occluder {
        let o: P3 = iso.translation.vector.into();
        let d = [w[0] - o[0], w[1] - o[1], w[2] - o[2]];
        let range = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
        let hit = l.cast(&Ray3 { origin_world: o, dir_world: d.map(|x| x / range) })?;
        if (hit.range_m - range).abs() > HIDDEN_M {
            return None;
        }
    }
    Some(i)
}

/// The last inverse of a run of neighbouring points (an ortho's column, row
/// by row): its line, that line's pose and `dz/dk` there.
#[derive(Debug, Clone, Copy)]
pub struct Track {
    k: f64,
    iso: Isometry3<f64>,
    slope: f64,
}

/// A Newton step's correction (lines) below which it is taken as the line:
/// the step's own error is second order (~1e-8 line), and the pixel's
/// angle, taken at the pose before the correction, moves ~1e-4 px.
const TRACK_TOLERANCE: f64 = 1e-3;

/// [`pixel_of_world`] for points met in order, each near the last
/// (`track`: the last's line, pose and slope): one Newton step on the
/// camera-frame z from the last line with its pose, one pose at the new
/// line, accepted when the correction there is below 1e-3 line; else (and
/// for the first point) the full search from `guess`. About one pose a
/// point instead of four.
pub fn pixel_of_world_tracked(
    cam: &Intrinsics,
    poses: &dyn LinePoses,
    lines: u32,
    occluder: Option<&dyn LiningSurface>,
    w: P3,
    track: &mut Option<Track>,
    guess: f64,
) -> Option<(f64, f64)> {
    let (lo, hi) = (-0.5f64, lines as f64 - 0.5);
    let r = poses.lines();
    if let Some(t) = *track {
        let z0 = t.iso.inverse_transform_point(&Point3::from(w)).z;
        let k1 = t.k - z0 / t.slope;
        if k1.is_finite() && (k1 - t.k).abs() < 1.0 && k1 >= lo.max(r.start) && k1 <= hi.min(r.end) {
            let iso = poses.world_from_camera(k1);
            let z1 = iso.inverse_transform_point(&Point3::from(w)).z;
            let slope = if (k1 - t.k).abs() > 1e-6 { (z1 - z0) / (k1 - t.k) } else { t.slope };
            let dk = z1 / slope;
            if dk.abs() < TRACK_TOLERANCE && slope.is_finite() && slope != 0.0 {
                *track = Some(Track { k: k1, iso, slope });
                let k = k1 - dk;
                if !(lo..=hi).contains(&k) {
                    return None;
                }
                return Some((pixel_in(cam, &iso, occluder, w)?, k));
            }
        }
    }
    let k = line_of_world(poses, lo..hi, w, if guess.is_finite() { guess } else { track.map_or(guess, |t| t.k) })?;
    let iso = poses.world_from_camera(k);
    let h = if k + 0.5 <= hi { 0.5 } else { -0.5 };
    let z0 = iso.inverse_transform_point(&Point3::from(w)).z;
    let zh = poses.world_from_camera(k + h).inverse_transform_point(&Point3::from(w)).z;
    *track = Some(Track { k, iso, slope: (zh - z0) / h });
    Some((pixel_in(cam, &iso, occluder, w)?, k))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mapping::cast_pixel;
    use crate::mapping::tests::sensor;
    use tunnelrecon_camera::Direction;

    #[test]
    fn the_tracked_inverse_of_a_swaying_trajectory_is_the_full_search() {
        // the oracle: the forward cast of pixels along a slanted walk through the image, each
        // inverted by the full search and by the tracked form from its neighbour
        use tunnelrecon_camera::trajectory::Mount;
        let s = sensor(-1.5, 1.0, 159.0, Direction::Ccw);
        let mount = Mount { lever_arm_m: [0.5, 1.5, 2.0], boresight_deg: [159.0, 0.3, -0.3] };
        let poses = crate::mapping::demo_trajectory_poses(&s.frame, 3.0, 5000, 0.002, mount);
        let lining = tunnelrecon_geometry::Prismatic::new(s.profile.clone(), s.frame);
        let (mut track, mut worst, mut n) = (None, 0.0f64, 0);
        for q in 0..4000 {
            // down the sensor and along the lines: neighbouring points as an ortho's rows are
            let (i, k) = ((q % 767) as f64 + 0.3, 200.0 + 1.13 * q as f64);
            let Some(hit) = cast_pixel(&s.camera, &poses, &lining, i, k) else { continue };
            let full = pixel_of_world(&s.camera, &poses, 5000, None, hit.point_world, k + 20.0).unwrap();
            let tracked =
                pixel_of_world_tracked(&s.camera, &poses, 5000, None, hit.point_world, &mut track, f64::NAN).unwrap();
            assert!((full.0 - i).abs() < 1e-5 && (full.1 - k).abs() < 1e-5, "full ({i}, {k}): {full:?}");
            worst = worst.max((tracked.0 - i).abs()).max((tracked.1 - k).abs());
            n += 1;
        }
        assert!(n > 3000 && worst < 1e-3, "{n} points, worst {worst} px");
    }

    #[test]
    fn the_inverse_of_a_block_image_is_its_forward_cast() {
        // the oracle: the forward cast of pixel (i, k) into the lining, then back
        for d in [Direction::Ccw, Direction::Cw] {
            let s = sensor(-1.5, 1.0, 159.0, d);
            let poses = s.poses();
            let lining = tunnelrecon_geometry::Prismatic::new(s.profile.clone(), s.frame);
            for i in [0.0, 17.5, 300.0, 511.25, 767.0] {
                for k in [0.0, 1234.0, 2500.5, 3999.0] {
                    let hit = cast_pixel(&s.camera, &poses, &lining, i, k).unwrap();
                    for guess in [k, k + 300.0, 0.0] {
                        let (i2, k2) = pixel_of_world(&s.camera, &poses, 4000, Some(&lining), hit.point_world, guess)
                            .unwrap_or_else(|| {
                                panic!(
                                    "{d:?} ({i}, {k}) from {guess}: {:?} {:?}",
                                    line_of_world(&poses, -0.5..3999.5, hit.point_world, guess),
                                    pixel_of_world(&s.camera, &poses, 4000, None, hit.point_world, guess)
                                )
                            });
                        assert!((i2 - i).abs() < 1e-6 && (k2 - k).abs() < 1e-6, "{d:?} ({i}, {k}): ({i2}, {k2})");
                    }
                }
            }
            // the tracked form along a column of points: the same pixels
            let mut track = None;
            for i in (0..768).step_by(7) {
                let hit = cast_pixel(&s.camera, &poses, &lining, i as f64, 2000.0).unwrap();
                let (i2, k2) =
                    pixel_of_world_tracked(&s.camera, &poses, 4000, None, hit.point_world, &mut track, 2100.0).unwrap();
                assert!((i2 - i as f64).abs() < 1e-6 && (k2 - 2000.0).abs() < 1e-6, "tracked {i}: ({i2}, {k2})");
            }
            // beyond the image's lines: none
            let hit = cast_pixel(&s.camera, &poses, &lining, 300.0, 3999.0).unwrap();
            let ahead = [0, 1, 2].map(|q| hit.point_world[q] + s.frame.axis[q] * 0.1);
            assert!(pixel_of_world(&s.camera, &poses, 4000, None, ahead, 3999.0).is_none());
        }
    }
}
