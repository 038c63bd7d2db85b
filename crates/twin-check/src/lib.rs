//! Accuracy of a run against a simulated survey's truth (the twin's
//! `truth/truth.json`), for `tunnelrecon demo` and the end-to-end tests.
//!
//! This is the oracle, not the pipeline: it reads the twin's typed
//! [`Truth`] and the run folder's typed records ([`tunnelrecon_rundir`]),
//! and compares in world coordinates, so the run's own frames (fitted axes)
//! do not matter. Nothing in the pipeline depends on it.

use serde::Serialize;
use std::path::{Path, PathBuf};
use thiserror::Error;
use tunnelrecon_camera::SensorPose;
use tunnelrecon_recon::mapping::cast_pixel;
use tunnelrecon_recon::Sensor;
use tunnelrecon_rundir::{MeasureRecord, RunDir, RunDirError, SensorRecord};
use tunnelrecon_sim::truth::Truth;

/// Errors of the checks; each names the file.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum TwinCheckError {
    /// A run-folder record or the truth is missing, unreadable or malformed.
    #[error(transparent)]
    RunDir(#[from] RunDirError),
    /// The orthophoto cannot be read.
    #[error(transparent)]
    Raster(#[from] tunnelrecon_raster::RasterError),
    /// A file of the twin cannot be read.
    #[error("{}: {source}", path.display())]
    Read {
        /// the file
        path: PathBuf,
        /// the cause
        source: std::io::Error,
    },
    /// The truth has fewer than two true sections to interpolate.
    #[error("{}: fewer than two true sections", path.display())]
    TooFewTrueSections {
        /// truth.json
        path: PathBuf,
    },
    /// The truth has no 20 cm square.
    #[error("{}: no square in the truth", path.display())]
    NoSquare {
        /// truth.json
        path: PathBuf,
    },
    /// The truth's square is not inside the orthophoto.
    #[error("{}: the square is not inside this orthophoto", path.display())]
    SquareOutside {
        /// the orthophoto's sidecar
        path: PathBuf,
    },
}

/// Read a simulated survey's truth.json.
///
/// # Errors
/// Missing, unreadable, malformed or newer.
pub fn load_truth(path: &Path) -> Result<Truth, TwinCheckError> {
    Ok(tunnelrecon_rundir::read_json(path, "truth.json")?)
}

/// Profile accuracy over all fitted sections.
#[derive(Debug, Clone, Serialize)]
pub struct ProfileAccuracy {
    /// sections compared
    pub sections: usize,
    /// largest |a - a_true| (m)
    pub max_abs_da_m: f64,
    /// largest |b - b_true| (m)
    pub max_abs_db_m: f64,
    /// largest distance of a fitted centre from the true axis (m)
    pub max_centre_error_m: f64,
    /// mean |a - a_true| (m)
    pub mean_abs_da_m: f64,
    /// mean |b - b_true| (m)
    pub mean_abs_db_m: f64,
    /// largest |a - a_true| in the fit's standard deviations
    pub max_da_sigmas: f64,
    /// largest |b - b_true| in standard deviations
    pub max_db_sigmas: f64,
    /// largest centre error in standard deviations (of the 2D centre)
    pub max_centre_sigmas: f64,
    /// the true lining (ellipse or horseshoe)
    pub lining: String,
}

/// Compare `run_dir/profile.json` with `truth.json`: each fitted section's
/// semi-axes against the true ones at its chainage (linear interpolation of
/// the true sections every 0.5 m), its centre against the true axis.
///
/// # Errors
/// Missing or malformed files; a truth with fewer than two sections.
pub fn profile_accuracy(run_dir: &Path, truth: &Path) -> Result<ProfileAccuracy, TwinCheckError> {
    let p = RunDir::new(run_dir).load_profile()?;
    let t = load_truth(truth)?;
    let (origin, axis) = (t.frame.origin_world, t.frame.axis);
    let pts: Vec<(f64, f64, f64)> = t.sections.iter().map(|s| (s.chainage_m, s.a_m, s.b_m)).collect();
    if pts.len() < 2 {
        return Err(TwinCheckError::TooFewTrueSections { path: truth.to_path_buf() });
    }
    let truth_at = |c: f64| -> (f64, f64) {
        let k = pts.partition_point(|q| q.0 <= c).clamp(1, pts.len() - 1);
        let (p0, p1) = (pts[k - 1], pts[k]);
        let f = ((c - p0.0) / (p1.0 - p0.0)).clamp(0.0, 1.0);
        (p0.1 + f * (p1.1 - p0.1), p0.2 + f * (p1.2 - p0.2))
    };
    let (mut n, mut mda, mut mdb, mut mc, mut sda, mut sdb) = (0, 0.0f64, 0.0f64, 0.0f64, 0.0, 0.0);
    let (mut za, mut zb, mut zc) = (0.0f64, 0.0f64, 0.0f64);
    for s in &p.sections {
        let (cw, a, b) = (s.center_world, s.a_m, s.b_m);
        // a section without a fit (written as nulls) is not compared
        if !(cw.iter().all(|v| v.is_finite()) && a.is_finite() && b.is_finite()) {
            continue;
        }
        let d = [cw[0] - origin[0], cw[1] - origin[1], cw[2] - origin[2]];
        let c = d[0] * axis[0] + d[1] * axis[1] + d[2] * axis[2];
        let (ta, tb) = truth_at(c);
        let on_axis = [origin[0] + c * axis[0], origin[1] + c * axis[1], origin[2] + c * axis[2]];
        let ce = ((0..3).map(|k| (cw[k] - on_axis[k]).powi(2)).sum::<f64>()).sqrt();
        za = za.max((a - ta).abs() / s.std.a_m);
        zb = zb.max((b - tb).abs() / s.std.b_m);
        zc = zc.max(ce / s.std.x0_m.hypot(s.std.y0_m));
        mda = mda.max((a - ta).abs());
        mdb = mdb.max((b - tb).abs());
        mc = mc.max(ce);
        sda += (a - ta).abs();
        sdb += (b - tb).abs();
        n += 1;
    }
    let lining = match t.tunnel.shape {
        tunnelrecon_sim::Shape::Ellipse { .. } => "ellipse",
        tunnelrecon_sim::Shape::Horseshoe { .. } => "horseshoe",
        tunnelrecon_sim::Shape::Polycentric { .. } => "polycentric",
        tunnelrecon_sim::Shape::Design { .. } => "design",
        tunnelrecon_sim::Shape::Masonry { .. } => "masonry",
    };
    Ok(ProfileAccuracy {
        sections: n,
        max_abs_da_m: mda,
        max_abs_db_m: mdb,
        max_centre_error_m: mc,
        mean_abs_da_m: sda / n.max(1) as f64,
        mean_abs_db_m: sdb / n.max(1) as f64,
        max_da_sigmas: za,
        max_db_sigmas: zb,
        max_centre_sigmas: zc,
        lining: lining.into(),
    })
}

/// The measured lining's curves against the true lining.
#[derive(Debug, Clone, Serialize)]
pub struct LiningAccuracy {
    /// curves compared
    pub curves: usize,
    /// curve vertices compared
    pub points: usize,
    /// median |distance| of the vertices from the true lining (m)
    pub median_m: f64,
    /// 95th percentile (m)
    pub p95_m: f64,
    /// largest (m)
    pub max_m: f64,
}

/// Every vertex of profile.json's measured curves (`lining[]`, block frame)
/// in world coordinates against the truth's lining (its signed distance in
/// the section plane, in 3D next to a niche's ends: see
/// [`LiningVertexError::distance_m`]); `None` when the run has no measured
/// lining.
///
/// # Errors
/// Missing or malformed files.
pub fn lining_accuracy(run_dir: &Path, truth: &Path) -> Result<Option<LiningAccuracy>, TwinCheckError> {
    let p = RunDir::new(run_dir).load_profile()?;
    if p.lining.is_empty() {
        return Ok(None);
    }
    let d: Vec<f64> = lining_vertex_errors(run_dir, truth)?.iter().map(|e| e.distance_m.abs()).collect();
    let pct = |q: f64| tunnelrecon_geometry::stats::percentile(&d, q).unwrap_or(f64::NAN);
    Ok(Some(LiningAccuracy {
        curves: p.lining.len(),
        points: d.len(),
        median_m: pct(50.0),
        p95_m: pct(95.0),
        max_m: d.iter().copied().fold(0.0, f64::max),
    }))
}

/// One vertex of a measured lining curve against the truth.
#[derive(Debug, Clone, Serialize)]
pub struct LiningVertexError {
    /// block index
    pub block: usize,
    /// the curve's chainage (m)
    pub chainage_m: f64,
    /// the vertex's index in the curve (0 = left foot)
    pub index: usize,
    /// the curve's vertices
    pub of: usize,
    /// the vertex, block section coordinates (m)
    pub point_m: [f64; 2],
    /// its signed distance from the true lining's surface (m; positive
    /// outside): in the section plane through it, but in 3D next to an
    /// abrupt change of the true section along the chainage (a niche's
    /// ends: [`tunnelrecon_sim::TrueTunnel::distance_to_surface_m`])
    pub distance_m: f64,
}

/// Every vertex of profile.json's measured curves against the truth, as
/// [`lining_accuracy`] measures them, one by one (where the error is: the
/// feet, a niche, a lay-by); empty when the run has no measured lining.
///
/// # Errors
/// Missing or malformed files.
pub fn lining_vertex_errors(run_dir: &Path, truth: &Path) -> Result<Vec<LiningVertexError>, TwinCheckError> {
    let p = RunDir::new(run_dir).load_profile()?;
    if p.lining.is_empty() {
        return Ok(Vec::new());
    }
    let t = load_truth(truth)?;
    let steps = t.tunnel.section_steps();
    let mut out = Vec::new();
    for c in &p.lining {
        let Some(b) = p.blocks.iter().find(|b| b.block == c.block) else { continue };
        let f = tunnelrecon_geometry::BlockFrame::from(&b.frame);
        for (index, q) in c.points_m.iter().enumerate() {
            out.push(LiningVertexError {
                block: c.block,
                chainage_m: c.chainage_m,
                index,
                of: c.points_m.len(),
                point_m: *q,
                distance_m: t.tunnel.distance_to_surface_m(f.world_from_block([q[0], c.chainage_m, q[1]]), &steps),
            });
        }
    }
    Ok(out)
}

/// Calibration and mapping accuracy of one image against the truth.
#[derive(Debug, Clone, Serialize)]
pub struct ImageAccuracy {
    /// image id
    pub image: String,
    /// check RMSE as reported (against the picked, noisy check targets) (m)
    pub check_rmse_m: Option<f64>,
    /// the error of every truth check pixel mapped to world (m)
    pub map_errors_m: Vec<f64>,
    /// median error of the truth's check pixels mapped to world (m)
    pub map_median_m: f64,
    /// 95th percentile of the same (m)
    pub map_p95_m: f64,
    /// distance of the sensor at line 0 from the true one (m)
    pub sensor_error_m: f64,
    /// the reported standard deviation of the sensor position (m)
    pub sensor_std_m: f64,
    /// axis angle error (deg)
    pub theta_error_deg: f64,
    /// the reported standard deviation of theta (deg)
    pub theta_std_deg: f64,
}

/// The calibrated image of a sensor record.
fn sensor_of(r: &SensorRecord) -> Sensor {
    Sensor {
        image: r.image.clone(),
        camera: r.intrinsics,
        pose: SensorPose { x_s_m: r.x_s_m, y_s_m: r.y_s_m, theta_rad: r.theta_deg.to_radians() },
        chainage_start_m: r.chainage_start_m,
        line_step_m: r.line_step_m,
        profile: r.profile.clone(),
        frame: r.frame,
    }
}

/// Compare every `run_dir/sensors/<id>.json` of the truth's images with the
/// truth: the mapping at the truth's check pixels and the sensor pose.
/// Images without a sensor record are left out.
///
/// # Errors
/// A missing or malformed truth.
pub fn calibration_accuracy(run_dir: &Path, truth: &Path) -> Result<Vec<ImageAccuracy>, TwinCheckError> {
    let t = load_truth(truth)?;
    let run = RunDir::new(run_dir);
    // the measured model's pixels land on the lining lofted through its curves
    let measured = run.load_profile().ok().filter(|p| p.has_lining_curves());
    let mut out = Vec::new();
    for (id, ts) in &t.sensors {
        let Ok(reported) = run.load_sensor(id) else { continue };
        let model = sensor_of(&reported);
        let lofted = match &measured {
            Some(p) => match p.lofted(reported.block, reported.frame) {
                Ok(l) => Some(l),
                Err(_) => continue,
            },
            None => None,
        };
        let poses = model.poses();
        let world = |i: f64, k: f64| -> Option<[f64; 3]> {
            match &lofted {
                Some(l) => cast_pixel(&model.camera, &poses, l, i, k).map(|h| h.point_world),
                None => model.pixel_to_world(i, k).ok(),
            }
        };
        let mut errs = Vec::new();
        for c in t.check_pixels.iter().filter(|c| c.image == *id) {
            if let Some(p) = world(c.image_row, c.image_col) {
                let (p, w): ([f64; 3], [f64; 3]) = (p, c.world);
                errs.push(((0..3).map(|j| (p[j] - w[j]).powi(2)).sum::<f64>()).sqrt());
            }
        }
        let (tw, rw) = (ts.sensor_world_first_line, reported.sensor_world_first_line);
        // the sensor's position in the section (the along-track offset is c0's, not the pose's)
        let axis = model.frame.axis;
        let d = [rw[0] - tw[0], rw[1] - tw[1], rw[2] - tw[2]];
        let along = d[0] * axis[0] + d[1] * axis[1] + d[2] * axis[2];
        let across = ((d[0] * d[0] + d[1] * d[1] + d[2] * d[2]) - along * along).max(0.0).sqrt();
        let pi = std::f64::consts::PI;
        let te = ((model.pose.theta_rad - ts.theta_deg.to_radians() + pi).rem_euclid(2.0 * pi) - pi).to_degrees();
        out.push(ImageAccuracy {
            image: id.clone(),
            check_rmse_m: reported.check_rmse_m,
            map_median_m: tunnelrecon_geometry::stats::percentile(&errs, 50.0).unwrap_or(f64::NAN),
            map_errors_m: errs.clone(),
            map_p95_m: tunnelrecon_geometry::stats::percentile(&errs, 95.0).unwrap_or(f64::NAN),
            sensor_error_m: across,
            sensor_std_m: reported.std.x_s_m.hypot(reported.std.y_s_m),
            theta_error_deg: te,
            theta_std_deg: reported.std.theta_deg,
        });
    }
    Ok(out)
}

/// The truth's 20 cm square measured in a block's orthophoto: its sides
/// along the chainage and along the lining (m), from the dark run through
/// its centre with sub-pixel edges half-way between the plate and the square.
///
/// # Errors
/// Missing or malformed files, no square in the truth, a square outside
/// the orthophoto.
pub fn ortho_square(run_dir: &Path, truth: &Path, block: usize) -> Result<(f64, f64), TwinCheckError> {
    let s = ortho_square_sides(run_dir, truth, block)?;
    Ok((s.developed_m[0], s.developed_m[1]))
}

/// The 20 cm square found in an orthophoto's pixels.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct OrthoSquare {
    /// sides along the chainage and along the arc in ortho pixels times the
    /// resolution (m)
    pub developed_m: [f64; 2],
    /// the same sides in 3D: the distance between the world points of
    /// their two edges through the ortho's geometry (m)
    pub world_m: [f64; 2],
    /// the plate reaches the ortho's full scale (65 535) on either run: its
    /// white is clipped, the half-way threshold too low, and the sides are
    /// short by up to half a source pixel's footprint (the vehicle twin's
    /// white plate on its 8-bit camera: 1.1-1.3 %)
    pub white_clipped: bool,
}

/// [`ortho_square`] with the sides also in 3D (the edges' pixels through
/// the ortho's geometry: the prismatic profile, or the lofted lining of the
/// measured and design models).
///
/// # Errors
/// As [`ortho_square`]; edges that have no world point (beyond a section's feet).
pub fn ortho_square_sides(run_dir: &Path, truth: &Path, block: usize) -> Result<OrthoSquare, TwinCheckError> {
    ortho_square_sides_at(run_dir, truth, block, 0)
}

/// [`ortho_square_sides`] of the truth's square number `square` (the
/// vehicle twin has one on each wall); only the ortho's tiles around it are
/// read.
///
/// # Errors
/// As [`ortho_square_sides`]; no square of that number.
pub fn ortho_square_sides_at(
    run_dir: &Path,
    truth: &Path,
    block: usize,
    square: usize,
) -> Result<OrthoSquare, TwinCheckError> {
    let t = load_truth(truth)?;
    let run = RunDir::new(run_dir);
    let g = run.ortho_surface(block)?;
    let mut tif = tunnelrecon_raster::TiffWindows::open(&run.ortho_tif(block))?;
    let corners =
        t.squares.get(square).ok_or_else(|| TwinCheckError::NoSquare { path: truth.to_path_buf() })?.corners_world;
    let outside = || TwinCheckError::SquareOutside { path: run.ortho_json(block) };
    let px: Vec<(f64, f64)> =
        corners.iter().map(|w| g.world_to_pixel(*w).ok_or_else(outside)).collect::<Result<_, _>>()?;
    let (rc, cc) = (px.iter().map(|p| p.0).sum::<f64>() / 4.0, px.iter().map(|p| p.1).sum::<f64>() / 4.0);
    // the dark run through the middle: its last dark samples `a, b` and the
    // sub-pixel fractions `fa, fb` beyond them to the edges
    let edges = |vals: &[f64]| -> (usize, usize, f64, f64, usize) {
        let mid = vals.len() / 2;
        let dark = vals[mid];
        let white = vals.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
        let thr = 0.5 * (dark + white);
        let (mut a, mut b) = (mid, mid);
        while a > 1 && vals[a - 1] < thr {
            a -= 1;
        }
        while b + 2 < vals.len() && vals[b + 1] < thr {
            b += 1;
        }
        let fa = (thr - vals[a]) / (vals[a - 1] - vals[a]);
        let fb = (thr - vals[b]) / (vals[b + 1] - vals[b]);
        (a, b, fa, fb, mid)
    };
    let res = g.resolution_m();
    let half = (0.14 / res) as i64;
    let (r0, c0) = (rc.round() as i64, cc.round() as i64);
    let info = tif.info();
    let inside = |r: i64, c: i64| r >= 0 && c >= 0 && (r as u32) < info.height && (c as u32) < info.width;
    if half < 1 || !inside(r0 - half, c0 - half) || !inside(r0 + half, c0 + half) {
        return Err(outside());
    }
    let n = (2 * half + 1) as usize;
    let win = tif.read_window(r0 - half, c0 - half, n as u32, n as u32)?;
    let along_c: Vec<f64> = (0..n).map(|d| win[half as usize * n + d] as f64).collect();
    let along_s: Vec<f64> = (0..n).map(|d| win[d * n + half as usize] as f64).collect();
    let (ec, es) = (edges(&along_c), edges(&along_s));
    let run_length = |e: (usize, usize, f64, f64, usize)| (e.1 - e.0) as f64 + e.2 + e.3;
    let span = |e: (usize, usize, f64, f64, usize)| (e.0 as f64 - e.2 - e.4 as f64, e.1 as f64 + e.3 - e.4 as f64);
    let ((ca, cb), (sa, sb)) = (span(ec), span(es));
    let (r, c) = (r0 as f64, c0 as f64);
    let dist = |p: (f64, f64), q: (f64, f64)| -> Result<f64, TwinCheckError> {
        let (a, b) = (g.pixel_to_world(p.0, p.1).ok_or_else(outside)?, g.pixel_to_world(q.0, q.1).ok_or_else(outside)?);
        Ok(((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt())
    };
    let clipped = |v: &[f64]| v.iter().any(|&x| x >= f64::from(u16::MAX));
    Ok(OrthoSquare {
        developed_m: [run_length(ec) * res, run_length(es) * res],
        world_m: [dist((r, c + ca), (r, c + cb))?, dist((r + sa, c), (r + sb, c))?],
        white_clipped: clipped(&along_c) || clipped(&along_s),
    })
}

/// How far apart the two images of a seam put the same ortho pixel.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SeamOffset {
    /// the image below the seam
    pub below: String,
    /// the image above it
    pub above: String,
    /// chainage of the sample (m)
    pub chainage_m: f64,
    /// the distance between the true world points of the two images' pixels
    /// that the ortho samples at the seam (m)
    pub offset_m: f64,
    /// each image's own error there: the ortho pixel's world point from the
    /// true world point of that image's pixel (below, above; m)
    pub errors_m: [f64; 2],
    /// the pipeline's own forward mapping of each sampled pixel (the 3-D
    /// cast onto the lining) from the ortho pixel's world point (m): zero
    /// but for rounding when the ortho samples the pixel that sees it
    pub round_trip_m: [f64; 2],
}

/// The misregistration across the seams of a block's orthophoto: at every
/// stitching knot of a lofted ortho (for the ellipse's, every 0.25 m of its
/// columns), the seam's ortho pixel is inverse-mapped to a pixel of each of
/// its two images, as the ortho does; each pixel's true world point (the
/// twin's camera cast onto the true lining) is compared.
///
/// # Errors
/// Missing or malformed files.
pub fn seam_offsets(run_dir: &Path, truth: &Path, block: usize) -> Result<Vec<SeamOffset>, TwinCheckError> {
    use tunnelrecon_recon::ortho_lofted::{DevelopedSection, OrthoSurface, SectionView};
    let t = load_truth(truth)?;
    let run = RunDir::new(run_dir);
    let rec = run.load_ortho(block)?;
    let surface = run.ortho_surface(block)?;
    let table = t.tunnel.arc_table();
    let true_world = |id: &str, i: f64, k: f64| -> Option<[f64; 3]> {
        let ts = t.sensors.get(id)?;
        let pose = tunnelrecon_sim::TruePose { x_s_m: ts.x_s_m, y_s_m: ts.y_s_m, theta_rad: ts.theta_deg.to_radians() };
        let c = ts.chainage_start_m + ts.line_step_m * k;
        let b = ts.intrinsics.beta(&pose, i);
        let h = t.tunnel.cast(&table, c, [ts.x_s_m, ts.y_s_m], [b.cos(), b.sin()])?;
        Some(t.tunnel.to_world(h.point[0], c, h.point[1]))
    };
    let d = |a: [f64; 3], b: [f64; 3]| ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt();
    let mut out = Vec::new();
    // (chainage, seams) samples: the knots, or the ellipse's seams every 0.25 m
    let samples: Vec<(f64, Vec<tunnelrecon_rundir::OrthoSeam>)> = match &surface {
        OrthoSurface::Lofted(_) => rec.seams_along.iter().map(|k| (k.chainage_m, k.seams.clone())).collect(),
        // whole-run images: their seams are not checked here
        OrthoSurface::Swept(_) => Vec::new(),
        OrthoSurface::Prismatic(g) => {
            let len = rec.width_px as f64 * g.resolution_m;
            let n = (len / 0.25).floor() as usize;
            (0..=n).map(|q| (g.chainage_origin_m + (q as f64 * 0.25).min(len), rec.seams.clone())).collect()
        }
    };
    for (c, seams) in &samples {
        let c = *c;
        for seam in seams {
            // the seam's section point, its world point, and each image's pixel of it
            type PixelOf = Box<dyn Fn(&Sensor, u32) -> Option<f64>>;
            let (here, pixel_of): ([f64; 3], PixelOf) = match &surface {
                OrthoSurface::Lofted(g) => {
                    let Some(sec) = DevelopedSection::of(&g.lining, c) else { continue };
                    let Some(p) = sec.point(seam.arc_m) else { continue };
                    let w = g.lining.alignment().world_from_block([p[0], c, p[1]]);
                    (
                        w,
                        Box::new(move |s: &Sensor, lines: u32| {
                            SectionView { sensor: s, lines }.pixel_of_section(&sec, p)
                        }),
                    )
                }
                OrthoSurface::Prismatic(g) => {
                    use tunnelrecon_geometry::Profile;
                    let p = g.profile.point_at_arc(seam.arc_m).0;
                    let w = g.frame.world_from_block([p[0], c, p[1]]);
                    (w, Box::new(move |s: &Sensor, _| s.pixel_of_section(p)))
                }
                OrthoSurface::Swept(_) => continue,
            };
            let mut worlds = Vec::new();
            for id in [&seam.below, &seam.above] {
                let Ok(r) = run.load_sensor(id) else { break };
                let s = sensor_of(&r);
                let Some(i) = pixel_of(&s, t.sensors.get(id).map_or(0, |x| x.lines)) else { break };
                let k = s.line_of_chainage(c);
                let forward = match &surface {
                    OrthoSurface::Lofted(g) => {
                        cast_pixel(&s.camera, &s.poses(), g.lining.as_ref(), i, k).map(|h| h.point_world)
                    }
                    OrthoSurface::Prismatic(_) => s.pixel_to_world(i, k).ok(),
                    OrthoSurface::Swept(_) => None,
                };
                let (Some(w), Some(f)) = (true_world(id, i, k), forward) else { break };
                worlds.push((w, f));
            }
            if let [(a, fa), (b, fb)] = worlds[..] {
                out.push(SeamOffset {
                    below: seam.below.clone(),
                    above: seam.above.clone(),
                    chainage_m: c,
                    offset_m: d(a, b),
                    errors_m: [d(here, a), d(here, b)],
                    round_trip_m: [d(here, fa), d(here, fb)],
                });
            }
        }
    }
    Ok(out)
}

/// The true pixels of one image's features, for `measure`.
#[derive(Debug, Clone, PartialEq)]
pub struct TruthPixels {
    /// image id
    pub image: String,
    /// SIM/truth/pixels/<image>.csv
    pub pixels: PathBuf,
    /// the polylines in it that are 20 cm squares (`square-*`)
    pub squares: Vec<String>,
}

/// The true pixel files of `images` in the simulated survey `sim_dir`,
/// leaving out images whose file holds no feature.
///
/// # Errors
/// A missing or unreadable pixel file.
pub fn truth_pixels(sim_dir: &Path, images: &[String]) -> Result<Vec<TruthPixels>, TwinCheckError> {
    let mut out = Vec::new();
    for id in images {
        let pixels = sim_dir.join("truth/pixels").join(format!("{id}.csv"));
        let text =
            std::fs::read_to_string(&pixels).map_err(|source| TwinCheckError::Read { path: pixels.clone(), source })?;
        if text.lines().filter(|l| !l.starts_with('#')).count() < 2 {
            continue;
        }
        let mut squares: Vec<String> = text
            .lines()
            .filter_map(|l| l.rsplit(',').next())
            .filter(|p| p.starts_with("square-"))
            .map(String::from)
            .collect();
        squares.dedup();
        out.push(TruthPixels { image: id.clone(), pixels, squares });
    }
    Ok(out)
}

/// One measured crack against its truth.
#[derive(Debug, Clone, Serialize)]
pub struct CrackAccuracy {
    /// image measured on
    pub image: String,
    /// crack id
    pub id: String,
    /// true width (mm)
    pub true_width_mm: f64,
    /// measured mean width (mm), NaN without one
    pub width_mm: f64,
    /// the pixel footprint across the crack (mm)
    pub footprint_mm: f64,
    /// measured 3D length (m)
    pub length_m: f64,
    /// true 3D length (m)
    pub true_length_m: f64,
}

/// One gauge bar measured.
#[derive(Debug, Clone, Serialize)]
pub struct GaugeAccuracy {
    /// image measured on
    pub image: String,
    /// true width (mm)
    pub true_width_mm: f64,
    /// measured mean width (mm), NaN without one
    pub width_mm: f64,
    /// the pixel footprint across the bar (mm)
    pub footprint_mm: f64,
}

/// One 20 cm square measured.
#[derive(Debug, Clone, Serialize)]
pub struct SquareAccuracy {
    /// image measured on
    pub image: String,
    /// the four sides (m)
    pub sides_m: [f64; 4],
    /// the two diagonals (m)
    pub diagonals_m: [f64; 2],
}

/// `measure` at the features' true pixels against the truth.
#[derive(Debug, Clone, Serialize, Default)]
pub struct MeasureAccuracy {
    /// cracks
    pub cracks: Vec<CrackAccuracy>,
    /// gauge bars
    pub gauge: Vec<GaugeAccuracy>,
    /// squares
    pub squares: Vec<SquareAccuracy>,
}

impl MeasureAccuracy {
    /// The smallest gauge bar from which every wider bar is measured within `tol_mm`.
    pub fn smallest_reliable_bar_mm(&self, tol_mm: f64) -> Option<f64> {
        let mut g: Vec<(f64, f64)> = self.gauge.iter().map(|x| (x.true_width_mm, x.width_mm)).collect();
        g.sort_by(|a, b| a.0.total_cmp(&b.0));
        (0..g.len()).find(|&k| g[k..].iter().all(|x| (x.1 - x.0).abs() <= tol_mm)).map(|k| g[k].0)
    }
}

/// Compare `measure`'s outputs (each image's polylines.geojson, in the
/// order given) with the truth's cracks, gauge bars and squares. Polylines
/// the truth does not know are left out.
pub fn measure_accuracy(truth: &Truth, measured: &[(String, MeasureRecord)]) -> MeasureAccuracy {
    let mut acc = MeasureAccuracy::default();
    for (id, rec) in measured {
        for f in &rec.features {
            let p = &f.properties;
            if let Some(sq) = &p.square {
                acc.squares.push(SquareAccuracy {
                    image: id.clone(),
                    sides_m: sq.sides_mm.map(|v| v / 1e3),
                    diagonals_m: sq.diagonals_mm.map(|v| v / 1e3),
                });
                continue;
            }
            let Some(w) = &p.widths else { continue };
            let (width_mm, footprint_mm) = (w.width_mean_mm.unwrap_or(f64::NAN), w.footprint_mm.unwrap_or(f64::NAN));
            if let Some(bar) = p.polyline.strip_prefix("gauge-") {
                if let Ok(t) = bar.trim_end_matches("mm").parse::<f64>() {
                    acc.gauge.push(GaugeAccuracy { image: id.clone(), true_width_mm: t, width_mm, footprint_mm });
                }
                continue;
            }
            let Some(t) = truth.cracks.iter().find(|c| c.id == p.polyline) else { continue };
            acc.cracks.push(CrackAccuracy {
                image: id.clone(),
                id: p.polyline.clone(),
                true_width_mm: t.width_mm,
                width_mm,
                footprint_mm,
                length_m: p.length_m,
                true_length_m: t.length_3d_m,
            });
        }
    }
    acc
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_smallest_reliable_bar_is_the_first_from_which_all_wider_are_within_tolerance() {
        let bar =
            |t: f64, w: f64| GaugeAccuracy { image: "i".into(), true_width_mm: t, width_mm: w, footprint_mm: 1.0 };
        let acc = MeasureAccuracy {
            gauge: vec![bar(2.0, 2.1), bar(0.5, 1.5), bar(1.0, 1.2), bar(1.6, 1.85), bar(3.0, 2.9)],
            ..Default::default()
        };
        // 0.5 is off by 1.0; from 1.0 on every bar is within 0.3 (0.2, 0.25, 0.1, 0.1)
        assert_eq!(acc.smallest_reliable_bar_mm(0.3), Some(1.0));
        assert_eq!(acc.smallest_reliable_bar_mm(0.15), Some(2.0));
        assert_eq!(acc.smallest_reliable_bar_mm(0.05), None);
    }
}
