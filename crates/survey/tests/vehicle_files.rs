//! The vehicle twin's files read back (`simulate --preset curve-small
//! --vehicle`, without images): trajectory.csv, lines/<id>.csv and the
//! targets through survey's readers, the mounting calibrated from them; the
//! check pixels within 5 mm median / 12 mm p95 of the truth (rays cast into
//! the true lining), as the camera crate's test on the twin's own values.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::sync::Arc;
use tunnelrecon_camera::calibrate::mount::{calibrate_mount, MountParams, MountTarget};
use tunnelrecon_camera::trajectory::Mount;
use tunnelrecon_camera::{Direction, Intrinsics, LinePoses};
use tunnelrecon_sim::survey::write_vehicle::simulate_vehicle;
use tunnelrecon_sim::vehicle::{cast_world, VehicleRun};
use tunnelrecon_sim::{Lining, Preset, Scenario, Truth};
use tunnelrecon_survey::targets::read_targets;
use tunnelrecon_survey::trajectory_file::{read_lines_table, read_trajectory, whole_run_poses};

#[test]
fn the_mounting_from_the_twins_files() {
    let dir = tempfile::tempdir().unwrap();
    let run = VehicleRun::new(Scenario::preset(Preset::CurveSmall, Lining::Ellipse, 3), 3);
    simulate_vehicle(&run, dir.path(), false, &|_| {}).unwrap();
    let truth: Truth =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("truth/truth.json")).unwrap()).unwrap();
    let trajectory = Arc::new(read_trajectory(&dir.path().join("trajectory.csv")).unwrap());
    let t = &run.scenario.tunnel;
    let table = t.arc_table();
    for im in &run.images {
        let c = im.camera;
        let cam = Intrinsics {
            k1: c.k1,
            principal_point_px: c.principal_point_px,
            ..Intrinsics::pinhole(
                c.pixels,
                c.pixel_pitch_um,
                c.focal_length_mm,
                if c.ccw { Direction::Ccw } else { Direction::Cw },
            )
        };
        let lines = read_lines_table(&dir.path().join(format!("lines/{}.csv", im.id))).unwrap();
        let zero = Mount { lever_arm_m: [0.0; 3], boresight_deg: [0.0; 3] };
        let poses =
            whole_run_poses(dir.path(), "images.lines", &im.id, trajectory.clone(), lines, zero, im.lines).unwrap();
        let targets: Vec<MountTarget> =
            read_targets(&dir.path().join(format!("targets/{}.csv", im.id)), c.pixels, im.lines)
                .unwrap()
                .into_iter()
                .map(tunnelrecon_survey::targets::TargetRow::mount_target)
                .collect();
        let cal = calibrate_mount(&cam, &poses, &targets, None, &MountParams::default()).unwrap();
        let solved = poses.with_mount(cal.mount);
        let mut d: Vec<f64> = truth
            .check_pixels
            .iter()
            .filter(|p| p.image == im.id)
            .filter_map(|p| {
                let iso = solved.world_from_camera(p.image_col);
                let (s, co) = cam.offset_angle(p.image_row).sin_cos();
                let r = iso.rotation * tunnelrecon_geometry::nalgebra::Vector3::new(co, s, 0.0);
                let o = iso.translation.vector;
                let c0 = t.to_section([o.x, o.y, o.z])[1];
                let h = cast_world(t, &table, c0, [o.x, o.y, o.z], [r.x, r.y, r.z])?;
                Some(((0..3).map(|q| (h.world[q] - p.world[q]).powi(2)).sum::<f64>()).sqrt() * 1e3)
            })
            .collect();
        d.sort_by(f64::total_cmp);
        let (med, p95) = (d[d.len() / 2], d[(d.len() as f64 * 0.95) as usize]);
        println!("{}: check pixels median {med:.1} mm, p95 {p95:.1} mm ({} pixels)", im.id, d.len());
        assert!(d.len() > 300 && med < 5.0 && p95 < 12.0, "{}: {med} / {p95} mm", im.id);
        let err = (0..3).map(|q| (cal.mount.lever_arm_m[q] - im.mount.lever_arm_m[q]).abs()).fold(0.0, f64::max);
        assert!(err < 3.0 * cal.std.lever_arm_m.iter().fold(0.0f64, |a, b| a.max(*b)), "{}: lever arm {err} m", im.id);
    }
    // the survey.toml of the folder is SPEC's form; `run` does not read it yet (docs/trajectory.md)
    let toml = std::fs::read_to_string(dir.path().join("survey.toml")).unwrap();
    assert!(toml.contains("[trajectory]"));
}
