use crate::svg::{histogram, Panel, Svg};
use tunnelrecon_geometry::stats::Gaussian;
use tunnelrecon_geometry::{Ellipse, P2};

/// What the section figure shows: one fitted slice (block-frame section
/// coordinates, m).
#[derive(Debug, Clone, Copy)]
pub struct SectionFigure<'a> {
    /// block index
    pub block: usize,
    /// section index in the block
    pub section: usize,
    /// the slice's chainage (m)
    pub chainage_m: f64,
    /// the fitted ellipse
    pub ellipse: Ellipse,
    /// the slice's points
    pub xy: &'a [P2],
    /// whether each point is lining (an inlier of the fit)
    pub inlier: &'a [bool],
    /// the lining points' orthogonal residuals (m)
    pub inlier_residuals_m: &'a [f64],
    /// points in the slice
    pub n_points: usize,
    /// lining points among them
    pub n_inliers: usize,
    /// rms orthogonal distance of the lining (m)
    pub rms_m: f64,
    /// mean radial error (%)
    pub radial_error_pct: f64,
}

/// The section figure (the paper's Fig. 7b/c): the slice's points, lining
/// and rejected, the fitted ellipse and its centre; the histogram of the
/// lining's orthogonal residuals in millimetres with a Gaussian fit.
pub fn section_figure(s: &SectionFigure) -> String {
    let mut svg = Svg::new(960.0, 520.0);
    let e = s.ellipse;
    let (mut xlo, mut xhi, mut ylo, mut yhi) = (e.x0_m - e.a_m, e.x0_m + e.a_m, e.y0_m - e.b_m, e.y0_m + e.b_m);
    for q in s.xy {
        xlo = xlo.min(q[0]);
        xhi = xhi.max(q[0]);
        ylo = ylo.min(q[1]);
        yhi = yhi.max(q[1]);
    }
    let pad = 0.05 * (xhi - xlo).max(yhi - ylo);
    let panel = Panel {
        left: 70.0,
        top: 40.0,
        width: 420.0,
        height: 420.0,
        x: (xlo - pad, xhi + pad),
        y: (ylo - pad, yhi + pad),
    }
    .equal_aspect();
    svg.axes(
        &panel,
        "x (m, right)",
        "y (m, up)",
        &format!("Block {} section {} at chainage {:.2} m", s.block, s.section, s.chainage_m),
    );
    let (inl, out): (Vec<_>, Vec<_>) = s.xy.iter().zip(s.inlier).partition(|(_, &k)| k);
    let inl: Vec<[f64; 2]> = inl.into_iter().map(|(p, _)| *p).collect();
    let out: Vec<[f64; 2]> = out.into_iter().map(|(p, _)| *p).collect();
    svg.points(&panel, &inl, 1.2, "#7a8fa6");
    svg.points(&panel, &out, 1.6, "#d9534f");
    let curve: Vec<[f64; 2]> = (0..=360).map(|k| e.point_at(k as f64 * std::f64::consts::PI / 180.0)).collect();
    svg.polyline(&panel, &curve, 1.5, "#1f4e79");
    svg.points(&panel, &[[e.x0_m, e.y0_m]], 3.0, "#1f4e79");
    svg.legend(80.0, 500.0, "#7a8fa6", &format!("lining ({} points)", s.n_inliers));
    svg.legend(230.0, 500.0, "#d9534f", &format!("not lining ({})", s.n_points - s.n_inliers));
    svg.legend(350.0, 500.0, "#1f4e79", &format!("ellipse a {:.4} m, b {:.4} m", e.a_m, e.b_m));

    // residual histogram (mm)
    let res_mm: Vec<f64> = s.inlier_residuals_m.iter().map(|r| r * 1000.0).collect();
    let (edges, counts) = histogram(&res_mm, 40);
    let cmax = counts.iter().copied().fold(1.0, f64::max);
    let hp = Panel {
        left: 590.0,
        top: 40.0,
        width: 340.0,
        height: 420.0,
        x: (edges[0], *edges.last().unwrap_or(&1.0)),
        y: (0.0, cmax * 1.1),
    };
    svg.axes(
        &hp,
        "orthogonal residual (mm)",
        "points",
        &format!("rms {:.1} mm, radial error {:.3} %", s.rms_m * 1000.0, s.radial_error_pct),
    );
    svg.bars(&hp, &edges, &counts, "#9db4cc");
    if let Some(g) = Gaussian::fit(&res_mm) {
        let w = edges[1] - edges[0];
        let n = res_mm.len() as f64;
        let curve: Vec<[f64; 2]> = (0..=100)
            .map(|k| {
                let x = hp.x.0 + (hp.x.1 - hp.x.0) * k as f64 / 100.0;
                [x, g.pdf(x) * n * w]
            })
            .collect();
        svg.polyline(&hp, &curve, 1.5, "#c0392b");
    }
    svg.finish()
}

/// One section's semi-axes at its chainage (m).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SectionAxes {
    /// chainage (m)
    pub chainage_m: f64,
    /// semi-axis a, horizontal (m)
    pub a_m: f64,
    /// semi-axis b, vertical (m)
    pub b_m: f64,
}

/// One block's mean semi-axes over its chainage range (m).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BlockAxes {
    /// first chainage (m)
    pub chainage_start_m: f64,
    /// last chainage (m)
    pub chainage_end_m: f64,
    /// mean a (m)
    pub a_m: f64,
    /// mean b (m)
    pub b_m: f64,
}

/// A normal distribution fitted to a sample (m).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NormalFit {
    /// mean (m)
    pub mean_m: f64,
    /// standard deviation (m)
    pub sigma_m: f64,
    /// sample size
    pub n: usize,
}

/// What the continuity figure shows.
#[derive(Debug, Clone, Default)]
pub struct ContinuityFigure {
    /// every section, in chainage order
    pub sections: Vec<SectionAxes>,
    /// every block's means
    pub blocks: Vec<BlockAxes>,
    /// the medians of |Δa| and |Δb| across the block boundaries (m);
    /// `None` with one block
    pub median_delta_m: Option<(f64, f64)>,
    /// the distribution of all sections' a
    pub sections_a: Option<NormalFit>,
    /// the distribution of all sections' b
    pub sections_b: Option<NormalFit>,
}

/// The continuity figure (the paper's Fig. 13): a and b of every section
/// along the chainage with the block means, and the distributions of all
/// sections' a and b with their Gaussian fits.
pub fn continuity_figure(r: &ContinuityFigure) -> String {
    let mut svg = Svg::new(960.0, 520.0);
    let cs: Vec<f64> = r.sections.iter().map(|s| s.chainage_m).collect();
    let vals: Vec<f64> = r.sections.iter().flat_map(|s| [s.a_m, s.b_m]).collect();
    let (lo, hi) = vals.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), v| (l.min(*v), h.max(*v)));
    let pad = ((hi - lo) * 0.1).max(0.002);
    let cmax = cs.iter().copied().fold(1.0, f64::max);
    let p =
        Panel { left: 70.0, top: 40.0, width: 420.0, height: 420.0, x: (0.0, cmax * 1.02), y: (lo - pad, hi + pad) };
    let title = match r.median_delta_m {
        Some((a, b)) => format!("median |Δa| {:.1} mm, |Δb| {:.1} mm", a * 1000.0, b * 1000.0),
        None => "one block: no block boundary".to_string(),
    };
    svg.axes(&p, "chainage (m)", "semi-axis (m)", &title);
    let a: Vec<[f64; 2]> = r.sections.iter().map(|s| [s.chainage_m, s.a_m]).collect();
    let b: Vec<[f64; 2]> = r.sections.iter().map(|s| [s.chainage_m, s.b_m]).collect();
    svg.polyline(&p, &a, 1.0, "#1f77b4");
    svg.points(&p, &a, 2.5, "#1f77b4");
    svg.polyline(&p, &b, 1.0, "#d62728");
    svg.points(&p, &b, 2.5, "#d62728");
    for blk in &r.blocks {
        svg.polyline(&p, &[[blk.chainage_start_m, blk.a_m], [blk.chainage_end_m, blk.a_m]], 2.0, "#1f77b4");
        svg.polyline(&p, &[[blk.chainage_start_m, blk.b_m], [blk.chainage_end_m, blk.b_m]], 2.0, "#d62728");
    }
    svg.legend(80.0, 500.0, "#1f77b4", "a (horizontal)");
    svg.legend(200.0, 500.0, "#d62728", "b (vertical); bars: block means");

    let h = Panel { left: 590.0, top: 40.0, width: 340.0, height: 420.0, x: (lo - pad, hi + pad), y: (0.0, 1.0) };
    let (ea, ca) = histogram(&r.sections.iter().map(|s| s.a_m).collect::<Vec<_>>(), 20);
    let (eb, cb) = histogram(&r.sections.iter().map(|s| s.b_m).collect::<Vec<_>>(), 20);
    let top = ca.iter().chain(&cb).copied().fold(1.0, f64::max) * 1.2;
    let h = Panel { y: (0.0, top), ..h };
    svg.axes(&h, "semi-axis (m)", "sections", "all sections, Gaussian fits");
    svg.bars(&h, &ea, &ca, "#1f77b4aa");
    svg.bars(&h, &eb, &cb, "#d62728aa");
    for (fit, e, color) in [(&r.sections_a, &ea, "#1f77b4"), (&r.sections_b, &eb, "#d62728")] {
        if let Some(g) = fit {
            if g.sigma_m > 0.0 {
                let gs = Gaussian { mean: g.mean_m, sigma: g.sigma_m, n: g.n };
                let w = e[1] - e[0];
                let curve: Vec<[f64; 2]> = (0..=100)
                    .map(|k| {
                        let x = h.x.0 + (h.x.1 - h.x.0) * k as f64 / 100.0;
                        [x, (gs.pdf(x) * g.n as f64 * w).min(top)]
                    })
                    .collect();
                svg.polyline(&h, &curve, 1.5, color);
            }
        }
    }
    svg.finish()
}

/// What the calibration figure shows, in sensor section coordinates (m).
pub struct CalibrationFigure {
    /// title
    pub title: String,
    /// the profile, as a closed polyline
    pub profile: Vec<[f64; 2]>,
    /// the sensor
    pub sensor: [f64; 2],
    /// where the rays of pixel 0 and pixel n meet the profile
    pub fov: [[f64; 2]; 2],
    /// targets: id, control?, target position, where its pixel's ray meets the profile
    pub targets: Vec<(String, bool, [f64; 2], [f64; 2])>,
}

/// The calibration figure: the section, the sensor and its field of view,
/// every target's ray, and residual vectors magnified x50.
pub fn calibration_figure(f: &CalibrationFigure) -> String {
    let mut svg = Svg::new(760.0, 640.0);
    let (mut xl, mut xh, mut yl, mut yh) = (f.sensor[0], f.sensor[0], f.sensor[1], f.sensor[1]);
    for p in f.profile.iter().chain(f.targets.iter().map(|t| &t.2)) {
        xl = xl.min(p[0]);
        xh = xh.max(p[0]);
        yl = yl.min(p[1]);
        yh = yh.max(p[1]);
    }
    let panel =
        Panel { left: 70.0, top: 40.0, width: 540.0, height: 540.0, x: (xl - 0.3, xh + 0.3), y: (yl - 0.3, yh + 0.3) }
            .equal_aspect();
    svg.axes(&panel, "x (m, right)", "y (m, up)", &f.title);
    svg.polyline(&panel, &f.profile, 1.5, "#1f4e79");
    // field of view
    svg.polyline(&panel, &[f.fov[0], f.sensor, f.fov[1]], 1.0, "#999999");
    for (_, control, t, h) in &f.targets {
        let color = if *control { "#2e8b57" } else { "#e67e22" };
        svg.polyline(&panel, &[f.sensor, *h], 0.6, color);
        // residual magnified x50 from the hit point
        let r = [h[0] + 50.0 * (t[0] - h[0]), h[1] + 50.0 * (t[1] - h[1])];
        svg.polyline(&panel, &[*h, r], 2.0, "#c0392b");
        svg.points(&panel, &[*t], 3.0, color);
    }
    svg.points(&panel, &[f.sensor], 5.0, "#111111");
    svg.legend(630.0, 80.0, "#2e8b57", "control target");
    svg.legend(630.0, 100.0, "#e67e22", "check target");
    svg.legend(630.0, 120.0, "#c0392b", "residual x50");
    svg.legend(630.0, 140.0, "#999999", "field of view");
    svg.legend(630.0, 160.0, "#1f4e79", "profile");
    svg.finish()
}

/// A distance histogram with its Gaussian mixture (the paper's Fig. 12b).
pub fn distance_figure(title: &str, edges_m: &[f64], counts: &[u64], components: &[(f64, f64, f64)]) -> String {
    let mut svg = Svg::new(760.0, 480.0);
    if edges_m.len() < 2 || counts.is_empty() {
        svg.text(380.0, 240.0, 14.0, "middle", "no data");
        return svg.finish();
    }
    let mm: Vec<f64> = edges_m.iter().map(|e| e * 1e3).collect();
    let total: f64 = counts.iter().map(|&c| c as f64).sum();
    let w = mm[1] - mm[0];
    // probability density per mm
    let dens: Vec<f64> = counts.iter().map(|&c| c as f64 / (total * w)).collect();
    let top = dens.iter().copied().fold(1e-12, f64::max) * 1.15;
    let p = Panel {
        left: 70.0,
        top: 40.0,
        width: 640.0,
        height: 380.0,
        x: (mm[0], *mm.last().unwrap_or(&1.0)),
        y: (0.0, top),
    };
    svg.axes(&p, "distance (mm)", "probability density (1/mm)", title);
    svg.bars(&p, &mm, &dens, "#9db4cc");
    let colors = ["#c0392b", "#27ae60", "#8e44ad"];
    let mut sum = vec![0.0; 201];
    for (j, &(wt, mean, sigma)) in components.iter().enumerate() {
        let g = Gaussian { mean: mean * 1e3, sigma: sigma * 1e3, n: 0 };
        let curve: Vec<[f64; 2]> = (0..=200)
            .map(|k| {
                let x = p.x.0 + (p.x.1 - p.x.0) * k as f64 / 200.0;
                let y = wt * g.pdf(x);
                sum[k] += y;
                [x, y.min(top)]
            })
            .collect();
        svg.polyline(&p, &curve, 1.5, colors[j % 3]);
        svg.legend(
            90.0 + 200.0 * j as f64,
            468.0,
            colors[j % 3],
            &format!("D{}: w {:.2}, mu {:.1} mm, sigma {:.1} mm", j + 1, wt, mean * 1e3, sigma * 1e3),
        );
    }
    if components.len() > 1 {
        let curve: Vec<[f64; 2]> =
            sum.iter().enumerate().map(|(k, y)| [p.x.0 + (p.x.1 - p.x.0) * k as f64 / 200.0, y.min(top)]).collect();
        svg.polyline(&p, &curve, 1.0, "#222222");
    }
    svg.finish()
}

/// A crack's width along it: `widths` (distance along the 3D centreline m,
/// width mm) as points and a line, the mean dashed.
pub fn crack_width_figure(crack: usize, widths: &[[f64; 2]]) -> String {
    let mut svg = Svg::new(760.0, 300.0);
    if widths.is_empty() {
        svg.text(380.0, 150.0, 14.0, "middle", "no width measured");
        return svg.finish();
    }
    let xs = widths.iter().map(|p| p[0]);
    let (x0, x1) = (xs.clone().fold(f64::INFINITY, f64::min), xs.fold(f64::NEG_INFINITY, f64::max));
    let top = widths.iter().map(|p| p[1]).fold(0.0, f64::max) * 1.15;
    let p = Panel {
        left: 70.0,
        top: 30.0,
        width: 640.0,
        height: 220.0,
        x: (x0, if x1 > x0 { x1 } else { x0 + 1e-3 }),
        y: (0.0, if top > 0.0 { top } else { 1.0 }),
    };
    svg.axes(&p, "along the crack (m)", "width (mm)", &format!("crack {crack}: width along it"));
    svg.polyline(&p, widths, 1.0, "#c0392b");
    svg.points(&p, widths, 1.8, "#c0392b");
    let mean = widths.iter().map(|q| q[1]).sum::<f64>() / widths.len() as f64;
    svg.polyline(&p, &[[p.x.0, mean], [p.x.1, mean]], 0.8, "#555555");
    svg.legend(90.0, 290.0, "#555555", &format!("mean {mean:.2} mm"));
    svg.finish()
}
