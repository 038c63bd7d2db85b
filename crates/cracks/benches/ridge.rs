//! Benchmark of issue 18's detector: the ridge filter (86 % of the
//! detector's time on a paper-block ortho, by `perf`) against its slow
//! reference in the same run, then the whole detector.
//!
//! Run: `cargo bench -p tunnelrecon-cracks --bench ridge` (a synthetic
//! 2048 x 2048 lining); `BENCH_IMAGE=crop.tif` times a TIFF instead (e.g. a
//! 4000 x 4000 crop of a run's ortho); `BENCH_ROUNDS=n` (default 3) rounds,
//! the best of each kept.

// benchmark code: a panic is the right way to stop a benchmark on a broken setup
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::time::Instant;
use tunnelrecon_cracks::filter::{ridge, ridge_portable, ridge_reference};
use tunnelrecon_cracks::synth::{render, Scene};
use tunnelrecon_cracks::{detect, read_image, Params};

fn best(rounds: usize, f: &mut dyn FnMut()) -> f64 {
    (0..rounds)
        .map(|_| {
            let t = Instant::now();
            f();
            t.elapsed().as_secs_f64()
        })
        .fold(f64::INFINITY, f64::min)
}

/// which of the filter's compiled forms this CPU runs
fn simd() -> &'static str {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx512f") {
            return "AVX-512";
        }
        if std::arch::is_x86_feature_detected!("avx2") {
            return "AVX2";
        }
    }
    "no AVX: the portable form"
}

fn main() {
    let rounds: usize = std::env::var("BENCH_ROUNDS").ok().and_then(|v| v.parse().ok()).unwrap_or(3);
    let img = match std::env::var("BENCH_IMAGE") {
        Ok(p) => read_image(std::path::Path::new(&p)).unwrap(),
        Err(_) => render(&Scene { size: 2048, cracks: 12, ..Scene::new(7) }).image,
    };
    let (w, h) = (img.width, img.height);
    let mpx = (w * h) as f64 / 1e6;
    let p = Params { nodata: Some(0.0), ..Params::default() };
    let data: Vec<f32> = img.data.iter().map(|v| v.max(1.0)).collect();
    let t_ref = best(rounds, &mut || {
        std::hint::black_box(ridge_reference(&data, w, h, &p.sigmas));
    });
    let t_port = best(rounds, &mut || {
        std::hint::black_box(ridge_portable(&data, w, h, &p.sigmas));
    });
    let t_fast = best(rounds, &mut || {
        std::hint::black_box(ridge(&data, w, h, &p.sigmas));
    });
    let t_detect = best(rounds, &mut || {
        std::hint::black_box(detect(&img, 1.0, &p).unwrap());
    });
    println!(
        "{w} x {h} px ({mpx:.1} Mpx), {} threads, best of {rounds}:\n  ridge filter, reference {t_ref:.2} s ({:.1} Mpx/s)\n  ridge filter, portable  {t_port:.2} s ({:.1} Mpx/s): {:.2}x the reference\n  ridge filter, fast      {t_fast:.2} s ({:.1} Mpx/s): {:.2}x the reference, {:.2}x the portable ({})\n  whole detector          {t_detect:.2} s ({:.1} Mpx/s)",
        rayon::current_num_threads(),
        mpx / t_ref,
        mpx / t_port,
        t_ref / t_port,
        mpx / t_fast,
        t_ref / t_fast,
        t_port / t_fast,
        simd(),
        mpx / t_detect
    );
}
