//! Cracks found on a developed orthophoto put on the lining: the widths
//! at the lining's metric scale across the crack, the centreline in the
//! world through the ortho's geometry, its 3D length and its chainage and
//! arc ranges.

use crate::{summarise_widths, Line};
use tunnelrecon_geometry::P3;
use tunnelrecon_recon::ortho_lofted::OrthoSurface;

/// A crack found on a block's orthophoto, on the lining.
#[derive(Debug, Clone)]
pub struct FoundCrack {
    /// the block
    pub block: usize,
    /// the centreline on the ortho (pixels) and its widths (mm, at the
    /// lining's metric scale)
    pub line: Line,
    /// the centreline in the world (vertices off the lofted lining's feet left out)
    pub world: Vec<P3>,
    /// the widths at the vertices of `world` (mm, NaN where none)
    pub widths_on_lining_mm: Vec<f64>,
    /// 3D length (m)
    pub length_m: f64,
    /// chainage range (m)
    pub chainage_m: [f64; 2],
    /// arc range (m)
    pub arc_m: [f64; 2],
}

/// 3D length of a world polyline (m).
pub fn length_3d(w: &[P3]) -> f64 {
    w.windows(2).map(|s| (0..3).map(|k| (s[1][k] - s[0][k]).powi(2)).sum::<f64>().sqrt()).sum()
}

/// The lining's length per ortho pixel across a centreline `pts`
/// (`[row, col]`) at vertex `k`, where the lining's length per pixel is
/// `metric` (`[along a row step, along a column step]`): the tangent (from
/// the neighbouring vertices) turned by 90 degrees, scaled; 1 for a
/// centreline of one point.
///
/// # Panics
/// If `pts` is empty or `k` is not one of its vertices.
pub fn across_scale_at(metric: [f64; 2], pts: &[[f64; 2]], k: usize) -> f64 {
    let (a, b) = (pts[k.saturating_sub(1)], pts[(k + 1).min(pts.len() - 1)]);
    let (dr, dc) = (b[0] - a[0], b[1] - a[1]);
    let n = dr.hypot(dc);
    if n == 0.0 {
        return 1.0;
    }
    let [sr, sc] = metric;
    // across = the tangent turned by 90 degrees
    let (ar, ac) = (-dc / n, dr / n);
    (ar * sr).hypot(ac * sc)
}

/// [`across_scale_at`] on an ortho `surface`: 1 on a prismatic or swept
/// ortho (its rows and columns are arc and chainage at the resolution); a
/// lofted ortho's columns stretch where the lining changes along the
/// chainage (its `metric_at`; 1 where it has none).
///
/// # Panics
/// On a lofted ortho, if `k` is not one of the vertices of `pts`.
pub fn across_scale(surface: &OrthoSurface, pts: &[[f64; 2]], k: usize) -> f64 {
    let OrthoSurface::Lofted(g) = surface else { return 1.0 };
    match g.metric_at(pts[k][0], pts[k][1]) {
        Some(metric) => across_scale_at(metric, pts, k),
        None => 1.0,
    }
}

/// Crack `line` of block `block`, found on the block's ortho `surface`,
/// on the lining: its widths scaled across the crack ([`across_scale`];
/// the summary widths again where any changed), the vertices that lie on
/// the lining in the world with their widths, its 3D length, and the
/// chainage and arc ranges of all its vertices.
pub fn on_lining(block: usize, mut line: Line, surface: &OrthoSurface) -> FoundCrack {
    let scale: Vec<f64> = (0..line.points.len()).map(|i| across_scale(surface, &line.points, i)).collect();
    for (w, s) in line.widths_mm.iter_mut().zip(&scale) {
        *w *= s;
    }
    if scale.iter().any(|s| *s != 1.0) {
        summarise_widths(&mut line);
    }
    // the vertices on the lining (a lofted lining ends at its feet)
    let (world, widths_on): (Vec<P3>, Vec<f64>) = line
        .points
        .iter()
        .zip(&line.widths_mm)
        .filter_map(|(q, w)| surface.pixel_to_world(q[0], q[1]).map(|p| (p, *w)))
        .unzip();
    let ac: Vec<(f64, f64)> = line.points.iter().map(|q| surface.arc_chainage(q[0], q[1])).collect();
    let range = |f: &dyn Fn(&(f64, f64)) -> f64| {
        ac.iter().map(f).fold([f64::INFINITY, f64::NEG_INFINITY], |r, v| [r[0].min(v), r[1].max(v)])
    };
    FoundCrack {
        block,
        length_m: length_3d(&world),
        world,
        widths_on_lining_mm: widths_on,
        chainage_m: range(&|x| x.1),
        arc_m: range(&|x| x.0),
        line,
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use tunnelrecon_geometry::{BlockFrame, Ellipse, ProfileModel};
    use tunnelrecon_recon::ortho::OrthoGeometry;

    /// A circle of 5 m about (0, 3) along world x; 1 mm pixels, chainage
    /// 10 m at column 0's edge, arc 20 m at row 0's edge.
    fn surface() -> OrthoSurface {
        OrthoGeometry {
            resolution_m: 0.001,
            chainage_origin_m: 10.0,
            arc_origin_m: 20.0,
            profile: ProfileModel::Ellipse(Ellipse::circle(0.0, 3.0, 5.0).unwrap()),
            frame: BlockFrame::new([0.0, 0.0, 0.0], [1.0, 0.0, 0.0], 0.0).unwrap(),
        }
        .into()
    }

    fn line(points: Vec<[f64; 2]>, widths_mm: Vec<f64>) -> Line {
        let mut l = Line { points, length_px: 0.0, widths_mm, width_mean_mm: 0.0, width_max_mm: 0.0, confidence: 1.0 };
        summarise_widths(&mut l);
        l
    }

    #[test]
    fn the_length_of_a_polyline_is_the_sum_of_its_segments() {
        assert_eq!(length_3d(&[[0.0, 0.0, 0.0], [3.0, 4.0, 0.0], [3.0, 4.0, 12.0]]), 17.0);
        assert_eq!(length_3d(&[[1.0, 2.0, 3.0]]), 0.0);
        assert_eq!(length_3d(&[]), 0.0);
    }

    #[test]
    fn the_scale_across_a_crack_is_the_metric_across_its_tangent() {
        let m = [2.0, 3.0];
        // along the columns (a row held): across is a row step
        assert_eq!(across_scale_at(m, &[[5.0, 0.0], [5.0, 1.0], [5.0, 2.0]], 1), 2.0);
        // along the rows: across is a column step
        assert_eq!(across_scale_at(m, &[[0.0, 5.0], [4.0, 5.0]], 0), 3.0);
        // at 45 degrees: hypot(2, 3) / sqrt(2)
        let d = across_scale_at(m, &[[0.0, 0.0], [1.0, 1.0], [2.0, 2.0]], 2);
        assert!((d - 13f64.sqrt() / 2f64.sqrt()).abs() < 1e-15, "{d}");
        // one point: no tangent
        assert_eq!(across_scale_at(m, &[[1.0, 1.0]], 0), 1.0);
        // a prismatic ortho: 1 whatever the direction
        assert_eq!(across_scale(&surface(), &[[0.0, 0.0], [1.0, 1.0]], 0), 1.0);
    }

    #[test]
    fn a_crack_along_the_chainage_and_one_along_the_arc_have_their_3d_lengths() {
        let s = surface();
        // 100 px along a row: 0.1 m along the axis, a straight line in 3D
        let c = on_lining(3, line(vec![[100.0, 0.0], [100.0, 50.0], [100.0, 100.0]], vec![1.0, 2.0, f64::NAN]), &s);
        assert_eq!(c.block, 3);
        assert!((c.length_m - 0.1).abs() < 1e-9, "{}", c.length_m);
        assert!((c.chainage_m[0] - 10.0005).abs() < 1e-12 && (c.chainage_m[1] - 10.1005).abs() < 1e-12);
        assert!((c.arc_m[0] - 19.8995).abs() < 1e-12 && c.arc_m[0] == c.arc_m[1], "{:?}", c.arc_m);
        assert_eq!(c.world.len(), 3);
        // the prismatic ortho keeps the widths as measured
        assert_eq!(c.line.widths_mm[..2], [1.0, 2.0]);
        assert!(c.widths_on_lining_mm[2].is_nan() && c.line.width_mean_mm == 1.5);
        // 3 000 px along a column: 3 m of arc on the 5 m circle, 3 segments: 3 chords of 1 m of arc
        let d = on_lining(0, line(vec![[0.0, 7.0], [1000.0, 7.0], [2000.0, 7.0], [3000.0, 7.0]], vec![1.0; 4]), &s);
        let chord = 10.0 * 0.1f64.sin();
        assert!((d.length_m - 3.0 * chord).abs() < 1e-9, "{} {}", d.length_m, 3.0 * chord);
        assert!((d.arc_m[1] - d.arc_m[0] - 3.0).abs() < 1e-12 && d.chainage_m[0] == d.chainage_m[1]);
        // each world vertex on the circle
        for w in &d.world {
            assert!((w[1].hypot(w[2] - 3.0) - 5.0).abs() < 1e-9, "{w:?}");
        }
    }
}
