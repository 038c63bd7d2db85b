//! The calibrate stage of a whole-run image (docs/trajectory.md): its
//! mounting on the vehicle (lever arm, boresight) from its targets anywhere
//! along the run, each target's scan line posed by the trajectory at the
//! line's time (`camera::calibrate::mount::calibrate_mount`), with the
//! diagnostics of an image of one block (check targets, leave-one-out, the
//! weak-geometry warning); and the check that the mounting keeps the sensor
//! inside the lining along the whole run.

use crate::calibrate_stage::{image_size, intrinsics};
use crate::config::WholeRun;
use crate::rundir::BlockGeometry;
use crate::targets::read_targets;
use crate::trajectory_file::{image_poses, ZERO_MOUNT};
use crate::{Image, Survey, SurveyError};
use nalgebra::Vector3;
use std::time::Instant;
use tunnelrecon_camera::calibrate::mount::{calibrate_mount, MountCalibration, MountTarget};
use tunnelrecon_camera::calibrate::{PoseStd, Residual};
use tunnelrecon_camera::trajectory::MountedPoses;
use tunnelrecon_camera::{CalibrationResult, LinePoses, SensorPose};
use tunnelrecon_geometry::Profile;
use tunnelrecon_rundir::{MountRecord, SensorRecord, SENSOR_MOUNT_SCHEMA_VERSION};

/// Scan lines between the sensor positions that [`check_inside`] tests
/// (100 lines: 0.5 m at the twin's 5 mm step).
const INSIDE_CHECK_LINES: u32 = 100;

/// The block whose chainage range (`[b L, (b + 1) L]`, its own frame) holds
/// world point `w`, with `w` in its sensor coordinates and chainage; else
/// the block nearest in chainage, flagged `false`.
fn block_of(
    blocks: &[BlockGeometry],
    block_length_m: f64,
    w: [f64; 3],
) -> Option<(&BlockGeometry, [f64; 2], f64, bool)> {
    blocks
        .iter()
        .map(|g| {
            let (p, c) = g.to_sensor(w);
            let (lo, hi) = (g.block as f64 * block_length_m, (g.block + 1) as f64 * block_length_m);
            let off = (lo - c).max(c - hi).max(0.0);
            (g, p, c, off)
        })
        .min_by(|a, b| a.3.total_cmp(&b.3))
        .map(|(g, p, c, off)| (g, p, c, off <= 1e-6))
}

/// Whether `poses` keep the sensor inside the lining: the projection centre
/// every [`INSIDE_CHECK_LINES`] lines (and the last) inside the profile of
/// the block whose chainage it is at (lines beyond the profiled blocks are
/// not tested). On a curved axis the blocks' profiles are swept along their
/// chords (docs/profile.md), up to `L^2 / 8R` off the lining, far less than
/// a sensor's metres from the wall.
///
/// # Errors
/// [`SurveyError::MountOutside`] naming the image, the mounting (`what`),
/// the chainage and the line.
pub(crate) fn check_inside(
    survey: &Survey,
    im: &Image,
    poses: &MountedPoses,
    blocks: &[BlockGeometry],
    what: &str,
) -> Result<(), SurveyError> {
    let n = poses.lines().end as u32;
    let centred: Vec<_> = blocks.iter().map(|g| (g.block, g.centred())).collect();
    let lines = (0..n).step_by(INSIDE_CHECK_LINES as usize).chain(std::iter::once(n.saturating_sub(1)));
    for k in lines {
        let o = poses.world_from_camera(k as f64).translation.vector;
        let Some((g, p, c, inside_range)) = block_of(blocks, survey.profile.block_length_m, [o.x, o.y, o.z]) else {
            return Ok(());
        };
        if !inside_range {
            continue;
        }
        let Some((_, profile)) = centred.iter().find(|(b, _)| *b == g.block) else { continue };
        let d = profile.signed_distance_m(p);
        if !(d < 0.0) {
            return Err(SurveyError::MountOutside {
                path: survey.path.clone(),
                image: im.id.clone(),
                what: what.to_string(),
                chainage_m: c,
                line: k,
                block: g.block,
                distance_m: d,
            });
        }
    }
    Ok(())
}

/// Calibrate whole-run image `im` (`w` its lines table and starting values)
/// against the profiled `blocks`: its sensor record (schema_version 2, with
/// `mount`) and the line-0 summary the calibrate command prints.
///
/// # Errors
/// The image, its targets, lines table or the trajectory (named); a
/// calibration that fails; a mounting that puts the sensor outside the
/// lining; no profiled block.
pub(crate) fn calibrate_whole_run(
    survey: &Survey,
    im: &Image,
    w: &WholeRun,
    blocks: &[BlockGeometry],
) -> Result<(SensorRecord, CalibrationResult), SurveyError> {
    let t0 = Instant::now();
    let k = survey.images.iter().position(|i| i.id == im.id).unwrap_or(0);
    let cam = intrinsics(&survey.cameras[&im.camera]);
    cam.validate().map_err(|source| SurveyError::Calibration { image: im.id.clone(), source })?;
    let poses = image_poses(survey, im, w.mount_start.unwrap_or(ZERO_MOUNT))?;
    if w.mount_start.is_some() {
        check_inside(survey, im, &poses, blocks, "the starting mounting (mount_lever_arm_m, mount_boresight_deg)")?;
    }
    let info = image_size(survey, im)?;
    let (pixels, lines) = (info.height, info.width);
    let tpath = im.targets.as_ref().ok_or_else(|| SurveyError::StageNeeds {
        path: survey.path.clone(),
        stage: tunnelrecon_rundir::Stage::Calibrate,
        key: format!("images[{k}].targets"),
        found: "missing".into(),
        needs: "a targets CSV for the image (id,image_row,image_col,x,y,z[,role]): targets anywhere along the run"
            .into(),
    })?;
    let targets: Vec<MountTarget> =
        read_targets(tpath, pixels, lines)?.into_iter().map(crate::targets::TargetRow::mount_target).collect();
    let cal = calibrate_mount(&cam, &poses, &targets, w.mount_start, &w.mount_params()).map_err(|source| {
        SurveyError::Calibration { image: format!("{} (targets {})", im.id, tpath.display()), source }
    })?;
    let solved = poses.with_mount(cal.mount);
    check_inside(survey, im, &solved, blocks, "the calibrated mounting")?;
    let time_ms = t0.elapsed().as_secs_f64() * 1e3;
    let summary = line0_summary(survey, im, &solved, blocks, &cal, &targets, time_ms)?;
    let record = sensor_record(survey, im, w, &solved, &cal, &summary);
    Ok((record, summary.result))
}

/// The whole-run image's pose at scan line 0 in the block it starts in.
pub(crate) struct Line0 {
    pub(crate) result: CalibrationResult,
    geom: BlockGeometry,
    world: [f64; 3],
}

/// The line-0 pose (block sensor coordinates, chainage, the mean step along
/// that block's axis) as the calibrate command's summary.
pub(crate) fn line0_summary(
    survey: &Survey,
    im: &Image,
    solved: &MountedPoses,
    blocks: &[BlockGeometry],
    cal: &MountCalibration,
    targets: &[MountTarget],
    time_ms: f64,
) -> Result<Line0, SurveyError> {
    let bl = survey.profile.block_length_m;
    let at = |k: f64| {
        let iso = solved.world_from_camera(k);
        let o = iso.translation.vector;
        ([o.x, o.y, o.z], iso.rotation * Vector3::x())
    };
    let (w0, axis0) = at(0.0);
    let Some((g, p0, c0, _)) = block_of(blocks, bl, w0) else {
        return Err(SurveyError::BlockNotInProfile {
            path: survey.path.clone(),
            key: format!("images.{}.lines", im.id),
            block: 0,
            n_blocks: 0,
        });
    };
    let last = (solved.lines().end - 1.0).max(1.0);
    let c_last = g.to_sensor(at(last).0).1;
    let f = &g.frame;
    let dot = |a: [f64; 3]| axis0.x * a[0] + axis0.y * a[1] + axis0.z * a[2];
    let pose = SensorPose { x_s_m: p0[0], y_s_m: p0[1], theta_rad: dot(f.up).atan2(dot(f.right)) };
    let (sl, sb) = (cal.std.lever_arm_m, cal.std.boresight_deg);
    let result = CalibrationResult {
        pose,
        camera: intrinsics(&survey.cameras[&im.camera]),
        chainage_start_m: c0,
        line_step_m: (c_last - c0) / last,
        step_estimated: false,
        rmse_m: cal.rmse_m,
        check_rmse_m: cal.check_rmse_m,
        loo_rmse_m: cal.loo_rmse_m,
        residuals: cal
            .residuals
            .iter()
            .zip(targets)
            .map(|(r, t)| {
                let target = g.to_sensor(t.world).0;
                Residual {
                    id: r.id.clone(),
                    role: r.role,
                    residual_m: r.across_m.hypot(r.along_m),
                    along_track_m: r.along_m,
                    hit: [f64::NAN; 2],
                    target,
                }
            })
            .collect(),
        // the section pose's counterparts: x_s = -lever_y, y_s = lever_z + height, theta, c0 = lever_x
        std: PoseStd { x_s_m: sl[1], y_s_m: sl[2], theta_deg: sb[0], chainage_start_m: sl[0], line_step_m: 0.0 },
        warnings: cal.warnings.clone(),
        evaluations: cal.iterations,
        time_ms,
        linear_model_gap_m: f64::NAN,
    };
    Ok(Line0 { result, geom: g.clone(), world: w0 })
}

pub(crate) fn sensor_record(
    survey: &Survey,
    im: &Image,
    w: &WholeRun,
    solved: &MountedPoses,
    cal: &MountCalibration,
    s: &Line0,
) -> SensorRecord {
    let r = &s.result;
    let canon = |p: &std::path::Path| std::fs::canonicalize(p).unwrap_or_else(|_| p.to_path_buf());
    SensorRecord {
        schema_version: SENSOR_MOUNT_SCHEMA_VERSION,
        image: im.id.clone(),
        camera: im.camera.clone(),
        block: s.geom.block,
        image_file: canon(&im.file),
        x_s_m: r.pose.x_s_m,
        y_s_m: r.pose.y_s_m,
        theta_deg: r.pose.theta_rad.to_degrees(),
        beta0_deg: r.camera.beta(&r.pose, 0.0).to_degrees(),
        beta1_deg: r.camera.beta(&r.pose, r.camera.pixels as f64).to_degrees(),
        chainage_start_m: r.chainage_start_m,
        line_step_m: r.line_step_m,
        step_estimated: false,
        rmse_m: r.rmse_m,
        check_rmse_m: r.check_rmse_m,
        loo_rmse_m: r.loo_rmse_m,
        residuals: crate::calibrate_stage::sensor_residuals(&r.residuals),
        std: r.std,
        warnings: r.warnings.clone(),
        sensor_world_first_line: s.world,
        linear_model_gap_m: f64::NAN,
        evaluations: r.evaluations,
        time_ms: r.time_ms,
        intrinsics: r.camera,
        profile: s.geom.profile.clone(),
        frame: s.geom.frame,
        ga: None,
        ties: None,
        mount: Some(MountRecord {
            lever_arm_m: cal.mount.lever_arm_m,
            boresight_deg: cal.mount.boresight_deg,
            lever_arm_sd_m: cal.std.lever_arm_m.to_vec(),
            boresight_sd_deg: cal.std.boresight_deg.to_vec(),
            lines_file: canon(&w.lines),
            trajectory_file: survey.trajectory.as_ref().map(|t| canon(&t.file)).unwrap_or_default(),
            trajectory_correction: None,
            lines: solved.lines().end as u32,
            iterations: cal.iterations,
            start: match (w.mount_start, w.mount_sd) {
                (Some(_), Some(sd)) => format!(
                    "survey.toml's mount_lever_arm_m, mount_boresight_deg, an a-priori mounting of sds {:?} m, {:?} deg (mount_lever_arm_sd_m, mount_boresight_sd_deg)",
                    sd.lever_arm_m, sd.boresight_deg
                ),
                (Some(_), None) => "survey.toml's mount_lever_arm_m, mount_boresight_deg".into(),
                (None, _) => "the calibration's own: a plane through the controls in the body frame and the closed-form resection in it"
                    .into(),
            },
        }),
    }
}
