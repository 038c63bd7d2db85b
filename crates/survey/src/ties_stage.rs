//! The calibrate stage of a whole-run image by tie points (`[calibration]
//! mode = "ties"` or `"targets+ties"`; docs/ties.md): the MLS intensity
//! developed on the run's lining (profile.json swept along its centre line,
//! [`SweptLining`]) into one raster per block, the clouds streamed chunk by
//! chunk; each image matched against it from its a-priori mounting
//! (`tunnelrecon_ties::match_image`), one adjustment with the image's
//! targets where the mode takes them (`calibrate_with_ties`); the sensor
//! record with the tie calibration (`ties`) and the rows of DIR/ties.csv.

use crate::calibrate_mount_stage::{check_inside, line0_summary, sensor_record};
use crate::calibrate_stage::{image_size, intrinsics};
use crate::config::{CalibrationMode, WholeRun};
use crate::rundir::BlockGeometry;
use crate::targets::read_targets;
use crate::trajectory_file::image_poses;
use crate::whole_run::SweptLining;
use crate::{Image, Survey, SurveyError};
use std::path::Path;
use std::time::Instant;
use tunnelrecon_camera::calibrate::mount::{mount_residual, MountCalibration, MountResidual, MountTarget};
use tunnelrecon_camera::{CalibrationResult, TargetRole};
use tunnelrecon_cloud::PointChunk;
use tunnelrecon_geometry::alignment::Alignment;
use tunnelrecon_geometry::lining::{LiningSurface, Ray3, SurfacePoint};
use tunnelrecon_geometry::Profile;
use tunnelrecon_rundir::{RunDir, SensorRecord, TieRecord, TieResidualRecord};
use tunnelrecon_ties::{
    calibrate_with_ties, match_image, LineImage, RasterSet, Source, Surface, Tie, TieCalibrationParams, TieError,
    TieParams,
};

/// The intensity rasters' cell (m): the laser's point and line spacing the
/// texture needs (docs/ties.md: 20 mm; a coarser cloud leaves holes, and
/// its ties are refused as such).
pub const TIE_CELL_M: f64 = 0.02;
/// Points within this of the lining are the lining's (m).
pub const TIE_MAX_OFFSET_M: f64 = 0.03;
/// Each block's raster reaches this far past its ends (m): a patch near
/// a block's end fits in one raster.
pub const TIE_MARGIN_M: f64 = 1.0;
/// Points read from a cloud at a time.
const CHUNK: usize = 1 << 18;

/// The run's lining as the tie matching develops and casts on it.
struct Lining<'a>(&'a SweptLining);

impl Surface for Lining<'_> {
    fn develop(&self, w: [f64; 3]) -> Option<[f64; 3]> {
        let st = self.0.axis().station_from_world(w)?;
        let p = self.0.profile_at(st.chainage_m);
        let q = [st.x_m, st.y_m];
        Some([p.arc_of(q), st.chainage_m, p.signed_distance_m(q)])
    }
    fn world(&self, sigma_m: f64, c_m: f64) -> [f64; 3] {
        self.0.world_from_surface(SurfacePoint { arc_m: sigma_m, chainage_m: c_m })
    }
    fn cast(&self, o: [f64; 3], d: [f64; 3]) -> Option<[f64; 3]> {
        LiningSurface::cast(self.0, &Ray3 { origin_world: o, dir_world: d }).map(|h| h.point_world)
    }
}

/// The run's lining and its MLS intensity, built once for every image the
/// calibrate stage matches.
pub struct TieCloud {
    /// the lining (profile.json swept along the centre line)
    pub lining: SweptLining,
    /// the intensity per block
    pub rasters: RasterSet,
    /// its build time (ms)
    pub time_ms: f64,
}

impl TieCloud {
    /// The intensity of the survey's clouds on the lining of `out_dir`'s
    /// profile.json: the clouds streamed ([`CHUNK`] points at a time), each
    /// point developed and kept within [`TIE_MAX_OFFSET_M`] of the lining.
    ///
    /// # Errors
    /// profile.json missing or without blocks; a cloud that cannot be read.
    pub fn build(survey: &Survey, out_dir: &Path, progress: &dyn Fn(&str)) -> Result<TieCloud, SurveyError> {
        let t0 = Instant::now();
        let lining = SweptLining::of_run(out_dir)?;
        let run = RunDir::new(out_dir);
        let record = run.load_profile()?;
        let mut blocks: Vec<(f64, f64, f64)> = record
            .block_geometries(&run.profile_json())?
            .iter()
            .map(|(b, _, p)| (b.chainage_start_m, b.chainage_end_m, p.perimeter_m()))
            .collect();
        blocks.sort_by(|a, b| a.0.total_cmp(&b.0));
        let mut edges: Vec<f64> = blocks.iter().map(|b| b.0).collect();
        edges.extend(blocks.last().map(|b| b.1));
        let perimeter = blocks.iter().map(|b| b.2).fold(0.0, f64::max);
        let mut rasters = RasterSet::new(&edges, TIE_MARGIN_M, (0.0, perimeter), TIE_CELL_M, TIE_MAX_OFFSET_M);
        let surface = Lining(&lining);
        let mut chunk = PointChunk::with_capacity(CHUNK);
        for file in &survey.cloud_files {
            progress(&format!("intensity of {}", file.display()));
            let mut r = tunnelrecon_cloud::open(file)?;
            while r.read_chunk(&mut chunk, CHUNK)? > 0 {
                rasters.add_points(&surface, &chunk.to_rows(), &chunk.intensity);
            }
        }
        rasters.finish();
        Ok(TieCloud { lining, rasters, time_ms: t0.elapsed().as_secs_f64() * 1e3 })
    }
}

/// Whole-run image `im` as the matching reads it (every pixel in memory:
/// `lines x pixels`).
///
/// # Errors
/// The TIFF cannot be read.
fn line_image(im: &Image) -> Result<LineImage, SurveyError> {
    let r = tunnelrecon_raster::read_tiff(&im.file)?;
    let (pixels, lines) = (r.height as usize, r.width as usize);
    let mut data = vec![0.0f32; pixels * lines];
    for (i, row) in r.data.chunks_exact(lines).enumerate() {
        for (k, v) in row.iter().enumerate() {
            data[k * pixels + i] = f32::from(*v);
        }
    }
    Ok(LineImage { pixels, lines, data })
}

/// A whole-run image calibrated by ties, not yet written.
pub(crate) struct TieCalibrated {
    /// its sensor record (with `ties`)
    pub record: SensorRecord,
    /// its line-0 summary
    pub result: CalibrationResult,
    /// every patch matched, in line order then view position
    pub ties: Vec<Tie>,
}

/// Calibrate whole-run image `im` by ties against `cloud` (`w` its lines
/// table and a-priori mounting).
///
/// # Errors
/// No a-priori mounting; the image, its targets or the trajectory (named);
/// a mounting outside the lining; too weak a texture without targets to
/// fall back on ([`SurveyError::Ties`], naming the image and its chainages).
pub(crate) fn calibrate_by_ties(
    survey: &Survey,
    im: &Image,
    w: &WholeRun,
    blocks: &[BlockGeometry],
    cloud: &TieCloud,
) -> Result<TieCalibrated, SurveyError> {
    let t0 = Instant::now();
    let k = survey.images.iter().position(|i| i.id == im.id).unwrap_or(0);
    let mode = survey.calibration_mode(im);
    let cam = intrinsics(&survey.cameras[&im.camera]);
    cam.validate().map_err(|source| SurveyError::Calibration { image: im.id.clone(), source })?;
    // an explicit tie mode was checked with survey.toml; an image without targets is told here
    let a_priori = w.mount_start.ok_or_else(|| SurveyError::Setting {
        path: survey.path.clone(),
        key: format!("images[{k}].mount_lever_arm_m"),
        found: format!("missing: image {} has no targets, so it is calibrated by ties (no [calibration] mode)", im.id),
        expected: crate::config::MOUNT_NEEDED.into(),
    })?;
    let poses = image_poses(survey, im, a_priori)?;
    check_inside(survey, im, &poses, blocks, "the a-priori mounting (mount_lever_arm_m, mount_boresight_deg)")?;
    let info = image_size(survey, im)?;
    let targets: Vec<MountTarget> = match (&im.targets, mode) {
        (Some(t), CalibrationMode::TargetsAndTies) => {
            read_targets(t, info.height, info.width)?.into_iter().map(crate::targets::TargetRow::mount_target).collect()
        }
        _ => Vec::new(),
    };
    let image = line_image(im)?;
    let t_match = Instant::now();
    let mut ties = match_image(&cam, &poses, &image, &Lining(&cloud.lining), &cloud.rasters, &TieParams::default());
    let matching_ms = t_match.elapsed().as_secs_f64() * 1e3;
    drop(image);
    let t_adjust = Instant::now();
    let cal = calibrate_with_ties(&im.id, &cam, &poses, &mut ties, &targets, &TieCalibrationParams::default())
        .map_err(|e| SurveyError::Ties {
            path: survey.path.clone(),
            image: im.id.clone(),
            message: match e {
                TieError::TooWeak { .. } => format!("{e} (calibration mode {:?}: no fallback)", mode.name()),
                TieError::Targets(_) => e.to_string(),
            },
        })?;
    let adjustment_ms = t_adjust.elapsed().as_secs_f64() * 1e3;
    let solved = poses.with_mount(cal.mount);
    check_inside(survey, im, &solved, blocks, "the mounting calibrated by ties")?;
    // the targets' residuals under the solution (controls and checks)
    let residuals: Vec<MountResidual> = targets
        .iter()
        .map(|t| {
            let (across_m, along_m) = mount_residual(&cam, &solved, t);
            MountResidual { id: t.id.clone(), role: t.role, across_m, along_m }
        })
        .collect();
    let rms = |role: TargetRole| {
        let v: Vec<f64> =
            residuals.iter().filter(|r| r.role == role).map(|r| r.across_m.powi(2) + r.along_m.powi(2)).collect();
        (!v.is_empty()).then(|| (v.iter().sum::<f64>() / v.len() as f64).sqrt())
    };
    let tie_rms = cal.residuals.iter().find(|r| r.kind == "tie").map(|r| r.rms_m[0].hypot(r.rms_m[1]));
    let mc = MountCalibration {
        mount: cal.mount,
        std: cal.std,
        // the controls' RMSE where there are controls, else the ties'
        rmse_m: rms(TargetRole::Control).or(tie_rms).unwrap_or(0.0),
        check_rmse_m: rms(TargetRole::Check),
        loo_rmse_m: None,
        residuals,
        warnings: cal.warnings.clone(),
        iterations: cal.iterations,
    };
    let time_ms = t0.elapsed().as_secs_f64() * 1e3;
    let summary = line0_summary(survey, im, &solved, blocks, &mc, &targets, time_ms)?;
    let mut record = sensor_record(survey, im, w, &solved, &mc, &summary);
    if let Some(m) = record.mount.as_mut() {
        m.start =
            "survey.toml's mount_lever_arm_m, mount_boresight_deg (the a-priori mounting the ties were matched from)"
                .into();
    }
    record.ties = Some(TieRecord {
        mode: mode.name().into(),
        source: match cal.source {
            Source::Ties => "ties",
            Source::TargetsAndTies => "targets and ties",
            Source::TargetsFallback => "targets (the texture too weak for ties)",
        }
        .into(),
        a_priori_lever_arm_m: a_priori.lever_arm_m,
        a_priori_boresight_deg: a_priori.boresight_deg,
        accepted: cal.ties.0,
        matched: cal.ties.1,
        tie_sigma_m: cal.tie_sigma_m,
        tie_correlation: cal.tie_correlation.0,
        sd_inflation: cal.tie_correlation.1,
        residuals: cal
            .residuals
            .iter()
            .map(|r| TieResidualRecord {
                kind: r.kind.into(),
                n: r.n,
                rms_across_m: r.rms_m[0],
                rms_along_m: r.rms_m[1],
            })
            .collect(),
        weak_ranges_m: cal.weak_ranges.iter().map(|&(a, b)| [a, b]).collect(),
        cloud_points: [cloud.rasters.counts.0, cloud.rasters.counts.1],
        matching_ms,
        adjustment_ms,
    });
    Ok(TieCalibrated { record, result: summary.result, ties })
}
