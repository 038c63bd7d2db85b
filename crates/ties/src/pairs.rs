//! Image-to-image ties (issue 16, part 2) in the overlap of two
//! neighbouring images, matched on the images' own pixels: along image
//! A, every `step_lines` lines, the band of A's pixels whose lining point
//! (cast with A's mounting) falls inside image B (projected with B's) is
//! found, and a patch at the band's middle is matched against image B
//! developed on a fine grid of the lining about it (the cell about a pixel,
//! [`PairParams::cell_m`]): the same patch development, band-pass, NCC,
//! sub-cell peak and rejections as the image-to-cloud ties
//! ([`crate::matching`]), B's development standing where the MLS raster
//! stands. An accepted match is the observation "pixel `a` of A and pixel
//! `b` of B see the same lining point": `a` the patch centre, `b` the
//! pixel of B (under its mounting) of the matched point.

use crate::matching::{develop_cells, flag_inconsistent, one_patch, project, ray, Inputs, Tie, TieParams, View};
use crate::raster::{IntensityRaster, RasterSet, Surface, HIGH_PASS_CELLS};
use crate::tie_fields;
use rayon::prelude::*;
use std::fmt::Write as _;
use tunnelrecon_camera::trajectory::MountedPoses;
use tunnelrecon_camera::Intrinsics;

/// Parameters of [`match_pair`].
#[derive(Debug, Clone, PartialEq)]
pub struct PairParams {
    /// the matching's (`half_cells`, `search_cells`, `step_lines`, the
    /// rejections, `sigma_m`; `across` is unused: one patch per line, at
    /// the overlap's middle)
    pub tie: TieParams,
    /// the development's cell (m, default 0.008: about 1.5 pixels on the
    /// curve-small twin, whose pixels see 5-6 mm; 29 x 29 cells, 0.23 m, a
    /// patch, searched over +/-12 cells, +/-96 mm)
    pub cell_m: f64,
    /// the least overlap across, in pixels of A, for a patch (default 40)
    pub min_overlap_px: usize,
}

impl Default for PairParams {
    fn default() -> Self {
        PairParams {
            tie: TieParams {
                half_cells: 14,
                search_cells: 12,
                step_lines: 40,
                across: vec![0.5],
                min_ncc: 0.3,
                sigma_m: 0.002,
                ..TieParams::default()
            },
            cell_m: 0.008,
            min_overlap_px: 40,
        }
    }
}

/// One image-to-image tie: `tie` is A's side (its pixel and line, the lining
/// point matched, the shift from the prediction, the NCC, the status, the
/// residual once adjusted), `b` the pixel and line of B that see the point.
#[derive(Debug, Clone, PartialEq)]
pub struct PairTie {
    /// A's side
    pub tie: Tie,
    /// B's pixel and line
    pub b: (f64, f64),
}

/// One image of a pair as the overlap is found: its camera, its poses
/// (the mounting the prediction uses) and its lines.
#[derive(Clone, Copy)]
pub struct Side<'a> {
    /// the camera
    pub cam: &'a Intrinsics,
    /// its poses
    pub poses: &'a MountedPoses,
    /// its scan lines
    pub lines: usize,
}

impl<'a> From<View<'a>> for Side<'a> {
    fn from(v: View<'a>) -> Self {
        Side { cam: v.cam, poses: v.poses, lines: v.image.lines }
    }
}

/// B's line of the lining point that pixel `i` of A sees at line `k`
/// (projected from B's line `kb`), if B sees it `edge` pixels inside its ends.
fn seen(a: Side<'_>, b: Side<'_>, surface: &dyn Surface, (i, k): (f64, f64), kb: f64, edge: f64) -> Option<f64> {
    let (o, d) = ray(a.cam, a.poses, i, k);
    let (ib, k2) = project(b.cam, b.poses, surface.cast(o, d)?, kb)?;
    (ib >= edge && ib <= b.cam.pixels as f64 - 1.0 - edge && k2 >= 0.0 && k2 <= b.lines as f64 - 1.0).then_some(k2)
}

/// The pixels of A at line `k` (every 2nd) whose lining point B sees,
/// `edge` pixels inside B's ends, when they span at least `min_px`
/// pixels: their first and last, and B's line there (projected from the
/// line of the previous pixel seen).
///
/// Coarse to fine: the pixels every `min_px / 2` (an even step) are
/// tried first, each projected from line `k`; from one coarse step below
/// the first found to two above the last, the pixels are then walked one
/// by one (every 2nd) as before. Where the pixels of A whose lining point
/// B sees are one interval (A's pixels see the lining's arc in order, B's
/// in order: a convex profile seen from inside it, as every ellipse and
/// the twins' arches), a band of `min_px` or more holds a coarse pixel,
/// and the walk gives what walking the whole sensor gives, bit for bit
/// (the warm starts the same: none seen before the band). Where it is not
/// one interval (a measured or design profile whose step or niche folds
/// B's projection back across B's edge, or a cast that fails at the band's
/// end): the band is the span of the pieces the coarse pixels reach, and
/// a piece at either end narrower than a coarse step, more than a step
/// away, is left out (the whole-sensor walk spanned it, unseen pixels
/// between included); the patch's centre moves with the band's middle.
fn overlap(
    a: Side<'_>,
    b: Side<'_>,
    surface: &dyn Surface,
    k: f64,
    edge: f64,
    min_px: usize,
) -> Option<(f64, f64, f64)> {
    let coarse = u32::try_from(min_px / 2).unwrap_or(u32::MAX).max(2) & !1;
    let mut hits = (0..a.cam.pixels)
        .step_by(coarse as usize)
        .filter(|&i| seen(a, b, surface, (f64::from(i), k), k, edge).is_some());
    let first = hits.next()?;
    let last = hits.last().unwrap_or(first);
    let (from, to) = (
        first.saturating_sub(coarse),
        last.saturating_add(coarse.saturating_mul(2)).saturating_add(1).min(a.cam.pixels),
    );
    let (mut lo, mut hi, mut kb) = (f64::INFINITY, f64::NEG_INFINITY, k);
    for i in (from..to).step_by(2) {
        let i = f64::from(i);
        if let Some(k2) = seen(a, b, surface, (i, k), kb, edge) {
            (lo, hi, kb) = (lo.min(i), hi.max(i), k2);
        }
    }
    (hi > lo && hi - lo >= min_px as f64).then_some((lo, hi, kb))
}

/// The lines of A, every `every_lines` (from the middle of the first
/// step), where the lining A sees and B sees overlap by at least
/// [`PairParams::min_overlap_px`] pixels of A (the band [`match_pair`]
/// matches in), predicted with the mountings of their poses: empty when
/// the two images share no lining.
pub fn overlap_lines(a: Side<'_>, b: Side<'_>, surface: &dyn Surface, every_lines: usize, p: &PairParams) -> Vec<f64> {
    let edge = 2.0 + HIGH_PASS_CELLS as f64;
    let every = every_lines.max(1);
    let lines: Vec<f64> = (0..).map(|j| (every / 2 + j * every) as f64).take_while(|k| *k < a.lines as f64).collect();
    lines.into_par_iter().filter(|&k| overlap(a, b, surface, k, edge, p.min_overlap_px).is_some()).collect()
}

/// The image-to-image ties of A in B, predicted with the mountings of
/// their poses (`a.poses`, `b.poses`: a-priori or calibrated); in line
/// order (stable).
pub fn match_pair(a: View<'_>, b: View<'_>, surface: &dyn Surface, p: &PairParams) -> Vec<PairTie> {
    let t = &p.tie;
    // B's development about a patch: the patch, its band-pass margin, the search, a cell
    let reach = t.half_cells + HIGH_PASS_CELLS + t.search_cells + 2;
    let edge = 2.0 + HIGH_PASS_CELLS as f64;
    let lines: Vec<f64> =
        (0..).map(|j| (t.step_lines / 2 + j * t.step_lines) as f64).take_while(|k| *k < a.image.lines as f64).collect();
    let found: Vec<Option<PairTie>> = lines
        .par_iter()
        .map(|&k| {
            let (lo, hi, kb) = overlap(a.into(), b.into(), surface, k, edge, p.min_overlap_px)?;
            let i0 = 0.5 * (lo + hi);
            let (o, d) = ray(a.cam, a.poses, i0, k);
            let [sigma, ch, _] = surface.develop(surface.cast(o, d)?)?;
            let half = (reach as f64 + 0.5) * p.cell_m;
            let mut r = IntensityRaster::new(0, (sigma - half, sigma + half), (ch - half, ch + half), p.cell_m);
            let (values, _) = develop_cells(b, surface, &r, (reach, reach), reach, kb)?;
            let mut full = vec![f32::NAN; r.rows * r.cols];
            let n = 2 * reach + 1;
            for (j, v) in values.iter().enumerate() {
                let (row, col) = (j / n, j % n);
                if row < r.rows && col < r.cols {
                    full[row * r.cols + col] = *v;
                }
            }
            r.set_values(&full);
            let rasters = RasterSet { rasters: vec![r], max_offset_m: 0.0, counts: (0, 0) };
            let inputs = Inputs { cam: a.cam, poses: a.poses, image: a.image, surface, rasters: &rasters, p: t };
            let tie = one_patch(&inputs, i0, k)?;
            let b_px = project(b.cam, b.poses, tie.world, kb)?;
            Some(PairTie { tie, b: b_px })
        })
        .collect();
    let mut ties: Vec<(usize, Tie)> = Vec::new();
    let mut bs = Vec::new();
    for pt in found.into_iter().flatten() {
        ties.push((0, pt.tie));
        bs.push(pt.b);
    }
    flag_inconsistent(&mut ties, t);
    ties.into_iter().zip(bs).map(|((_, tie), b)| PairTie { tie, b }).collect()
}

/// `ties-pairs.csv`: one row per image-to-image tie of every pair, in the
/// given order:
/// `image_a,pixel_a,line_a,image_b,pixel_b,line_b,x,y,z,sigma_m,chainage_m,shift_arc_mm,shift_along_mm,ncc,second,status,residual_across_mm,residual_along_mm`
/// (the residual: the lining point of `a` reprojected into B, across and
/// along at the point; empty for a tie the adjustment did not use).
pub fn write_pair_ties_csv(pairs: &[(String, String, Vec<PairTie>)]) -> String {
    let mut s = String::from(
        "image_a,pixel_a,line_a,image_b,pixel_b,line_b,x,y,z,sigma_m,chainage_m,shift_arc_mm,shift_along_mm,ncc,second,status,residual_across_mm,residual_along_mm\n",
    );
    for (ia, ib, v) in pairs {
        for pt in v {
            let t = &pt.tie;
            let _ = writeln!(s, "{ia},{:.3},{:.3},{ib},{:.3},{:.3},{}", t.pixel, t.line, pt.b.0, pt.b.1, tie_fields(t));
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Arc;
    use tunnelrecon_camera::trajectory::{LineTable, Mount, Trajectory, TrajectoryRow};
    use tunnelrecon_camera::Direction;

    /// A round tunnel of radius 5.5 m about the world's x axis (the body's
    /// path): cast exactly; developed as (arc, x, offset).
    struct Round;
    const R: f64 = 5.5;
    impl Surface for Round {
        fn develop(&self, w: [f64; 3]) -> Option<[f64; 3]> {
            Some([R * w[2].atan2(w[1]), w[0], w[1].hypot(w[2]) - R])
        }
        fn world(&self, sigma_m: f64, c_m: f64) -> [f64; 3] {
            let (s, c) = (sigma_m / R).sin_cos();
            [c_m, R * c, R * s]
        }
        fn cast(&self, o: [f64; 3], d: [f64; 3]) -> Option<[f64; 3]> {
            // |o + s d| = R across (y, z), the far root
            let (a, b, c) = (d[1] * d[1] + d[2] * d[2], o[1] * d[1] + o[2] * d[2], o[1] * o[1] + o[2] * o[2] - R * R);
            let s = (-b + (b * b - a * c).max(0.0).sqrt()) / a;
            (a > 0.0 && s > 0.0).then(|| [0, 1, 2].map(|q| o[q] + s * d[q]))
        }
    }

    /// What [`overlap`] walked before its coarse pass (every 2nd pixel of
    /// the whole sensor) and its callers kept (a band of `min_px` or more):
    /// the slow reference.
    fn walk_all(a: Side<'_>, b: Side<'_>, k: f64, edge: f64, min_px: usize) -> Option<(f64, f64, f64)> {
        let (mut lo, mut hi, mut kb) = (f64::INFINITY, f64::NEG_INFINITY, k);
        for i in (0..a.cam.pixels).step_by(2) {
            let i = f64::from(i);
            if let Some(k2) = seen(a, b, &Round, (i, k), kb, edge) {
                (lo, hi, kb) = (lo.min(i), hi.max(i), k2);
            }
        }
        (hi > lo && hi - lo >= min_px as f64).then_some((lo, hi, kb))
    }

    /// The coarse-to-fine overlap against the walk over the whole sensor,
    /// bit for bit: the curve twin's two upper-left cameras (8 deg of view
    /// shared) and an opposite one (none), B starting 1.5 s later (its
    /// first lines overlap nothing of A's), several least bands.
    #[test]
    fn the_coarse_overlap_is_the_whole_walk_bit_for_bit() {
        let rows: Vec<TrajectoryRow> = (0..=30)
            .map(|j| TrajectoryRow {
                time_s: f64::from(j),
                position: [1.2 * f64::from(j), 0.02 * f64::from(j).sin(), -2.0],
                roll_deg: 0.1,
                pitch_deg: 0.0,
                heading_deg: 90.0 + 0.5 * f64::from(j).cos(),
            })
            .collect();
        let trajectory = Arc::new(Trajectory::new(rows).unwrap());
        let cam = Intrinsics::pinhole(1024, 42.0, 35.0, Direction::Ccw);
        let poses = |lever_arm_m: [f64; 3], boresight_deg: [f64; 3], t0: f64| {
            let times = LineTable::new(vec![(0.0, t0), (3999.0, t0 + 20.0)], "time_s").unwrap();
            MountedPoses::new(trajectory.clone(), times, Mount { lever_arm_m, boresight_deg }, 4000).unwrap()
        };
        let lw = poses([0.8266, 1.5233, 2.0054], [159.5228, -0.6859, 0.2033], 1.0);
        let lu = poses([1.0419, 1.5357, 2.1555], [103.8313, 0.4142, 0.9095], 2.5);
        let rw = poses([-0.6262, -1.7229, 1.5774], [31.7293, 0.0966, 0.1437], 1.0);
        let side = |poses| Side { cam: &cam, poses, lines: 4000 };
        let edge = 2.0 + HIGH_PASS_CELLS as f64;
        let (mut some, mut none) = (0, 0);
        for (a, b) in [(&lw, &lu), (&lu, &lw), (&lw, &rw)] {
            for min_px in [4, 40, 120] {
                for k in (0..4000).step_by(97).map(f64::from) {
                    let fast = overlap(side(a), side(b), &Round, k, edge, min_px);
                    let all = walk_all(side(a), side(b), k, edge, min_px);
                    let bits = |v: Option<(f64, f64, f64)>| v.map(|(lo, hi, kb)| [lo, hi, kb].map(f64::to_bits));
                    assert_eq!(bits(fast), bits(all), "line {k}, least band {min_px}: {fast:?} against {all:?}");
                    if all.is_some() {
                        some += 1;
                    } else {
                        none += 1;
                    }
                }
            }
        }
        println!("{some} lines with a band, {none} without");
        assert!(some > 100 && none > 100, "{some} lines with a band, {none} without");
    }
}
