//! Benchmark of issue 15: the developed ortho of one image rendered, in one
//! run, (a) from a block image with today's fixed pose ([`render`], the
//! block images' ortho), (b) from the same camera with per-line poses of a
//! swaying vehicle ([`render_swept`]) through the approximate inverse
//! (`SweptInverse::DEFAULT`: exact on 16 px cells' nodes, bilinear between,
//! checked) and (c) through the exact inverse (one pose a pixel, the
//! reference). Same ortho (1 mm pixels, the sensor's whole arc, `LINES`
//! scan lines of 2 mm), same image, three rounds; prints pixels/s and the
//! ratios (goal: per-line poses at >= 70 % of the fixed pose's pixels/s).
//!
//! Run: `cargo bench -p tunnelrecon-recon --bench ortho_swept` (`LINES`,
//! default 4000: a 7.6 m x 3.8 m ortho, 28.7 M pixels; `EXACT=0` skips the
//! exact inverse, for profiling the other two; `CELL=8`, `32` another cell
//! size than the default 16 px, `TOLERANCE` another check).

// benchmark code: a panic is the right way to stop a benchmark on a broken setup
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::time::Instant;
use tunnelrecon_camera::trajectory::Mount;
use tunnelrecon_camera::{Direction, Intrinsics, SensorPose};
use tunnelrecon_geometry::{BlockFrame, Ellipse};
use tunnelrecon_raster::BitDepth;
use tunnelrecon_recon::ortho::{render, OrthoParams};
use tunnelrecon_recon::ortho_swept::{demo_texture, render_swept, PrismAsSwept, SweptInverse, SweptView};
use tunnelrecon_recon::stitch::Assignment;
use tunnelrecon_recon::{ImageMapping, Sensor};

fn main() {
    let lines: u32 = std::env::var("LINES").ok().and_then(|v| v.parse().ok()).unwrap_or(4000);
    let sensor = Sensor {
        image: "bench".into(),
        camera: Intrinsics { k1: 0.01, ..Intrinsics::pinhole(768, 56.0, 35.0, Direction::Ccw) },
        pose: SensorPose { x_s_m: -1.5, y_s_m: 1.0, theta_rad: 159f64.to_radians() },
        chainage_start_m: 3.0,
        line_step_m: 0.002,
        profile: Ellipse::new(0.02, -0.01, 5.113, 5.168, -0.001).expect("ellipse").into(),
        frame: BlockFrame::new([350_100.0, 4_800_200.0, 512.0], [0.8, 0.6, 0.02], 0.0).expect("frame"),
    };
    // the same camera on a vehicle: the body 1 m below the axis, the camera 0.5 m ahead of it
    let mount = Mount { lever_arm_m: [0.5, 1.5, 2.0], boresight_deg: [159.0, 0.3, -0.3] };
    let poses = tunnelrecon_recon::mapping::demo_trajectory_poses(&sensor.frame, 2.5, lines, 0.002, mount);
    let lining = PrismAsSwept(sensor.surface());
    // a textured image (LINES columns of 768 samples)
    let raster = demo_texture(lines, 768, 1.0);
    // the ortho: the sensor's arcs, the lines' chainage less 0.2 m at each end
    let map = ImageMapping::new(&sensor).expect("mapping");
    let arcs = map.arc_m.iter().fold([f64::INFINITY, f64::NEG_INFINITY], |r, &a| [r[0].min(a), r[1].max(a)]);
    let chainage = [3.2, 3.0 + 0.002 * lines as f64 - 0.2];
    let p = OrthoParams::of_extent(0.001, chainage, arcs, BitDepth::U16).expect("extent");
    let asg = Assignment { intervals: vec![(arcs[0], arcs[1], 0)], seams: Vec::new() };
    let pixels = p.width as f64 * p.height as f64;
    println!("ortho {} x {} px at 1 mm ({:.1} M pixels) of a 768 x {lines} image", p.width, p.height, pixels / 1e6);
    let dir = std::env::temp_dir().join(format!("tunnelrecon-bench-ortho-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let guess = |c: f64| if c > 2.0 && c < 4.0 + 0.002 * lines as f64 { (c - 3.0) / 0.002 } else { f64::NAN };
    let view = SweptView { camera: &sensor.camera, poses: &poses, lines, line_guess: &guess, raster: &raster };
    let views = [view];
    let swept = |mode: SweptInverse| {
        let t = Instant::now();
        let (r, rep) = render_swept(&dir.join("swept.tif"), &views, &lining, &asg, &p, mode, &|_, _| {}).unwrap();
        (t.elapsed().as_secs_f64(), r.covered_fraction, rep.cells)
    };
    let approx = match (std::env::var("CELL").ok(), std::env::var("TOLERANCE").ok()) {
        (None, None) => SweptInverse::DEFAULT,
        (c, t) => SweptInverse::Approximate {
            cell_px: c.map_or(16, |c| c.parse().expect("CELL: a number of pixels")),
            tolerance: t.map_or(0.025, |t| t.parse().expect("TOLERANCE: px / lines")),
        },
    };
    println!("approximate inverse: {approx:?}");
    let mut ratios = Vec::new();
    for round in 0..3 {
        let t = Instant::now();
        let fixed = render(&dir.join("fixed.tif"), &[&sensor], &asg, &p, &|_| Ok(raster.clone()), &|_, _| {}).unwrap();
        let t_fixed = t.elapsed().as_secs_f64();
        let (t_fast, cov_fast, cells) = swept(approx);
        let (t_exact, cov_exact, _) = if std::env::var("EXACT").is_ok_and(|v| v == "0") {
            (f64::NAN, f64::NAN, cells)
        } else {
            swept(SweptInverse::Exact)
        };
        ratios.push((t_fixed / t_fast, t_fixed / t_exact));
        println!(
            "  round {round}: fixed pose {:.1} M px/s (covered {:.3}); per-line poses, approximate {:.1} M px/s = {:.0} % (covered {:.3}; cells {} interpolated, {} exact, {} empty), exact {:.1} M px/s = {:.0} % (covered {:.3})",
            pixels / t_fixed / 1e6,
            fixed.covered_fraction,
            pixels / t_fast / 1e6,
            100.0 * t_fixed / t_fast,
            cov_fast,
            cells.interpolated,
            cells.exact,
            cells.empty,
            pixels / t_exact / 1e6,
            100.0 * t_fixed / t_exact,
            cov_exact
        );
    }
    std::fs::remove_dir_all(&dir).expect("clean up");
    ratios.sort_by(|a, b| a.0.total_cmp(&b.0));
    println!(
        "per-line poses / fixed pose: approximate median {:.0} % (goal >= 70 %), exact {:.0} %",
        100.0 * ratios[1].0,
        100.0 * ratios[1].1
    );
}
