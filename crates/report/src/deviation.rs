//! The design model's developed deviation map: its colour scale (shared by
//! the PNG preview and the report's figure) and the report's SVG figure.

use crate::svg::{ticks, Panel, Svg};
use std::fmt::Write;

/// The colour of a deviation on a diverging scale: blue (under-break,
/// `-scale_mm` and beyond) through white (0) to red (over-break,
/// `+scale_mm` and beyond); grey for no data (NaN).
pub fn deviation_rgb(deviation_mm: f64, scale_mm: f64) -> [u8; 3] {
    if deviation_mm.is_nan() {
        return [200, 200, 200];
    }
    let t = (deviation_mm / scale_mm.max(1e-9)).clamp(-1.0, 1.0);
    let fade = |full: f64, t: f64| (255.0 + (full - 255.0) * t).round() as u8;
    if t >= 0.0 {
        [fade(178.0, t), fade(24.0, t), fade(43.0, t)]
    } else {
        [fade(33.0, -t), fade(102.0, -t), fade(172.0, -t)]
    }
}

/// The colour scale's half range for a map: the 99th percentile of
/// |deviation| rounded up to 10 mm, at least 10 mm.
pub fn deviation_scale_mm(deviations_mm: &[f64]) -> f64 {
    let mut a: Vec<f64> = deviations_mm.iter().filter(|v| v.is_finite()).map(|v| v.abs()).collect();
    if a.is_empty() {
        return 10.0;
    }
    a.sort_by(f64::total_cmp);
    let p99 = a[((a.len() - 1) as f64 * 0.99).round() as usize];
    ((p99 / 10.0).ceil() * 10.0).max(10.0)
}

/// What the report's deviation figure draws of one block's map.
#[derive(Debug, Clone)]
pub struct DeviationFigure<'a> {
    /// block index
    pub block: usize,
    /// columns (chainage)
    pub width: u32,
    /// rows (design arc)
    pub height: u32,
    /// chainage of column 0 (m)
    pub chainage0_m: f64,
    /// chainage step (m)
    pub column_spacing_m: f64,
    /// design arc of row 0 (m)
    pub arc0_m: f64,
    /// arc step (m)
    pub arc_step_m: f64,
    /// deviations (mm, NaN: no data), `height` rows of `width`
    pub deviation_mm: &'a [f64],
}

/// The developed deviation map of a block as SVG: chainage across, design
/// arc up, cells coloured by [`deviation_rgb`] (rows merged to at most 200
/// bands by their mean), with the colour scale.
pub fn deviation_figure(f: &DeviationFigure) -> String {
    let (w, h) = (f.width as usize, f.height as usize);
    let scale = deviation_scale_mm(f.deviation_mm);
    let x1 = f.chainage0_m + f.width as f64 * f.column_spacing_m;
    let y1 = f.arc0_m + f.height as f64 * f.arc_step_m;
    let p = Panel { left: 70.0, top: 40.0, width: 560.0, height: 360.0, x: (f.chainage0_m, x1), y: (f.arc0_m, y1) };
    let mut svg = Svg::new(760.0, 460.0);
    let band = h.div_ceil(200).max(1);
    let mut body = String::new();
    for col in 0..w {
        for r0 in (0..h).step_by(band) {
            let vals: Vec<f64> =
                (r0..(r0 + band).min(h)).map(|r| f.deviation_mm[r * w + col]).filter(|v| !v.is_nan()).collect();
            let v = if vals.is_empty() { f64::NAN } else { vals.iter().sum::<f64>() / vals.len() as f64 };
            let [cr, cg, cb] = deviation_rgb(v, scale);
            let (xa, xb) = (
                p.px(f.chainage0_m + col as f64 * f.column_spacing_m),
                p.px(f.chainage0_m + (col + 1) as f64 * f.column_spacing_m),
            );
            let rows_end = (r0 + band).min(h);
            let (ya, yb) = (p.py(f.arc0_m + rows_end as f64 * f.arc_step_m), p.py(f.arc0_m + r0 as f64 * f.arc_step_m));
            let _ = write!(
                body,
                "<rect x=\"{xa:.1}\" y=\"{ya:.1}\" width=\"{:.1}\" height=\"{:.1}\" fill=\"#{cr:02x}{cg:02x}{cb:02x}\"/>",
                (xb - xa).max(0.1),
                (yb - ya).max(0.1)
            );
        }
    }
    svg.raw(&body);
    svg.axes(
        &p,
        "chainage (m)",
        "design arc (m)",
        &format!("Block {}: deviation from the design (over-break positive)", f.block),
    );
    // the colour scale
    let (bx, by, bh) = (660.0, 40.0, 360.0);
    let mut bar = String::new();
    for k in 0..60 {
        let v = scale * (1.0 - 2.0 * (k as f64 + 0.5) / 60.0);
        let [cr, cg, cb] = deviation_rgb(v, scale);
        let _ = write!(
            bar,
            "<rect x=\"{bx:.1}\" y=\"{:.1}\" width=\"18\" height=\"{:.2}\" fill=\"#{cr:02x}{cg:02x}{cb:02x}\"/>",
            by + bh * k as f64 / 60.0,
            bh / 60.0 + 0.05
        );
    }
    svg.raw(&bar);
    for t in ticks(-scale, scale, 4) {
        svg.text(bx + 24.0, by + bh * (scale - t) / (2.0 * scale) + 4.0, 11.0, "start", &format!("{t:.0} mm"));
    }
    svg.finish()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_scale_is_white_at_zero_and_saturates_symmetrically() {
        assert_eq!(deviation_rgb(0.0, 50.0), [255, 255, 255]);
        assert_eq!(deviation_rgb(50.0, 50.0), deviation_rgb(500.0, 50.0));
        assert_eq!(deviation_rgb(50.0, 50.0), [178, 24, 43]);
        assert_eq!(deviation_rgb(-50.0, 50.0), [33, 102, 172]);
        assert_eq!(deviation_rgb(f64::NAN, 50.0), [200, 200, 200]);
        assert_eq!(deviation_scale_mm(&[1.0, -3.0, f64::NAN]), 10.0);
        assert_eq!(deviation_scale_mm(&[80.0; 10]), 80.0);
        assert_eq!(deviation_scale_mm(&[-81.0; 10]), 90.0);
    }

    #[test]
    fn the_figure_draws_every_column_and_the_scale() {
        let d: Vec<f64> = (0..30).map(|i| if i % 7 == 0 { f64::NAN } else { i as f64 - 15.0 }).collect();
        let s = deviation_figure(&DeviationFigure {
            block: 2,
            width: 3,
            height: 10,
            chainage0_m: 40.0,
            column_spacing_m: 0.5,
            arc0_m: 1.0,
            arc_step_m: 0.01,
            deviation_mm: &d,
        });
        assert!(s.contains("<svg") && s.contains("Block 2") && s.contains("10 mm"));
        // the background, 3 x 10 cells, 60 bands of the scale
        assert!(s.matches("<rect").count() >= 1 + 30 + 60, "{}", s.matches("<rect").count());
        assert!(s.matches("fill=\"#c8c8c8\"").count() >= 1, "no-data cells are grey");
    }
}
