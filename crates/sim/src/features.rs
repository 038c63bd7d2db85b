//! What is painted on the lining, in surface coordinates `(sigma, c)` (m):
//! cracks of known path and width, formwork joints, a 20 x 20 cm square
//! target, a thickness gauge with bars from 0.1 to 5 mm, circular
//! calibration targets.
//!
//! Coverage is the exact area fraction of a pixel footprint (an axis-aligned
//! rectangle in `(sigma, c)`, which a line-scan pixel is) covered by each
//! feature: interval overlaps for bars, squares, joints and straight crack
//! pieces (perpendicular to the crack), a smooth edge for circles, which are
//! large against the footprint.

use serde::{Deserialize, Serialize};

/// A crack: a polyline and a constant width.
#[derive(Debug, Clone, Serialize)]
pub struct Crack {
    /// id
    pub id: String,
    /// vertices (sigma_m, c_m)
    pub polyline: Vec<[f64; 2]>,
    /// width (m)
    pub width_m: f64,
}

impl Crack {
    /// Length along the surface (m).
    pub fn length_m(&self) -> f64 {
        self.polyline.windows(2).map(|w| (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1])).sum()
    }
}

/// An axis-aligned dark or bright rectangle.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Rect {
    /// lower sigma (m)
    pub sigma0_m: f64,
    /// upper sigma (m)
    pub sigma1_m: f64,
    /// lower chainage (m)
    pub c0_m: f64,
    /// upper chainage (m)
    pub c1_m: f64,
}

/// A circular calibration target: a black disk on a white disk.
#[derive(Debug, Clone, Serialize)]
pub struct CircleTarget {
    /// id
    pub id: String,
    /// centre (sigma_m, c_m)
    pub centre: [f64; 2],
    /// black disk radius (m)
    pub radius_m: f64,
}

/// A darker elliptical patch of the lining with a soft edge: a stain, or
/// the rough, shadowed surface a spall leaves.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Blotch {
    /// centre (sigma_m, c_m)
    pub centre: [f64; 2],
    /// semi-axes along sigma and along the chainage (m)
    pub radii_m: [f64; 2],
    /// the reflectance inside is the concrete's times this
    pub factor: f64,
    /// width of the edge's linear ramp (m), centred on the ellipse
    pub edge_m: f64,
}

impl Blotch {
    /// The fraction of the darkening at `(sigma, c)`: 1 inside, 0 outside,
    /// linear across the edge (the ellipse's normalised radius scaled by
    /// its mean semi-axis).
    pub fn weight(&self, sigma: f64, c: f64) -> f64 {
        let u = ((sigma - self.centre[0]) / self.radii_m[0]).hypot((c - self.centre[1]) / self.radii_m[1]);
        let d = (u - 1.0) * 0.5 * (self.radii_m[0] + self.radii_m[1]);
        (0.5 - d / self.edge_m.max(1e-9)).clamp(0.0, 1.0)
    }
}

/// Everything painted on the lining.
#[derive(Debug, Clone, Default, Serialize)]
pub struct Features {
    /// cracks
    pub cracks: Vec<Crack>,
    /// ring joints (constant chainage) with their width (m)
    pub ring_joints: Vec<(f64, f64)>,
    /// longitudinal joints (constant sigma) with their width (m)
    pub longitudinal_joints: Vec<(f64, f64)>,
    /// white plates (behind targets and the gauge)
    pub plates: Vec<Rect>,
    /// grey plates `(rect, reflectance)`, painted over the white ones: the
    /// vehicle twin's squares, whose white plate would saturate its 8-bit
    /// camera (docs/trajectory.md); none in the block presets
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub grey_plates: Vec<(Rect, f64)>,
    /// black rectangles: the square target and the gauge bars
    pub marks: Vec<Rect>,
    /// circular targets
    pub targets: Vec<CircleTarget>,
    /// stains and spalls (a second epoch's; none in the presets)
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub blotches: Vec<Blotch>,
}

fn overlap(a0: f64, a1: f64, b0: f64, b1: f64) -> f64 {
    (a1.min(b1) - a0.max(b0)).max(0.0)
}

/// Distance from `p` to segment `a`-`b`, and the segment's unit direction.
fn seg_dist(p: [f64; 2], a: [f64; 2], b: [f64; 2]) -> (f64, [f64; 2]) {
    let d = [b[0] - a[0], b[1] - a[1]];
    let l2 = d[0] * d[0] + d[1] * d[1];
    let t = if l2 > 0.0 { (((p[0] - a[0]) * d[0] + (p[1] - a[1]) * d[1]) / l2).clamp(0.0, 1.0) } else { 0.0 };
    let q = [a[0] + t * d[0], a[1] + t * d[1]];
    let l = l2.sqrt().max(1e-300);
    ((p[0] - q[0]).hypot(p[1] - q[1]), [d[0] / l, d[1] / l])
}

/// Reflectance of the black paint.
pub const BLACK: f64 = 0.04;
/// Reflectance of the white paint.
pub const WHITE: f64 = 0.92;
/// A crack darkens the concrete it covers by this fraction.
pub const CRACK_DEPTH: f64 = 0.76;

impl Features {
    /// The features that can touch chainages `[c0, c1]`, cracks cut to the
    /// segments that do: rendering a scan line then looks at a handful.
    pub fn slice(&self, c0: f64, c1: f64) -> Features {
        let m = 0.01;
        let keep = |a: f64, b: f64| a.min(b) <= c1 + m && a.max(b) >= c0 - m;
        let mut cracks = Vec::new();
        for k in &self.cracks {
            for w in k.polyline.windows(2) {
                if keep(w[0][1], w[1][1]) {
                    cracks.push(Crack { id: k.id.clone(), polyline: vec![w[0], w[1]], width_m: k.width_m });
                }
            }
        }
        Features {
            cracks,
            ring_joints: self.ring_joints.iter().copied().filter(|(c, w)| keep(c - w, c + w)).collect(),
            longitudinal_joints: self.longitudinal_joints.clone(),
            plates: self.plates.iter().copied().filter(|p| keep(p.c0_m, p.c1_m)).collect(),
            grey_plates: self.grey_plates.iter().copied().filter(|(p, _)| keep(p.c0_m, p.c1_m)).collect(),
            marks: self.marks.iter().copied().filter(|p| keep(p.c0_m, p.c1_m)).collect(),
            targets: self
                .targets
                .iter()
                .filter(|t| keep(t.centre[1] - 2.0 * t.radius_m, t.centre[1] + 2.0 * t.radius_m))
                .cloned()
                .collect(),
            blotches: self
                .blotches
                .iter()
                .copied()
                .filter(|b| keep(b.centre[1] - b.radii_m[1] - b.edge_m, b.centre[1] + b.radii_m[1] + b.edge_m))
                .collect(),
        }
    }

    /// Reflectance of the footprint `[s0, s1] x [c0, c1]` over bare concrete
    /// of reflectance `base`.
    pub fn shade(&self, base: f64, s0: f64, s1: f64, c0: f64, c1: f64) -> f64 {
        let (ds, dc) = ((s1 - s0).max(1e-12), (c1 - c0).max(1e-12));
        let area = ds * dc;
        let (sm, cm) = (0.5 * (s0 + s1), 0.5 * (c0 + c1));
        let mut r = base;
        for b in &self.blotches {
            r *= 1.0 - (1.0 - b.factor) * b.weight(sm, cm);
        }
        let cover = |p: &Rect| overlap(s0, s1, p.sigma0_m, p.sigma1_m) * overlap(c0, c1, p.c0_m, p.c1_m) / area;
        for p in &self.plates {
            r += cover(p) * (WHITE - r);
        }
        for (p, level) in &self.grey_plates {
            r += cover(p) * (level - r);
        }
        for t in &self.targets {
            // white disk of 5/3 the black radius, then the black disk
            let d = (sm - t.centre[0]).hypot(cm - t.centre[1]);
            let w = 0.5 * (ds + dc);
            for (rad, val) in [(t.radius_m * 5.0 / 3.0, WHITE), (t.radius_m, BLACK)] {
                let cov = (0.5 - (d - rad) / w).clamp(0.0, 1.0);
                r += cov * (val - r);
            }
        }
        for m in &self.marks {
            r += cover(m) * (BLACK - r);
        }
        let mut dark = 0.0f64;
        for &(c, w) in &self.ring_joints {
            dark = dark.max(overlap(c0, c1, c - 0.5 * w, c + 0.5 * w) / dc);
        }
        for &(s, w) in &self.longitudinal_joints {
            dark = dark.max(overlap(s0, s1, s - 0.5 * w, s + 0.5 * w) / ds);
        }
        r *= 1.0 - 0.55 * dark;
        let mut crack_cov: Vec<(&str, f64)> = Vec::new();
        for k in &self.cracks {
            let reach = 0.5 * k.width_m + ds + dc;
            let (lo, hi) =
                k.polyline.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), p| (l.min(p[0]), h.max(p[0])));
            if sm < lo - reach || sm > hi + reach {
                continue;
            }
            for w in k.polyline.windows(2) {
                // each straight piece box-filtered across its direction
                let (d, dir) = seg_dist([sm, cm], w[0], w[1]);
                if d > reach {
                    continue;
                }
                let fp = (dir[1] * ds).abs() + (dir[0] * dc).abs();
                let cov = (overlap(d - 0.5 * fp, d + 0.5 * fp, -0.5 * k.width_m, 0.5 * k.width_m) / fp).min(1.0);
                match crack_cov.iter_mut().find(|(id, _)| *id == k.id) {
                    Some(e) => e.1 = e.1.max(cov),
                    None => crack_cov.push((&k.id, cov)),
                }
            }
        }
        for (_, cov) in crack_cov {
            r *= 1.0 - CRACK_DEPTH * cov;
        }
        r.clamp(0.0, 1.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn coverage_integrates_to_the_feature_area() {
        // a 0.3 mm crack along c, swept by 1 mm footprints across it
        let f = Features {
            cracks: vec![Crack { id: "k".into(), polyline: vec![[0.0, -1.0], [0.0, 1.0]], width_m: 0.0003 }],
            ..Default::default()
        };
        let base = 0.5;
        let mut sum = 0.0;
        for k in -10..10 {
            let s0 = k as f64 * 0.001 + 0.00037;
            let v = f.shade(base, s0, s0 + 0.001, 0.0, 0.001);
            sum += (base - v) / (base * CRACK_DEPTH) * 0.001;
        }
        assert!((sum - 0.0003).abs() < 1e-9, "{sum}");
        // a black bar 1.6 mm wide
        let g = Features {
            marks: vec![Rect { sigma0_m: 0.0, sigma1_m: 0.0016, c0_m: 0.0, c1_m: 0.04 }],
            ..Default::default()
        };
        let mut sum = 0.0;
        for k in -5..8 {
            let s0 = k as f64 * 0.0007;
            let v = g.shade(base, s0, s0 + 0.0007, 0.01, 0.011);
            sum += (base - v) / (base - BLACK) * 0.0007;
        }
        assert!((sum - 0.0016).abs() < 1e-12, "{sum}");
    }
}
