//! The inspection report: one self-contained HTML page (inline SVG, the
//! orthophoto previews as `data:` PNG, no script, no network) with what an
//! inspection file needs: the sections (the paper's Table 1, Fig. 7,
//! Fig. 13), the calibration (Table 2 with check RMSE and the residuals),
//! the comparison with the LiDAR cloud (Fig. 12b), the orthophoto previews,
//! the measurements, and where the run came from.
//!
//! [`render`] is a pure function of a [`Report`]: the caller (the survey's
//! report stage) gathers the run folder's files and records into it. Only
//! the line marked `generated` depends on [`Report::generated_unix_s`], so
//! two runs of the same survey differ in that line alone.

use crate::svg::escape;
use base64::Engine as _;
use std::fmt::Write as _;
use tunnelrecon_compare::summary::Summary;
use tunnelrecon_rundir::CompareRecord;

/// A file shown in the report: its name and its contents.
#[derive(Debug, Clone, PartialEq)]
pub struct Named<T> {
    /// the file name (shown as a caption)
    pub name: String,
    /// its contents
    pub content: T,
}

/// One folder of `measure` outputs.
#[derive(Debug, Clone, PartialEq)]
pub struct Measurements {
    /// the folder's name
    pub name: String,
    /// its polylines.csv, if readable
    pub polylines_csv: Option<String>,
    /// its squares.csv, if there is one
    pub squares_csv: Option<String>,
}

/// One input of the run, with its size.
#[derive(Debug, Clone, PartialEq)]
pub struct InputFile {
    /// the path, as shown
    pub path: String,
    /// bytes, `None` when the file is missing
    pub bytes: Option<u64>,
}

/// A crack's figure (the paper's Fig. 17, on the developed ortho): its
/// close-up and its width along it.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct CrackFigure {
    /// cracks.csv's `crack`
    pub crack: usize,
    /// its block
    pub block: usize,
    /// 3D length (m)
    pub length_m: f64,
    /// chainage range (m)
    pub chainage_m: [f64; 2],
    /// the widths along it: (distance along the 3D centreline m, width mm),
    /// the vertices with a width only
    pub widths: Vec<[f64; 2]>,
    /// the close-up (PNG), if the cracks stage wrote one
    pub close_up_png: Option<Vec<u8>>,
}

/// What the cracks stage (or `tunnelrecon cracks RUN --out RUN/cracks`)
/// found: the table, a map per block, the longest cracks' figures.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct CrackMaps {
    /// DIR/cracks/cracks.csv
    pub cracks_csv: String,
    /// DIR/cracks/joints.csv, if readable
    pub joints_csv: Option<String>,
    /// the overlays (PNG), by block
    pub overlays: Vec<Named<Vec<u8>>>,
    /// the figures, blocks in order, longest first within a block
    pub figures: Vec<CrackFigure>,
}

/// One finished stage of the run, as its record says.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct StageStamp {
    /// the stage
    pub stage: String,
    /// its settings hash
    pub settings: String,
    /// the tunnelrecon version that ran it
    pub tool_version: String,
}

/// Everything the report shows. The CSV texts are shown as tables; the SVG
/// texts are inlined without their XML declaration (one that holds no
/// `<svg` is left out).
#[derive(Debug, Clone, Default)]
pub struct Report {
    /// the survey's name
    pub survey_name: String,
    /// survey.toml's path, as shown
    pub survey_file: String,
    /// when the report was made (Unix time, s)
    pub generated_unix_s: i64,
    /// the tunnelrecon version making it
    pub tool_version: String,
    /// DIR/sections.csv
    pub sections_csv: String,
    /// DIR/blocks.csv
    pub blocks_csv: Option<String>,
    /// section figures (SVG) to show
    pub section_figures: Vec<Named<String>>,
    /// the continuity figure (SVG)
    pub continuity_svg: Option<String>,
    /// the design model's developed deviation maps (SVG, one per block;
    /// empty for the other models)
    pub deviation_figures: Vec<Named<String>>,
    /// DIR/calibration.csv; `None` before calibration
    pub calibration_csv: Option<String>,
    /// the calibration figures (SVG)
    pub calibration_figures: Vec<String>,
    /// the tie calibrations' residuals per image and observation type (a
    /// CSV text: `image,mode,source,ties_accepted,ties_matched,tie_sigma_mm,kind,n,rms_across_mm,rms_along_mm`);
    /// `None` without images calibrated by ties
    pub tie_table_csv: Option<String>,
    /// the tie residual maps along the tunnel (SVG, one per image)
    pub tie_figures: Vec<Named<String>>,
    /// the comparison records, by block
    pub compare: Vec<CompareRecord>,
    /// the orthophoto previews (PNG bytes)
    pub ortho_previews: Vec<Named<Vec<u8>>>,
    /// the cracks found, if the cracks stage ran
    pub cracks: Option<CrackMaps>,
    /// the `measure` output folders
    pub measurements: Vec<Measurements>,
    /// the run's inputs
    pub inputs: Vec<InputFile>,
    /// the finished stages
    pub stages: Vec<StageStamp>,
    /// survey.toml's text, if readable
    pub survey_toml: Option<String>,
}

/// An SVG file's text as inline markup (without an XML declaration).
fn inline_svg(s: &str) -> Option<&str> {
    let start = s.find("<svg")?;
    Some(&s[start..])
}

/// A CSV text as an HTML table, `cols` the columns to show (all if empty).
fn csv_table(text: &str, cols: &[&str]) -> String {
    let mut lines = text.lines().filter(|l| !l.trim().is_empty() && !l.starts_with('#'));
    let Some(header) = lines.next() else { return String::new() };
    let h: Vec<&str> = header.split(',').collect();
    let idx: Vec<usize> = if cols.is_empty() {
        (0..h.len()).collect()
    } else {
        cols.iter().filter_map(|c| h.iter().position(|x| x == c)).collect()
    };
    let mut s = String::from("<table><thead><tr>");
    for &k in &idx {
        let _ = write!(s, "<th>{}</th>", escape(h[k]));
    }
    s.push_str("</tr></thead><tbody>");
    for l in lines {
        let f: Vec<&str> = l.split(',').collect();
        s.push_str("<tr>");
        for &k in &idx {
            let _ = write!(s, "<td>{}</td>", escape(f.get(k).copied().unwrap_or("")));
        }
        s.push_str("</tr>");
    }
    s.push_str("</tbody></table>");
    s
}

/// UTC `YYYY-MM-DD hh:mm:ss UTC` of a Unix time; the epoch for a time
/// outside the calendar the `time` crate knows.
pub fn utc(unix_s: i64) -> String {
    let t = time::OffsetDateTime::from_unix_timestamp(unix_s).unwrap_or(time::OffsetDateTime::UNIX_EPOCH);
    format!(
        "{:04}-{:02}-{:02} {:02}:{:02}:{:02} UTC",
        t.year(),
        u8::from(t.month()),
        t.day(),
        t.hour(),
        t.minute(),
        t.second()
    )
}

fn stats_row(name: &str, s: &Summary) -> String {
    let mm = |v: f64| if v.is_finite() { format!("{:.2}", v * 1e3) } else { String::new() };
    let comps = s
        .mixture
        .as_ref()
        .map(|m| {
            m.components
                .iter()
                .enumerate()
                .map(|(j, x)| {
                    format!(
                        "D{}: w {:.2}, &mu; {:.1} mm, &sigma; {:.1} mm",
                        j + 1,
                        x.weight,
                        x.mean * 1e3,
                        x.sigma * 1e3
                    )
                })
                .collect::<Vec<_>>()
                .join("<br>")
        })
        .unwrap_or_default();
    format!(
        "<tr><td>{name}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{comps}</td></tr>",
        s.n,
        s.n_no_data,
        mm(s.mean_m),
        mm(s.std_m),
        mm(s.median_m),
        mm(s.p95_abs_m),
        mm(s.max_abs_m)
    )
}

fn figure_from_summary(title: &str, s: &Summary) -> String {
    let comps: Vec<(f64, f64, f64)> =
        s.mixture.iter().flat_map(|m| m.components.iter().map(|c| (c.weight, c.mean, c.sigma))).collect();
    crate::distance_figure(title, &s.histogram_edges_m, &s.histogram_counts, &comps)
}

pub(crate) const STYLE: &str = "body{font-family:sans-serif;margin:2em auto;max-width:1100px;color:#222}\
h1{font-size:1.6em}h2{border-bottom:1px solid #ccc;margin-top:2em}\
table{border-collapse:collapse;font-size:.85em;margin:.5em 0}td,th{border:1px solid #ccc;padding:2px 6px;text-align:right}\
th{background:#eef}svg{max-width:100%;height:auto;display:block;margin:.5em 0}img{max-width:100%;border:1px solid #ccc}\
.stamp{color:#666;font-size:.85em}pre{background:#f6f6f6;padding:.5em;font-size:.8em;overflow-x:auto}";

/// The report page of `r`.
pub fn render(r: &Report) -> String {
    let mut h = String::new();
    let _ = write!(
        h,
        "<!DOCTYPE html><html lang=\"en\"><head><meta charset=\"utf-8\"><title>{} - tunnelrecon report</title><style>{STYLE}</style></head><body>",
        escape(&r.survey_name)
    );
    let _ = write!(h, "<h1>{}</h1>", escape(&r.survey_name));
    let _ =
        writeln!(h, "\n<p class=\"stamp\">generated {} by tunnelrecon {}</p>", utc(r.generated_unix_s), r.tool_version);
    // (the output folder is where this file is: naming it would make two
    // identical runs into two folders differ)
    let _ = write!(
        h,
        "<p>Survey <code>{}</code>; the outputs are in the folder of this report.</p>",
        escape(&r.survey_file)
    );

    // profile
    h.push_str("<h2>1. Cross-sections (Table 1, Fig. 7, Fig. 13)</h2>");
    h.push_str("<p>Ellipse fitted to each slice of the MLS cloud (block frame: x right, y up, relative to the block axis).</p>");
    h.push_str(&csv_table(
        &r.sections_csv,
        &[
            "block",
            "section",
            "chainage_m",
            "a_m",
            "b_m",
            "phi_rad",
            "x0_m",
            "y0_m",
            "rms_m",
            "radial_error_pct",
            "n_points",
            "n_inliers",
        ],
    ));
    if let Some(b) = &r.blocks_csv {
        h.push_str("<p>Blocks (mean ellipse, representative section):</p>");
        h.push_str(&csv_table(
            b,
            &[
                "block",
                "chainage_start_m",
                "chainage_end_m",
                "a_m",
                "b_m",
                "phi_rad",
                "representative_section",
                "n_sections",
            ],
        ));
    }
    for f in &r.section_figures {
        if let Some(svg) = inline_svg(&f.content) {
            let _ = write!(h, "<p>{}</p>{svg}", escape(&f.name));
        }
    }
    if let Some(svg) = r.continuity_svg.as_deref().and_then(inline_svg) {
        h.push_str("<p>Continuity between neighbouring sections (Fig. 13):</p>");
        h.push_str(svg);
    }
    if !r.deviation_figures.is_empty() {
        h.push_str("<h3>Deviation from the design</h3><p>The measured lining's signed deviation from the design template placed on each lining curve (over-break positive, red; under-break blue), developed: chainage across, design arc up. The values: DIR/deviation/block-KK.tif (int16 mm); per section: profile.json design[].</p>");
        for f in &r.deviation_figures {
            if let Some(svg) = inline_svg(&f.content) {
                let _ = write!(h, "<p>{}</p>{svg}", escape(&f.name));
            }
        }
    }

    // calibration
    h.push_str("<h2>2. Camera calibration (Table 2)</h2>");
    match &r.calibration_csv {
        Some(c) => {
            h.push_str("<p>Sensor position in the section (x_s, y_s), first pixel's angle, RMSE at the control targets and at the check targets (m).</p>");
            // (calibration.csv's time_ms stays out: the report is the same for the same inputs)
            h.push_str(&csv_table(
                c,
                &[
                    "image",
                    "camera",
                    "block",
                    "n_targets",
                    "x_s_m",
                    "y_s_m",
                    "beta0_deg",
                    "rmse_m",
                    "check_rmse_m",
                    "evaluations",
                ],
            ));
            for f in &r.calibration_figures {
                if let Some(svg) = inline_svg(f) {
                    h.push_str(svg);
                }
            }
        }
        None => h.push_str("<p>Not calibrated yet.</p>"),
    }
    // the tie points of the images calibrated without (or beside) targets
    if let Some(t) = &r.tie_table_csv {
        h.push_str("<h3>Tie points (DIR/ties.csv, docs/ties.md)</h3>");
        h.push_str("<p>Image-to-cloud tie points on the MLS intensity: the residuals of each observation type after the adjustment (mm), and each image's ties along the tunnel, coloured by residual.</p>");
        if t.lines().next().is_some_and(|head| head.ends_with(",with")) {
            h.push_str("<p>Image-to-image tie points (DIR/ties-pairs.csv) between images whose linings overlap, adjusted jointly with their image-to-cloud ties: the rows of kind image-image, <i>with</i> the other image of the pair (its residual at the point, mm).</p>");
        }
        h.push_str(&csv_table(t, &[]));
        for f in &r.tie_figures {
            if let Some(svg) = inline_svg(&f.content) {
                let _ = write!(h, "<p>{}</p>{svg}", escape(&f.name));
            }
        }
    }

    // comparison
    h.push_str("<h2>3. Comparison with the LiDAR cloud (Fig. 11, Fig. 12b)</h2>");
    if r.compare.is_empty() {
        h.push_str("<p>Not compared yet.</p>");
    }
    for j in &r.compare {
        let _ = write!(
            h,
            "<h3>Block {}</h3><p>{} reference (MLS) points, {} reconstructed points, chainage {:.2}-{:.2} m.</p>",
            j.block, j.reference_points, j.compared_points, j.chainage_from_m, j.chainage_to_m
        );
        h.push_str("<table><thead><tr><th>method</th><th>n</th><th>no data</th><th>mean mm</th><th>std mm</th><th>median mm</th><th>p95 |d| mm</th><th>max |d| mm</th><th>mixture (BIC)</th></tr></thead><tbody>");
        h.push_str(&stats_row("C2C", &j.c2c.summary));
        h.push_str(&stats_row("M3C2", &j.m3c2.summary));
        h.push_str("</tbody></table>");
        h.push_str(&figure_from_summary("C2C distances", &j.c2c.summary));
        h.push_str(&figure_from_summary("M3C2 distances", &j.m3c2.summary));
    }

    // ortho
    h.push_str("<h2>4. Developed orthophotos</h2>");
    if r.ortho_previews.is_empty() {
        h.push_str("<p>No orthophoto yet.</p>");
    }
    for p in &r.ortho_previews {
        let _ = write!(
            h,
            "<p>{} (columns: chainage; rows: arc along the lining, left wall at the top)</p>{}",
            escape(&p.name),
            png(&p.content, "orthophoto preview")
        );
    }

    cracks_section(&mut h, r.cracks.as_ref());

    // measurements
    h.push_str("<h2>6. Measurements</h2>");
    if r.measurements.is_empty() {
        h.push_str("<p>None: <code>tunnelrecon measure --run DIR --image ID --pixels FILE --out DIR/measure/NAME</code> adds them here.</p>");
    }
    for d in &r.measurements {
        let _ = write!(h, "<h3>{}</h3>", escape(&d.name));
        if let Some(t) = &d.polylines_csv {
            h.push_str(&csv_table(t, &[]));
        }
        if let Some(t) = &d.squares_csv {
            h.push_str("<p>Square targets (sides and diagonals, mm):</p>");
            h.push_str(&csv_table(t, &[]));
        }
    }

    // provenance
    h.push_str("<h2>7. Where this came from</h2><table><thead><tr><th>input</th><th>bytes</th></tr></thead><tbody>");
    for p in &r.inputs {
        let size = p.bytes.map_or_else(|| "missing".to_string(), |b| b.to_string());
        let _ = write!(h, "<tr><td style=\"text-align:left\">{}</td><td>{size}</td></tr>", escape(&p.path));
    }
    h.push_str("</tbody></table>");
    let mut stages = String::new();
    for s in &r.stages {
        let _ = write!(
            stages,
            "<tr><td>{}</td><td>{}</td><td>{}</td></tr>",
            escape(&s.stage),
            escape(&s.settings),
            escape(&s.tool_version)
        );
    }
    if !stages.is_empty() {
        let _ = write!(h, "<p>Stages (settings hash, tool version):</p><table><tbody>{stages}</tbody></table>");
    }
    if let Some(t) = &r.survey_toml {
        let _ = write!(h, "<p>survey.toml as run:</p><pre>{}</pre>", escape(t));
    }
    h.push_str("</body></html>\n");
    h
}

fn png(bytes: &[u8], alt: &str) -> String {
    format!(
        "<img alt=\"{}\" src=\"data:image/png;base64,{}\">",
        escape(alt),
        base64::engine::general_purpose::STANDARD.encode(bytes)
    )
}

/// Section 5: the crack maps (the overlays), the table, and a figure of
/// each block's longest cracks (Fig. 17: the crack on the lining, its
/// length and its width).
fn cracks_section(h: &mut String, c: Option<&CrackMaps>) {
    h.push_str("<h2>5. Cracks found (Fig. 17)</h2>");
    let Some(c) = c else {
        h.push_str("<p>Not searched: <code>[cracks] enabled = true</code> in survey.toml (or <code>tunnelrecon cracks DIR --out DIR/cracks</code>) adds them here.</p>");
        return;
    };
    h.push_str("<p>Found on the developed orthophotos (docs/cracks.md); lengths in 3D along the lining, widths from the image intensity across each crack at the lining's scale. The world polylines: cracks/cracks.geojson.</p>");
    h.push_str(&csv_table(&c.cracks_csv, &[]));
    for o in &c.overlays {
        let _ = write!(
            h,
            "<p>{} (cracks red, long straight joints blue; columns: chainage, rows: arc)</p>",
            escape(&o.name)
        );
        h.push_str(&png(&o.content, "crack map"));
    }
    if let Some(j) = &c.joints_csv {
        let n = j.lines().skip(1).filter(|l| !l.trim().is_empty()).count();
        let _ = write!(h, "<p>{n} joint pieces (cracks/joints.csv), not counted as cracks.</p>");
    }
    for f in &c.figures {
        let w: Vec<f64> = f.widths.iter().map(|p| p[1]).collect();
        let n = w.len().max(1) as f64;
        let mean = w.iter().sum::<f64>() / n;
        let sd = (w.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n).sqrt();
        let width = if w.is_empty() {
            "no width measured".to_string()
        } else {
            format!("width {mean:.2} mm +- {sd:.2} mm (mean +- sd along it, {} vertices)", w.len())
        };
        let _ = write!(
            h,
            "<h3>Crack {} (block {}, chainage {:.3}-{:.3} m)</h3><p>length {:.3} m, {width}</p>",
            f.crack, f.block, f.chainage_m[0], f.chainage_m[1], f.length_m
        );
        if let Some(p) = &f.close_up_png {
            h.push_str(&png(p, &format!("crack {}", f.crack)));
        }
        if !f.widths.is_empty() {
            h.push_str(&crate::figures::crack_width_figure(f.crack, &f.widths));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn base64_and_dates_match_known_values() {
        let b64 = |b: &[u8]| base64::engine::general_purpose::STANDARD.encode(b);
        // RFC 4648 section 10
        assert_eq!(b64(b""), "");
        assert_eq!(b64(b"f"), "Zg==");
        assert_eq!(b64(b"fo"), "Zm8=");
        assert_eq!(b64(b"foo"), "Zm9v");
        assert_eq!(b64(b"foobar"), "Zm9vYmFy");
        assert_eq!(utc(0), "1970-01-01 00:00:00 UTC");
        assert_eq!(utc(951_782_400), "2000-02-29 00:00:00 UTC");
        assert_eq!(utc(1_797_076_800), "2026-12-12 12:00:00 UTC");
    }

    #[test]
    fn a_report_escapes_text_and_inlines_what_it_is_given() {
        let r = Report {
            survey_name: "A1 <north>".into(),
            survey_file: "s/survey.toml".into(),
            generated_unix_s: 0,
            tool_version: "9.9.9".into(),
            sections_csv: "block,section,a_m,extra\n0,1,5.1,x\n".into(),
            section_figures: vec![Named { name: "section-00-01.svg".into(), content: "<?xml?>\n<svg>s</svg>".into() }],
            continuity_svg: Some("no svg here".into()),
            deviation_figures: vec![Named { name: "deviation-b00.svg".into(), content: "<svg>d</svg>".into() }],
            ortho_previews: vec![Named { name: "block-00-preview.png".into(), content: b"foo".to_vec() }],
            inputs: vec![InputFile { path: "a.laz".into(), bytes: None }],
            ..Default::default()
        };
        let h = render(&r);
        assert!(h.contains("<h1>A1 &lt;north&gt;</h1>"), "{h}");
        assert!(h.contains("generated 1970-01-01 00:00:00 UTC by tunnelrecon 9.9.9"));
        // the chosen columns only, in their order
        assert!(h.contains("<tr><th>block</th><th>section</th><th>a_m</th></tr>") && !h.contains("extra"));
        assert!(h.contains("<p>section-00-01.svg</p><svg>s</svg>") && !h.contains("<?xml"));
        assert!(h.contains("Deviation from the design") && h.contains("<p>deviation-b00.svg</p><svg>d</svg>"));
        assert!(!h.contains("Continuity between"));
        assert!(h.contains("Not calibrated yet.") && h.contains("Not compared yet."));
        assert!(h.contains("src=\"data:image/png;base64,Zm9v\""));
        assert!(h.contains("<td style=\"text-align:left\">a.laz</td><td>missing</td>"));
        assert!(h.ends_with("</body></html>\n"));
        assert!(h.contains("Not searched"), "no cracks section without the stage");
        assert!(!h.contains("Tie points"), "no tie section without ties");
    }

    #[test]
    fn the_tie_section_shows_the_residual_table_and_the_maps() {
        let r = Report {
            calibration_csv: Some("image,camera\nlw,cam01\n".into()),
            tie_table_csv: Some("image,kind,n,rms_across_mm\nlw,tie,658,10.7\n".into()),
            tie_figures: vec![Named { name: "ties-lw.svg".into(), content: "<?xml?><svg>t</svg>".into() }],
            ..Default::default()
        };
        let h = render(&r);
        assert!(h.contains("Tie points") && h.contains("<td>658</td><td>10.7</td>"), "{h}");
        assert!(h.contains("<p>ties-lw.svg</p><svg>t</svg>"), "{h}");
    }

    #[test]
    fn the_tie_section_shows_the_image_to_image_rows_when_there_are_pairs() {
        let csv = "image,kind,n,rms_across_mm,with\nlw,tie,658,10.7,\nlw,image-image,64,1.9,lu\n";
        let r = Report { tie_table_csv: Some(csv.into()), ..Default::default() };
        let h = render(&r);
        assert!(
            h.contains("ties-pairs.csv") && h.contains("<td>image-image</td><td>64</td><td>1.9</td><td>lu</td>"),
            "{h}"
        );
        let r = Report { tie_table_csv: Some("image,kind,n\nlw,tie,658\n".into()), ..Default::default() };
        assert!(!render(&r).contains("ties-pairs.csv"), "no pair paragraph without pairs");
    }

    #[test]
    fn the_crack_section_shows_the_table_the_maps_and_each_figure_with_its_width_spread() {
        let r = Report {
            cracks: Some(CrackMaps {
                cracks_csv: "crack,block,length_m\n0,0,0.5\n".into(),
                joints_csv: Some("joint,block\n0,0\n1,0\n".into()),
                overlays: vec![Named { name: "overlay-block-00.png".into(), content: b"bar".to_vec() }],
                figures: vec![CrackFigure {
                    crack: 0,
                    block: 0,
                    length_m: 0.5,
                    chainage_m: [1.0, 1.5],
                    // widths 1 and 3 mm: mean 2, sd 1
                    widths: vec![[0.0, 1.0], [0.5, 3.0]],
                    close_up_png: Some(b"foo".to_vec()),
                }],
            }),
            ..Default::default()
        };
        let h = render(&r);
        assert!(h.contains("5. Cracks found") && !h.contains("Not searched"), "{h}");
        assert!(h.contains("<td>0.5</td>"));
        assert!(h.contains("2 joint pieces"));
        assert!(h.contains("src=\"data:image/png;base64,YmFy\"") && h.contains("src=\"data:image/png;base64,Zm9v\""));
        assert!(h.contains("length 0.500 m, width 2.00 mm +- 1.00 mm (mean +- sd along it, 2 vertices)"), "{h}");
        assert!(h.contains("crack 0: width along it"));
    }
}
