//! DIR/report.html: one self-contained page (inline SVG and PNG, no
//! network) with what an inspection file needs: the sections (the paper's
//! Table 1, Fig. 7, Fig. 13), the calibration (Table 2 with check RMSE and
//! the residuals), the comparison with the LiDAR cloud (Fig. 12b), the
//! orthophoto previews, the measurements found in DIR/measure/, and where
//! the run came from. Only the line marked `generated` changes between two
//! runs of the same survey.

use crate::output::write_atomic;
use crate::{Survey, SurveyError};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use tunnelrecon_report::svg::escape;

fn read(p: &Path) -> Option<String> {
    std::fs::read_to_string(p).ok()
}

/// An SVG file as inline markup (without an XML declaration).
fn inline_svg(p: &Path) -> Option<String> {
    let s = read(p)?;
    let start = s.find("<svg")?;
    Some(s[start..].to_string())
}

/// A CSV file as an HTML table, `cols` the columns to show (all if empty).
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

fn base64(bytes: &[u8]) -> String {
    const A: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut s = String::with_capacity(bytes.len().div_ceil(3) * 4);
    for c in bytes.chunks(3) {
        let n =
            (u32::from(c[0]) << 16) | (u32::from(*c.get(1).unwrap_or(&0)) << 8) | u32::from(*c.get(2).unwrap_or(&0));
        for k in 0..4 {
            if k <= c.len() {
                s.push(A[((n >> (18 - 6 * k)) & 63) as usize] as char);
            } else {
                s.push('=');
            }
        }
    }
    s
}

/// UTC `YYYY-MM-DD hh:mm:ss` of a Unix time (civil-from-days, Hinnant).
fn utc(secs: u64) -> String {
    let (days, rem) = ((secs / 86_400) as i64, secs % 86_400);
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!("{y:04}-{m:02}-{d:02} {:02}:{:02}:{:02} UTC", rem / 3600, rem % 3600 / 60, rem % 60)
}

fn stats_row(name: &str, s: &serde_json::Value) -> String {
    let mm = |k: &str| s[k].as_f64().map(|v| format!("{:.2}", v * 1e3)).unwrap_or_default();
    let comps = s["mixture"]["components"]
        .as_array()
        .map(|c| {
            c.iter()
                .enumerate()
                .map(|(j, x)| {
                    format!(
                        "D{}: w {:.2}, &mu; {:.1} mm, &sigma; {:.1} mm",
                        j + 1,
                        x["weight"].as_f64().unwrap_or(f64::NAN),
                        x["mean"].as_f64().unwrap_or(f64::NAN) * 1e3,
                        x["sigma"].as_f64().unwrap_or(f64::NAN) * 1e3
                    )
                })
                .collect::<Vec<_>>()
                .join("<br>")
        })
        .unwrap_or_default();
    format!(
        "<tr><td>{name}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{comps}</td></tr>",
        s["n"],
        s["n_no_data"],
        mm("mean_m"),
        mm("std_m"),
        mm("median_m"),
        mm("p95_abs_m"),
        mm("max_abs_m")
    )
}

fn figure_from_summary(title: &str, s: &serde_json::Value) -> String {
    let edges: Vec<f64> = s["histogram_edges_m"].as_array().into_iter().flatten().filter_map(|v| v.as_f64()).collect();
    let counts: Vec<u64> = s["histogram_counts"].as_array().into_iter().flatten().filter_map(|v| v.as_u64()).collect();
    let comps: Vec<(f64, f64, f64)> = s["mixture"]["components"]
        .as_array()
        .into_iter()
        .flatten()
        .map(|c| {
            (c["weight"].as_f64().unwrap_or(0.0), c["mean"].as_f64().unwrap_or(0.0), c["sigma"].as_f64().unwrap_or(1.0))
        })
        .collect();
    tunnelrecon_report::distance_figure(title, &edges, &counts, &comps)
}

fn sorted_files(dir: &Path, prefix: &str, suffix: &str) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .map(|r| {
            r.filter_map(|e| e.ok())
                .map(|e| e.path())
                .filter(|p| {
                    p.file_name().and_then(|n| n.to_str()).is_some_and(|n| n.starts_with(prefix) && n.ends_with(suffix))
                })
                .collect()
        })
        .unwrap_or_default();
    v.sort();
    v
}

const STYLE: &str = "body{font-family:sans-serif;margin:2em auto;max-width:1100px;color:#222}\
h1{font-size:1.6em}h2{border-bottom:1px solid #ccc;margin-top:2em}\
table{border-collapse:collapse;font-size:.85em;margin:.5em 0}td,th{border:1px solid #ccc;padding:2px 6px;text-align:right}\
th{background:#eef}svg{max-width:100%;height:auto;display:block;margin:.5em 0}img{max-width:100%;border:1px solid #ccc}\
.stamp{color:#666;font-size:.85em}pre{background:#f6f6f6;padding:.5em;font-size:.8em;overflow-x:auto}";

/// Write DIR/report.html from what the run folder holds.
///
/// # Errors
/// The run folder has no profile (nothing to report), or the report cannot be written.
pub fn write(survey: &Survey, out: &Path) -> Result<PathBuf, SurveyError> {
    let sections = read(&out.join("sections.csv")).ok_or_else(|| SurveyError::Value {
        path: out.join("sections.csv"),
        key: "report".into(),
        message: "missing: the profile stage has not run into this folder; run `tunnelrecon run SURVEY.toml --out DIR`"
            .into(),
    })?;
    let mut h = String::new();
    let _ = write!(
        h,
        "<!DOCTYPE html><html lang=\"en\"><head><meta charset=\"utf-8\"><title>{} - tunnelrecon report</title><style>{STYLE}</style></head><body>",
        escape(&survey.name)
    );
    let _ = write!(h, "<h1>{}</h1>", escape(&survey.name));
    let now = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.as_secs()).unwrap_or(0);
    let _ = writeln!(h, "\n<p class=\"stamp\">generated {} by tunnelrecon {}</p>", utc(now), env!("CARGO_PKG_VERSION"));
    // (the output folder is where this file is: naming it would make two
    // identical runs into two folders differ)
    let _ = write!(
        h,
        "<p>Survey <code>{}</code>; the outputs are in the folder of this report.</p>",
        escape(&survey.path.display().to_string())
    );

    // profile
    h.push_str("<h2>1. Cross-sections (Table 1, Fig. 7, Fig. 13)</h2>");
    h.push_str("<p>Ellipse fitted to each slice of the MLS cloud (block frame: x right, y up, relative to the block axis).</p>");
    h.push_str(&csv_table(
        &sections,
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
    if let Some(b) = read(&out.join("blocks.csv")) {
        h.push_str("<p>Blocks (mean ellipse, representative section):</p>");
        h.push_str(&csv_table(
            &b,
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
    let figs = out.join("figures");
    for f in sorted_files(&figs, "section-", ".svg").iter().take(3) {
        if let Some(svg) = inline_svg(f) {
            let _ = write!(h, "<p>{}</p>{svg}", escape(&f.file_name().unwrap_or_default().to_string_lossy()));
        }
    }
    if let Some(svg) = inline_svg(&figs.join("continuity.svg")) {
        h.push_str("<p>Continuity between neighbouring sections (Fig. 13):</p>");
        h.push_str(&svg);
    }

    // calibration
    h.push_str("<h2>2. Camera calibration (Table 2)</h2>");
    match read(&out.join("calibration.csv")) {
        Some(c) => {
            h.push_str("<p>Sensor position in the section (x_s, y_s), first pixel's angle, RMSE at the control targets and at the check targets (m).</p>");
            // (calibration.csv's time_ms stays out: the report is the same for the same inputs)
            h.push_str(&csv_table(
                &c,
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
            for f in sorted_files(&figs, "calibration-", ".svg") {
                if let Some(svg) = inline_svg(&f) {
                    h.push_str(&svg);
                }
            }
        }
        None => h.push_str("<p>Not calibrated yet.</p>"),
    }

    // comparison
    h.push_str("<h2>3. Comparison with the LiDAR cloud (Fig. 11, Fig. 12b)</h2>");
    let cmp = sorted_files(&out.join("compare"), "block-", ".json");
    if cmp.is_empty() {
        h.push_str("<p>Not compared yet.</p>");
    }
    for f in cmp {
        let Some(j) = read(&f).and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok()) else { continue };
        let _ = write!(
            h,
            "<h3>Block {}</h3><p>{} reference (MLS) points, {} reconstructed points, chainage {:.2}-{:.2} m.</p>",
            j["block"],
            j["reference_points"],
            j["compared_points"],
            j["chainage_from_m"].as_f64().unwrap_or(f64::NAN),
            j["chainage_to_m"].as_f64().unwrap_or(f64::NAN)
        );
        h.push_str("<table><thead><tr><th>method</th><th>n</th><th>no data</th><th>mean mm</th><th>std mm</th><th>median mm</th><th>p95 |d| mm</th><th>max |d| mm</th><th>mixture (BIC)</th></tr></thead><tbody>");
        h.push_str(&stats_row("C2C", &j["c2c"]["summary"]));
        h.push_str(&stats_row("M3C2", &j["m3c2"]["summary"]));
        h.push_str("</tbody></table>");
        h.push_str(&figure_from_summary("C2C distances", &j["c2c"]["summary"]));
        h.push_str(&figure_from_summary("M3C2 distances", &j["m3c2"]["summary"]));
    }

    // ortho
    h.push_str("<h2>4. Developed orthophotos</h2>");
    let previews = sorted_files(&out.join("ortho"), "block-", "-preview.png");
    if previews.is_empty() {
        h.push_str("<p>No orthophoto yet.</p>");
    }
    for p in previews {
        if let Ok(bytes) = std::fs::read(&p) {
            let _ = write!(
                h,
                "<p>{} (columns: chainage; rows: arc along the lining, left wall at the top)</p><img alt=\"orthophoto preview\" src=\"data:image/png;base64,{}\">",
                escape(&p.file_name().unwrap_or_default().to_string_lossy()),
                base64(&bytes)
            );
        }
    }

    // measurements
    h.push_str("<h2>5. Measurements</h2>");
    let mut dirs: Vec<PathBuf> = std::fs::read_dir(out.join("measure"))
        .map(|r| r.filter_map(|e| e.ok()).map(|e| e.path()).filter(|p| p.join("polylines.csv").is_file()).collect())
        .unwrap_or_default();
    dirs.sort();
    if dirs.is_empty() {
        h.push_str("<p>None: <code>tunnelrecon measure --run DIR --image ID --pixels FILE --out DIR/measure/NAME</code> adds them here.</p>");
    }
    for d in dirs {
        let _ = write!(h, "<h3>{}</h3>", escape(&d.file_name().unwrap_or_default().to_string_lossy()));
        if let Some(t) = read(&d.join("polylines.csv")) {
            h.push_str(&csv_table(&t, &[]));
        }
        if let Some(t) = read(&d.join("squares.csv")) {
            h.push_str("<p>Square targets (sides and diagonals, mm):</p>");
            h.push_str(&csv_table(&t, &[]));
        }
    }

    // provenance
    h.push_str("<h2>6. Where this came from</h2><table><thead><tr><th>input</th><th>bytes</th></tr></thead><tbody>");
    let mut inputs: Vec<PathBuf> = vec![survey.path.clone()];
    inputs.extend(survey.cloud_files.iter().cloned());
    inputs.extend(survey.images.iter().map(|i| i.file.clone()));
    inputs.extend(survey.images.iter().filter_map(|i| i.targets.clone()));
    for p in &inputs {
        let size = std::fs::metadata(p).map(|m| m.len().to_string()).unwrap_or_else(|_| "missing".into());
        let _ = write!(
            h,
            "<tr><td style=\"text-align:left\">{}</td><td>{size}</td></tr>",
            escape(&p.display().to_string())
        );
    }
    h.push_str("</tbody></table>");
    let mut stages = String::new();
    for f in sorted_files(&out.join(".stages"), "", ".json") {
        if let Some(j) = read(&f).and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok()) {
            let _ = write!(
                stages,
                "<tr><td>{}</td><td>{}</td><td>{}</td></tr>",
                escape(j["stage"].as_str().unwrap_or("")),
                escape(j["settings"].as_str().unwrap_or("")),
                escape(j["tool_version"].as_str().unwrap_or(""))
            );
        }
    }
    if !stages.is_empty() {
        let _ = write!(h, "<p>Stages (settings hash, tool version):</p><table><tbody>{stages}</tbody></table>");
    }
    if let Some(t) = read(&survey.path) {
        let _ = write!(h, "<p>survey.toml as run:</p><pre>{}</pre>", escape(&t));
    }
    h.push_str("</body></html>\n");
    let path = out.join("report.html");
    write_atomic(&path, h.as_bytes())?;
    Ok(path)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn base64_and_dates_match_known_values() {
        assert_eq!(base64(b""), "");
        assert_eq!(base64(b"f"), "Zg==");
        assert_eq!(base64(b"fo"), "Zm8=");
        assert_eq!(base64(b"foo"), "Zm9v");
        assert_eq!(base64(b"foobar"), "Zm9vYmFy");
        assert_eq!(utc(0), "1970-01-01 00:00:00 UTC");
        assert_eq!(utc(951_782_400), "2000-02-29 00:00:00 UTC");
        assert_eq!(utc(1_797_076_800), "2026-12-12 12:00:00 UTC");
    }
}
