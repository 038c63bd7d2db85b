//! The measured model's curves (`measured_lining`) against the simulator's
//! truth: on a profile-scanner cloud (planar profiles every 0.5 m, whole
//! millimetres) the curves sit on the profiles and on the true lining; on a
//! dense cloud with a hole along the tunnel the curves there are reported
//! with their reason and the others stand.

// test helpers outside #[test] functions: a panic is a failed test
#![allow(clippy::unwrap_used, clippy::expect_used)]

use tunnelrecon_cloud::PointChunk;
use tunnelrecon_geometry::stats::percentile;
use tunnelrecon_geometry::BlockFrame;
use tunnelrecon_profile::{fit_profiles, measured_lining, MeasuredLining, MeasuredParams, MemorySource, ProfileParams};
use tunnelrecon_sim::profile_scan::{simulate_profiles, ProfileScanParams};
use tunnelrecon_sim::{simulate_mls, MlsParams, TrueTunnel};

fn tunnel() -> TrueTunnel {
    TrueTunnel {
        origin_world: [350_123.4, 4_800_456.7, 512.3],
        azimuth_rad: 0.7,
        slope_rad: 0.004,
        shape: tunnelrecon_sim::Shape::Ellipse { a_m: 5.113, b_m: 5.168 },
        phi_rad: 0.0,
        drift_m: 0.0,
        drift_wavelength_m: 37.0,
        length_m: 20.0,
        road_y_m: -1.6,
        curve: None,
    }
}

fn measured(chunk: PointChunk) -> MeasuredLining {
    let mut src = MemorySource(chunk);
    let r = fit_profiles(&mut src, &ProfileParams::default(), &|_| {}).unwrap();
    measured_lining(&mut src, &r.blocks, &MeasuredParams::default()).unwrap()
}

/// |distance| of every curve vertex from the true lining (m).
fn errors(t: &TrueTunnel, m: &MeasuredLining) -> Vec<f64> {
    let mut d = Vec::new();
    for c in &m.lining {
        let f = BlockFrame::from(&m.blocks.iter().find(|b| b.block == c.block).unwrap().frame);
        d.extend(
            c.points_m.iter().map(|q| t.distance_to_lining_m(f.world_from_block([q[0], c.chainage_m, q[1]])).abs()),
        );
    }
    d
}

#[test]
fn on_a_profile_scanner_cloud_the_curves_sit_on_the_profiles_and_on_the_lining() {
    let t = tunnel();
    let mut all = PointChunk::default();
    // profiles at 0.35 + 0.5 k m; a few dense points at the start put chainage 0 there
    let p = ProfileScanParams { from_m: 0.1, ..ProfileScanParams::for_road(t.road_y_m) };
    simulate_profiles(&t, &p, |c, _| -> Result<(), ()> {
        all.extend_from(c);
        Ok(())
    })
    .unwrap();
    let start = MlsParams { from_m: 0.0, to_m: 0.02, seed: 5, ..Default::default() };
    simulate_mls(&t, &start, |c, _| -> Result<(), ()> {
        all.extend_from(c);
        Ok(())
    })
    .unwrap();
    let m = measured(all);
    assert!(m.lining.len() >= 38, "{} curves, failed {:?}", m.lining.len(), m.failed);
    // the dense 2 cm at the start is a slab of its own (a curve at ~0.01 m)
    for c in m.lining.iter().filter(|c| c.chainage_m > 0.05) {
        // each curve is one profile, whole: at 0.35 + 0.5 k of the true chainage
        let k = ((c.chainage_m - 0.35) / 0.5).round();
        assert!((c.chainage_m - (0.35 + 0.5 * k)).abs() < 0.01, "a curve at {:.3} m", c.chainage_m);
        assert!(c.n_points > 2000, "{} points", c.n_points);
    }
    let mut ch: Vec<f64> = m.lining.iter().map(|c| c.chainage_m).collect();
    ch.dedup_by(|a, b| (*a - *b).abs() < 0.1);
    assert_eq!(ch.len(), m.lining.len(), "one curve per profile");
    let d = errors(&t, &m);
    let (med, p95) = (percentile(&d, 50.0).unwrap(), percentile(&d, 95.0).unwrap());
    println!(
        "profile scanner: {} curves, {} vertices, median {:.2} mm, p95 {:.2} mm",
        m.lining.len(),
        d.len(),
        med * 1e3,
        p95 * 1e3
    );
    assert!(med < 0.003 && p95 < 0.008, "median {:.2} mm, p95 {:.2} mm", med * 1e3, p95 * 1e3);
}

#[test]
fn a_hole_along_the_tunnel_is_reported_curve_by_curve_and_the_rest_stands() {
    let t = tunnel();
    let mut all = PointChunk::default();
    for (from, to, seed) in [(0.0, 9.6, 1), (10.9, 20.0, 2)] {
        let p = MlsParams { from_m: from, to_m: to, seed, ..Default::default() };
        simulate_mls(&t, &p, |c, _| -> Result<(), ()> {
            all.extend_from(c);
            Ok(())
        })
        .unwrap();
    }
    let m = measured(all);
    let failed: Vec<f64> = m.failed.iter().map(|f| f.chainage_m).collect();
    assert!(
        failed.iter().any(|c| (c - 10.0).abs() < 1e-9) && failed.iter().any(|c| (c - 10.5).abs() < 1e-9),
        "{failed:?}"
    );
    assert!(m.failed.iter().all(|f| !f.reason.is_empty()));
    assert!(m.lining.iter().all(|c| !(9.7..10.8).contains(&c.chainage_m)));
    assert!(m.lining.len() >= 36, "{} curves", m.lining.len());
    let d = errors(&t, &m);
    let med = percentile(&d, 50.0).unwrap();
    println!("dense cloud with a hole: {} curves, failed {failed:?}, median {:.2} mm", m.lining.len(), med * 1e3);
    assert!(med < 0.003, "median {:.2} mm", med * 1e3);
}
