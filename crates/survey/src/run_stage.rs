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
use tunnelrecon_cloud::read_all;
use tunnelrecon_compare::c2c::{c2c, C2cParams};
use tunnelrecon_compare::m3c2::{m3c2, subsample, Aggregate, M3c2Params, Orientation};
use tunnelrecon_compare::summary::summarize;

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
    // profile (see compare_blocks), against the MLS cloud
    let mut cmp_in: Vec<PathBuf> =
        survey.images.iter().map(|i| out.join("sensors").join(format!("{}.json", i.id))).collect();
    cmp_in.push(out.join("profile.json"));
    cmp_in.extend(survey.cloud_files.iter().cloned());
    step("compare", cmp_in, &mut || compare_blocks(survey, out, progress))?;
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

/// Each block's stitched cloud against the MLS cloud cropped to the block:
/// C2C (the paper's Fig. 11) and M3C2 with normals toward the block axis
/// (Fig. 12), into DIR/compare/block-<k>.json.
fn compare_blocks(
    survey: &Survey,
    out: &Path,
    progress: &(dyn Fn(RunProgress) + Sync),
) -> Result<Vec<PathBuf>, SurveyError> {
    let blocks = crate::rundir::load_blocks(out)?;
    let mut mls = Vec::new();
    for f in &survey.cloud_files {
        mls.extend(read_all(f)?.to_rows());
    }
    let mut outputs = Vec::new();
    let mut with_images: Vec<usize> = survey.images.iter().map(|i| i.block).collect();
    with_images.sort_unstable();
    with_images.dedup();
    for k in with_images {
        let Some(g) = blocks.iter().find(|b| b.block == k) else { continue };
        // the stitched reconstruction at ~1 cm for C2C (the MLS spacing is
        // ~2 cm): sampled from the calibrated sensors, the same points as
        // the block cloud's, without decoding ~10^9 points of it
        progress(RunProgress { stage: "compare", item: &format!("block {k}"), done: 0, total: 0 });
        let compared = crate::recon_stage::block_sample(survey, out, k, 0.01)?;
        // the reconstruction's chainage range, and the MLS cloud cropped to it
        let (c0, c1) = compared
            .iter()
            .map(|p| g.frame.chainage(*p))
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), c| (l.min(c), h.max(c)));
        let reference: Vec<[f64; 3]> =
            mls.iter().copied().filter(|p| (c0..=c1).contains(&g.frame.chainage(*p))).collect();
        let d = c2c(&reference, &compared, &C2cParams::default()).map_err(|e| SurveyError::Value {
            path: out.join("compare"),
            key: "compare".into(),
            message: e.to_string(),
        })?;
        // core points on the reconstructed lining, every 10 cm (the MLS
        // cloud also holds road and clutter, where the images see nothing)
        let core = subsample(&compared, 0.1);
        let p = M3c2Params {
            normal_radii_m: vec![0.1],
            cylinder_radius_m: 0.05,
            max_depth_m: 0.3,
            registration_error_m: 0.0,
            orientation: Orientation::TowardAxis { point: g.frame.origin_world, direction: g.frame.axis },
            aggregate: Aggregate::MeanStd,
        };
        let m = m3c2(&reference, &compared, &core, &p).map_err(|e| SurveyError::Value {
            path: out.join("compare"),
            key: "compare".into(),
            message: e.to_string(),
        })?;
        let md: Vec<f64> = m.iter().map(|x| x.distance_m).collect();
        let j = json!({
            "block": k, "reference_points": reference.len(), "compared_points": compared.len(), "compared_sampling": "the stitched reconstruction from the calibrated sensors, every n-th pixel and scan line (~1 cm)", "chainage_from_m": c0, "chainage_to_m": c1,
            "c2c": {"params": {"local_model": "nearest point", "compared_subsample_m": 0.01}, "summary": summarize(&d, 60)},
            "m3c2": {"params": {"normal_radius_m": 0.1, "cylinder_radius_m": 0.05, "max_depth_m": 0.3, "core_points": "the reconstruction subsampled every 0.1 m", "core_spacing_m": 0.1, "orientation": "toward the block axis"},
                "significant": m.iter().filter(|x| x.significant).count(), "summary": summarize(&md, 60)},
        });
        let f = out.join("compare").join(format!("block-{k:02}.json"));
        write_atomic(&f, serde_json::to_string_pretty(&j).expect("json").as_bytes())?;
        outputs.push(f);
    }
    Ok(outputs)
}
