//! Profile and benchmark of a whole-run image's pixel mapping (issue 15,
//! docs/trajectory.md), on a run folder after `profile` and `calibrate`:
//!
//! 1. the keyed mapping (key lines at the trajectory's rows, each cast in
//!    2-D in the tangent prism of the swept lining) against the general
//!    per-pixel 3-D cast on a sample of lines: max / median difference (mm);
//! 2. the keyed form as it was before (no knots, the key lines cast in 3-D
//!    on the swept lining) on the first `OLD_LINES` lines: its step, its key
//!    lines, its 3-D casts per line and their cost;
//! 3. the benchmark: every pixel of every line mapped into memory with the
//!    per-line poses against the fixed pose of today's block images (the
//!    image's line-0 pose in its block, the same pixel count), alternating
//!    rounds, the ratio of their pixels/s, with and without the keyed
//!    form's build (its key lines' casting).
//!
//! Run: `cargo run --release -p tunnelrecon-survey --example whole_run_mapping -- RUN_DIR IMAGE`
//! (`OLD_LINES=1500` by default, `ROUNDS=3`).

// an example: a panic is the right way to stop on a broken setup
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::borrow::Cow;
use std::ops::Range;
use std::path::PathBuf;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::Instant;
use tunnelrecon_camera::trajectory::MountedPoses;
use tunnelrecon_camera::LinePoses;
use tunnelrecon_cloud::PointChunk;
use tunnelrecon_geometry::lining::{LiningSurface, Ray3, SurfaceHit, SurfacePoint};
use tunnelrecon_geometry::nalgebra::Isometry3;
use tunnelrecon_geometry::{ProfileModel, P3};
use tunnelrecon_recon::ImageMapping;
use tunnelrecon_survey::records::RunDir;
use tunnelrecon_survey::whole_run::{SweptLining, WholeRunImage};

/// The poses of before: smooth, no knots, the first `lines` lines.
struct NoKnots(MountedPoses, f64);
impl LinePoses for NoKnots {
    fn lines(&self) -> Range<f64> {
        0.0..self.1
    }
    fn world_from_camera(&self, line: f64) -> Isometry3<f64> {
        self.0.world_from_camera(line)
    }
    fn smooth(&self) -> bool {
        true
    }
}

/// The lining of before: no tangent prism; its 3-D casts counted.
struct Counted(Arc<SweptLining>, AtomicU64);
impl LiningSurface for Counted {
    fn profile_at(&self, c: f64) -> Cow<'_, ProfileModel> {
        self.0.profile_at(c)
    }
    fn cast(&self, ray: &Ray3) -> Option<SurfaceHit> {
        self.1.fetch_add(1, Ordering::Relaxed);
        self.0.cast(ray)
    }
    fn world_from_surface(&self, s: SurfacePoint) -> P3 {
        self.0.world_from_surface(s)
    }
    fn surface_from_world(&self, p: P3) -> Option<SurfacePoint> {
        self.0.surface_from_world(p)
    }
    fn metric_at(&self, s: SurfacePoint) -> [f64; 2] {
        self.0.metric_at(s)
    }
}

fn fill_all(m: &ImageMapping, lines: u32, chunk: &mut PointChunk) -> f64 {
    let (mut rows, mut cols) = (Vec::new(), Vec::new());
    let t = Instant::now();
    let mut k0 = 0;
    while k0 < lines {
        let k1 = (k0 + 256).min(lines);
        m.fill(k0, k1, 1, &|_| true, false, &|_, _| 0, chunk, &mut rows, &mut cols);
        std::hint::black_box(&chunk.x);
        k0 = k1;
    }
    t.elapsed().as_secs_f64()
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let (run_dir, id) = (PathBuf::from(&args[1]), args[2].as_str());
    let env = |k: &str, d: u32| std::env::var(k).ok().and_then(|v| v.parse().ok()).unwrap_or(d);
    let lining = Arc::new(SweptLining::of_run(&run_dir).unwrap());
    let img = WholeRunImage::load(&run_dir, id, lining.clone()).unwrap();
    let (lines, pixels) = (img.poses.lines().end as u32, img.camera.pixels);
    println!("{id}: {lines} lines x {pixels} pixels, {} knots", img.poses.knots().len());

    // 1. the keyed mapping against the 3-D cast
    let t = Instant::now();
    let keyed = img.mapping().unwrap();
    let build_s = t.elapsed().as_secs_f64();
    println!(
        "keyed: built in {build_s:.3} s, step {:?}, {} key lines ({:.1} % of the lines)",
        keyed.key_step(),
        keyed.key_lines().unwrap_or(0),
        100.0 * keyed.key_lines().unwrap_or(0) as f64 / lines as f64
    );
    let mut d: Vec<f64> = Vec::new();
    for k in (0..lines).step_by(97) {
        for i in (k % 7..pixels).step_by(7) {
            let (a, b) = (keyed.world(i, k), img.world_of(i as f64, k as f64));
            if let (false, Some(b)) = (a[0].is_nan(), b) {
                d.push((0..3).map(|q| (a[q] - b[q]).powi(2)).sum::<f64>().sqrt());
            }
        }
    }
    d.sort_by(f64::total_cmp);
    println!(
        "oracle: {} pixels on {} lines: keyed vs 3-D cast max {:.4} mm, median {:.5} mm",
        d.len(),
        lines.div_ceil(97),
        1e3 * d.last().copied().unwrap_or(f64::NAN),
        1e3 * d.get(d.len() / 2).copied().unwrap_or(f64::NAN)
    );

    // 2. the keyed form of before, on the first lines
    let old_lines = env("OLD_LINES", 1500).min(lines);
    if old_lines >= 2 {
        let counted = Arc::new(Counted(lining.clone(), AtomicU64::new(0)));
        let t = Instant::now();
        let old = ImageMapping::from_parts(
            id,
            &img.camera,
            Arc::new(NoKnots(img.poses.clone(), old_lines as f64)),
            counted.clone(),
        );
        let s = t.elapsed().as_secs_f64();
        let old = old.unwrap();
        let casts = counted.1.load(Ordering::Relaxed);
        println!(
            "before (no knots, 3-D key lines), first {old_lines} lines: built in {s:.2} s, step {:?}, {} key lines, {casts} 3-D casts ({:.0} a line, {:.2} us each); {:.1} s for the whole image at that rate",
            old.key_step(),
            old.key_lines().unwrap_or(0),
            casts as f64 / old_lines as f64,
            1e6 * s / casts.max(1) as f64,
            s * lines as f64 / old_lines as f64
        );
    }

    // 3. the benchmark: per-line poses against the fixed pose, alternating rounds
    let record = RunDir::new(&run_dir).load_sensor(id).unwrap();
    let fixed = ImageMapping::new(&tunnelrecon_survey::mapping::sensor_of(id, &record)).unwrap();
    assert!(fixed.is_linear());
    let mut chunk = PointChunk::default();
    let px = lines as f64 * pixels as f64;
    let (mut rf, mut rk) = (Vec::new(), Vec::new());
    for _ in 0..env("ROUNDS", 3) {
        rf.push(px / fill_all(&fixed, lines, &mut chunk));
        rk.push(px / fill_all(&keyed, lines, &mut chunk));
    }
    let med = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let (f, k) = (med(&mut rf), med(&mut rk));
    let with_build = px / (px / k + build_s);
    println!(
        "bench: fixed pose {:.1} Mpx/s, per-line poses {:.1} Mpx/s: {:.0} % (with the key lines' casting: {:.1} Mpx/s, {:.0} %)",
        f / 1e6,
        k / 1e6,
        100.0 * k / f,
        with_build / 1e6,
        100.0 * with_build / f
    );
}
