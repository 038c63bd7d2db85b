//! The design model on the measured lining (SPEC.md, "Lining models",
//! `design`): on every measured curve the design template placed at its
//! best fit ([`tunnelrecon_geometry::design::place`] on the curve's
//! vertices), the signed deviation of the curve from it (over-break
//! positive), the over- and under-break areas and the worst point
//! ([`tunnelrecon_geometry::design::deviation`]); and the developed
//! deviation map of a block ([`deviation_map`]).
//!
//! # The developed map
//! Columns are chainages every `column_spacing_m` (the curves' spacing by
//! default) from the first multiple of it in the block; rows are the
//! design's arc coordinate every `arc_step_m` (10 mm by default) from
//! `arc0_m`, the smallest arc any curve of the block covers, upward (row 0
//! at the right foot for a template listed counter-clockwise). A column's
//! value is the deviation interpolated linearly along the chainage between
//! the two curves either side of it when they are at most
//! `max_chainage_gap_m` apart, otherwise that of a curve within half a
//! column of it, otherwise no data; along the arc each curve's deviations
//! are interpolated linearly between its vertices (by their feet's arcs),
//! with no data across a hole longer than `max_arc_gap_m`.

use crate::measured::{FailedLining, LiningSection};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use tunnelrecon_geometry::design::{deviation, place, DesignProfile, DeviationParams, PlaceParams, PointDeviation};
use tunnelrecon_geometry::stats::percentile;
use tunnelrecon_geometry::P2;

/// Parameters of [`design_deviations`]. With `place.rotation` the
/// rotation is fitted per block (the median of its curves' free fits) and
/// each curve's offset then fitted with it: the set-out of a design (and
/// the roll of a block frame) is one rotation for the block, and one
/// curve's lever on it (the walls; the crown is concentric with the design
/// axis) leaves it +/- 2 mrad uncertain on the design twin, 10 mm at a 5 m
/// wall.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct DesignParams {
    /// the placement's parameters (offset only unless `rotation`)
    pub place: PlaceParams,
    /// the deviation's parameters (holes in the curve); its
    /// `on_design_band_m` is set per curve to the placement's inlier band
    /// (`place.inlier_sigmas` times the robust scale): deviations within
    /// the lining's noise about the design are not counted as break area
    pub deviation: DeviationParams,
}

/// The worst point of a section's deviation.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct WorstPoint {
    /// arc coordinate on the placed design (m)
    pub arc_m: f64,
    /// signed deviation there (m, over-break positive)
    pub deviation_m: f64,
}

/// One section of the design model (profile.json `design[]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DesignSection {
    /// block index
    pub block: usize,
    /// chainage of the measured curve (m)
    pub chainage_m: f64,
    /// where the design axis lies in the block's section frame (m)
    pub offset_m: P2,
    /// the template's rotation (rad, counter-clockwise; 0 unless fitted)
    pub rotation_rad: f64,
    /// rms distance of the placement's inliers from the design (m)
    pub rms_m: f64,
    /// area between curve and design where the lining is outside it (m^2)
    pub over_break_m2: f64,
    /// area where the lining is inside the design (m^2, positive)
    pub under_break_m2: f64,
    /// design arc over which the areas are integrated (m)
    pub covered_arc_m: f64,
    /// the point of largest |deviation|
    pub worst: WorstPoint,
}

/// The deviation of one curve along the design's arc: what the map samples.
#[derive(Debug, Clone, PartialEq)]
pub struct DeviationCurve {
    /// block index
    pub block: usize,
    /// chainage of the curve (m)
    pub chainage_m: f64,
    /// the curve's vertices' deviations, sorted by arc
    pub by_arc: Vec<PointDeviation>,
}

/// What [`design_deviations`] found.
#[derive(Debug, Clone, Default)]
pub struct DesignDeviations {
    /// one per placed curve, in the curves' order
    pub sections: Vec<DesignSection>,
    /// the deviation profiles of the same curves
    pub curves: Vec<DeviationCurve>,
    /// curves on which the design could not be placed, with the reason
    pub failed: Vec<FailedLining>,
}

/// Place `template` on every curve of `lining` and measure the curve's
/// deviation from it (see the module docs). A curve that cannot be placed
/// (too few inliers, no convergence) is reported in `failed`, not fatal.
pub fn design_deviations(
    lining: &[LiningSection],
    template: &DesignProfile,
    params: &DesignParams,
) -> DesignDeviations {
    let mut out = DesignDeviations::default();
    // a fitted rotation is the block's: the median of its curves' own
    // rotations, then every curve placed with it fixed
    let mut block_rotation: BTreeMap<usize, f64> = BTreeMap::new();
    if params.place.rotation {
        let mut per_block: BTreeMap<usize, Vec<f64>> = BTreeMap::new();
        for c in lining {
            if let Ok(p) = place(template, &c.points_m, &params.place) {
                per_block.entry(c.block).or_default().push(p.rotation_rad);
            }
        }
        for (b, r) in per_block {
            if let Some(m) = percentile(&r, 50.0) {
                block_rotation.insert(b, m);
            }
        }
    }
    for c in lining {
        let fail = |reason: String| FailedLining { block: c.block, chainage_m: c.chainage_m, reason };
        let fixed = block_rotation.get(&c.block).and_then(|&r| template.placed(template.offset_m(), r).ok());
        let (tpl, pp) = match &fixed {
            Some(t) => (t, PlaceParams { rotation: false, ..params.place }),
            None => (template, params.place),
        };
        let placed = match place(tpl, &c.points_m, &pp) {
            Ok(p) => p,
            Err(e) => {
                out.failed.push(fail(format!("the design cannot be placed on the curve: {e}")));
                continue;
            }
        };
        // the placement's inlier band is the lining's noise about the design: not break
        let dev_params =
            DeviationParams { on_design_band_m: params.place.inlier_sigmas * placed.scale_m, ..params.deviation };
        let d = match deviation(&placed.profile, &c.points_m, &dev_params) {
            Ok(d) => d,
            Err(e) => {
                out.failed.push(fail(format!("the deviation cannot be measured: {e}")));
                continue;
            }
        };
        out.sections.push(DesignSection {
            block: c.block,
            chainage_m: c.chainage_m,
            offset_m: placed.offset_m,
            rotation_rad: placed.rotation_rad,
            rms_m: placed.rms_m,
            over_break_m2: d.over_break_area_m2,
            under_break_m2: d.under_break_area_m2,
            covered_arc_m: d.covered_arc_m,
            worst: WorstPoint { arc_m: d.worst.arc_m, deviation_m: d.worst.deviation_m },
        });
        let mut by_arc = d.per_point;
        by_arc.sort_by(|a, b| a.arc_m.total_cmp(&b.arc_m));
        out.curves.push(DeviationCurve { block: c.block, chainage_m: c.chainage_m, by_arc });
    }
    out
}

/// Parameters of [`deviation_map`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct MapParams {
    /// distance between columns along the chainage (m)
    pub column_spacing_m: f64,
    /// distance between rows along the design arc (m; default 0.01)
    pub arc_step_m: f64,
    /// two curves further apart than this are not interpolated between (m)
    pub max_chainage_gap_m: f64,
    /// vertices further apart than this along the arc are a hole (m; default 0.5)
    pub max_arc_gap_m: f64,
}

impl MapParams {
    /// The defaults for curves `section_spacing_m` apart: a column per
    /// curve, rows every 10 mm, interpolation across one missing curve.
    pub fn for_spacing(section_spacing_m: f64) -> Self {
        MapParams {
            column_spacing_m: section_spacing_m,
            arc_step_m: 0.01,
            max_chainage_gap_m: 2.01 * section_spacing_m,
            max_arc_gap_m: DeviationParams::default().max_gap_m,
        }
    }
}

/// A block's developed deviation map (see the module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct DeviationMap {
    /// block index
    pub block: usize,
    /// columns (chainage)
    pub width: u32,
    /// rows (design arc)
    pub height: u32,
    /// chainage of column 0 (m)
    pub chainage0_m: f64,
    /// chainage step between columns (m)
    pub column_spacing_m: f64,
    /// design arc of row 0 (m)
    pub arc0_m: f64,
    /// arc step between rows (m)
    pub arc_step_m: f64,
    /// deviations (m, over-break positive), `height` rows of `width`; NaN: no data
    pub deviation_m: Vec<f32>,
}

impl DeviationMap {
    /// The deviation at (row, column) (m), `None` where there is no data.
    pub fn get(&self, row: u32, col: u32) -> Option<f64> {
        let v = *self.deviation_m.get(row as usize * self.width as usize + col as usize)?;
        (!v.is_nan()).then_some(v as f64)
    }
}

/// A curve's deviation at arc `s`, linear between its vertices; `None`
/// outside them or across a hole.
fn at_arc(by_arc: &[PointDeviation], s: f64, max_gap_m: f64) -> Option<f64> {
    let k = by_arc.partition_point(|p| p.arc_m < s);
    if k == 0 {
        return by_arc.first().filter(|p| p.arc_m == s).map(|p| p.deviation_m);
    }
    let (a, b) = (by_arc[k - 1], *by_arc.get(k)?);
    let ds = b.arc_m - a.arc_m;
    if ds > max_gap_m {
        return None;
    }
    let t = if ds > 0.0 { (s - a.arc_m) / ds } else { 0.0 };
    Some(a.deviation_m + t * (b.deviation_m - a.deviation_m))
}

/// The developed deviation map of `block` from its curves' deviations
/// (`curves` in chainage order; other blocks' curves are ignored) over the
/// chainages `[chainage_start_m, chainage_end_m)`; `None` when the block
/// has no curve with deviations or the parameters are not positive.
pub fn deviation_map(
    curves: &[DeviationCurve],
    block: usize,
    chainage_start_m: f64,
    chainage_end_m: f64,
    params: &MapParams,
) -> Option<DeviationMap> {
    let mine: Vec<&DeviationCurve> = curves.iter().filter(|c| c.block == block && !c.by_arc.is_empty()).collect();
    let p = params;
    if mine.is_empty() || !(p.column_spacing_m > 0.0 && p.arc_step_m > 0.0 && chainage_end_m > chainage_start_m) {
        return None;
    }
    let lo = mine.iter().filter_map(|c| c.by_arc.first()).map(|q| q.arc_m).fold(f64::INFINITY, f64::min);
    let hi = mine.iter().filter_map(|c| c.by_arc.last()).map(|q| q.arc_m).fold(f64::NEG_INFINITY, f64::max);
    let arc0_m = (lo / p.arc_step_m).ceil() * p.arc_step_m;
    let height = ((hi - arc0_m) / p.arc_step_m).floor() as i64 + 1;
    let chainage0_m = (chainage_start_m / p.column_spacing_m).ceil() * p.column_spacing_m;
    let width = ((chainage_end_m - chainage0_m) / p.column_spacing_m).ceil() as i64;
    if height < 1 || width < 1 || height > 1 << 20 || width > 1 << 20 {
        return None;
    }
    let (w, h) = (width as usize, height as usize);
    let mut dev = vec![f32::NAN; w * h];
    for col in 0..w {
        let c = chainage0_m + col as f64 * p.column_spacing_m;
        let k = mine.partition_point(|q| q.chainage_m < c);
        let before = k.checked_sub(1).map(|i| mine[i]);
        let after = mine.get(k).copied();
        // the two curves either side, or the one nearest within half a column
        let (a, b, t) = match (before, after) {
            (Some(a), Some(b)) if b.chainage_m - a.chainage_m <= p.max_chainage_gap_m => {
                let span = b.chainage_m - a.chainage_m;
                (a, b, if span > 0.0 { (c - a.chainage_m) / span } else { 0.0 })
            }
            _ => {
                let near = [before, after]
                    .into_iter()
                    .flatten()
                    .filter(|q| (q.chainage_m - c).abs() <= 0.5 * p.column_spacing_m)
                    .min_by(|x, y| (x.chainage_m - c).abs().total_cmp(&(y.chainage_m - c).abs()));
                match near {
                    Some(q) => (q, q, 0.0),
                    None => continue,
                }
            }
        };
        for row in 0..h {
            let s = arc0_m + row as f64 * p.arc_step_m;
            if let (Some(da), Some(db)) = (at_arc(&a.by_arc, s, p.max_arc_gap_m), at_arc(&b.by_arc, s, p.max_arc_gap_m))
            {
                dev[row * w + col] = (da + t * (db - da)) as f32;
            }
        }
    }
    Some(DeviationMap {
        block,
        width: w as u32,
        height: h as u32,
        chainage0_m,
        column_spacing_m: p.column_spacing_m,
        arc0_m,
        arc_step_m: p.arc_step_m,
        deviation_m: dev,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn curve(block: usize, chainage_m: f64, f: impl Fn(f64) -> f64) -> DeviationCurve {
        let by_arc =
            (0..=100).map(|i| 1.0 + 0.02 * i as f64).map(|s| PointDeviation { arc_m: s, deviation_m: f(s) }).collect();
        DeviationCurve { block, chainage_m, by_arc }
    }

    #[test]
    fn the_map_interpolates_linear_deviations_exactly_and_leaves_holes_empty() {
        // deviation linear in arc and chainage: the bilinear map reproduces it at every cell
        let truth = |s: f64, c: f64| 0.01 * s - 0.002 * c;
        let curves: Vec<DeviationCurve> = [0.1, 0.6, 1.1, 2.6]
            .iter()
            .map(|&c| curve(0, c, |s| truth(s, c)))
            .chain([curve(1, 0.3, |_| 9.0)])
            .collect();
        let p = MapParams::for_spacing(0.5);
        let m = deviation_map(&curves, 0, 0.0, 3.0, &p).unwrap();
        assert_eq!((m.width, m.height), (6, 201));
        assert!((m.arc0_m - 1.0).abs() < 1e-12 && m.chainage0_m == 0.0);
        for row in 0..m.height {
            let s = m.arc0_m + row as f64 * m.arc_step_m;
            // columns 0.5 and 1.0 lie between curves 0.5 m apart
            for col in [1u32, 2] {
                let c = col as f64 * 0.5;
                let v = m.get(row, col).unwrap();
                assert!((v - truth(s, c)).abs() < 1e-6, "row {row} col {col}: {v} vs {}", truth(s, c));
            }
            // 1.1 -> 2.6 is 1.5 m (more than the 1.01 m allowed): nothing at 1.5 and 2.0; 2.5 takes the curve at 2.6
            assert_eq!((m.get(row, 3), m.get(row, 4)), (None, None));
            assert!((m.get(row, 5).unwrap() - truth(s, 2.6)).abs() < 1e-6);
            // before the first curve: the nearest within half a column
            assert!((m.get(row, 0).unwrap() - truth(s, 0.1)).abs() < 1e-6);
        }
        // a hole along the arc
        let mut holed = curve(0, 0.5, |_| 0.05);
        holed.by_arc.retain(|q| !(q.arc_m > 1.5 && q.arc_m < 2.2));
        let m = deviation_map(&[holed], 0, 0.0, 1.0, &p).unwrap();
        let row = |s: f64| ((s - m.arc0_m) / m.arc_step_m).round() as u32;
        assert_eq!(m.get(row(1.8), 1), None);
        assert!((m.get(row(1.2), 1).unwrap() - 0.05).abs() < 1e-7);
        assert!(deviation_map(&curves, 7, 0.0, 3.0, &p).is_none());
    }
}
