//! The profile stage against the simulator's truth: a tunnel with known
//! a, b, phi and centre line, 4 mm noise and clutter (road, kerbs, cable
//! tray, lamps, a sign, 0.3 % outliers), at UTM coordinates, an oblique
//! azimuth and a slope.

// test helpers outside #[test] functions: a panic is a failed test
#![allow(clippy::unwrap_used, clippy::expect_used)]

use tunnelrecon_cloud::PointChunk;
use tunnelrecon_profile::{fit_profiles, AxisHint, MemorySource, ProfileError, ProfileParams};
use tunnelrecon_sim::{simulate_mls, MlsParams, TrueTunnel};

fn tunnel(azimuth_rad: f64, slope_rad: f64, length_m: f64) -> TrueTunnel {
    TrueTunnel {
        origin_world: [350_123.4, 4_800_456.7, 512.3],
        azimuth_rad,
        slope_rad,
        shape: tunnelrecon_sim::Shape::Ellipse { a_m: 5.113, b_m: 5.168 },
        phi_rad: 0.0,
        drift_m: 0.003,
        drift_wavelength_m: 37.0,
        length_m,
        road_y_m: -1.6,
    }
}

/// The cloud around the section chainages only (the profile reads nothing
/// else), at the paper's density, so the test stays fast.
fn cloud(t: &TrueTunnel, params: &ProfileParams, blocks: usize) -> PointChunk {
    let mut all = PointChunk::default();
    let mut add = |from: f64, to: f64, seed: u64| {
        let p = MlsParams { from_m: from, to_m: to, seed, ..Default::default() };
        simulate_mls(t, &p, |c, _| -> Result<(), ()> {
            all.extend_from(c);
            Ok(())
        })
        .unwrap();
    };
    // sparse full-length skeleton so the extent and the axis guess are right
    for k in 0..blocks {
        let start = k as f64 * params.block_length_m;
        for j in 0..params.sections_per_block {
            let c = start + j as f64 * 0.95 * params.block_length_m / (params.sections_per_block - 1) as f64;
            add((c - 0.3).max(0.0), (c + 0.3).min(t.length_m), 100 * k as u64 + j as u64);
            // and from the other end, for axes that the east-positive rule reverses
            let r = t.length_m - c;
            add((r - 0.3).max(0.0), (r + 0.3).min(t.length_m), 10_000 + 100 * k as u64 + j as u64);
        }
    }
    // the cloud must reach both ends exactly
    add(0.0, 0.02, 999);
    add(t.length_m - 0.02, t.length_m, 998);
    all
}

fn check(t: &TrueTunnel, params: &ProfileParams, blocks: usize) {
    let mut src = MemorySource(cloud(t, params, blocks));
    let r = fit_profiles(&mut src, params, &|_| {}).unwrap();
    assert_eq!(r.blocks.len(), blocks);
    assert_eq!(r.sections.len(), blocks * params.sections_per_block);
    let mut worst = [0.0f64; 4];
    for s in &r.sections {
        // the true section at the fitted centre's true chainage
        let (ax, _, _) = t.basis();
        let d = [
            s.center_world[0] - t.origin_world[0],
            s.center_world[1] - t.origin_world[1],
            s.center_world[2] - t.origin_world[2],
        ];
        let c_true = d[0] * ax[0] + d[1] * ax[1] + d[2] * ax[2];
        let truth = t.section(c_true);
        let centre_err = ((0..3).map(|k| (s.center_world[k] - truth.center_world[k]).powi(2)).sum::<f64>()).sqrt();
        worst[0] = worst[0].max((s.a_m - truth.a_m).abs());
        worst[1] = worst[1].max((s.b_m - truth.b_m).abs());
        worst[2] = worst[2].max(centre_err);
        let c_ours = 0.5 * (s.slice_from_m + s.slice_to_m);
        // chainage runs east-positive: reversed when the true axis heads west
        let c_expected = if ax[0] < 0.0 { t.length_m - c_true } else { c_true };
        worst[3] = worst[3].max((c_expected - c_ours).abs());
        assert!(s.n_inliers < s.n_points, "clutter must be rejected");
        assert!((s.rms_m - 0.004).abs() < 0.0008, "rms {} of the lining", s.rms_m);
        assert!(s.radial_error_pct < 0.2);
        assert!(s.phi_rad > -std::f64::consts::FRAC_PI_4 && s.phi_rad <= std::f64::consts::FRAC_PI_4);
    }
    assert!(worst[0] < 0.001, "a off by {} m", worst[0]);
    assert!(worst[1] < 0.001, "b off by {} m", worst[1]);
    assert!(worst[2] < 0.001, "centre off by {} m", worst[2]);
    // the chainage origin is the cloud's start
    assert!(worst[3] < 0.01, "chainage off by {} m", worst[3]);
    // the block frame's axis is the true axis
    let (ax, right, up) = t.basis();
    let flip = if ax[0] < 0.0 { -1.0 } else { 1.0 };
    let (ax, right) = (ax.map(|v| v * flip), right.map(|v| v * flip));
    for b in &r.blocks {
        let dot = |u: [f64; 3], v: [f64; 3]| u[0] * v[0] + u[1] * v[1] + u[2] * v[2];
        assert!(dot(b.frame.axis, ax) > (1e-4f64).cos(), "axis off");
        assert!(dot(b.frame.right, right) > (1e-4f64).cos());
        assert!(dot(b.frame.up, up) > (1e-4f64).cos());
    }
}

#[test]
fn recovers_a_b_and_centres_to_a_millimetre_with_clutter() {
    let p = ProfileParams::default();
    check(&tunnel(0.3, 0.0, 20.0), &p, 1);
}

#[test]
fn oblique_sloped_tunnel_at_utm_scale_gives_the_same_answers() {
    let p = ProfileParams::default();
    // azimuth 200 degrees (heading south-west), 2 % slope, two blocks
    check(&tunnel(200f64.to_radians(), 0.02f64.atan(), 40.0), &p, 2);
}

#[test]
fn axis_hint_fixes_chainage_zero_and_direction() {
    let t = tunnel(1.1, -0.01, 20.0);
    let mut params = ProfileParams::default();
    let start = t.to_world(0.0, 0.0, 0.0);
    let end = t.to_world(0.0, 20.0, 0.0);
    // a hint given from the far end reverses the chainage
    params.axis = Some(AxisHint { start, end });
    let mut src = MemorySource(cloud(&t, &params, 1));
    let r = fit_profiles(&mut src, &params, &|_| {}).unwrap();
    let s = &r.sections[2];
    let d = [s.center_world[0] - start[0], s.center_world[1] - start[1], s.center_world[2] - start[2]];
    let (ax, _, _) = t.basis();
    let c = d[0] * ax[0] + d[1] * ax[1] + d[2] * ax[2];
    assert!((c - 0.5 * (s.slice_from_m + s.slice_to_m)).abs() < 0.002, "{c} vs {}", s.chainage_m);
}

#[test]
fn a_slice_without_points_is_named() {
    let t = tunnel(0.3, 0.0, 20.0);
    let params = ProfileParams::default();
    let mut c = cloud(&t, &params, 1);
    // remove everything around chainage 7.6 (section 2)
    let (ax, _, _) = t.basis();
    let keep: Vec<bool> = (0..c.len())
        .map(|i| {
            let d = [c.x[i] - t.origin_world[0], c.y[i] - t.origin_world[1], c.z[i] - t.origin_world[2]];
            let ch = d[0] * ax[0] + d[1] * ax[1] + d[2] * ax[2];
            !(7.0..8.2).contains(&ch)
        })
        .collect();
    c.retain_mask(&keep);
    let err = fit_profiles(&mut MemorySource(c), &params, &|_| {}).unwrap_err();
    match &err {
        ProfileError::EmptySlice { block: 0, section: 2, .. } => {}
        other => panic!("wrong error: {other}"),
    }
    assert!(err.to_string().contains("section 2") && err.to_string().contains("7.600"), "{err}");
}

#[test]
fn collinear_slice_is_degenerate_not_a_panic() {
    // a "tunnel" that is a flat strip: every slice is a line
    let mut c = PointChunk::default();
    for i in 0..20_000 {
        let along = (i / 200) as f64 * 0.2;
        let across = (i % 200) as f64 * 0.02;
        c.push([350_000.0 + along, 4_800_000.0 + across, 500.0], 0);
    }
    let err = fit_profiles(&mut MemorySource(c), &ProfileParams::default(), &|_| {}).unwrap_err();
    assert!(
        matches!(err, ProfileError::Fit { .. } | ProfileError::EmptySlice { .. } | ProfileError::Axis { .. }),
        "{err}"
    );
}
