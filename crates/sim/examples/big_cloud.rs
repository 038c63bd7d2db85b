//! A long, dense simulated MLS cloud for the streaming benchmark of
//! `profile` (issue 8: at least 300 M points with bounded memory), and a
//! survey.toml for it.
//!
//! Run: `cargo run --release -p tunnelrecon-sim --example big_cloud -- OUT [LENGTH_M] [SPACING_M]`
//! (default 300 m at 6 mm spacing: about 300 M points, ~3 GB of LAZ), then
//! `/usr/bin/time -v tunnelrecon profile OUT/survey.toml --out OUT/run`.

// example code: a panic is the right way to stop on a broken setup
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::PathBuf;
use tunnelrecon_cloud::{create, PointChunk, WriteOptions};
use tunnelrecon_sim::{simulate_mls, MlsParams, TrueTunnel};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let out = PathBuf::from(args.get(1).map(String::as_str).unwrap_or("target/big-cloud"));
    let length: f64 = args.get(2).and_then(|v| v.parse().ok()).unwrap_or(300.0);
    let spacing: f64 = args.get(3).and_then(|v| v.parse().ok()).unwrap_or(0.006);
    let tunnel = TrueTunnel {
        origin_world: [350_100.0, 4_800_200.0, 512.0],
        azimuth_rad: 0.4,
        slope_rad: 0.005,
        shape: tunnelrecon_sim::Shape::Ellipse { a_m: 5.113, b_m: 5.168 },
        phi_rad: 0.0,
        drift_m: 0.05,
        drift_wavelength_m: 100.0,
        length_m: length,
        road_y_m: -1.6,
        curve: None,
    };
    std::fs::create_dir_all(out.join("mls")).expect("output folder");
    let path = out.join("mls/cloud.laz");
    let mut w = create(&path, WriteOptions::default()).expect("writer");
    let params =
        MlsParams { to_m: length, line_spacing_m: spacing, point_spacing_m: spacing, seed: 8, ..Default::default() };
    let t = std::time::Instant::now();
    let mut n = 0u64;
    simulate_mls(&tunnel, &params, |c: &PointChunk, _| {
        n += c.len() as u64;
        if n % 20_000_000 < c.len() as u64 {
            eprintln!("{:.0} M points, {:.0} s", n as f64 / 1e6, t.elapsed().as_secs_f64());
        }
        w.write(c, &[])
    })
    .expect("simulate");
    w.finish().expect("finish");
    std::fs::write(
        out.join("survey.toml"),
        format!("name = \"a {length} m simulated tunnel, {n} points\"\nblock_length_m = 20.0\n\n[cloud]\nfiles = [\"mls/cloud.laz\"]\n\n[profile]\nmodel = \"ellipse\"\nslice_width_m = 0.1\nsections_per_block = 6\n"),
    )
    .expect("survey.toml");
    println!("{n} points -> {} ({:.0} s)", path.display(), t.elapsed().as_secs_f64());
}
