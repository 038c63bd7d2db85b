//! The design-like linings against brute force: every cast against a sphere
//! trace of the distance function, every distance against a dense sampling
//! of the chain, the masonry's crown at the design numbers, the design's
//! break areas against a shoelace polygon, and the best ellipse far off the
//! horseshoe and the masonry (what the ellipse model cannot carry).

#![allow(clippy::unwrap_used, clippy::expect_used)]

use tunnelrecon_geometry::{halir_flusser, odf};
use tunnelrecon_sim::linings::Site;
use tunnelrecon_sim::survey::{DESIGN, MASONRY};
use tunnelrecon_sim::{Lining, Preset, Scenario, Shape, TrueTunnel};

fn tunnel(lining: Lining) -> TrueTunnel {
    Scenario::preset(Preset::Small, lining, 4).tunnel
}

const NEW: [Lining; 4] = [Lining::Polycentric3, Lining::Polycentric5, Lining::Design, Lining::Masonry];

/// Chainages that cut the masonry's features: vault bulge, right-wall
/// bulge, left-wall bulge, niche, lay-by taper and plateau, and plain lining.
const CHAINAGES: [f64; 8] = [7.5, 11.6, 12.4, 15.7, 23.1, 27.0, 3.0, 38.0];

/// First hit by sphere tracing: step by the (unsigned) distance to the
/// lining, which never steps over the first crossing.
fn sphere_trace(t: &TrueTunnel, c: f64, o: [f64; 2], d: [f64; 2]) -> Option<f64> {
    let mut s = 0.0;
    for _ in 0..2_000_000 {
        let p = [o[0] + s * d[0], o[1] + s * d[1]];
        let dist = t.lining_distance_m(c, p).abs();
        if dist < 1e-10 {
            return Some(s);
        }
        s += dist;
        if s > 50.0 {
            return None;
        }
    }
    None
}

#[test]
fn every_new_lining_casts_where_a_sphere_trace_of_its_distance_lands() {
    let origins = [[0.0, 0.0], [-1.5356, 0.9847], [2.0, 0.6803], [0.0, -0.5], [0.3, -1.9]];
    let mut worst = 0.0f64;
    let mut n = 0;
    for lining in NEW.into_iter().chain([Lining::Horseshoe]) {
        let t = tunnel(lining);
        let table = t.arc_table();
        for c in CHAINAGES {
            for o in origins {
                for k in 0..53 {
                    let a = 0.05 + k as f64 * 2.0 * std::f64::consts::PI / 53.0;
                    let d = [a.cos(), a.sin()];
                    let hit = t.cast(&table, c, o, d).unwrap_or_else(|| panic!("{lining:?} c {c}: no hit"));
                    let want = sphere_trace(&t, c, o, d).expect("the trace converges");
                    let err = (hit.range_m - want).abs();
                    assert!(err < 1e-5, "{lining:?} c {c} from {o:?} at {a}: cast {} trace {want}", hit.range_m);
                    // the hit's sigma gives the hit point back
                    if lining != Lining::Horseshoe {
                        let (p, _) = t.lining_at_sigma(&table, c, hit.sigma_m);
                        assert!((p[0] - hit.point[0]).hypot(p[1] - hit.point[1]) < 1e-9);
                    }
                    worst = worst.max(err);
                    n += 1;
                }
            }
        }
    }
    eprintln!("{n} rays, worst cast vs sphere trace {:.2e} mm", worst * 1e3);
}

#[test]
fn every_new_lining_is_closed_and_its_distance_matches_dense_sampling() {
    let mut worst = 0.0f64;
    for lining in NEW {
        let t = tunnel(lining);
        for c in CHAINAGES {
            let ch = t.chain_at(c);
            assert!(ch.max_gap_m(true) < 1e-9, "{lining:?} c {c}: gap {}", ch.max_gap_m(true));
            let len = ch.length_m();
            // brute force: the chain sampled every 2 mm, refined every micrometre around the best
            let brute = |q: [f64; 2]| {
                let dist = |s: f64| {
                    let (p, _) = ch.point_at_sigma(s);
                    (p[0] - q[0]).hypot(p[1] - q[1])
                };
                let n = (len / 0.002) as usize;
                let (mut best_s, mut best) = (0.0, f64::INFINITY);
                for i in 0..n {
                    let s = i as f64 * len / n as f64;
                    if dist(s) < best {
                        (best_s, best) = (s, dist(s));
                    }
                }
                for i in 0..=8000 {
                    let s = best_s - 0.004 + i as f64 * 1e-6;
                    best = best.min(dist(s));
                }
                best
            };
            for k in 0..40 {
                let sigma = len * (k as f64 + 0.37) / 40.0;
                let (p, nrm) = ch.point_at_sigma(sigma);
                for delta in [-0.2, -0.01, 0.003, 0.15] {
                    let q = [p[0] + delta * nrm[0], p[1] + delta * nrm[1]];
                    let got = t.lining_distance_m(c, q);
                    let want = brute(q);
                    assert!((got.abs() - want).abs() < 1e-5, "{lining:?} c {c} sigma {sigma}: {got} vs {want}");
                    if (want - delta.abs()).abs() < 1e-6 {
                        assert_eq!(got.signum(), delta.signum(), "{lining:?} c {c} sigma {sigma} delta {delta}");
                    }
                    worst = worst.max((got.abs() - want).abs());
                }
            }
        }
    }
    eprintln!("worst distance vs dense sampling {:.2e} mm", worst * 1e3);
}

#[test]
fn polycentric_arches_are_tangent_continuous() {
    for lining in [Lining::Polycentric3, Lining::Polycentric5] {
        let t = tunnel(lining);
        let ch = t.chain_at(0.0);
        let segs = ch.segs();
        for k in 0..segs.len() {
            let (a, b) = (&segs[k], &segs[(k + 1) % segs.len()]);
            let (_, na) = a.point_at(a.length_m());
            let (_, nb) = b.point_at(0.0);
            assert!((na[0] - nb[0]).hypot(na[1] - nb[1]) < 1e-12, "{lining:?} joint {k}");
        }
    }
}

#[test]
fn the_masonry_crown_rises_by_the_design_numbers() {
    let t = tunnel(Lining::Masonry);
    // springline 0.8 m + 0.5 m * smoothstep(c / 50 m) + vault radius 4.4 m
    for (c, want) in [(0.0, 5.2), (25.0, 5.45), (40.0, 0.8 + 0.5 * 0.896 + 4.4)] {
        let crown = t.section(c).b_m;
        assert!((crown - want).abs() < 1e-9, "crown at {c} m: {crown} vs {want}");
    }
    // the lay-by's plateau: the right wall 1 m out; the niche: the left wall 0.5 m in
    let y = -1.0;
    assert!((t.half_width_at(c_plateau(), y) - 5.4).abs() < 1e-9);
    assert!((t.half_width_at_left(15.7, y) - 4.9).abs() < 1e-9);
    assert!((t.half_width_at_left(14.9, y) - 4.4).abs() < 1e-9);
    // the right-wall bulge at its peak: 40 mm out at its centre height
    let b = MASONRY.bulges[0];
    assert_eq!(b.site, Site::RightWall);
    assert!((t.half_width_at(b.chainage_m, b.centre) - (4.4 + b.depth_m)).abs() < 1e-9);
}

fn c_plateau() -> f64 {
    0.5 * (MASONRY.layby.from_m + MASONRY.layby.to_m)
}

#[test]
fn the_design_break_areas_match_a_shoelace_polygon() {
    let (over, under) = DESIGN.break_areas_m2().unwrap();
    let shoelace = |ch: &tunnelrecon_sim::chain::Chain| {
        let n = (ch.length_m() / 0.0005) as usize;
        let pts: Vec<[f64; 2]> = (0..n).map(|i| ch.point_at_sigma(i as f64 * ch.length_m() / n as f64).0).collect();
        0.5 * (0..n).map(|i| pts[i][0] * pts[(i + 1) % n][1] - pts[(i + 1) % n][0] * pts[i][1]).sum::<f64>()
    };
    let built = shoelace(&DESIGN.chain().unwrap());
    let design = shoelace(&DESIGN.design_chain().unwrap());
    // both breaks together (they do not touch): built - design = over - under
    assert!((built - design - (over - under)).abs() < 1e-6, "{} vs {}", built - design, over - under);
    // the breaks' sizes in closed form about the 6.5 m wall arc's centre: two
    // ramp triangles (R (R+d) sin(ramp/R) / 2 each) and the plateau's sector,
    // less the base arc's sector
    let r = 6.5f64;
    let exact = |d: f64, plateau: f64, ramp: f64| {
        let phi = ramp / r;
        r * (r + d) * phi.sin() + 0.5 * (r + d).powi(2) * plateau / r - 0.5 * r * r * (plateau / r + 2.0 * phi)
    };
    let (want_over, want_under) = (exact(0.08, 2.0, 0.2), -exact(-0.03, 3.0, 0.2));
    assert!((over - want_over).abs() < 1e-9, "over {over} vs {want_over}");
    assert!((under - want_under).abs() < 1e-9, "under {under} vs {want_under}");
    // the built lining is the design moved by the breaks: +80 mm / -30 mm at their plateaus
    let t = tunnel(Lining::Design);
    let d = DESIGN.design_chain().unwrap();
    let (mut max_out, mut max_in) = (0.0f64, 0.0f64);
    let ch = t.chain_at(0.0);
    for i in 0..20000 {
        let (p, _) = ch.point_at_sigma(i as f64 * ch.length_m() / 20000.0);
        let dev = d.signed_distance_m(p);
        max_out = max_out.max(dev);
        max_in = max_in.min(dev);
    }
    assert!((max_out - 0.08).abs() < 1e-9 && (max_in + 0.03).abs() < 1e-9, "{max_out} {max_in}");
    eprintln!("over-break {over:.5} m2, under-break {under:.5} m2");
}

fn best_ellipse_rms(t: &TrueTunnel, c: f64) -> f64 {
    let ch_len = t.chain_at(c).length_m();
    let table = t.arc_table();
    let pts: Vec<[f64; 2]> = match t.shape {
        Shape::Horseshoe { .. } => (0..20000)
            .map(|i| t.lining_point(c, i as f64 * 2.0 * std::f64::consts::PI / 20000.0).0)
            .filter(|p| p[1] >= t.road_y_m)
            .collect(),
        _ => (0..4000)
            .map(|i| t.lining_at_sigma(&table, c, i as f64 * ch_len / 4000.0).0)
            .filter(|p| p[1] >= t.road_y_m)
            .collect(),
    };
    let start = halir_flusser::fit(&pts).unwrap();
    let fit = odf::fit(&pts, None, start, &odf::OdfParams::default()).unwrap();
    fit.mse_m2.sqrt()
}

#[test]
fn the_best_ellipse_is_at_least_50_mm_rms_off_the_railway_horseshoe_and_the_masonry() {
    // the horseshoe of the paper-era presets (`Lining::Horseshoe`) is only
    // 13 mm off; the railway horseshoe is the 3-centre arch
    for (lining, c) in [(Lining::Polycentric3, 10.0), (Lining::Masonry, 5.0), (Lining::Masonry, 27.0)] {
        let rms = best_ellipse_rms(&tunnel(lining), c);
        eprintln!("{lining:?} at {c} m: best ellipse {:.1} mm rms off", rms * 1e3);
        assert!(rms >= 0.05, "{lining:?} at {c}: {rms}");
    }
}

#[test]
fn truth_json_carries_the_new_linings_whole() {
    for lining in NEW {
        let t = tunnel(lining);
        let text = serde_json::to_string(&t).unwrap();
        assert!(text.contains("\"horseshoe\":null,\"lining\":{"), "{text}");
        assert_eq!(serde_json::from_str::<TrueTunnel>(&text).unwrap(), t);
    }
}

#[test]
fn impossible_linings_are_errors_that_name_the_parameter() {
    use tunnelrecon_sim::linings::Polycentric;
    for lining in NEW {
        assert_eq!(tunnel(lining).shape.validate(), Ok(()), "{lining:?}");
    }
    let bad = Polycentric::Three {
        crown_radius_m: 4.5,
        side_radius_m: 20.0,
        crown_junction_deg: -20.0,
        invert_junction_deg: -12.0,
    };
    let e = Shape::Polycentric { arch: bad, crown_centre_m: [0.0, 0.0] }.validate().unwrap_err();
    assert!(e.contains("junction -12"), "{e}");
    let mut d = DESIGN;
    d.over_break.plateau_m = 7.0;
    let e = Shape::Design { design: d }.validate().unwrap_err();
    assert!(e.contains("over_break"), "{e}");
    let mut m = MASONRY;
    m.niche.height_m = 4.0;
    let e = Shape::Masonry { masonry: m }.validate().unwrap_err();
    assert!(e.contains("niche"), "{e}");
}

#[test]
fn targets_on_the_new_linings_recast_through_the_true_pose_hit_their_true_points() {
    use tunnelrecon_sim::survey::{true_pixel_of, true_world_of_pixel};
    for lining in NEW {
        let s = Scenario::preset(Preset::Small, lining, 11);
        let table = s.tunnel.arc_table();
        let mut n = 0;
        for im in &s.images {
            for tg in &s.features.targets {
                let Some((i, k)) = true_pixel_of(&s, &table, im, tg.centre[0], tg.centre[1]) else { continue };
                let (p, _) = s.tunnel.lining_at_sigma(&table, tg.centre[1], tg.centre[0]);
                let want = s.tunnel.to_world(p[0], tg.centre[1], p[1]);
                let got = true_world_of_pixel(&s, &table, im, i, k).expect("the target is on the lining");
                let err = ((0..3).map(|j| (got[j] - want[j]).powi(2)).sum::<f64>()).sqrt();
                assert!(err < 1e-5, "{lining:?}: {} in {}: {err} m", tg.id, im.id);
                n += 1;
            }
        }
        // every image sees its own eight targets
        assert!(n >= 32, "{lining:?}: {n}");
    }
}
