use super::*;
use crate::profile::check_profile_contract;
use crate::rng::Rng;
use crate::Ellipse;
use proptest::prelude::*;

fn arc(c: P2, r: f64, from_deg: f64, to_deg: f64) -> Element {
    Element::Arc { centre_m: c, radius_m: r, from_deg, to_deg }
}
fn line(a: P2, b: P2) -> Element {
    Element::Line { from_m: a, to_m: b }
}
fn closed(element: Vec<Element>) -> DesignTemplate {
    DesignTemplate { closed: true, element }
}

/// The horseshoe of the module docs: crown R 5, walls R 6 about (-+1, 0), feet at y = -3.
fn doc_horseshoe(invert_radius_m: Option<f64>) -> DesignProfile {
    horseshoe(&HorseshoeParams { crown_radius_m: 5.0, wall_radius_m: 6.0, foot_y_m: -3.0, invert_radius_m }).unwrap()
}

#[test]
fn a_circle_template_is_the_ellipse_circle_on_every_contract_method() {
    let (x0, y0, r) = (0.31, -0.42, 5.2);
    let e = Ellipse::circle(x0, y0, r).unwrap();
    let one = DesignProfile::new(closed(vec![arc([0.0, 0.0], r, -90.0, 270.0)])).unwrap();
    let four = DesignProfile::new(closed(vec![
        arc([0.0, 0.0], r, 0.0, 90.0),
        arc([0.0, 0.0], r, 90.0, 180.0),
        arc([0.0, 0.0], r, 180.0, 270.0),
        arc([0.0, 0.0], r, 270.0, 360.0),
    ]))
    .unwrap();
    for d in [one.placed([x0, y0], 0.0).unwrap(), four.translated([x0, y0])] {
        let (p, e): (&dyn Profile, &dyn Profile) = (&d, &e);
        assert!((p.perimeter_m() - e.perimeter_m()).abs() < 1e-9, "{} {}", p.perimeter_m(), e.perimeter_m());
        for k in 0..4 {
            for a in 0..2 {
                assert!((p.bounding_box()[a][k % 2] - e.bounding_box()[a][k % 2]).abs() < 1e-9);
            }
        }
        let mut rng = Rng::new(5);
        for _ in 0..500 {
            let q = [x0 + rng.uniform(-8.0, 8.0), y0 + rng.uniform(-8.0, 8.0)];
            assert!((p.signed_distance_m(q) - e.signed_distance_m(q)).abs() < 1e-9, "{q:?}");
            let (sa, sb) = (p.arc_of(q), e.arc_of(q));
            let da = (sa - sb).abs();
            assert!(da.min(e.perimeter_m() - da) < 1e-9, "arc of {q:?}: {sa} vs {sb}");
            let s = rng.uniform(-40.0, 40.0);
            let ((pa, na), (pb, nb)) = (p.point_at_arc(s), e.point_at_arc(s));
            assert!(dist(pa, pb) < 1e-9 && dist(na, nb) < 1e-9, "at arc {s}: {pa:?} vs {pb:?}");
            assert!(dist(p.normal_at(pa), nb) < 1e-9);
            let inside = [x0 + rng.uniform(-3.0, 3.0), y0 + rng.uniform(-3.0, 3.0)];
            let dir = [rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 1.0)];
            let (hp, he) = (p.cast(inside, dir).unwrap(), e.cast(inside, dir).unwrap());
            assert!((hp.range_m - he.range_m).abs() < 1e-9 && dist(hp.point, he.point) < 1e-9);
            assert!(dist(hp.normal, he.normal) < 1e-9);
            let da = (hp.arc_m - he.arc_m).abs();
            assert!(da.min(e.perimeter_m() - da) < 1e-9);
            let floor = y0 + rng.uniform(-5.1, 5.1);
            let (fa, fb) = (p.arcs_above(floor).unwrap(), e.arcs_above(floor).unwrap());
            assert!((fa.0 - fb.0).abs() < 1e-9 && (fa.1 - fb.1).abs() < 1e-9, "{fa:?} {fb:?}");
        }
        assert!(p.arcs_above(y0 + r + 0.1).is_none() && p.arcs_above(y0 - r - 0.1).is_none());
        assert!((d.area_m2() - PI * r * r).abs() < 1e-9);
    }
}

#[test]
fn the_horseshoes_perimeter_area_and_joints_are_closed_form() {
    let (r, rw, fy, ri) = (5.0f64, 6.0f64, -3.0f64, 8.0f64);
    let closed = doc_horseshoe(Some(ri));
    // walls about (-+1, 0) from -30 deg to the springing
    let wall_angle = (fy / rw).asin();
    let foot_x = (r - rw) + rw * wall_angle.cos();
    let invert_half = (foot_x / ri).asin();
    let want = PI * r + 2.0 * rw * wall_angle.abs() + 2.0 * ri * invert_half;
    assert!((closed.perimeter_m() - want).abs() < 1e-9, "{} vs {want}", closed.perimeter_m());
    let open = doc_horseshoe(None);
    assert!((open.perimeter_m() - (want - 2.0 * ri * invert_half + 2.0 * foot_x)).abs() < 1e-9);
    // area: the shoelace of a fine outline (the polygon's deficit is below 1e-5 m^2 at 20 000 points)
    for d in [&closed, &open] {
        let pts = d.outline(20_000);
        let shoelace: f64 = pts.windows(2).map(|w| 0.5 * cross(w[0], w[1])).sum();
        assert!((d.area_m2() - shoelace).abs() < 1e-4, "{} vs {shoelace}", d.area_m2());
    }
    // the arc origin: straight below the axis (closed), the chord's middle (open)
    let below = ri - (ri * ri - foot_x * foot_x).sqrt();
    assert!(dist(closed.point_at_arc(0.0).0, [0.0, fy - below]) < 1e-9);
    assert!(dist(open.point_at_arc(0.0).0, [0.0, fy]) < 1e-9);
    let (lo, hi) = open.lining_arcs();
    assert!((lo - foot_x).abs() < 1e-12 && (hi - (open.perimeter_m() - foot_x)).abs() < 1e-12);
    // joints: tangent at the springing, kinks of (acos(x_f / R_i) + wall angle) at the feet
    let kink = (foot_x / ri).acos() + wall_angle;
    let j = closed.joints();
    assert_eq!(j.iter().map(|j| j.element).collect::<Vec<_>>(), vec![2, 3, 4, 1]);
    for (joint, turn) in j.iter().zip([0.0, 0.0, kink, kink]) {
        assert!((joint.turn_rad - turn).abs() < 1e-12, "{joint:?} vs {turn}");
    }
    // the right foot (element 1 starts there) at its arc
    assert!(dist(closed.point_at_arc(j[3].arc_m).0, [foot_x, fy]) < 1e-9);
    assert_eq!(open.joints().len(), 2);
}

#[test]
fn the_open_templates_chord_is_no_lining() {
    let open = doc_horseshoe(None).placed([0.2, 1.0], 0.0).unwrap();
    // a ray down through the track bed: no hit; up: the crown
    assert_eq!(open.ray_param([0.2, 1.0], [0.1, -1.0]), None);
    let up = open.cast([0.2, 1.0], [0.0, 1.0]).unwrap();
    assert!((up.range_m - 5.0).abs() < 1e-12);
    // the chord is part of the closed curve, for inside/outside
    assert!(open.contains([0.2, -1.9]) && !open.contains([0.2, -2.1]));
    let (lo, hi) = open.lining_arcs();
    assert!(lo < up.arc_m && up.arc_m < hi);
}

#[test]
fn a_template_reads_and_writes_as_the_documented_keys() {
    // the module docs' TOML example, as the JSON that the same serde reads
    let doc = r#"{"closed": false, "element": [
        {"kind": "arc", "centre_m": [-1.0, 0.0], "radius_m": 6.0, "from_deg": -30.0, "to_deg": 0.0},
        {"kind": "arc", "centre_m": [0.0, 0.0], "radius_m": 5, "from_deg": 0, "to_deg": 180},
        {"kind": "arc", "centre_m": [1.0, 0.0], "radius_m": 6.0, "from_deg": 180.0, "to_deg": 210.0}]}"#;
    let t: DesignTemplate = serde_json::from_str(doc).unwrap();
    let d = DesignProfile::new(t).unwrap();
    let h = doc_horseshoe(None);
    assert!((d.perimeter_m() - h.perimeter_m()).abs() < 1e-12);
    for k in 0..50 {
        let s = k as f64 * 0.7;
        assert!(dist(d.point_at_arc(s).0, h.point_at_arc(s).0) < 1e-12);
    }
    // a placed profile: the template and its placement, read back to the same bits
    let placed = doc_horseshoe(Some(9.0)).placed([0.013, -0.251], 0.0021).unwrap();
    let json = serde_json::to_string(&placed).unwrap();
    assert!(json.starts_with(r#"{"closed":true,"element":[{"kind":"arc","centre_m":"#), "{json}");
    assert!(json.contains(r#""offset_m":[0.013,-0.251],"rotation_rad":0.0021"#), "{json}");
    assert_eq!(serde_json::from_str::<DesignProfile>(&json).unwrap(), placed);
    // reading checks the template
    let bad = json.replace(r#""radius_m":9.0"#, r#""radius_m":0.0"#);
    let msg = serde_json::from_str::<DesignProfile>(&bad).unwrap_err().to_string();
    assert!(msg.contains("element 4 (arc) has radius_m = 0"), "{msg}");
}

/// Winding-number inside test and distance of a dense polygon: the brute-force oracle.
fn brute_signed_distance(poly: &[P2], p: P2) -> f64 {
    let mut d = f64::INFINITY;
    let mut winding = 0i32;
    for w in poly.windows(2) {
        let (a, b) = (w[0], w[1]);
        let e = [b[0] - a[0], b[1] - a[1]];
        let t = (((p[0] - a[0]) * e[0] + (p[1] - a[1]) * e[1]) / dot(e, e)).clamp(0.0, 1.0);
        d = d.min(dist(p, [a[0] + t * e[0], a[1] + t * e[1]]));
        let side = cross(e, [p[0] - a[0], p[1] - a[1]]);
        if a[1] <= p[1] && b[1] > p[1] && side > 0.0 {
            winding += 1;
        } else if a[1] > p[1] && b[1] <= p[1] && side < 0.0 {
            winding -= 1;
        }
    }
    if winding != 0 {
        -d
    } else {
        d
    }
}

#[test]
fn a_niche_and_a_bulge_match_the_brute_force_oracle() {
    // a box with a round roof, an outward semicircular niche in the right wall
    // (counter-clockwise arc, concave corners) and an inward bulge on the left
    // wall (a clockwise arc)
    let t = closed(vec![
        line([3.0, -2.0], [3.0, -0.5]),
        arc([3.0, 0.0], 0.5, -90.0, 90.0),
        line([3.0, 0.5], [3.0, 1.0]),
        arc([0.0, 1.0], 3.0, 0.0, 180.0),
        line([-3.0, 1.0], [-3.0, 0.4]),
        arc([-3.0, 0.0], 0.4, 90.0, -90.0),
        line([-3.0, -0.4], [-3.0, -2.0]),
        line([-3.0, -2.0], [3.0, -2.0]),
    ]);
    let d = DesignProfile::new(t).unwrap().placed([0.4, -0.3], 0.2).unwrap();
    let turns: Vec<f64> = d.joints().iter().map(|j| j.turn_rad.to_degrees()).collect();
    let want = [-90.0, -90.0, 0.0, 0.0, 90.0, 90.0, 90.0, 90.0];
    assert!(turns.iter().zip(want).all(|(a, b)| (a - b).abs() < 1e-9), "{turns:?}");
    let per = d.perimeter_m();
    assert!((per - (1.5 + 0.5 * PI + 0.5 + 3.0 * PI + 0.6 + 0.4 * PI + 1.6 + 6.0)).abs() < 1e-9);
    assert!((d.area_m2() - (6.0 * 3.0 + 0.5 * PI * 9.0 + 0.5 * PI * 0.25 - 0.5 * PI * 0.16)).abs() < 1e-9);
    // the oracle's polygon: every piece sampled from end to end (a corner is a vertex)
    let mut poly: Vec<P2> = d
        .pieces
        .iter()
        .flat_map(|pc| {
            let m = (pc.len_m / 5e-4).ceil() as usize;
            (0..m).map(move |k| pc.seg.at(pc.len_m * k as f64 / m as f64).0)
        })
        .collect();
    poly.push(poly[0]);
    let mut rng = Rng::new(8);
    let [[xl, xh], [yl, yh]] = d.bounding_box();
    for _ in 0..400 {
        let p = [rng.uniform(xl - 1.0, xh + 1.0), rng.uniform(yl - 1.0, yh + 1.0)];
        let (got, want) = (d.signed_distance_m(p), brute_signed_distance(&poly, p));
        // the polygon's chords are within r (1 - cos(h / 2r)) = 0.08 um of the arcs
        assert!((got - want).abs() < 1e-6, "{p:?}: {got} vs {want}");
        // a cast from inside: on the curve, and inside all the way to the hit (by the
        // signed distance just checked against the oracle)
        let inside = [0.4 + rng.uniform(-2.0, 2.0), -0.3 + rng.uniform(-1.0, 1.0)];
        let dir = [rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 1.0)];
        let hit = d.cast(inside, dir).unwrap();
        assert!(d.signed_distance_m(hit.point).abs() < 1e-9 && hit.normal[0] * dir[0] + hit.normal[1] * dir[1] > 0.0);
        let unit = [dir[0] / dir[0].hypot(dir[1]), dir[1] / dir[0].hypot(dir[1])];
        let mut r = 0.0;
        while r < hit.range_m - 1e-3 {
            assert!(d.signed_distance_m([inside[0] + r * unit[0], inside[1] + r * unit[1]]) < 0.0);
            r += 1e-3;
        }
        let (q, _) = d.point_at_arc(hit.arc_m);
        assert!(dist(q, hit.point) < 1e-9);
    }
}

#[test]
fn a_design_profile_is_one_variant_of_an_internally_tagged_record() {
    // what `ProfileModel::Design(DesignProfile)` with `#[serde(tag = "model")]` does
    #[derive(Debug, PartialEq, Serialize, Deserialize)]
    #[serde(tag = "model", rename_all = "lowercase")]
    enum Model {
        Design(DesignProfile),
    }
    let m = Model::Design(road_design().placed([0.1, -0.2], 0.0).unwrap());
    let json = serde_json::to_string(&m).unwrap();
    assert!(json.starts_with(r#"{"model":"design","closed":true,"element":[{"kind":"arc""#), "{json}");
    // through serde's buffered content serde_json parses floats to within an ulp or
    // so (without its float_roundtrip feature), as for the ellipse's records
    let Model::Design(back) = serde_json::from_str::<Model>(&json).unwrap();
    let Model::Design(d) = &m;
    assert!((back.perimeter_m() - d.perimeter_m()).abs() < 1e-12);
    for k in 0..100 {
        let s = k as f64 * 0.3;
        assert!(dist(back.point_at_arc(s).0, d.point_at_arc(s).0) < 1e-12);
    }
}

fn err(t: DesignTemplate) -> String {
    DesignProfile::new(t).unwrap_err().to_string()
}

#[test]
fn bad_templates_give_named_errors() {
    // a box with a rounded roof: right wall, roof arc, left wall, invert
    let good = vec![
        line([3.0, -2.0], [3.0, 1.0]),
        arc([0.0, 1.0], 3.0, 0.0, 180.0),
        line([-3.0, 1.0], [-3.0, -2.0]),
        line([-3.0, -2.0], [3.0, -2.0]),
    ];
    assert!(DesignProfile::new(closed(good.clone())).is_ok());
    // element 3 (arc) after element 2 (line): the arc starts 12.4 mm off
    let t = closed(vec![
        line([3.0, -2.0], [3.0, 0.0]),
        line([3.0, 0.0], [3.0, 1.0]),
        arc([0.0, 1.0], 3.0124, 0.0, 180.0),
        line([-3.0124, 1.0], [-3.0, -2.0]),
        line([-3.0, -2.0], [3.0, -2.0]),
    ]);
    assert_eq!(err(t), "design template: element 3 (arc) does not meet element 2 (line): gap 12.4 mm");
    let mut open_end = good.clone();
    open_end[3] = line([-3.0, -2.0], [2.99, -2.0]);
    let msg = err(closed(open_end.clone()));
    assert!(msg.contains("element 4 (line) does not meet element 1 (line): gap 10.0 mm"), "{msg}");
    assert!(msg.contains("set closed = false"), "{msg}");
    let mut just_off = good.clone();
    just_off[3] = line([-3.0, -2.0], [2.99988, -2.0]);
    assert!(err(closed(just_off)).contains("gap 0.12 mm"));
    // the same chain declared open is an open lining (closed by its chord)
    let open = DesignProfile::new(DesignTemplate { closed: false, element: good[..3].to_vec() }).unwrap();
    assert!(!open.is_closed() && (open.perimeter_m() - (12.0 + 3.0 * PI)).abs() < 1e-9);
    let mut zero = good.clone();
    zero[1] = arc([0.0, 1.0], 0.0, 0.0, 180.0);
    assert!(err(closed(zero)).contains("element 2 (arc) has radius_m = 0: the radius must be positive"));
    let mut nan = good.clone();
    nan[2] = line([-3.0, f64::NAN], [-3.0, -2.0]);
    assert!(err(closed(nan)).contains("element 3 (line) has a non-finite coordinate"));
    let mut nan_arc = good.clone();
    nan_arc[1] = arc([0.0, 1.0], 3.0, f64::NAN, 180.0);
    assert!(err(closed(nan_arc)).contains("element 2 (arc) has a non-finite value"));
    let mut sweep = good.clone();
    sweep[1] = arc([0.0, 1.0], 3.0, 0.0, 540.0);
    assert!(err(closed(sweep)).contains("element 2 (arc) sweeps 540 deg"));
    let mut short = good.clone();
    short.insert(1, line([3.0, 1.0], [3.0, 1.0]));
    assert!(err(closed(short)).contains("element 2 (line) is 0.000 mm long"));
    let clockwise: Vec<Element> = good
        .iter()
        .rev()
        .map(|e| match *e {
            Element::Line { from_m, to_m } => line(to_m, from_m),
            Element::Arc { centre_m, radius_m, from_deg, to_deg } => arc(centre_m, radius_m, to_deg, from_deg),
        })
        .collect();
    assert!(err(closed(clockwise)).contains("run clockwise"));
    let moved: Vec<Element> = good
        .iter()
        .map(|e| match *e {
            Element::Line { from_m, to_m } => line([from_m[0] + 9.0, from_m[1]], [to_m[0] + 9.0, to_m[1]]),
            Element::Arc { centre_m, radius_m, from_deg, to_deg } => {
                arc([centre_m[0] + 9.0, centre_m[1]], radius_m, from_deg, to_deg)
            }
        })
        .collect();
    assert!(err(closed(moved)).contains("the design axis (0, 0) is not inside"));
    assert!(err(closed(vec![])).contains("no elements"));
    assert!(err(DesignTemplate { closed: false, element: good.clone() }).contains("feet coincide"));
    let back = vec![line([0.0, -1.0], [2.0, -1.0]), line([2.0, -1.0], [1.0, -1.0])];
    assert!(err(DesignTemplate { closed: false, element: back }).contains("element 2 (line) turns back on element 1"));
    // design shapes: parameters the walls cannot reach
    let feet =
        horseshoe(&HorseshoeParams { crown_radius_m: 5.0, wall_radius_m: 6.0, foot_y_m: -7.0, invert_radius_m: None });
    assert!(matches!(feet, Err(GeometryError::InvalidParameter { name: "foot_y_m", .. })), "{feet:?}");
    let inv = horseshoe(&HorseshoeParams {
        crown_radius_m: 5.0,
        wall_radius_m: 6.0,
        foot_y_m: -3.0,
        invert_radius_m: Some(4.0),
    });
    assert!(matches!(inv, Err(GeometryError::InvalidParameter { name: "invert_radius_m", .. })), "{inv:?}");
    let j = polycentric5(&Polycentric5Params {
        crown_radius_m: 6.0,
        haunch_radius_m: 3.0,
        wall_radius_m: 5.0,
        crown_junction_deg: 40.0,
        wall_junction_deg: 50.0,
        foot_y_m: -2.0,
        invert_radius_m: None,
    });
    assert!(matches!(j, Err(GeometryError::InvalidParameter { name: "wall_junction_deg", .. })), "{j:?}");
}

/// A random valid polycentric template (3- or 5-centre, or a horseshoe), with or without invert.
fn template() -> impl Strategy<Value = DesignProfile> {
    (0..3usize, 3.0..7.0f64, 0.5..1.8f64, 0.4..0.9f64, 1.0..2.5f64, 0.0..60.0f64, 0.1..0.9f64, 0.05..0.9f64)
        .prop_flat_map(|t| (Just(t), prop_oneof![Just(None), (1.1..4.0f64).prop_map(Some)]))
        .prop_filter_map("walls that reach their feet", |((kind, r1, k2, k_haunch, k_wall, j, f_j, f_foot), inv)| {
            // the feet between the wall arc's bottom and the lowest junction, as a fraction
            let build = |foot_y: f64, invert: Option<f64>| match kind {
                0 => horseshoe(&HorseshoeParams {
                    crown_radius_m: r1,
                    wall_radius_m: r1 * k2.max(1.0),
                    foot_y_m: foot_y,
                    invert_radius_m: invert,
                }),
                1 => polycentric3(&Polycentric3Params {
                    crown_radius_m: r1,
                    side_radius_m: r1 * k2,
                    junction_deg: j,
                    foot_y_m: foot_y,
                    invert_radius_m: invert,
                }),
                _ => polycentric5(&Polycentric5Params {
                    crown_radius_m: r1,
                    haunch_radius_m: r1 * k_haunch,
                    wall_radius_m: r1 * k_haunch * k_wall,
                    crown_junction_deg: 20.0 + j,
                    wall_junction_deg: (20.0 + j) * f_j - 10.0,
                    foot_y_m: foot_y,
                    invert_radius_m: invert,
                }),
            };
            let foot_y = -r1 * (0.2 + 0.6 * f_foot);
            let open = build(foot_y, None).ok()?;
            let half_width = open.pieces[0].len_m;
            build(foot_y, inv.map(|k| k * half_width)).ok()
        })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(96))]
    #[test]
    fn polycentric_templates_meet_the_profile_contract(d in template(), s in -80.0..80.0f64, ray in 0.05..3.09f64,
            any_ray in -3.2..3.2f64, f in -0.4..0.4f64, ox in -3.0..3.0f64, oy in -3.0..3.0f64, rot in -0.3..0.3f64) {
        let p = d.placed([ox, oy], rot).unwrap();
        // inside: near the design axis; the ray upward in the template's frame (an open
        // template's chord gives no hit, by design)
        let inside = [ox + f, oy + 0.5 * f];
        prop_assert_eq!(check_profile_contract(&p, inside, s, ray + rot), Ok(()));
        if p.is_closed() {
            prop_assert_eq!(check_profile_contract(&p, inside, s, any_ray), Ok(()));
        }
        // the area is the shoelace of the outline
        let pts = p.outline(4000);
        let shoelace: f64 = pts.windows(2).map(|w| 0.5 * cross(w[0], w[1])).sum();
        prop_assert!((p.area_m2() - shoelace).abs() < 2e-3 * p.area_m2(), "{} {}", p.area_m2(), shoelace);
        // and the chord: no hit straight down from the axis of an open template
        if !p.is_closed() {
            prop_assert_eq!(p.ray_param([ox, oy], [rot.sin(), -rot.cos()]), None);
        }
    }
}

/// A 5-centre road-tunnel design with an invert.
fn road_design() -> DesignProfile {
    polycentric5(&Polycentric5Params {
        crown_radius_m: 5.6,
        haunch_radius_m: 3.4,
        wall_radius_m: 6.5,
        crown_junction_deg: 55.0,
        wall_junction_deg: 10.0,
        foot_y_m: -2.2,
        invert_radius_m: Some(11.0),
    })
    .unwrap()
}

/// Points on the placed design's lining above its feet (the invert under the
/// road is not measured), `n` of them, noise `sigma_m` along the normal,
/// displaced by `d(arc)` along the normal, plus `clutter` points 0.2-2.5 m inside.
fn section(placed: &DesignProfile, n: usize, sigma_m: f64, clutter: f64, d: impl Fn(f64) -> f64) -> Vec<P2> {
    let mut rng = Rng::new(14);
    let j = placed.joints();
    let (lo, hi) = (j[j.len() - 1].arc_m, j[j.len() - 2].arc_m);
    let mut pts = Vec::new();
    for k in 0..n {
        let s = lo + (hi - lo) * (k as f64 + 0.5) / n as f64;
        let (q, nrm) = placed.point_at_arc(s);
        let off = d(s) + rng.gauss(0.0, sigma_m);
        pts.push([q[0] + off * nrm[0], q[1] + off * nrm[1]]);
        if rng.next_f64() < clutter {
            let (q, nrm) = placed.point_at_arc(rng.uniform(lo, hi));
            let depth = rng.uniform(0.2, 2.5);
            pts.push([q[0] - depth * nrm[0], q[1] - depth * nrm[1]]);
        }
    }
    pts
}

#[test]
fn placement_recovers_a_known_offset_through_noise_and_clutter() {
    let design = road_design();
    let truth = [0.137, -0.262];
    let pts = section(&design.placed(truth, 0.0).unwrap(), 3000, 0.002, 0.11, |_| 0.0);
    let n_clutter = pts.len() - 3000;
    assert!(n_clutter > 270, "{n_clutter} clutter points");
    let fit = place(&design, &pts, &PlaceParams::default()).unwrap();
    let err_m = dist(fit.offset_m, truth);
    eprintln!(
        "placement: offset error {:.3} mm, rms {:.2} mm, {} of {} inliers, {} rounds",
        err_m * 1e3,
        fit.rms_m * 1e3,
        fit.n_inliers,
        fit.n_points,
        fit.rounds
    );
    assert!(err_m < 0.002, "offset {:?} vs {truth:?}", fit.offset_m);
    assert_eq!((fit.rotation_rad, fit.std_rotation_rad), (0.0, 0.0));
    // the standard deviations: 2 mm of noise over some 3000 points in every direction
    for a in 0..2 {
        assert!((fit.offset_m[a] - truth[a]).abs() < 4.0 * fit.std_offset_m[a]);
        assert!((2e-5..2e-4).contains(&fit.std_offset_m[a]), "{:?}", fit.std_offset_m);
    }
    assert!((fit.rms_m - 0.002).abs() < 0.0005, "rms {}", fit.rms_m);
    assert!(fit.n_inliers > 2900 && fit.n_inliers < 3000 + n_clutter / 10, "{}", fit.n_inliers);
    assert_eq!(fit.profile, design.placed(fit.offset_m, 0.0).unwrap());
    // with the rotation free, a turned section
    let turned = section(&design.placed(truth, 0.015).unwrap(), 3000, 0.002, 0.11, |_| 0.0);
    let fit = place(&design, &turned, &PlaceParams { rotation: true, ..PlaceParams::default() }).unwrap();
    eprintln!(
        "placement with rotation: offset error {:.3} mm, rotation error {:.3} mrad (std {:.3} mrad)",
        dist(fit.offset_m, truth) * 1e3,
        (fit.rotation_rad - 0.015) * 1e3,
        fit.std_rotation_rad * 1e3
    );
    assert!((fit.rotation_rad - 0.015).abs() < 4.0 * fit.std_rotation_rad);
    assert!((0.05e-3..0.2e-3).contains(&fit.std_rotation_rad), "{}", fit.std_rotation_rad);
    // the crown is concentric with the axis, so only the haunches and walls see the
    // rotation: its standard deviation here is 0.1 mrad
    assert!(dist(fit.offset_m, truth) < 0.002 && (fit.rotation_rad - 0.015).abs() < 5e-4, "{fit:?}");
    // a circular template does not fix its rotation
    let circle = DesignProfile::new(closed(vec![arc([0.0, 0.0], 5.0, -90.0, 270.0)])).unwrap();
    let ring: Vec<P2> = (0..500)
        .map(|k| {
            let t = k as f64 * 0.01;
            [truth[0] + 5.0 * t.cos(), truth[1] + 5.0 * t.sin()]
        })
        .collect();
    let free = place(&circle, &ring, &PlaceParams { rotation: true, ..PlaceParams::default() });
    assert!(matches!(free, Err(GeometryError::Degenerate { .. })), "{free:?}");
    assert!(place(&circle, &ring, &PlaceParams::default()).is_ok());
    // bad input
    assert_eq!(
        place(&design, &pts[..5], &PlaceParams::default()).unwrap_err(),
        GeometryError::TooFewPoints { n: 5, min: 20 }
    );
    let mut nan = pts.clone();
    nan[7][1] = f64::NAN;
    assert_eq!(place(&design, &nan, &PlaceParams::default()).unwrap_err(), GeometryError::NonFinite { index: 7 });
}

/// Raised cosine of peak `peak_m` and full width at half maximum `fwhm_m` centred at `at_m`:
/// its integral is `peak_m * fwhm_m`.
fn bump(s: f64, at_m: f64, peak_m: f64, fwhm_m: f64) -> f64 {
    let u = (s - at_m) / (2.0 * fwhm_m);
    if u.abs() < 0.5 {
        peak_m * (PI * u).cos().powi(2)
    } else {
        0.0
    }
}

#[test]
fn deviation_of_a_known_over_and_under_break() {
    let design = road_design();
    let truth = [0.05, 0.11];
    let placed = design.placed(truth, 0.0).unwrap();
    // +80 mm over 2 m of arc on the right wall, -30 mm over 3 m on the left haunch
    let j = placed.joints();
    let (right_wall, left_haunch) = ((j[5].arc_m + j[0].arc_m) / 2.0 + 0.007, (j[2].arc_m + j[3].arc_m) / 2.0);
    let d = |s: f64| bump(s, right_wall, 0.08, 2.0) + bump(s, left_haunch, -0.03, 3.0);
    // the measured curve: a point every 2 cm of design arc
    let (lo, hi) = (j[5].arc_m, j[4].arc_m);
    let n = ((hi - lo) / 0.02) as usize;
    let curve = section(&placed, n, 0.0, 0.0, d);
    let dev = deviation(&placed, &curve, &DeviationParams::default()).unwrap();
    let mut worst_dev = 0.0f64;
    for (k, p) in dev.per_point.iter().enumerate() {
        let s = lo + (hi - lo) * (k as f64 + 0.5) / n as f64;
        worst_dev = worst_dev.max((p.deviation_m - d(s)).abs());
        assert!((p.arc_m - s).abs() < 1e-6, "arc {} vs {s}", p.arc_m);
    }
    // the oracle areas: the shoelace of the region between the curves
    let between = |at: f64, half: f64| {
        let ss: Vec<f64> = (0..=4000).map(|k| at - half + 2.0 * half * k as f64 / 4000.0).collect();
        let mut poly: Vec<P2> = ss.iter().map(|&s| placed.point_at_arc(s).0).collect();
        poly.extend(ss.iter().rev().map(|&s| {
            let (q, nrm) = placed.point_at_arc(s);
            [q[0] + d(s) * nrm[0], q[1] + d(s) * nrm[1]]
        }));
        poly.push(poly[0]);
        poly.windows(2).map(|w| 0.5 * cross(w[0], w[1])).sum::<f64>().abs()
    };
    let (over_m2, under_m2) = (between(right_wall, 2.0), between(left_haunch, 3.0));
    eprintln!(
        "deviation: max error {:.2e} mm; over-break {:.5} m^2 (shoelace {over_m2:.5}), under-break {:.5} m^2 \
         (shoelace {under_m2:.5}); worst {:.1} mm at {:.1} mm of arc from the peak",
        worst_dev * 1e3,
        dev.over_break_area_m2,
        dev.under_break_area_m2,
        dev.worst.deviation_m * 1e3,
        (dev.worst.arc_m - right_wall) * 1e3
    );
    assert!(worst_dev < 0.003, "deviation error {worst_dev}");
    assert!((dev.over_break_area_m2 - 0.16).abs() < 0.05 * 0.16, "{}", dev.over_break_area_m2);
    assert!((dev.under_break_area_m2 - 0.09).abs() < 0.05 * 0.09, "{}", dev.under_break_area_m2);
    assert!((dev.over_break_area_m2 - over_m2).abs() < 1e-3 * over_m2);
    assert!((dev.under_break_area_m2 - under_m2).abs() < 1e-3 * under_m2);
    assert!((dev.worst.arc_m - right_wall).abs() < 0.01 && (dev.worst.deviation_m - 0.08).abs() < 1e-4);
    assert_eq!(dev.max_over_break, Some(dev.worst));
    let under = dev.max_under_break.unwrap();
    assert!((under.arc_m - left_haunch).abs() < 0.01 && (under.deviation_m + 0.03).abs() < 1e-4, "{under:?}");
    assert!((dev.covered_arc_m - (hi - lo) * (n - 1) as f64 / n as f64).abs() < 1e-6);
    // the order of the points does not matter; a hole is not integrated
    let mut reversed = curve.clone();
    reversed.reverse();
    let r = deviation(&placed, &reversed, &DeviationParams::default()).unwrap();
    assert!((r.over_break_area_m2 - dev.over_break_area_m2).abs() < 1e-12);
    let holed: Vec<P2> =
        curve.iter().zip(&dev.per_point).filter(|(_, p)| (p.arc_m - right_wall).abs() > 0.5).map(|(q, _)| *q).collect();
    let h = deviation(&placed, &holed, &DeviationParams::default()).unwrap();
    assert!((dev.covered_arc_m - h.covered_arc_m - 1.0).abs() < 0.03, "{}", h.covered_arc_m);
    assert!(h.over_break_area_m2 < 0.16 - 0.07, "{}", h.over_break_area_m2);
    assert!(deviation(&placed, &curve[..1], &DeviationParams::default()).is_err());
    assert!(deviation(&placed, &curve, &DeviationParams { max_gap_m: 0.0, ..Default::default() }).is_err());
}

/// A plateau of `height_m` with raised-cosine ramps of 0.2 m, `width_m` between the
/// ramps' middles (the twin's over-break shape): its integral is `height_m * width_m`.
fn plateau(s: f64, at_m: f64, height_m: f64, width_m: f64) -> f64 {
    let u = ((s - at_m).abs() - 0.5 * width_m) / 0.2; // -0.5..0.5 on the ramp
    if u <= -0.5 {
        height_m
    } else if u < 0.5 {
        height_m * (0.5 * PI * (u + 0.5)).cos().powi(2)
    } else {
        0.0
    }
}

#[test]
fn a_design_twin_placed_and_measured_end_to_end() {
    // the issue's oracle: a known design with +80 mm over 2 m and -30 mm over 3 m,
    // 2 mm noise, 10 % clutter inside; placement within 2 mm, deviations within 3 mm
    let design = road_design();
    let truth = [-0.081, 0.193];
    let placed = design.placed(truth, 0.0).unwrap();
    let j = placed.joints();
    let (right_wall, left_haunch) = ((j[5].arc_m + j[0].arc_m) / 2.0, (j[2].arc_m + j[3].arc_m) / 2.0);
    let d = |s: f64| plateau(s, right_wall, 0.08, 2.0) + plateau(s, left_haunch, -0.03, 3.0);
    let pts = section(&placed, 4000, 0.002, 0.1, d);
    let fit = place(&design, &pts, &PlaceParams::default()).unwrap();
    let err_m = dist(fit.offset_m, truth);
    let lining: Vec<P2> = section(&placed, 1200, 0.0, 0.0, d);
    let dev = deviation(&fit.profile, &lining, &DeviationParams::default()).unwrap();
    let (lo, hi) = (j[5].arc_m, j[4].arc_m);
    let worst = dev
        .per_point
        .iter()
        .enumerate()
        .map(|(k, p)| (p.deviation_m - d(lo + (hi - lo) * (k as f64 + 0.5) / 1200.0)).abs())
        .fold(0.0, f64::max);
    eprintln!(
        "design twin: placement error {:.3} mm, deviation error {:.3} mm, areas {:.4} / {:.4} m^2",
        err_m * 1e3,
        worst * 1e3,
        dev.over_break_area_m2,
        dev.under_break_area_m2
    );
    assert!(err_m < 0.002, "{:?} vs {truth:?}", fit.offset_m);
    assert!(worst < 0.003, "{worst}");
    assert!((dev.over_break_area_m2 - 0.16).abs() < 0.05 * 0.16, "{}", dev.over_break_area_m2);
    assert!((dev.under_break_area_m2 - 0.09).abs() < 0.05 * 0.09, "{}", dev.under_break_area_m2);
    // gentle flanks (raised cosines, 1-1.5 m from 0 to half height): the shallow parts
    // within a few scale units of the design count for the placement and move it
    let gentle = |s: f64| bump(s, right_wall, 0.08, 2.0) + bump(s, left_haunch, -0.03, 3.0);
    let fit = place(&design, &section(&placed, 4000, 0.002, 0.1, gentle), &PlaceParams::default()).unwrap();
    eprintln!("design twin, gentle flanks: placement error {:.3} mm", dist(fit.offset_m, truth) * 1e3);
    assert!(dist(fit.offset_m, truth) < 0.002, "{:?} vs {truth:?}", fit.offset_m);
}
