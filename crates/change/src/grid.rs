//! A block's developed grid for the change maps: cells of `cell_m` in
//! chainage x arc on the block's profile, their centres in the world (the
//! M3C2 core points), the map of values at them for [`crate::regions`],
//! and the epochs' points near the block.

use crate::regions::ChangeMap;
use tunnelrecon_geometry::{BlockFrame, Profile, P3};

/// A cloud's point in a block: world, section `(x, y)` and chainage (m).
pub type BlockPoint = (P3, [f64; 2], f64);

/// The points of `cloud` in the block of `frame` from chainage
/// `chainage_m[0] - margin_m` to `chainage_m[1] + margin_m`, at or above
/// the lining's floor `floor_y_m` (block-frame height; `NEG_INFINITY` for
/// none), in the cloud's order.
pub fn points_near_block(
    frame: &BlockFrame,
    cloud: &[P3],
    chainage_m: [f64; 2],
    margin_m: f64,
    floor_y_m: f64,
) -> Vec<BlockPoint> {
    let [c0, c1] = chainage_m;
    cloud
        .iter()
        .filter_map(|w| {
            let l = frame.block_from_world(*w);
            let (q, c) = ([l[0], l[2]], l[1]);
            (c >= c0 - margin_m && c <= c1 + margin_m && q[1] >= floor_y_m).then_some((*w, q, c))
        })
        .collect()
}

/// The whole cells of `cell_m` from the low ends of a block's chainage and
/// arc ranges (a partial cell at the high ends left out): `width` columns
/// along the chainage, `height` rows along the arc; values on it are
/// row-major, rows arc, columns chainage (as the deviation maps).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DevelopedGrid {
    /// chainage of the low edge of column 0 (m)
    pub chainage_lo_m: f64,
    /// arc of the low edge of row 0 (m, the profile's arc: ccw from the invert)
    pub arc_lo_m: f64,
    /// the cell's side (m)
    pub cell_m: f64,
    /// cells along the chainage
    pub width: usize,
    /// cells along the arc
    pub height: usize,
}

impl DevelopedGrid {
    /// The grid of chainages `chainage_m[0]..chainage_m[1]` and arcs
    /// `arc_m[0]..arc_m[1]`.
    pub fn new(chainage_m: [f64; 2], arc_m: [f64; 2], cell_m: f64) -> Self {
        let (width, height) = (
            ((chainage_m[1] - chainage_m[0]) / cell_m).floor() as usize,
            ((arc_m[1] - arc_m[0]) / cell_m).floor() as usize,
        );
        DevelopedGrid { chainage_lo_m: chainage_m[0], arc_lo_m: arc_m[0], cell_m, width, height }
    }

    /// Whether it has no cell.
    pub fn is_empty(&self) -> bool {
        self.width == 0 || self.height == 0
    }

    /// Chainage of column 0's centre (m).
    pub fn chainage0_m(&self) -> f64 {
        self.chainage_lo_m + 0.5 * self.cell_m
    }

    /// Arc of row 0's centre (m).
    pub fn arc0_m(&self) -> f64 {
        self.arc_lo_m + 0.5 * self.cell_m
    }

    /// The cells' centres in the world, row-major (rows arc, columns
    /// chainage): `profile`'s point at the row's arc, at the column's
    /// chainage along `frame`'s axis.
    pub fn core_points(&self, profile: &impl Profile, frame: &BlockFrame) -> Vec<P3> {
        let cell = self.cell_m;
        let mut core = Vec::with_capacity(self.width * self.height);
        for r in 0..self.height {
            let arc = self.arc_lo_m + (r as f64 + 0.5) * cell;
            let (q, _) = profile.point_at_arc(arc);
            for c in 0..self.width {
                core.push(frame.world_from_block([q[0], self.chainage_lo_m + (c as f64 + 0.5) * cell, q[1]]));
            }
        }
        core
    }

    /// The [`ChangeMap`] of values on the grid (`change_m`, `lod95_m`:
    /// row-major, rows arc, as [`core_points`](Self::core_points)): the
    /// map's rows are the grid's columns (chainage), its columns the grid's
    /// rows (arc).
    ///
    /// # Panics
    /// If `change_m` or `lod95_m` holds fewer than the grid's
    /// `width x height` values.
    pub fn change_map(&self, change_m: &[f64], lod95_m: &[f64]) -> ChangeMap {
        let (width, height) = (self.width, self.height);
        let mut change = vec![f64::NAN; width * height];
        let mut lod = vec![f64::NAN; width * height];
        for r in 0..height {
            for c in 0..width {
                change[c * height + r] = change_m[r * width + c];
                lod[c * height + r] = lod95_m[r * width + c];
            }
        }
        ChangeMap {
            cols: height,
            rows: width,
            arc0_m: self.arc0_m(),
            chainage0_m: self.chainage0_m(),
            cell_m: self.cell_m,
            change_m: change,
            lod95_m: lod,
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use tunnelrecon_geometry::Ellipse;

    fn frame() -> BlockFrame {
        // the axis along world y from (100, 200, 10); chainage 50 there
        BlockFrame::new([100.0, 200.0, 10.0], [0.0, 1.0, 0.0], 50.0).unwrap()
    }

    #[test]
    fn the_grid_counts_whole_cells_from_the_low_ends() {
        let g = DevelopedGrid::new([50.0, 52.47], [1.0, 1.33], 0.1);
        assert_eq!((g.width, g.height), (24, 3));
        assert!((g.chainage0_m() - 50.05).abs() < 1e-12 && (g.arc0_m() - 1.05).abs() < 1e-12);
        assert!(!g.is_empty());
        assert!(DevelopedGrid::new([50.0, 50.09], [1.0, 3.0], 0.1).is_empty());
    }

    #[test]
    fn the_core_points_lie_on_the_profile_a_cell_apart() {
        // a circle of 5 m about the section point (0, 3)
        let r = 5.0;
        let circle = Ellipse::circle(0.0, 3.0, r).unwrap();
        let f = frame();
        let cell = 0.25;
        let g = DevelopedGrid::new([50.0, 51.0], [2.0, 3.0], cell);
        assert_eq!((g.width, g.height), (4, 4));
        let core = g.core_points(&circle, &f);
        assert_eq!(core.len(), 16);
        for (i, w) in core.iter().enumerate() {
            let (row, col) = (i / g.width, i % g.width);
            let l = f.block_from_world(*w);
            // on the circle, at the column's chainage
            assert!(((l[0]).hypot(l[2] - 3.0) - r).abs() < 1e-9, "{l:?}");
            assert!((l[1] - (50.0 + (col as f64 + 0.5) * cell)).abs() < 1e-9, "{l:?}");
            // at the row's arc: the angle from the invert (0, -2) is arc / r, counter-clockwise
            let theta = (2.0 + (row as f64 + 0.5) * cell) / r;
            assert!((l[0] - r * theta.sin()).abs() < 1e-9 && (l[2] - (3.0 - r * theta.cos())).abs() < 1e-9, "{l:?}");
        }
        // neighbours along the arc: the chord of a cell, 2 r sin(cell / 2r)
        let d = (0..3).map(|k| (core[g.width][k] - core[0][k]).powi(2)).sum::<f64>().sqrt();
        assert!((d - 2.0 * r * (cell / (2.0 * r)).sin()).abs() < 1e-9, "{d}");
    }

    #[test]
    fn the_change_map_is_the_grid_transposed() {
        let g = DevelopedGrid::new([10.0, 10.3], [0.0, 0.2], 0.1);
        assert_eq!((g.width, g.height), (3, 2));
        // rows arc, columns chainage: value = 10 row + col
        let v: Vec<f64> = (0..6).map(|i| (10 * (i / 3) + i % 3) as f64).collect();
        let lod: Vec<f64> = v.iter().map(|x| -x).collect();
        let m = g.change_map(&v, &lod);
        assert_eq!((m.rows, m.cols), (3, 2));
        // the map's row = chainage column, its column = arc row
        assert_eq!(m.change_m, vec![0.0, 10.0, 1.0, 11.0, 2.0, 12.0]);
        assert_eq!(m.lod95_m, vec![-0.0, -10.0, -1.0, -11.0, -2.0, -12.0]);
        assert!((m.chainage0_m - 10.05).abs() < 1e-12 && (m.arc0_m - 0.05).abs() < 1e-12 && m.cell_m == 0.1);
    }

    #[test]
    fn the_points_near_a_block_are_within_its_chainages_and_margin_above_the_floor() {
        let f = frame();
        // points given in the block frame [x, chainage, y]
        let at = |x: f64, c: f64, y: f64| f.world_from_block([x, c, y]);
        let cloud =
            [at(1.0, 49.6, 0.0), at(1.0, 49.4, 0.0), at(-2.0, 55.5, 1.0), at(-2.0, 55.6, 1.0), at(0.5, 52.0, -1.5)];
        let near = points_near_block(&f, &cloud, [50.0, 55.0], 0.5, -1.0);
        let got: Vec<(f64, f64, f64)> = near.iter().map(|(_, q, c)| (q[0], *c, q[1])).collect();
        assert_eq!(got.len(), 2, "{got:?}");
        for ((x, c, y), want) in got.iter().zip([(1.0, 49.6, 0.0), (-2.0, 55.5, 1.0)]) {
            assert!((x - want.0).abs() < 1e-9 && (c - want.1).abs() < 1e-9 && (y - want.2).abs() < 1e-9, "{got:?}");
        }
        assert_eq!(near[0].0, cloud[0]);
        // no floor: the point below -1 m comes in
        assert_eq!(points_near_block(&f, &cloud, [50.0, 55.0], 0.5, f64::NEG_INFINITY).len(), 3);
    }
}
