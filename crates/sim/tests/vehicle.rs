//! The vehicle twin (`simulate --preset curve-small --vehicle`): its motion
//! stays within the issue's bounds, its 3-D casts land on the true lining
//! and invert to the same pixels, its lines tables are exact, its INS has
//! the stated noise, and the folder holds what SPEC.md asks.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use tunnelrecon_sim::survey::write_vehicle::simulate_vehicle;
use tunnelrecon_sim::vehicle::VehicleRun;
use tunnelrecon_sim::{Lining, Preset, Scenario, Truth};

fn run() -> VehicleRun {
    VehicleRun::new(Scenario::preset(Preset::CurveSmall, Lining::Ellipse, 4), 4)
}

#[test]
fn the_motion_stays_within_the_issues_bounds() {
    let r = run();
    let im = &r.images[0];
    let (t0, t1) = (im.table[0].1, im.table[im.table.len() - 1].1);
    let (mut vmin, mut vmax, mut roll, mut pitch, mut sway) = (f64::INFINITY, 0.0f64, 0.0f64, 0.0f64, 0.0f64);
    let t = &r.scenario.tunnel;
    for q in 0..=2000 {
        let time = t0 + (t1 - t0) * q as f64 / 2000.0;
        let v = r.speed_at(time);
        vmin = vmin.min(v);
        vmax = vmax.max(v);
        // the speed is the chainage's derivative
        let d = (r.chainage_at(time + 1e-4) - r.chainage_at(time - 1e-4)) / 2e-4;
        assert!((d - v).abs() < 1e-6, "{d} vs {v}");
        let b = r.body_at(time);
        roll = roll.max(b.roll_deg.abs());
        let c = r.chainage_at(time);
        let (_, a, _, _) = t.frame_at(c);
        pitch = pitch.max((b.pitch_deg - a[2].asin().to_degrees()).abs());
        let s = t.to_section(b.pose.position);
        sway = sway.max(s[0].abs());
        assert!((s[2] - r.params.body_y_m).abs() < 1e-6);
        assert!((s[1] - c).abs() < 1e-6);
    }
    let kmh = (vmin * 3.6, vmax * 3.6);
    assert!(kmh.0 >= 32.0 - 1e-9 && kmh.1 <= 48.0 + 1e-9 && kmh.1 - kmh.0 > 8.0, "speed {kmh:?} km/h");
    assert!(roll <= 0.3 + 1e-9 && roll > 0.15, "roll {roll}");
    // the path's grade changes along the body, so the pitch about the path is within 0.3 deg + the sway's share
    assert!(pitch <= 0.31 && pitch > 0.15, "pitch {pitch}");
    assert!(sway <= 0.05 + 1e-9 && sway > 0.025, "sway {sway}");
}

#[test]
fn pixels_cast_onto_the_true_lining_and_back() {
    let r = run();
    let table = r.scenario.tunnel.arc_table();
    let mut n = 0;
    for im in &r.images {
        let pixels = im.camera.pixels as f64;
        for k in [10.0, 1234.5, (im.lines - 20) as f64] {
            for i in [5.0, 0.3 * pixels, 0.77 * pixels, pixels - 6.0] {
                let Some(h) = r.hit_of_pixel(&table, im, i, k) else { continue };
                // on the lining (its section's distance) and on the ray
                assert!(r.scenario.tunnel.distance_to_lining_m(h.world).abs() < 1e-7);
                let (i2, k2) = r.pixel_of_world(im, h.world).unwrap();
                // (1e-4 of a line is 1 um along the track)
                assert!((i2 - i).abs() < 1e-4 && (k2 - k).abs() < 1e-4, "({i}, {k}) -> ({i2}, {k2})");
                n += 1;
            }
        }
    }
    assert!(n >= 20, "{n} pixels hit");
}

#[test]
fn the_lines_table_gives_every_lines_time() {
    let r = run();
    let im = &r.images[1];
    let c0 = r.chainage_at(im.table[0].1);
    for &(k, t) in &im.table {
        assert!((r.chainage_at(t) - (c0 + r.params.line_step_m * k as f64)).abs() < 1e-9);
    }
    // between rows the line rate is constant, so the step varies a little with the speed
    let mut worst = 0.0f64;
    for k in 0..im.lines - 1 {
        let d = r.chainage_at(im.time_of_line(k as f64 + 1.0)) - r.chainage_at(im.time_of_line(k as f64));
        worst = worst.max((d / r.params.line_step_m - 1.0).abs());
    }
    assert!(worst < 0.02, "step off by {worst}");
}

#[test]
fn the_ins_has_the_stated_noise() {
    let r = run();
    let rows = r.ins_rows(r.params.t0_s, r.params.t0_s + 60.0, 9);
    let (mut p2, mut a2) = (0.0, 0.0);
    for row in &rows {
        let b = r.body_at(row[0]);
        p2 += (0..3).map(|k| (row[1 + k] - b.pose.position[k]).powi(2)).sum::<f64>();
        a2 += (row[4] - b.roll_deg).powi(2) + (row[5] - b.pitch_deg).powi(2);
    }
    let n = rows.len() as f64;
    let (p, a) = ((p2 / n).sqrt(), (a2 / (2.0 * n)).sqrt());
    // 12 000 rows of an error correlated over 1 s: about 60 independent samples
    assert!((p - 0.005).abs() < 0.0015, "position rms {p}");
    assert!((a - 0.005).abs() < 0.0015, "attitude rms {a}");
    assert!(rows.windows(2).all(|w| (w[1][0] - w[0][0] - 0.005).abs() < 1e-9));
}

#[test]
fn the_folder_has_the_trajectory_lines_targets_and_truth() {
    let dir = tempfile::tempdir().unwrap();
    let r = run();
    simulate_vehicle(&r, dir.path(), false, &|_| {}).unwrap();
    let truth: Truth =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("truth/truth.json")).unwrap()).unwrap();
    let v = truth.vehicle.unwrap();
    assert_eq!(v.images.len(), 2);
    assert!(v.groups_m.len() >= 3);
    for im in &r.images {
        // at least three controls in each group, each picked along the whole image
        let mine: Vec<_> = truth.targets.iter().filter(|t| t.image == im.id).collect();
        for g in &v.groups_m {
            let n = mine.iter().filter(|t| t.role == "control" && (t.chainage_m - g).abs() < 1.0).count();
            assert!(n >= 3, "{}: {n} controls at {g} m", im.id);
        }
        let poses = std::fs::read_to_string(dir.path().join(&v.images[&im.id].poses_file)).unwrap();
        assert_eq!(poses.lines().count() as u32, im.lines + 1);
        let lines = std::fs::read_to_string(dir.path().join(format!("lines/{}.csv", im.id))).unwrap();
        assert!(lines.starts_with("line,time_s\n"));
    }
    let traj = std::fs::read_to_string(dir.path().join("trajectory.csv")).unwrap();
    assert!(traj.starts_with("time_s,x,y,z,roll_deg,pitch_deg,heading_deg\n"));
    let toml = std::fs::read_to_string(dir.path().join("survey.toml")).unwrap();
    assert!(toml.contains("[trajectory]\nfile = \"trajectory.csv\"") && toml.contains("lines = \"lines/"));
    assert!(!toml.contains("\nblock = "), "whole-run images have no block");
    assert!(truth.check_pixels.len() > 400);
}

#[test]
fn a_rendered_line_shows_a_target() {
    // the line through a target's true pixel is dark at its centre and bright on its white ring
    let r = run();
    let table = r.scenario.tunnel.arc_table();
    let p = tunnelrecon_sim::render::RenderParams { noise: false, illumination: false, ..Default::default() };
    let im = &r.images[0];
    let tg = r.scenario.features.targets.iter().find(|t| r.roles.iter().any(|x| x.0 == t.id && x.1 == im.id)).unwrap();
    let (q, _) = r.scenario.tunnel.lining_at_sigma(&table, tg.centre[1], tg.centre[0]);
    let w = r.scenario.tunnel.to_world(q[0], tg.centre[1], q[1]);
    let (i, k) = r.pixel_of_world(im, w).unwrap();
    let v = r.line_values(&table, im, &p, k.round() as u32);
    assert!(v[i.round() as usize] < 0.1, "centre {}", v[i.round() as usize]);
}

#[test]
fn the_squares_plates_stay_within_each_cameras_range() {
    // each image's 20 cm square on its plate, rendered as `simulate_vehicle` renders
    // it (without the noise): the plate's brightest footprint below the camera's full
    // scale (a clipped plate erodes the square's edges by a quarter of a footprint each:
    // the white plate was at 1.76x full scale on rw-cam02, its square 1.2 % small), and
    // the square still dark on it
    let r = run();
    let table = r.scenario.tunnel.arc_table();
    let f = &r.scenario.features;
    assert_eq!(f.grey_plates.len(), r.images.len(), "a plate per image");
    for (im, (plate, _)) in r.images.iter().zip(&f.grey_plates) {
        let p = tunnelrecon_sim::render::RenderParams { noise: false, ..r.render_params(im) };
        let inside = |a: f64, lo: f64, hi: f64, m: f64| a > lo + m && a < hi - m;
        let (sc, cc) = (0.5 * (plate.sigma0_m + plate.sigma1_m), 0.5 * (plate.c0_m + plate.c1_m));
        let (q, _) = r.scenario.tunnel.lining_at_sigma(&table, cc, sc);
        let (_, k0) = r.pixel_of_world(im, r.scenario.tunnel.to_world(q[0], cc, q[1])).unwrap();
        let (mut plate_max, mut square_max, mut n) = (0.0f64, 0.0f64, 0);
        for k in (k0 as u32 - 28..k0 as u32 + 28).step_by(4) {
            let v = r.line_values(&table, im, &p, k);
            for (i, v) in v.iter().enumerate() {
                let Some(h) = r.hit_of_pixel(&table, im, i as f64, k as f64) else { continue };
                let (s, c) = (h.sigma_m, h.chainage_m);
                if !inside(s, plate.sigma0_m, plate.sigma1_m, 0.01) || !inside(c, plate.c0_m, plate.c1_m, 0.01) {
                    continue;
                }
                if inside(s, sc - 0.1, sc + 0.1, -0.01) && inside(c, cc - 0.1, cc + 0.1, -0.01) {
                    if inside(s, sc - 0.1, sc + 0.1, 0.01) && inside(c, cc - 0.1, cc + 0.1, 0.01) {
                        square_max = square_max.max(*v);
                    }
                } else {
                    plate_max = plate_max.max(*v);
                    n += 1;
                }
            }
        }
        println!(
            "{}: plate up to {plate_max:.3} of full scale ({n} footprints), the square up to {square_max:.3}",
            im.id
        );
        assert!(n > 100 && plate_max < 0.95, "{}: the plate at {plate_max} of full scale", im.id);
        assert!(plate_max > 4.0 * square_max, "{}: the square's contrast", im.id);
    }
}

/// Pearson correlation and the rms of `off`.
fn corr(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len() as f64;
    let (ma, mb) = (a.iter().sum::<f64>() / n, b.iter().sum::<f64>() / n);
    let (mut sab, mut saa, mut sbb) = (0.0, 0.0, 0.0);
    for (x, y) in a.iter().zip(b) {
        sab += (x - ma) * (y - mb);
        saa += (x - ma).powi(2);
        sbb += (y - mb).powi(2);
    }
    sab / (saa * sbb).sqrt()
}

/// The laser's texture (issue 16's twin): the lining points' intensity is
/// the concrete the cameras see, only partly correlated with it (0.3-0.6,
/// the issue's range: blur, wet patches and the laser's own noise), and
/// nothing of it on the uniform twin; the points develop onto the true
/// lining within the cloud's noise (the oracle of the developed raster).
#[test]
fn the_laser_sees_the_linings_texture_partly() {
    use tunnelrecon_sim::texture::concrete;
    use tunnelrecon_sim::{simulate_mls, PointKind};
    for uniform in [false, true] {
        let r = run().with_laser_texture(uniform);
        let s = &r.scenario;
        let t = &s.tunnel;
        let table = t.arc_table();
        let p = tunnelrecon_sim::MlsParams { from_m: 20.0, to_m: 21.0, ..s.mls.clone() };
        let (mut inten, mut albedo, mut off) = (Vec::new(), Vec::new(), Vec::new());
        simulate_mls(t, &p, |c, k| -> Result<(), ()> {
            for i in 0..c.len() {
                if k[i] != PointKind::Lining {
                    continue;
                }
                let [sigma, ch, o] = t.develop(&table, [c.x[i], c.y[i], c.z[i]]).unwrap();
                inten.push(c.intensity[i] as f64);
                albedo.push(concrete(sigma, ch, s.render.seed));
                off.push(o);
            }
            Ok(())
        })
        .unwrap();
        let rho = corr(&inten, &albedo);
        let rms = (off.iter().map(|o| o * o).sum::<f64>() / off.len() as f64).sqrt();
        println!(
            "uniform {uniform}: {} lining points, correlation with the cameras' concrete {rho:.3}, offset rms {:.2} mm",
            inten.len(),
            rms * 1e3
        );
        assert!(inten.len() > 10_000, "{} points", inten.len());
        assert!((rms - p.noise_m).abs() < 0.1 * p.noise_m, "developed offsets rms {rms} m");
        if uniform {
            // (what is left: the metre-scale wet patches against the concrete's
            // metre-scale octave, over 1 m of chainage: few independent cells)
            assert!(rho.abs() < 0.1, "uniform twin: correlation {rho}");
        } else {
            assert!((0.3..=0.6).contains(&rho), "correlation {rho}");
        }
    }
    // today's cloud is unchanged unless asked: no laser texture in the preset
    assert!(run().scenario.mls.laser.is_none());
}

/// The opt-in overlapping neighbour: `lu-cam01` shares a band of the
/// lining with `lw-cam01` (measured with the true poses: the pixels of
/// lw-cam01 whose true lining point lu-cam01 also sees), and the run
/// without it keeps its images.
#[test]
fn the_overlapping_neighbour_shares_a_band_of_lining() {
    let plain = run();
    let r = run().with_overlapping_neighbour(8.0);
    assert_eq!(r.images.len(), plain.images.len() + 1);
    assert!(r.images[..plain.images.len()].iter().zip(&plain.images).all(|(a, b)| a.id == b.id && a.mount == b.mount));
    let table = r.scenario.tunnel.arc_table();
    let (lw, lu) = (&r.images[0], r.images.last().unwrap());
    assert_eq!(lu.id, "lu-cam01");
    let px = lw.camera.pixels as f64 - 1.0;
    let mut widths = Vec::new();
    for k in [200.0, 3000.0, 6000.0, 9000.0, (lw.lines - 300) as f64] {
        let shared: Vec<f64> = (0..=512)
            .filter_map(|q| r.hit_of_pixel(&table, lw, px * f64::from(q) / 512.0, k))
            .filter(|h| r.pixel_of_world(lu, h.world).is_some())
            .map(|h| h.sigma_m)
            .collect();
        let w = shared.iter().fold(f64::NEG_INFINITY, |a, b| a.max(*b))
            - shared.iter().fold(f64::INFINITY, |a, b| a.min(*b));
        println!("line {k}: {} of 513 lw-cam01 pixels seen by lu-cam01, a band of {:.3} m", shared.len(), w);
        widths.push(w);
    }
    assert!(widths.iter().all(|w| (0.25..0.5).contains(w)), "overlap bands {widths:?} m");
}
