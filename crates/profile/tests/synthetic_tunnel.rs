//! The profile stage against the simulator's truth: a tunnel with known
//! a, b, phi and centre line, 4 mm noise and clutter (road, kerbs, cable
//! tray, lamps, a sign, 0.3 % outliers), at UTM coordinates, an oblique
//! azimuth and a slope.

// test helpers outside #[test] functions: a panic is a failed test
#![allow(clippy::unwrap_used, clippy::expect_used)]

use tunnelrecon_cloud::PointChunk;
use tunnelrecon_profile::{fit_profiles, AxisHint, FileSource, MemorySource, ProfileError, ProfileParams};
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
        curve: None,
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

/// |a - a_true|, |b - b_true| and the centre's distance from the true
/// centre (m), the truth taken at the fitted centre's true chainage.
fn off_truth(t: &TrueTunnel, s: &tunnelrecon_profile::SectionFit) -> [f64; 3] {
    let (ax, _, _) = t.basis();
    let d: Vec<f64> = (0..3).map(|k| s.center_world[k] - t.origin_world[k]).collect();
    let truth = t.section(d[0] * ax[0] + d[1] * ax[1] + d[2] * ax[2]);
    let centre = (0..3).map(|k| (s.center_world[k] - truth.center_world[k]).powi(2)).sum::<f64>().sqrt();
    [(s.a_m - truth.a_m).abs(), (s.b_m - truth.b_m).abs(), centre]
}

/// The true chainage of every point of `c` along `t`'s axis.
fn true_chainages(t: &TrueTunnel, c: &PointChunk) -> Vec<f64> {
    let (ax, _, _) = t.basis();
    (0..c.len())
        .map(|i| {
            let d = [c.x[i] - t.origin_world[0], c.y[i] - t.origin_world[1], c.z[i] - t.origin_world[2]];
            d[0] * ax[0] + d[1] * ax[1] + d[2] * ax[2]
        })
        .collect()
}

#[test]
fn a_slice_without_points_moves_to_the_nearest_data_and_says_so() {
    let t = tunnel(0.3, 0.0, 20.0);
    let params = ProfileParams::default();
    let mut c = cloud(&t, &params, 1);
    // remove everything around chainage 7.6 (section 2): the nearest data
    // are 0.6 m away, within half the section spacing (1.9 m)
    let keep: Vec<bool> = true_chainages(&t, &c).iter().map(|ch| !(7.0..8.2).contains(ch)).collect();
    c.retain_mask(&keep);
    let r = fit_profiles(&mut MemorySource(c), &params, &|_| {}).unwrap();
    assert!(r.failed_sections.is_empty(), "{:?}", r.failed_sections);
    let s = &r.sections[2];
    assert_eq!(s.nominal_chainage_m, Some(7.6));
    assert!((7.6 - s.chainage_m).abs() >= 0.6 - 0.06 && (s.chainage_m - 7.6).abs() <= 1.9, "{}", s.chainage_m);
    let off = off_truth(&t, s);
    assert!(off.iter().all(|e| *e < 0.001), "a, b, centre off by {off:?} m");
    // the other sections stay where the paper puts them
    assert!(r.sections.iter().filter(|s| s.section != 2).all(|s| s.nominal_chainage_m.is_none()));
}

#[test]
fn a_section_that_cannot_be_fitted_is_reported_and_skipped() {
    let t = tunnel(0.3, 0.0, 20.0);
    let params = ProfileParams::default();
    let c = cloud(&t, &params, 1);
    let ch = true_chainages(&t, &c);
    // section 2 (7.6 m): 20 points in its slice and nothing else within
    // the search radius; section 4 (15.2 m): its slice replaced by a flat
    // strip of 3000 points, which no ellipse fits
    let mut thin = PointChunk::default();
    let mut kept_in_slice = 0;
    for (i, &x) in ch.iter().enumerate() {
        let in_slice_2 = (7.56..7.64).contains(&x);
        if (5.6..9.6).contains(&x) && !(in_slice_2 && kept_in_slice < 20) {
            continue;
        }
        if (15.14..15.26).contains(&x) {
            continue;
        }
        kept_in_slice += usize::from(in_slice_2);
        thin.push(c.point(i), 0);
    }
    for k in 0..3000 {
        let (along, across) = (15.15 + (k / 100) as f64 * 0.1 / 30.0, -4.0 + (k % 100) as f64 * 0.08);
        thin.push(t.to_world(across, along, -1.0), 0);
    }
    let r = fit_profiles(&mut MemorySource(thin), &params, &|_| {}).unwrap();
    let failed: Vec<(usize, usize, f64)> =
        r.failed_sections.iter().map(|f| (f.block, f.section, f.chainage_m)).collect();
    assert_eq!(failed, vec![(0, 2, 7.6), (0, 4, 15.2)], "{:?}", r.failed_sections);
    let reason = &r.failed_sections[0].reason;
    assert!(reason.starts_with("block 0, section 2 (chainage 7.600 m): the slice holds 20 points"), "{reason}");
    let reason = &r.failed_sections[1].reason;
    assert!(reason.contains("block 0, section 4") && reason.contains("the ellipse fit failed"), "{reason}");
    // the block and the axis from the four sections that remain
    assert_eq!(r.sections.iter().map(|s| s.section).collect::<Vec<_>>(), vec![0, 1, 3, 5]);
    assert_eq!(r.blocks.len(), 1);
    assert_eq!(r.blocks[0].n_sections, 4);
    assert!(r.failed_blocks.is_empty());
    for s in &r.sections {
        let off = off_truth(&t, s);
        assert!(off.iter().all(|e| *e < 0.001), "section {}: a, b, centre off by {off:?} m", s.section);
    }
}

#[test]
fn collinear_slice_is_degenerate_not_a_panic() {
    // a "tunnel" that is a flat strip: every slice is a line, no section
    // is usable, and that is the one error, naming the block
    let mut c = PointChunk::default();
    for i in 0..20_000 {
        let along = (i / 200) as f64 * 0.2;
        let across = (i % 200) as f64 * 0.02;
        c.push([350_000.0 + along, 4_800_000.0 + across, 500.0], 0);
    }
    let err = fit_profiles(&mut MemorySource(c), &ProfileParams::default(), &|_| {}).unwrap_err();
    assert!(matches!(err, ProfileError::NoUsableSection { .. } | ProfileError::Axis { .. }), "{err}");
    assert!(err.to_string().starts_with("no usable section in block 0 (6 sections tried)"), "{err}");
}

/// A profile-scanner cloud of `t`: one planar profile every 0.5 m from
/// chainage 0 to 19.5 m, each 4000 lining points and 400 road points, 3 mm
/// noise, integer-millimetre world coordinates.
fn profile_scanner(t: &TrueTunnel) -> PointChunk {
    let mut c = PointChunk::default();
    let mm = |v: f64| (v * 1e3).round() / 1e3;
    for k in 0..40 {
        let ch = 0.5 * k as f64;
        for i in 0..4400u64 {
            // deterministic noise in [-3, 3] mm
            let noise = ((i.wrapping_mul(2_654_435_761) ^ k) % 6001) as f64 * 1e-6 - 0.003;
            let (q, n) = if i < 4000 {
                let ang = -0.3 + (i as f64 + 0.5) * (std::f64::consts::PI + 0.6) / 4000.0;
                t.lining_point(ch, ang)
            } else {
                ([-3.5 + (i - 4000) as f64 * 7.0 / 400.0, t.road_y_m], [0.0, 1.0])
            };
            let w = t.to_world(q[0] + noise * n[0], ch, q[1] + noise * n[1]);
            c.push([mm(w[0]), mm(w[1]), mm(w[2])], 0);
        }
    }
    c
}

#[test]
fn on_a_profile_scanner_cloud_every_section_lands_on_a_profile() {
    let t = tunnel(0.3, 0.0, 20.0);
    let params = ProfileParams::default();
    let r = fit_profiles(&mut MemorySource(profile_scanner(&t)), &params, &|_| {}).unwrap();
    assert!(r.failed_sections.is_empty(), "{:?}", r.failed_sections);
    assert_eq!(r.sections.len(), 6);
    let mut moved = Vec::new();
    for s in &r.sections {
        // chainage 0 is the first profile: the profiles lie at multiples of 0.5 m
        let off = (s.chainage_m / 0.5 - (s.chainage_m / 0.5).round()).abs() * 0.5;
        assert!(off < 0.003, "section {} at {:.4} m is {:.1} mm off a profile", s.section, s.chainage_m, off * 1e3);
        assert!(s.n_points >= 4000, "the whole profile: {}", s.n_points);
        let off = off_truth(&t, s);
        assert!(off.iter().all(|e| *e < 0.001), "section {}: a, b, centre off by {off:?} m", s.section);
        if let Some(n) = s.nominal_chainage_m {
            assert!((n - s.chainage_m).abs() <= 0.25 + 0.003, "moved {n} -> {}", s.chainage_m);
            moved.push(n);
        }
    }
    // 0 and 19.0 lie on profiles; 3.8, 7.6, 11.4, 15.2 lie between them
    assert_eq!(moved.len(), 4, "{moved:?}");
    assert!(moved.iter().zip([3.8, 7.6, 11.4, 15.2]).all(|(m, n)| (m - n).abs() < 1e-9), "{moved:?}");
}

/// `c` written as an XYZ file in the temporary folder, each coordinate through `round`.
fn xyz_file(name: &str, c: &PointChunk, round: impl Fn(f64) -> f64) -> std::path::PathBuf {
    use std::fmt::Write;
    let path = std::env::temp_dir().join(format!("tr-profile-{}-{name}", std::process::id()));
    let mut s = String::with_capacity(c.len() * 40);
    for i in 0..c.len() {
        let p = c.point(i).map(&round);
        let _ = writeln!(s, "{} {} {}", p[0], p[1], p[2]);
    }
    std::fs::write(&path, s).unwrap();
    path
}

#[test]
fn single_precision_at_local_coordinates_warns_and_integer_millimetres_do_not() {
    let params = ProfileParams::default();
    // f32 at E 40 000, N 45 000 (3.9 mm steps): the fit copes, a warning per axis names the file
    let t = TrueTunnel { origin_world: [40_000.0, 45_000.0, 100.0], ..tunnel(0.3, 0.0, 20.0) };
    let f = xyz_file("local-f32.xyz", &cloud(&t, &params, 1), |v| f64::from(v as f32));
    let r = fit_profiles(&mut FileSource::new(vec![f.clone()]).unwrap(), &params, &|_| {}).unwrap();
    std::fs::remove_file(&f).ok();
    assert_eq!(r.warnings.len(), 2, "{:?}", r.warnings);
    let name = f.display().to_string();
    assert!(r.warnings[0].starts_with(&format!("{name}: the x coordinates step by 3.9 mm")), "{:?}", r.warnings);
    assert!(r.warnings[1].starts_with(&format!("{name}: the y coordinates step by 3.9 mm")), "{:?}", r.warnings);
    assert!(r.sections.iter().all(|s| off_truth(&t, s).iter().all(|e| *e < 0.002)));
    // integer millimetres at UTM: no warning
    let t = tunnel(0.3, 0.0, 20.0);
    let f = xyz_file("mm.xyz", &cloud(&t, &params, 1), |v| (v * 1e3).round() / 1e3);
    let r = fit_profiles(&mut FileSource::new(vec![f.clone()]).unwrap(), &params, &|_| {}).unwrap();
    std::fs::remove_file(&f).ok();
    assert!(r.warnings.is_empty(), "{:?}", r.warnings);
    assert_eq!(r.sections.len(), 6);
}

#[test]
fn single_precision_at_map_coordinates_is_one_error_before_any_fit() {
    let params = ProfileParams::default();
    let t = TrueTunnel { origin_world: [351_000.0, 4_812_000.0, 512.3], ..tunnel(0.3, 0.0, 20.0) };
    let f = xyz_file("map-f32.xyz", &cloud(&t, &params, 1), |v| f64::from(v as f32));
    let err = fit_profiles(&mut FileSource::new(vec![f.clone()]).unwrap(), &params, &|_| {}).unwrap_err();
    std::fs::remove_file(&f).ok();
    assert!(matches!(err, ProfileError::Precision { axis: 'x', .. }), "{err}");
    let msg = err.to_string();
    assert!(
        msg.starts_with(&format!("{}: the x coordinates step by 31.2 mm (values up to 3510", f.display())),
        "{msg}"
    );
    assert!(
        msg.ends_with("m): they are stored in single precision, too coarse to fit a lining (steps above 10 mm are refused); re-export in double precision or with a local offset"),
        "{msg}"
    );
}

#[test]
fn a_block_without_a_usable_section_is_reported_and_the_others_stand() {
    let t = tunnel(0.3, 0.0, 40.0);
    let params = ProfileParams::default();
    let c = cloud(&t, &params, 2);
    // block 1 (20-40 m) holds only a flat road strip: every slice is a line
    let mut one = PointChunk::default();
    for (i, ch) in true_chainages(&t, &c).iter().enumerate() {
        if *ch < 19.99 {
            one.push(c.point(i), 0);
        }
    }
    for k in 0..200_000 {
        let (along, across) = (20.0 + (k / 200) as f64 * 0.02, -4.0 + (k % 200) as f64 * 0.04);
        one.push(t.to_world(across, along, -1.6), 0);
    }
    let r = fit_profiles(&mut MemorySource(one), &params, &|_| {}).unwrap();
    assert_eq!(r.blocks.iter().map(|b| b.block).collect::<Vec<_>>(), vec![0]);
    assert_eq!(r.sections.len(), 6);
    assert!(r.sections.iter().all(|s| off_truth(&t, s).iter().all(|e| *e < 0.001)));
    assert_eq!(r.failed_sections.len(), 6);
    assert!(r.failed_sections.iter().all(|f| f.block == 1 && f.reason.contains("the ellipse fit failed")));
    assert_eq!(r.failed_blocks.len(), 1, "{:?}", r.failed_blocks);
    let b = &r.failed_blocks[0];
    assert_eq!((b.block, b.chainage_start_m), (1, 20.0));
    assert_eq!(b.reason, r.failed_sections[0].reason);
}
