//! Benchmarks of issue 5, in one run:
//! 1. pixel mapping into memory for a 20000 x 6144 image (goal >= 100 M px/s);
//!    the same image on a measured lining (issue 14: curves of 1 000
//!    vertices every 0.5 m, lofted) against that ellipse mapping in the same
//!    run (goal >= 50 % of its pixels/s);
//!    the same image with per-line poses from a swaying vehicle's trajectory
//!    (issue 15: the keyed form) against the fixed pose in the same run
//!    (goal >= 70 % of its pixels/s), with and without the key lines' casting;
//! 2. writing that image as LAS at every pixel against `dd` writing the
//!    same number of bytes (goal >= 60 % of dd's speed), and as LAZ.
//!
//! Run: `cargo bench -p tunnelrecon-recon --bench mapping` (needs ~5 GB of
//! free disk in target/; peak memory is printed by the OS with
//! `/usr/bin/time -v`). `LINES=5000` maps a quarter image; `MAPPING_ONLY=1`
//! stops after the mappings (no LAS, dd or LAZ).

// benchmark code: a panic is the right way to stop a benchmark on a broken setup
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::f64::consts::PI;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Instant;
use tunnelrecon_camera::{Direction, Intrinsics, SensorPose};
use tunnelrecon_cloud::{create, ExtraDim, ExtraType, PointChunk, WriteOptions};
use tunnelrecon_geometry::{BlockFrame, Ellipse, LiningPolyline, Lofted, RayFan};
use tunnelrecon_recon::{ImageMapping, Sensor};

/// Write the whole image through a cloud writer, band by band.
fn write_image(path: &std::path::Path, map: &ImageMapping, lines: u32, intensity: &(dyn Fn(u32, u32) -> u16 + Sync)) {
    let opts = WriteOptions {
        extras: vec![
            ExtraDim::new("image_row", ExtraType::U16, "sensor pixel i"),
            ExtraDim::new("image_col", ExtraType::U32, "scan line k"),
        ],
        ..Default::default()
    };
    let (mut chunk, mut rows, mut cols) = (PointChunk::default(), Vec::new(), Vec::new());
    let mut w = create(path, opts).expect("writer");
    let mut k0 = 0;
    while k0 < lines {
        let k1 = (k0 + 256).min(lines);
        map.fill(k0, k1, 1, &|_| true, false, intensity, &mut chunk, &mut rows, &mut cols);
        w.write(&chunk, &[&rows, &cols]).expect("write");
        k0 = k1;
    }
    w.finish().expect("finish");
}

/// A masonry-like lining curve of 1 000 vertices about the ellipse's centre:
/// radius 5.14 m, the crown `rise_m` higher, a bulge low on the left wall,
/// a niche 0.25 m deep at bearing `niche_rad` (nearly radial sides), a 1 cm
/// ripple; feet 0.3 rad below the springing.
fn masonry(rise_m: f64, bulge_m: f64, niche_rad: f64) -> LiningPolyline {
    let n = 1000;
    let step = |x: f64| (x / 0.002 + 0.5).clamp(0.0, 1.0);
    LiningPolyline::new(
        (0..n)
            .map(|i| {
                let a = PI + 0.3 - (PI + 0.6) * i as f64 / (n - 1) as f64;
                let niche = step(a - (niche_rad - 0.06)) * step((niche_rad + 0.06) - a);
                let r = 5.14
                    + rise_m * a.sin().max(0.0).powi(4)
                    + bulge_m * (-((a - 2.9) / 0.2).powi(2)).exp()
                    + 0.25 * niche
                    + 0.01 * (9.0 * a).sin();
                [0.01 + r * a.cos(), -0.02 + r * a.sin()]
            })
            .collect(),
    )
    .expect("curve")
}

/// Map the whole image into memory, band by band (256 lines), as
/// reconstruct does: seconds, and a checksum that keeps the work.
fn map_all(map: &ImageMapping, lines: u32) -> (f64, f64) {
    let (mut chunk, mut rows, mut cols) = (PointChunk::default(), Vec::new(), Vec::new());
    let intensity = |i: u32, k: u32| ((i + k) % 65536) as u16;
    let t = Instant::now();
    let mut checksum = 0.0;
    let mut k0 = 0;
    while k0 < lines {
        let k1 = (k0 + 256).min(lines);
        map.fill(k0, k1, 1, &|_| true, false, &intensity, &mut chunk, &mut rows, &mut cols);
        checksum += chunk.x[chunk.len() / 2];
        k0 = k1;
    }
    (t.elapsed().as_secs_f64(), checksum)
}

fn main() {
    let lines: u32 = std::env::var("LINES").ok().and_then(|v| v.parse().ok()).unwrap_or(20_000);
    let sensor = Sensor {
        image: "bench".into(),
        camera: Intrinsics::pinhole(6144, 7.0, 35.0, Direction::Ccw),
        pose: SensorPose { x_s_m: -1.5356, y_s_m: 0.9847, theta_rad: (127.52f64 + 31.55).to_radians() },
        chainage_start_m: 0.0,
        line_step_m: 0.001,
        profile: Ellipse::new(0.01, -0.02, 5.113, 5.168, -0.001).expect("ellipse").into(),
        frame: BlockFrame::new([350_123.4, 4_800_456.7, 512.3], [0.8, 0.6, 0.01], 0.0).expect("frame"),
    };
    let t = Instant::now();
    let map = ImageMapping::new(&sensor).expect("mapping");
    let t_rows = t.elapsed().as_secs_f64();
    let pixels = 6144u64 * lines as u64;
    // 1. mapping into memory, band by band (256 lines), as reconstruct does
    let intensity = |i: u32, k: u32| ((i + k) % 65536) as u16;
    let (t_map, checksum) = map_all(&map, lines);
    println!("rows cast once: {:.1} ms; mapping {} pixels into memory: {:.2} s = {:.0} M pixels/s (goal >= 100) [checksum {:.1}]", t_rows * 1e3, pixels, t_map, pixels as f64 / t_map / 1e6, checksum);
    // per-line poses: a vehicle swaying and rolling (the keyed form)
    let mount = tunnelrecon_camera::trajectory::Mount {
        lever_arm_m: [0.5, 1.5356, 0.9847 + 1.0 - 0.02],
        boresight_deg: [127.52 + 31.55, 0.2, -0.3],
    };
    let poses = Arc::new(tunnelrecon_recon::mapping::demo_trajectory_poses(
        &sensor.frame,
        1.0,
        lines,
        sensor.line_step_m,
        mount,
    ));
    let t = Instant::now();
    let keyed =
        ImageMapping::from_parts(&sensor.image, &sensor.camera, poses, Arc::new(sensor.surface())).expect("keyed");
    let t_keys = t.elapsed().as_secs_f64();
    println!(
        "per-line poses (trajectory): key lines every {} lines cast in {:.2} s",
        keyed.key_step().expect("keyed form"),
        t_keys
    );
    let mut ratios = Vec::new();
    for round in 0..3 {
        let (t_fix, _) = map_all(&map, lines);
        let (t_traj, checksum_t) = map_all(&keyed, lines);
        ratios.push((t_fix / t_traj, t_fix / (t_traj + t_keys)));
        println!(
            "  round {round}: fixed pose {:.0} M pixels/s, per-line poses {:.0} M pixels/s = {:.0} % ({:.0} % with the key lines' casting) [checksum {:.1}]",
            pixels as f64 / t_fix / 1e6,
            pixels as f64 / t_traj / 1e6,
            100.0 * t_fix / t_traj,
            100.0 * t_fix / (t_traj + t_keys),
            checksum_t
        );
    }
    ratios.sort_by(|a, b| a.0.total_cmp(&b.0));
    println!(
        "per-line pose mapping at {:.0} % of the fixed pose's pixels/s (median of 3 alternating rounds; goal >= 70 %), {:.0} % counting the key lines' casting",
        100.0 * ratios[1].0,
        100.0 * ratios[1].1
    );
    // the measured model: a curve every 0.5 m over the image's chainages and 1 m beyond, lofted
    let length_m = sensor.line_step_m * lines as f64;
    let sections: Vec<(f64, LiningPolyline)> = (0..=(2.0 * length_m) as usize + 2)
        .map(|s| {
            let f = s as f64;
            (0.5 * f, masonry(0.002 * f, 0.03 + 0.02 * (0.3 * f).sin(), 0.45 + 0.03 * (0.7 * f).sin()))
        })
        .collect();
    let curves = sections.len();
    let lofted = Arc::new(Lofted::new(sensor.frame, sections).expect("lofted"));
    // how many segments a pixel's ray may meet over a band of 256 lines (the fan's tables)
    let origin = sensor.sensor_frame().block_from_sensor([sensor.pose.x_s_m, sensor.pose.y_s_m]);
    let dirs = (0..6144).map(|i| sensor.camera.beta(&sensor.pose, i as f64)).map(|b| [b.cos(), b.sin()]).collect();
    let fan = RayFan::new(origin, dirs).expect("fan");
    let c0 = sensor.chainage_start_m + 0.0001;
    for group in [256.0, 64.0, 16.0] {
        let t = Instant::now();
        let table = lofted.fan_stretch(&fan, c0, c0 + sensor.line_step_m * (group - 1.0)).expect("table");
        let t_table = t.elapsed().as_secs_f64();
        println!(
            "measured lining: {curves} curves of 1000 vertices every 0.5 m, lofted; the table of {group} lines in {:.2} ms, {:.2} candidate segments per pixel",
            t_table * 1e3,
            table.candidates() as f64 / 6144.0
        );
    }
    let t = Instant::now();
    let measured =
        ImageMapping::from_parts(&sensor.image, &sensor.camera, Arc::new(sensor.poses()), lofted).expect("measured");
    let t_rows_m = t.elapsed().as_secs_f64();
    println!("measured lining: first line cast in {:.1} ms", t_rows_m * 1e3);
    // alternating, so that both see the same load on this shared machine
    let mut ratios = Vec::new();
    for round in 0..3 {
        let (t_ell, _) = if round == 0 { (t_map, checksum) } else { map_all(&map, lines) };
        let (t_meas, checksum_m) = map_all(&measured, lines);
        ratios.push(t_ell / t_meas);
        println!(
            "  round {round}: ellipse {:.0} M pixels/s, measured {:.0} M pixels/s = {:.0} % [checksum {:.1}]",
            pixels as f64 / t_ell / 1e6,
            pixels as f64 / t_meas / 1e6,
            100.0 * t_ell / t_meas,
            checksum_m
        );
    }
    ratios.sort_by(f64::total_cmp);
    println!(
        "measured pixel mapping at {:.0} % of the ellipse mapping's pixels/s (median of 3 alternating rounds; goal >= 50 %)",
        100.0 * ratios[1]
    );
    if std::env::var_os("MAPPING_ONLY").is_some() {
        return;
    }

    // 2. LAS against dd, same bytes, same folder
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../target/bench-data");
    std::fs::create_dir_all(&dir).expect("folder");
    let las = dir.join("image.las");
    let t = Instant::now();
    write_image(&las, &map, lines, &intensity);
    let t_las = t.elapsed().as_secs_f64();
    let bytes = std::fs::metadata(&las).map(|m| m.len()).unwrap_or(0);
    let dd_out = dir.join("dd.bin");
    let t = Instant::now();
    let status = std::process::Command::new("dd")
        .args([
            "if=/dev/zero",
            &format!("of={}", dd_out.display()),
            "bs=1M",
            &format!("count={}", bytes.div_ceil(1 << 20)),
            "conv=fsync",
            "status=none",
        ])
        .status()
        .expect("dd");
    let t_dd = t.elapsed().as_secs_f64();
    assert!(status.success());
    println!(
        "LAS at every pixel: {:.2} GB in {:.2} s ({:.0} MB/s); dd of the same bytes (fsync): {:.2} s ({:.0} MB/s); LAS at {:.0} % of dd's speed (goal >= 60 %)",
        bytes as f64 / 1e9,
        t_las,
        bytes as f64 / t_las / 1e6,
        t_dd,
        bytes as f64 / t_dd / 1e6,
        100.0 * t_dd / t_las
    );
    let _ = std::fs::remove_file(&dd_out);
    let _ = std::fs::remove_file(&las);
    // LAZ
    let laz = dir.join("image.laz");
    let t = Instant::now();
    write_image(&laz, &map, lines, &intensity);
    let t_laz = t.elapsed().as_secs_f64();
    let lb = std::fs::metadata(&laz).map(|m| m.len()).unwrap_or(0);
    println!(
        "LAZ at every pixel: {:.2} GB in {:.1} s ({:.1} M points/s)",
        lb as f64 / 1e9,
        t_laz,
        pixels as f64 / t_laz / 1e6
    );
    let _ = std::fs::remove_file(&laz);
}
