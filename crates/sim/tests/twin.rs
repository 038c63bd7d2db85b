//! The digital twin checks itself: targets re-cast through the true poses
//! land on their true world points, the gauge bars and the square have
//! their stated sizes in the rendered pixels, the same seed writes the same
//! bytes, and the horseshoe is a closed, tangent-continuous lining.

use tunnelrecon_sim::render::{render_line, RenderParams};
use tunnelrecon_sim::survey::{true_pixel_of, true_world_of_pixel, GAUGE_BARS_MM};
use tunnelrecon_sim::{simulate, Lining, Preset, Scenario};

#[test]
fn target_pixels_recast_through_the_true_pose_hit_the_true_points() {
    for lining in [Lining::Ellipse, Lining::Horseshoe] {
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
                assert!(err < 1e-5, "{} in {}: {err} m", tg.id, im.id);
                n += 1;
            }
        }
        // every image sees its own eight targets (and some of its neighbours')
        assert!(n >= 32, "{n}");
    }
}

/// Darkness of a pixel against the bare (flat) surface, 0..1.
fn darkness(v: u16, base: f64) -> f64 {
    (1.0 - v as f64 / 65535.0 / base) / (1.0 - tunnelrecon_sim::features::BLACK / base)
}

#[test]
fn gauge_bars_and_square_have_their_sizes_in_the_rendered_pixels() {
    let s = Scenario::preset(Preset::Small, Lining::Ellipse, 3);
    let table = s.tunnel.arc_table();
    let base = 0.5;
    let p = RenderParams {
        supersample: 1,
        noise: false,
        flat_texture: Some(base),
        illumination: false,
        ..Default::default()
    };
    // plates are white: measure on a copy without the plates and joints so the background is the flat base
    let mut f = s.features.clone();
    f.plates.clear();
    f.ring_joints.clear();
    f.longitudinal_joints.clear();
    f.cracks.clear();
    f.targets.clear();
    let mut sc = s.clone();
    sc.features = f.clone();
    // the gauge: the image of the fourth sector
    let im = &s.images[3];
    let bars: Vec<_> = f.marks.iter().filter(|m| (m.c1_m - m.c0_m - 0.05).abs() < 1e-9).cloned().collect();
    assert_eq!(bars.len(), GAUGE_BARS_MM.len());
    let c_mid = 0.5 * (bars[0].c0_m + bars[0].c1_m);
    let k = ((c_mid - im.chainage_start_m) / im.line_step_m).round() as u32;
    let line = render_line(&sc.tunnel, &table, &f, im, &p, k);
    // footprint of every pixel along sigma, from the true rays of its edges
    let c = im.chainage_start_m + im.line_step_m * k as f64;
    let sigma_edge = |e: f64| {
        let b = im.camera.beta(&im.pose, e);
        s.tunnel.cast(&table, c, [im.pose.x_s_m, im.pose.y_s_m], [b.cos(), b.sin()]).unwrap().sigma_m
    };
    for (bar, w_mm) in bars.iter().zip(GAUGE_BARS_MM) {
        let mut width = 0.0;
        for i in 0..im.camera.pixels {
            let (a, b) = (sigma_edge(i as f64 - 0.5), sigma_edge(i as f64 + 0.5));
            let (lo, hi) = (a.min(b), a.max(b));
            if hi < bar.sigma0_m - 0.01 || lo > bar.sigma1_m + 0.01 {
                continue;
            }
            width += darkness(line[i as usize], base) * (hi - lo);
        }
        let err_mm = (width * 1e3 - w_mm).abs();
        // quantisation to 16 bits: ~1e-5 of a footprint of ~2 mm per pixel
        assert!(err_mm < 0.005, "bar {w_mm} mm measured {:.4} mm", width * 1e3);
    }
    // the square: side along sigma on its middle line, along c over lines, and its area
    let im = &s.images[1];
    let sq = f.marks.iter().find(|m| (m.sigma1_m - m.sigma0_m - 0.2).abs() < 1e-9).unwrap();
    let (cs, ss) = (0.5 * (sq.c0_m + sq.c1_m), 0.5 * (sq.sigma0_m + sq.sigma1_m));
    let k_mid = ((cs - im.chainage_start_m) / im.line_step_m).round() as u32;
    let line = render_line(&sc.tunnel, &table, &f, im, &p, k_mid);
    let c = im.chainage_start_m + im.line_step_m * k_mid as f64;
    let sig = |e: f64| {
        let b = im.camera.beta(&im.pose, e);
        s.tunnel.cast(&table, c, [im.pose.x_s_m, im.pose.y_s_m], [b.cos(), b.sin()]).unwrap().sigma_m
    };
    let mut side_sigma = 0.0;
    let mut i_mid = 0;
    for i in 0..im.camera.pixels {
        let (a, b) = (sig(i as f64 - 0.5), sig(i as f64 + 0.5));
        side_sigma += darkness(line[i as usize], base) * (a - b).abs();
        if a.min(b) <= ss && a.max(b) > ss {
            i_mid = i;
        }
    }
    assert!((side_sigma - 0.2).abs() < 0.0002, "square side along the lining {side_sigma} m");
    let k0 = ((sq.c0_m - 0.01 - im.chainage_start_m) / im.line_step_m) as u32;
    let k1 = ((sq.c1_m + 0.01 - im.chainage_start_m) / im.line_step_m) as u32;
    let mut side_c = 0.0;
    for k in k0..=k1 {
        let l = render_line(&sc.tunnel, &table, &f, im, &p, k);
        side_c += darkness(l[i_mid as usize], base) * im.line_step_m;
    }
    assert!((side_c - 0.2).abs() < 0.0002, "square side along the tunnel {side_c} m");
}

#[test]
fn the_same_seed_writes_the_same_bytes() {
    let mut s = Scenario::preset(Preset::Small, Lining::Ellipse, 5);
    // a short piece keeps the test fast
    for im in s.images.iter_mut() {
        im.lines = 300;
    }
    s.tunnel.length_m = 4.0;
    s.block_length_m = 4.0;
    s.mls.to_m = 4.0;
    let (a, b) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    simulate(&s, a.path(), &|_| {}).unwrap();
    simulate(&s, b.path(), &|_| {}).unwrap();
    let mut files = Vec::new();
    for sub in ["survey.toml", "cloud/block-00.laz", "truth/truth.json"] {
        files.push(sub.to_string());
    }
    for im in &s.images {
        files.push(format!("images/{}.tif", im.id));
        files.push(format!("targets/{}.csv", im.id));
    }
    for f in &files {
        let (x, y) = (std::fs::read(a.path().join(f)).unwrap(), std::fs::read(b.path().join(f)).unwrap());
        assert!(x == y, "{f} differs between two runs of the same seed");
    }
    // and another seed is another survey
    let c = tempfile::tempdir().unwrap();
    let mut s2 = s.clone();
    s2.seed = 6;
    s2.render.seed = 6;
    s2.mls.seed = 6;
    simulate(&s2, c.path(), &|_| {}).unwrap();
    for f in ["cloud/block-00.laz", "images/lw-cam01-b00.tif"] {
        assert_ne!(std::fs::read(a.path().join(f)).unwrap(), std::fs::read(c.path().join(f)).unwrap(), "{f}");
    }
}

#[test]
fn horseshoe_is_closed_and_tangent_continuous() {
    let s = Scenario::preset(Preset::Small, Lining::Horseshoe, 1);
    let t = &s.tunnel;
    let table = t.arc_table();
    let mut prev: Option<([f64; 2], f64)> = None;
    // from below the right springline over the crown to below the left one
    // (the parametrisation's seam is at the invert, under the road)
    for k in 0..3400 {
        let ang = (k as f64 * 0.1 - 80.0).to_radians();
        let h = t.cast(&table, 5.0, [0.0, 0.0], [ang.cos(), ang.sin()]).expect("a ray from the centre hits");
        // the hit's arc coordinate maps back to the same point
        let (q, n) = t.lining_at_sigma(&table, 5.0, h.sigma_m);
        assert!((q[0] - h.point[0]).hypot(q[1] - h.point[1]) < 1e-9, "angle {ang}");
        assert!((n[0] - h.normal[0]).hypot(n[1] - h.normal[1]) < 1e-9);
        if let Some((p, sig)) = prev {
            // neighbouring rays: nearby points, increasing arc length
            let step = (p[0] - h.point[0]).hypot(p[1] - h.point[1]);
            assert!(step < 0.02 && h.sigma_m > sig, "jump at {ang}: {step} m");
        }
        prev = Some((h.point, h.sigma_m));
    }
    // wider walls than an ellipse through the same crown: the ellipse model errs
    let sec = t.section(5.0);
    assert!(sec.a_m > sec.b_m + 0.02 && (sec.b_m - 5.15).abs() < 0.01, "{sec:?}");
}

#[test]
fn with_blocks_puts_the_presets_images_in_every_block_with_their_targets_in_view() {
    let base = Scenario::preset(Preset::Small, Lining::Ellipse, 3);
    let s = base.clone().with_blocks(4).with_lines(1000);
    assert_eq!(s.tunnel.length_m, 80.0);
    assert_eq!(s.mls.to_m, 80.0);
    assert_eq!(s.images.len(), 4 * base.images.len());
    let table = s.tunnel.arc_table();
    for (n, im) in s.images.iter().enumerate() {
        let (k, b) = (n / base.images.len(), &base.images[n % base.images.len()]);
        assert_eq!(im.block, k);
        assert_eq!(im.id, b.id.replace("-b00", &format!("-b{k:02}")));
        assert_eq!(im.chainage_start_m, b.chainage_start_m + 20.0 * k as f64);
        assert_eq!((im.lines, im.pose.x_s_m), (1000, b.pose.x_s_m));
        // its eight targets are placed anew within its own view
        let own: Vec<_> = s.target_roles.iter().filter(|r| r.1 == im.id).collect();
        assert_eq!(own.len(), 8, "{}", im.id);
        for (id, _, _) in own {
            let tg = s.features.targets.iter().find(|t| &t.id == id).unwrap();
            assert!(true_pixel_of(&s, &table, im, tg.centre[0], tg.centre[1]).is_some(), "{id} in {}", im.id);
        }
    }
    let ids: std::collections::BTreeSet<_> = s.images.iter().map(|i| &i.id).collect();
    assert_eq!(ids.len(), s.images.len(), "unique ids");
}
