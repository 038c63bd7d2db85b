//! The tie points' residual map along the tunnel (docs/ties.md): one
//! figure per image calibrated by ties, chainage across and arc up, each
//! tie the adjustment used coloured by its residual (blue 0 to red at the
//! scale and beyond), the rejected ones as grey crosses.

use crate::svg::{Panel, Svg};
use std::fmt::Write;

/// One row of ties.csv as the figure draws it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TiePoint {
    /// chainage (m)
    pub chainage_m: f64,
    /// arc on the lining (m)
    pub arc_m: f64,
    /// the residual's length (mm) for a tie the adjustment used, else `None`
    pub residual_mm: Option<f64>,
}

/// The colour of a residual of `mm` on a scale to `scale_mm`: blue (0)
/// through yellow to red (the scale and beyond).
pub fn residual_rgb(mm: f64, scale_mm: f64) -> [u8; 3] {
    let t = (mm / scale_mm.max(1e-9)).clamp(0.0, 1.0);
    let stops = [[33.0, 102.0, 172.0], [240.0, 200.0, 60.0], [178.0, 24.0, 43.0]];
    let (a, b, u) = if t < 0.5 { (stops[0], stops[1], 2.0 * t) } else { (stops[1], stops[2], 2.0 * t - 1.0) };
    [0, 1, 2].map(|q| (a[q] + (b[q] - a[q]) * u).round() as u8)
}

/// The residual map of one image's ties as SVG: `scale_mm` the colour
/// scale's top (the used residuals' 95th percentile rounded up to 5 mm, at
/// least 5 mm, when `None`).
pub fn tie_residual_figure(image: &str, ties: &[TiePoint], scale_mm: Option<f64>) -> String {
    let mut svg = Svg::new(900.0, 380.0);
    let finite: Vec<&TiePoint> = ties.iter().filter(|t| t.chainage_m.is_finite() && t.arc_m.is_finite()).collect();
    if finite.is_empty() {
        svg.text(450.0, 190.0, 14.0, "middle", &format!("{image}: no tie points"));
        return svg.finish();
    }
    let range = |f: &dyn Fn(&TiePoint) -> f64| {
        let (lo, hi) = finite.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), t| (a.min(f(t)), b.max(f(t))));
        let pad = 0.02 * (hi - lo).max(0.1);
        (lo - pad, hi + pad)
    };
    let p = Panel {
        left: 70.0,
        top: 40.0,
        width: 700.0,
        height: 280.0,
        x: range(&|t| t.chainage_m),
        y: range(&|t| t.arc_m),
    };
    let mut used: Vec<f64> = finite.iter().filter_map(|t| t.residual_mm).collect();
    used.sort_by(f64::total_cmp);
    let scale = scale_mm.unwrap_or_else(|| {
        let p95 = used.get(((used.len().max(1) - 1) as f64 * 0.95).round() as usize).copied().unwrap_or(0.0);
        ((p95 / 5.0).ceil() * 5.0).max(5.0)
    });
    let median = used.get(used.len() / 2).copied().unwrap_or(f64::NAN);
    svg.axes(
        &p,
        "chainage (m)",
        "arc on the lining (m)",
        &format!(
            "{image}: tie residuals along the run ({} used of {}, median {:.1} mm)",
            used.len(),
            finite.len(),
            median
        ),
    );
    let mut body = String::from(r##"<g stroke="#999" stroke-width="1">"##);
    for t in finite.iter().filter(|t| t.residual_mm.is_none()) {
        let (x, y) = (p.px(t.chainage_m), p.py(t.arc_m));
        let _ = write!(
            body,
            r#"<path d="M{:.1},{:.1}L{:.1},{:.1}M{:.1},{:.1}L{:.1},{:.1}"/>"#,
            x - 2.0,
            y - 2.0,
            x + 2.0,
            y + 2.0,
            x - 2.0,
            y + 2.0,
            x + 2.0,
            y - 2.0
        );
    }
    body.push_str("</g>");
    for t in &finite {
        if let Some(r) = t.residual_mm {
            let [cr, cg, cb] = residual_rgb(r, scale);
            let _ = write!(
                body,
                r#"<circle cx="{:.1}" cy="{:.1}" r="2.5" fill="rgb({cr},{cg},{cb})"/>"#,
                p.px(t.chainage_m),
                p.py(t.arc_m)
            );
        }
    }
    svg.raw(&body);
    // the colour scale
    let (x0, y0, h) = (800.0, 60.0, 200.0);
    for j in 0..20 {
        let [cr, cg, cb] = residual_rgb(scale * (19 - j) as f64 / 19.0, scale);
        svg.raw(&format!(
            r#"<rect x="{x0}" y="{:.1}" width="16" height="{:.1}" fill="rgb({cr},{cg},{cb})"/>"#,
            y0 + h * j as f64 / 20.0,
            h / 20.0 + 0.5
        ));
    }
    svg.text(x0 + 22.0, y0 + 8.0, 11.0, "start", &format!("{scale:.0} mm"));
    svg.text(x0 + 22.0, y0 + h, 11.0, "start", "0 mm");
    svg.text(x0, y0 + h + 24.0, 11.0, "start", "x: not used");
    svg.finish()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_scale_runs_blue_to_red_and_the_figure_draws_every_tie() {
        assert_eq!(residual_rgb(0.0, 10.0), [33, 102, 172]);
        assert_eq!(residual_rgb(10.0, 10.0), [178, 24, 43]);
        assert_eq!(residual_rgb(50.0, 10.0), [178, 24, 43]);
        let ties: Vec<TiePoint> = (0..30)
            .map(|j| TiePoint {
                chainage_m: j as f64,
                arc_m: 20.0 + (j % 3) as f64,
                residual_mm: (j % 5 != 0).then_some(j as f64 * 0.5),
            })
            .collect();
        let s = tie_residual_figure("lw", &ties, None);
        assert_eq!(s.matches("<circle").count(), 24, "the used ties");
        assert_eq!(s.matches("<path d=").count(), 6, "the others, crossed");
        // the used residuals 0.5..14.5 mm: p95 14.0 -> a 15 mm scale
        assert!(s.contains(">15 mm<") && s.contains("24 used of 30"), "{s}");
        assert!(tie_residual_figure("lw", &[], None).contains("no tie points"));
    }
}
