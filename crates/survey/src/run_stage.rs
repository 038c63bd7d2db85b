//! `run`: profile -> calibrate -> reconstruct (and stitch) -> ortho ->
//! compare -> report, resumable: a stage whose outputs are newer than its inputs and
//! whose settings are unchanged is skipped (`force` redoes everything).
//! Each finished stage leaves `DIR/.stages/<stage>.json` with a hash of its
//! settings and the list of its outputs.

use crate::output::write_atomic;
use crate::{calibrate_stage, profile_stage, recon_stage, Survey, SurveyError};
use serde_json::json;
use std::path::{Path, PathBuf};
use std::time::{Instant, SystemTime};

/// What happened to one stage.
#[derive(Debug, Clone)]
pub struct StageReport {
    /// stage name
    pub stage: &'static str,
    /// skipped because up to date
    pub skipped: bool,
    /// wall time (s)
    pub seconds: f64,
}

fn mtime(p: &Path) -> Option<SystemTime> {
    std::fs::metadata(p).and_then(|m| m.modified()).ok()
}

fn fnv(s: &str) -> String {
    format!("{:016x}", s.bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| (h ^ b as u64).wrapping_mul(0x100_0000_01b3)))
}

/// Whether a stage is up to date: its record exists with the same settings,
/// every recorded output exists, and the oldest output is newer than the newest input.
fn up_to_date(out: &Path, stage: &str, settings: &str, inputs: &[PathBuf]) -> bool {
    let rec = out.join(".stages").join(format!("{stage}.json"));
    let Ok(text) = std::fs::read_to_string(&rec) else { return false };
    let Ok(j) = serde_json::from_str::<serde_json::Value>(&text) else { return false };
    if j["settings"].as_str() != Some(&fnv(settings)) {
        return false;
    }
    let outputs: Vec<PathBuf> =
        j["outputs"].as_array().into_iter().flatten().filter_map(|v| v.as_str()).map(|s| out.join(s)).collect();
    if outputs.is_empty() {
        return false;
    }
    let Some(oldest_out) =
        outputs.iter().map(|p| mtime(p)).collect::<Option<Vec<_>>>().and_then(|v| v.into_iter().min())
    else {
        return false;
    };
    let newest_in = inputs.iter().filter_map(|p| mtime(p)).max();
    newest_in.is_none_or(|t| t <= oldest_out)
}

fn record(out: &Path, stage: &str, settings: &str, outputs: &[PathBuf]) -> Result<(), SurveyError> {
    let rel: Vec<String> =
        outputs.iter().filter_map(|p| p.strip_prefix(out).ok()).map(|p| p.to_string_lossy().into_owned()).collect();
    let j =
        json!({"stage": stage, "settings": fnv(settings), "outputs": rel, "tool_version": env!("CARGO_PKG_VERSION")});
    write_atomic(
        &out.join(".stages").join(format!("{stage}.json")),
        serde_json::to_string_pretty(&j).expect("json").as_bytes(),
    )
}

/// What `run` is doing, for one progress display across the stages.
#[derive(Debug, Clone)]
pub struct RunProgress<'a> {
    /// the stage, one of [`STAGES`]
    pub stage: &'static str,
    /// what inside the stage (an image id, a block), may be empty
    pub item: &'a str,
    /// work done in the stage
    pub done: u64,
    /// the stage's work, 0 when unknown
    pub total: u64,
}

/// The stages of `run`, in order.
pub const STAGES: [&str; 6] = ["profile", "calibrate", "reconstruct", "ortho", "compare", "report"];

/// Run every stage that is not up to date.
///
/// # Errors
/// The first stage that fails.
pub fn run(
    survey: &Survey,
    out: &Path,
    force: bool,
    progress: &(dyn Fn(RunProgress) + Sync),
) -> Result<Vec<StageReport>, SurveyError> {
    let text = std::fs::read_to_string(&survey.path).unwrap_or_default();
    crate::output::remove_stale_temps(out);
    let mut reports = Vec::new();
    let mut step = |stage: &'static str,
                    inputs: Vec<PathBuf>,
                    f: &mut dyn FnMut() -> Result<Vec<PathBuf>, SurveyError>|
     -> Result<(), SurveyError> {
        let settings = format!("{stage}\n{text}");
        if !force && up_to_date(out, stage, &settings, &inputs) {
            reports.push(StageReport { stage, skipped: true, seconds: 0.0 });
            return Ok(());
        }
        progress(RunProgress { stage, item: "", done: 0, total: 0 });
        let t = Instant::now();
        let outputs = f()?;
        record(out, stage, &settings, &outputs)?;
        reports.push(StageReport { stage, skipped: false, seconds: t.elapsed().as_secs_f64() });
        Ok(())
    };
    let mut inputs: Vec<PathBuf> = survey.cloud_files.clone();
    inputs.push(survey.path.clone());
    step("profile", inputs.clone(), &mut || {
        profile_stage::run(survey, out, None, &|p| {
            if let tunnelrecon_profile::Progress::Reading { points, total, .. } = p {
                progress(RunProgress {
                    stage: "profile",
                    item: "reading the cloud",
                    done: points,
                    total: total.unwrap_or(0),
                });
            }
        })?;
        Ok(vec![out.join("profile.json"), out.join("sections.csv"), out.join("blocks.csv")])
    })?;
    let mut cal_in = vec![out.join("profile.json"), survey.path.clone()];
    cal_in.extend(survey.images.iter().filter_map(|i| i.targets.clone()));
    step("calibrate", cal_in, &mut || {
        calibrate_stage::run(survey, out, None, false, &|_| {})?;
        let mut o: Vec<PathBuf> =
            survey.images.iter().map(|i| out.join("sensors").join(format!("{}.json", i.id))).collect();
        o.push(out.join("calibration.csv"));
        Ok(o)
    })?;
    let mut img_in: Vec<PathBuf> =
        survey.images.iter().map(|i| out.join("sensors").join(format!("{}.json", i.id))).collect();
    img_in.extend(survey.images.iter().map(|i| i.file.clone()));
    let clouds_off = survey.output.format == crate::config::CloudFormat::None;
    if !clouds_off {
        step("reconstruct", img_in.clone(), &mut || {
            let s = recon_stage::reconstruct(survey, out, None, None, &|id, done, total| {
                progress(RunProgress { stage: "reconstruct", item: id, done, total })
            })?;
            let mut o: Vec<PathBuf> = s.images.iter().map(|x| x.1.clone()).collect();
            o.extend(s.blocks.iter().map(|b| b.1.clone()));
            Ok(o)
        })?;
    }
    step("ortho", img_in, &mut || {
        let r = recon_stage::ortho(survey, out, None, &|b, done, total| {
            progress(RunProgress {
                stage: "ortho",
                item: &format!("block {b}"),
                done: done as u64,
                total: total as u64,
            })
        })?;
        Ok(r.iter().flat_map(|o| [o.path.clone(), o.path.with_extension("json")]).collect())
    })?;
    // the comparison samples the reconstruction from the sensors and the
    // profile (see compare_stage), against the MLS cloud
    let mut cmp_in: Vec<PathBuf> =
        survey.images.iter().map(|i| out.join("sensors").join(format!("{}.json", i.id))).collect();
    cmp_in.push(out.join("profile.json"));
    cmp_in.extend(survey.cloud_files.iter().cloned());
    step("compare", cmp_in, &mut || {
        crate::compare_stage::run(survey, out, &|k| {
            progress(RunProgress { stage: "compare", item: &format!("block {k}"), done: 0, total: 0 })
        })
    })?;
    // the report: after any stage's record or a measurement changed
    let mut rep_in: Vec<PathBuf> = ["profile", "calibrate", "reconstruct", "ortho", "compare"]
        .iter()
        .map(|s| out.join(".stages").join(format!("{s}.json")))
        .collect();
    rep_in.push(survey.path.clone());
    if let Ok(d) = std::fs::read_dir(out.join("measure")) {
        rep_in.extend(d.filter_map(|e| e.ok()).map(|e| e.path().join("polylines.csv")).filter(|p| p.is_file()));
    }
    step("report", rep_in, &mut || Ok(vec![crate::report_stage::write(survey, out)?]))?;
    if clouds_off {
        // [output] format = "none": nothing to reconstruct
        reports.insert(2, StageReport { stage: "reconstruct", skipped: true, seconds: 0.0 });
    }
    Ok(reports)
}
