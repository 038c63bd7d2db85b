//! Benchmarks of issue 5, in one run:
//! 1. pixel mapping into memory for a 20000 x 6144 image (goal >= 100 M px/s);
//! 2. writing that image as LAS at every pixel against `dd` writing the
//!    same number of bytes (goal >= 60 % of dd's speed), and as LAZ.
//!
//! Run: `cargo bench -p tunnelrecon-recon --bench mapping` (needs ~5 GB of
//! free disk in target/; peak memory is printed by the OS with
//! `/usr/bin/time -v`).

// benchmark code: a panic is the right way to stop a benchmark on a broken setup
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::PathBuf;
use std::time::Instant;
use tunnelrecon_camera::{Direction, Intrinsics, SensorPose};
use tunnelrecon_cloud::{create, ExtraDim, ExtraType, PointChunk, WriteOptions};
use tunnelrecon_geometry::{BlockFrame, Ellipse};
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
    let t_map = t.elapsed().as_secs_f64();
    println!("rows cast once: {:.1} ms; mapping {} pixels into memory: {:.2} s = {:.0} M pixels/s (goal >= 100) [checksum {:.1}]", t_rows * 1e3, pixels, t_map, pixels as f64 / t_map / 1e6, checksum);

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
