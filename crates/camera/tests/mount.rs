//! Whole-run images on the vehicle twin (`simulate --preset curve-small
//! --vehicle`): the per-line poses from the trajectory and the mounting
//! are the twin's own (oracle: the twin's poses, written apart), and the
//! mounting calibrated from targets in groups every quarter of the run has
//! honest standard deviations (the 10 mm / 0.05 deg asserted where
//! they allow it);
//! check pixels along the whole run land within 5 mm median / 12 mm p95 of
//! their true points (the poses' share: the rays are cast into the true
//! lining); the same survey as straight blocks without the trajectory is
//! decimetres off. What limits the mounting (the sandwich covariance by
//! source) and the mounting with a measured a-priori one: docs/trajectory.md.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::sync::Arc;
use tunnelrecon_camera::calibrate::mount::{
    calibrate_mount, mount_covariance, MountCalibration, MountParams, MountPrior, MountTarget,
};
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
    /// the check pixels by quarter of the run (chainage of their true point)
    quarters_mm: [Vec<f64>; 4],
    /// the INS's position error across the pixel's ray (mm) at those pixels' lines, by quarter
    ins_mm: [Vec<f64>; 4],
    straight_mm: Vec<f64>,
    warnings: Vec<String>,
}

fn percentile(v: &mut [f64], p: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * p).round() as usize]
}

/// A run of the vehicle twin with its INS trajectory and targets.
struct Twin {
    run: VehicleRun,
    trajectory: Arc<Trajectory>,
    targets: Vec<tunnelrecon_sim::truth::TrueTarget>,
}

impl Twin {
    fn new(preset: Preset, seed: u64) -> Twin {
        let run = VehicleRun::new(Scenario::preset(preset, Lining::Ellipse, seed), seed);
        let (t0, t1) = span(&run);
        let trajectory = trajectory(&run.ins_rows(t0, t1, run.scenario.seed));
        let (targets, _) = vehicle_targets(&run, &run.scenario.tunnel.arc_table());
        Twin { run, trajectory, targets }
    }

    /// Image `n`'s camera, poses (placeholder mounting) and targets.
    fn image(&self, n: usize) -> (Intrinsics, MountedPoses, Vec<MountTarget>) {
        let im = &self.run.images[n];
        let mine: Vec<MountTarget> = self
            .targets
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
        let poses = MountedPoses::new(self.trajectory.clone(), times(im), placeholder, im.lines).unwrap();
        (intrinsics(im), poses, mine)
    }

    /// Image `n` calibrated with `params`.
    fn calibrate(
        &self,
        n: usize,
        params: &MountParams,
    ) -> (Intrinsics, MountedPoses, Vec<MountTarget>, MountCalibration) {
        let (cam, poses, mine) = self.image(n);
        let cal = calibrate_mount(&cam, &poses, &mine, None, params).unwrap();
        (cam, poses, mine, cal)
    }
}

fn calibrate_run(preset: Preset, seed: u64, params: impl Fn(&VehicleRun, usize) -> MountParams) -> Vec<Outcome> {
    let twin = Twin::new(preset, seed);
    let run = &twin.run;
    let t = &run.scenario.tunnel;
    let table = t.arc_table();
    let truth = vehicle_truth(run, &table, twin.targets.clone());
    let mut out = Vec::new();
    for (n, im) in run.images.iter().enumerate() {
        let (cam, poses, _, cal) = twin.calibrate(n, &params(run, n));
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
        let mut quarters_mm: [Vec<f64>; 4] = Default::default();
        let mut ins_mm: [Vec<f64>; 4] = Default::default();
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
                let q = (t.to_section(cp.world)[1] / t.length_m * 4.0).floor().clamp(0.0, 3.0) as usize;
                quarters_mm[q].push(dist(w, cp.world));
                let time = poses.time_of_line(cp.image_col);
                // its share across the ray (a shift along the ray moves the hit little)
                let e = twin.trajectory.body_at(time).unwrap().translation.vector
                    - nalgebra::Vector3::from(run.body_at(time).pose.position);
                let ray = (nalgebra::Vector3::from(cp.world)
                    - solved.world_from_camera(cp.image_col).translation.vector)
                    .normalize();
                ins_mm[q].push((e - ray * e.dot(&ray)).norm() * 1e3);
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
            quarters_mm,
            ins_mm,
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
        let quarters = o.quarters_mm.each_mut().map(|v| (percentile(v, 0.5) * 10.0).round() / 10.0);
        let ins = o
            .ins_mm
            .each_ref()
            .map(|v| ((v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64).sqrt() * 10.0).round() / 10.0);
        println!("{}: check pixels' median by quarter of the run {quarters:?} mm; the INS's position error there across the rays (rms) {ins:?} mm", o.id);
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
        // the 10 mm / 0.05 deg where the geometry determines the mounting that well (all
        // sds below the warning's 5 mm / 0.03 deg, or this parameter's sd within a third of its
        // bound); the weak-geometry warning when a sd is above the warning's
        let weak = o.lever_sd_mm.iter().any(|s| *s > 5.0) || o.bore_sd_deg.iter().any(|s| *s > 0.03);
        if weak {
            assert!(o.warnings.iter().any(|w| w.contains("weak geometry")), "{}: no warning", o.id);
        }
        for q in 0..3 {
            if !weak || o.lever_sd_mm[q] < 10.0 / 3.0 {
                assert!(o.lever_err_mm[q].abs() < 10.0, "{}: lever arm {q} off by {} mm", o.id, o.lever_err_mm[q]);
            }
            if !weak || o.bore_sd_deg[q] < 0.05 / 3.0 {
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
    let mut o = calibrate_run(Preset::CurveSmall, 1, |_, _| MountParams::default());
    assert_oracles(&mut o);
}

/// The numbers of docs/trajectory.md on the 200 m curve (targets every 50 m).
#[test]
fn the_mounting_from_targets_every_50_m_on_the_curve() {
    let mut o = calibrate_run(Preset::Curve, 1, |_, _| MountParams::default());
    assert_oracles(&mut o);
}

/// What limits the mounting (docs/trajectory.md, "What limits the
/// mounting"): each noise source's share of the sandwich covariance at the
/// calibrated mounting (the trajectory's attitude, 0.005 deg, added), the
/// correlations of the six, the controls' spread in depth along the
/// optical axis, and the standard deviations an a-priori mounting would give.
fn analyse(preset: Preset, seed: u64) {
    let twin = Twin::new(preset, seed);
    let params = MountParams { attitude_sigma_deg: twin.run.params.ins_attitude_deg, ..MountParams::default() };
    let names = ["lever fwd", "lever left", "lever up", "theta", "phi", "omega"];
    let fmt = |c: &nalgebra::Matrix6<f64>| {
        (0..6)
            .map(|q| {
                let sd = c[(q, q)].max(0.0).sqrt();
                if q < 3 {
                    format!("{:.1} mm", sd * 1e3)
                } else {
                    format!("{:.3} deg", sd.to_degrees())
                }
            })
            .collect::<Vec<_>>()
            .join(", ")
    };
    for n in 0..twin.run.images.len() {
        let (cam, poses, mine, cal) = twin.calibrate(n, &MountParams::default());
        let at = poses.with_mount(cal.mount);
        let cov = mount_covariance(&cam, &at, &mine, &params).unwrap();
        println!("{} ({:?}, seed {seed}): sd by source [{}]", twin.run.images[n].id, preset, names.join(", "));
        println!("  total: {}", fmt(&cov.total));
        for (name, c) in &cov.terms {
            println!("  {name}: {}", fmt(c));
        }
        let r = cov.correlation();
        println!("  correlation:");
        for a in 0..6 {
            println!(
                "    {:>10}: {}",
                names[a],
                (0..6).map(|b| format!("{:+.3}", r[(a, b)])).collect::<Vec<_>>().join(" ")
            );
        }
        // the docs' reading of it: the forward lever arm and phi trade off, the targets' own errors
        // (not the trajectory's) set their sds
        assert!(r[(0, 4)] < -0.99, "corr(lever fwd, phi) {}", r[(0, 4)]);
        let sd = |name: &str, q: usize| cov.terms.iter().find(|t| t.0 == name).map(|t| t.1[(q, q)].sqrt()).unwrap();
        for q in [0, 4] {
            assert!(sd("target coordinates", q) > 2.0 * sd("trajectory position", q), "parameter {q}");
        }
        // the controls in the camera frame: depth along the optical axis and range
        let mut by_group: std::collections::BTreeMap<char, Vec<(f64, f64)>> = Default::default();
        for t in mine.iter().filter(|t| t.role == TargetRole::Control) {
            let c = at.world_from_camera(t.line).inverse_transform_point(&nalgebra::Point3::from(t.world));
            by_group.entry(t.id.chars().nth(2).unwrap()).or_default().push((c.x, c.x.hypot(c.y)));
        }
        for (g, v) in &by_group {
            let (d0, d1) = v.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |a, x| (a.0.min(x.0), a.1.max(x.0)));
            let (r0, r1) = v.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |a, x| (a.0.min(x.1), a.1.max(x.1)));
            println!("  group {g}: depth {d0:.2} .. {d1:.2} m, range {r0:.2} .. {r1:.2} m");
        }
        // what an a-priori mounting (its sd; the boresight's 0.5 deg from the drawings) would give
        for (lever, bore) in [(0.005f64, 0.5), (0.003, 0.5), (0.002, 0.5), (0.001, 0.5), (0.0, 0.5)] {
            let prior =
                MountPrior { mount: cal.mount, lever_arm_sd_m: [lever.max(1e-7); 3], boresight_sd_deg: [bore; 3] };
            let with = MountParams { prior: Some(prior), ..params };
            let c = mount_covariance(&cam, &at, &mine, &with).unwrap();
            println!("  with a prior of {:.0} mm / {bore} deg: {}", lever * 1e3, fmt(&c.total));
            // the docs' bound: even an exact lever arm leaves phi and omega above a third of 0.05 deg
            if lever == 0.0 {
                for q in [4, 5] {
                    assert!(c.total[(q, q)].sqrt().to_degrees() > 0.05 / 3.0, "parameter {q}");
                }
            }
            if lever == 0.003 || lever == 0.0 {
                for (name, t) in &c.terms {
                    println!("    {name}: {}", fmt(t));
                }
            }
        }
        // what-ifs of the layout and the survey: targets' coordinates to 1 mm; two of each group's
        // five controls (the 2nd and 4th) on stands at half their range, on the same rays (same
        // pixel and line); both; with the 3 mm / 0.5 deg prior
        let stands: Vec<MountTarget> = mine
            .iter()
            .map(|t| {
                if t.role == TargetRole::Control && (t.id.ends_with('1') || t.id.ends_with('3')) {
                    let c = at.world_from_camera(t.line).translation.vector;
                    let w: [f64; 3] = std::array::from_fn(|q| c[q] + 0.5 * (t.world[q] - c[q]));
                    MountTarget { world: w, ..t.clone() }
                } else {
                    t.clone()
                }
            })
            .collect();
        let one_mm = MountParams { target_sigma_m: 0.001, ..params };
        let prior = MountPrior { mount: cal.mount, lever_arm_sd_m: [0.003; 3], boresight_sd_deg: [0.5; 3] };
        for (label, targets, p) in [
            ("targets' coordinates to 1 mm", &mine, one_mm),
            ("2 of 5 controls on stands at half range", &stands, params),
            ("both", &stands, one_mm),
            ("stands, with the 3 mm prior", &stands, MountParams { prior: Some(prior), ..params }),
            ("both, with the 3 mm prior", &stands, MountParams { prior: Some(prior), ..one_mm }),
        ] {
            let c = mount_covariance(&cam, &at, targets, &p).unwrap();
            println!("  what if {label}: {}", fmt(&c.total));
        }
    }
}

#[test]
fn what_limits_the_mounting_on_curve_small() {
    analyse(Preset::CurveSmall, 1);
}

#[test]
fn what_limits_the_mounting_on_the_curve() {
    analyse(Preset::Curve, 1);
}

/// The mounting measured on the vehicle as a crew would (the lever arm to 3
/// mm per axis, the boresight from the drawings to 0.5 deg: the truth plus
/// seeded noise of those sds, `VehicleRun::measured_mount`) as an a-priori
/// mounting of the adjustment.
fn with_measured_mount(run: &VehicleRun, n: usize) -> MountParams {
    let (lever, bore) = (0.003, 0.5);
    let m = run.measured_mount(n, lever, bore);
    let prior = MountPrior {
        mount: Mount { lever_arm_m: m.lever_arm_m, boresight_deg: m.boresight_deg },
        lever_arm_sd_m: [lever; 3],
        boresight_sd_deg: [bore; 3],
    };
    MountParams { prior: Some(prior), ..MountParams::default() }
}

/// With the measured mounting: every error within 3 sd, the lever arm
/// within 10 mm (its sds below a third of it), the check pixels as without.
fn with_measured_prior(preset: Preset) {
    let mut o = calibrate_run(preset, 1, with_measured_mount);
    for x in &o {
        assert!(x.lever_sd_mm.iter().all(|s| *s < 10.0 / 3.0), "{}: lever arm sd {:?} mm", x.id, x.lever_sd_mm);
        // the boresight's sd is still above the warning's 0.03 deg: the warning says what is left
        assert!(
            x.warnings.iter().any(|w| w.contains("weak geometry") && w.contains("with the a-priori mounting")),
            "{}: {:?}",
            x.id,
            x.warnings
        );
    }
    assert_oracles(&mut o);
}

#[test]
fn the_mounting_with_a_measured_prior_on_curve_small() {
    with_measured_prior(Preset::CurveSmall);
}

/// The same on the 200 m curve (targets every 50 m).
#[test]
fn the_mounting_with_a_measured_prior_on_the_curve() {
    with_measured_prior(Preset::Curve);
}

/// The prior's pseudo-observations: a prior of tiny sds holds the mounting
/// at it whatever the targets say, and the covariance's sources sum to its
/// total (the total formed in one `S`, the sources apart).
#[test]
fn a_tight_prior_holds_the_mounting_and_the_sources_sum() {
    let twin = Twin::new(Preset::CurveSmall, 1);
    let m = twin.run.measured_mount(0, 0.02, 0.1);
    let prior = MountPrior {
        mount: Mount { lever_arm_m: m.lever_arm_m, boresight_deg: m.boresight_deg },
        lever_arm_sd_m: [1e-7; 3],
        boresight_sd_deg: [1e-6; 3],
    };
    let params = MountParams { prior: Some(prior), attitude_sigma_deg: 0.005, ..MountParams::default() };
    let (cam, poses, mine, cal) = twin.calibrate(0, &params);
    for q in 0..3 {
        assert!((cal.mount.lever_arm_m[q] - m.lever_arm_m[q]).abs() < 1e-6, "lever arm {q}");
        assert!((cal.mount.boresight_deg[q] - m.boresight_deg[q]).abs() < 1e-5, "boresight {q}");
        assert!(cal.std.lever_arm_m[q] < 1.01e-7 && cal.std.boresight_deg[q] < 1.01e-6, "sd {q}: {:?}", cal.std);
    }
    // 20 mm / 0.1 deg off the truth: the targets' residuals say so
    let free = twin.calibrate(0, &MountParams::default()).3;
    assert!(cal.rmse_m > 1.5 * free.rmse_m, "control rmse {} m, without the prior {} m", cal.rmse_m, free.rmse_m);
    let loose = MountParams {
        prior: Some(MountPrior { lever_arm_sd_m: [0.003; 3], boresight_sd_deg: [0.5; 3], ..prior }),
        ..params
    };
    let cov = mount_covariance(&cam, &poses.with_mount(cal.mount), &mine, &loose).unwrap();
    let names: Vec<&str> = cov.terms.iter().map(|t| t.0).collect();
    assert_eq!(
        names,
        ["target coordinates", "pick", "trajectory position", "trajectory attitude", "a-priori mounting"]
    );
    let sum = cov.terms.iter().fold(nalgebra::Matrix6::zeros(), |a, t| a + t.1);
    assert!((sum - cov.total).norm() < 1e-9 * cov.total.norm(), "sources {sum} vs total {}", cov.total);
}
