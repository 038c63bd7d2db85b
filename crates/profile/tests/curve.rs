//! The curved axis (`[axis] model = "curve"` and a given alignment) against
//! the twin's true centre line: the curve presets (R = 300 m, a crest
//! vertical curve, grade +2 %) and today's straight small preset.
//!
//! Run with `--nocapture` for the numbers (docs/profile.md quotes them).

// test helpers outside #[test] functions: a panic is a failed test
#![allow(clippy::unwrap_used, clippy::expect_used)]

use tunnelrecon_cloud::PointChunk;
use tunnelrecon_geometry::alignment::Alignment;
use tunnelrecon_geometry::curved::CurvedAlignment;
use tunnelrecon_profile::{fit_profiles, AxisModel, MemorySource, ProfileParams, ProfileResult};
use tunnelrecon_sim::survey::write_survey::centre_line;
use tunnelrecon_sim::{simulate_mls, Lining, MlsParams, Preset, Scenario, TrueTunnel};

/// The scenario's whole MLS cloud, in memory.
fn cloud(s: &Scenario) -> PointChunk {
    let mut all = PointChunk::default();
    let p = MlsParams { from_m: 0.0, to_m: s.tunnel.length_m, ..s.mls.clone() };
    simulate_mls(&s.tunnel, &p, |c, _| -> Result<(), ()> {
        all.extend_from(c);
        Ok(())
    })
    .unwrap();
    all
}

fn fit(cloud: &PointChunk, model: AxisModel) -> ProfileResult {
    let params = ProfileParams { axis_model: model, ..Default::default() };
    fit_profiles(&mut MemorySource(cloud.clone()), &params, &|_| {}).unwrap()
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// Errors of a profile result against the true tunnel (mm, deg).
#[derive(Debug, Default)]
struct Errors {
    /// the worst |chainage error - the first section's| per 100 m of chainage between them (mm)
    chainage_per_100m_mm: f64,
    /// the first section's chainage error (the origin: the cloud's first scan line) (mm)
    chainage_offset_mm: f64,
    /// the worst angle between a section's plane normal and the true tangent (deg)
    normal_deg: f64,
    /// the worst section centre's distance from the true centre line (mm)
    centre_mm: f64,
    /// the worst |a - a_true|, |b - b_true| (mm)
    a_mm: f64,
    b_mm: f64,
    /// the worst distance of polyline_world from the true centre line (mm)
    polyline_mm: f64,
}

fn errors(t: &TrueTunnel, r: &ProfileResult) -> Errors {
    let line = &r.centre_line.as_ref().expect("a curved model writes its centre line").polyline_world;
    assert!(line.windows(2).all(|w| w[1][0] > w[0][0] && w[1][0] - w[0][0] <= 1.0 + 1e-9), "polyline spacing");
    // the centre line as automation would rebuild it from profile.json
    let pts: Vec<[f64; 3]> = line.iter().map(|p| [p[1], p[2], p[3]]).collect();
    let a = CurvedAlignment::new(&pts, line[0][0], 20.0).unwrap();
    let mut e = Errors::default();
    let mut first: Option<(f64, f64)> = None;
    for s in &r.sections {
        let c = 0.5 * (s.slice_from_m + s.slice_to_m);
        let [x, c_true, y] = t.to_section(s.center_world);
        let err = c_true - c;
        let (c0, e0) = *first.get_or_insert((c, err));
        if c > c0 + 1.0 {
            e.chainage_per_100m_mm = e.chainage_per_100m_mm.max((err - e0).abs() / (c - c0) * 1e5);
        }
        e.centre_mm = e.centre_mm.max(x.hypot(y) * 1e3);
        let truth = t.section(c_true);
        e.a_mm = e.a_mm.max((s.a_m - truth.a_m).abs() * 1e3);
        e.b_mm = e.b_mm.max((s.b_m - truth.b_m).abs() * 1e3);
        let (_, true_tangent, _, _) = t.frame_at(c_true);
        let tangent = a.section_frame(c).tangent;
        e.normal_deg = e.normal_deg.max(dot(tangent, true_tangent).clamp(-1.0, 1.0).acos().to_degrees());
    }
    e.chainage_offset_mm = first.map_or(0.0, |f| f.1 * 1e3);
    for p in line {
        let [x, _, y] = t.to_section([p[1], p[2], p[3]]);
        e.polyline_mm = e.polyline_mm.max(x.hypot(y) * 1e3);
    }
    e
}

#[test]
fn the_curve_model_follows_the_true_centre_line_of_the_curve_twin() {
    let s = Scenario::preset(Preset::CurveSmall, Lining::Ellipse, 1);
    let c = cloud(&s);
    let r = fit(&c, AxisModel::Curve);
    let e = errors(&s.tunnel, &r);
    println!("curve-small (60 m, R = 300 m), model = curve, {} iterations: {e:?}", r.iterations);
    assert_eq!(r.blocks.len(), 3);
    assert_eq!(r.sections.len(), 18, "failed: {:?}", r.failed_sections);
    // the scan lines span 0.0225 .. 59.9625 m (0.045 m apart, 2 mm chainage noise)
    assert!((r.length_m - 59.94).abs() < 0.02, "length {}", r.length_m);
    // issue 15's bounds
    assert!(e.chainage_per_100m_mm < 2.0, "{e:?}");
    assert!(e.normal_deg < 0.05, "{e:?}");
    // the fits as on a straight tunnel of this density (README: 0.4 / 1.8 / 1.2 mm)
    assert!(e.centre_mm < 2.0 && e.polyline_mm < 2.0, "{e:?}");
    assert!(e.a_mm < 2.0 && e.b_mm < 2.5, "{e:?}");
    // chainage 0 is the cloud's first scan line (at 0.0225 m, 2 mm noise)
    assert!(e.chainage_offset_mm.abs() < 30.0, "{e:?}");
    // each block's frame is its chord: it joins the centre line's points at the block's ends
    for b in &r.blocks {
        let f = tunnelrecon_geometry::BlockFrame::from(&b.frame);
        let end = f.world_from_block([0.0, b.chainage_end_m, 0.0]);
        let [x, _, y] = s.tunnel.to_section(end);
        assert!(x.hypot(y) < 0.003, "block {}: chord end {} mm off the centre line", b.block, x.hypot(y) * 1e3);
    }

    // what today's straight axes make of it
    let line = fit(&c, AxisModel::Line);
    let mut worst = [0.0f64; 3];
    for s2 in &line.sections {
        let [x, c_true, y] = s.tunnel.to_section(s2.center_world);
        let truth = s.tunnel.section(c_true);
        worst[0] = worst[0].max((c_true - 0.5 * (s2.slice_from_m + s2.slice_to_m)).abs());
        worst[1] = worst[1].max(x.hypot(y));
        worst[2] = worst[2].max((s2.a_m - truth.a_m).abs().max((s2.b_m - truth.b_m).abs()));
    }
    println!(
        "the same cloud, model = line: length {:.3} m (true 60), worst chainage error {:.1} mm, centre {:.1} mm, a/b {:.1} mm",
        line.length_m,
        worst[0] * 1e3,
        worst[1] * 1e3,
        worst[2] * 1e3
    );
}

#[test]
fn a_given_alignment_puts_the_sections_at_its_chainage() {
    let s = Scenario::preset(Preset::CurveSmall, Lining::Ellipse, 2);
    let c = cloud(&s);
    // the twin's truth/centre_line.csv, shifted to a project chainage of 1200 m
    let rows: Vec<(f64, [f64; 3])> =
        centre_line(&s.tunnel).iter().map(|p| (1200.0 + p[0], [p[1], p[2], p[3]])).collect();
    let r = fit(&c, AxisModel::Alignment(rows));
    assert_eq!(r.centre_line.as_ref().unwrap().model, "file");
    assert_eq!(r.sections.len(), 18);
    assert_eq!(r.blocks[0].chainage_start_m, 1200.0);
    let mut worst = [0.0f64; 2];
    for sec in &r.sections {
        let [x, c_true, y] = s.tunnel.to_section(sec.center_world);
        worst[0] = worst[0].max((1200.0 + c_true - 0.5 * (sec.slice_from_m + sec.slice_to_m)).abs());
        worst[1] = worst[1].max(x.hypot(y));
    }
    println!("given alignment: chainage within {:.4} mm, centres {:.2} mm", worst[0] * 1e3, worst[1] * 1e3);
    // the file is the truth: the chainage is exact to the section centres' along-track noise
    assert!(worst[0] < 0.5e-3 && worst[1] < 2e-3, "{worst:?}");
}

#[test]
fn on_a_straight_tunnel_the_curve_model_gives_todays_sections() {
    let s = Scenario::preset(Preset::Small, Lining::Ellipse, 1);
    let c = cloud(&s);
    let (line, curve) = (fit(&c, AxisModel::Line), fit(&c, AxisModel::Curve));
    assert_eq!(line.sections.len(), curve.sections.len());
    let mut worst = [0.0f64; 4];
    let (axis, _, _) = s.tunnel.basis();
    for (l, k) in line.sections.iter().zip(&curve.sections) {
        assert_eq!((l.block, l.section), (k.block, k.section));
        worst[0] = worst[0].max((l.a_m - k.a_m).abs());
        worst[1] = worst[1].max((l.b_m - k.b_m).abs());
        // the centre in its section, and where along the tunnel the slice lies
        let d = [0, 1, 2].map(|j| l.center_world[j] - k.center_world[j]);
        let along = dot(d, axis);
        let across = [0, 1, 2].map(|j| d[j] - along * axis[j]);
        worst[2] = worst[2].max(dot(across, across).sqrt());
        worst[3] = worst[3].max(along.abs());
    }
    println!(
        "small preset, curve vs line: a {:.3} mm, b {:.3} mm, centre {:.3} mm, slice position along the tunnel {:.3} mm",
        worst[0] * 1e3,
        worst[1] * 1e3,
        worst[2] * 1e3,
        worst[3] * 1e3
    );
    assert!(worst[0] < 5e-4 && worst[1] < 5e-4 && worst[2] < 5e-4, "{worst:?}");
    // both put chainage 0 at the cloud's start
    assert!(worst[3] < 2e-3, "{worst:?}");
    // and the curve is straight: its polyline within a millimetre of the true axis
    let e = errors(&s.tunnel, &curve);
    println!("small preset, model = curve, {} iterations: {e:?}", curve.iterations);
    assert!(e.polyline_mm < 1.0 && e.normal_deg < 0.05, "{e:?}");
}
