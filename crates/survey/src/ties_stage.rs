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
use tunnelrecon_camera::calibrate::mount::{mount_residual, MountCalibration, MountResidual, MountStd, MountTarget};
use tunnelrecon_camera::trajectory::{Mount, MountedPoses};
use tunnelrecon_camera::{CalibrationResult, Intrinsics, TargetRole};
use tunnelrecon_cloud::PointChunk;
use tunnelrecon_geometry::alignment::Alignment;
use tunnelrecon_geometry::distance::foot_point;
use tunnelrecon_geometry::lining::{LiningSurface, Ray3, SurfacePoint};
use tunnelrecon_geometry::{Ellipse, Profile};
use tunnelrecon_rundir::{JointTieRecord, RunDir, SensorRecord, TieRecord, TieResidualRecord};
use tunnelrecon_ties::{
    calibrate_with_ties, match_image, LineImage, RasterSet, Source, Surface, Tie, TieCalibration, TieCalibrationParams,
    TieError, TieParams,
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

/// The arc length's quadrature pieces over a turn (each pi / 32 with 5-point
/// Gauss-Legendre, as `Ellipse::arc_length`: exact to ~1e-12 m).
const ARC_PIECES: usize = 64;
/// The parameter of the arc origin (the bottom of the `b` axis, as `Profile::arc_of`).
const ARC_ORIGIN: f64 = -std::f64::consts::FRAC_PI_2;
/// A column's table stands for the profile at a chainage when their
/// semi-axes agree within this (m): the arc is the table's corrected to
/// first order in the semi-axes' differences, within ~1e-8 m.
const ARC_MATCH_M: f64 = 1e-4;

/// The speed `|d point / d t|` of an ellipse of semi-axes `a`, `b` at parameter `t`.
fn speed(a: f64, b: f64, t: f64) -> f64 {
    (a * t.sin()).hypot(b * t.cos())
}

/// 5-point Gauss-Legendre of `f` over `[t0, t1]` (at most a piece long).
fn quadrature(t0: f64, t1: f64, f: impl Fn(f64) -> f64) -> f64 {
    use tunnelrecon_geometry::ellipse::{GAUSS_LEGENDRE_5_NODES as X, GAUSS_LEGENDRE_5_WEIGHTS as W};
    let (mid, h) = (0.5 * (t0 + t1), t1 - t0);
    0.5 * h * X.iter().zip(W).map(|(x, w)| w * f(mid + 0.5 * h * x)).sum::<f64>()
}

/// The arc length of one chainage column's ellipse, tabulated at its
/// quadrature pieces' ends from the arc origin, with its derivatives in
/// the semi-axes (to stand for the slightly different ellipses of the
/// chainages around the column's centre).
#[derive(Debug, Clone)]
struct ArcColumn {
    a_m: f64,
    b_m: f64,
    /// the arc, and its derivatives in `a` and `b`, at each piece's start
    cum: Vec<[f64; 3]>,
}

impl ArcColumn {
    const H: f64 = std::f64::consts::TAU / ARC_PIECES as f64;
    fn new(e: &Ellipse) -> ArcColumn {
        let (a, b) = (e.a_m, e.b_m);
        let mut cum = vec![[0.0; 3]; ARC_PIECES + 1];
        for k in 0..ARC_PIECES {
            let t = ARC_ORIGIN + k as f64 * Self::H;
            let piece = [
                quadrature(t, t + Self::H, |t| speed(a, b, t)),
                quadrature(t, t + Self::H, |t| a * t.sin().powi(2) / speed(a, b, t)),
                quadrature(t, t + Self::H, |t| b * t.cos().powi(2) / speed(a, b, t)),
            ];
            cum[k + 1] = [0, 1, 2].map(|q| cum[k][q] + piece[q]);
        }
        ArcColumn { a_m: a, b_m: b, cum }
    }
    /// The arc of `e` (m) from the origin to the start of piece `k`.
    fn start(&self, k: usize, e: &Ellipse) -> f64 {
        let c = &self.cum[k];
        c[0] + (e.a_m - self.a_m) * c[1] + (e.b_m - self.b_m) * c[2]
    }
    /// The arc (m) of `e`'s parameter `u` from the origin (`Profile::arc_of`'s
    /// turn: `[origin, origin + 2 pi)`).
    fn arc(&self, e: &Ellipse, u: f64) -> f64 {
        let r = (u - ARC_ORIGIN).rem_euclid(std::f64::consts::TAU);
        let k = ((r / Self::H) as usize).min(ARC_PIECES - 1);
        let tk = ARC_ORIGIN + k as f64 * Self::H;
        self.start(k, e) + quadrature(tk, ARC_ORIGIN + r, |t| speed(e.a_m, e.b_m, t))
    }
    /// `e`'s parameter of arc `s` (m; beyond a turn continued periodically),
    /// by Newton within its piece.
    fn param(&self, e: &Ellipse, s: f64) -> f64 {
        let perimeter = self.start(ARC_PIECES, e);
        let turns = (s / perimeter).floor();
        let r = s - turns * perimeter;
        let k = (1..ARC_PIECES).take_while(|&k| self.start(k, e) <= r).count();
        let (tk, s0) = (ARC_ORIGIN + k as f64 * Self::H, self.start(k, e));
        let mut t = tk + (r - s0) / speed(e.a_m, e.b_m, tk);
        for _ in 0..30 {
            let step = (s0 + quadrature(tk, t, |t| speed(e.a_m, e.b_m, t)) - r) / speed(e.a_m, e.b_m, t);
            t -= step;
            if step.abs() < 1e-15 {
                break;
            }
        }
        t + turns * std::f64::consts::TAU
    }
}

/// The swept lining's arc lengths every [`TIE_CELL_M`] of chainage (the
/// profile at the column's centre, where an ellipse): developing millions
/// of cloud points and projecting every patch cell would otherwise
/// integrate the ellipse's arc from its origin each time (a few hundred
/// sines and cosines a point: most of the stage's time). A chainage whose
/// profile departs from its column's by more than [`ARC_MATCH_M`] (or is
/// not an ellipse) is integrated in full, as `Profile::arc_of`.
pub struct ArcTables {
    c0_m: f64,
    columns: Vec<Option<ArcColumn>>,
}

impl ArcTables {
    fn new(lining: &SweptLining, c0_m: f64, c1_m: f64) -> ArcTables {
        let n = ((c1_m - c0_m) / TIE_CELL_M).ceil().max(0.0) as usize + 1;
        let columns =
            (0..n).map(|j| lining.profile_at(c0_m + j as f64 * TIE_CELL_M).as_ellipse().map(ArcColumn::new)).collect();
        ArcTables { c0_m, columns }
    }
    /// The column standing for ellipse `e` at chainage `c`.
    fn column(&self, c: f64, e: &Ellipse) -> Option<&ArcColumn> {
        let j = ((c - self.c0_m) / TIE_CELL_M).round();
        let col = self.columns.get(usize::try_from(j as i64).ok()?)?.as_ref()?;
        ((col.a_m - e.a_m).abs() <= ARC_MATCH_M && (col.b_m - e.b_m).abs() <= ARC_MATCH_M).then_some(col)
    }
}

/// The run's lining as the tie matching develops and casts on it.
pub(crate) struct Lining<'a> {
    swept: &'a SweptLining,
    arcs: &'a ArcTables,
}

impl Surface for Lining<'_> {
    fn develop(&self, w: [f64; 3]) -> Option<[f64; 3]> {
        let st = self.swept.axis().station_from_world(w)?;
        let p = self.swept.profile_at(st.chainage_m);
        let q = [st.x_m, st.y_m];
        if let Some((e, col)) = p.as_ellipse().and_then(|e| Some((e, self.arcs.column(st.chainage_m, e)?))) {
            let f = foot_point(e, q);
            let u = (f.local[1] / e.b_m).atan2(f.local[0] / e.a_m);
            return Some([col.arc(e, u), st.chainage_m, f.signed_distance_m]);
        }
        Some([p.arc_of(q), st.chainage_m, p.signed_distance_m(q)])
    }
    fn world(&self, sigma_m: f64, c_m: f64) -> [f64; 3] {
        let p = self.swept.profile_at(c_m);
        if let Some((e, col)) = p.as_ellipse().and_then(|e| Some((e, self.arcs.column(c_m, e)?))) {
            let q = e.point_at(col.param(e, sigma_m));
            let f = self.swept.frame(c_m);
            return [0, 1, 2].map(|k| f.origin_world[k] + f.right[k] * q[0] + f.up[k] * q[1]);
        }
        self.swept.world_from_surface(SurfacePoint { arc_m: sigma_m, chainage_m: c_m })
    }
    fn cast(&self, o: [f64; 3], d: [f64; 3]) -> Option<[f64; 3]> {
        LiningSurface::cast(self.swept, &Ray3 { origin_world: o, dir_world: d }).map(|h| h.point_world)
    }
}

/// The run's lining and its MLS intensity, built once for every image the
/// calibrate stage matches.
pub struct TieCloud {
    /// the lining (profile.json swept along the centre line)
    pub lining: SweptLining,
    /// its arc lengths tabulated along the run
    pub arcs: ArcTables,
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
        let arcs = ArcTables::new(
            &lining,
            edges.first().copied().unwrap_or(0.0) - 2.0 * TIE_MARGIN_M,
            edges.last().copied().unwrap_or(0.0) + 2.0 * TIE_MARGIN_M,
        );
        let surface = Lining { swept: &lining, arcs: &arcs };
        let mut chunk = PointChunk::with_capacity(CHUNK);
        for file in &survey.cloud_files {
            progress(&format!("intensity of {}", file.display()));
            let mut r = tunnelrecon_cloud::open(file)?;
            while r.read_chunk(&mut chunk, CHUNK)? > 0 {
                rasters.add_points(&surface, &chunk.to_rows(), &chunk.intensity);
            }
        }
        rasters.finish();
        Ok(TieCloud { lining, arcs, rasters, time_ms: t0.elapsed().as_secs_f64() * 1e3 })
    }

    /// The lining as the matching develops and casts on it.
    pub(crate) fn surface(&self) -> Lining<'_> {
        Lining { swept: &self.lining, arcs: &self.arcs }
    }
}

/// Whole-run image `im` as the matching reads it (every pixel in memory:
/// `lines x pixels`).
///
/// # Errors
/// The TIFF cannot be read.
pub(crate) fn line_image(im: &Image) -> Result<LineImage, SurveyError> {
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

/// A whole-run image matched and calibrated by its own ties, before any
/// joint adjustment with its neighbours ([`crate::pairs_stage`]) and before
/// its record is built ([`finish`]).
pub(crate) struct TiePrepared<'s> {
    pub im: &'s Image,
    pub w: &'s WholeRun,
    pub mode: CalibrationMode,
    pub cam: Intrinsics,
    /// the a-priori poses (survey.toml's mounting)
    pub poses: MountedPoses,
    pub a_priori: Mount,
    /// the targets the mode adjusts with (empty in mode `ties`)
    pub targets: Vec<MountTarget>,
    /// every patch matched (status and residuals as adjusted)
    pub ties: Vec<Tie>,
    /// the image's own calibration by its ties
    pub cal: TieCalibration,
    pub matching_ms: f64,
    pub adjustment_ms: f64,
    t0: Instant,
}

impl TiePrepared<'_> {
    /// The image as the joint adjustments take it (its a-priori poses, its
    /// own calibration, its targets).
    pub(crate) fn joint_image(&self) -> tunnelrecon_ties::JointImage<'_> {
        tunnelrecon_ties::JointImage {
            id: &self.im.id,
            cam: &self.cam,
            poses: &self.poses,
            own: &self.cal,
            targets: &self.targets,
        }
    }
}

/// The joint solution of an image adjusted with its overlapping
/// neighbours ([`crate::pairs_stage`]).
pub(crate) struct JointSolution {
    pub mount: Mount,
    pub std: MountStd,
    /// its residuals per observation type, then per pair it is in
    pub residuals: Vec<TieResidualRecord>,
    /// the warnings of its group (pairs left out)
    pub warnings: Vec<String>,
    pub record: JointTieRecord,
}

/// Match whole-run image `im` against `cloud` from its a-priori mounting
/// (`w` its lines table and a-priori mounting) and calibrate it by its own
/// ties (and targets, in mode `targets+ties`).
///
/// # Errors
/// No a-priori mounting; the image, its targets or the trajectory (named);
/// a mounting outside the lining; too weak a texture without targets to
/// fall back on ([`SurveyError::Ties`], naming the image and its chainages).
pub(crate) fn calibrate_by_ties<'s>(
    survey: &Survey,
    im: &'s Image,
    w: &'s WholeRun,
    blocks: &[BlockGeometry],
    cloud: &TieCloud,
) -> Result<TiePrepared<'s>, SurveyError> {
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
    let mut ties = match_image(&cam, &poses, &image, &cloud.surface(), &cloud.rasters, &TieParams::default());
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
    Ok(TiePrepared { im, w, mode, cam, poses, a_priori, targets, ties, cal, matching_ms, adjustment_ms, t0 })
}

/// The record of an image calibrated by ties: its own solution, or the
/// joint one of its group (`joint`).
///
/// # Errors
/// The mounting outside the lining; no profiled block.
pub(crate) fn finish(
    survey: &Survey,
    blocks: &[BlockGeometry],
    cloud: &TieCloud,
    p: TiePrepared<'_>,
    joint: Option<JointSolution>,
) -> Result<TieCalibrated, SurveyError> {
    let TiePrepared { im, w, mode, cam, poses, a_priori, targets, ties, cal, matching_ms, adjustment_ms, t0 } = p;
    let (mount, std) = joint.as_ref().map_or((cal.mount, cal.std), |j| (j.mount, j.std));
    let solved = poses.with_mount(mount);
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
    let tie_residuals: Vec<TieResidualRecord> = match &joint {
        Some(j) => j.residuals.clone(),
        None => cal
            .residuals
            .iter()
            .map(|r| TieResidualRecord {
                kind: r.kind.into(),
                with: None,
                n: r.n,
                rms_across_m: r.rms_m[0],
                rms_along_m: r.rms_m[1],
            })
            .collect(),
    };
    let tie_rms = tie_residuals.iter().find(|r| r.kind == "tie").map(|r| r.rms_across_m.hypot(r.rms_along_m));
    let mut warnings = cal.warnings.clone();
    warnings.extend(joint.iter().flat_map(|j| j.warnings.iter().cloned()));
    let mc = MountCalibration {
        mount,
        std,
        // the controls' RMSE where there are controls, else the ties'
        rmse_m: rms(TargetRole::Control).or(tie_rms).unwrap_or(0.0),
        check_rmse_m: rms(TargetRole::Check),
        loo_rmse_m: None,
        residuals,
        warnings,
        iterations: joint.as_ref().map_or(cal.iterations, |j| j.record.iterations),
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
        residuals: tie_residuals,
        weak_ranges_m: cal.weak_ranges.iter().map(|&(a, b)| [a, b]).collect(),
        cloud_points: [cloud.rasters.counts.0, cloud.rasters.counts.1],
        matching_ms,
        adjustment_ms,
        joint: joint.map(|j| j.record),
    });
    Ok(TieCalibrated { record, result: summary.result, ties })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Oracle: `Ellipse::arc_length` / `param_at_arc` (the full integral)
    /// for an ellipse off its column's by 50 and 30 um in the semi-axes.
    #[test]
    fn a_columns_table_gives_the_arc_and_its_inverse_of_a_nearby_ellipse() {
        let col = ArcColumn::new(&Ellipse::new(0.1, -0.2, 5.113, 5.168, 0.02).unwrap());
        let e = Ellipse::new(0.1, -0.2, 5.113 + 5e-5, 5.168 - 3e-5, 0.02).unwrap();
        let mut worst = (0.0f64, 0.0f64);
        for j in 0..=400 {
            let u = ARC_ORIGIN + j as f64 * std::f64::consts::TAU / 400.0 * 0.999_99;
            let truth = e.arc_length(ARC_ORIGIN, u);
            worst.0 = worst.0.max((col.arc(&e, u) - truth).abs());
            // the inverse, also past a turn and below the origin
            for s in [truth, truth + e.arc_length(0.0, std::f64::consts::TAU), truth - 40.0] {
                worst.1 = worst.1.max((col.param(&e, s) - e.param_at_arc(ARC_ORIGIN, s)).abs());
            }
        }
        assert!(worst.0 < 1e-8, "arc off by {:.2e} m", worst.0);
        assert!(worst.1 < 1e-9, "parameter off by {:.2e} rad", worst.1);
        // the first-order correction is what makes it: the column's own arc is ~2e-5 m off
        let u = ARC_ORIGIN + 3.0;
        assert!((col.arc(&col_ellipse(&col), u) - e.arc_length(ARC_ORIGIN, u)).abs() > 1e-5);
    }

    fn col_ellipse(c: &ArcColumn) -> Ellipse {
        Ellipse::new(0.0, 0.0, c.a_m, c.b_m, 0.0).unwrap()
    }
}
