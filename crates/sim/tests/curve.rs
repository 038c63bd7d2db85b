//! The curved twin (`--preset curve`, `curve-small`): its section
//! coordinates round-trip, its MLS lining lies on the true lining swept
//! along the curve (normal sections), its truth centre line is sampled by
//! 3-D arc length, and the rest of the survey is the small preset's.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use tunnelrecon_sim::survey::write_survey::centre_line;
use tunnelrecon_sim::survey::{CURVE, CURVE_GRADE_AT_START};
use tunnelrecon_sim::{simulate_mls, Lining, MlsParams, PointKind, Preset, Scenario};

#[test]
fn section_coordinates_round_trip_on_the_curve() {
    let t = Scenario::preset(Preset::Curve, Lining::Ellipse, 3).tunnel;
    assert_eq!(t.curve, Some(CURVE));
    assert!((t.slope_rad.tan() - CURVE_GRADE_AT_START).abs() < 1e-15);
    let mut worst = 0.0f64;
    for i in 0..=40 {
        let c = i as f64 * 5.0;
        for (x, y) in [(0.0, 0.0), (6.0, 1.0), (-6.0, -2.0), (2.5, 5.5), (-5.2, 0.0)] {
            let [x2, c2, y2] = t.to_section(t.to_world(x, c, y));
            worst = worst.max((x2 - x).abs()).max((c2 - c).abs()).max((y2 - y).abs());
        }
    }
    // (UTM-sized coordinates: 1e-9 m is their floating-point step)
    assert!(worst < 1e-8, "round trip off by {worst} m");
    // a left-hand curve of R = 300 m: after 200 m the heading has turned 200 / 300 rad (in plan)
    let (a0, _, _) = t.basis();
    let (_, a1, _, _) = t.frame_at(200.0);
    let turn = (a0[0] * a1[1] - a0[1] * a1[0]).atan2(a0[0] * a1[0] + a0[1] * a1[1]);
    // the 3-D chainage is a little longer than the plan arc (grade up to 2 %)
    assert!((turn - 200.0 / 300.0).abs() < 1e-3, "turned {turn} rad");
    // a crest: +2 % at the start, -2 % at the end (200 m / 5000 m = 4 %)
    assert!((a1[2] / a1[0].hypot(a1[1]) - -0.02).abs() < 2e-4, "end grade {}", a1[2] / a1[0].hypot(a1[1]));
}

#[test]
fn the_truth_centre_line_is_sampled_every_metre_of_3d_arc() {
    let t = Scenario::preset(Preset::CurveSmall, Lining::Ellipse, 1).tunnel;
    let line = centre_line(&t);
    assert_eq!(line.len(), 61);
    for w in line.windows(2) {
        let chord = ((1..4).map(|k| (w[1][k] - w[0][k]).powi(2)).sum::<f64>()).sqrt();
        // the chord of 1 m of arc of R = 300 m: 1 - 1 / (24 R^2) = 1 - 4.6e-7 m
        // (the vertical curve's share is 1.7e-9 m)
        let arc = w[1][0] - w[0][0];
        let expected = arc - arc.powi(3) / (24.0 * CURVE.horizontal_radius_m.powi(2));
        assert!((chord - expected).abs() < 1e-8, "{chord} vs {expected} at {}", w[0][0]);
    }
}

#[test]
fn the_curved_cloud_lies_on_the_true_lining_in_normal_sections() {
    let s = Scenario::preset(Preset::Curve, Lining::Horseshoe, 1);
    let t = &s.tunnel;
    let p = MlsParams { from_m: 150.0, to_m: 151.0, ..s.mls.clone() };
    let (mut d, mut along) = (Vec::new(), Vec::new());
    simulate_mls(t, &p, |c, kinds| -> Result<(), ()> {
        for i in 0..c.len() {
            if kinds[i] == PointKind::Lining {
                let w = [c.x[i], c.y[i], c.z[i]];
                d.push(t.distance_to_lining_m(w));
                along.push(t.to_section(w)[1]);
            }
        }
        Ok(())
    })
    .unwrap();
    let rms = (d.iter().map(|v| v * v).sum::<f64>() / d.len() as f64).sqrt();
    // 4 mm of noise along the normal (as the straight twin's)
    assert!((rms - 0.004).abs() < 0.0005, "rms {rms} over {} points", d.len());
    assert!(along.iter().all(|c| (149.99..=151.01).contains(c)), "a point outside its scan lines' chainage");
}

#[test]
fn the_curve_presets_are_the_small_survey_on_a_curve() {
    let (small, curve) =
        (Scenario::preset(Preset::Small, Lining::Ellipse, 5), Scenario::preset(Preset::CurveSmall, Lining::Ellipse, 5));
    assert_eq!(small.tunnel.origin_world, curve.tunnel.origin_world);
    assert_eq!(small.tunnel.azimuth_rad, curve.tunnel.azimuth_rad);
    assert_eq!(small.images.len(), curve.images.len());
    assert_eq!(curve.tunnel.length_m, 60.0);
    assert_eq!(Scenario::preset(Preset::Curve, Lining::Ellipse, 5).tunnel.length_m, 200.0);
    assert_eq!(
        (small.mls.line_spacing_m, small.mls.point_spacing_m),
        (curve.mls.line_spacing_m, curve.mls.point_spacing_m)
    );
    assert_eq!(small.tunnel.curve, None);
}
