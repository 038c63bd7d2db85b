//! Seeded synthetic lining images with cracks and distractors, their truth,
//! and the scores of a detection against it (the detector's oracle).
//!
//! The background is a lining: a level, low-frequency shading (+-15 %),
//! a fine texture (3 % blurred noise) and sensor noise (1 %). Cracks are
//! tortuous polylines (a heading random walk) with branches, their width
//! tapering linearly from a root width to 0.1 mm at the tip. Each crack is
//! a dark bar whose floor darkens the lining by the contrast `k`, seen
//! through a Gaussian point-spread function (the pixel footprint, 1 to
//! 1.5 px wide): the darkness at distance `x` from the centreline is
//! `k * (Phi((x + w/2) / s) - Phi((x - w/2) / s))`, exact for a straight
//! bar, and the darkest of the overlapping features wins. Distractors:
//! straight joints across the image (formwork or segment joints), a soft
//! stain blob, a painted dark ring.

use tunnelrecon_geometry::rng::Rng;

/// What to draw.
#[derive(Debug, Clone)]
pub struct Scene {
    /// seed of everything random
    pub seed: u64,
    /// image side (pixels)
    pub size: usize,
    /// pixel size (mm)
    pub pixel_mm: f64,
    /// trunks (each may branch)
    pub cracks: usize,
    /// widest crack root (mm); roots are drawn between a third of it and it
    pub max_width_mm: f64,
    /// straight joints across the image
    pub joints: usize,
    /// a stain blob
    pub stain: bool,
    /// a painted ring
    pub ring: bool,
    /// PSF standard deviation (pixels)
    pub psf_px: f64,
}

impl Scene {
    /// A 768 px square at 0.2 mm/px with three branching cracks.
    pub fn new(seed: u64) -> Self {
        Self {
            seed,
            size: 768,
            pixel_mm: 0.2,
            cracks: 3,
            max_width_mm: 3.0,
            joints: 0,
            stain: false,
            ring: false,
            psf_px: 0.5,
        }
    }
}

/// A truth centreline: points `[row, col]` and the width at each (mm).
#[derive(Debug, Clone)]
pub struct TrueCrack {
    /// centreline (pixels)
    pub points: Vec<[f64; 2]>,
    /// width at each point (mm)
    pub widths_mm: Vec<f64>,
}

/// An image and its truth.
pub struct Synthetic {
    /// the image (16-bit range)
    pub image: crate::Image,
    /// the cracks' centrelines and widths
    pub cracks: Vec<TrueCrack>,
    /// the joints' end points
    pub joints: Vec<[[f64; 2]; 2]>,
}

fn erf(x: f64) -> f64 {
    // Abramowitz & Stegun 7.1.26, |error| < 1.5e-7
    let t = 1.0 / (1.0 + 0.327_591_1 * x.abs());
    let y = 1.0
        - (((((1.061_405_429 * t - 1.453_152_027) * t) + 1.421_413_741) * t - 0.284_496_736) * t + 0.254_829_592)
            * t
            * (-x * x).exp();
    if x >= 0.0 {
        y
    } else {
        -y
    }
}

/// Darkness of a blurred bar of width `w` at distance `x` (pixels).
fn bar(x: f64, w: f64, s: f64) -> f64 {
    let q = std::f64::consts::SQRT_2 * s;
    0.5 * (erf((x + 0.5 * w) / q) - erf((x - 0.5 * w) / q))
}

/// Draw a polyline with per-vertex widths (pixels) into the darkness map.
fn draw(dark: &mut [f64], n: usize, pts: &[[f64; 2]], wpx: &[f64], k: f64, s: f64) {
    for (i, seg) in pts.windows(2).enumerate() {
        let (a, b) = (seg[0], seg[1]);
        let (w0, w1) = (wpx[i], wpx[i + 1]);
        let reach = 0.5 * w0.max(w1) + 4.0 * s + 1.0;
        let (r0, r1) =
            ((a[0].min(b[0]) - reach).floor().max(0.0) as usize, ((a[0].max(b[0]) + reach).ceil() as usize).min(n - 1));
        let (c0, c1) =
            ((a[1].min(b[1]) - reach).floor().max(0.0) as usize, ((a[1].max(b[1]) + reach).ceil() as usize).min(n - 1));
        let d = [b[0] - a[0], b[1] - a[1]];
        let l2 = d[0] * d[0] + d[1] * d[1];
        for r in r0..=r1 {
            for c in c0..=c1 {
                let p = [r as f64 - a[0], c as f64 - a[1]];
                let t = if l2 > 0.0 { ((p[0] * d[0] + p[1] * d[1]) / l2).clamp(0.0, 1.0) } else { 0.0 };
                let x = (p[0] - t * d[0]).hypot(p[1] - t * d[1]);
                let v = k * bar(x, w0 + t * (w1 - w0), s);
                let o = &mut dark[r * n + c];
                if v > *o {
                    *o = v;
                }
            }
        }
    }
}

fn walk(rng: &mut Rng, start: [f64; 2], heading: f64, steps: usize, n: usize) -> Vec<[f64; 2]> {
    let mut p = vec![start];
    let mut h = heading;
    let mut turn = 0.0;
    for _ in 0..steps {
        turn = 0.7 * turn + rng.gauss(0.0, 0.035);
        h += turn;
        let q = p[p.len() - 1];
        let next = [q[0] + 2.0 * h.sin(), q[1] + 2.0 * h.cos()];
        if next[0] < 4.0 || next[1] < 4.0 || next[0] > (n - 5) as f64 || next[1] > (n - 5) as f64 {
            break;
        }
        p.push(next);
    }
    p
}

/// Render a scene.
pub fn render(sc: &Scene) -> Synthetic {
    let n = sc.size;
    let mut rng = Rng::new(sc.seed);
    let mut cracks = Vec::new();
    let s = sc.psf_px;
    let k = 0.6;
    let mut dark = vec![0f64; n * n];
    for _ in 0..sc.cracks {
        let start = [rng.uniform(0.2, 0.8) * n as f64, rng.uniform(0.2, 0.8) * n as f64];
        let head = rng.uniform(0.0, std::f64::consts::TAU);
        // the trunk grows both ways from its widest point
        let a = walk(&mut rng, start, head, n / 4, n);
        let b = walk(&mut rng, start, head + std::f64::consts::PI, n / 5, n);
        let root = rng.uniform(sc.max_width_mm / 3.0, sc.max_width_mm);
        let mut pts: Vec<[f64; 2]> = b.iter().rev().cloned().collect();
        pts.extend_from_slice(&a[1..]);
        let nb = b.len() - 1;
        let widths: Vec<f64> = (0..pts.len())
            .map(|i| {
                let f = if i < nb {
                    i as f64 / nb.max(1) as f64
                } else {
                    1.0 - (i - nb) as f64 / (a.len().max(2) - 1) as f64
                };
                0.1 + (root - 0.1) * f
            })
            .collect();
        // a branch from two thirds of the way along the long side
        let at = nb + (a.len() - 1) / 3;
        let mut all = vec![(pts, widths)];
        if at + 1 < all[0].0.len() {
            let (p0, w0) = (all[0].0[at], all[0].1[at] * 0.6);
            let q = all[0].0[at + 1];
            let hd = (q[0] - p0[0]).atan2(q[1] - p0[1]) + if rng.next_f64() < 0.5 { 0.7 } else { -0.7 };
            let br = walk(&mut rng, p0, hd, n / 8, n);
            if br.len() > 10 {
                let m = br.len();
                let bw: Vec<f64> = (0..m).map(|i| 0.1 + (w0 - 0.1) * (1.0 - i as f64 / (m - 1) as f64)).collect();
                all.push((br, bw));
            }
        }
        for (pts, w) in all {
            if pts.len() < 2 {
                continue;
            }
            let wpx: Vec<f64> = w.iter().map(|v| v / sc.pixel_mm).collect();
            draw(&mut dark, n, &pts, &wpx, k, s);
            cracks.push(TrueCrack { points: pts, widths_mm: w });
        }
    }
    let mut joints = Vec::new();
    for j in 0..sc.joints {
        // alternately across the rows and across the columns, slightly off axis
        let off = rng.uniform(0.15, 0.85) * n as f64;
        let tilt = rng.uniform(-0.05, 0.05) * n as f64;
        let e = if j % 2 == 0 {
            [[0.0, off], [(n - 1) as f64, off + tilt]]
        } else {
            [[off, 0.0], [off + tilt, (n - 1) as f64]]
        };
        let wpx = 1.5 / sc.pixel_mm;
        draw(&mut dark, n, &e, &[wpx, wpx], 0.5, s);
        joints.push(e);
    }
    if sc.ring {
        let (cy, cx, rad) = (rng.uniform(0.25, 0.75) * n as f64, rng.uniform(0.25, 0.75) * n as f64, 0.08 * n as f64);
        let pts: Vec<[f64; 2]> = (0..=180)
            .map(|i| {
                let t = i as f64 / 180.0 * std::f64::consts::TAU;
                [cy + rad * t.sin(), cx + rad * t.cos()]
            })
            .collect();
        let wpx = 0.8 / sc.pixel_mm;
        draw(&mut dark, n, &pts, &vec![wpx; pts.len()], 0.7, s);
    }
    let (sy, sx, sr) = (rng.uniform(0.2, 0.8) * n as f64, rng.uniform(0.2, 0.8) * n as f64, 0.08 * n as f64);
    // background: shading, texture, noise
    let ph: Vec<f64> = (0..4).map(|_| rng.uniform(0.0, std::f64::consts::TAU)).collect();
    let mut tex: Vec<f64> = (0..n * n).map(|_| rng.normal()).collect();
    // texture: a 3 x 3 box blur of white noise, scaled to 3 %
    let mut t2 = vec![0f64; n * n];
    for r in 1..n - 1 {
        for c in 1..n - 1 {
            let mut v = 0.0;
            for dr in 0..3 {
                for dc in 0..3 {
                    v += tex[(r + dr - 1) * n + c + dc - 1];
                }
            }
            t2[r * n + c] = v / 3.0 * 0.03;
        }
    }
    std::mem::swap(&mut tex, &mut t2);
    let mut data = vec![0f32; n * n];
    for r in 0..n {
        for c in 0..n {
            let (y, x) = (r as f64 / n as f64, c as f64 / n as f64);
            let shade = 1.0
                + 0.1 * (std::f64::consts::TAU * x * 0.7 + ph[0]).sin()
                + 0.05 * (std::f64::consts::TAU * (x + y) * 1.3 + ph[1]).sin();
            let mut b = 30_000.0 * shade * (1.0 + tex[r * n + c]);
            if sc.stain {
                let d2 = ((r as f64 - sy).powi(2) + (c as f64 - sx).powi(2)) / (sr * sr);
                b *= 1.0 - 0.35 * (-0.5 * d2 * d2).exp();
            }
            let v = b * (1.0 - dark[r * n + c]) * (1.0 + 0.01 * rng.normal());
            data[r * n + c] = v.round().clamp(0.0, 65535.0) as f32;
        }
    }
    Synthetic { image: crate::Image { width: n, height: n, saturation: 65535.0, data }, cracks, joints }
}

/// The 16-bit samples of the image, for writing it as a TIFF or PNG.
pub fn to_u16(img: &crate::Image) -> Vec<u16> {
    img.data.iter().map(|v| v.round().clamp(0.0, 65535.0) as u16).collect()
}

/// Scores of a detection against the truth (see docs/cracks.md).
#[derive(Debug, Clone)]
pub struct Scores {
    /// true centreline >= `min_width` footprint wide within `tol` px of a detected crack, by length
    pub recall: f64,
    /// detected crack length within `tol` px of a true crack, by length
    pub precision: f64,
    /// detected crack length within `tol` of the truth / true length found, minus 1
    pub length_error: f64,
    /// |width error| (mm) at detected vertices on truth >= 1.5 px wide: median
    pub width_err_median_mm: f64,
    /// ... and 90th percentile
    pub width_err_p90_mm: f64,
    /// how many width comparisons
    pub width_n: usize,
    /// detected crack length lying on a true joint (px)
    pub crack_on_joint_px: f64,
}

/// Samples at most `step` apart: (point, segment, fraction along it, length it stands for).
fn resample(p: &[[f64; 2]], step: f64) -> Vec<([f64; 2], usize, f64, f64)> {
    let mut out = Vec::new();
    for (i, s) in p.windows(2).enumerate() {
        let l = (s[1][0] - s[0][0]).hypot(s[1][1] - s[0][1]);
        let m = (l / step).ceil().max(1.0) as usize;
        for q in 0..m {
            let t = q as f64 / m as f64;
            out.push(([s[0][0] + t * (s[1][0] - s[0][0]), s[0][1] + t * (s[1][1] - s[0][1])], i, t, l / m as f64));
        }
    }
    if let Some(l) = p.last() {
        out.push((*l, p.len().saturating_sub(2), 1.0, 0.0));
    }
    out
}

/// Points in a grid of cells for "anything within tol?" look-ups.
struct Grid {
    cell: f64,
    n: usize,
    cells: Vec<Vec<([f64; 2], f64)>>,
}

impl Grid {
    fn new(size: usize, cell: f64) -> Self {
        let n = (size as f64 / cell).ceil() as usize + 1;
        Self { cell, n, cells: vec![Vec::new(); n * n] }
    }
    fn add(&mut self, p: [f64; 2], v: f64) {
        let (i, j) = (
            (p[0] / self.cell).floor().clamp(0.0, (self.n - 1) as f64) as usize,
            (p[1] / self.cell).floor().clamp(0.0, (self.n - 1) as f64) as usize,
        );
        self.cells[i * self.n + j].push((p, v));
    }
    /// the nearest point within `tol` and its value
    fn nearest(&self, p: [f64; 2], tol: f64) -> Option<(f64, f64)> {
        let (i, j) = ((p[0] / self.cell).floor() as isize, (p[1] / self.cell).floor() as isize);
        let mut best: Option<(f64, f64)> = None;
        for a in i - 1..=i + 1 {
            for b in j - 1..=j + 1 {
                if a < 0 || b < 0 || a >= self.n as isize || b >= self.n as isize {
                    continue;
                }
                for (q, v) in &self.cells[a as usize * self.n + b as usize] {
                    let d = (q[0] - p[0]).hypot(q[1] - p[1]);
                    if d <= tol && best.is_none_or(|(bd, _)| d < bd) {
                        best = Some((d, *v));
                    }
                }
            }
        }
        best
    }
}

fn percentile(v: &mut [f64], q: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    tunnelrecon_geometry::stats::percentile_sorted(v, q)
}

/// Score a detection: `tol` the matching distance (pixels), `min_width_px`
/// the narrowest truth counted for recall (1 footprint in the issue).
pub fn score(truth: &Synthetic, det: &crate::Detection, tol: f64, min_width_px: f64) -> Scores {
    let step = 0.5;
    let size = truth.image.width.max(truth.image.height);
    // detected cracks, sampled, with the width interpolated between vertices
    let mut dgrid = Grid::new(size, tol.max(1.0));
    let mut det_samples = Vec::new();
    for c in &det.cracks {
        for (p, i, t, _) in resample(&c.points, step) {
            let (a, b) =
                (c.widths_mm.get(i).cloned().unwrap_or(f64::NAN), c.widths_mm.get(i + 1).cloned().unwrap_or(f64::NAN));
            let wv = if t < 0.5 { a } else { b };
            dgrid.add(p, wv);
            det_samples.push(p);
        }
    }
    let mut tgrid = Grid::new(size, tol.max(1.0));
    let (mut t_all, mut t_hit) = (0.0, 0.0);
    let mut found_len = 0.0;
    for c in &truth.cracks {
        for (p, i, t, dl) in resample(&c.points, step) {
            let wmm = c.widths_mm[i] + t * (c.widths_mm[(i + 1).min(c.widths_mm.len() - 1)] - c.widths_mm[i]);
            tgrid.add(p, wmm);
            let hit = dgrid.nearest(p, tol).is_some();
            if hit {
                found_len += dl;
            }
            if wmm / det.pixel_mm >= min_width_px {
                t_all += dl;
                if hit {
                    t_hit += dl;
                }
            }
        }
    }
    let mut jgrid = Grid::new(size, tol.max(1.0));
    for j in &truth.joints {
        for (p, _, _, _) in resample(&[j[0], j[1]], step) {
            jgrid.add(p, 0.0);
        }
    }
    let (mut d_all, mut d_hit, mut on_joint) = (0.0, 0.0, 0.0);
    let mut errs = Vec::new();
    for c in &det.cracks {
        for (p, _, _, dl) in resample(&c.points, step) {
            d_all += dl;
            if tgrid.nearest(p, tol).is_some() {
                d_hit += dl;
            } else if jgrid.nearest(p, tol).is_some() {
                on_joint += dl;
            }
        }
        for (v, wd) in c.points.iter().zip(&c.widths_mm) {
            if let Some((_, wt)) = tgrid.nearest(*v, tol) {
                if wd.is_finite() && wt / det.pixel_mm >= 1.5 {
                    errs.push((wd - wt).abs());
                }
            }
        }
    }
    let n = errs.len();
    Scores {
        recall: if t_all > 0.0 { t_hit / t_all } else { f64::NAN },
        precision: if d_all > 0.0 { d_hit / d_all } else { f64::NAN },
        length_error: if found_len > 0.0 { d_hit / found_len - 1.0 } else { f64::NAN },
        width_err_median_mm: percentile(&mut errs.clone(), 50.0),
        width_err_p90_mm: percentile(&mut errs, 90.0),
        width_n: n,
        crack_on_joint_px: on_joint,
    }
}
