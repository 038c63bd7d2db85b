//! The profile-scanner cloud and the clutter against the truth: whole
//! millimetres in the written file, profiles 0.5 m apart with 4000-4800
//! points, lining points 3 mm (the range noise) from the true surface even
//! with a tilted profile plane over a lay-by taper, catenary wires and
//! cables inside the lining, terrain beyond the portal outside it.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use tunnelrecon_cloud::read_all;
use tunnelrecon_sim::clutter::{terrain, Clutter, CABLE_GAP_M, CABLE_RADIUS_M, GROUND_HALF_WIDTH_M};
use tunnelrecon_sim::profile_scan::{simulate_profiles, ProfileScanParams};
use tunnelrecon_sim::survey::{write_clouds, Scanner};
use tunnelrecon_sim::{simulate_mls, Lining, MlsParams, PointKind, Preset, Scenario, TrueTunnel};

const ALL: Clutter = Clutter { catenary: true, cables: true, lamps: true, portal_m: Some(34.0) };

fn profiles(t: &TrueTunnel, p: &ProfileScanParams) -> Vec<([f64; 3], PointKind, u64)> {
    let mut v = Vec::new();
    let mut k = 0;
    simulate_profiles(t, p, |c, kinds| -> Result<(), ()> {
        for i in 0..c.len() {
            v.push(([c.x[i], c.y[i], c.z[i]], kinds[i], k));
        }
        k += 1;
        Ok(())
    })
    .unwrap();
    v
}

fn rms(v: &[f64]) -> f64 {
    (v.iter().map(|d| d * d).sum::<f64>() / v.len() as f64).sqrt()
}

#[test]
fn the_profile_scanner_file_holds_whole_millimetres_in_profiles_half_a_metre_apart() {
    let s = Scenario::preset(Preset::Small, Lining::Masonry, 2)
        .with_scanner(Scanner::Profile { spacing_m: 0.5, tilt_rad: 0.0 })
        .with_clutter(ALL);
    let dir = tempfile::tempdir().unwrap();
    let (files, n) = write_clouds(&s, dir.path(), &|_| {}).unwrap();
    assert_eq!(files.len(), 2);
    let mut chainages: Vec<f64> = Vec::new();
    let mut total = 0;
    for f in &files {
        let c = read_all(&dir.path().join(f)).unwrap();
        total += c.len();
        for i in 0..c.len() {
            for v in [c.x[i], c.y[i], c.z[i]] {
                let mm = v * 1000.0;
                assert!((mm - mm.round()).abs() < 1e-4, "{v} is not whole millimetres");
            }
            chainages.push(s.tunnel.to_section([c.x[i], c.y[i], c.z[i]])[1]);
        }
    }
    assert_eq!(total as u64, n);
    // group by profile: the planar profiles sit at 0.25 + 0.5 k m (within the mm rounding)
    let mut counts = std::collections::BTreeMap::new();
    for c in chainages {
        let k = ((c - 0.25) / 0.5).round();
        assert!((c - (0.25 + 0.5 * k)).abs() < 0.002, "a point at chainage {c} is off its profile");
        *counts.entry(k as i64).or_insert(0usize) += 1;
    }
    assert_eq!(counts.len(), 80, "profiles every 0.5 m over 40 m");
    for (k, n) in &counts {
        let c = 0.25 + 0.5 * *k as f64;
        if c < 34.0 {
            assert!((4000..=4800).contains(n), "profile at {c} m: {n} points");
        } else {
            // beyond the portal the rays to the sky find nothing
            assert!(*n < 4000 && *n > 500, "profile at {c} m beyond the portal: {n} points");
        }
    }
}

#[test]
fn profile_points_lie_on_the_truth_within_the_range_noise_even_tilted_over_the_layby() {
    let t = Scenario::preset(Preset::Small, Lining::Masonry, 2).tunnel;
    for tilt in [0.0, 0.03] {
        // over the lay-by's taper the wall moves 1 m in 2 m of chainage
        let p =
            ProfileScanParams { from_m: 21.0, to_m: 25.0, tilt_rad: tilt, ..ProfileScanParams::for_road(t.road_y_m) };
        let pts = profiles(&t, &p);
        let d: Vec<f64> =
            pts.iter().filter(|p| p.1 == PointKind::Lining).map(|p| t.distance_to_lining_m(p.0)).collect();
        let r = rms(&d);
        eprintln!("tilt {tilt}: {} lining points, {:.2} mm rms from the true surface", d.len(), r * 1e3);
        assert!((r - 0.003).abs() < 0.0003, "tilt {tilt}: rms {r}");
        // the road is hit too, at road level
        let road: Vec<f64> =
            pts.iter().filter(|p| p.1 == PointKind::Road).map(|p| t.to_section(p.0)[2] - t.road_y_m).collect();
        assert!(road.len() > 200 && rms(&road) < 0.006, "{} road points, rms {}", road.len(), rms(&road));
    }
}

#[test]
fn catenary_and_cables_are_inside_the_lining_and_the_terrain_outside() {
    let t = Scenario::preset(Preset::Small, Lining::Masonry, 2).tunnel;
    let p = ProfileScanParams { from_m: 30.0, to_m: 40.0, clutter: ALL, ..ProfileScanParams::for_road(t.road_y_m) };
    let mut mls = Vec::new();
    let mp = MlsParams {
        from_m: 30.0,
        to_m: 40.0,
        line_spacing_m: 0.1,
        point_spacing_m: 0.02,
        extra: ALL,
        ..Default::default()
    };
    simulate_mls(&t, &mp, |c, kinds| -> Result<(), ()> {
        for i in 0..c.len() {
            mls.push(([c.x[i], c.y[i], c.z[i]], kinds[i], 0));
        }
        Ok(())
    })
    .unwrap();
    for (name, pts) in [("profile", profiles(&t, &p)), ("mls", mls)] {
        let mut n = [0usize; 4];
        for (w, kind, _) in &pts {
            let [x, c, y] = t.to_section(*w);
            let d = t.distance_to_lining_m(*w);
            match kind {
                PointKind::Catenary => {
                    assert!(c < 34.0 && d < -0.5, "{name}: a wire point {d} m from the lining at {c}");
                    n[0] += 1;
                }
                PointKind::Cable => {
                    // 3 cm off the wall, 8 cm thick, with 4 sigma of the range noise
                    let gap = 2.0 * CABLE_RADIUS_M + CABLE_GAP_M;
                    assert!(d < -CABLE_GAP_M + 0.012 && d > -gap - 0.012, "{name}: cable point {d} m at {c}");
                    n[1] += 1;
                }
                PointKind::Terrain => {
                    assert!(c >= 34.0, "{name}: terrain at {c}");
                    // on the ground within 5 sigma of the noise (MLS 4 mm); what rises above the road is outside the lining
                    let (off, _) = terrain(&t).nearest([x, y]);
                    assert!(off < 0.02, "{name}: terrain point {off} m off the ground at x {x}");
                    if y > t.road_y_m + 0.05 {
                        assert!(x.abs() > GROUND_HALF_WIDTH_M && d > 0.5, "{name}: slope point {d} m at x {x}");
                    }
                    n[2] += 1;
                }
                PointKind::Lining => {
                    assert!(c < 34.0, "{name}: lining beyond the portal at {c}");
                    n[3] += 1;
                }
                _ => {}
            }
        }
        eprintln!("{name}: catenary {}, cables {}, terrain {}, lining {}", n[0], n[1], n[2], n[3]);
        // the messenger hides behind the contact wire from a head on the centre line
        assert!(n.iter().all(|&k| k > 10), "{name}: {n:?}");
    }
}

#[test]
fn truth_json_states_the_design_its_placement_and_break_areas_and_the_scanner() {
    use tunnelrecon_sim::survey::DESIGN;
    use tunnelrecon_sim::{simulate, Truth};
    let s = Scenario::preset(Preset::Small, Lining::Design, 3)
        .with_lines(200)
        .with_scanner(Scanner::Profile { spacing_m: 1.0, tilt_rad: 0.01 })
        .with_clutter(Clutter { catenary: true, ..Clutter::default() });
    let dir = tempfile::tempdir().unwrap();
    simulate(&s, dir.path(), &|_| {}).unwrap();
    let text = std::fs::read_to_string(dir.path().join("truth/truth.json")).unwrap();
    let truth: Truth = serde_json::from_str(&text).unwrap();
    // (serde_json reads the last digit of a float back within an ulp: compare the shape)
    assert_eq!(truth.tunnel.shape, s.tunnel.shape);
    let l = truth.lining.expect("the lining key");
    assert_eq!(l.kind, "design");
    assert_eq!(l.scanner.mode, "profile");
    assert_eq!(l.scanner.profile_spacing_m, Some(1.0));
    assert!(l.scanner.integer_mm && l.clutter.catenary && !l.clutter.cables);
    let d = l.design.expect("the design");
    let (over, under) = DESIGN.break_areas_m2().unwrap();
    assert_eq!((d.over_break_area_m2, d.under_break_area_m2), (over, under));
    assert_eq!(d.placement_m, [0.012, -0.008]);
    // the check pixels lie on the true lining
    for p in &truth.check_pixels {
        assert!(truth.tunnel.distance_to_lining_m(p.world).abs() < 1e-6);
    }
    // the paper's survey keeps its truth without the key
    let plain = Scenario::preset(Preset::Small, Lining::Ellipse, 3).with_lines(200);
    let dir = tempfile::tempdir().unwrap();
    simulate(&plain, dir.path(), &|_| {}).unwrap();
    let text = std::fs::read_to_string(dir.path().join("truth/truth.json")).unwrap();
    assert!(!text.contains("\"lining\""));
}
