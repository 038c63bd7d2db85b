//! The slices: where the sections lie along the chainage, the bands of
//! points cached around them between axis iterations, and the placement of
//! a section where the data are.
//!
//! # Placement (profile-scanner clouds)
//! A profile scanner records one planar profile every 0.2-1 m, so a 0.1 m
//! slice at a nominal chainage (3.8 m) may hold no point at all. A slice is
//! *sparse* when it holds fewer points than the fit needs, or fewer than a
//! tenth of what its band's mean density promises ([`SPARSE_FRACTION`]).
//! A sparse slice moves to the nearest chainage with data within half the
//! section spacing ([`search_radius_m`]) and inside its block: the nearest
//! point (in the block frame) whose slice-wide window holds enough points
//! (the fit's minimum and a tenth of the promised count), then centred on
//! the median chainage of that window, so that it takes a profile whole.
//! The section records the chainage it was fitted at (`chainage_m`) and the
//! nominal one (`nominal_chainage_m`). A dense cloud is never sparse: its
//! sections stay where the paper puts them.
//!
//! So that the data near a sparse slice are at hand, its band reaches as
//! far as the nearest point of the first pass's subsample (at most the
//! search radius); a slice the subsample covers keeps the usual margin.

use crate::pipeline::{ProfileParams, Progress};
use crate::{PointSource, ProfileError};
use tunnelrecon_cloud::PointChunk;
use tunnelrecon_geometry::{BlockFrame, P2, P3};

/// A slice holding less than this fraction of its band's mean density is sparse.
pub(crate) const SPARSE_FRACTION: f64 = 0.1;

/// A planned slice.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Slice {
    pub block: usize,
    pub section: usize,
    pub chainage_m: f64,
    pub from_m: f64,
    pub to_m: f64,
    /// the block's chainage range, which a moved slice stays in
    pub block_from_m: f64,
    pub block_to_m: f64,
    /// the nominal chainage of a slice moved to the data
    pub nominal_chainage_m: Option<f64>,
}

/// Points near one slice, cached between iterations: f32 offsets from a
/// world reference point (2 um resolution over the band).
pub(crate) struct Band {
    pub reference: P3,
    pub offsets: Vec<[f32; 3]>,
    /// how far the band reaches beyond each end of its slice (m)
    pub margin_m: f64,
}

/// A slice of width `w` about `c`, kept inside `[start, end]`.
fn clamp_slice(c: f64, w: f64, start: f64, end: f64) -> (f64, f64) {
    let (mut lo, mut hi) = (c - 0.5 * w, c + 0.5 * w);
    if lo < start {
        lo = start;
        hi = start + w;
    }
    if hi > end {
        hi = end;
        lo = end - w;
    }
    (lo, hi)
}

/// How far a sparse slice may move: half the section spacing (half the
/// block with one section per block).
pub(crate) fn search_radius_m(p: &ProfileParams) -> f64 {
    if p.sections_per_block == 1 {
        0.5 * p.block_length_m
    } else {
        0.5 * 0.95 * p.block_length_m / (p.sections_per_block - 1) as f64
    }
}

pub(crate) fn plan_slices(length_m: f64, p: &ProfileParams) -> (usize, Vec<Slice>) {
    let l = p.block_length_m;
    let w = p.slice_width_m;
    let n_blocks = (((length_m - 0.05 * l) / l).ceil() as usize).max(1);
    let mut slices = Vec::new();
    for k in 0..n_blocks {
        if p.only_block.is_some_and(|b| b != k) {
            continue;
        }
        let start = k as f64 * l;
        let end = ((k + 1) as f64 * l).min(length_m.max(start + w));
        for j in 0..p.sections_per_block {
            let off = if p.sections_per_block == 1 {
                0.5 * l
            } else {
                j as f64 * 0.95 * l / (p.sections_per_block - 1) as f64
            };
            let c = start + off;
            if c > end {
                continue;
            }
            let (lo, hi) = clamp_slice(c, w, start, end);
            slices.push(Slice {
                block: k,
                section: j,
                chainage_m: c,
                from_m: lo,
                to_m: hi,
                block_from_m: start,
                block_to_m: end,
                nominal_chainage_m: None,
            });
        }
    }
    (n_blocks, slices)
}

/// Each slice's band margin: `margin` where the subsample (its chainages
/// along `global`, sorted) has points in the slice, else as far as its
/// nearest subsample point and a slice beyond, at most `radius`.
pub(crate) fn band_margins(slices: &[Slice], sub_chainages: &[f64], margin: f64, radius: f64) -> Vec<f64> {
    slices
        .iter()
        .map(|s| {
            let i = sub_chainages.partition_point(|&c| c < s.from_m);
            if sub_chainages.get(i).is_some_and(|&c| c < s.to_m) {
                return margin;
            }
            let below = i.checked_sub(1).map_or(f64::INFINITY, |k| s.from_m - sub_chainages[k]);
            let above = sub_chainages.get(i).map_or(f64::INFINITY, |&c| c - s.to_m);
            margin.max((below.min(above) + (s.to_m - s.from_m)).min(radius))
        })
        .collect()
}

/// The chainage of points along an axis, for cutting the bands: a
/// straight block frame, or a curved centre line (NaN where a point has no
/// station on it).
pub(crate) trait BandAxis: Sync {
    /// The chainages of the chunk's points.
    fn chainages(&self, c: &PointChunk) -> Vec<f64>;
    /// The axis point at chainage `c`.
    fn point_at(&self, c: f64) -> P3;
}

impl BandAxis for BlockFrame {
    fn chainages(&self, c: &PointChunk) -> Vec<f64> {
        (0..c.len()).map(|i| self.chainage(c.point(i))).collect()
    }
    fn point_at(&self, c: f64) -> P3 {
        self.world_from_block([0.0, c, 0.0])
    }
}

#[allow(clippy::too_many_arguments)]
pub(crate) fn cut_bands(
    src: &mut dyn PointSource,
    global: &dyn BandAxis,
    slices: &[Slice],
    margins: &[f64],
    pass: usize,
    total: Option<u64>,
    progress: &dyn Fn(Progress),
) -> Result<Vec<Band>, ProfileError> {
    let mut bands: Vec<Band> = slices
        .iter()
        .zip(margins)
        .map(|(s, &margin_m)| Band {
            reference: global.point_at(0.5 * (s.from_m + s.to_m)),
            offsets: Vec::new(),
            margin_m,
        })
        .collect();
    // slices are in chainage order; binary search by the widest band's start
    let max_margin = margins.iter().copied().fold(0.0, f64::max);
    let lo: Vec<f64> = slices.iter().map(|s| s.from_m - max_margin).collect();
    let max_w = slices.iter().map(|s| s.to_m - s.from_m).fold(0.0, f64::max) + 2.0 * max_margin;
    let mut seen = 0u64;
    src.pass(&mut |c| {
        let chainages = global.chainages(c);
        for (i, &ch) in chainages.iter().enumerate() {
            if ch.is_nan() {
                continue;
            }
            let p = c.point(i);
            let first = lo.partition_point(|&l| l < ch - max_w);
            for (k, s) in slices.iter().enumerate().skip(first) {
                if s.from_m - max_margin > ch {
                    break;
                }
                let margin = margins[k];
                if ch >= s.from_m - margin && ch <= s.to_m + margin {
                    let r = bands[k].reference;
                    bands[k].offsets.push([(p[0] - r[0]) as f32, (p[1] - r[1]) as f32, (p[2] - r[2]) as f32]);
                }
            }
        }
        seen += c.len() as u64;
        progress(Progress::Reading { pass, points: seen, total });
        Ok(())
    })?;
    Ok(bands)
}

/// The band's points in `frame`: section coordinates and chainage.
pub(crate) fn band_points(band: &Band, frame: &BlockFrame) -> Vec<(P2, f64)> {
    let r = band.reference;
    band.offsets
        .iter()
        .map(|o| {
            let w = [r[0] + o[0] as f64, r[1] + o[1] as f64, r[2] + o[2] as f64];
            let l = frame.block_from_world(w);
            ([l[0], l[2]], l[1])
        })
        .collect()
}

/// The section coordinates (in `frame`) of the band's points in `[from, to)`.
pub(crate) fn slice_points(band: &Band, frame: &BlockFrame, from_m: f64, to_m: f64) -> Vec<P2> {
    let r = band.reference;
    let mut xy: Vec<P2> = Vec::with_capacity(band.offsets.len() / 4);
    for o in &band.offsets {
        let w = [r[0] + o[0] as f64, r[1] + o[1] as f64, r[2] + o[2] as f64];
        let l = frame.block_from_world(w);
        if l[1] >= from_m && l[1] < to_m {
            xy.push([l[0], l[2]]);
        }
    }
    xy
}

/// The points a slice of `s`'s width is promised by its band's mean density.
pub(crate) fn promised_points(s: &Slice, band: &Band) -> f64 {
    let w = s.to_m - s.from_m;
    band.offsets.len() as f64 * w / (w + 2.0 * band.margin_m)
}

/// Where a sparse slice moves (see the module docs): `None` when no data
/// lie within `radius` of it in its block.
pub(crate) fn place_on_data(s: &Slice, points: &[(P2, f64)], need: usize, radius: f64) -> Option<Slice> {
    let w = s.to_m - s.from_m;
    let mid = 0.5 * (s.from_m + s.to_m);
    let mut cs: Vec<f64> = points
        .iter()
        .map(|(_, c)| *c)
        .filter(|c| (c - mid).abs() <= radius && *c >= s.block_from_m && *c < s.block_to_m)
        .collect();
    cs.sort_by(f64::total_cmp);
    let window = |c: f64| {
        let (lo, hi) = clamp_slice(c, w, s.block_from_m, s.block_to_m);
        (cs.partition_point(|&x| x < lo), cs.partition_point(|&x| x < hi))
    };
    // candidates by distance from the slice's middle
    let split = cs.partition_point(|&c| c < mid);
    let (mut below, mut above) = (split, split);
    while below > 0 || above < cs.len() {
        let take_above = below == 0 || (above < cs.len() && cs[above] - mid <= mid - cs[below - 1]);
        let c = if take_above {
            above += 1;
            cs[above - 1]
        } else {
            below -= 1;
            cs[below]
        };
        let (i, j) = window(c);
        if j - i >= need {
            let centre = cs[i + (j - i) / 2];
            let (from_m, to_m) = clamp_slice(centre, w, s.block_from_m, s.block_to_m);
            return Some(Slice { chainage_m: centre, from_m, to_m, nominal_chainage_m: Some(s.chainage_m), ..*s });
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    fn slice(c: f64) -> Slice {
        let (from_m, to_m) = clamp_slice(c, 0.1, 0.0, 20.0);
        Slice {
            block: 0,
            section: 1,
            chainage_m: c,
            from_m,
            to_m,
            block_from_m: 0.0,
            block_to_m: 20.0,
            nominal_chainage_m: None,
        }
    }

    /// Profiles of 100 points every 0.5 m, each 4 mm thick in chainage about its plane.
    fn profiles(from: f64, to: f64) -> Vec<(P2, f64)> {
        let mut v = Vec::new();
        let mut c = from;
        while c <= to + 1e-9 {
            v.extend((0..100).map(|k| ([k as f64, 0.0], c - 0.002 + 0.00004 * k as f64)));
            c += 0.5;
        }
        v
    }

    #[test]
    fn a_sparse_slice_moves_to_the_nearest_profile_and_takes_it_whole() {
        let pts = profiles(3.0, 5.0);
        // 3.8 m: 0.2 m from the profile at 4.0, 0.3 m from 3.5
        let s = place_on_data(&slice(3.8), &pts, 20, 1.9).unwrap();
        assert!((s.chainage_m - 4.0).abs() < 0.002, "{s:?}");
        assert_eq!(s.nominal_chainage_m, Some(3.8));
        assert_eq!(pts.iter().filter(|(_, c)| *c >= s.from_m && *c < s.to_m).count(), 100);
        // the block's first slice (clamped to [0, 0.1]) stays in the block
        let pts = profiles(-0.25, 2.0);
        let s = place_on_data(&slice(0.0), &pts, 20, 1.9).unwrap();
        assert!((s.chainage_m - 0.25).abs() < 0.002 && s.from_m >= 0.0, "{s:?}");
        // nothing within the radius: no move
        assert!(place_on_data(&slice(7.6), &profiles(10.0, 12.0), 20, 1.9).is_none());
        // a stray point is not data: it needs `need` points in its window
        let stray = vec![([0.0, 0.0], 3.85)];
        let mut pts = profiles(4.5, 5.0);
        pts.extend(stray);
        let s = place_on_data(&slice(3.8), &pts, 20, 1.9).unwrap();
        assert!((s.chainage_m - 4.5).abs() < 0.002, "{s:?}");
    }

    #[test]
    fn band_margins_reach_the_nearest_subsample_point_within_the_radius() {
        let slices = [slice(0.0), slice(3.8), slice(7.6)];
        // subsample points at 0.02 and at 3.5 and 10.0
        let m = band_margins(&slices, &[0.02, 3.5, 10.0], 0.25, 1.9);
        assert_eq!(m[0], 0.25, "covered by the subsample");
        // 3.8: slice [3.75, 3.85], nearest 3.5 is 0.25 below: 0.25 + 0.1
        assert!((m[1] - 0.35).abs() < 1e-12, "{m:?}");
        // 7.6: nearest at 10.0, 2.35 above: capped at the radius
        assert_eq!(m[2], 1.9);
    }
}
