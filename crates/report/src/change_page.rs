//! `change`'s page, DIR/change.html: two epochs compared. It sits in the
//! change's output folder and links the PNGs beside it (relative `src`),
//! so it moves with the folder; markup is well-formed XML (XHTML: every
//! element closed, no named entities beyond XML's), which the cli test
//! parses.
//!
//! Blocks, in order: the registration, the convergence figure along the
//! chainage and its table, the change maps, the significant regions, the
//! ortho differences, the crack changes with their close-ups, warnings.

use crate::html::{utc, STYLE};
use crate::svg::{escape, Panel, Svg};
use std::fmt::Write;
use tunnelrecon_rundir::{ChangeRecord, SectionChangeRow};

/// The ids of the page's blocks (`<h2 id=...>`), in order.
pub const CHANGE_PAGE_BLOCKS: [&str; 7] =
    ["registration", "convergence", "maps", "regions", "orthos", "cracks", "warnings"];

/// How many regions of each block and scale the table lists (the largest; all are in change.json).
pub const REGION_ROWS: usize = 40;

fn mm(v: f64, d: usize) -> String {
    if v.is_finite() {
        format!("{:.d$}", v * 1e3)
    } else {
        String::new()
    }
}

fn num(v: f64, d: usize) -> String {
    if v.is_finite() {
        format!("{v:.d$}")
    } else {
        String::new()
    }
}

fn svg_inline(s: &str) -> &str {
    s.find("<svg").map_or(s, |i| &s[i..])
}

/// The convergence figure along the chainage: above, each section's change
/// of the semi-axes (A's centre and rotation held, mm, + outward); below,
/// the change of the lining along its arc (1 m arc bins, mm, + toward the
/// axis) at each section as a coloured column, the worst bin ringed.
pub fn convergence_figure(sections: &[SectionChangeRow]) -> String {
    let (w, h) = (1000.0, 620.0);
    let mut svg = Svg::new(w, h);
    if sections.is_empty() {
        svg.text(w / 2.0, h / 2.0, 14.0, "middle", "no section compared");
        return svg.finish();
    }
    let lo_hi = |it: &mut dyn Iterator<Item = f64>| {
        it.filter(|v| v.is_finite()).fold((f64::INFINITY, f64::NEG_INFINITY), |r, v| (r.0.min(v), r.1.max(v)))
    };
    let (c0, c1) = lo_hi(&mut sections.iter().map(|s| s.chainage_m));
    let pad = ((c1 - c0) * 0.05).max(0.5);
    let x = (c0 - pad, c1 + pad);
    let (y0, y1) =
        lo_hi(&mut sections.iter().flat_map(|s| [s.change.delta_a_held_m * 1e3, s.change.delta_b_held_m * 1e3]));
    let ext = y0.abs().max(y1.abs()).max(1.0) * 1.15;
    let top = Panel { left: 70.0, top: 30.0, width: 760.0, height: 230.0, x, y: (-ext, ext) };
    svg.axes(&top, "chainage (m)", "change (mm, + outward)", "convergence per section: semi-axes, A's centre held");
    svg.polyline(&top, &[[x.0, 0.0], [x.1, 0.0]], 0.5, "#999");
    let series = [
        (
            "#1f5fbf",
            "Δa (horizontal)",
            sections.iter().map(|s| [s.chainage_m, s.change.delta_a_held_m * 1e3]).collect::<Vec<_>>(),
        ),
        ("#c0392b", "Δb (vertical)", sections.iter().map(|s| [s.chainage_m, s.change.delta_b_held_m * 1e3]).collect()),
    ];
    for (k, (color, label, xy)) in series.iter().enumerate() {
        let xy: Vec<[f64; 2]> = xy.iter().copied().filter(|q| q[1].is_finite()).collect();
        svg.polyline(&top, &xy, 1.2, color);
        svg.points(&top, &xy, 3.0, color);
        svg.legend(850.0, 60.0 + 18.0 * k as f64, color, label);
    }
    // below: the lining along its arc
    let (a0, a1) = lo_hi(&mut sections.iter().flat_map(|s| s.change.along_arc.iter().map(|b| b.0)));
    let (a0, a1) = if a0.is_finite() { (a0 - 0.5, a1 + 0.5) } else { (0.0, 1.0) };
    let bottom = Panel { left: 70.0, top: 330.0, width: 760.0, height: 230.0, x, y: (a0, a1) };
    let scale = sections
        .iter()
        .flat_map(|s| s.change.along_arc.iter().map(|b| (b.1 * 1e3).abs()))
        .filter(|v| v.is_finite())
        .fold(1.0, f64::max);
    let col_w = (bottom.width / sections.len() as f64 * 0.6).clamp(4.0, 30.0);
    let mut cells = String::new();
    for s in sections {
        let cx = bottom.px(s.chainage_m);
        for b in &s.change.along_arc {
            let [r, g, bl] = crate::deviation_rgb(b.1 * 1e3, scale);
            let (ya, yb) = (bottom.py(b.0 + 0.5), bottom.py(b.0 - 0.5));
            let _ = write!(
                cells,
                r#"<rect x="{:.1}" y="{ya:.1}" width="{col_w:.1}" height="{:.1}" fill="rgb({r},{g},{bl})"/>"#,
                cx - col_w / 2.0,
                (yb - ya).max(0.5)
            );
        }
        if s.change.worst_arc_m.is_finite() {
            let _ = write!(
                cells,
                r##"<circle cx="{cx:.1}" cy="{:.1}" r="{:.1}" fill="none" stroke="#000" stroke-width="1.5"/>"##,
                bottom.py(s.change.worst_arc_m),
                col_w / 2.0 + 2.0
            );
        }
    }
    svg.raw(&cells);
    svg.axes(
        &bottom,
        "chainage (m)",
        "arc (m, from the invert)",
        "the lining's change along its arc (1 m bins), worst ringed",
    );
    // colour bar
    for i in 0..=40 {
        let v = scale * (1.0 - i as f64 / 20.0);
        let [r, g, b] = crate::deviation_rgb(v, scale);
        svg.raw(&format!(
            r#"<rect x="860" y="{:.1}" width="18" height="6" fill="rgb({r},{g},{b})"/>"#,
            340.0 + 5.5 * i as f64
        ));
    }
    svg.text(884.0, 348.0, 11.0, "start", &format!("+{scale:.1} mm (toward the axis)"));
    svg.text(884.0, 565.0, 11.0, "start", &format!("-{scale:.1} mm"));
    svg.finish()
}

/// DIR/change.html of `r` (see the module doc); `generated_unix_s` its stamp.
pub fn change_page(r: &ChangeRecord, generated_unix_s: i64) -> String {
    let mut h = String::new();
    let _ = write!(
        h,
        "<!DOCTYPE html>\n<html xmlns=\"http://www.w3.org/1999/xhtml\" lang=\"en\"><head><meta charset=\"utf-8\"/><title>change: {} vs {}</title><style>{STYLE}</style></head><body>",
        escape(&r.run_b.display().to_string()),
        escape(&r.run_a.display().to_string())
    );
    let _ = write!(
        h,
        "<h1>Two epochs compared</h1><p>reference (A) <code>{}</code>, compared (B) <code>{}</code>, profile model {}</p><p class=\"stamp\">generated {} by tunnelrecon {}</p>",
        escape(&r.run_a.display().to_string()),
        escape(&r.run_b.display().to_string()),
        escape(&r.model),
        utc(generated_unix_s),
        escape(&r.tool_version)
    );
    // registration
    let g = &r.registration;
    let _ = write!(
        h,
        "<h2 id=\"registration\">Registration of B to A</h2><table><tbody>\
<tr><th>rotation angle</th><td>{:.5} deg</td></tr><tr><th>translation</th><td>{} / {} / {} mm</td></tr>\
<tr><th>largest move on A's axis</th><td>{} mm</td></tr><tr><th>stable patches' rms</th><td>{} mm</td></tr>\
<tr><th>registration error (LoD term)</th><td>{} mm</td></tr><tr><th>directions not fixed by the clouds</th><td>{}</td></tr>\
<tr><th>translation along the axis from the orthophotos</th><td>{}</td></tr></tbody></table>",
        g.angle_rad.to_degrees(),
        mm(g.translation_m[0], 1),
        mm(g.translation_m[1], 1),
        mm(g.translation_m[2], 1),
        mm(r.registration_move_m, 1),
        mm(g.patch_rms_m, 2),
        mm(g.registration_error_m, 2),
        g.unconstrained.len(),
        g.axial_from_orthos_m.map_or("not fixed (left as surveyed)".to_string(), |d| format!("{} mm", mm(d, 2)))
    );
    // convergence
    let _ = write!(
        h,
        "<h2 id=\"convergence\">Convergence along the chainage</h2>{}<table><thead><tr><th>block</th><th>section</th><th>chainage m</th><th>Δa mm</th><th>Δb mm</th><th>Δa free mm</th><th>Δb free mm</th><th>worst arc m</th><th>worst change mm</th></tr></thead><tbody>",
        svg_inline(&convergence_figure(&r.sections))
    );
    for s in &r.sections {
        let c = &s.change;
        let _ = write!(
            h,
            "<tr><td>{}</td><td>{}</td><td>{:.2}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>",
            s.block,
            s.section,
            s.chainage_m,
            mm(c.delta_a_held_m, 2),
            mm(c.delta_b_held_m, 2),
            mm(c.delta_a_m, 2),
            mm(c.delta_b_m, 2),
            num(c.worst_arc_m, 2),
            mm(c.worst_change_m, 2)
        );
    }
    h.push_str("</tbody></table><p>Δa, Δb: A's centre and rotation held (+ outward); free: each epoch's own ellipse fit; worst: the 1 m arc bin of the lining whose change is largest (+ toward the axis).</p>");
    // maps
    h.push_str("<h2 id=\"maps\">Change maps (M3C2, + toward the axis)</h2>");
    for b in &r.blocks {
        let _ = write!(
            h,
            "<h3>block {} ({})</h3><p>{} cells of {} m with data, median LoD95 {} mm; colour bar ±{:.1} mm</p><img alt=\"change map block {} {}\" src=\"{}\"/>",
            b.block,
            escape(&b.scale),
            b.cells_with_data,
            b.cell_m,
            mm(b.median_lod95_m, 1),
            b.png_scale_mm,
            b.block,
            escape(&b.scale),
            escape(&b.map_png)
        );
    }
    // regions
    h.push_str("<h2 id=\"regions\">Significant regions</h2>");
    for b in &r.blocks {
        let mut regions: Vec<_> = b.regions.iter().collect();
        regions.sort_by(|x, y| y.area_m2.total_cmp(&x.area_m2).then(x.id.cmp(&y.id)));
        let _ = write!(
            h,
            "<h3>block {} ({}): {} regions{}</h3><table><thead><tr><th>region</th><th>sign</th><th>chainage m</th><th>arc m</th><th>chainage range m</th><th>arc range m</th><th>area m²</th><th>footprint m²</th><th>mean mm</th><th>max mm</th></tr></thead><tbody>",
            b.block,
            escape(&b.scale),
            regions.len(),
            if regions.len() > REGION_ROWS { format!(", the {REGION_ROWS} largest (all in change.json)") } else { String::new() }
        );
        for g in regions.iter().take(REGION_ROWS) {
            let _ = write!(
                h,
                "<tr><td>{}</td><td>{}</td><td>{:.2}</td><td>{:.2}</td><td>{:.2}-{:.2}</td><td>{:.2}-{:.2}</td><td>{:.3}</td><td>{:.3}</td><td>{}</td><td>{}</td></tr>",
                g.id,
                if g.sign > 0 { "+" } else { "-" },
                g.chainage_m,
                g.arc_m,
                g.chainage_range_m[0],
                g.chainage_range_m[1],
                g.arc_range_m[0],
                g.arc_range_m[1],
                g.area_m2,
                g.footprint_m2,
                mm(g.mean_change_m, 1),
                mm(g.max_change_m, 1)
            );
        }
        h.push_str("</tbody></table>");
    }
    // orthos
    h.push_str("<h2 id=\"orthos\">Orthophotos registered and differenced</h2>");
    if r.orthos.is_empty() {
        h.push_str("<p>No block has an orthophoto in both runs.</p>");
    }
    for o in &r.orthos {
        let _ = write!(
            h,
            "<h3>block {}</h3><p>{} of {} tiles used ({} outliers), residual {:.3} px; shift from the clouds' registration {:.2} / {:.2} mm (arc / chainage); gain {:.3}; {:.2} % above 0.25 of the local mean. Grey 128: no change; darker: B darker than A.</p><img alt=\"ortho difference block {}\" src=\"{}\"/>",
            o.block,
            o.tiles_used,
            o.tiles,
            o.tiles_outliers,
            o.residual_px,
            o.median_from_prior_mm[0],
            o.median_from_prior_mm[1],
            o.median_gain,
            o.area_above_025_pct,
            o.block,
            escape(&o.diff_png)
        );
    }
    // cracks
    h.push_str("<h2 id=\"cracks\">Crack changes</h2>");
    match &r.cracks {
        None => h.push_str("<p>No block has an orthophoto in both runs: no cracks compared.</p>"),
        Some(c) => {
            let _ = write!(
                h,
                "<p>A: {} cracks ({}); B: {} cracks ({}); {} changes; {} cracks shorter than {} m on none of the other epoch's (fragments), {} outside the other's orthophoto.</p>\
<table><thead><tr><th>change</th><th>block</th><th>status</th><th>cracks A</th><th>cracks B</th><th>length A m</th><th>length B m</th><th>length change mm</th><th>new part mm</th><th>new part chainage m</th><th>new part arc m</th><th>width A mm</th><th>width B mm</th><th>width change mm</th><th>chainage m</th><th>arc m</th></tr></thead><tbody>",
                c.cracks_a,
                escape(&c.source_a),
                c.cracks_b,
                escape(&c.source_b),
                c.changes.len(),
                c.short_unmatched,
                c.min_length_m,
                c.not_covered
            );
            let ids = |v: &[usize]| v.iter().map(usize::to_string).collect::<Vec<_>>().join(", ");
            for x in &c.changes {
                let (nl, nc, na) = x.new_part.as_ref().map_or((String::new(), String::new(), String::new()), |p| {
                    (
                        mm(p.length_m, 1),
                        format!("{:.3}-{:.3}", p.chainage_m[0], p.chainage_m[1]),
                        format!("{:.3}-{:.3}", p.arc_m[0], p.arc_m[1]),
                    )
                });
                let dw = if x.width_change_mm.is_finite() {
                    format!("{:+.2} ± {:.2}", x.width_change_mm, x.width_change_uncertainty_mm)
                } else {
                    String::new()
                };
                let _ = write!(
                    h,
                    "<tr id=\"crack-change-{}\"><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{:.3}</td><td>{:.3}</td><td>{}</td><td>{nl}</td><td>{nc}</td><td>{na}</td><td>{}</td><td>{}</td><td>{dw}</td><td>{:.3}</td><td>{:.3}</td></tr>",
                    x.change,
                    x.change,
                    x.block,
                    x.status.name(),
                    ids(&x.cracks_a),
                    ids(&x.cracks_b),
                    x.length_a_m,
                    x.length_b_m,
                    mm(x.length_change_m, 1),
                    num(x.width_a_mm, 2),
                    num(x.width_b_mm, 2),
                    x.centre_m[0],
                    x.centre_m[1]
                );
            }
            h.push_str("</tbody></table><p>Width change: the mean of B's minus A's widths on the common part ± its uncertainty (the pairs' standard error and the other cracks' scatter); widened beyond 3 of it. Close-ups: A's orthophoto at the left, B's at the right, the centrelines red.</p>");
            for (x, f) in c.changes.iter().zip(&c.close_ups) {
                if let Some(f) = f {
                    let _ = write!(
                        h,
                        "<figure><img alt=\"crack change {}\" src=\"{}\"/><figcaption>change {}: {}, block {}, chainage {:.2} m, arc {:.2} m</figcaption></figure>",
                        x.change,
                        escape(f),
                        x.change,
                        x.status.name(),
                        x.block,
                        x.centre_m[0],
                        x.centre_m[1]
                    );
                }
            }
        }
    }
    h.push_str("<h2 id=\"warnings\">Warnings</h2>");
    if r.warnings.is_empty() {
        h.push_str("<p>None.</p>");
    } else {
        h.push_str("<ul>");
        for w in &r.warnings {
            let _ = write!(h, "<li>{}</li>", escape(w));
        }
        h.push_str("</ul>");
    }
    h.push_str("</body></html>\n");
    h
}
