//! The `report` stage: DIR/report.html. The page itself is
//! [`tunnelrecon_report::html`]'s; this stage gathers what the run folder
//! holds into its [`Report`]: the CSVs and figures as written, the
//! comparison records ([`CompareRecord`]), the orthophoto previews, the
//! measurements found in DIR/measure/, the inputs and the stage records.
//! Only the line marked `generated` changes between two runs of the same
//! survey.

use crate::output::write_atomic;
use crate::{Survey, SurveyError};
use std::path::{Path, PathBuf};
use tunnelrecon_report::html::{render, CrackFigure, CrackMaps, InputFile, Measurements, Named, Report, StageStamp};
use tunnelrecon_rundir::{CompareRecord, CracksRecord, RunDir, RunDirError, Stage};

fn read(p: &Path) -> Option<String> {
    std::fs::read_to_string(p).ok()
}

fn file_name(p: &Path) -> String {
    p.file_name().unwrap_or_default().to_string_lossy().into_owned()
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

/// DIR/cracks as the report shows it: `None` without a readable
/// cracks.csv and cracks.geojson (the stage has not run). The figures: the
/// cracks that have a close-up (`crack-NNNN.png`, each block's longest).
fn crack_maps(run: &RunDir) -> Option<CrackMaps> {
    let dir = run.cracks_dir();
    let cracks_csv = read(&dir.join("cracks.csv"))?;
    let record: CracksRecord = tunnelrecon_rundir::read_json(&dir.join("cracks.geojson"), "cracks record").ok()?;
    let overlays = sorted_files(&dir, "overlay-block-", ".png")
        .iter()
        .filter_map(|p| std::fs::read(p).ok().map(|content| Named { name: file_name(p), content }))
        .collect();
    let figures = record
        .features
        .iter()
        .filter_map(|f| {
            let c = &f.properties;
            let close_up_png = std::fs::read(dir.join(crate::cracks_stage::crack_figure_name(c.crack))).ok()?;
            // the distance along the 3D centreline at each vertex
            let mut s = 0.0;
            let mut widths = Vec::new();
            for (i, w) in c.width_per_vertex_mm.iter().enumerate() {
                if i > 0 {
                    s += crate::cracks_stage::length_3d(&f.geometry.coordinates[i - 1..=i]);
                }
                if let Some(w) = w {
                    widths.push([s, *w]);
                }
            }
            Some(CrackFigure {
                crack: c.crack,
                block: c.block,
                length_m: c.length_m,
                chainage_m: c.chainage_m,
                widths,
                close_up_png: Some(close_up_png),
            })
        })
        .collect();
    Some(CrackMaps { cracks_csv, joints_csv: read(&dir.join("joints.csv")), overlays, figures })
}

/// The tie calibrations' residuals per image and observation type, from
/// the sensor records (survey.toml's order); `None` without any. With
/// image-to-image ties (overlapping images adjusted jointly) the table
/// gains a column `with`: the other image of an `image-image` row.
fn tie_table(survey: &Survey, run: &RunDir) -> Option<String> {
    use std::fmt::Write as _;
    let records: Vec<(&str, tunnelrecon_rundir::TieRecord)> = survey
        .images
        .iter()
        .filter_map(|im| run.load_sensor(&im.id).ok().and_then(|r| r.ties).map(|t| (im.id.as_str(), t)))
        .collect();
    let pairs = records.iter().any(|(_, t)| t.residuals.iter().any(|r| r.with.is_some()));
    let mut csv =
        String::from("image,mode,source,ties_accepted,ties_matched,tie_sigma_mm,kind,n,rms_across_mm,rms_along_mm");
    csv.push_str(if pairs { ",with\n" } else { "\n" });
    for (id, t) in &records {
        for r in &t.residuals {
            let _ = write!(
                csv,
                "{},{},{},{},{},{:.1},{},{},{:.1},{:.1}",
                crate::csv::field(id),
                t.mode,
                t.source,
                t.accepted,
                t.matched,
                t.tie_sigma_m * 1e3,
                r.kind,
                r.n,
                r.rms_across_m * 1e3,
                r.rms_along_m * 1e3
            );
            if pairs {
                let _ = write!(csv, ",{}", r.with.as_deref().map(crate::csv::field).unwrap_or_default());
            }
            csv.push('\n');
        }
    }
    (!records.is_empty()).then_some(csv)
}

/// The residual map along the tunnel of every image in DIR/ties.csv
/// (survey.toml's order): each tie at its chainage and arc, coloured by its
/// residual's length when the adjustment used it.
fn tie_figures(survey: &Survey, run: &RunDir) -> Vec<Named<String>> {
    let Some(text) = read(&run.ties_csv()) else { return Vec::new() };
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap_or("").split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name);
    let (Some(ci), Some(cc), Some(cs), Some(ca), Some(cl)) =
        (col("image"), col("chainage_m"), col("sigma_m"), col("residual_across_mm"), col("residual_along_mm"))
    else {
        return Vec::new();
    };
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    let num = |r: &[&str], j: usize| r.get(j).and_then(|v| v.parse::<f64>().ok());
    survey
        .images
        .iter()
        .filter_map(|im| {
            let ties: Vec<tunnelrecon_report::TiePoint> = rows
                .iter()
                .filter(|r| r.get(ci) == Some(&im.id.as_str()))
                .filter_map(|r| {
                    Some(tunnelrecon_report::TiePoint {
                        chainage_m: num(r, cc)?,
                        arc_m: num(r, cs)?,
                        residual_mm: num(r, ca).zip(num(r, cl)).map(|(a, b)| a.hypot(b)),
                    })
                })
                .collect();
            (!ties.is_empty()).then(|| Named {
                name: format!("ties-{}.svg", im.id),
                content: tunnelrecon_report::tie_residual_figure(&im.id, &ties, None),
            })
        })
        .collect()
}

/// Write DIR/report.html from what the run folder holds.
///
/// # Errors
/// The run folder has no profile (nothing to report), or the report cannot be written.
pub fn write(survey: &Survey, out: &Path) -> Result<PathBuf, SurveyError> {
    let run = RunDir::new(out);
    let sections_csv = read(&run.sections_csv())
        .ok_or_else(|| RunDirError::StageNotRun { stage: Stage::Profile, path: run.sections_csv() })?;
    let figs = run.figures_dir();
    let named_text = |p: &PathBuf| read(p).map(|content| Named { name: file_name(p), content });
    // unreadable or foreign files in compare/ are left out, as before the records were typed
    let compare: Vec<CompareRecord> = sorted_files(&run.compare_dir(), "block-", ".json")
        .iter()
        .filter_map(|f| tunnelrecon_rundir::read_json(f, "comparison record").ok())
        .collect();
    let ortho_previews = sorted_files(&run.ortho_dir(), "block-", "-preview.png")
        .iter()
        .filter_map(|p| std::fs::read(p).ok().map(|content| Named { name: file_name(p), content }))
        .collect();
    let mut dirs: Vec<PathBuf> = std::fs::read_dir(out.join("measure"))
        .map(|r| r.filter_map(|e| e.ok()).map(|e| e.path()).filter(|p| p.join("polylines.csv").is_file()).collect())
        .unwrap_or_default();
    dirs.sort();
    let measurements = dirs
        .iter()
        .map(|d| Measurements {
            name: file_name(d),
            polylines_csv: read(&d.join("polylines.csv")),
            squares_csv: read(&d.join("squares.csv")),
        })
        .collect();
    let mut inputs: Vec<PathBuf> = vec![survey.path.clone()];
    inputs.extend(survey.cloud_files.iter().cloned());
    inputs.extend(survey.images.iter().map(|i| i.file.clone()));
    inputs.extend(survey.images.iter().filter_map(|i| i.targets.clone()));
    // the stages the report reports on: not its own record, which a rerun
    // finds from the run before (the report must not depend on that)
    let stages = run
        .stage_records()
        .into_iter()
        .filter(|s| s.stage != Stage::Report)
        .map(|s| StageStamp { stage: s.stage.name().to_string(), settings: s.settings, tool_version: s.tool_version })
        .collect();
    let now = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.as_secs()).unwrap_or(0);
    let report = Report {
        survey_name: survey.name.clone(),
        survey_file: survey.path.display().to_string(),
        generated_unix_s: i64::try_from(now).unwrap_or(0),
        tool_version: env!("CARGO_PKG_VERSION").to_string(),
        sections_csv,
        blocks_csv: read(&run.blocks_csv()),
        section_figures: sorted_files(&figs, "section-", ".svg").iter().take(3).filter_map(named_text).collect(),
        continuity_svg: read(&figs.join("continuity.svg")),
        deviation_figures: sorted_files(&figs, "deviation-", ".svg").iter().filter_map(named_text).collect(),
        calibration_csv: read(&run.calibration_csv()),
        calibration_figures: sorted_files(&figs, "calibration-", ".svg").iter().filter_map(|f| read(f)).collect(),
        tie_table_csv: tie_table(survey, &run),
        tie_figures: tie_figures(survey, &run),
        compare,
        ortho_previews,
        cracks: crack_maps(&run),
        measurements,
        inputs: inputs
            .iter()
            .map(|p| InputFile { path: p.display().to_string(), bytes: std::fs::metadata(p).ok().map(|m| m.len()) })
            .collect(),
        stages,
        survey_toml: read(&survey.path),
    };
    let path = run.report_html();
    write_atomic(&path, render(&report).as_bytes())?;
    Ok(path)
}
