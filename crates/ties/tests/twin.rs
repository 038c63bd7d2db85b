//! Targetless calibration on the vehicle twin (`simulate --preset
//! curve-small --vehicle`, its laser texture on): the MLS intensity
//! developed per block, image-to-cloud ties matched from an a-priori
//! mounting (the true one off by 30 mm / 0.3 deg, seeded), one adjustment.
//! Oracles: the twin's check pixels along the whole run, mapped with the
//! calibrated pose into the true lining, within 8 mm median / 20 mm p95 of
//! their truth with no target at all; the true mounting within 3 sigma; on
//! the uniform twin a named verdict and the targets' solution, never a
//! silent one; one target group with the ties against that group alone.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use rayon::prelude::*;
use std::sync::Arc;
use std::time::Instant;
use tunnelrecon_camera::calibrate::mount::{calibrate_mount, MountParams, MountTarget};
use tunnelrecon_camera::trajectory::{LineTable, Mount, MountedPoses, Trajectory, TrajectoryRow};
use tunnelrecon_camera::{Direction, Intrinsics, LinePoses, TargetRole};
use tunnelrecon_geometry::rng::Rng;
use tunnelrecon_sim::survey::write_vehicle::{vehicle_targets, vehicle_truth};
use tunnelrecon_sim::tunnel::ArcTable;
use tunnelrecon_sim::vehicle::{cast_world, VehicleImage, VehicleRun};
use tunnelrecon_sim::{simulate_mls, Lining, Preset, Scenario, TrueTunnel};
use tunnelrecon_ties::{
    adjust_jointly, calibrate_with_ties, match_image, match_pair, write_pair_ties_csv, write_ties_csv, JointImage,
    JointParams, LineImage, PairParams, PairSet, RasterSet, Source, Surface, TieCalibrationParams, TieError, TieParams,
    TieStatus, View,
};

/// The twin's true lining (the survey's block profiles stand here in the pipeline).
struct Truth<'a> {
    t: &'a TrueTunnel,
    table: ArcTable,
}

impl Surface for Truth<'_> {
    fn develop(&self, w: [f64; 3]) -> Option<[f64; 3]> {
        self.t.develop(&self.table, w)
    }
    fn world(&self, sigma_m: f64, c_m: f64) -> [f64; 3] {
        let (q, _) = self.t.lining_at_sigma(&self.table, c_m, sigma_m);
        self.t.to_world(q[0], c_m, q[1])
    }
    fn cast(&self, o: [f64; 3], d: [f64; 3]) -> Option<[f64; 3]> {
        let c = self.t.to_section(o)[1];
        cast_world(self.t, &self.table, c, o, d).filter(|h| h.y_m >= self.t.road_y_m).map(|h| h.world)
    }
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

struct Twin {
    run: VehicleRun,
    rasters: RasterSet,
    images: Vec<LineImage>,
    trajectory: Arc<Trajectory>,
    targets: Vec<tunnelrecon_sim::truth::TrueTarget>,
    check_pixels: Vec<tunnelrecon_sim::truth::CheckPixel>,
    seconds: (f64, f64),
}

fn twin(uniform: bool, seed: u64) -> Twin {
    twin_over(uniform, seed, None)
}

/// The twin, or with `stretch_m` only its first metres: the images cut
/// at that chainage (less 1 m), the cloud simulated to 2 m past it, the
/// check pixels on the lines kept (the seed study's cheaper twin: the
/// same lining, texture, trajectory and mounting, fewer lines).
fn twin_over(uniform: bool, seed: u64, stretch_m: Option<f64>) -> Twin {
    twin_with(VehicleRun::new(Scenario::preset(Preset::CurveSmall, Lining::Ellipse, seed), seed), uniform, stretch_m)
}

/// [`twin_over`] of the given run (its laser texture added).
fn twin_with(run: VehicleRun, uniform: bool, stretch_m: Option<f64>) -> Twin {
    let mut run = run.with_laser_texture(uniform);
    if let Some(len) = stretch_m {
        let step = run.params.line_step_m;
        for im in run.images.iter_mut() {
            let lines = (((len - 1.0 - 0.5) / step).floor() as u32).min(im.lines);
            let last = im.time_of_line(f64::from(lines - 1));
            im.table.retain(|r| r.0 < lines - 1);
            im.table.push((lines - 1, last));
            im.lines = lines;
        }
        run.scenario.mls.to_m = run.scenario.mls.to_m.min(len + 2.0);
    }
    let s = &run.scenario;
    let t = &s.tunnel;
    let surface = Truth { t, table: t.arc_table() };
    let clock = Instant::now();
    // the MLS cloud, developed per 20 m block (1 m margins), 20 mm cells
    let edges: Vec<f64> = (0..=(s.mls.to_m.min(t.length_m) / s.block_length_m).ceil() as usize)
        .map(|b| b as f64 * s.block_length_m)
        .collect();
    let mut rasters = RasterSet::new(&edges, 1.0, (0.0, 33.0), 0.02, 0.03);
    simulate_mls(t, &s.mls, |c, _| -> Result<(), ()> {
        let pts: Vec<[f64; 3]> = (0..c.len()).map(|i| [c.x[i], c.y[i], c.z[i]]).collect();
        rasters.add_points(&surface, &pts, &c.intensity);
        Ok(())
    })
    .unwrap();
    rasters.finish();
    let t_cloud = clock.elapsed().as_secs_f64();
    // the images, rendered as `simulate` writes them
    let clock = Instant::now();
    let images = run
        .images
        .iter()
        .map(|im| {
            let depth = s.cameras.iter().find(|c| c.0 == im.camera_name).unwrap().2;
            let gain = if depth == tunnelrecon_raster::BitDepth::U8 { 2.5 } else { 1.0 };
            let params = tunnelrecon_sim::render::RenderParams { bit_depth: depth, gain, ..s.render };
            let lines: Vec<Vec<u16>> =
                (0..im.lines).into_par_iter().map(|k| run.render_line(&surface.table, im, &params, k)).collect();
            LineImage {
                pixels: im.camera.pixels as usize,
                lines: im.lines as usize,
                data: lines.iter().flat_map(|l| l.iter().map(|v| f32::from(*v))).collect(),
            }
        })
        .collect();
    let t_images = clock.elapsed().as_secs_f64();
    let t0 = run.images.iter().map(|im| im.table[0].1).fold(f64::INFINITY, f64::min) - 1.0;
    let t1 = run.images.iter().map(|im| im.table[im.table.len() - 1].1).fold(f64::NEG_INFINITY, f64::max) + 1.0;
    let rows = run
        .ins_rows(t0, t1, s.seed)
        .iter()
        .map(|r| TrajectoryRow {
            time_s: r[0],
            position: [r[1], r[2], r[3]],
            roll_deg: r[4],
            pitch_deg: r[5],
            heading_deg: r[6],
        })
        .collect();
    let trajectory = Arc::new(Trajectory::new(rows).unwrap());
    let (targets, _) = vehicle_targets(&run, &surface.table);
    let check_pixels = vehicle_truth(&run, &surface.table, targets.clone())
        .check_pixels
        .into_iter()
        .filter(|c| run.images.iter().any(|im| im.id == c.image && c.image_col < f64::from(im.lines - 1)))
        .collect();
    Twin { run, rasters, images, trajectory, targets, check_pixels, seconds: (t_cloud, t_images) }
}

fn times(im: &VehicleImage) -> LineTable {
    LineTable::new(im.table.iter().map(|&(k, t)| (k as f64, t)).collect(), "time_s").unwrap()
}

/// The rig drawing's mounting: the truth off by 30 mm (a seeded direction)
/// and 0.3 deg per angle (seeded signs).
fn a_priori(m: &Mount, seed: u64) -> Mount {
    let mut rng = Rng::derive(seed, 0x71e5);
    let d = [rng.normal(), rng.normal(), rng.normal()];
    let n = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
    let sign = |r: &mut Rng| if r.next_f64() < 0.5 { -1.0 } else { 1.0 };
    Mount {
        lever_arm_m: [0, 1, 2].map(|q| m.lever_arm_m[q] + 0.03 * d[q] / n),
        boresight_deg: [0, 1, 2].map(|q| m.boresight_deg[q] + 0.3 * sign(&mut rng)),
    }
}

fn percentile(v: &mut [f64], p: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * p).round() as usize]
}

/// Check pixels of `im` with `mount`: median and p95 (mm), the rays cast
/// into the true lining (the poses' share of the error).
fn check_pixels(tw: &Twin, im: &VehicleImage, poses: &MountedPoses, mount: Mount) -> (f64, f64, usize) {
    let t = &tw.run.scenario.tunnel;
    let surface = Truth { t, table: t.arc_table() };
    let cam = intrinsics(im);
    let solved = poses.with_mount(mount);
    let mut d: Vec<f64> = tw
        .check_pixels
        .iter()
        .filter(|c| c.image == im.id)
        .filter_map(|cp| {
            let iso = solved.world_from_camera(cp.image_col);
            let (s, c) = cam.offset_angle(cp.image_row).sin_cos();
            let dir = iso.rotation * nalgebra::Vector3::new(c, s, 0.0);
            let o = iso.translation.vector;
            let w = surface.cast([o.x, o.y, o.z], [dir.x, dir.y, dir.z])?;
            Some(((0..3).map(|q| (w[q] - cp.world[q]).powi(2)).sum::<f64>()).sqrt() * 1e3)
        })
        .collect();
    let n = d.len();
    (percentile(&mut d, 0.5), percentile(&mut d, 0.95), n)
}

fn mount_targets(tw: &Twin, im: &VehicleImage, group: Option<usize>) -> Vec<MountTarget> {
    tw.targets
        .iter()
        .filter(|x| x.image == im.id && group.is_none_or(|g| x.id.chars().nth(2) == char::from_digit(g as u32, 10)))
        .map(|x| MountTarget {
            id: x.id.clone(),
            pixel: x.picked_image_row,
            line: x.picked_image_col,
            world: x.picked_world,
            role: if x.role == "control" { TargetRole::Control } else { TargetRole::Check },
        })
        .collect()
}

/// The reconstruction's mapping of every pixel of `im` (s).
fn recon_seconds(tw: &Twin, im: &VehicleImage, cam: &Intrinsics, poses: &MountedPoses) -> f64 {
    use tunnelrecon_geometry::{BlockFrame, Ellipse, Prismatic};
    let t = &tw.run.scenario.tunnel;
    let b = tw.run.scenario.block_length_m;
    let (p0, p1) = (t.to_world(0.0, b, 0.0), t.to_world(0.0, 2.0 * b, 0.0));
    let frame = BlockFrame::new(p0, [0, 1, 2].map(|q| p1[q] - p0[q]), b).unwrap();
    let sec = t.section(1.5 * b);
    let profile = Ellipse::new(sec.x0_m, sec.y0_m, sec.a_m, sec.b_m, sec.phi_rad).unwrap().into();
    let clock = Instant::now();
    let map = tunnelrecon_recon::ImageMapping::from_parts(
        &im.id,
        cam,
        Arc::new(poses.clone()),
        Arc::new(Prismatic::new(profile, frame)),
    )
    .unwrap();
    let (mut chunk, mut rows, mut cols) = (tunnelrecon_cloud::PointChunk::default(), Vec::new(), Vec::new());
    let mut k0 = 0;
    while k0 < im.lines {
        let k1 = (k0 + 256).min(im.lines);
        map.fill(k0, k1, 1, &|_| true, false, &|i, k| ((i + k) % 65536) as u16, &mut chunk, &mut rows, &mut cols);
        k0 = k1;
    }
    clock.elapsed().as_secs_f64()
}

#[test]
fn ties_alone_calibrate_the_mounting_on_curve_small() {
    let tw = twin(false, 1);
    let t = &tw.run.scenario.tunnel;
    let surface = Truth { t, table: t.arc_table() };
    println!(
        "twin: cloud developed in {:.1} s ({} lining points, {} left out; holes {:.1} %), images rendered in {:.1} s",
        tw.seconds.0,
        tw.rasters.counts.0,
        tw.rasters.counts.1,
        100.0 * tw.rasters.rasters.iter().map(|r| r.holes()).sum::<f64>() / tw.rasters.rasters.len() as f64,
        tw.seconds.1
    );
    let mut all_ties = Vec::new();
    for (n, im) in tw.run.images.iter().enumerate() {
        let cam = intrinsics(im);
        let truth = Mount { lever_arm_m: im.mount.lever_arm_m, boresight_deg: im.mount.boresight_deg };
        let start = a_priori(&truth, 1 + n as u64);
        let poses = MountedPoses::new(tw.trajectory.clone(), times(im), start, im.lines).unwrap();
        let clock = Instant::now();
        let mut ties = match_image(&cam, &poses, &tw.images[n], &surface, &tw.rasters, &TieParams::default());
        let t_match = clock.elapsed().as_secs_f64();
        let clock = Instant::now();
        let cal = calibrate_with_ties(&im.id, &cam, &poses, &mut ties, &[], &TieCalibrationParams::default()).unwrap();
        let t_adjust = clock.elapsed().as_secs_f64();
        let count = |s: TieStatus| ties.iter().filter(|t| t.status == s).count();
        let (med0, p950, _) = check_pixels(&tw, im, &poses, start);
        let (med, p95, npx) = check_pixels(&tw, im, &poses, cal.mount);
        let lever_err = [0, 1, 2].map(|q| (cal.mount.lever_arm_m[q] - truth.lever_arm_m[q]) * 1e3);
        let bore_err = [0, 1, 2].map(|q| cal.mount.boresight_deg[q] - truth.boresight_deg[q]);
        println!(
            "{}: {} patches; accepted {}, weak {}, ambiguous {}, edge {}, holes {}, inconsistent {}, outliers {}; tie sigma {:.1} mm, lag-1 correlation {:.2} (sd x {:.2}); residuals {:?}",
            im.id,
            ties.len(),
            count(TieStatus::Accepted),
            count(TieStatus::Weak),
            count(TieStatus::Ambiguous),
            count(TieStatus::Edge),
            count(TieStatus::Holes),
            count(TieStatus::Inconsistent),
            count(TieStatus::Outlier),
            cal.tie_sigma_m * 1e3,
            cal.tie_correlation.0,
            cal.tie_correlation.1,
            cal.residuals
        );
        println!(
            "{}: lever arm error {:?} mm (sd {:?}), boresight error {:?} deg (sd {:?}); check pixels ({npx}) a priori {med0:.1} / {p950:.1} mm, calibrated median {med:.1} mm, p95 {p95:.1} mm; matching {t_match:.2} s, adjustment {t_adjust:.2} s; warnings {:?}",
            im.id,
            lever_err.map(|v| (v * 10.0).round() / 10.0),
            cal.std.lever_arm_m.map(|v| (v * 1e4).round() / 10.0),
            bore_err.map(|v| (v * 1e4).round() / 1e4),
            cal.std.boresight_deg.map(|v| (v * 1e4).round() / 1e4),
            cal.warnings
        );
        assert_eq!(cal.source, Source::Ties);
        assert!(npx > 300, "{} check pixels", npx);
        assert!(med < 8.0 && p95 < 20.0, "{}: check pixels median {med:.1} mm, p95 {p95:.1} mm", im.id);
        // the a-priori mounting was far worse: the ties did the work
        assert!(med0 > 2.0 * med, "{}: a priori {med0:.1} mm vs {med:.1} mm", im.id);
        for q in 0..3 {
            assert!(lever_err[q].abs() < 3.0 * cal.std.lever_arm_m[q] * 1e3, "{}: lever arm {q} beyond 3 sd", im.id);
            assert!(bore_err[q].abs() < 3.0 * cal.std.boresight_deg[q], "{}: boresight {q} beyond 3 sd", im.id);
        }
        // the bench: matching + adjustment against the reconstruction's pixel
        // mapping of the same image (every pixel of every line, per-line poses,
        // the keyed form, into memory; no LAS written: the reconstruction's
        // cheapest part) on the middle block's chord lining
        let t_recon = recon_seconds(&tw, im, &cam, &poses.with_mount(cal.mount));
        println!(
            "{}: bench: matching {t_match:.2} s + adjustment {t_adjust:.2} s = {:.2} s; the reconstruction's mapping of the image ({} pixels) {t_recon:.2} s: ratio {:.0} % (goal <= 50 %)",
            im.id,
            t_match + t_adjust,
            im.lines as u64 * u64::from(im.camera.pixels),
            100.0 * (t_match + t_adjust) / t_recon
        );
        // one target group: with the ties, and alone
        let group = mount_targets(&tw, im, Some(0));
        let mut ties_g = match_image(&cam, &poses, &tw.images[n], &surface, &tw.rasters, &TieParams::default());
        let both =
            calibrate_with_ties(&im.id, &cam, &poses, &mut ties_g, &group, &TieCalibrationParams::default()).unwrap();
        assert_eq!(both.source, Source::TargetsAndTies);
        let alone = calibrate_mount(&cam, &poses, &group, Some(start), &MountParams::default()).unwrap();
        let (bm, bp, _) = check_pixels(&tw, im, &poses, both.mount);
        let (am, ap, _) = check_pixels(&tw, im, &poses, alone.mount);
        println!(
            "{}: one target group (5 controls, 2 checks at {:.1} m) + ties: check pixels median {bm:.1} mm, p95 {bp:.1} mm, residuals {:?}; the group alone: median {am:.1} mm, p95 {ap:.1} mm",
            im.id, tw.run.groups_m[0], both.residuals
        );
        assert!(bm < 8.0 && bp < 20.0, "{}: group + ties {bm:.1} / {bp:.1} mm", im.id);
        all_ties.push((im.id.clone(), ties));
    }
    let csv = write_ties_csv(&all_ties);
    assert!(csv.lines().count() > 1000 && csv.starts_with("image,pixel,line,"));
}

#[test]
fn a_uniform_lining_gives_the_named_verdict_and_the_targets_solution() {
    let tw = twin(true, 1);
    let t = &tw.run.scenario.tunnel;
    let surface = Truth { t, table: t.arc_table() };
    for (n, im) in tw.run.images.iter().enumerate() {
        let cam = intrinsics(im);
        let truth = Mount { lever_arm_m: im.mount.lever_arm_m, boresight_deg: im.mount.boresight_deg };
        let start = a_priori(&truth, 1 + n as u64);
        let poses = MountedPoses::new(tw.trajectory.clone(), times(im), start, im.lines).unwrap();
        let mut ties = match_image(&cam, &poses, &tw.images[n], &surface, &tw.rasters, &TieParams::default());
        let accepted = ties.iter().filter(|t| t.status == TieStatus::Accepted).count();
        // no targets: an error naming the image and the chainages
        let err = calibrate_with_ties(&im.id, &cam, &poses, &mut ties.clone(), &[], &TieCalibrationParams::default())
            .unwrap_err();
        let msg = err.to_string();
        println!("{}: {accepted} of {} ties accepted; without targets: {msg}", im.id, ties.len());
        assert!(matches!(err, TieError::TooWeak { .. }));
        assert!(msg.contains(&im.id) && msg.contains("texture too weak") && msg.contains(" m"), "{msg}");
        // with targets: the targets' solution and the warning
        let targets = mount_targets(&tw, im, None);
        let cal =
            calibrate_with_ties(&im.id, &cam, &poses, &mut ties, &targets, &TieCalibrationParams::default()).unwrap();
        let (med, p95, _) = check_pixels(&tw, im, &poses, cal.mount);
        println!(
            "{}: fallback {:?}, check pixels median {med:.1} mm, p95 {p95:.1} mm; warnings {:?}",
            im.id, cal.source, cal.warnings
        );
        assert_eq!(cal.source, Source::TargetsFallback);
        assert!(cal.warnings.iter().any(|w| w.contains(&im.id) && w.contains("texture too weak")));
        assert!(med < 5.0 && p95 < 12.0, "{}: the targets' solution {med:.1} / {p95:.1} mm", im.id);
    }
}

fn env_or<T: std::str::FromStr>(key: &str, default: T) -> T {
    std::env::var(key).ok().and_then(|v| v.parse().ok()).unwrap_or(default)
}

/// Issue 16's honesty bound over seeds: `TIES_SEEDS` seeds (default 3)
/// from `TIES_SEED_FROM` (default 1) of the curve-small twin with its laser texture, its first
/// `TIES_STRETCH_M` metres (default 30: half the run, to afford 20 seeds),
/// each image's a-priori mounting seeded, ties alone, the adjustment; per
/// image and mounting parameter the true error over its standard
/// deviation; the rate of |err| <= 3 sd over every parameter, image and
/// seed must be >= 95 %. Also printed: the rate before the correlation
/// factor (the sd divided by it).
#[test]
#[ignore = "the seed study: 2-6 min a seed here; TIES_SEEDS=20 for the issue's 20 (docs/ties.md)"]
fn the_true_mounting_is_within_3_sd_in_95_percent_of_seeds() {
    let (from, seeds): (u64, u64) = (env_or("TIES_SEED_FROM", 1), env_or("TIES_SEEDS", 3));
    let stretch: f64 = env_or("TIES_STRETCH_M", 30.0);
    const NAMES: [&str; 6] = ["lever x", "lever y", "lever z", "bore 0", "bore 1", "bore 2"];
    // per seed and image: the six err / sd, and the correlation factor
    type Row = (u64, String, [f64; 6], f64);
    let mut rows: Vec<Row> = Vec::new();
    println!("seed study: seeds {from}..={}, the first {stretch} m of curve-small", from + seeds - 1);
    for seed in from..from + seeds {
        let clock = Instant::now();
        let tw = twin_over(false, seed, Some(stretch));
        let t = &tw.run.scenario.tunnel;
        let surface = Truth { t, table: t.arc_table() };
        for (n, im) in tw.run.images.iter().enumerate() {
            let cam = intrinsics(im);
            let truth = Mount { lever_arm_m: im.mount.lever_arm_m, boresight_deg: im.mount.boresight_deg };
            // seed 1 keeps the a-priori mountings of the one-seed test
            let start = a_priori(&truth, 2 * (seed - 1) + 1 + n as u64);
            let poses = MountedPoses::new(tw.trajectory.clone(), times(im), start, im.lines).unwrap();
            let mut ties = match_image(&cam, &poses, &tw.images[n], &surface, &tw.rasters, &TieParams::default());
            let cal =
                calibrate_with_ties(&im.id, &cam, &poses, &mut ties, &[], &TieCalibrationParams::default()).unwrap();
            assert_eq!(cal.source, Source::Ties);
            let err = [0, 1, 2]
                .map(|q| cal.mount.lever_arm_m[q] - truth.lever_arm_m[q])
                .into_iter()
                .chain([0, 1, 2].map(|q| cal.mount.boresight_deg[q] - truth.boresight_deg[q]))
                .collect::<Vec<f64>>();
            let sd: Vec<f64> = cal.std.lever_arm_m.into_iter().chain(cal.std.boresight_deg).collect();
            let z: [f64; 6] = std::array::from_fn(|q| err[q] / sd[q]);
            let (med, p95, npx) = check_pixels(&tw, im, &poses, cal.mount);
            println!(
                "seed {seed} {}: {} of {} ties, tie sigma {:.1} mm, rho {:.2} (sd x {:.2}); err/sd {}; lever err {:?} mm, sd {:?} mm; bore err {:?} deg, sd {:?} deg; check pixels ({npx}) {med:.1} / {p95:.1} mm",
                im.id,
                cal.ties.0,
                cal.ties.1,
                cal.tie_sigma_m * 1e3,
                cal.tie_correlation.0,
                cal.tie_correlation.1,
                z.map(|v| format!("{v:+.2}")).join(" "),
                [0, 1, 2].map(|q| (err[q] * 1e4).round() / 10.0),
                [0, 1, 2].map(|q| (sd[q] * 1e4).round() / 10.0),
                [3, 4, 5].map(|q| (err[q] * 1e4).round() / 1e4),
                [3, 4, 5].map(|q| (sd[q] * 1e4).round() / 1e4),
            );
            rows.push((seed, im.id.clone(), z, cal.tie_correlation.1));
        }
        println!(
            "seed {seed}: {:.0} s (cloud {:.0} s, images {:.0} s)",
            clock.elapsed().as_secs_f64(),
            tw.seconds.0,
            tw.seconds.1
        );
    }
    // the rates: per parameter, per image, over all; with and without the factor
    let within = |z: f64, f: f64| z.abs() * f <= 3.0;
    let rate = |pick: &dyn Fn(&Row) -> Vec<(f64, f64)>, raw: bool| {
        let v: Vec<(f64, f64)> = rows.iter().flat_map(pick).collect();
        let ok = v.iter().filter(|(z, f)| within(*z, if raw { *f } else { 1.0 })).count();
        (ok, v.len())
    };
    println!("| parameter | within 3 sd | rate | without the correlation factor | max |err|/sd |");
    println!("|---|---|---|---|---|");
    for (q, name) in NAMES.iter().enumerate() {
        let (ok, n) = rate(&|r| vec![(r.2[q], r.3)], false);
        let (ok_raw, _) = rate(&|r| vec![(r.2[q], r.3)], true);
        let max = rows.iter().map(|r| r.2[q].abs()).fold(0.0, f64::max);
        println!(
            "| {name} | {ok} / {n} | {:.1} % | {:.1} % | {max:.2} |",
            100.0 * ok as f64 / n as f64,
            100.0 * ok_raw as f64 / n as f64
        );
    }
    let all = |r: &Row| r.2.iter().map(|z| (*z, r.3)).collect::<Vec<_>>();
    let (ok, n) = rate(&all, false);
    let (ok_raw, _) = rate(&all, true);
    let total = 100.0 * ok as f64 / n as f64;
    println!(
        "all parameters x images x seeds: {ok} / {n} within 3 sd = {total:.1} % (without the correlation factor {:.1} %)",
        100.0 * ok_raw as f64 / n as f64
    );
    assert!(total >= 95.0, "the true mounting within 3 sd in {total:.1} % of {n} (bound 95 %)");
}

/// The seam between images `a` and `b`: pixels of `a` along the run
/// whose true lining point `b` also sees (the truth's pair of pixels),
/// each cast with its image's mounting into the true lining; the
/// distance of the two points, median and p95 (mm).
fn seam(tw: &Twin, (a, b): (usize, usize), poses: (&MountedPoses, &MountedPoses)) -> (f64, f64, usize) {
    let t = &tw.run.scenario.tunnel;
    let surface = Truth { t, table: t.arc_table() };
    let (ia, ib) = (&tw.run.images[a], &tw.run.images[b]);
    let (ca, cb) = (intrinsics(ia), intrinsics(ib));
    let cast = |cam: &Intrinsics, poses: &MountedPoses, i: f64, k: f64| {
        let (o, d) = tunnelrecon_ties::matching::ray(cam, poses, i, k);
        surface.cast(o, d)
    };
    let mut d = Vec::new();
    for k in (25..ia.lines - 25).step_by(50) {
        for i in (0..ia.camera.pixels).step_by(4) {
            let Some(h) = tw.run.hit_of_pixel(&surface.table, ia, f64::from(i), f64::from(k)) else { continue };
            let Some((i2, k2)) = tw.run.pixel_of_world(ib, h.world) else { continue };
            let (Some(wa), Some(wb)) = (cast(&ca, poses.0, f64::from(i), f64::from(k)), cast(&cb, poses.1, i2, k2))
            else {
                continue;
            };
            d.push(((0..3).map(|q| (wa[q] - wb[q]).powi(2)).sum::<f64>()).sqrt() * 1e3);
        }
    }
    let n = d.len();
    (percentile(&mut d, 0.5), percentile(&mut d, 0.95), n)
}

/// Issue 16 part 2: the overlapping neighbour (`lu-cam01` above
/// `lw-cam01`, 8 deg of view shared: 0.38 m of lining), the first 20 m
/// of curve-small seed 1, no targets; each image calibrated by its
/// image-to-cloud ties alone, then image-to-image ties matched in the
/// overlap from the a-priori mountings and one adjustment of both
/// mountings with both kinds of ties. Oracle: the truth's pairs of pixels
/// that see one lining point (the seam), cast with the calibrated
/// mountings into the true lining, within 2 mm median; the same joint
/// adjustment without the image-to-image ties does not reach it; the
/// check pixels stay within 8 / 20 mm.
#[test]
fn image_to_image_ties_close_the_seam_between_neighbours() {
    // TIES_PAIR_SEED: another twin (docs/ties.md: seeds 1-3 measured)
    let seed: u64 = env_or("TIES_PAIR_SEED", 1);
    let mut run = VehicleRun::new(Scenario::preset(Preset::CurveSmall, Lining::Ellipse, seed), seed)
        .with_overlapping_neighbour(8.0);
    run.images.retain(|im| !im.id.starts_with("rw-"));
    let tw = twin_with(run, false, Some(20.0));
    let t = &tw.run.scenario.tunnel;
    let surface = Truth { t, table: t.arc_table() };
    let ims = &tw.run.images;
    assert_eq!(ims.iter().map(|im| im.id.as_str()).collect::<Vec<_>>(), ["lw-cam01", "lu-cam01"]);
    let cams: Vec<Intrinsics> = ims.iter().map(intrinsics).collect();
    let truth: Vec<Mount> = ims
        .iter()
        .map(|im| Mount { lever_arm_m: im.mount.lever_arm_m, boresight_deg: im.mount.boresight_deg })
        .collect();
    let poses: Vec<MountedPoses> = ims
        .iter()
        .enumerate()
        .map(|(n, im)| {
            let start = a_priori(&truth[n], 2 * (seed - 1) + 1 + n as u64);
            MountedPoses::new(tw.trajectory.clone(), times(im), start, im.lines).unwrap()
        })
        .collect();
    // each image by its image-to-cloud ties alone
    let mut cloud = Vec::new();
    let mut own = Vec::new();
    for n in 0..2 {
        let mut ties = match_image(&cams[n], &poses[n], &tw.images[n], &surface, &tw.rasters, &TieParams::default());
        let cal =
            calibrate_with_ties(&ims[n].id, &cams[n], &poses[n], &mut ties, &[], &TieCalibrationParams::default())
                .unwrap();
        println!(
            "{}: {} of {} image-to-cloud ties, tie sigma {:.1} mm",
            ims[n].id,
            cal.ties.0,
            cal.ties.1,
            cal.tie_sigma_m * 1e3
        );
        cloud.push(ties);
        own.push(cal);
    }
    let with = |m: &[Mount]| (poses[0].with_mount(m[0]), poses[1].with_mount(m[1]));
    let (p0, p1) = with(&[poses[0].mount, poses[1].mount]);
    let (s0, s0p, npx) = seam(&tw, (0, 1), (&p0, &p1));
    let (p0, p1) = with(&[own[0].mount, own[1].mount]);
    let (sc, scp, _) = seam(&tw, (0, 1), (&p0, &p1));
    println!(
        "seam ({npx} pixel pairs): a priori {s0:.1} / {s0p:.1} mm; image-to-cloud ties alone {sc:.1} / {scp:.1} mm"
    );
    // image-to-image ties from the a-priori mountings
    let clock = Instant::now();
    let views: Vec<View> = (0..2).map(|n| View { cam: &cams[n], poses: &poses[n], image: &tw.images[n] }).collect();
    let pair = match_pair(views[0], views[1], &surface, &PairParams::default());
    let t_match = clock.elapsed().as_secs_f64();
    let count = |s: TieStatus| pair.iter().filter(|t| t.tie.status == s).count();
    println!(
        "image-to-image: {} patches in {t_match:.2} s; accepted {}, weak {}, ambiguous {}, edge {}, holes {}, inconsistent {}",
        pair.len(),
        count(TieStatus::Accepted),
        count(TieStatus::Weak),
        count(TieStatus::Ambiguous),
        count(TieStatus::Edge),
        count(TieStatus::Holes),
        count(TieStatus::Inconsistent)
    );
    let images: Vec<JointImage> = (0..2)
        .map(|n| JointImage { id: &ims[n].id, cam: &cams[n], poses: &poses[n], own: &own[n], targets: &[] })
        .collect();
    let mut pairs = vec![PairSet { a: 0, b: 1, ties: pair }];
    let clock = Instant::now();
    let joint =
        adjust_jointly::<12>(&images, &mut cloud.clone(), &mut pairs, &surface, &JointParams::default()).unwrap();
    let t_adjust = clock.elapsed().as_secs_f64();
    let without =
        adjust_jointly::<12>(&images, &mut cloud.clone(), &mut [], &surface, &JointParams::default()).unwrap();
    let (p0, p1) = with(&joint.mounts);
    let (sj, sjp, _) = seam(&tw, (0, 1), (&p0, &p1));
    let (q0, q1) = with(&without.mounts);
    let (sw, swp, _) = seam(&tw, (0, 1), (&q0, &q1));
    println!(
        "joint adjustment ({t_adjust:.2} s, {} iterations): pairs {:?}, residuals {:?}; seam {sj:.2} / {sjp:.2} mm; without the image-to-image ties {sw:.2} / {swp:.2} mm",
        joint.iterations, joint.pairs, joint.residuals
    );
    // the joint standard deviations against the truth (indicative: docs/ties.md; reported, not asserted)
    for n in 0..2 {
        let (m, sd) = (&joint.mounts[n], &joint.std[n]);
        let z: Vec<String> = (0..3)
            .map(|q| (m.lever_arm_m[q] - truth[n].lever_arm_m[q]) / sd.lever_arm_m[q])
            .chain((0..3).map(|q| (m.boresight_deg[q] - truth[n].boresight_deg[q]) / sd.boresight_deg[q]))
            .map(|z| format!("{z:.2}"))
            .collect();
        println!("{}: joint error / sd (lever x y z, theta phi omega): {}", ims[n].id, z.join(", "));
    }
    for n in 0..2 {
        let (m, p, _) = check_pixels(&tw, &ims[n], &poses[n], own[n].mount);
        let (mj, pj, _) = check_pixels(&tw, &ims[n], &poses[n], joint.mounts[n]);
        println!("{}: check pixels image-to-cloud alone {m:.1} / {p:.1} mm, joint {mj:.1} / {pj:.1} mm", ims[n].id);
        assert!(mj < 8.0 && pj < 20.0, "{}: joint check pixels {mj:.1} / {pj:.1} mm", ims[n].id);
    }
    assert!(npx > 1000, "{npx} seam pixel pairs");
    assert!(joint.pairs[0].0 >= 40, "{:?} image-to-image ties", joint.pairs);
    assert!(sj < 2.0, "seam {sj:.2} mm median with image-to-image ties (issue: 2 mm)");
    assert!(sw >= 2.0 && sj < 0.5 * sw, "seam without the image-to-image ties {sw:.2} mm vs {sj:.2} mm with");
    let csv = write_pair_ties_csv(&[(ims[0].id.clone(), ims[1].id.clone(), pairs[0].ties.clone())]);
    assert_eq!(csv.lines().count(), 1 + pairs[0].ties.len());
    assert!(csv.lines().nth(1).unwrap().starts_with("lw-cam01,") && csv.contains(",lu-cam01,"));
}
