//! Benchmark: fitting a 10 000-point tunnel slice with clutter, tunnelrecon
//! against the paper's method (Nelder-Mead on the MSE, Matlab's
//! `fminsearch`), in the same run. Prints times, ratios and MSEs.
//!
//! Run: `cargo bench -p tunnelrecon-geometry --bench ellipse_fit`

// benchmark code: a panic is the right way to stop a benchmark on a broken setup
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::f64::consts::PI;
use std::time::Instant;
use tunnelrecon_geometry::nelder_mead::{minimize, NelderMeadParams};
use tunnelrecon_geometry::odf::{self, OdfParams};
use tunnelrecon_geometry::rng::Rng;
use tunnelrecon_geometry::robust::{self, RobustParams};
use tunnelrecon_geometry::{halir_flusser, Ellipse, P2};

/// 10 000 points: ~7 800 lining points (4 mm noise) above a road, kerbs, a
/// cable tray, a lamp and 0.3 % outliers.
fn slice() -> (Vec<P2>, Vec<bool>) {
    let truth = Ellipse::new(0.02, 0.01, 5.113, 5.168, -0.001).expect("valid");
    let mut rng = Rng::new(42);
    let mut pts = Vec::new();
    let mut lining = Vec::new();
    let t_road = (-1.6f64 / 5.168).asin();
    while pts.len() < 7800 {
        let t = rng.uniform(t_road, PI - t_road);
        let (p, n) = (truth.point_at(t), truth.normal_at(t));
        let d = rng.gauss(0.0, 0.004);
        pts.push([p[0] + d * n[0], p[1] + d * n[1]]);
        lining.push(true);
    }
    let mut push = |p: P2| {
        pts.push(p);
        lining.push(false);
    };
    for _ in 0..1500 {
        push([rng.uniform(-4.2, 4.2), -1.6 + rng.gauss(0.0, 0.004)]);
    }
    for _ in 0..300 {
        push([if rng.next_f64() < 0.5 { -4.6 } else { 4.3 } + rng.uniform(0.0, 0.3), -1.45 + rng.gauss(0.0, 0.004)]);
    }
    for _ in 0..250 {
        push([-4.75 + rng.uniform(0.0, 0.35), 1.0 + rng.gauss(0.0, 0.004)]);
    }
    for _ in 0..120 {
        push([-1.5 + rng.uniform(-0.15, 0.15), 4.7 + rng.gauss(0.0, 0.004)]);
    }
    for _ in 0..30 {
        push([rng.uniform(-5.0, 5.0), rng.uniform(-1.6, 5.0)]);
    }
    (pts, lining)
}

fn median_time<T>(runs: usize, mut f: impl FnMut() -> T) -> (f64, T) {
    let mut last = f();
    let mut times = Vec::with_capacity(runs);
    for _ in 0..runs {
        let t = Instant::now();
        last = f();
        times.push(t.elapsed().as_secs_f64());
    }
    times.sort_by(f64::total_cmp);
    (times[runs / 2], last)
}

fn params_of(x: &[f64]) -> Ellipse {
    Ellipse { x0_m: x[0], y0_m: x[1], a_m: x[2].abs().max(1e-6), b_m: x[3].abs().max(1e-6), phi_rad: x[4] }
}

fn main() {
    let (pts, lining) = slice();
    let clean: Vec<P2> = pts.iter().zip(&lining).filter(|(_, &l)| l).map(|(p, _)| *p).collect();
    println!(
        "slice: {} points, {} lining (the cleaned set), {} clutter",
        pts.len(),
        clean.len(),
        pts.len() - clean.len()
    );

    // tunnelrecon: robust fit of the raw slice
    let (t_robust, fit) = median_time(15, || robust::fit(&pts, &RobustParams::default()).expect("fit"));
    let mse_robust = odf::mse(&fit.ellipse, &clean, None);
    let (t_ransac, _) = median_time(15, || robust::ransac(&pts, &RobustParams::default()).expect("ransac"));
    // tunnelrecon: orthogonal LM of the cleaned set from Halir-Flusser
    let (t_odf, f_odf) = median_time(15, || {
        let start = halir_flusser::fit(&clean).expect("start");
        odf::fit(&clean, None, start, &OdfParams::default()).expect("fit")
    });

    // the paper: fminsearch from mean and range on the cleaned set
    let (mut xlo, mut xhi, mut ylo, mut yhi) = (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
    let (mut mx, mut my) = (0.0, 0.0);
    for p in &clean {
        xlo = xlo.min(p[0]);
        xhi = xhi.max(p[0]);
        ylo = ylo.min(p[1]);
        yhi = yhi.max(p[1]);
        mx += p[0] / clean.len() as f64;
        my += p[1] / clean.len() as f64;
    }
    let x0 = [mx, my, 0.5 * (xhi - xlo), 0.5 * (yhi - ylo), 0.0];
    let mse = |x: &[f64]| odf::mse(&params_of(x), &clean, None);
    let (t_nm, nm) = median_time(3, || minimize(mse, &x0, &NelderMeadParams::default()));
    let mse_raw = |x: &[f64]| odf::mse(&params_of(x), &pts, None);
    let (t_nm_raw, nm_raw) = median_time(3, || minimize(mse_raw, &x0, &NelderMeadParams::default()));
    let tight = NelderMeadParams { tol_x: 1e-10, tol_f: 1e-14, max_evaluations: Some(20_000) };
    let (t_nm_tight, nm_tight) = median_time(3, || minimize(mse, &x0, &tight));

    let mm = |v: f64| v.sqrt() * 1000.0;
    let mse_nm_raw_on_clean = odf::mse(&params_of(&nm_raw.x), &clean, None);
    let row = |name: &str, t: f64, evals: String, mse: f64| {
        println!("{name:<52} {:>10.2} {evals:>9} {:>10.4} {:>8.1}x", t * 1e3, mm(mse), t_nm / t);
    };
    println!();
    println!("{:<52} {:>10} {:>9} {:>10} {:>9}", "method", "time_ms", "evals", "rms_mm", "NM/this");
    row("tunnelrecon robust fit (raw slice with clutter)", t_robust, format!("{} rnd", fit.rounds), mse_robust);
    row("tunnelrecon orthogonal LM (cleaned set)", t_odf, format!("{} it", f_odf.iterations), f_odf.mse_m2);
    row("Nelder-Mead, fminsearch defaults (cleaned set)", t_nm, nm.evaluations.to_string(), nm.f);
    row("Nelder-Mead, tight tolerances (cleaned set)", t_nm_tight, nm_tight.evaluations.to_string(), nm_tight.f);
    row("Nelder-Mead, fminsearch defaults (raw slice)", t_nm_raw, nm_raw.evaluations.to_string(), mse_nm_raw_on_clean);
    println!("(rms_mm: orthogonal rms over the cleaned set, for every method; RANSAC alone {:.2} ms)", t_ransac * 1e3);
    println!();
    println!(
        "same raw slice: robust fit {:.1}x faster than fminsearch-default NM; lining rms {:.4} vs {:.4} mm (NM pulled by the clutter)",
        t_nm_raw / t_robust,
        mm(mse_robust),
        mm(mse_nm_raw_on_clean)
    );
    println!("robust fit of the raw slice vs NM on the hand-cleaned set: {:.1}x (goal >= 20x)", t_nm / t_robust);
    println!(
        "pure optimiser on the same cleaned set: orthogonal LM {:.0}x faster than fminsearch-default NM, {:.0}x than converged NM; MSE {:.9e} vs {:.9e} / {:.9e} (LM no worse: {})",
        t_nm / t_odf,
        t_nm_tight / t_odf,
        f_odf.mse_m2,
        nm.f,
        nm_tight.f,
        f_odf.mse_m2 <= nm.f.min(nm_tight.f) * (1.0 + 1e-12)
    );
    let e = fit.ellipse;
    let n = params_of(&nm.x);
    println!("a, b (m): robust {:.5} {:.5}; NM default {:.5} {:.5}; truth 5.11300 5.16800", e.a_m, e.b_m, n.a_m, n.b_m);
}
