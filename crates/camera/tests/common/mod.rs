//! Simulated calibration problems with known truth, from the simulator's
//! own camera and lining (not this crate's).

// test helpers outside #[test] functions: a panic is a failed test
#![allow(clippy::unwrap_used, clippy::expect_used)]

use tunnelrecon_camera::{Direction, Intrinsics, Target, TargetRole};
use tunnelrecon_geometry::rng::Rng;
use tunnelrecon_geometry::Ellipse;
use tunnelrecon_sim::survey::PAPER_TABLE_2;
use tunnelrecon_sim::{TrueCamera, TruePose, TrueTunnel};

pub struct Case {
    pub cam: Intrinsics,
    pub truth: TruePose,
    pub profile: Ellipse,
    pub targets: Vec<Target>,
    /// noise-free check pixels and their true section points
    pub true_checks: Vec<(f64, [f64; 2])>,
}

pub fn tunnel() -> TrueTunnel {
    TrueTunnel {
        origin_world: [0.0; 3],
        azimuth_rad: 0.0,
        slope_rad: 0.0,
        shape: tunnelrecon_sim::Shape::Ellipse { a_m: 5.113, b_m: 5.168 },
        phi_rad: -0.001,
        drift_m: 0.0,
        drift_wavelength_m: 100.0,
        length_m: 20.0,
        road_y_m: -2.0,
        curve: None,
    }
}

/// A case for a seed: a Table 2 pose (or a random one) moved a little, a
/// random pixel direction and distortion, `n_controls` controls spread over
/// the view and 8 checks, picked with 0.5 px and 3 mm noise.
pub fn case(seed: u64, n_controls: usize) -> Case {
    let mut rng = Rng::new(seed);
    let t = tunnel();
    let table = t.arc_table();
    let ccw = rng.next_f64() < 0.5;
    let k1 = rng.uniform(-0.02, 0.02);
    let tc = TrueCamera {
        pixels: 6144,
        pixel_pitch_um: 7.0,
        focal_length_mm: 35.0,
        principal_point_px: 3071.5,
        k1,
        k2: 0.0,
        ccw,
    };
    let half = 0.5 * tc.view_angle();
    let truth = if seed % 5 == 4 {
        // "and others": anywhere 1-2.5 m from the centre, looking outward
        let r = rng.uniform(1.0, 2.5);
        let a = rng.uniform(-0.6, std::f64::consts::PI + 0.6);
        TruePose { x_s_m: r * a.cos(), y_s_m: r * a.sin(), theta_rad: a + rng.uniform(-0.4, 0.4) }
    } else {
        let (_, _, x, y, b0) = PAPER_TABLE_2[(seed % 8) as usize];
        TruePose {
            x_s_m: x + rng.gauss(0.0, 0.05),
            y_s_m: y + rng.gauss(0.0, 0.05),
            theta_rad: b0.to_radians() + half + rng.gauss(0.0, 0.02),
        }
    };
    let cam = Intrinsics {
        pixels: 6144,
        pixel_pitch_um: 7.0,
        focal_length_mm: 35.0,
        principal_point_px: 3071.5,
        k1,
        k2: 0.0,
        direction: if ccw { Direction::Ccw } else { Direction::Cw },
        model: tunnelrecon_camera::AngleModel::Pinhole,
    };
    let mut targets = Vec::new();
    let mut true_checks = Vec::new();
    let mut fracs: Vec<(f64, TargetRole)> = match n_controls {
        3 => vec![0.1, 0.5, 0.9],
        n => (0..n).map(|j| 0.05 + 0.9 * j as f64 / (n - 1) as f64).collect(),
    }
    .into_iter()
    .map(|f| (f + rng.uniform(-0.03, 0.03), TargetRole::Control))
    .collect();
    fracs.extend((0..8).map(|_| (rng.uniform(0.02, 0.98), TargetRole::Check)));
    for (j, (f, role)) in fracs.into_iter().enumerate() {
        let i = f * 6143.0;
        let b = tc.beta(&truth, i);
        let Some(h) = t.cast(&table, 10.0, [truth.x_s_m, truth.y_s_m], [b.cos(), b.sin()]) else { continue };
        let c = rng.uniform(0.5, 19.5);
        let k = c / 0.001;
        if role == TargetRole::Check {
            true_checks.push((i, h.point));
        }
        targets.push(Target {
            id: format!("t{j}"),
            pixel: i + rng.gauss(0.0, 0.5),
            line: k + rng.gauss(0.0, 0.5),
            target_in_sensor: [h.point[0] + rng.gauss(0.0, 0.003), h.point[1] + rng.gauss(0.0, 0.003)],
            chainage_m: c + rng.gauss(0.0, 0.003),
            role,
        });
    }
    let tunnelrecon_sim::Shape::Ellipse { a_m, b_m } = t.shape else { panic!("the case's tunnel is elliptical") };
    Case { cam, truth, profile: Ellipse::new(0.0, 0.0, a_m, b_m, t.phi_rad).unwrap(), targets, true_checks }
}
