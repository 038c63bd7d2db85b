//! Whole-run images on the vehicle twin (`simulate --preset curve-small
//! --vehicle`): the per-line poses from the trajectory and the mounting
//! are the twin's own (oracle: the twin's poses, written apart), and the
//! mounting calibrated from targets in groups every quarter of the run is
//! within 10 mm / 0.05 deg of the truth with honest standard deviations;
//! check pixels along the whole run land within 5 mm median / 12 mm p95 of
//! their true points (the poses' share: the rays are cast into the true
//! lining); the same survey as straight blocks without the trajectory is
//! decimetres off.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::sync::Arc;
use tunnelrecon_camera::calibrate::mount::{calibrate_mount, MountParams, MountTarget};
use tunnelrecon_camera::trajectory::{LineTable, Mount, MountedPoses, Trajectory, TrajectoryRow};
use tunnelrecon_camera::{Direction, Intrinsics, LinePoses, TargetRole};
use tunnelrecon_sim::survey::write_vehicle::{vehicle_targets, vehicle_truth};
use tunnelrecon_sim::vehicle::{cast_world, VehicleImage, VehicleRun};
use tunnelrecon_sim::{Lining, Preset, Scenario};

fn trajectory(rows: &[[f64; 7]]) -> Arc<Trajectory> {
    let rows = rows
        .iter()
        .map(|r| TrajectoryRow {
            time_s: r[0],
            position: [r[1], r[2], r[3]],
            roll_deg: r[4],
            pitch_deg: r[5],
            heading_deg: r[6],
        })
        .collect();
    Arc::new(Trajectory::new(rows).unwrap())
}

fn intrinsics(im: &VehicleImage) -> Intrinsics {
    let c = im.camera;
    Intrinsics {
        k1: c.k1,
        k2: c.k2,
        principal_point_px: c.principal_point_px,
        ..Intrinsics::pinhole(
            c.pixels,
            c.pixel_pitch_um,
            c.focal_length_mm,
            if c.ccw { Direction::Ccw } else { Direction::Cw },
        )
    }
}

fn times(im: &VehicleImage) -> LineTable {
    LineTable::new(im.table.iter().map(|&(k, t)| (k as f64, t)).collect(), "time_s").unwrap()
}

fn span(run: &VehicleRun) -> (f64, f64) {
    let t0 = run.images.iter().map(|im| im.table[0].1).fold(f64::INFINITY, f64::min) - 1.0;
    let t1 = run.images.iter().map(|im| im.table[im.table.len() - 1].1).fold(f64::NEG_INFINITY, f64::max) + 1.0;
    (t0, t1)
}

#[test]
fn mounted_poses_are_the_twins_poses() {
    let run = VehicleRun::new(Scenario::preset(Preset::CurveSmall, Lining::Ellipse, 2), 2);
    let (t0, t1) = span(&run);
    // the true body at 200 Hz, no noise
    let rows: Vec<[f64; 7]> = (0..((t1 - t0) * 200.0) as usize)
        .map(|j| {
            let t = t0 + j as f64 / 200.0;
            let b = run.body_at(t);
            let p = b.pose.position;
            [t, p[0], p[1], p[2], b.roll_deg, b.pitch_deg, b.heading_deg]
        })
        .collect();
    let tr = trajectory(&rows);
    let (mut dp, mut da) = (0.0f64, 0.0f64);
    for im in &run.images {
        let m = Mount { lever_arm_m: im.mount.lever_arm_m, boresight_deg: im.mount.boresight_deg };
        let poses = MountedPoses::new(tr.clone(), times(im), m, im.lines).unwrap();
        for k in (0..im.lines).step_by(97) {
            let want = run.camera_at(im, k as f64);
            let got = poses.world_from_camera(k as f64);
            dp = dp.max((0..3).map(|q| (got.translation.vector[q] - want.position[q]).abs()).fold(0.0, f64::max));
            let r = got.rotation.to_rotation_matrix();
            for (col, c) in [(0, 0), (2, 2)] {
                for q in 0..3 {
                    da = da.max((r[(q, col)] - want.rotation[q][c]).abs());
                }
            }
        }
    }
    // linear and slerp interpolation between rows 5 ms apart on a smooth path
    assert!(dp < 1e-4, "position {dp} m");
    // (5e-6 of the axes: 0.03 mm at 6 m)
    assert!(da < 5e-6, "axes {da}");
}

/// What the calibration of one image gives, in mm and deg against the truth.
struct Outcome {
    id: String,
    lever_err_mm: [f64; 3],
    lever_sd_mm: [f64; 3],
    bore_err_deg: [f64; 3],
    bore_sd_deg: [f64; 3],
    check_rmse_mm: f64,
    loo_rmse_mm: f64,
    pixels_mm: Vec<f64>,
    straight_mm: Vec<f64>,
    warnings: Vec<String>,
}

fn percentile(v: &mut [f64], p: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * p).round() as usize]
}

fn calibrate_run(preset: Preset, seed: u64) -> Vec<Outcome> {
    let run = VehicleRun::new(Scenario::preset(preset, Lining::Ellipse, seed), seed);
    let t = &run.scenario.tunnel;
    let table = t.arc_table();
    let (t0, t1) = span(&run);
    let tr = trajectory(&run.ins_rows(t0, t1, run.scenario.seed));
    let (targets, _) = vehicle_targets(&run, &table);
    let truth = vehicle_truth(&run, &table, targets.clone());
    let mut out = Vec::new();
    for im in &run.images {
        let cam = intrinsics(im);
        let mine: Vec<MountTarget> = targets
            .iter()
            .filter(|x| x.image == im.id)
            .map(|x| MountTarget {
                id: x.id.clone(),
                pixel: x.picked_image_row,
                line: x.picked_image_col,
                world: x.picked_world,
                role: if x.role == "control" { TargetRole::Control } else { TargetRole::Check },
            })
            .collect();
        let placeholder = Mount { lever_arm_m: [0.0; 3], boresight_deg: [0.0; 3] };
        let poses = MountedPoses::new(tr.clone(), times(im), placeholder, im.lines).unwrap();
        let cal = calibrate_mount(&cam, &poses, &mine, None, &MountParams::default()).unwrap();
        let m = cal.mount;
        let solved = poses.with_mount(m);
        // check pixels: the calibrated pose's ray cast into the true lining
        let cast = |iso: &nalgebra::Isometry3<f64>, i: f64| {
            let (s, c) = cam.offset_angle(i).sin_cos();
            let d = iso.rotation * nalgebra::Vector3::new(c, s, 0.0);
            let o = iso.translation.vector;
            let c0 = t.to_section([o.x, o.y, o.z])[1];
            cast_world(t, &table, c0, [o.x, o.y, o.z], [d.x, d.y, d.z]).map(|h| h.world)
        };
        let dist = |a: [f64; 3], b: [f64; 3]| ((0..3).map(|q| (a[q] - b[q]).powi(2)).sum::<f64>()).sqrt() * 1e3;
        let mut pixels_mm = Vec::new();
        let mut straight_mm = Vec::new();
        // today's model: the camera fixed in the section of each 20 m block's chord, chainage linear in
        // the line from the lines table's odometer (the nominal step), no sway, no roll or pitch: the
        // true mounting's section pose
        let lever = im.mount.lever_arm_m;
        let (xs, ys) = (-lever[1], lever[2] + run.params.body_y_m);
        let theta = im.mount.boresight_deg[0].to_radians();
        let c_first = run.chainage_at(im.table[0].1) + lever[0];
        for cp in truth.check_pixels.iter().filter(|c| c.image == im.id) {
            if let Some(w) = cast(&solved.world_from_camera(cp.image_col), cp.image_row) {
                pixels_mm.push(dist(w, cp.world));
            }
            let c = c_first + run.params.line_step_m * cp.image_col;
            let b = (c / run.scenario.block_length_m).floor() * run.scenario.block_length_m;
            let (p0, p1) = (t.to_world(0.0, b, 0.0), t.to_world(0.0, b + run.scenario.block_length_m, 0.0));
            let axis = nalgebra::Vector3::from([0, 1, 2].map(|q| p1[q] - p0[q])).normalize();
            let right = axis.cross(&nalgebra::Vector3::z()).normalize();
            let up = right.cross(&axis);
            let centre = nalgebra::Vector3::from(p0) + axis * (c - b);
            let o = centre + right * xs + up * ys;
            let beta = theta + cam.offset_angle(cp.image_row);
            let d = right * beta.cos() + up * beta.sin();
            let c0 = t.to_section([o.x, o.y, o.z])[1];
            if let Some(h) = cast_world(t, &table, c0, [o.x, o.y, o.z], [d.x, d.y, d.z]) {
                straight_mm.push(dist(h.world, cp.world));
            }
        }
        out.push(Outcome {
            id: im.id.clone(),
            lever_err_mm: [0, 1, 2].map(|q| (m.lever_arm_m[q] - im.mount.lever_arm_m[q]) * 1e3),
            lever_sd_mm: cal.std.lever_arm_m.map(|s| s * 1e3),
            bore_err_deg: [0, 1, 2].map(|q| m.boresight_deg[q] - im.mount.boresight_deg[q]),
            bore_sd_deg: cal.std.boresight_deg,
            check_rmse_mm: cal.check_rmse_m.unwrap() * 1e3,
            loo_rmse_mm: cal.loo_rmse_m.unwrap() * 1e3,
            pixels_mm,
            straight_mm,
            warnings: cal.warnings,
        });
    }
    out
}

fn assert_oracles(outcomes: &mut [Outcome]) {
    for o in outcomes.iter_mut() {
        let med = percentile(&mut o.pixels_mm, 0.5);
        let p95 = percentile(&mut o.pixels_mm, 0.95);
        let smed = percentile(&mut o.straight_mm, 0.5);
        let smax = percentile(&mut o.straight_mm, 1.0);
        println!(
            "{}: lever arm error {:?} mm (sd {:?}), boresight error {:?} deg (sd {:?}); check targets {:.1} mm rms, leave-one-out {:.1} mm; check pixels ({}) median {med:.1} mm, p95 {p95:.1} mm; straight blocks without the trajectory: median {smed:.0} mm, max {smax:.0} mm ({} pixels); warnings {:?}",
            o.id,
            o.lever_err_mm.map(|v| (v * 10.0).round() / 10.0),
            o.lever_sd_mm.map(|v| (v * 10.0).round() / 10.0),
            o.bore_err_deg.map(|v| (v * 1e4).round() / 1e4),
            o.bore_sd_deg.map(|v| (v * 1e4).round() / 1e4),
            o.check_rmse_mm,
            o.loo_rmse_mm,
            o.pixels_mm.len(),
            o.straight_mm.len(),
            o.warnings
        );
        // honest standard deviations: every true error within 3 sd
        for q in 0..3 {
            assert!(o.lever_err_mm[q].abs() < 3.0 * o.lever_sd_mm[q], "{}: lever arm {q}: error beyond 3 sd", o.id);
            assert!(o.bore_err_deg[q].abs() < 3.0 * o.bore_sd_deg[q], "{}: boresight {q}: error beyond 3 sd", o.id);
        }
        // the 10 mm / 0.05 deg where the geometry determines the mounting that well (its sd
        // within a third of it); else the weak-geometry warning must say so
        let weak = o.lever_sd_mm.iter().any(|s| *s > 5.0) || o.bore_sd_deg.iter().any(|s| *s > 0.03);
        if weak {
            assert!(o.warnings.iter().any(|w| w.contains("weak geometry")), "{}: no warning", o.id);
        } else {
            for q in 0..3 {
                assert!(o.lever_err_mm[q].abs() < 10.0, "{}: lever arm {q} off by {} mm", o.id, o.lever_err_mm[q]);
                assert!(o.bore_err_deg[q].abs() < 0.05, "{}: boresight {q} off by {} deg", o.id, o.bore_err_deg[q]);
            }
        }
        assert!(o.pixels_mm.len() > 300, "{}: {} check pixels", o.id, o.pixels_mm.len());
        assert!(med < 5.0 && p95 < 12.0, "{}: check pixels median {med} mm, p95 {p95} mm", o.id);
        // without the trajectory: the sway, the roll and pitch and the chords are in the pixels
        assert!(smed > 5.0 * med, "{}: straight blocks {smed} mm vs {med} mm", o.id);
    }
}

#[test]
fn the_mounting_from_targets_in_groups_on_curve_small() {
    let mut o = calibrate_run(Preset::CurveSmall, 1);
    assert_oracles(&mut o);
}

/// The numbers of docs/trajectory.md on the 200 m curve (targets every 50 m).
#[test]
#[ignore = "the full curve preset: cargo test --release -p tunnelrecon-camera --test mount -- --ignored --nocapture"]
fn the_mounting_from_targets_every_50_m_on_the_curve() {
    let mut o = calibrate_run(Preset::Curve, 1);
    assert_oracles(&mut o);
}
