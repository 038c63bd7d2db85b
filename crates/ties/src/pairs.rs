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

/// The pixels of A at line `k` (every 2nd) whose lining point B sees,
/// `edge` pixels inside B's ends: their first and last, and B's line there.
fn overlap(a: Side<'_>, b: Side<'_>, surface: &dyn Surface, k: f64, edge: f64) -> Option<(f64, f64, f64)> {
    let (mut lo, mut hi, mut kb) = (f64::INFINITY, f64::NEG_INFINITY, k);
    let last = b.cam.pixels as f64 - 1.0 - edge;
    for i in (0..a.cam.pixels).step_by(2) {
        let i = f64::from(i);
        let (o, d) = ray(a.cam, a.poses, i, k);
        let Some(w) = surface.cast(o, d) else { continue };
        let Some((ib, k2)) = project(b.cam, b.poses, w, kb) else { continue };
        if ib >= edge && ib <= last && k2 >= 0.0 && k2 <= b.lines as f64 - 1.0 {
            (lo, hi, kb) = (lo.min(i), hi.max(i), k2);
        }
    }
    (hi > lo).then_some((lo, hi, kb))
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
    lines
        .into_par_iter()
        .filter(|&k| overlap(a, b, surface, k, edge).is_some_and(|(lo, hi, _)| hi - lo >= p.min_overlap_px as f64))
        .collect()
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
            let (lo, hi, kb) = overlap(a.into(), b.into(), surface, k, edge)?;
            if hi - lo < p.min_overlap_px as f64 {
                return None;
            }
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
