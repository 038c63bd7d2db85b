//! The measured lining model: a lining curve every `section_spacing_m`
//! along the whole tunnel, cut from the cloud in each block's frame
//! (SPEC.md, "Lining models", `measured`).
//!
//! # Where the curves sit
//! Curves are due at the tunnel chainages `j * section_spacing_m`; a curve
//! belongs to the block whose half-open range `[start, end)` holds it (a
//! curve on a block boundary belongs to the later block). Its points come
//! from one of two windows, chosen from a 1 cm histogram of the block's
//! point chainages (one extra pass over the cloud, which the file source
//! serves from memory):
//! - **dense cloud** (MLS; at least half the block's bins hold points): the
//!   slab `c_j +/- slice_width_m / 2`, when it holds at least `min_points`;
//! - **profile scanner** (planar profiles every 0.2-1 m, nothing between
//!   them): otherwise the run of occupied histogram bins (gaps of at most
//!   one bin) nearest to `c_j` within `+/- section_spacing_m / 2`, taken
//!   whole: one profile.
//!
//! The curve's chainage is the mean chainage of its points, so it sits where
//! the data are.
//!
//! # The axis of a measured lining
//! The ellipse model's block axis runs through the fitted ellipses'
//! centres; on a lining whose shape drifts (a masonry crown rising by
//! decimetres, a lay-by widening one wall) those centres drift with it,
//! and the axis tilts away from the track the survey vehicle drives on (on
//! the twin's masonry lining by 0.5 degrees, which moves a pixel 5 m away
//! by 4 cm along the tunnel). The measured model therefore turns each
//! block's axis to run parallel to its lining's feet, the floor beside the
//! walls: vertically the mean height of both feet, horizontally the foot of
//! the wall whose line is the straighter (a lay-by or a niche moves one
//! wall, not both); each by Siegel's repeated-median line (robust to half
//! the curves being off). The axis keeps its point at the block's middle
//! chainage, and the curves are cut again normal to it. Each window's points, projected onto the block's section
//! plane, go to [`crate::lining::extract_lining`]; a section it cannot
//! extract is reported with the reason and left out.

use crate::lining::{extract_lining, LiningParams};
use crate::summary::{BlockSummary, FrameJson};
use crate::{PointSource, ProfileError};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use tunnelrecon_geometry::{BlockFrame, P2};

/// Parameters of [`measured_linings`].
#[derive(Debug, Clone, Serialize)]
pub struct MeasuredParams {
    /// distance between curves along the chainage (m; SPEC default 0.5)
    pub section_spacing_m: f64,
    /// thickness of a dense cloud's slab behind one curve (m)
    pub slice_width_m: f64,
    /// fewest points of a dense slab (else the profile-scanner rule applies)
    pub min_points: usize,
    /// the extractor's parameters
    pub lining: LiningParams,
}

impl Default for MeasuredParams {
    fn default() -> Self {
        MeasuredParams { section_spacing_m: 0.5, slice_width_m: 0.1, min_points: 200, lining: LiningParams::default() }
    }
}

/// One measured lining curve (profile.json `lining[]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LiningSection {
    /// block index
    pub block: usize,
    /// chainage of the curve (m; the mean chainage of its points)
    pub chainage_m: f64,
    /// the curve, block section coordinates (m), left foot -> crown -> right foot
    pub points_m: Vec<P2>,
    /// rms distance of the lining points from the curve (m)
    pub rms_m: f64,
    /// lining points behind the curve
    pub n_points: usize,
}

/// A lining curve that could not be extracted (profile.json `failed_lining[]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FailedLining {
    /// block index
    pub block: usize,
    /// the chainage the curve was due at (m)
    pub chainage_m: f64,
    /// why
    pub reason: String,
}

/// Histogram bin of the point chainages (m).
const BIN_M: f64 = 0.01;

/// Where one curve takes its points: a chainage window of one block.
#[derive(Debug, Clone, Copy)]
struct Window {
    block: usize,
    due_m: f64,
    from_m: f64,
    to_m: f64,
}

/// The measured lining of every block (see the module docs): the block
/// summaries with their frames turned parallel to the lining's feet, the
/// curves in block and chainage order, and the curves that failed.
///
/// # Errors
/// An unreadable cloud, or parameters that are not positive.
pub fn measured_lining(
    src: &mut dyn PointSource,
    blocks: &[BlockSummary],
    params: &MeasuredParams,
) -> Result<MeasuredLining, ProfileError> {
    let (first, _) = measured_linings(src, blocks, params)?;
    let turned: Vec<BlockSummary> = blocks
        .iter()
        .enumerate()
        .map(|(k, b)| {
            let curves: Vec<&LiningSection> = first.iter().filter(|l| l.block == b.block).collect();
            let mut b = b.clone();
            if let Some(f) = floor_parallel_frame(&BlockFrame::from(&b.frame), &curves, &blocks[k]) {
                b.frame = FrameJson::from(&f);
            }
            b
        })
        .collect();
    let (lining, failed) = measured_linings(src, &turned, params)?;
    Ok(MeasuredLining { blocks: turned, lining, failed })
}

/// What [`measured_lining`] found.
#[derive(Debug, Clone)]
pub struct MeasuredLining {
    /// the block summaries, their frames parallel to the lining's feet
    pub blocks: Vec<BlockSummary>,
    /// the curves, in block and chainage order
    pub lining: Vec<LiningSection>,
    /// the curves that could not be extracted
    pub failed: Vec<FailedLining>,
}

/// Siegel's repeated-median line `y = a + b x`: robust to half the points
/// being off; `None` with fewer than two distinct `x`.
fn repeated_median(pts: &[(f64, f64)]) -> Option<(f64, f64)> {
    let med = |v: &mut Vec<f64>| -> Option<f64> {
        if v.is_empty() {
            return None;
        }
        v.sort_by(f64::total_cmp);
        let n = v.len();
        Some(if n % 2 == 1 { v[n / 2] } else { 0.5 * (v[n / 2 - 1] + v[n / 2]) })
    };
    let mut slopes = Vec::new();
    for (i, p) in pts.iter().enumerate() {
        let mut s: Vec<f64> = pts
            .iter()
            .enumerate()
            .filter(|(j, q)| *j != i && (q.0 - p.0).abs() > 1e-9)
            .map(|(_, q)| (q.1 - p.1) / (q.0 - p.0))
            .collect();
        if let Some(m) = med(&mut s) {
            slopes.push(m);
        }
    }
    let b = med(&mut slopes)?;
    let a = med(&mut pts.iter().map(|p| p.1 - b * p.0).collect())?;
    Some((a, b))
}

/// Median absolute residual of a line (m).
fn spread(pts: &[(f64, f64)], (a, b): (f64, f64)) -> f64 {
    let mut r: Vec<f64> = pts.iter().map(|p| (p.1 - a - b * p.0).abs()).collect();
    r.sort_by(f64::total_cmp);
    r.get(r.len() / 2).copied().unwrap_or(f64::INFINITY)
}

/// The block frame turned parallel to the feet of its curves (module docs),
/// through the old axis at the block's middle; `None` with fewer than 4 curves.
fn floor_parallel_frame(frame: &BlockFrame, curves: &[&LiningSection], b: &BlockSummary) -> Option<BlockFrame> {
    if curves.len() < 4 {
        return None;
    }
    let feet = |c: &LiningSection| Some((*c.points_m.first()?, *c.points_m.last()?));
    let f: Vec<(f64, P2, P2)> = curves.iter().filter_map(|c| feet(c).map(|(l, r)| (c.chainage_m, l, r))).collect();
    let height: Vec<(f64, f64)> = f.iter().map(|(c, l, r)| (*c, 0.5 * (l[1] + r[1]))).collect();
    let left: Vec<(f64, f64)> = f.iter().map(|(c, l, _)| (*c, l[0])).collect();
    let right: Vec<(f64, f64)> = f.iter().map(|(c, _, r)| (*c, r[0])).collect();
    let (_, dy) = repeated_median(&height)?;
    let (l, r) = (repeated_median(&left)?, repeated_median(&right)?);
    let dx = if spread(&left, l) <= spread(&right, r) { l.1 } else { r.1 };
    let mid = 0.5 * (b.chainage_start_m + b.chainage_end_m);
    let dir = [0, 1, 2].map(|k| frame.right[k] * dx + frame.axis[k] + frame.up[k] * dy);
    BlockFrame::new(frame.world_from_block([0.0, mid, 0.0]), dir, mid).ok()
}

/// The measured lining curves of every block in the blocks' own frames
/// (see the module docs), in block and chainage order, and the curves that
/// failed. [`measured_lining`] first turns the frames parallel to the feet.
///
/// # Errors
/// An unreadable cloud, or parameters that are not positive.
pub fn measured_linings(
    src: &mut dyn PointSource,
    blocks: &[BlockSummary],
    params: &MeasuredParams,
) -> Result<(Vec<LiningSection>, Vec<FailedLining>), ProfileError> {
    if !(params.section_spacing_m > 0.0 && params.section_spacing_m.is_finite()) {
        return Err(ProfileError::Parameter {
            name: "section_spacing_m",
            value: params.section_spacing_m,
            expected: "a positive distance in metres",
        });
    }
    if !(params.slice_width_m > 0.0 && params.slice_width_m <= params.section_spacing_m) {
        return Err(ProfileError::Parameter {
            name: "slice_width_m",
            value: params.slice_width_m,
            expected: "positive and at most section_spacing_m (one slab per curve)",
        });
    }
    let frames: Vec<BlockFrame> = blocks.iter().map(|b| BlockFrame::from(&b.frame)).collect();
    // the block of a point: the one whose own axis puts it inside its range
    let locate = |p: [f64; 3]| -> Option<(usize, [f64; 3])> {
        blocks.iter().zip(&frames).enumerate().find_map(|(k, (b, f))| {
            let l = f.block_from_world(p);
            (l[1] >= b.chainage_start_m && l[1] < b.chainage_end_m).then_some((k, l))
        })
    };
    // pass 1: a chainage histogram per block
    let mut hist: Vec<Vec<u32>> = blocks
        .iter()
        .map(|b| vec![0u32; (((b.chainage_end_m - b.chainage_start_m) / BIN_M).ceil() as usize).max(1)])
        .collect();
    src.pass(&mut |chunk| {
        for q in 0..chunk.len() {
            if let Some((k, l)) = locate(chunk.point(q)) {
                let bin = ((l[1] - blocks[k].chainage_start_m) / BIN_M) as usize;
                if let Some(h) = hist[k].get_mut(bin) {
                    *h += 1;
                }
            }
        }
        Ok(())
    })?;
    let windows = windows(blocks, &hist, params);
    // pass 2: the windows' points in their block's section plane
    let mut pts: Vec<Vec<[f64; 3]>> = vec![Vec::new(); windows.len()];
    let first_of_block: Vec<usize> =
        (0..blocks.len()).map(|k| windows.iter().position(|w| w.block >= k).unwrap_or(windows.len())).collect();
    src.pass(&mut |chunk| {
        for q in 0..chunk.len() {
            let Some((k, l)) = locate(chunk.point(q)) else { continue };
            let mut j = first_of_block[k];
            while j < windows.len() && windows[j].block == k && windows[j].to_m < l[1] {
                j += 1;
            }
            if j < windows.len() && windows[j].block == k && l[1] >= windows[j].from_m {
                pts[j].push(l);
            }
        }
        Ok(())
    })?;
    let results: Vec<Result<LiningSection, FailedLining>> = windows
        .par_iter()
        .zip(pts.par_iter())
        .map(|(w, p)| {
            let fail = |reason: String| FailedLining { block: blocks[w.block].block, chainage_m: w.due_m, reason };
            if p.is_empty() {
                return Err(fail("no points within the section's window".into()));
            }
            let chainage_m = p.iter().map(|l| l[1]).sum::<f64>() / p.len() as f64;
            let section: Vec<P2> = p.iter().map(|l| [l[0], l[2]]).collect();
            extract_lining(&section, &params.lining)
                .map(|c| LiningSection {
                    block: blocks[w.block].block,
                    chainage_m,
                    points_m: c.points_m,
                    rms_m: c.rms_m,
                    n_points: c.n_points,
                })
                .map_err(|e| fail(e.to_string()))
        })
        .collect();
    let mut ok = Vec::new();
    let mut failed = Vec::new();
    for r in results {
        match r {
            Ok(s) => ok.push(s),
            Err(f) => failed.push(f),
        }
    }
    Ok((ok, failed))
}

/// The window of every curve due in every block (module docs), in order.
fn windows(blocks: &[BlockSummary], hist: &[Vec<u32>], params: &MeasuredParams) -> Vec<Window> {
    let mut out = Vec::new();
    let s = params.section_spacing_m;
    for (k, b) in blocks.iter().enumerate() {
        let h = &hist[k];
        let count = |from_m: f64, to_m: f64| -> u64 {
            let lo = ((from_m - b.chainage_start_m) / BIN_M).floor().max(0.0) as usize;
            let hi = (((to_m - b.chainage_start_m) / BIN_M).ceil().max(0.0) as usize).min(h.len());
            h[lo.min(hi)..hi].iter().map(|&v| v as u64).sum()
        };
        // a dense cloud fills (nearly) every 1 cm bin; a profile scanner's
        // profiles fill a few around each profile: a slab would cut a profile
        // that is not quite normal to the axis
        let dense = h.iter().filter(|&&v| v > 0).count() * 2 >= h.len();
        let mut j = (b.chainage_start_m / s).ceil() as i64;
        loop {
            let due_m = j as f64 * s;
            j += 1;
            if due_m >= b.chainage_end_m {
                break;
            }
            if due_m < b.chainage_start_m {
                continue;
            }
            let half = 0.5 * params.slice_width_m;
            if dense && count(due_m - half, due_m + half) >= params.min_points as u64 {
                out.push(Window { block: k, due_m, from_m: due_m - half, to_m: due_m + half });
                continue;
            }
            // the profile scanner's rule: the nearest run of occupied bins
            let bin_of = |c: f64| ((c - b.chainage_start_m) / BIN_M).floor() as i64;
            let (lo, hi) = (bin_of(due_m - 0.5 * s).max(0), bin_of(due_m + 0.5 * s).min(h.len() as i64 - 1));
            let occupied = |i: i64| i >= 0 && (i as usize) < h.len() && h[i as usize] > 0;
            let centre = bin_of(due_m);
            let nearest = (0..=(hi - lo).max(0))
                .flat_map(|d| [centre - d, centre + d])
                .find(|&i| i >= lo && i <= hi && occupied(i));
            let Some(seed) = nearest else {
                out.push(Window { block: k, due_m, from_m: due_m - half, to_m: due_m + half });
                continue;
            };
            let (mut a, mut z) = (seed, seed);
            while occupied(a - 1) || occupied(a - 2) {
                a -= if occupied(a - 1) { 1 } else { 2 };
            }
            while occupied(z + 1) || occupied(z + 2) {
                z += if occupied(z + 1) { 1 } else { 2 };
            }
            let from_m = b.chainage_start_m + a as f64 * BIN_M;
            let to_m = b.chainage_start_m + (z + 1) as f64 * BIN_M;
            // a run wider than the spacing is a dense cloud's thin part, not a profile
            if to_m - from_m > s {
                out.push(Window { block: k, due_m, from_m: due_m - half, to_m: due_m + half });
            } else {
                out.push(Window { block: k, due_m, from_m, to_m });
            }
        }
    }
    // two due curves can find the same profile: keep the first
    out.dedup_by(|b, a| a.block == b.block && a.from_m == b.from_m && a.to_m == b.to_m);
    out
}
