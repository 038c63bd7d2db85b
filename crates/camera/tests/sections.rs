//! Calibration on a lining whose profile changes along the tunnel: each
//! target's ray meets the profile of its own section. Oracle: a lining of
//! circles whose radius grows 0.5 m over 20 m (a masonry crown's drift),
//! targets placed exactly where the true pose's rays meet their section.

// test helpers outside #[test] functions: a panic is a failed test
#![allow(clippy::unwrap_used)]

use tunnelrecon_camera::model::pixel_on_profile;
use tunnelrecon_camera::{
    calibrate, calibrate_on_sections, AngleModel, CalibrationParams, Direction, Intrinsics, SensorPose, Target,
    TargetRole,
};
use tunnelrecon_geometry::{Ellipse, Profile};

fn radius_at(c: f64) -> f64 {
    5.0 + 0.025 * c
}

fn setup() -> (Intrinsics, SensorPose, Vec<Target>, Vec<Ellipse>) {
    let cam = Intrinsics { model: AngleModel::Pinhole, ..Intrinsics::pinhole(6144, 7.0, 35.0, Direction::Ccw) };
    let truth = SensorPose { x_s_m: -1.2, y_s_m: 0.8, theta_rad: 2.2 };
    let mut targets = Vec::new();
    let mut sections = Vec::new();
    for (q, (f, c)) in [(0.08, 2.0), (0.3, 15.0), (0.55, 6.0), (0.9, 18.5), (0.2, 10.0), (0.7, 1.0), (0.45, 19.0)]
        .into_iter()
        .enumerate()
    {
        let section = Ellipse::circle(0.0, 0.0, radius_at(c)).unwrap();
        let i = f * 6143.0;
        let hit = pixel_on_profile(&section, &cam, &truth, i).unwrap();
        targets.push(Target {
            id: format!("t{q}"),
            pixel: i,
            line: c / 0.001,
            target_in_sensor: hit,
            chainage_m: c,
            role: if q < 4 { TargetRole::Control } else { TargetRole::Check },
        });
        sections.push(section);
    }
    (cam, truth, targets, sections)
}

#[test]
fn each_target_on_its_own_section_recovers_the_pose_where_one_profile_cannot() {
    let (cam, truth, targets, sections) = setup();
    let params = CalibrationParams { lines: 20000, line_step_m: 0.001, ..Default::default() };
    let mid = Ellipse::circle(0.0, 0.0, radius_at(10.0)).unwrap();
    let per: Vec<&dyn Profile> = sections.iter().map(|s| s as &dyn Profile).collect();
    let r = calibrate_on_sections(&mid, &per, &cam, &targets, &params).unwrap();
    let dx = (r.pose.x_s_m - truth.x_s_m).hypot(r.pose.y_s_m - truth.y_s_m);
    assert!(dx < 1e-4, "sensor {:.3} mm from the truth", dx * 1e3);
    assert!((r.pose.theta_rad - truth.theta_rad).abs() < 1e-5);
    let check = r.check_rmse_m.unwrap();
    assert!(check < 1e-4, "check rmse {:.3} mm", check * 1e3);
    // one profile for the whole image (the middle one) cannot carry the drift
    let loose = CalibrationParams { max_residual_m: 1.0, max_target_offset_m: 1.0, ..params };
    let one = calibrate(&mid, &cam, &targets, &loose).unwrap();
    let one_check = one.check_rmse_m.unwrap();
    assert!(one_check > 0.02, "one profile: check rmse only {:.1} mm", one_check * 1e3);
    println!("check rmse: per-section {:.4} mm, one profile {:.1} mm", check * 1e3, one_check * 1e3);
}

#[test]
fn the_same_section_everywhere_is_calibrate_bit_for_bit() {
    let (cam, _, targets, _) = setup();
    let params = CalibrationParams {
        lines: 20000,
        line_step_m: 0.001,
        max_residual_m: 1.0,
        max_target_offset_m: 1.0,
        ..Default::default()
    };
    let mid = Ellipse::circle(0.0, 0.0, radius_at(10.0)).unwrap();
    let per: Vec<&dyn Profile> = vec![&mid; targets.len()];
    let a = calibrate(&mid, &cam, &targets, &params).unwrap();
    let b = calibrate_on_sections(&mid, &per, &cam, &targets, &params).unwrap();
    assert_eq!(a.pose, b.pose);
    assert_eq!(a.std, b.std);
    assert_eq!(a.check_rmse_m, b.check_rmse_m);
}

#[test]
fn sections_not_one_per_target_are_an_error() {
    let (cam, _, targets, sections) = setup();
    let per: Vec<&dyn Profile> = vec![&sections[0]];
    let e = calibrate_on_sections(&sections[0], &per, &cam, &targets, &CalibrationParams::default()).unwrap_err();
    assert!(e.to_string().contains("1 section profiles for 7 targets"), "{e}");
}
