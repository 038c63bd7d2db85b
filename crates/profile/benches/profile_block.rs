//! Benchmark: `profile` of a 2-million-point 20 m block read from LAZ,
//! time split into decoding and fitting, against a plain decode of the same
//! file in the same run; and the same with the file streamed for every pass.
//!
//! Run: `cargo bench -p tunnelrecon-profile --bench profile_block`
//! (the simulated LAZ is written once to target/bench-data/).

// benchmark code: a panic is the right way to stop a benchmark on a broken setup
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::PathBuf;
use std::time::Instant;
use tunnelrecon_cloud::{create, open, PointChunk, WriteOptions, DEFAULT_CHUNK};
use tunnelrecon_profile::{fit_profiles, FileSource, ProfileParams};
use tunnelrecon_sim::{simulate_mls, MlsParams, TrueTunnel};

fn data() -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../target/bench-data");
    std::fs::create_dir_all(&dir).expect("bench data folder");
    let path = dir.join("block-2M.laz");
    if !path.exists() {
        let t = TrueTunnel {
            origin_world: [350_123.4, 4_800_456.7, 512.3],
            azimuth_rad: 0.6,
            slope_rad: 0.01,
            shape: tunnelrecon_sim::Shape::Ellipse { a_m: 5.113, b_m: 5.168 },
            phi_rad: 0.0,
            drift_m: 0.003,
            drift_wavelength_m: 37.0,
            length_m: 20.0,
            road_y_m: -1.6,
            curve: None,
        };
        let p = MlsParams { to_m: 20.0, line_spacing_m: 0.0175, point_spacing_m: 0.0175, ..Default::default() };
        let mut w = create(&path, WriteOptions::default()).expect("writer");
        simulate_mls(&t, &p, |c: &PointChunk, _| w.write(c, &[])).expect("simulate");
        w.finish().expect("finish");
    }
    path
}

fn main() {
    let path = data();
    // baseline: one decode of the whole file
    let t = Instant::now();
    let mut r = open(&path).expect("open");
    let mut c = PointChunk::default();
    let (mut n, mut sx) = (0u64, 0.0);
    while r.read_chunk(&mut c, DEFAULT_CHUNK * 4).expect("read") > 0 {
        n += c.len() as u64;
        sx += c.x.iter().sum::<f64>();
    }
    let t_decode = t.elapsed().as_secs_f64();
    println!(
        "{}: {} points, {:.1} MB; decode alone {:.2} s ({:.1} M points/s) [checksum {:.0}]",
        path.display(),
        n,
        std::fs::metadata(&path).map(|m| m.len() as f64 / 1e6).unwrap_or(0.0),
        t_decode,
        n as f64 / t_decode / 1e6,
        sx / n as f64
    );

    for (label, cache) in
        [("cached after the first pass", tunnelrecon_profile::DEFAULT_CACHE_POINTS), ("streamed every pass", 0)]
    {
        let t = Instant::now();
        let mut src = FileSource::new(vec![path.clone()]).expect("source").with_cache_points(cache);
        let r = fit_profiles(&mut src, &ProfileParams::default(), &|p| {
            if let tunnelrecon_profile::Progress::Fitted { iteration, axis_moved_m } = p {
                println!("  iteration {iteration}: axis moved {:.4} mm", axis_moved_m * 1e3);
            }
        })
        .expect("profile");
        let total = t.elapsed().as_secs_f64();
        println!(
            "profile ({label}): {:.2} s total = {:.2} s reading/slicing ({} passes) + {:.2} s fitting {} sections ({} axis iterations); {:.2}x one decode",
            total, r.timings.decode_s, r.passes, r.timings.fit_s, r.sections.len(), r.iterations, total / t_decode
        );
        let s = &r.sections[3];
        println!(
            "  section 3: a {:.4} m, b {:.4} m, rms {:.2} mm, {} of {} points are lining",
            s.a_m,
            s.b_m,
            s.rms_m * 1e3,
            s.n_inliers,
            s.n_points
        );
    }
}
