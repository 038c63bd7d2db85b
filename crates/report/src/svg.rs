//! A very small SVG plotting kit: panels with linear axes, ticks, points,
//! polylines, bars and text. Output is deterministic (fixed decimals).

use std::fmt::Write;

/// A drawing being built.
pub struct Svg {
    width: f64,
    height: f64,
    body: String,
}

/// A rectangular plot area with data-to-pixel scales.
#[derive(Debug, Clone, Copy)]
pub struct Panel {
    /// left edge (px)
    pub left: f64,
    /// top edge (px)
    pub top: f64,
    /// width (px)
    pub width: f64,
    /// height (px)
    pub height: f64,
    /// data x range
    pub x: (f64, f64),
    /// data y range
    pub y: (f64, f64),
}

impl Panel {
    /// Data x to pixels.
    pub fn px(&self, x: f64) -> f64 {
        self.left + (x - self.x.0) / (self.x.1 - self.x.0) * self.width
    }
    /// Data y to pixels (up is up).
    pub fn py(&self, y: f64) -> f64 {
        self.top + self.height - (y - self.y.0) / (self.y.1 - self.y.0) * self.height
    }
    /// Widen the ranges so that one data unit has the same length on both axes.
    pub fn equal_aspect(mut self) -> Self {
        let sx = (self.x.1 - self.x.0) / self.width;
        let sy = (self.y.1 - self.y.0) / self.height;
        let s = sx.max(sy);
        let (cx, cy) = (0.5 * (self.x.0 + self.x.1), 0.5 * (self.y.0 + self.y.1));
        self.x = (cx - 0.5 * s * self.width, cx + 0.5 * s * self.width);
        self.y = (cy - 0.5 * s * self.height, cy + 0.5 * s * self.height);
        self
    }
}

/// "Nice" tick positions covering `[lo, hi]`.
pub fn ticks(lo: f64, hi: f64, target: usize) -> Vec<f64> {
    if !(hi > lo) || !lo.is_finite() || !hi.is_finite() {
        return vec![lo];
    }
    let raw = (hi - lo) / target.max(1) as f64;
    let mag = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 2.5, 5.0, 10.0].iter().map(|m| m * mag).find(|s| *s >= raw).unwrap_or(10.0 * mag);
    let mut v = Vec::new();
    let mut t = (lo / step).ceil() * step;
    while t <= hi + 1e-9 * step {
        v.push(if t.abs() < 1e-12 * step { 0.0 } else { t });
        t += step;
    }
    v
}

fn fmt_tick(v: f64) -> String {
    let s = format!("{v:.6}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" {
        "0".into()
    } else {
        s.to_string()
    }
}

/// Escape text for SVG.
pub fn escape(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}

impl Svg {
    /// A blank drawing of the given size (px).
    pub fn new(width: f64, height: f64) -> Self {
        let mut body = String::new();
        let _ = write!(body, r##"<rect x="0" y="0" width="{width}" height="{height}" fill="#ffffff"/>"##);
        Svg { width, height, body }
    }

    /// Raw SVG elements, drawn in order (the caller writes valid markup).
    pub fn raw(&mut self, elements: &str) {
        self.body.push_str(elements);
    }

    /// Text at a pixel position.
    pub fn text(&mut self, x: f64, y: f64, size: f64, anchor: &str, s: &str) {
        let _ = write!(
            self.body,
            r##"<text x="{x:.1}" y="{y:.1}" font-family="sans-serif" font-size="{size}" text-anchor="{anchor}" fill="#222">{}</text>"##,
            escape(s)
        );
    }

    /// Axes with ticks and labels around a panel.
    pub fn axes(&mut self, p: &Panel, xlabel: &str, ylabel: &str, title: &str) {
        let _ = write!(
            self.body,
            r##"<rect x="{:.1}" y="{:.1}" width="{:.1}" height="{:.1}" fill="none" stroke="#444" stroke-width="1"/>"##,
            p.left, p.top, p.width, p.height
        );
        for t in ticks(p.x.0, p.x.1, 6) {
            let x = p.px(t);
            let _ = write!(
                self.body,
                r##"<line x1="{x:.1}" y1="{:.1}" x2="{x:.1}" y2="{:.1}" stroke="#444"/>"##,
                p.top + p.height,
                p.top + p.height + 4.0
            );
            self.text(x, p.top + p.height + 16.0, 11.0, "middle", &fmt_tick(t));
        }
        for t in ticks(p.y.0, p.y.1, 6) {
            let y = p.py(t);
            let _ = write!(
                self.body,
                r##"<line x1="{:.1}" y1="{y:.1}" x2="{:.1}" y2="{y:.1}" stroke="#444"/>"##,
                p.left - 4.0,
                p.left
            );
            self.text(p.left - 6.0, y + 4.0, 11.0, "end", &fmt_tick(t));
        }
        self.text(p.left + 0.5 * p.width, p.top + p.height + 34.0, 12.0, "middle", xlabel);
        let (lx, ly) = (p.left - 46.0, p.top + 0.5 * p.height);
        let _ = write!(
            self.body,
            r##"<text x="{lx:.1}" y="{ly:.1}" font-family="sans-serif" font-size="12" text-anchor="middle" transform="rotate(-90 {lx:.1} {ly:.1})" fill="#222">{}</text>"##,
            escape(ylabel)
        );
        self.text(p.left + 0.5 * p.width, p.top - 8.0, 13.0, "middle", title);
    }

    /// Small dots at data positions.
    pub fn points(&mut self, p: &Panel, xy: &[[f64; 2]], radius: f64, color: &str) {
        let _ = write!(self.body, r#"<g fill="{color}">"#);
        for q in xy {
            let _ = write!(self.body, r#"<circle cx="{:.1}" cy="{:.1}" r="{radius}"/>"#, p.px(q[0]), p.py(q[1]));
        }
        self.body.push_str("</g>");
    }

    /// A polyline through data positions.
    pub fn polyline(&mut self, p: &Panel, xy: &[[f64; 2]], width: f64, color: &str) {
        let mut pts = String::new();
        for q in xy {
            let _ = write!(pts, "{:.1},{:.1} ", p.px(q[0]), p.py(q[1]));
        }
        let _ = write!(
            self.body,
            r#"<polyline points="{}" fill="none" stroke="{color}" stroke-width="{width}"/>"#,
            pts.trim_end()
        );
    }

    /// Histogram bars: `edges` has one more entry than `counts`.
    pub fn bars(&mut self, p: &Panel, edges: &[f64], counts: &[f64], color: &str) {
        for (i, c) in counts.iter().enumerate() {
            let (x0, x1) = (p.px(edges[i]), p.px(edges[i + 1]));
            let (y0, y1) = (p.py(*c), p.py(p.y.0.max(0.0)));
            let _ = write!(
                self.body,
                r##"<rect x="{x0:.1}" y="{y0:.1}" width="{:.1}" height="{:.1}" fill="{color}" stroke="#fff" stroke-width="0.5"/>"##,
                (x1 - x0).max(0.0),
                (y1 - y0).max(0.0)
            );
        }
    }

    /// A legend entry (a coloured square and a label) at a pixel position.
    pub fn legend(&mut self, x: f64, y: f64, color: &str, label: &str) {
        let _ = write!(self.body, r#"<rect x="{x:.1}" y="{:.1}" width="10" height="10" fill="{color}"/>"#, y - 9.0);
        self.text(x + 14.0, y, 11.0, "start", label);
    }

    /// The finished SVG document.
    pub fn finish(self) -> String {
        format!(
            r#"<?xml version="1.0" encoding="UTF-8"?>
<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" viewBox="0 0 {w} {h}">{}</svg>
"#,
            self.body,
            w = self.width,
            h = self.height
        )
    }
}

/// Histogram of values into `bins` equal bins over their range.
pub fn histogram(values: &[f64], bins: usize) -> (Vec<f64>, Vec<f64>) {
    let v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
    if v.is_empty() || bins == 0 {
        return (vec![0.0, 1.0], vec![0.0]);
    }
    let lo = v.iter().copied().fold(f64::INFINITY, f64::min);
    let mut hi = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    if hi <= lo {
        hi = lo + 1e-9;
    }
    let w = (hi - lo) / bins as f64;
    let edges: Vec<f64> = (0..=bins).map(|i| lo + i as f64 * w).collect();
    let mut counts = vec![0.0; bins];
    for x in v {
        let i = (((x - lo) / w) as usize).min(bins - 1);
        counts[i] += 1.0;
    }
    (edges, counts)
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn ticks_are_nice_and_cover_the_range() {
        assert_eq!(ticks(0.0, 10.0, 5), vec![0.0, 2.0, 4.0, 6.0, 8.0, 10.0]);
        let t = ticks(-5.3, 5.4, 6);
        assert!(t.first().unwrap() >= &-5.3 && t.last().unwrap() <= &5.4 && t.len() >= 4);
        let (e, c) = histogram(&[0.0, 0.5, 1.0, 1.0], 2);
        assert_eq!(e, vec![0.0, 0.5, 1.0]);
        assert_eq!(c, vec![1.0, 3.0]);
        assert_eq!(fmt_tick(2.5), "2.5");
        assert_eq!(escape("a<b"), "a&lt;b");
    }
}
