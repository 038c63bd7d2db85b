//! Significant-change regions of a developed change map.
//!
//! # Algorithm
//! A cell is significant when its change exceeds its level of detection
//! (`|d| > LoD95`, Lague et al. 2013); regions are the 4-connected
//! components of significant cells of one sign (a bulge next to a spall is
//! two regions), scanned in row-major order (stable ids). Regions smaller
//! than `min_cells` are left out: at the 95 % level one cell in twenty of
//! an unchanged lining is significant by chance, and M3C2's cylinders make
//! such cells come in small clusters. Each region reports its extent,
//! area, mean and extreme change and the area of its cells at or above half
//! its peak (the 95th percentile of |d|): the footprint of a change with a
//! sharp edge, which the LoD contour overstates by the cylinder's radius.

use serde::{Deserialize, Serialize};
use tunnelrecon_geometry::serde_f64::nan_if_null;

/// A developed map: `rows` along the chainage, `cols` along the arc.
#[derive(Debug, Clone)]
pub struct ChangeMap {
    /// cells along the arc
    pub cols: usize,
    /// cells along the chainage
    pub rows: usize,
    /// arc of column 0's centre (m)
    pub arc0_m: f64,
    /// chainage of row 0's centre (m)
    pub chainage0_m: f64,
    /// cell size (m), both ways
    pub cell_m: f64,
    /// change per cell (m, NaN without data), row-major
    pub change_m: Vec<f64>,
    /// LoD95 per cell (m)
    pub lod95_m: Vec<f64>,
}

/// Parameters of [`regions`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RegionParams {
    /// smallest region kept (cells), default 8
    pub min_cells: usize,
}

impl Default for RegionParams {
    fn default() -> Self {
        RegionParams { min_cells: 8 }
    }
}

/// A significant-change region.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Region {
    /// id, in row-major order of the first cell
    pub id: usize,
    /// +1 toward the axis (a bulge), -1 away (a spall)
    pub sign: i8,
    /// cells
    pub cells: usize,
    /// area (m^2)
    #[serde(deserialize_with = "nan_if_null")]
    pub area_m2: f64,
    /// area of the cells at or above half the peak |change| (m^2)
    #[serde(deserialize_with = "nan_if_null")]
    pub footprint_m2: f64,
    /// chainage of the centroid (m)
    #[serde(deserialize_with = "nan_if_null")]
    pub chainage_m: f64,
    /// arc of the centroid (m)
    #[serde(deserialize_with = "nan_if_null")]
    pub arc_m: f64,
    /// chainage range (m)
    pub chainage_range_m: [f64; 2],
    /// arc range (m)
    pub arc_range_m: [f64; 2],
    /// mean change (m)
    #[serde(deserialize_with = "nan_if_null")]
    pub mean_change_m: f64,
    /// the change of largest magnitude (m)
    #[serde(deserialize_with = "nan_if_null")]
    pub max_change_m: f64,
}

/// The significant regions of `map` (see the module doc).
pub fn regions(map: &ChangeMap, p: &RegionParams) -> Vec<Region> {
    let (w, h) = (map.cols, map.rows);
    let sign_of = |i: usize| -> i8 {
        let (d, l) = (map.change_m[i], map.lod95_m[i]);
        if d.is_finite() && l.is_finite() && d.abs() > l {
            if d > 0.0 {
                1
            } else {
                -1
            }
        } else {
            0
        }
    };
    let mut label = vec![usize::MAX; w * h];
    let mut out = Vec::new();
    let mut stack = Vec::new();
    for start in 0..w * h {
        let s = sign_of(start);
        if s == 0 || label[start] != usize::MAX {
            continue;
        }
        let mut cells = Vec::new();
        label[start] = out.len();
        stack.push(start);
        while let Some(i) = stack.pop() {
            cells.push(i);
            let (r, c) = (i / w, i % w);
            let mut nb = [usize::MAX; 4];
            if r > 0 {
                nb[0] = i - w;
            }
            if r + 1 < h {
                nb[1] = i + w;
            }
            if c > 0 {
                nb[2] = i - 1;
            }
            if c + 1 < w {
                nb[3] = i + 1;
            }
            for j in nb {
                if j != usize::MAX && label[j] == usize::MAX && sign_of(j) == s {
                    label[j] = out.len();
                    stack.push(j);
                }
            }
        }
        if cells.len() < p.min_cells {
            // keep the label so the cells are not visited again, but no region
            for &i in &cells {
                label[i] = usize::MAX - 1;
            }
            continue;
        }
        let a = map.cell_m * map.cell_m;
        let n = cells.len() as f64;
        let arc = |i: usize| map.arc0_m + (i % w) as f64 * map.cell_m;
        let ch = |i: usize| map.chainage0_m + (i / w) as f64 * map.cell_m;
        let mut mags: Vec<f64> = cells.iter().map(|&i| map.change_m[i].abs()).collect();
        mags.sort_by(f64::total_cmp);
        let peak = mags[((mags.len() - 1) as f64 * 0.95).round() as usize];
        let lo_hi = |f: &dyn Fn(usize) -> f64| {
            cells.iter().fold([f64::INFINITY, f64::NEG_INFINITY], |m, &i| [m[0].min(f(i)), m[1].max(f(i))])
        };
        let (ar, cr) = (lo_hi(&arc), lo_hi(&ch));
        let max = cells.iter().map(|&i| map.change_m[i]).max_by(|x, y| x.abs().total_cmp(&y.abs())).unwrap_or(f64::NAN);
        out.push(Region {
            id: out.len(),
            sign: s,
            cells: cells.len(),
            area_m2: n * a,
            footprint_m2: mags.iter().filter(|&&m| m >= 0.5 * peak).count() as f64 * a,
            chainage_m: cells.iter().map(|&i| ch(i)).sum::<f64>() / n,
            arc_m: cells.iter().map(|&i| arc(i)).sum::<f64>() / n,
            chainage_range_m: [cr[0] - 0.5 * map.cell_m, cr[1] + 0.5 * map.cell_m],
            arc_range_m: [ar[0] - 0.5 * map.cell_m, ar[1] + 0.5 * map.cell_m],
            mean_change_m: cells.iter().map(|&i| map.change_m[i]).sum::<f64>() / n,
            max_change_m: max,
        });
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Brute force: a map with a +10 mm square, a -20 mm disk touching it
    /// and lone noisy cells; the regions are the two shapes, by sign.
    #[test]
    fn two_shapes_of_opposite_sign_are_two_regions_and_specks_are_left_out() {
        let (w, h) = (60, 40);
        let mut d = vec![0.0; w * h];
        for r in 5..25 {
            for c in 5..25 {
                d[r * w + c] = 0.010;
            }
        }
        for r in 0..h {
            for c in 0..w {
                if ((r as f64 - 15.0).powi(2) + (c as f64 - 32.0).powi(2)).sqrt() < 7.0 {
                    d[r * w + c] = -0.020;
                }
            }
        }
        d[35 * w + 50] = 0.01; // a speck
        d[2 * w + 2] = f64::NAN;
        let map = ChangeMap {
            cols: w,
            rows: h,
            arc0_m: 1.0,
            chainage0_m: 10.0,
            cell_m: 0.05,
            change_m: d.clone(),
            lod95_m: vec![0.003; w * h],
        };
        let r = regions(&map, &RegionParams::default());
        assert_eq!(r.len(), 2, "{r:?}");
        let sq = r.iter().find(|x| x.sign == 1).unwrap();
        assert_eq!(sq.cells, 400);
        assert!((sq.area_m2 - 1.0).abs() < 1e-9 && (sq.footprint_m2 - 1.0).abs() < 1e-9);
        assert!((sq.mean_change_m - 0.01).abs() < 1e-12);
        assert!((sq.chainage_m - (10.0 + 14.5 * 0.05)).abs() < 1e-9);
        assert!((sq.arc_range_m[0] - (1.0 + 4.5 * 0.05)).abs() < 1e-9);
        let disk = r.iter().find(|x| x.sign == -1).unwrap();
        let n = d.iter().filter(|v| **v == -0.020).count();
        assert_eq!(disk.cells, n);
        assert_eq!(disk.max_change_m, -0.020);
    }
}
