//! Benchmark: tunnelrecon's calibration against the paper's genetic
//! algorithm (population 800, 200 generations) on the same targets and the
//! same fitness, in the same run; and the success rate over 1000 seeds
//! against a brute-force global optimum.
//!
//! Run: `cargo bench -p tunnelrecon-camera --bench calibration`

// benchmark code: a panic is the right way to stop a benchmark on a broken setup
#![allow(clippy::unwrap_used, clippy::expect_used)]

#[path = "../tests/common/mod.rs"]
#[allow(dead_code)]
mod common;

use std::time::Instant;
use tunnelrecon_camera::ga::{minimize, GaParams};
use tunnelrecon_camera::model::pixel_on_profile;
use tunnelrecon_camera::{calibrate, CalibrationParams, SensorPose, TargetRole};
use tunnelrecon_geometry::stats::percentile;

fn fitness(c: &common::Case, cam: &tunnelrecon_camera::Intrinsics, p: &SensorPose) -> f64 {
    let controls: Vec<_> = c.targets.iter().filter(|t| t.role == TargetRole::Control).collect();
    let s: f64 = controls
        .iter()
        .map(|t| match pixel_on_profile(&c.profile, cam, p, t.pixel) {
            Ok(h) => (h[0] - t.target_in_sensor[0]).powi(2) + (h[1] - t.target_in_sensor[1]).powi(2),
            Err(_) => 100.0,
        })
        .sum();
    (s / controls.len() as f64).sqrt()
}

fn main() {
    let params = CalibrationParams { lines: 20000, line_step_m: 0.001, ..Default::default() };
    // 1. against the GA, 10 seeds, 4 controls (one more than unknowns, so the fitness is not trivially 0)
    let mut ratios = Vec::new();
    let mut full_times = Vec::new();
    let mut lines = Vec::new();
    for seed in 0..10u64 {
        let c = common::case(seed, 4);
        // the same output as the GA: the pose and its fitness (plus the
        // standard deviations); the diagnostics (leave-one-out, the linear
        // model's gap) are timed separately
        let core = CalibrationParams { diagnostics: false, ..params.clone() };
        let reps = 200;
        let t = Instant::now();
        let mut r = calibrate(&c.profile, &c.cam, &c.targets, &core).expect("calibrates");
        for _ in 1..reps {
            r = calibrate(&c.profile, &c.cam, &c.targets, &core).expect("calibrates");
        }
        let t_ours = t.elapsed().as_secs_f64() / reps as f64;
        let t = Instant::now();
        let full = calibrate(&c.profile, &c.cam, &c.targets, &params).expect("calibrates");
        let t_full = t.elapsed().as_secs_f64();
        full_times.push(t_full * 1e3);
        assert!(full.loo_rmse_m.is_some(), "four controls give a leave-one-out RMSE");
        // the paper's bounds: the sensor inside the section's half, beta0 anywhere
        let b = [[-3.0, 3.0], [-1.0, 3.0], [-std::f64::consts::PI, std::f64::consts::PI]];
        let t = Instant::now();
        let ga = minimize(
            |x| fitness(&c, &c.cam, &SensorPose { x_s_m: x[0], y_s_m: x[1], theta_rad: x[2] }),
            &b,
            &GaParams { seed, ..Default::default() },
        );
        let t_ga = t.elapsed().as_secs_f64();
        let lin = c.cam.linearized();
        let t = Instant::now();
        let ga_lin = minimize(
            |x| fitness(&c, &lin, &SensorPose { x_s_m: x[0], y_s_m: x[1], theta_rad: x[2] }),
            &b,
            &GaParams { seed, ..Default::default() },
        );
        let t_ga_lin = t.elapsed().as_secs_f64();
        ratios.push(t_ga / t_ours);
        lines.push(format!(
            "seed {seed}: ours {:.4} ms, fitness {:.3} mm ({} evaluations); GA pinhole {:.0} ms, fitness {:.3} mm ({}); GA linear (the paper) {:.0} ms, fitness {:.3} mm; ratio {:.0}x; ours no worse: {}",
            t_ours * 1e3,
            r.rmse_m * 1e3,
            r.evaluations,
            t_ga * 1e3,
            ga.f * 1e3,
            ga.evaluations,
            t_ga_lin * 1e3,
            ga_lin.f * 1e3,
            t_ga / t_ours,
            r.rmse_m <= ga.f + 1e-9
        ));
    }
    for l in &lines {
        println!("{l}");
    }
    println!(
        "speed ratio GA / ours: median {:.0}x, min {:.0}x (goal >= 1000x)",
        percentile(&ratios, 50.0).unwrap(),
        percentile(&ratios, 0.0).unwrap()
    );
    println!(
        "with the diagnostics (leave-one-out, linear-model gap): median {:.2} ms",
        percentile(&full_times, 50.0).unwrap()
    );

    // 2. success over 1000 seeds (3 controls): our fitness no worse than a
    // brute-force optimum (a 60 x 60 position grid, best axis angle per cell,
    // polished from the 10 best cells by our own LM is not used: plain grid
    // plus a fine local grid around the best cell)
    let mut ok = 0;
    let mut times = Vec::new();
    let mut worst_gap: f64 = 0.0;
    for seed in 0..1000u64 {
        let c = common::case(seed, 3);
        let t = Instant::now();
        let r = match calibrate(&c.profile, &c.cam, &c.targets, &params) {
            Ok(r) => r,
            Err(_) => continue,
        };
        times.push(t.elapsed().as_secs_f64() * 1e3);
        let brute = brute_force(&c);
        worst_gap = worst_gap.max(r.rmse_m - brute);
        if r.rmse_m <= brute + 1e-6 {
            ok += 1;
        }
    }
    println!(
        "success over 1000 seeds: {ok} (our fitness within 1 um of the brute-force optimum or better); worst excess {:.3} mm; calibration time median {:.2} ms, p95 {:.2} ms",
        worst_gap.max(0.0) * 1e3,
        percentile(&times, 50.0).unwrap(),
        percentile(&times, 95.0).unwrap()
    );
}

/// A brute-force optimum: dense grid over positions and axis angles, then
/// a shrinking pattern search around the best point.
fn brute_force(c: &common::Case) -> f64 {
    let mut best = (f64::INFINITY, SensorPose { x_s_m: 0.0, y_s_m: 0.0, theta_rad: 0.0 });
    for ix in 0..40 {
        for iy in 0..40 {
            let (x, y) = (-3.0 + 6.0 * ix as f64 / 39.0, -1.5 + 4.5 * iy as f64 / 39.0);
            for it in 0..72 {
                let p = SensorPose { x_s_m: x, y_s_m: y, theta_rad: (it as f64 * 5.0).to_radians() };
                let f = fitness(c, &c.cam, &p);
                if f < best.0 {
                    best = (f, p);
                }
            }
        }
    }
    let mut step = [0.08, 0.08, 0.05];
    for _ in 0..200 {
        let mut improved = false;
        for k in 0..3 {
            for s in [-1.0, 1.0] {
                let mut p = best.1;
                match k {
                    0 => p.x_s_m += s * step[0],
                    1 => p.y_s_m += s * step[1],
                    _ => p.theta_rad += s * step[2],
                }
                let f = fitness(c, &c.cam, &p);
                if f < best.0 {
                    best = (f, p);
                    improved = true;
                }
            }
        }
        if !improved {
            step = step.map(|v| v * 0.5);
        }
    }
    best.0
}
