//! `extract_lining` against closed-form sections: a three-centre horseshoe
//! (crown arc and two wider side arcs, tangent at the junctions, as sim's
//! tunnel.rs) above a flat floor, and the same lining with a niche (1 m wide,
//! 0.5 m deep, side walls along the lining's normal) and an inward bulge
//! (50 mm over 2 m); 3 mm noise, integer millimetres, two catenary wires at
//! 5.5 m above the floor, a cable bundle 3 cm inside the right wall hiding the
//! wall behind it, a lamp 0.3 m wide 12 cm inside the right wall, a 1.5 m
//! occlusion on the left wall, the density varying 3:1 along the lining;
//! ~4 500 points (one profile-scanner profile) and ~20 000 (a 0.1 m slab of a
//! dense cloud). The truth is a 1 mm polyline of the exact shape; distances
//! are brute force. And, independently, a slab of sim's MLS cloud of its
//! horseshoe twin (road, kerbs, cable tray, sign, outliers).

// test helpers outside #[test] functions: a panic is a failed test
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::f64::consts::FRAC_PI_2;
use tunnelrecon_geometry::rng::Rng;
use tunnelrecon_geometry::P2;
use tunnelrecon_profile::{extract_lining, LiningCurve, LiningError, LiningParams};

const CROWN_M: f64 = 5.15;
const SIDE_M: f64 = 6.6;
const JUNCTION_RAD: f64 = 12.0 * std::f64::consts::PI / 180.0;
const FLOOR_Y_M: f64 = -1.6;
const WIRES_M: [P2; 2] = [[-2.0, FLOOR_Y_M + 5.5], [2.0, FLOOR_Y_M + 5.5]];
const OCCLUSION_M: (f64, f64) = (2.5, 4.0); // base arc from the left foot
const NICHE_DEPTH_M: f64 = 0.5;
const SMOOTH_M: f64 = 0.1;

/// A point of the true lining: position and base arc `s` (arc of the plain
/// horseshoe from the left foot, where the features are placed).
#[derive(Clone, Copy)]
struct TruePoint {
    p: P2,
    s: f64,
}

/// The plain horseshoe from the left foot to the right foot every ~1 mm:
/// (point, outward normal, arc from the left foot).
fn horseshoe() -> Vec<(P2, P2, f64)> {
    let k = CROWN_M - SIDE_M; // < 0: the right wall's centre is left of the axis
    let right_centre = [k * JUNCTION_RAD.cos(), k * JUNCTION_RAD.sin()];
    let foot_rad = ((FLOOR_Y_M - right_centre[1]) / SIDE_M).asin();
    // right half, from the crown down: crown arc, then side arc
    let mut half: Vec<(P2, P2)> = Vec::new();
    let n_crown = ((FRAC_PI_2 - JUNCTION_RAD) * CROWN_M / 0.001).ceil() as usize;
    for i in 0..n_crown {
        let a = FRAC_PI_2 - (FRAC_PI_2 - JUNCTION_RAD) * i as f64 / n_crown as f64;
        half.push(([CROWN_M * a.cos(), CROWN_M * a.sin()], [a.cos(), a.sin()]));
    }
    let n_side = ((JUNCTION_RAD - foot_rad) * SIDE_M / 0.001).ceil() as usize;
    for i in 0..=n_side {
        let a = JUNCTION_RAD - (JUNCTION_RAD - foot_rad) * i as f64 / n_side as f64;
        half.push(([right_centre[0] + SIDE_M * a.cos(), right_centre[1] + SIDE_M * a.sin()], [a.cos(), a.sin()]));
    }
    let mut pn: Vec<(P2, P2)> = half.iter().rev().map(|&(p, n)| ([-p[0], p[1]], [-n[0], n[1]])).collect();
    pn.extend(half.iter().skip(1));
    let mut s = 0.0;
    let mut out = Vec::with_capacity(pn.len());
    for (i, &(p, n)) in pn.iter().enumerate() {
        if i > 0 {
            s += dist(p, pn[i - 1].0);
        }
        out.push((p, n, s));
    }
    out
}

/// Where the niche and the bulge are (base arc from the left foot).
struct Features {
    niche: Option<(f64, f64)>,
    bulge: Option<(f64, f64)>,
}

/// The true lining as a dense polyline.
fn truth(f: &Features) -> Vec<TruePoint> {
    let mut out = Vec::new();
    let mut in_niche = false;
    for (p, n, s) in horseshoe() {
        let mut offset = 0.0;
        if let Some((a, b)) = f.bulge {
            if s > a && s < b {
                offset -= 0.05 * 0.5 * (1.0 - (std::f64::consts::TAU * (s - a) / (b - a)).cos());
            }
        }
        let niche_here = f.niche.is_some_and(|(a, b)| s >= a && s <= b);
        if niche_here != in_niche {
            // a side wall along the normal, 1 mm steps: out on entering, back on leaving
            let steps = (NICHE_DEPTH_M / 0.001) as usize;
            for k in 1..steps {
                let d = if niche_here { k } else { steps - k } as f64 * 0.001;
                out.push(TruePoint { p: [p[0] + d * n[0], p[1] + d * n[1]], s });
            }
            in_niche = niche_here;
        }
        if niche_here {
            offset += NICHE_DEPTH_M;
        }
        out.push(TruePoint { p: [p[0] + offset * n[0], p[1] + offset * n[1]], s });
    }
    out
}

fn dist(a: P2, b: P2) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

fn mm(x: f64) -> f64 {
    (x * 1000.0).round() / 1000.0
}

/// A section of about `n` points: lining (along the true polyline, its
/// density varying 3:1 as a scanner's with range and incidence), floor,
/// wires, cable bundle, lamp, occlusion; 3 mm noise; integer millimetres.
fn section(f: &Features, n: usize, seed: u64) -> (Vec<P2>, Vec<TruePoint>) {
    let t = truth(f);
    let mut arc = vec![0.0; t.len()];
    for i in 1..t.len() {
        arc[i] = arc[i - 1] + dist(t[i].p, t[i - 1].p);
    }
    let total = arc[t.len() - 1];
    let floor_w = t[t.len() - 1].p[0] - t[0].p[0];
    let n_lining = (n as f64 * total / (total + floor_w)) as usize;
    let s_total = t[t.len() - 1].s;
    let cable = (s_total - 4.0, s_total - 3.88);
    let lamp = (12.0, 12.3);
    let mut rng = Rng::new(seed);
    let noisy = |p: P2, rng: &mut Rng| [mm(rng.gauss(p[0], 0.003)), mm(rng.gauss(p[1], 0.003))];
    let mut pts = Vec::new();
    let mut drawn = 0;
    while drawn < n_lining {
        let u = rng.uniform(0.0, total);
        if rng.next_f64() > 1.0 - 0.66 * (0.5 + 0.5 * (std::f64::consts::TAU * u / 6.5).cos()) {
            continue;
        }
        drawn += 1;
        let i = arc.partition_point(|&a| a < u).clamp(1, t.len() - 1);
        let w = (u - arc[i - 1]) / (arc[i] - arc[i - 1]).max(1e-12);
        let (a, b) = (t[i - 1], t[i]);
        let p = [a.p[0] + w * (b.p[0] - a.p[0]), a.p[1] + w * (b.p[1] - a.p[1])];
        if a.s > OCCLUSION_M.0 && a.s < OCCLUSION_M.1 {
            continue;
        }
        // the bundle's face, 3 cm inside the wall, and a lamp's, 12 cm inside,
        // hide the wall
        for (from, to, depth) in [(cable.0, cable.1, 0.03), (lamp.0, lamp.1, 0.12)] {
            if a.s > from && a.s < to {
                let r = p[0].hypot(p[1]);
                let q = [p[0] * (r - depth) / r, p[1] * (r - depth) / r];
                pts.push(noisy(q, &mut rng));
            }
        }
        if (a.s > cable.0 && a.s < cable.1) || (a.s > lamp.0 && a.s < lamp.1) {
            continue;
        }
        pts.push(noisy(p, &mut rng));
    }
    for _ in 0..n - n_lining {
        let x = rng.uniform(t[0].p[0], t[t.len() - 1].p[0]);
        pts.push(noisy([x, FLOOR_Y_M], &mut rng));
    }
    // each wire a 12 mm disc, 1 point per ~150 of the section (3 in a profile, 130 in a slab)
    for w in WIRES_M {
        for _ in 0..(n / 150).max(3) {
            let a = rng.uniform(0.0, std::f64::consts::TAU);
            pts.push(noisy([w[0] + 0.006 * a.cos(), w[1] + 0.006 * a.sin()], &mut rng));
        }
    }
    (pts, t)
}

/// Distance of `p` to the truth polyline, and the base arc of its nearest point.
fn to_truth(p: P2, t: &[TruePoint]) -> (f64, f64) {
    let mut best = (f64::INFINITY, 0.0);
    for w in t.windows(2) {
        let (a, b) = (w[0].p, w[1].p);
        let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
        let l2 = dx * dx + dy * dy;
        let u = if l2 > 0.0 { (((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / l2).clamp(0.0, 1.0) } else { 0.0 };
        let d = dist(p, [a[0] + u * dx, a[1] + u * dy]);
        if d < best.0 {
            best = (d, w[0].s);
        }
    }
    best
}

fn percentile(v: &mut [f64], q: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * q).round() as usize]
}

fn arc_of(points: &[P2]) -> Vec<f64> {
    let mut arc = vec![0.0; points.len()];
    for i in 1..points.len() {
        arc[i] = arc[i - 1] + dist(points[i], points[i - 1]);
    }
    arc
}

/// Checks one section, its points and truth moved by `shift_m` (so the origin
/// is elsewhere in the lining), and prints its numbers; returns the curve.
fn check(name: &str, f: &Features, n: usize, seed: u64, shift_m: P2) -> LiningCurve {
    let (mut pts, mut t) = section(f, n, seed);
    let moved = |p: P2| [p[0] + shift_m[0], p[1] + shift_m[1]];
    pts.iter_mut().for_each(|p| *p = moved(*p));
    t.iter_mut().for_each(|q| q.p = moved(q.p));
    let c = extract_lining(&pts, &LiningParams::default()).unwrap();
    // an indication, not an assertion (tests run in parallel): the best of 5
    let elapsed = (0..5)
        .map(|_| {
            let started = std::time::Instant::now();
            extract_lining(&pts, &LiningParams::default()).unwrap();
            started.elapsed()
        })
        .min()
        .unwrap();
    let arc = arc_of(&c.points_m);
    let in_hole = |i: usize| c.holes.iter().any(|h| arc[i] > h.0 && arc[i] < h.1);
    // the niche's corners: the lining's edges and the back's edges
    let corners: Vec<P2> = match f.niche {
        Some((a, b)) => {
            let edge = |s: f64| horseshoe().into_iter().find(|q| q.2 >= s).unwrap();
            [a, b]
                .into_iter()
                .flat_map(|s| {
                    let (p, nrm, _) = edge(s);
                    [moved(p), moved([p[0] + NICHE_DEPTH_M * nrm[0], p[1] + NICHE_DEPTH_M * nrm[1]])]
                })
                .collect()
        }
        None => Vec::new(),
    };
    // the curve's distance to the truth where there is lining: not over the
    // holes it reports (bridged: the occlusion, the cable and the lamp, a
    // niche's side walls), and the niche's sharp corners excepted within the
    // smoothing scale (0.1 m), which rounds them
    let mut lining_d = Vec::new();
    let mut bridge_max: f64 = 0.0;
    for (i, &p) in c.points_m.iter().enumerate() {
        for w in WIRES_M.map(moved) {
            assert!(dist(p, w) > 0.1, "{name}: curve point {p:?} on the wire at {w:?}");
        }
        let (d, s) = to_truth(p, &t);
        if s > OCCLUSION_M.0 + SMOOTH_M && s < OCCLUSION_M.1 - SMOOTH_M {
            bridge_max = bridge_max.max(d);
        }
        if in_hole(i) || corners.iter().any(|&q| dist(p, q) < SMOOTH_M) {
            continue;
        }
        lining_d.push(d);
        if d > 0.006 {
            println!("{name}: curve point {i} at arc {:.3} m, base arc {s:.3} m, {:.2} mm off", arc[i], 1e3 * d);
        }
    }
    let true_arc = arc_of(&t.iter().map(|q| q.p).collect::<Vec<_>>());
    let (true_len, len) = (true_arc[true_arc.len() - 1], arc[arc.len() - 1]);
    let feet = (dist(c.points_m[0], t[0].p), dist(c.points_m[c.points_m.len() - 1], t[t.len() - 1].p));
    let n_measured = lining_d.len();
    let (median, p95) = (percentile(&mut lining_d, 0.5), percentile(&mut lining_d, 0.95));
    println!(
        "{name}: {} points -> {} curve points ({} lining points, rms {:.2} mm, {:.0} us, best of 5); \
         curve to truth where there is lining ({n_measured} points): median {:.2} mm, p95 {:.2} mm, max {:.2} mm; \
         1.5 m occlusion bridged within {:.2} mm; feet {:.1} / {:.1} mm off; arc {:.3} m (truth {:.3} m); holes {:?}",
        pts.len(),
        c.points_m.len(),
        c.n_points,
        1e3 * c.rms_m,
        elapsed.as_secs_f64() * 1e6,
        1e3 * median,
        1e3 * p95,
        1e3 * lining_d[n_measured - 1],
        1e3 * bridge_max,
        1e3 * feet.0,
        1e3 * feet.1,
        len,
        true_len,
        c.holes
    );
    assert!(median <= 0.003, "{name}: median {median}");
    assert!(p95 <= 0.008, "{name}: p95 {p95}");
    // and nowhere on the cable or the lamp (3 and 12 cm inside)
    assert!(lining_d[n_measured - 1] <= 0.015, "{name}: max {} m", lining_d[n_measured - 1]);
    assert!(bridge_max <= 0.01, "{name}: the occlusion's bridge is {bridge_max} m off");
    assert!(feet.0 <= 0.05 && feet.1 <= 0.05, "{name}: feet {feet:?} m off");
    assert!((len - true_len).abs() < 0.02 * true_len, "{name}: arc {len} m, truth {true_len} m");
    // the occlusion is recorded as a hole of about its length
    assert!(
        c.holes.iter().any(|h| (h.1 - h.0 - (OCCLUSION_M.1 - OCCLUSION_M.0)).abs() < 0.1),
        "{name}: holes {:?}",
        c.holes
    );
    // consecutive points about step_m apart (bridges included), wider only
    // where the smoothing rounds a corner
    let mut steps: Vec<f64> = arc.windows(2).map(|w| w[1] - w[0]).collect();
    let (step_median, step_max) = (percentile(&mut steps, 0.5), percentile(&mut steps, 1.0));
    assert!((0.018..=0.021).contains(&step_median) && step_max < 0.06, "{name}: steps {step_median} m, {step_max} m");
    assert!(c.rms_m > 0.002 && c.rms_m < 0.005, "{name}: rms {} m of 3 mm noise", c.rms_m);
    c
}

#[test]
fn horseshoe_profile_scanner_and_dense_slab() {
    let plain = Features { niche: None, bulge: None };
    for seed in [1, 11, 21] {
        check(&format!("horseshoe, profile scanner, seed {seed}"), &plain, 4_500, seed, [0.0, 0.0]);
    }
    for seed in [2, 12] {
        check(&format!("horseshoe, dense slab, seed {seed}"), &plain, 20_000, seed, [0.0, 0.0]);
    }
}

#[test]
fn niche_and_bulge_are_kept() {
    let s_total = horseshoe().last().unwrap().2;
    let niche = (s_total - 2.5, s_total - 1.5);
    let f = Features { niche: Some(niche), bulge: Some((6.0, 8.0)) };
    for (name, n, seed) in [
        ("niche + bulge, profile scanner, seed 3", 4_500, 3),
        ("niche + bulge, profile scanner, seed 13", 4_500, 13),
        ("niche + bulge, profile scanner, seed 23", 4_500, 23),
        ("niche + bulge, dense slab, seed 4", 20_000, 4),
        ("niche + bulge, dense slab, seed 14", 20_000, 14),
    ] {
        let c = check(name, &f, n, seed, [0.0, 0.0]);
        // the niche's back and the bulge's deepest point are on the curve
        let base = horseshoe();
        let at = |s: f64, offset: f64| {
            let (p, nrm, _) = base.iter().copied().find(|q| q.2 >= s).unwrap();
            [p[0] + offset * nrm[0], p[1] + offset * nrm[1]]
        };
        let curve: Vec<TruePoint> = c.points_m.iter().map(|&p| TruePoint { p, s: 0.0 }).collect();
        let nearest = |q: P2| to_truth(q, &curve).0;
        let (niche_back, bulge) = (at(0.5 * (niche.0 + niche.1), NICHE_DEPTH_M), at(7.0, -0.05));
        println!(
            "{name}: niche back {:.2} mm, bulge {:.2} mm off the curve",
            1e3 * nearest(niche_back),
            1e3 * nearest(bulge)
        );
        assert!(nearest(niche_back) < 0.005 && nearest(bulge) < 0.005);
    }
}

#[test]
fn origin_off_the_crown_centre() {
    // the axis as a fit would put it: 0.6 m below and 0.15 m left of the
    // crown's centre (the section moves up and right by as much), in whole mm
    let f = Features { niche: Some((16.9, 17.9)), bulge: Some((6.0, 8.0)) };
    check("niche + bulge, origin moved, profile scanner", &f, 4_500, 31, [0.15, 0.6]);
    check("niche + bulge, origin moved, dense slab", &f, 20_000, 32, [0.15, 0.6]);
}

#[test]
fn a_niche_low_on_the_wall_is_lining_not_floor() {
    // its floor 1 m of arc above the right foot (0.9 m above the floor, more
    // than floor_rise_m), 0.5 m deep
    let s_total = horseshoe().last().unwrap().2;
    let f = Features { niche: Some((s_total - 2.0, s_total - 1.0)), bulge: None };
    check("niche low on the wall, profile scanner", &f, 4_500, 41, [0.0, 0.0]);
    check("niche low on the wall, dense slab", &f, 20_000, 42, [0.0, 0.0]);
}

#[test]
fn too_few_points_is_an_error_that_says_how_many() {
    let (pts, _) = section(&Features { niche: None, bulge: None }, 4_500, 5);
    let few = &pts[..150]; // lining points, anywhere on the lining
    let e = extract_lining(few, &LiningParams::default()).unwrap_err();
    assert!(matches!(e, LiningError::TooFewPoints { n_total: 150, min: 200, .. }), "{e:?}");
    let msg = e.to_string();
    assert!(msg.contains("150 points in all") && msg.contains("at least 200"), "{msg}");
}

#[test]
fn a_hole_longer_than_max_gap_is_an_error_naming_its_position() {
    let (pts, _) = section(&Features { niche: None, bulge: None }, 4_500, 6);
    // 2.5 m of the crown missing, from x = -1.25 to 1.25
    let holed: Vec<P2> = pts.into_iter().filter(|p| !(p[1] > 4.0 && p[0].abs() < 1.25)).collect();
    let e = extract_lining(&holed, &LiningParams::default()).unwrap_err();
    let LiningError::Gap { length_m, from_m, to_m, .. } = e else { panic!("{e:?}") };
    assert!((length_m - 2.5).abs() < 0.1, "{length_m}");
    assert!((from_m[0] + 1.25).abs() < 0.05 && (to_m[0] - 1.25).abs() < 0.05, "{from_m:?} {to_m:?}");
    assert!(e.to_string().contains("max_gap_m"));
}

#[test]
fn mostly_occluded_is_low_coverage() {
    let (pts, t) = section(&Features { niche: None, bulge: None }, 20_000, 7);
    // keep 0.3 m of lining in every 1.0 m of arc (holes of 0.7 m, 1.7 m at the occlusion: each bridgeable)
    let base: Vec<f64> = pts.iter().map(|&p| to_truth_fast(p, &t)).collect();
    let kept: Vec<P2> =
        pts.iter().zip(&base).filter(|(p, &s)| p[1] < -1.5 || s.rem_euclid(1.0) < 0.3).map(|q| *q.0).collect();
    let e = extract_lining(&kept, &LiningParams::default()).unwrap_err();
    assert!(matches!(e, LiningError::LowCoverage { .. }), "{e:?}");
    assert!(e.to_string().contains("at least 50 %"), "{e}");
}

/// Base arc of the nearest truth vertex (a coarse lookup for the coverage test).
fn to_truth_fast(p: P2, t: &[TruePoint]) -> f64 {
    t.iter().step_by(10).min_by(|a, b| dist(p, a.p).total_cmp(&dist(p, b.p))).unwrap().s
}

#[test]
fn bad_input_is_an_error() {
    let mut pts = section(&Features { niche: None, bulge: None }, 4_500, 8).0;
    pts[17] = [f64::NAN, 1.0];
    assert!(matches!(extract_lining(&pts, &LiningParams::default()), Err(LiningError::NonFinite { index: 17, .. })));
    let bad = LiningParams { smooth_m: 0.0, ..LiningParams::default() };
    let e = extract_lining(&pts, &bad).unwrap_err();
    assert!(e.to_string().contains("smooth_m"), "{e}");
}

#[test]
fn a_section_without_floor_is_an_error_naming_the_wall() {
    // a profile cut off at the axis: no floor below either wall
    let (pts, _) = section(&Features { niche: None, bulge: None }, 4_500, 9);
    let upper: Vec<P2> = pts.into_iter().filter(|p| p[1] > 0.0).collect();
    let e = extract_lining(&upper, &LiningParams::default()).unwrap_err();
    assert!(matches!(e, LiningError::NoFloor { side: "left", .. }), "{e:?}");
    assert!(e.to_string().contains("left wall"), "{e}");
}

#[test]
fn on_the_twins_mls_horseshoe() {
    // an independent twin: sim's horseshoe at UTM coordinates, an oblique
    // azimuth and a slope, its MLS cloud (4 mm noise, road, kerbs, a cable
    // tray, a sign panel, 0.3 % outliers) in a 0.1 m slab, projected onto
    // the section plane
    let t = tunnelrecon_sim::TrueTunnel {
        origin_world: [350_123.4, 4_800_456.7, 512.3],
        azimuth_rad: 0.6,
        slope_rad: 0.01,
        shape: tunnelrecon_sim::Shape::Horseshoe { crown_radius_m: 5.15, side_radius_m: 6.6, junction_deg: 12.0 },
        phi_rad: 0.0,
        drift_m: 0.003,
        drift_wavelength_m: 37.0,
        length_m: 30.0,
        road_y_m: -1.6,
        curve: None,
    };
    let chainage_m = 3.2; // beside the sign panel (2.5 to 4 m)
    let mut pts: Vec<P2> = Vec::new();
    let params = tunnelrecon_sim::MlsParams {
        from_m: chainage_m - 0.05,
        to_m: chainage_m + 0.05,
        seed: 5,
        ..Default::default()
    };
    tunnelrecon_sim::simulate_mls(&t, &params, |chunk, _| -> Result<(), ()> {
        for i in 0..chunk.x.len() {
            let [x, _, y] = t.to_section([chunk.x[i], chunk.y[i], chunk.z[i]]);
            pts.push([x, y]);
        }
        Ok(())
    })
    .unwrap();
    let truth: Vec<TruePoint> = (0..31_416)
        .map(|k| t.lining_point(chainage_m, k as f64 * 2e-4).0)
        .filter(|p| p[1] >= t.road_y_m)
        .map(|p| TruePoint { p, s: 0.0 })
        .collect();
    let c = extract_lining(&pts, &LiningParams::default()).unwrap();
    let mut d: Vec<f64> = c.points_m.iter().map(|&p| to_truth(p, &truth).0).collect();
    // the kerbs (0.6 m wide, 0.15 m high) are the floor next to the walls:
    // the feet are where the walls meet their tops
    let kerb_top_m = t.road_y_m + 0.15;
    let foot = |side: f64| {
        let q = truth
            .iter()
            .filter(|q| q.p[0] * side > 0.0)
            .min_by(|a, b| (a.p[1] - kerb_top_m).abs().total_cmp(&(b.p[1] - kerb_top_m).abs()))
            .unwrap();
        q.p
    };
    let feet = (dist(c.points_m[0], foot(-1.0)), dist(c.points_m[c.points_m.len() - 1], foot(1.0)));
    let n = d.len();
    let (median, p95, max) = (percentile(&mut d, 0.5), percentile(&mut d, 0.95), percentile(&mut d, 1.0));
    println!(
        "twin MLS horseshoe: {} points -> {} curve points ({} lining points, rms {:.2} mm); curve to truth: \
         median {:.2} mm, p95 {:.2} mm, max {:.2} mm; feet {:.1} / {:.1} mm off; holes {:?}",
        pts.len(),
        n,
        c.n_points,
        1e3 * c.rms_m,
        1e3 * median,
        1e3 * p95,
        1e3 * max,
        1e3 * feet.0,
        1e3 * feet.1,
        c.holes
    );
    assert!(median <= 0.003 && p95 <= 0.008 && max <= 0.015, "{median} {p95} {max}");
    assert!(feet.0 <= 0.05 && feet.1 <= 0.05, "{feet:?}");
}

/// A 0.1 m slab of the small preset's MLS cloud (road, kerbs, cable tray,
/// lamps, sign, outliers) at chainage `c_m`, in the true section frame with
/// the origin `lift_m` above the true axis, and the tunnel. Clutter the twin
/// puts in the rock (its kerbs and tray are placed by the right wall's half
/// width, so along the masonry lay-by the left ones stand behind the left
/// wall) is left out: no scanner sees through the lining; how many is returned.
fn twin_slab(lining: tunnelrecon_sim::Lining, c_m: f64, lift_m: f64) -> (Vec<P2>, tunnelrecon_sim::TrueTunnel, usize) {
    use tunnelrecon_sim::PointKind;
    let s = tunnelrecon_sim::Scenario::preset(tunnelrecon_sim::Preset::Small, lining, 1);
    let t = s.tunnel.clone();
    let params = tunnelrecon_sim::MlsParams { from_m: c_m - 0.05, to_m: c_m + 0.05, ..s.mls.clone() };
    let (mut pts, mut in_rock) = (Vec::new(), 0);
    tunnelrecon_sim::simulate_mls(&t, &params, |chunk, kinds| -> Result<(), ()> {
        for i in 0..chunk.x.len() {
            let [x, c, y] = t.to_section([chunk.x[i], chunk.y[i], chunk.z[i]]);
            let clutter = !matches!(kinds[i], PointKind::Lining | PointKind::Outlier);
            if clutter && t.lining_distance_m(c, [x, y]) > 0.01 {
                in_rock += 1;
                continue;
            }
            pts.push([x, y - lift_m]);
        }
        Ok(())
    })
    .unwrap();
    (pts, t, in_rock)
}

#[test]
fn the_whole_curve_feet_included_on_the_twins_mls_linings() {
    // the twin's polycentric (walls closing in towards the road) and masonry
    // (vertical walls, bulges, a niche at 15-16.5 m, a lay-by at 22-32 m)
    // linings; the origin on the true axis and 0.9 m above it, where the
    // ellipse model's block axis puts it on both (the demo's block 0: 0.86 -
    // 0.88 m). The truth: the signed distance to the true lining in the
    // section plane. Every curve vertex, feet included (they were a tangent
    // extrapolated over the lowest 1-1.5 m of wall, up to 0.27 m off).
    use tunnelrecon_sim::Lining;
    let cases = [
        ("polycentric3", Lining::Polycentric3, vec![0.5, 5.0, 10.0, 15.5, 20.0, 27.3, 35.0]),
        ("masonry", Lining::Masonry, vec![5.0, 7.5, 11.6, 12.4, 15.75, 20.0, 25.0, 30.0, 35.0]),
    ];
    for (name, lining, chainages) in cases {
        for lift_m in [0.0, 0.9] {
            for &c_m in &chainages {
                let (pts, t, in_rock) = twin_slab(lining, c_m, lift_m);
                let curve = extract_lining(&pts, &LiningParams::default()).unwrap();
                let d: Vec<f64> =
                    curve.points_m.iter().map(|p| t.lining_distance_m(c_m, [p[0], p[1] + lift_m]).abs()).collect();
                let arc = arc_of(&curve.points_m);
                let total = arc[arc.len() - 1];
                // the feet: the first and last tenth of the arc
                let mut feet: Vec<f64> =
                    d.iter().zip(&arc).filter(|(_, &a)| a < 0.1 * total || a > 0.9 * total).map(|q| *q.0).collect();
                let mut all = d.clone();
                let (median, p95, max) =
                    (percentile(&mut all, 0.5), percentile(&mut all, 0.95), percentile(&mut all, 1.0));
                let (feet_p95, feet_max) = (percentile(&mut feet, 0.95), percentile(&mut feet, 1.0));
                println!(
                    "twin MLS {name}, chainage {c_m} m, origin {lift_m} m above the axis: {} points ({in_rock} clutter \
                     points in the rock left out) -> {} curve points; whole curve to truth: median {:.2} mm, p95 {:.2} mm, \
                     max {:.2} mm; feet p95 {:.2} mm, max {:.2} mm; holes {:?}",
                    pts.len(),
                    d.len(),
                    1e3 * median,
                    1e3 * p95,
                    1e3 * max,
                    1e3 * feet_p95,
                    1e3 * feet_max,
                    curve.holes
                );
                assert!(median <= 0.003 && p95 <= 0.008, "{name} at {c_m} m, lift {lift_m} m: {median} {p95}");
                assert!(feet_p95 <= 0.008, "{name} at {c_m} m, lift {lift_m} m: the feet's p95 is {feet_p95} m");
                // the wall's points reach the floor: a foot is extended over
                // less than the smoothing scale (a longer extension is a hole)
                let (first, last) = (curve.holes.first(), curve.holes.last());
                assert!(
                    first.is_none_or(|h| h.0 > 0.0) && last.is_none_or(|h| h.1 < total),
                    "{name} at {c_m} m, lift {lift_m} m: a foot extrapolated, holes {:?} of {total} m",
                    curve.holes
                );
            }
        }
    }
}

#[test]
fn a_floor_seen_at_grazing_incidence_on_a_sparse_slab_is_found() {
    // regression (issue 14): the real points of a curve that failed with "no
    // floor found below the left wall": the design twin (`simulate --lining
    // design --seed 1`), block 0, 6.00 m, the slab of 2 scan lines the
    // measured model cuts (1 879 points, 0.1 mm). The floor, 1.1 m below the
    // axis, is seen at 12-25 degrees from the axis near the left wall, so a
    // 0.18 m polar bin holds 10-31 floor points spread over 0.3-0.6 m of
    // radius and at most two within the 0.02 m radial band: no bin's
    // surface by radius, no floor. Oracle, brute force on the same points:
    // the floor's level (the median height of the points below -1.0 m
    // between 1 and 4 m from the centre line); the wall's line (x against y,
    // least squares) through its points (x < -5.1 m) in the lowest 0.14 m
    // above that level (the corner arc, radius 1.2 m: 2 mm from its chord
    // there; above it a bracket at -0.95 m), at that level; and the wall's
    // points from the floor up to -0.4 m, but the bracket's 5 cm, near the
    // curve (the twin's 4 mm noise).
    let text = include_str!("data/design-twin-seed1-block0-6.00m.xy");
    foot_against_the_slab(
        text,
        1879,
        Wall {
            right: false,
            x_min_m: 5.1,
            low_m: 0.14,
            skip_m: Some((-0.96, -0.91)),
            foot_tol_m: 0.005,
            wall_near: true,
        },
    );
}

#[test]
fn a_wide_bin_at_the_foot_is_wall_not_the_floors_first_bin() {
    // regression (issue 14): design twin seed 3, block 0, 0.00 m, the slab
    // at the block's start (845 points: one scan line, the other half of
    // the slab is before the data; 85 bins of 0.39 m of arc). No floor by
    // radius on either wall; by height, the right floor's first bins are
    // the road 1.15 m and more in from the wall, and the bin before them,
    // 0.39 m of arc at the foot, holds the wall's corner and the kerb's top
    // (0.15 m up, 0.6 m wide): its outer surface is the wall at (5.139,
    // -0.977) m, 0.14 m above the road, and it passed as the floor's first
    // bin (7 degrees from the next one). The wall then ended 0.2 m up and
    // the foot, extrapolated, was (5.036, -1.116) m: 8 cm inside the wall,
    // an under-break of 12.3 % of the true one's area that is not there.
    // Oracle as above, on the right wall (x > 5.11 m: the wall, not the
    // kerb's top; the line through its lowest 0.25 m).
    let text = include_str!("data/design-twin-seed3-block0-0.00m.xy");
    foot_against_the_slab(
        text,
        845,
        Wall { right: true, x_min_m: 5.11, low_m: 0.25, skip_m: None, foot_tol_m: 0.005, wall_near: true },
    );
}

#[test]
fn a_kerbs_top_leading_the_floor_is_floor_not_lining() {
    // regression (issue 14): design twin seed 1, block 1, 29.50 m (1 834
    // points): the right floor found by radius starts at the kerb's top
    // (0.15 m above the road, 0.6 m wide, against the wall), the road's
    // bins set the run's level; the kerb is the floor there. When every
    // run was trimmed to its first bin at its level, the kerb became
    // lining and the curve ran over its top and down its face: the right
    // foot at (4.547, -1.103) m, 0.57 m in from the wall, twice the true
    // under-break area. Oracle as above (x > 5.11 m: the wall, not the
    // kerb's top). The foot only, within the surface band (0.02 m) of the
    // wall's line: it is 8.3 mm in from it (so before the change too), and
    // one lower-wall point is 12.2 mm from the curve, past the 3 sigma the
    // other two slabs meet; neither is what this test is about.
    let text = include_str!("data/design-twin-seed1-block1-29.50m.xy");
    foot_against_the_slab(
        text,
        1834,
        Wall { right: true, x_min_m: 5.11, low_m: 0.25, skip_m: None, foot_tol_m: 0.02, wall_near: false },
    );
}

#[test]
fn a_niches_back_wall_oblique_to_the_radius_is_lining_down_to_its_floor() {
    // regression (issue 14): the masonry twin (`simulate --lining masonry`,
    // seed 1), block 0, 15.00 m, the slab the measured model cuts (1 501
    // points, block frame, 0.1 mm): two scan lines, 14.96 and 15.01 m of
    // the truth's chainage, the niche (left wall, 0.5 m deep, from 15.00 m,
    // its floor at the road) in the second only. Below the axis its back
    // wall (x = -4.9 m) is seen 25-35 degrees off its normal, so a 0.23 m
    // polar bin spreads its 5-6 points over 0.13 m of radius: no bin's
    // outer surface by radius from the floor up to 1.1 m above it, and
    // those bins gave no lining points (the bin above them did). The
    // curve's lowest metre was extrapolated along the tangent of the wall's
    // first 0.3 m: its left foot at (-5.188, -2.825) m, 0.29 m behind the
    // niche's back wall (the measured test's 789 mm: this and the section
    // plane's 0.5 m to the wall without the niche at the curve's chainage).
    // Oracle, brute force on the same points: the back wall's line (x
    // against y, least squares) through its points (x < -4.8 m) in the
    // lowest metre, above the road's level (the median height of the
    // points 1-4 m from the centre line below -2 m) + 5 cm; the curve from
    // the foot up that metre within the p95 bound (8 mm) of that
    // line (6.6 mm at the foot, extended 0.2 m down to the floor level the
    // extractor finds 3 cm above the road, from the niche's corner and the
    // kerb's top), and those wall points near the curve (the twin's 4 mm
    // noise: median 3.7 mm; the worst 12.5 mm, at the foot where the curve
    // is 6.6 mm off: within 4 sigma, not the 3 of the design slabs).
    let text = include_str!("data/masonry-twin-seed1-block0-15.00m.xy");
    let pts = read_slab(text, 1501);
    let c = extract_lining(&pts, &LiningParams::default()).unwrap();
    let road_y = road_level(&pts, 4.0);
    let top_y = road_y + 1.05;
    let wall: Vec<P2> = pts.iter().filter(|p| p[0] < -4.8 && p[1] > road_y + 0.05 && p[1] < top_y).copied().collect();
    assert!(wall.len() >= 20, "{} back-wall points", wall.len());
    let line_x = wall_line(&wall);
    let foot = c.points_m[0];
    println!(
        "left foot ({:.4}, {:.4}) m, the back wall's line there x {:.4} m, road {road_y:.4} m",
        foot[0],
        foot[1],
        line_x(foot[1])
    );
    assert!(foot[1] < road_y + 0.05, "the curve ends at {foot:?}, above the niche's floor (road {road_y})");
    lowest_metre_on_the_line(&c, top_y, &line_x, "the niche's back wall");
    let mut off: Vec<f64> = wall
        .iter()
        .map(|&p| c.points_m.windows(2).map(|w| segment_distance(p, w[0], w[1])).fold(f64::INFINITY, f64::min))
        .collect();
    let (median, worst) = (percentile(&mut off, 0.5), percentile(&mut off, 1.0));
    println!(
        "{} back-wall points from the curve: median {:.1} mm, worst {:.1} mm",
        off.len(),
        1e3 * median,
        1e3 * worst
    );
    assert!(median < 0.004 && worst < 0.016, "back-wall points from the curve: median {median}, worst {worst} m");
}

/// Which wall of a real slab the oracle of [`foot_against_the_slab`] reads.
struct Wall {
    /// the right wall (else the left)
    right: bool,
    /// the wall's points are those further than this from the centre line (m)
    x_min_m: f64,
    /// the wall's line at the floor: through its points this far above the floor (m)
    low_m: f64,
    /// heights left out of the wall's points (a bracket) (m)
    skip_m: Option<(f64, f64)>,
    /// the foot within this of the wall's line at the floor (m)
    foot_tol_m: f64,
    /// check the lower wall's points near the curve too
    wall_near: bool,
}

/// The curve of a real slab against brute force on its own points: the
/// floor's level (the median height of the points below -1.0 m between 1
/// and 4 m from the centre line), the wall's line (x against y, least
/// squares) through its points in the lowest `low_m` above that level, at
/// that level; and the wall's points from the floor up to -0.4 m near the
/// curve (the twin's 4 mm noise).
fn foot_against_the_slab(text: &str, n_points: usize, wall: Wall) {
    let pts = read_slab(text, n_points);
    let c = extract_lining(&pts, &LiningParams::default()).unwrap();
    // the wall's side as the left one: x mirrored for the right wall
    let side = if wall.right { -1.0 } else { 1.0 };
    let pts: Vec<P2> = pts.iter().map(|p| [side * p[0], p[1]]).collect();
    let curve: Vec<P2> = c.points_m.iter().map(|p| [side * p[0], p[1]]).collect();
    let foot = if wall.right { curve[curve.len() - 1] } else { curve[0] };
    let mut floor: Vec<f64> =
        pts.iter().filter(|p| p[1] < -1.0 && p[0].abs() > 1.0 && p[0].abs() < 4.0).map(|p| p[1]).collect();
    let floor_y = percentile(&mut floor, 0.5);
    let skipped = |y: f64| wall.skip_m.is_some_and(|(lo, hi)| y > lo && y < hi);
    let on_wall = |p: &&P2| p[0] < -wall.x_min_m && p[1] > floor_y + 0.005 && !skipped(p[1]);
    let low: Vec<P2> = pts.iter().filter(on_wall).copied().filter(|p| p[1] < floor_y + wall.low_m).collect();
    let wall_pts: Vec<P2> = pts.iter().filter(on_wall).copied().filter(|p| p[1] < -0.4).collect();
    assert!(low.len() >= 5 && wall_pts.len() >= 20, "{} / {} wall points", low.len(), wall_pts.len());
    let foot_x = wall_line(&low)(floor_y);
    println!(
        "{} foot ({:.4}, {:.4}) m, oracle ({:.4}, {floor_y:.4}) m; rms {:.2} mm",
        if wall.right { "right" } else { "left" },
        side * foot[0],
        foot[1],
        side * foot_x,
        1e3 * c.rms_m
    );
    assert!((foot[1] - floor_y).abs() < 0.003, "foot level {foot:?} against the floor's {floor_y}");
    assert!(
        (foot[0] - foot_x).abs() < wall.foot_tol_m,
        "foot {foot:?} against the wall's line at the floor, x {foot_x}"
    );
    let mut off: Vec<f64> = wall_pts
        .iter()
        .map(|&p| curve.windows(2).map(|w| segment_distance(p, w[0], w[1])).fold(f64::INFINITY, f64::min))
        .collect();
    let (median, worst) = (percentile(&mut off, 0.5), percentile(&mut off, 1.0));
    println!(
        "{} lower-wall points from the curve: median {:.1} mm, worst {:.1} mm",
        off.len(),
        1e3 * median,
        1e3 * worst
    );
    // the twin's range noise is 4 mm: the median within 4 mm, all within 3 sigma
    assert!(
        !wall.wall_near || (median < 0.004 && worst < 0.012),
        "lower-wall points from the curve: median {median}, worst {worst} m"
    );
}

/// The road's level on a slab of the masonry twin: the median height of
/// its points below -2 m between 1 m and `max_x_m` from the centre line.
fn road_level(pts: &[P2], max_x_m: f64) -> f64 {
    let mut road: Vec<f64> =
        pts.iter().filter(|p| p[1] < -2.0 && p[0].abs() > 1.0 && p[0].abs() < max_x_m).map(|p| p[1]).collect();
    percentile(&mut road, 0.5)
}

/// The curve from its left foot up to `top_y` (40 points or more) within
/// the p95 bound (8 mm) of a wall's line `line_x` (x at y).
fn lowest_metre_on_the_line(c: &LiningCurve, top_y: f64, line_x: &dyn Fn(f64) -> f64, wall: &str) {
    let low: Vec<P2> = c.points_m.iter().copied().take_while(|p| p[1] < top_y).collect();
    let worst = low.iter().map(|p| (p[0] - line_x(p[1])).abs()).fold(0.0, f64::max);
    println!("{} curve points in the lowest metre: at most {:.1} mm from {wall}'s line", low.len(), 1e3 * worst);
    assert!(low.len() >= 40 && worst < 0.008, "{} points, {worst} m from {wall}'s line", low.len());
}

/// The points of a slab's `.xy` fixture (x y per line), `n_points` of them.
fn read_slab(text: &str, n_points: usize) -> Vec<P2> {
    let pts: Vec<P2> = text
        .lines()
        .map(|l| {
            let mut v = l.split_whitespace().map(|t| t.parse::<f64>().unwrap());
            [v.next().unwrap(), v.next().unwrap()]
        })
        .collect();
    assert_eq!(pts.len(), n_points);
    pts
}

/// Least squares `x = a + b y` through `pts` (a wall's line): `x` at `y`.
fn wall_line(pts: &[P2]) -> impl Fn(f64) -> f64 {
    let n = pts.len() as f64;
    let (my, mx) = (pts.iter().map(|p| p[1]).sum::<f64>() / n, pts.iter().map(|p| p[0]).sum::<f64>() / n);
    let b = pts.iter().map(|p| (p[1] - my) * (p[0] - mx)).sum::<f64>()
        / pts.iter().map(|p| (p[1] - my).powi(2)).sum::<f64>();
    move |y| mx + b * (y - my)
}

/// Distance of `p` to the segment `a`-`b` (brute force oracle helper).
fn segment_distance(p: P2, a: P2, b: P2) -> f64 {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let len2 = dx * dx + dy * dy;
    let t = if len2 > 0.0 { (((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / len2).clamp(0.0, 1.0) } else { 0.0 };
    dist(p, [a[0] + t * dx, a[1] + t * dy])
}

#[test]
fn a_kerbs_top_against_the_wall_is_the_floor_though_it_spans_two_bins() {
    // regression (issue 14): the masonry twin with a portal and clutter
    // (`simulate --lining masonry --portal --clutter catenary,cables,lamps`,
    // dense MLS, seed 1), block 1, 32.50 m, the slab the measured model cuts
    // (2 033 points, block frame, 0.1 mm). The left kerb (0.6 m wide, 0.15 m
    // high) stands against the wall; seen from the axis 3 m above it its top
    // spans 2.3 polar bins of 0.29 m of floor each, and the bin at the
    // corner holds the wall down to the road (the twin's lining points
    // behind the kerb), 31.5 degrees below the next: the top's run was its
    // two bins, their surface points 0.28 m apart, short of `floor_run_m`
    // (0.3 m). It was no floor, the road in front of it was, and the curve
    // started at the kerb's edge, ran along its top to the wall and dipped
    // behind it: its first vertex (-3.839, -2.970) m, 0.56 m inside the
    // lining (`--test measured_portal`'s max, 560.1 mm). Oracle, brute force
    // on the same points: the wall's line (x against y, least squares)
    // through its points (x < -4.3 m) from 5 cm above the kerb's top to
    // -1 m; the kerb's top is the median height of the points 0.1-0.5 m in
    // from that line, 0.1 m or more above the road (the median height of
    // the points 1-3 m from the centre line below -2 m) and below -2.5 m.
    // The foot on the kerb's top at the wall, and the curve's lowest metre
    // within the p95 bound (8 mm) of the wall's line.
    let text = include_str!("data/masonry-portal-twin-seed1-block1-32.50m.xy");
    let pts = read_slab(text, 2033);
    let c = extract_lining(&pts, &LiningParams::default()).unwrap();
    let road_y = road_level(&pts, 3.0);
    // the wall's line, first from the points above the kerb's possible top
    let upper: Vec<P2> = pts.iter().filter(|p| p[0] < -4.3 && p[1] > road_y + 0.3 && p[1] < -1.0).copied().collect();
    let first = wall_line(&upper);
    let mut top: Vec<f64> = pts
        .iter()
        .filter(|p| p[0] > first(p[1]) + 0.1 && p[0] < first(p[1]) + 0.5 && p[1] > road_y + 0.1 && p[1] < -2.5)
        .map(|p| p[1])
        .collect();
    assert!(top.len() >= 20, "{} kerb-top points", top.len());
    let top_y = percentile(&mut top, 0.5);
    let wall: Vec<P2> = pts.iter().filter(|p| p[0] < -4.3 && p[1] > top_y + 0.05 && p[1] < -1.0).copied().collect();
    let line_x = wall_line(&wall);
    let foot = c.points_m[0];
    println!(
        "left foot ({:.4}, {:.4}) m; the kerb's top {top_y:.4} m (road {road_y:.4} m), the wall's line there x {:.4} m",
        foot[0],
        foot[1],
        line_x(top_y)
    );
    assert!((foot[1] - top_y).abs() < 0.005, "the foot at {foot:?}, not on the kerb's top at {top_y}");
    assert!((foot[0] - line_x(top_y)).abs() < 0.02, "the foot at {foot:?}, off the wall's line");
    lowest_metre_on_the_line(&c, top_y + 1.0, &line_x, "the wall");
}

#[test]
fn an_overhangs_ceiling_is_followed_not_bridged_by_a_chord() {
    // regression (issue 14): the masonry twin with a portal and clutter
    // (as above), the slabs the measured model cuts (block frame, 0.1 mm).
    // The lay-by (block 1, 24.00 m, 2 093 points): the right wall at x =
    // 4.40 m, the lay-by's wall at 5.40 m, its ceiling 0.07 m below the
    // axis, seen edge-on from it (its 1 m spans 0.25 degrees, in the bins
    // whose outermost surface is the lay-by's wall). The niche (block 0,
    // 15.50 m, 1 537 points): its back wall at x = -4.90 m, its ceiling
    // 0.85 m below the axis, hidden from it behind the wall's corner. Both
    // holes were bridged by a straight chord (a step): (4.394, 0.133) ->
    // (5.368, -0.083) m, 166 mm off the truth, and (-4.893, -0.873) ->
    // (-4.402, -0.589) m, 159 mm. Oracle, brute force on the same points:
    // the ceiling's level, the median height of its points 0.1 m or more
    // from its ends (lay-by: 4.5 < x < 5.3 m, -0.4 < y < 0.3 m; niche:
    // -4.85 < x < -4.45 m, -1.1 < y < -0.6 m); the curve's vertices there
    // within the p95 bound (8 mm) of it.
    for (text, n, x, y) in [
        (include_str!("data/masonry-portal-twin-seed1-block1-24.00m.xy"), 2093, (4.5, 5.3), (-0.4, 0.3)),
        (include_str!("data/masonry-portal-twin-seed1-block0-15.50m.xy"), 1537, (-4.85, -4.45), (-1.1, -0.6)),
    ] {
        let pts = read_slab(text, n);
        let c = extract_lining(&pts, &LiningParams::default()).unwrap();
        let inside = |p: &&P2| p[0] > x.0 && p[0] < x.1 && p[1] > y.0 && p[1] < y.1;
        let mut ceiling: Vec<f64> = pts.iter().filter(inside).map(|p| p[1]).collect();
        assert!(ceiling.len() >= 15, "{} ceiling points", ceiling.len());
        let level = percentile(&mut ceiling, 0.5);
        let on: Vec<f64> = c.points_m.iter().filter(inside).map(|p| p[1] - level).collect();
        let worst = on.iter().fold(0.0f64, |m, d| m.max(d.abs()));
        println!(
            "{} points: the ceiling at {level:.4} m, {} curve vertices over it, at most {:.1} mm off",
            n,
            on.len(),
            1e3 * worst
        );
        assert!(on.len() >= 15 && worst < 0.008, "{} vertices, {worst} m off the ceiling", on.len());
    }
}
