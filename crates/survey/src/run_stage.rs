//! `run`: profile -> calibrate -> reconstruct (and stitch) -> ortho ->
//! compare -> report, resumable: a stage whose outputs are newer than its inputs and
//! whose settings are unchanged is skipped (`force` redoes everything).
//! Each finished stage leaves `DIR/.stages/<stage>.json` (a
//! [`tunnelrecon_rundir::StageRecord`])
//! with a hash of the validated settings that stage reads
//! ([`stage_settings`]: not the survey.toml text, so a comment or a reordered
//! key reruns nothing) and the list of its outputs.

use crate::{calibrate_stage, profile_stage, recon_stage, Image, Survey, SurveyError};
use std::path::{Path, PathBuf};
use std::time::{Instant, SystemTime};
use tunnelrecon_rundir::{RunDir, Stage, StageRecord};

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

/// FNV-1a 64 of `s`, as 16 hex digits: a change detector, not a digest
/// against tampering.
fn fnv(s: &str) -> String {
    format!("{:016x}", s.bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| (h ^ b as u64).wrapping_mul(0x100_0000_01b3)))
}

/// The validated settings each stage depends on, serialised canonically
/// (serde_json of borrowed survey values, fields in declaration order): a
/// comment, a blank line or a reordered key in survey.toml changes none of
/// them, and a setting only reruns the stages that read it (and, through
/// their outputs' times, the stages after those).
mod settings {
    use crate::config::{Camera, CloudFormat, Image, LiningModel};
    use serde::Serialize;
    use std::collections::BTreeMap;
    use std::path::PathBuf;
    use tunnelrecon_profile::ProfileParams;

    #[derive(Serialize)]
    pub(super) struct Profile<'a> {
        pub name: &'a str,
        pub cloud_files: &'a [PathBuf],
        pub profile: &'a ProfileParams,
        /// absent for the ellipse, so that the paper's runs keep their hashes
        #[serde(skip_serializing_if = "is_ellipse")]
        pub lining: &'a LiningModel,
    }

    fn is_ellipse(m: &&LiningModel) -> bool {
        **m == LiningModel::Ellipse
    }

    /// the images' poses start from profile.json (an input by time)
    #[derive(Serialize)]
    pub(super) struct Calibrate<'a> {
        pub cameras: &'a BTreeMap<String, Camera>,
        pub images: &'a [Image],
        /// `[trajectory] file`, absent without whole-run images (today's hashes)
        #[serde(skip_serializing_if = "Option::is_none")]
        pub trajectory: Option<PathBuf>,
        /// `[calibration] mode`, absent without the key (today's hashes)
        #[serde(skip_serializing_if = "Option::is_none")]
        pub calibration_mode: Option<crate::config::CalibrationMode>,
        /// `[calibration] pair_ties`, absent without the key (today's hashes)
        #[serde(skip_serializing_if = "Option::is_none")]
        pub pair_ties: Option<bool>,
        /// `[calibration] trajectory_correction`, absent without the key (today's hashes)
        #[serde(skip_serializing_if = "Option::is_none")]
        pub trajectory_correction: Option<bool>,
    }

    #[derive(Serialize)]
    pub(super) struct Reconstruct<'a> {
        pub cameras: &'a BTreeMap<String, Camera>,
        pub images: &'a [Image],
        pub format: CloudFormat,
        pub every: u32,
        pub local_frame: bool,
        pub flatten_illumination: bool,
    }

    #[derive(Serialize)]
    pub(super) struct Ortho<'a> {
        pub cameras: &'a BTreeMap<String, Camera>,
        pub images: &'a [Image],
        pub ortho_resolution_m: f64,
        pub block_length_m: f64,
    }

    /// the `[compare]` table's M3C2 radii and core spacing, with what the
    /// reconstruction is sampled from
    #[derive(Serialize)]
    pub(super) struct Compare<'a> {
        pub cloud_files: &'a [PathBuf],
        pub cameras: &'a BTreeMap<String, Camera>,
        pub images: &'a [Image],
        pub normal_radii_m: &'a [f64],
        pub cylinder_radius_m: f64,
        pub max_depth_m: f64,
        pub registration_error_m: f64,
        pub core_spacing_m: f64,
    }

    /// the detector's thresholds on the orthos (an input by time: the
    /// ortho stage's record)
    #[derive(Serialize)]
    pub(super) struct Cracks {
        pub high: f64,
        pub low: f64,
    }

    /// the report also shows survey.toml as it was when the report was made
    /// (`survey`: its name in its folder, as the other stages name paths)
    #[derive(Serialize)]
    pub(super) struct Report<'a> {
        pub name: &'a str,
        pub survey: &'a std::path::Path,
        pub cloud_files: &'a [PathBuf],
        pub images: &'a [Image],
    }
}

/// The hash of the validated settings that `stage` (one of [`STAGES`])
/// depends on.
///
/// # Errors
/// An unknown stage, or settings that cannot be serialised (a path that is
/// not UTF-8).
pub fn stage_settings(survey: &Survey, stage: &str) -> Result<String, SurveyError> {
    let (s, o) = (survey, &survey.output);
    // paths as survey.toml names them (relative to its folder), so that the
    // folder's place or the working directory reruns nothing
    let rel = |p: &Path| p.strip_prefix(&s.dir).unwrap_or(p).to_path_buf();
    let cloud_files: Vec<PathBuf> = s.cloud_files.iter().map(|p| rel(p)).collect();
    let images: Vec<Image> = s
        .images
        .iter()
        .map(|i| Image {
            file: rel(&i.file),
            targets: i.targets.as_deref().map(rel),
            whole_run: i.whole_run.as_ref().map(|w| crate::config::WholeRun { lines: rel(&w.lines), ..w.clone() }),
            ..i.clone()
        })
        .collect();
    let trajectory = s.trajectory.as_ref().map(|t| rel(&t.file));
    let (cloud_files, images) = (&cloud_files[..], &images[..]);
    let typed = Stage::from_name(stage).ok_or_else(|| unknown_stage(stage))?;
    let json = match typed {
        Stage::Profile => serde_json::to_string(&settings::Profile {
            name: &s.name,
            cloud_files,
            profile: &s.profile,
            lining: &s.lining,
        }),
        Stage::Calibrate => serde_json::to_string(&settings::Calibrate {
            cameras: &s.cameras,
            images,
            trajectory,
            calibration_mode: s.calibration.mode,
            pair_ties: s.calibration.pair_ties,
            trajectory_correction: s.calibration.trajectory_correction,
        }),
        Stage::Reconstruct => serde_json::to_string(&settings::Reconstruct {
            cameras: &s.cameras,
            images,
            format: o.format,
            every: o.every,
            local_frame: o.local_frame,
            flatten_illumination: o.flatten_illumination,
        }),
        Stage::Ortho => serde_json::to_string(&settings::Ortho {
            cameras: &s.cameras,
            images,
            ortho_resolution_m: o.ortho_resolution_m,
            block_length_m: s.profile.block_length_m,
        }),
        Stage::Compare => {
            let m = &s.compare.m3c2;
            serde_json::to_string(&settings::Compare {
                cloud_files,
                cameras: &s.cameras,
                images,
                normal_radii_m: &m.normal_radii_m,
                cylinder_radius_m: m.cylinder_radius_m,
                max_depth_m: m.max_depth_m,
                registration_error_m: m.registration_error_m,
                core_spacing_m: s.compare.core_spacing_m,
            })
        }
        Stage::Cracks => serde_json::to_string(&settings::Cracks { high: s.cracks.high, low: s.cracks.low }),
        Stage::Report => {
            serde_json::to_string(&settings::Report { name: &s.name, survey: &rel(&s.path), cloud_files, images })
        }
        // a stage of the run folder that `run` does not have
        other => return Err(unknown_stage(other.name())),
    };
    let json = json.map_err(|source| SurveyError::StageSettings { path: s.path.clone(), stage: typed, source })?;
    Ok(fnv(&format!("{stage}\n{json}")))
}

fn unknown_stage(name: &str) -> SurveyError {
    SurveyError::UnknownStage { name: name.to_string() }
}

/// Whether a stage is up to date: its record exists with the same settings,
/// every recorded output exists, and the oldest output is newer than the newest input.
fn up_to_date(run: &RunDir, stage: Stage, settings: &str, inputs: &[PathBuf]) -> bool {
    // a missing, foreign or unreadable record reruns the stage
    let Ok(rec) = run.load_stage(stage) else { return false };
    if rec.settings != settings {
        return false;
    }
    let outputs = rec.output_paths(run);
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

fn record(run: &RunDir, stage: Stage, settings: &str, outputs: &[PathBuf]) -> Result<(), SurveyError> {
    run.save_stage(&StageRecord::new(run, stage, settings, outputs))?;
    Ok(())
}

/// The files `stage` of `run` reads, by time: a stage is up to date when its
/// oldest recorded output is newer than the newest of these (survey.toml is
/// none of them: each stage hashes the settings it reads).
///
/// # Errors
/// A stage of the run folder that `run` does not have.
pub fn stage_inputs(survey: &Survey, out: &Path, stage: Stage) -> Result<Vec<PathBuf>, SurveyError> {
    let run_dir = RunDir::new(out);
    let sensors = || survey.images.iter().map(|i| run_dir.sensor_json(&i.id));
    Ok(match stage {
        Stage::Profile => survey.cloud_files.clone(),
        Stage::Calibrate => {
            let mut v = vec![run_dir.profile_json()];
            v.extend(survey.images.iter().filter_map(|i| i.targets.clone()));
            // whole-run images: their lines tables and the trajectory
            v.extend(survey.images.iter().filter_map(|i| i.whole_run.as_ref().map(|w| w.lines.clone())));
            v.extend(survey.trajectory.iter().map(|t| t.file.clone()));
            // ties: the images matched against the cloud's intensity
            if survey.uses_ties() {
                v.extend(survey.cloud_files.iter().cloned());
                v.extend(
                    survey.images.iter().filter(|i| survey.calibration_mode(i).uses_ties()).map(|i| i.file.clone()),
                );
            }
            v
        }
        Stage::Reconstruct | Stage::Ortho => {
            let mut v: Vec<PathBuf> = sensors().collect();
            v.extend(survey.images.iter().map(|i| i.file.clone()));
            v
        }
        // the comparison samples the reconstruction from the sensors and the
        // profile (see compare_stage), against the MLS cloud
        Stage::Compare => {
            let mut v: Vec<PathBuf> = sensors().collect();
            v.push(run_dir.profile_json());
            v.extend(survey.cloud_files.iter().cloned());
            v
        }
        // the orthos, by their stage's record (written after them)
        Stage::Cracks => vec![run_dir.stage_json(Stage::Ortho)],
        // the report: after any stage's record or a measurement changed
        Stage::Report => {
            let mut v: Vec<PathBuf> =
                [Stage::Profile, Stage::Calibrate, Stage::Reconstruct, Stage::Ortho, Stage::Compare, Stage::Cracks]
                    .iter()
                    .map(|s| run_dir.stage_json(*s))
                    .collect();
            if let Ok(d) = std::fs::read_dir(out.join("measure")) {
                let mut m: Vec<PathBuf> =
                    d.filter_map(|e| e.ok()).map(|e| e.path().join("polylines.csv")).filter(|p| p.is_file()).collect();
                // read_dir's order is the file system's; the check takes the newest, so any order will do
                m.sort();
                v.extend(m);
            }
            v
        }
        other => return Err(unknown_stage(other.name())),
    })
}

/// Whether `run` would skip `stage` of `survey` in `out` (not `force`d):
/// its record holds today's settings hash, every recorded output exists and
/// the oldest is newer than the newest of [`stage_inputs`]. A distributed
/// run asks this before each stage, as `run` does.
///
/// # Errors
/// As [`stage_settings`] and [`stage_inputs`].
pub fn stage_up_to_date(survey: &Survey, out: &Path, stage: Stage) -> Result<bool, SurveyError> {
    let settings = stage_settings(survey, stage.name())?;
    let inputs = stage_inputs(survey, out, stage)?;
    Ok(up_to_date(&RunDir::new(out), stage, &settings, &inputs))
}

/// Write `stage`'s record into `out` (DIR/.stages/<stage>.json) with its
/// outputs in the order `run` lists them: what `run` does after a stage, for
/// a distributed run that wrote the stage's outputs piece by piece.
///
/// # Errors
/// As [`stage_settings`]; the record cannot be written.
pub fn record_stage(survey: &Survey, out: &Path, stage: Stage, outputs: &[PathBuf]) -> Result<PathBuf, SurveyError> {
    let settings = stage_settings(survey, stage.name())?;
    let run_dir = RunDir::new(out);
    record(&run_dir, stage, &settings, outputs)?;
    Ok(run_dir.stage_json(stage))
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
pub const STAGES: [&str; 7] = ["profile", "calibrate", "reconstruct", "ortho", "compare", "cracks", "report"];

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
    // whole-run images: their files checked, and what is not built for them refused, before
    // anything is written
    crate::trajectory_file::check_whole_run(survey)?;
    let whole_run = survey.has_whole_run_images();
    if whole_run {
        crate::recon_stage::refuse_mixed_or_local(survey, "`run`")?;
    }
    crate::output::remove_stale_temps(out);
    let run_dir = RunDir::new(out);
    let mut reports = Vec::new();
    let mut step =
        |stage: &'static str, f: &mut dyn FnMut() -> Result<Vec<PathBuf>, SurveyError>| -> Result<(), SurveyError> {
            let settings = stage_settings(survey, stage)?;
            let Some(typed) = Stage::from_name(stage) else { return Err(unknown_stage(stage)) };
            let inputs = stage_inputs(survey, out, typed)?;
            if !force && up_to_date(&run_dir, typed, &settings, &inputs) {
                reports.push(StageReport { stage, skipped: true, seconds: 0.0 });
                return Ok(());
            }
            progress(RunProgress { stage, item: "", done: 0, total: 0 });
            let t = Instant::now();
            let outputs = f()?;
            record(&run_dir, typed, &settings, &outputs)?;
            reports.push(StageReport { stage, skipped: false, seconds: t.elapsed().as_secs_f64() });
            Ok(())
        };
    step("profile", &mut || {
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
    step("calibrate", &mut || {
        calibrate_stage::run(survey, out, None, false, &|_| {})?;
        let mut o: Vec<PathBuf> =
            survey.images.iter().map(|i| out.join("sensors").join(format!("{}.json", i.id))).collect();
        o.push(out.join("calibration.csv"));
        if survey.uses_ties() {
            o.push(RunDir::new(out).ties_csv());
            // the overlapping images' ties, when there were any
            let pairs = RunDir::new(out).ties_pairs_csv();
            if pairs.is_file() {
                o.push(pairs);
            }
        }
        Ok(o)
    })?;
    let clouds_off = survey.output.format == crate::config::CloudFormat::None;
    if !clouds_off {
        step("reconstruct", &mut || {
            let s = recon_stage::reconstruct(survey, out, None, None, &|id, done, total| {
                progress(RunProgress { stage: "reconstruct", item: id, done, total })
            })?;
            let mut o: Vec<PathBuf> = s.images.iter().map(|x| x.1.clone()).collect();
            o.extend(s.blocks.iter().map(|b| b.1.clone()));
            Ok(o)
        })?;
    }
    // every lining model has its developed orthophoto (the measured and design
    // models' on the lofted lining, recon::ortho_lofted; whole-run images' on the
    // lining swept along the centre line, recon::ortho_swept)
    step("ortho", &mut || {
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
    step("compare", &mut || {
        crate::compare_stage::run(survey, out, &|k| {
            progress(RunProgress { stage: "compare", item: &format!("block {k}"), done: 0, total: 0 })
        })
    })?;
    if survey.cracks.enabled {
        step("cracks", &mut || {
            let params = crate::cracks_stage::CracksParams::of_survey(survey);
            let s = crate::cracks_stage::run(out, None, &RunDir::new(out).cracks_dir(), &params, &|b, done, total| {
                progress(RunProgress {
                    stage: "cracks",
                    item: &format!("block {b}"),
                    done: done as u64,
                    total: total as u64,
                })
            })?;
            Ok(s.files)
        })?;
    }
    step("report", &mut || Ok(vec![crate::report_stage::write(survey, out)?]))?;
    if clouds_off {
        // [output] format = "none": nothing to reconstruct
        reports.insert(2, StageReport { stage: "reconstruct", skipped: true, seconds: 0.0 });
    }
    if !survey.cracks.enabled {
        // `[cracks] enabled` not set: an optional stage
        let at = reports.len() - 1;
        reports.insert(at, StageReport { stage: "cracks", skipped: true, seconds: 0.0 });
    }
    Ok(reports)
}

#[cfg(test)]
mod tests {
    use super::*;

    const SURVEY: &str = r#"name = "t"
block_length_m = 20.0

[cloud]
files = ["mls/a.laz"]

[profile]
slice_width_m = 0.1
sections_per_block = 6

[cameras.cam01]
pixels = 2048
pixel_pitch_um = 21.0
focal_length_mm = 35.0

[[images]]
id = "a"
file = "images/a.tif"
camera = "cam01"
block = 0
line_step_m = 0.002

[output]
format = "laz"
ortho_resolution_m = 0.001
"#;

    /// Every stage's settings hash for `text` (a survey in a folder of its own).
    fn hashes(name: &str, text: &str) -> Vec<String> {
        let dir = std::env::temp_dir().join(format!("tr-stage-settings-{}-{name}", std::process::id()));
        std::fs::create_dir_all(dir.join("mls")).unwrap();
        std::fs::write(dir.join("mls/a.laz"), b"").unwrap();
        let s = Survey::parse(&dir.join("survey.toml"), text).unwrap();
        let h = STAGES.iter().map(|st| stage_settings(&s, st).unwrap()).collect();
        let _ = std::fs::remove_dir_all(&dir);
        h
    }

    /// Which stages' hashes differ from the base survey's (in the same folder).
    fn changed(name: &str, text: &str) -> Vec<&'static str> {
        let (a, b) = (hashes(name, SURVEY), hashes(name, text));
        STAGES.iter().zip(a.iter().zip(&b)).filter(|(_, (x, y))| x != y).map(|(s, _)| *s).collect()
    }

    #[test]
    fn comments_blank_lines_and_key_order_change_no_hash() {
        let edited = SURVEY
            .replace(
                "name = \"t\"\nblock_length_m = 20.0\n",
                "# a comment\nblock_length_m = 20.0 # metres\n\nname = \"t\"\n",
            )
            .replace("slice_width_m = 0.1\nsections_per_block = 6\n", "sections_per_block = 6\nslice_width_m = 0.10\n");
        assert_ne!(edited, SURVEY);
        assert_eq!(changed("comments", &edited), Vec::<&str>::new());
        // the same survey in another folder: paths are hashed as written,
        // the report's survey.toml by its name in its folder too
        let (here, there) = (hashes("here", SURVEY), hashes("there", SURVEY));
        assert_eq!(here, there);
    }

    #[test]
    fn a_setting_changes_the_hashes_of_the_stages_that_read_it() {
        let image = SURVEY.replace("line_step_m = 0.002", "line_step_m = 0.0021");
        assert_eq!(changed("image", &image), ["calibrate", "reconstruct", "ortho", "compare", "report"]);
        let camera = SURVEY.replace("focal_length_mm = 35.0", "focal_length_mm = 35.5");
        assert_eq!(changed("camera", &camera), ["calibrate", "reconstruct", "ortho", "compare"]);
        let profile = SURVEY.replace("slice_width_m = 0.1", "slice_width_m = 0.12");
        assert_eq!(changed("profile", &profile), ["profile"]);
        let block = SURVEY.replace("block_length_m = 20.0", "block_length_m = 25.0");
        assert_eq!(changed("block", &block), ["profile", "ortho"]);
        let ortho = SURVEY.replace("ortho_resolution_m = 0.001", "ortho_resolution_m = 0.002");
        assert_eq!(changed("ortho", &ortho), ["ortho"]);
        let format = SURVEY.replace("format = \"laz\"", "format = \"las\"");
        assert_eq!(changed("format", &format), ["reconstruct"]);
        let name = SURVEY.replace("name = \"t\"", "name = \"u\"");
        assert_eq!(changed("name", &name), ["profile", "report"]);
        let compare = format!("{SURVEY}\n[compare]\ncylinder_radius_m = 0.06\n");
        assert_eq!(changed("compare", &compare), ["compare"]);
        let spacing = format!("{SURVEY}\n[compare]\ncore_spacing_m = 0.2\n");
        assert_eq!(changed("spacing", &spacing), ["compare"]);
        let cracks = format!("{SURVEY}\n[cracks]\nhigh = 0.1\n");
        assert_eq!(changed("cracks", &cracks), ["cracks"]);
        // switching the stage on changes no hash: it only runs
        let on = format!("{SURVEY}\n[cracks]\nenabled = true\n");
        assert_eq!(changed("cracks-on", &on), Vec::<&str>::new());
    }

    #[test]
    fn a_stage_the_settings_stop_names_the_stage_and_the_key() {
        let d = std::env::temp_dir().join(format!("tr-stage-needs-{}", std::process::id()));
        std::fs::create_dir_all(d.join("mls")).unwrap();
        std::fs::write(d.join("mls/a.laz"), b"").unwrap();
        let s =
            Survey::parse(&d.join("survey.toml"), &SURVEY.replace("format = \"laz\"", "format = \"none\"")).unwrap();
        let e = recon_stage::reconstruct(&s, &d.join("run"), None, None, &|_, _, _| {}).unwrap_err();
        assert!(
            matches!(&e, SurveyError::StageNeeds { stage: Stage::Reconstruct, key, .. } if key == "output.format"),
            "{e:?}"
        );
        let m = e.to_string();
        assert!(
            m.contains("survey.toml: `output.format`: \"none\"") && m.contains("the reconstruct stage needs"),
            "{m}"
        );
        assert!(!d.join("run").exists(), "nothing written");
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn the_stages_of_run_are_the_run_folders_stages_in_order() {
        assert_eq!(STAGES.to_vec(), Stage::ALL.iter().map(|s| s.name()).collect::<Vec<_>>());
    }

    #[test]
    fn a_stage_record_round_trips_and_an_unknown_stage_is_an_error() {
        let dir = std::env::temp_dir().join(format!("tr-stage-record-{}", std::process::id()));
        let run = RunDir::new(&dir);
        let outputs = [dir.join("profile.json"), dir.join("sections.csv")];
        record(&run, Stage::Profile, "00ff", &outputs).unwrap();
        let rec = run.load_stage(Stage::Profile).unwrap();
        assert_eq!(rec.stage, Stage::Profile);
        assert_eq!(rec.settings, "00ff");
        assert_eq!(rec.outputs, ["profile.json", "sections.csv"]);
        assert_eq!(rec.tool_version, env!("CARGO_PKG_VERSION"));
        assert_eq!(rec.output_paths(&run), outputs);
        assert!(run.load_stage(Stage::Calibrate).is_err());
        let _ = std::fs::remove_dir_all(&dir);
        let d = std::env::temp_dir().join(format!("tr-stage-unknown-{}", std::process::id()));
        std::fs::create_dir_all(d.join("mls")).unwrap();
        std::fs::write(d.join("mls/a.laz"), b"").unwrap();
        let s = Survey::parse(&d.join("survey.toml"), SURVEY).unwrap();
        let e = stage_settings(&s, "stitch").unwrap_err();
        assert!(matches!(&e, SurveyError::UnknownStage { name } if name == "stitch"), "{e:?}");
        assert!(e.to_string().contains("unknown stage \"stitch\""), "{e}");
        let _ = std::fs::remove_dir_all(&d);
    }
}
