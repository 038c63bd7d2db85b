//! The second epoch's images: the same wall seen by another pass, with
//! the image changes a year of ageing leaves.
//!
//! The pass: the reference epoch's rig moved as a whole
//! ([`RIG_OFFSET_M`]: the vehicle in another lateral position) and each
//! camera jittered by a few millimetres and a tenth of a degree, the scan
//! starting [`START_SHIFT_M`] earlier, another exposure
//! ([`EXPOSURE_GAIN`]; with the other ranges and incidences of the new
//! poses the lighting across each image differs too), other sensor noise,
//! the crew's other odometer and line-step errors, the same painted
//! targets picked and surveyed again (in B's world frame: the
//! misregistration applied, as the cloud's).
//!
//! The wall is the reference's (the same concrete texture, joints,
//! cracks, square and gauge), with the changes of [`ImageChanges`]:
//! the crack [`GROWN_CRACK`] longer by [`GROWTH_M`] (along its own path)
//! and wider by [`WIDENING_M`]; a new crack; each spall of the cloud's
//! changes seen as a darker disk of rough, shadowed concrete; a new stain.
//! The images are ray-cast into the unchanged true lining: a spall's or a
//! bulge's depth (at most 20 mm) shows in the cloud, not in the pixels'
//! positions.

use crate::epoch::{EpochChanges, RigidMotion};
use crate::features::{Blotch, Crack};
use crate::survey::Scenario;
use crate::truth::Truth;
use crate::tunnel::ArcTable;
use serde::{Deserialize, Serialize};
use tunnelrecon_geometry::rng::Rng;

/// The rig's offset in the section (m: right, up).
pub const RIG_OFFSET_M: [f64; 2] = [0.03, -0.015];
/// The images' first scan line moves by this along the chainage (m).
pub const START_SHIFT_M: f64 = -0.05;
/// The second epoch's exposure against the reference's.
pub const EXPOSURE_GAIN: f64 = 0.8;
/// The crack that grows.
pub const GROWN_CRACK: &str = "L0-4";
/// Its growth in length, along its path (m).
pub const GROWTH_M: f64 = 0.08;
/// Its growth in width (m).
pub const WIDENING_M: f64 = 0.0004;

/// A crack of both epochs whose length and width changed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GrownCrack {
    /// the crack's id (truth.json `cracks`)
    pub id: String,
    /// surface length, reference then this epoch (m)
    pub length_surface_m: [f64; 2],
    /// 3D length, reference then this epoch (m)
    pub length_3d_m: [f64; 2],
    /// width, reference then this epoch (mm)
    pub width_mm: [f64; 2],
    /// the new part's vertices (sigma_m, c_m), from the old end on
    pub added_sigma_c: Vec<[f64; 2]>,
}

/// truth.json `epoch` of a second epoch: how its pass and its wall differ
/// from the reference's.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ImageChanges {
    /// the reference epoch's seed
    pub reference_seed: u64,
    /// every world coordinate of this truth.json is in the second epoch's
    /// frame: `world_b = misregistration(world_a)`; `tunnel` and
    /// `sections`' section coordinates are the reference's
    pub misregistration: RigidMotion,
    /// cracks longer and wider than in the reference
    pub grown: Vec<GrownCrack>,
    /// ids of the cracks the reference does not have
    pub new_cracks: Vec<String>,
    /// the spalls as the images show them
    pub spalls: Vec<Blotch>,
    /// stains the reference does not have
    pub stains: Vec<Blotch>,
    /// exposure against the reference's
    pub exposure_gain: f64,
    /// the rig's offset in the section (m: right, up)
    pub rig_offset_m: [f64; 2],
    /// the images' start moved along the chainage (m)
    pub chainage_start_shift_m: f64,
}

/// `polyline` continued beyond its last vertex along `next(q)` (the
/// vertex formula at parameter `q`, from `q0` on in unit steps) and cut
/// where the added part is `extra` long: the added vertices.
fn extend(polyline: &[[f64; 2]], q0: f64, extra: f64, next: &dyn Fn(f64) -> [f64; 2]) -> Vec<[f64; 2]> {
    let mut added = Vec::new();
    let mut last = *polyline.last().unwrap_or(&next(q0 - 1.0));
    let mut left = extra;
    let mut q = q0;
    while left > 1e-12 {
        let p = next(q);
        let l = (p[0] - last[0]).hypot(p[1] - last[1]);
        if l >= left {
            let f = left / l;
            added.push([last[0] + f * (p[0] - last[0]), last[1] + f * (p[1] - last[1])]);
            break;
        }
        left -= l;
        added.push(p);
        last = p;
        q += 1.0;
    }
    added
}

/// The second epoch's scenario: the reference's tunnel and wall, the
/// other pass and the image changes (`seed`: the epoch's).
///
/// # Errors
/// A reference whose features are not the preset's (no crack
/// [`GROWN_CRACK`], too few images).
pub fn epoch_scenario(
    a: &Scenario,
    table: &ArcTable,
    changes: &EpochChanges,
    seed: u64,
) -> Result<(Scenario, ImageChanges), String> {
    let mut b = a.clone();
    b.seed = seed;
    b.render.noise_seed = Some(seed.wrapping_mul(0x2545_f491_4f6c_dd1d) ^ 0xe90c);
    b.render.gain = a.render.gain * EXPOSURE_GAIN;
    let mut rng = Rng::derive(seed, 0xe90c);
    for im in &mut b.images {
        im.pose.x_s_m += RIG_OFFSET_M[0] + rng.gauss(0.0, 0.005);
        im.pose.y_s_m += RIG_OFFSET_M[1] + rng.gauss(0.0, 0.005);
        im.pose.theta_rad += rng.gauss(0.0, 0.002);
        im.chainage_start_m += START_SHIFT_M;
    }
    b.chainage_start_error_m = -0.03;
    b.line_step_error = -0.0007;
    if b.images.len() < 2 {
        return Err("a second epoch's images need the preset's first two images".into());
    }
    // the crack that grows: the longitudinal crack's vertex formula
    // (place_features: sigma + 0.004 sin(0.7 q), c + 0.03 q, q = 0..=20)
    let k = b
        .features
        .cracks
        .iter_mut()
        .find(|k| k.id == GROWN_CRACK)
        .ok_or_else(|| format!("the reference has no crack {GROWN_CRACK} to grow (not a preset's survey)"))?;
    let (s0, c0) = (k.polyline[0][0], k.polyline[0][1]);
    let added =
        extend(&k.polyline, k.polyline.len() as f64, GROWTH_M, &|q| [s0 + 0.004 * (q * 0.7).sin(), c0 + 0.03 * q]);
    let (len_a, width_a) = (k.length_m(), k.width_m);
    k.polyline.extend_from_slice(&added);
    k.width_m += WIDENING_M;
    let (len_b, width_b) = (k.length_m(), k.width_m);
    // the new crack: 2.5 mm, a diagonal over ~0.45 m in the second image's view
    let view = |n: usize| {
        let im = &a.images[n];
        let (lo, hi) = a.sigma_range(table, im);
        (lo, hi - lo, im.chainage_start_m, im.lines as f64 * im.line_step_m)
    };
    let (s1, span1, cl1, len1) = view(1);
    let new: Vec<[f64; 2]> = (0..=15)
        .map(|q| {
            let u = q as f64 / 15.0;
            [s1 + span1 * 0.3 + 0.3 * u + 0.006 * (q as f64 * 1.3).sin(), cl1 + len1 * 0.82 + 0.3 * u]
        })
        .collect();
    b.features.cracks.push(Crack { id: "N1".into(), polyline: new, width_m: 0.0025 });
    // the new stain in the first image's view; the spalls where the cloud has them
    let (s0v, span0, cl0, len0) = view(0);
    let stain =
        Blotch { centre: [s0v + span0 * 0.55, cl0 + len0 * 0.78], radii_m: [0.12, 0.09], factor: 0.7, edge_m: 0.03 };
    let spalls: Vec<Blotch> = changes
        .spalls
        .iter()
        .map(|s| Blotch {
            centre: [s.sigma_m, s.chainage_m],
            radii_m: [0.5 * s.size_m; 2],
            factor: 0.55,
            edge_m: 0.004,
        })
        .collect();
    b.features.blotches.push(stain);
    b.features.blotches.extend_from_slice(&spalls);
    let to_3d = |poly: &[[f64; 2]]| -> f64 {
        let w: Vec<[f64; 3]> = poly
            .iter()
            .map(|p| {
                let (q, _) = a.tunnel.lining_at_sigma(table, p[1], p[0]);
                a.tunnel.to_world(q[0], p[1], q[1])
            })
            .collect();
        w.windows(2).map(|w| (0..3).map(|j| (w[1][j] - w[0][j]).powi(2)).sum::<f64>().sqrt()).sum()
    };
    let old_poly = a.features.cracks.iter().find(|k| k.id == GROWN_CRACK).map_or(&[][..], |k| &k.polyline);
    let grown_poly = [old_poly, &added].concat();
    let img = ImageChanges {
        reference_seed: a.seed,
        misregistration: changes.misregistration,
        grown: vec![GrownCrack {
            id: GROWN_CRACK.into(),
            length_surface_m: [len_a, len_b],
            length_3d_m: [to_3d(old_poly), to_3d(&grown_poly)],
            width_mm: [width_a * 1e3, width_b * 1e3],
            added_sigma_c: added,
        }],
        new_cracks: vec!["N1".into()],
        spalls,
        stains: vec![stain],
        exposure_gain: EXPOSURE_GAIN,
        rig_offset_m: RIG_OFFSET_M,
        chainage_start_shift_m: START_SHIFT_M,
    };
    Ok((b, img))
}

/// The truth of the second epoch's scenario moved into its world frame
/// (every world coordinate through `m`; section coordinates as they were).
pub fn move_truth(truth: &mut Truth, m: &RigidMotion) {
    let r = m.rotation();
    let turn = |v: [f64; 3]| [0, 1, 2].map(|i| (0..3).map(|j| r[i][j] * v[j]).sum::<f64>());
    truth.frame.origin_world = m.apply(truth.frame.origin_world);
    truth.frame.axis = turn(truth.frame.axis);
    truth.frame.right = turn(truth.frame.right);
    truth.frame.up = turn(truth.frame.up);
    for s in &mut truth.sections {
        s.center_world = m.apply(s.center_world);
    }
    for s in truth.sensors.values_mut() {
        s.sensor_world_first_line = m.apply(s.sensor_world_first_line);
    }
    for c in &mut truth.check_pixels {
        c.world = m.apply(c.world);
    }
    for k in &mut truth.cracks {
        k.polyline_world.iter_mut().for_each(|p| *p = m.apply(*p));
    }
    for q in &mut truth.squares {
        q.corners_world = q.corners_world.map(|p| m.apply(p));
    }
    for g in &mut truth.gauge.bars {
        g.corners_world = g.corners_world.map(|p| m.apply(p));
    }
    if let Some(line) = &mut truth.centre_line {
        for p in line.iter_mut() {
            let w = m.apply([p[1], p[2], p[3]]);
            *p = [p[0], w[0], w[1], w[2]];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::survey::{Lining, Preset};

    #[test]
    fn the_grown_crack_is_longer_by_the_growth_along_its_own_path() {
        let a = Scenario::preset(Preset::Small, Lining::Ellipse, 1);
        let table = a.tunnel.arc_table();
        let ch = EpochChanges::default_for(&a.tunnel, &table, a.block_length_m);
        let (b, img) = epoch_scenario(&a, &table, &ch, 2).unwrap();
        let g = &img.grown[0];
        assert!((g.length_surface_m[1] - g.length_surface_m[0] - GROWTH_M).abs() < 1e-12, "{g:?}");
        assert!((g.width_mm[1] - g.width_mm[0] - 0.4).abs() < 1e-9);
        // the added part continues the old path (the first added vertex
        // is the formula's next one, 30 mm along the chainage)
        let old = a.features.cracks.iter().find(|k| k.id == GROWN_CRACK).unwrap();
        let end = old.polyline.last().unwrap();
        assert!((g.added_sigma_c[0][1] - end[1] - 0.03).abs() < 1e-12);
        // the 3D growth is the surface growth to the lining's curvature (< 1 %)
        let d3 = g.length_3d_m[1] - g.length_3d_m[0];
        assert!((d3 / GROWTH_M - 1.0).abs() < 0.01, "{d3}");
        // every change is in the view of both epochs' images
        for (sigma, c) in img
            .spalls
            .iter()
            .chain(&img.stains)
            .map(|s| (s.centre[0], s.centre[1]))
            .chain(
                b.features.cracks.iter().filter(|k| k.id == "N1").flat_map(|k| k.polyline.iter().map(|p| (p[0], p[1]))),
            )
            .chain(g.added_sigma_c.iter().map(|p| (p[0], p[1])))
        {
            for s in [&a, &b] {
                let seen = s.images.iter().any(|im| crate::survey::true_pixel_of(s, &table, im, sigma, c).is_some());
                assert!(seen, "({sigma:.3}, {c:.3}) is in no image of seed {}", s.seed);
            }
        }
    }
}
