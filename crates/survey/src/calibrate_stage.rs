//! The `calibrate` stage: DIR/sensors/<image>.json, DIR/calibration.csv and
//! one figure per image, from each image's targets and the block profile.

use crate::config::{AngleModel as CfgModel, PixelDirection};
use crate::output::{ensure_dir, write_atomic};
use crate::rundir::{load_blocks, load_failed_blocks, BlockGeometry};
use crate::targets::read_targets;
use crate::{Camera, Image, Survey, SurveyError};
use std::fmt::Write as _;
use std::path::Path;
use tunnelrecon_camera::ga::{ga_calibrate, GaParams};
use tunnelrecon_camera::model::pixel_on_profile;
use tunnelrecon_camera::{
    calibrate, calibrate_on_sections, AngleModel, CalibrationParams, CalibrationResult, Direction, Intrinsics, Target,
    TargetRole,
};
use tunnelrecon_geometry::lining::LiningSurface;
use tunnelrecon_geometry::{Profile, ProfileModel};
use tunnelrecon_raster::{tiff_info, TiffInfo};
use tunnelrecon_rundir::{GaRecord, RunDir, RunDirError, SensorRecord, SensorResidual};

/// The camera model of a survey camera.
pub fn intrinsics(c: &Camera) -> Intrinsics {
    let direction = match c.pixel_direction {
        PixelDirection::Ccw => Direction::Ccw,
        PixelDirection::Cw => Direction::Cw,
    };
    let base = Intrinsics {
        pixels: c.pixels,
        pixel_pitch_um: c.pixel_pitch_um,
        focal_length_mm: c.focal_length_mm,
        principal_point_px: c.principal_point_px,
        k1: c.k1,
        k2: c.k2,
        direction,
        model: AngleModel::Pinhole,
    };
    match c.angle_model {
        CfgModel::Pinhole => base,
        CfgModel::Linear => match c.view_angle_deg {
            Some(v) => Intrinsics { model: AngleModel::Linear { view_rad: v.to_radians() }, ..base },
            None => base.linearized(),
        },
    }
}

/// The image's size and depth, checked against its camera (height = pixels, width = lines).
///
/// # Errors
/// Unreadable or unsupported TIFF, a height that is not the camera's pixel count, a wrong bit depth.
pub fn image_size(survey: &Survey, im: &Image) -> Result<TiffInfo, SurveyError> {
    let cam = &survey.cameras[&im.camera];
    if !im.file.is_file() {
        let k = survey.images.iter().position(|i| i.id == im.id).unwrap_or(0);
        return Err(SurveyError::NoSuchFile {
            path: survey.path.clone(),
            key: format!("images[{k}].file"),
            what: format!("image {}", im.id),
            file: im.file.clone(),
        });
    }
    let info = tiff_info(&im.file)?;
    if info.height != cam.pixels {
        return Err(SurveyError::ImageMismatch {
            image: im.file.clone(),
            key: format!("cameras.{}.pixels", cam.name),
            found: format!("the image is {} pixels high", info.height),
            expected: format!(
                "{} pixels, camera {}'s (an image is `lines` wide and `pixels` high)",
                cam.pixels, cam.name
            ),
        });
    }
    if let Some(b) = cam.bit_depth {
        if b != info.bits {
            return Err(SurveyError::ImageMismatch {
                image: im.file.clone(),
                key: format!("cameras.{}.bit_depth", cam.name),
                found: format!("the image has {} bits per sample, the camera says {b}", info.bits),
                expected: format!("images of {b} bits for this camera, or bit_depth = {}", info.bits),
            });
        }
    }
    Ok(info)
}

/// Calibrate every image (or one) of the survey into `out_dir`.
///
/// # Errors
/// A missing profile stage, images, targets, or calibrations that fail, each named.
pub fn run(
    survey: &Survey,
    out_dir: &Path,
    only_image: Option<&str>,
    compare_ga: bool,
    progress: &dyn Fn(&str),
) -> Result<Vec<(String, CalibrationResult)>, SurveyError> {
    let results = calibrate_images(survey, out_dir, only_image, compare_ga, progress)?;
    write_calibration_csv(survey, out_dir)?;
    Ok(results)
}

/// [`run`] without DIR/calibration.csv: the sensor records and figures of
/// every image (or one), for a distributed run whose tasks calibrate one
/// image each and whose last writes the CSV ([`write_calibration_csv`]).
///
/// # Errors
/// As [`run`].
pub fn calibrate_images(
    survey: &Survey,
    out_dir: &Path,
    only_image: Option<&str>,
    compare_ga: bool,
    progress: &dyn Fn(&str),
) -> Result<Vec<(String, CalibrationResult)>, SurveyError> {
    let blocks = load_blocks(out_dir)?;
    let failed_blocks = load_failed_blocks(out_dir)?;
    let images: Vec<&Image> = match only_image {
        Some(id) => vec![survey.images.iter().find(|i| i.id == id).ok_or_else(|| SurveyError::NotInSurvey {
            path: survey.path.clone(),
            key: "--image".into(),
            what: "image",
            id: id.to_string(),
            known: survey.images.iter().map(|i| i.id.clone()).collect(),
        })?],
        None => survey.images.iter().collect(),
    };
    // every image calibrated before anything is written: a bad image or
    // targets file leaves the folder as it was
    crate::trajectory_file::check_whole_run(survey)?;
    let mut done = Vec::new();
    // the cloud's intensity on the lining, built once for the images calibrated by ties
    let mut tie_cloud = None;
    let mut tied = Vec::new();
    for im in &images {
        let im = *im;
        progress(&im.id);
        let Some(block) = im.block else {
            let Some(w) = &im.whole_run else { continue };
            if survey.calibration_mode(im).uses_ties() {
                let cloud = match tie_cloud.take() {
                    Some(c) => c,
                    None => crate::ties_stage::TieCloud::build(survey, out_dir, progress)?,
                };
                tied.push(crate::ties_stage::calibrate_by_ties(survey, im, w, &blocks, &cloud)?);
                tie_cloud = Some(cloud);
                done.push(Done::Tied);
                continue;
            }
            let (record, r) = crate::calibrate_mount_stage::calibrate_whole_run(survey, im, w, &blocks)?;
            done.push(Done::WholeRun(Box::new(record), r));
            continue;
        };
        let geom = blocks.iter().find(|b| b.block == block).ok_or_else(|| {
            let key = format!("images.{}.block", im.id);
            match failed_blocks.iter().find(|(b, _)| *b == block) {
                Some((block, reason)) => SurveyError::BlockNotFitted {
                    path: survey.path.clone(),
                    key,
                    block: *block,
                    reason: reason.clone(),
                },
                None => {
                    SurveyError::BlockNotInProfile { path: survey.path.clone(), key, block, n_blocks: blocks.len() }
                }
            }
        })?;
        let (r, targets) = calibrate_image(survey, im, geom, &RunDir::new(out_dir).profile_json())?;
        let ga = compare_ga.then(|| {
            let t = std::time::Instant::now();
            let e = geom.centred();
            let (pose, g) = ga_calibrate(&e, &r.camera, &targets, ga_search_box(&e), &GaParams::default());
            GaRecord {
                method: "the paper's genetic algorithm (population 800, 200 generations), same model and fitness"
                    .into(),
                x_s_m: pose.x_s_m,
                y_s_m: pose.y_s_m,
                theta_deg: pose.theta_rad.to_degrees(),
                rmse_m: g.f,
                evaluations: g.evaluations,
                time_ms: t.elapsed().as_secs_f64() * 1e3,
            }
        });
        done.push(Done::Block(im, block, geom, r, ga));
    }
    // the images calibrated by ties whose linings overlap: matched to each
    // other and adjusted jointly (the whole stage only: `--image` calibrates
    // the one image by its own ties)
    let mut ties = Vec::new();
    let mut finished = Vec::new();
    let mut pair_csv = None;
    let mut correction = None;
    let run = RunDir::new(out_dir);
    if let Some(cloud) = &tie_cloud {
        let mut paired = if only_image.is_none() {
            let p = crate::pairs_stage::tie_pairs(survey, &mut tied, cloud, progress)?;
            pair_csv = Some(p.csv);
            p.joint
        } else {
            // the one image: its own ties; say so when the whole stage would
            // have adjusted it with other images tied by ties
            let others = survey
                .images
                .iter()
                .filter(|i| i.whole_run.is_some() && survey.calibration_mode(i).uses_ties())
                .filter(|i| Some(i.id.as_str()) != only_image)
                .count();
            if others > 0 && survey.calibration.uses_pair_ties() {
                for p in &mut tied {
                    p.cal.warnings.push(format!(
                        "image {}: calibrated by its own image-to-cloud ties only (--image): the image-to-image ties with the {others} other image(s) calibrated by ties are adjusted by the whole calibrate stage (without --image)",
                        p.im.id
                    ));
                }
            }
            (0..tied.len()).map(|_| None).collect()
        };
        if survey.calibration.corrects_trajectory() {
            if only_image.is_none() {
                let pairs = pair_csv.as_deref().unwrap_or(&[]);
                correction =
                    crate::correction_stage::correct_trajectory(survey, &mut tied, &mut paired, pairs, cloud, progress);
            } else {
                for p in &mut tied {
                    p.cal.warnings.push(format!(
                        "image {}: calibrated on the uncorrected trajectory (--image): the trajectory's correction ([calibration] trajectory_correction) is estimated by the whole calibrate stage (without --image)",
                        p.im.id
                    ));
                }
            }
        }
        // the sensor files of the images on the corrected trajectory name it
        let correction_file = out_dir
            .canonicalize()
            .unwrap_or_else(|_| out_dir.to_path_buf())
            .join(run.trajectory_correction_json().file_name().unwrap_or_default());
        for (p, joint) in tied.into_iter().zip(paired) {
            let mut c = crate::ties_stage::finish(survey, &blocks, cloud, p, joint)?;
            if let (Some(rec), Some(m)) = (&correction, c.record.mount.as_mut()) {
                if rec.images.contains(&c.record.image) {
                    m.trajectory_correction = Some(correction_file.clone());
                    c.record.schema_version = tunnelrecon_rundir::SENSOR_CORRECTED_SCHEMA_VERSION;
                }
            }
            ties.push((c.record.image.clone(), c.ties));
            finished.push((c.record, c.result));
        }
    }
    // in the order they were prepared, which is `done`'s
    let mut finished = finished.into_iter();
    // the correction before the sensor files that name it; a stale one
    // removed by the whole stage without it
    match &correction {
        Some(rec) => {
            run.save_trajectory_correction(rec)?;
        }
        None if only_image.is_none() => remove_stale(&run.trajectory_correction_json())?,
        None => {}
    }
    ensure_dir(&run.sensors_dir())?;
    let mut results = Vec::new();
    for d in done {
        let (record, r) = match d {
            Done::Block(im, block, geom, r, ga) => {
                write_sensor(&run, im, block, geom, &r, ga)?;
                results.push((im.id.clone(), r));
                continue;
            }
            Done::WholeRun(record, r) => (*record, r),
            Done::Tied => {
                let Some(f) = finished.next() else { continue };
                f
            }
        };
        run.save_sensor(&record)?;
        results.push((record.image.clone(), r));
    }
    if !ties.is_empty() {
        write_ties(&run, survey, &ties, only_image.is_some())?;
    }
    // DIR/ties-pairs.csv: written when overlapping images were tied, removed
    // when the whole stage found none (no stale pairs of an earlier run)
    match pair_csv {
        Some(p) if !p.is_empty() => {
            write_atomic(&run.ties_pairs_csv(), tunnelrecon_ties::write_pair_ties_csv(&p).as_bytes())?
        }
        Some(_) => remove_stale(&run.ties_pairs_csv())?,
        None => {}
    }
    Ok(results)
}

/// DIR/ties.csv (`tunnelrecon_ties::write_ties_csv`): the ties of the
/// images calibrated now; with `keep_others` (`--image`) the rows of the
/// survey's other images already in the file kept, in survey.toml's order.
fn write_ties(
    run: &RunDir,
    survey: &Survey,
    ties: &[(String, Vec<tunnelrecon_ties::Tie>)],
    keep_others: bool,
) -> Result<(), SurveyError> {
    let mut csv = tunnelrecon_ties::write_ties_csv(ties);
    if keep_others {
        if let Ok(old) = std::fs::read_to_string(run.ties_csv()) {
            let new = csv.split_off(csv.find('\n').map_or(csv.len(), |n| n + 1));
            for im in &survey.images {
                match ties.iter().find(|(id, _)| *id == im.id) {
                    Some(_) => csv.extend(
                        new.lines().filter(|l| l.starts_with(&format!("{},", im.id))).map(|l| format!("{l}\n")),
                    ),
                    None => csv.extend(
                        old.lines().skip(1).filter(|l| l.starts_with(&format!("{},", im.id))).map(|l| format!("{l}\n")),
                    ),
                }
            }
        }
    }
    write_atomic(&run.ties_csv(), csv.as_bytes())?;
    Ok(())
}

/// An image calibrated, not yet written.
enum Done<'a> {
    /// an image of one block
    Block(&'a Image, usize, &'a BlockGeometry, CalibrationResult, Option<GaRecord>),
    /// a whole-run image: its record and its line-0 summary
    WholeRun(Box<SensorRecord>, CalibrationResult),
    /// a whole-run image calibrated by ties, its record built once its
    /// overlapping neighbours are tied (the next of the finished records)
    Tied,
}

/// Remove `path` if it is there.
fn remove_stale(path: &Path) -> Result<(), SurveyError> {
    match std::fs::remove_file(path) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
            Err(SurveyError::Write { path: path.to_path_buf(), source: e })
        }
        _ => Ok(()),
    }
}

/// Write DIR/calibration.csv from the sensor records of every image of the
/// survey calibrated so far into `out_dir` (in survey.toml's order), as the
/// calibrate stage does after its images: a distributed run calibrates its
/// images one by one and writes it once at the end (the same bytes).
///
/// # Errors
/// A sensor record that cannot be read (other than missing), writing.
pub fn write_calibration_csv(survey: &Survey, out_dir: &Path) -> Result<std::path::PathBuf, SurveyError> {
    let run = RunDir::new(out_dir);
    // whole-run images add their mountings' columns (a survey of blocks keeps today's table)
    let mounts = survey.has_whole_run_images();
    let mut csv =
        String::from("image,camera,block,n_targets,x_s_m,y_s_m,beta0_deg,rmse_m,check_rmse_m,evaluations,time_ms");
    if mounts {
        csv.push_str(MOUNT_COLUMNS);
    }
    csv.push('\n');
    for im in &survey.images {
        let j = match run.load_sensor(&im.id) {
            Ok(j) => j,
            // not calibrated into this folder (yet)
            Err(RunDirError::StageNotRun { .. }) => continue,
            Err(e) => return Err(e.into()),
        };
        let _ = write!(
            csv,
            "{},{},{},{},{:.4},{:.4},{:.3},{:.5},{},{},{:.2}",
            crate::csv::field(&im.id),
            crate::csv::field(&im.camera),
            im.block.map_or_else(|| "whole run".to_string(), |b| b.to_string()),
            j.residuals.len(),
            j.x_s_m,
            j.y_s_m,
            j.beta0_deg,
            j.rmse_m,
            j.check_rmse_m.map_or(String::new(), |v| format!("{v:.5}")),
            j.evaluations,
            j.time_ms
        );
        if mounts {
            csv.push_str(&mount_columns(j.mount.as_ref()));
        }
        csv.push('\n');
    }
    write_atomic(&run.calibration_csv(), csv.as_bytes())?;
    Ok(run.calibration_csv())
}

/// calibration.csv's columns of a whole-run image's mounting (empty for
/// an image of one block in the same survey).
const MOUNT_COLUMNS: &str = ",lever_arm_x_m,lever_arm_y_m,lever_arm_z_m,theta_deg,phi_deg,omega_deg,lever_arm_sd_x_m,lever_arm_sd_y_m,lever_arm_sd_z_m,theta_sd_deg,phi_sd_deg,omega_sd_deg";

fn mount_columns(m: Option<&tunnelrecon_rundir::MountRecord>) -> String {
    let Some(m) = m else { return ",".repeat(MOUNT_COLUMNS.matches(',').count()) };
    let mut s = String::new();
    for v in m.lever_arm_m {
        let _ = write!(s, ",{v:.4}");
    }
    for v in m.boresight_deg {
        let _ = write!(s, ",{v:.4}");
    }
    for v in &m.lever_arm_sd_m {
        let _ = write!(s, ",{v:.4}");
    }
    for v in &m.boresight_sd_deg {
        let _ = write!(s, ",{v:.4}");
    }
    s
}

fn calibrate_image(
    survey: &Survey,
    im: &Image,
    geom: &BlockGeometry,
    profile_json: &Path,
) -> Result<(CalibrationResult, Vec<Target>), SurveyError> {
    let cam = intrinsics(&survey.cameras[&im.camera]);
    cam.validate().map_err(|source| SurveyError::Calibration { image: im.id.clone(), source })?;
    let info = image_size(survey, im)?;
    let (pixels, lines) = (info.height, info.width);
    let tpath = im.targets.as_ref().ok_or_else(|| SurveyError::StageNeeds {
        path: survey.path.clone(),
        stage: tunnelrecon_rundir::Stage::Calibrate,
        key: format!("images.{}.targets", im.id),
        found: "missing".into(),
        needs: "a targets CSV for the image (id,image_row,image_col,x,y,z[,role])".into(),
    })?;
    let rows = read_targets(tpath, pixels, lines)?;
    let targets: Vec<Target> = rows
        .iter()
        .map(|t| {
            let (target_in_sensor, c) = geom.to_sensor(t.world);
            Target {
                id: t.id.clone(),
                pixel: t.image_row,
                line: t.image_col,
                target_in_sensor,
                chainage_m: c,
                role: if t.control { TargetRole::Control } else { TargetRole::Check },
            }
        })
        .collect();
    let params = CalibrationParams {
        lines,
        chainage_start_m: im.chainage_start_m.unwrap_or(0.0),
        // validated: an image of one block has its step
        line_step_m: im.line_step_m.unwrap_or(f64::NAN),
        ..Default::default()
    };
    let r = match geom.measured(profile_json)? {
        None => calibrate(&geom.centred(), &cam, &targets, &params),
        // each target on the lining of its own section (sensor frame = block frame)
        Some(lining) => {
            let sections: Vec<ProfileModel> =
                targets.iter().map(|t| lining.profile_at(t.chainage_m).into_owned()).collect();
            let refs: Vec<&dyn Profile> = sections.iter().map(|p| p as &dyn Profile).collect();
            calibrate_on_sections(&geom.centred(), &refs, &cam, &targets, &params)
        }
    }
    .map_err(|source| SurveyError::Calibration { image: format!("{} (targets {})", im.id, tpath.display()), source })?;
    Ok((r, targets))
}

fn write_sensor(
    run: &RunDir,
    im: &Image,
    block: usize,
    geom: &BlockGeometry,
    r: &CalibrationResult,
    ga: Option<GaRecord>,
) -> Result<(), SurveyError> {
    let cam = &r.camera;
    let b0 = cam.beta(&r.pose, 0.0).to_degrees();
    let b1 = cam.beta(&r.pose, cam.pixels as f64).to_degrees();
    let first = geom.to_world([r.pose.x_s_m, r.pose.y_s_m], r.chainage_start_m);
    let record = SensorRecord {
        schema_version: tunnelrecon_rundir::SCHEMA_VERSION,
        image: im.id.clone(),
        camera: im.camera.clone(),
        block,
        image_file: std::fs::canonicalize(&im.file).unwrap_or_else(|_| im.file.clone()),
        x_s_m: r.pose.x_s_m,
        y_s_m: r.pose.y_s_m,
        theta_deg: r.pose.theta_rad.to_degrees(),
        beta0_deg: b0,
        beta1_deg: b1,
        chainage_start_m: r.chainage_start_m,
        line_step_m: r.line_step_m,
        step_estimated: r.step_estimated,
        rmse_m: r.rmse_m,
        check_rmse_m: r.check_rmse_m,
        loo_rmse_m: r.loo_rmse_m,
        residuals: sensor_residuals(&r.residuals),
        std: r.std,
        warnings: r.warnings.clone(),
        sensor_world_first_line: first,
        linear_model_gap_m: r.linear_model_gap_m,
        evaluations: r.evaluations,
        time_ms: r.time_ms,
        intrinsics: *cam,
        profile: geom.profile.clone(),
        frame: geom.frame,
        ga,
        mount: None,
        ties: None,
    };
    run.save_sensor(&record)?;
    // the figure
    let e = geom.centred();
    let profile = tunnelrecon_geometry::Profile::outline(&e, 360);
    let hit = |i: f64| pixel_on_profile(&e, cam, &r.pose, i).unwrap_or([r.pose.x_s_m, r.pose.y_s_m]);
    let fig = tunnelrecon_report::CalibrationFigure {
        title: format!(
            "{}: sensor ({:.3}, {:.3}) m, control RMSE {:.1} mm{}",
            im.id,
            r.pose.x_s_m,
            r.pose.y_s_m,
            r.rmse_m * 1e3,
            r.check_rmse_m.map_or(String::new(), |c| format!(", check {:.1} mm", c * 1e3))
        ),
        profile,
        sensor: [r.pose.x_s_m, r.pose.y_s_m],
        fov: [hit(0.0), hit(cam.pixels as f64)],
        targets: r.residuals.iter().map(|x| (x.id.clone(), x.role == TargetRole::Control, x.target, x.hit)).collect(),
    };
    write_atomic(
        &run.figures_dir().join(format!("calibration-{}.svg", im.id)),
        tunnelrecon_report::calibration_figure(&fig).as_bytes(),
    )?;
    Ok(())
}

/// The sensor file's residuals of a calibration's.
pub(crate) fn sensor_residuals(residuals: &[tunnelrecon_camera::calibrate::Residual]) -> Vec<SensorResidual> {
    residuals
        .iter()
        .map(|x| SensorResidual {
            id: x.id.clone(),
            role: x.role,
            residual_m: x.residual_m,
            along_track_m: x.along_track_m,
        })
        .collect()
}

/// The genetic algorithm's search box in sensor coordinates: the paper's
/// box for the ellipse (0.9 a either side, from -0.5 b to 0.9 b), the same
/// fractions of the half-extents of the bounding box for other models.
fn ga_search_box(p: &tunnelrecon_geometry::ProfileModel) -> [[f64; 2]; 2] {
    let (a, b) = match p.as_ellipse() {
        Some(e) => (e.a_m, e.b_m),
        None => {
            let [[xl, xh], [yl, yh]] = tunnelrecon_geometry::Profile::bounding_box(p);
            (0.5 * (xh - xl), 0.5 * (yh - yl))
        }
    };
    [[-a * 0.9, a * 0.9], [-b * 0.5, b * 0.9]]
}
