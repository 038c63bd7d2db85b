//! Writing the survey folder: the cloud per block, the images, the picked
//! targets, the features' true pixels, survey.toml and truth/truth.json.

use super::scenario::{Scanner, Scenario};
use super::SimError;
use crate::clutter::Clutter;
use crate::features::Rect;
use crate::linings::Polycentric;
use crate::mls::PointKind;
use crate::mls::{simulate_mls, MlsParams};
use crate::profile_scan::{simulate_profiles, ProfileScanParams};
use crate::render::{render_tiff, ImageSpec, RenderParams};
use crate::truth::{
    CheckPixel, Gauge, GaugeBar, ImageDescription, SurveyErrors, TrueCrack, TrueSensor, TrueSquare, TrueTarget, Truth,
    TruthFrame, TRUTH_SCHEMA_VERSION,
};
use crate::truth::{DesignTruth, LiningTruth, ScannerTruth};
use crate::tunnel::Shape;
use crate::tunnel::{ArcTable, TrueTunnel};
use serde::Serialize;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use tunnelrecon_cloud::{create, PointChunk, WriteOptions};
use tunnelrecon_geometry::rng::Rng;
use tunnelrecon_raster::BitDepth;

/// Progress of [`simulate`].
#[derive(Debug, Clone)]
pub enum SimProgress {
    /// points of the cloud written
    Cloud {
        /// so far
        points: u64,
    },
    /// scan lines of an image rendered
    Image {
        /// image id
        id: String,
        /// lines done
        lines: u32,
        /// lines in all
        total: u32,
    },
}

/// What [`simulate`] wrote.
#[derive(Debug, Clone, Serialize)]
pub struct SimSummary {
    /// the survey.toml
    pub survey: PathBuf,
    /// points in the cloud
    pub cloud_points: u64,
    /// images written
    pub images: Vec<String>,
    /// targets written
    pub targets: usize,
}

pub(crate) fn write_file(path: &Path, bytes: &[u8]) -> Result<(), SimError> {
    let err = |source| SimError::Io { path: path.to_path_buf(), source };
    if let Some(d) = path.parent() {
        std::fs::create_dir_all(d).map_err(err)?;
    }
    let tmp = path.with_extension("tmp-sim");
    std::fs::write(&tmp, bytes).map_err(err)?;
    std::fs::rename(&tmp, path).map_err(err)
}

/// The profile scanner of a scenario between chainages `from` and `to`.
fn profile_params(s: &Scenario, from: f64, to: f64, spacing_m: f64, tilt_rad: f64, seed: u64) -> ProfileScanParams {
    ProfileScanParams {
        from_m: from,
        to_m: to,
        spacing_m,
        tilt_rad,
        clutter: s.clutter,
        seed,
        ..ProfileScanParams::for_road(s.tunnel.road_y_m)
    }
}

/// What truth.json says of the lining, the scanner and the clutter when
/// any of them is not the paper's (None: the key is left out, and the
/// file keeps its bytes).
fn lining_truth(s: &Scenario) -> Option<LiningTruth> {
    let kind = match s.tunnel.shape {
        Shape::Ellipse { .. } => "ellipse",
        Shape::Horseshoe { .. } => "horseshoe",
        Shape::Polycentric { arch: Polycentric::Three { .. }, .. } => "polycentric3",
        Shape::Polycentric { arch: Polycentric::Five { .. }, .. } => "polycentric5",
        Shape::Design { .. } => "design",
        Shape::Masonry { .. } => "masonry",
    };
    let new_lining = !matches!(s.tunnel.shape, Shape::Ellipse { .. } | Shape::Horseshoe { .. });
    if !new_lining && s.scanner == Scanner::Mls && s.clutter == Clutter::default() {
        return None;
    }
    let scanner = match s.scanner {
        Scanner::Mls => ScannerTruth {
            mode: "mls".into(),
            profile_spacing_m: None,
            points_per_profile: None,
            range_noise_m: None,
            tilt_rad: None,
            head_m: None,
            integer_mm: false,
        },
        Scanner::Profile { spacing_m, tilt_rad } => {
            let p = profile_params(s, 0.0, s.tunnel.length_m, spacing_m, tilt_rad, s.mls.seed);
            ScannerTruth {
                mode: "profile".into(),
                profile_spacing_m: Some(p.spacing_m),
                points_per_profile: Some(p.points_per_profile),
                range_noise_m: Some(p.range_noise_m),
                tilt_rad: Some(p.tilt_rad),
                head_m: Some(p.head_m),
                integer_mm: p.round_to_mm,
            }
        }
    };
    let design = match s.tunnel.shape {
        Shape::Design { design } => design.break_areas_m2().ok().map(|(over, under)| DesignTruth {
            template: design.design,
            placement_m: design.placement_m,
            rotation_rad: design.rotation_rad,
            over_break: design.over_break,
            under_break: design.under_break,
            over_break_area_m2: over,
            under_break_area_m2: under,
        }),
        _ => None,
    };
    Some(LiningTruth { kind: kind.into(), scanner, clutter: s.clutter, design })
}

/// The true world point of a pixel (fractional row `i`, column `k`) of an image.
pub fn true_world_of_pixel(s: &Scenario, table: &ArcTable, im: &ImageSpec, i: f64, k: f64) -> Option<[f64; 3]> {
    let c = im.chainage_start_m + im.line_step_m * k;
    let b = im.camera.beta(&im.pose, i);
    let h = s.tunnel.cast(table, c, [im.pose.x_s_m, im.pose.y_s_m], [b.cos(), b.sin()])?;
    (h.point[1] >= s.tunnel.road_y_m).then(|| s.tunnel.to_world(h.point[0], c, h.point[1]))
}

/// The true (noise-free) pixel of a surface point `(sigma, c)` in an image.
pub fn true_pixel_of(s: &Scenario, table: &ArcTable, im: &ImageSpec, sigma: f64, c: f64) -> Option<(f64, f64)> {
    let (p, _) = s.tunnel.lining_at_sigma(table, c, sigma);
    let beta = (p[1] - im.pose.y_s_m).atan2(p[0] - im.pose.x_s_m);
    let i = im.camera.pixel_of_beta(&im.pose, beta)?;
    let k = (c - im.chainage_start_m) / im.line_step_m;
    (i >= 0.0 && i <= im.camera.pixels as f64 - 1.0 && k >= 0.0 && k <= im.lines as f64 - 1.0).then_some((i, k))
}

/// One block's cloud file: `cloud/block-KK.laz` and its chainage range.
pub(crate) struct CloudBlock {
    pub block: usize,
    pub name: String,
    pub path: PathBuf,
    pub from_m: f64,
    pub to_m: f64,
}

/// The scenario's cloud files, one per block, their folder created.
pub(crate) fn cloud_blocks(s: &Scenario, out: &Path) -> Result<Vec<CloudBlock>, SimError> {
    let t = &s.tunnel;
    let n_blocks = (t.length_m / s.block_length_m).ceil() as usize;
    (0..n_blocks)
        .map(|b| {
            let name = format!("cloud/block-{b:02}.laz");
            let path = out.join(&name);
            if let Some(dir) = path.parent() {
                std::fs::create_dir_all(dir).map_err(|source| SimError::Io { path: path.clone(), source })?;
            }
            let from_m = b as f64 * s.block_length_m;
            Ok(CloudBlock { block: b, name, path, from_m, to_m: (from_m + s.block_length_m).min(t.length_m) })
        })
        .collect()
}

/// Write the cloud, one LAZ per block (`cloud/block-KK.laz`, relative to
/// `out`): the scenario's MLS or profile-scanner cloud. Returns the files'
/// names and the points written.
///
/// # Errors
/// Any file that cannot be written.
pub fn write_clouds(
    s: &Scenario,
    out: &Path,
    progress: &(dyn Fn(SimProgress) + Sync),
) -> Result<(Vec<String>, u64), SimError> {
    let t = &s.tunnel;
    let mut cloud_files = Vec::new();
    let mut cloud_points = 0u64;
    for CloudBlock { block: b, name, path, from_m: from, to_m: to } in cloud_blocks(s, out)? {
        let mut w = match s.scanner {
            Scanner::Mls => create(&path, WriteOptions::default())?,
            // whole millimetres, as profile scanners export
            Scanner::Profile { .. } => create(&path, WriteOptions { scale_m: 0.001, ..Default::default() })?,
        };
        let mut sink = |c: &PointChunk, _: &[PointKind]| {
            cloud_points += c.len() as u64;
            progress(SimProgress::Cloud { points: cloud_points });
            w.write(c, &[])
        };
        match s.scanner {
            Scanner::Mls => {
                let p = MlsParams {
                    from_m: from,
                    to_m: to,
                    seed: s.mls.seed.wrapping_add(b as u64),
                    extra: s.clutter,
                    ..s.mls.clone()
                };
                simulate_mls(t, &p, &mut sink)?;
            }
            Scanner::Profile { spacing_m, tilt_rad } => {
                let p = profile_params(s, from, to, spacing_m, tilt_rad, s.mls.seed.wrapping_add(b as u64));
                simulate_profiles(t, &p, &mut sink)?;
            }
        }
        w.finish()?;
        cloud_files.push(name);
    }
    Ok((cloud_files, cloud_points))
}

/// Write the survey folder and its truth.
///
/// # Errors
/// Any file that cannot be written.
pub fn simulate(s: &Scenario, out: &Path, progress: &(dyn Fn(SimProgress) + Sync)) -> Result<SimSummary, SimError> {
    s.tunnel.shape.validate().map_err(|reason| SimError::Lining { reason })?;
    let table = s.tunnel.arc_table();
    let (cloud_files, cloud_points) = write_clouds(s, out, progress)?;
    let (targets_truth, n_targets) = write_images_and_targets(s, &table, out, &|w| w, progress)?;
    write_file(&out.join("survey.toml"), survey_toml(s, &cloud_files).as_bytes())?;
    let truth = truth_of(s, &table, targets_truth);
    write_truth(out, &truth)?;
    Ok(SimSummary {
        survey: out.join("survey.toml"),
        cloud_points,
        images: s.images.iter().map(|i| i.id.clone()).collect(),
        targets: n_targets,
    })
}

/// The scenario's images, their picked targets (`targets/<id>.csv`, the
/// world points through `world`: the identity but for a second epoch's
/// misregistered frame) and the features' true pixels
/// (`truth/pixels/<id>.csv`). Returns the targets' truth and their count.
///
/// # Errors
/// Any file that cannot be written.
pub(crate) fn write_images_and_targets(
    s: &Scenario,
    table: &ArcTable,
    out: &Path,
    world: &dyn Fn([f64; 3]) -> [f64; 3],
    progress: &(dyn Fn(SimProgress) + Sync),
) -> Result<(Vec<TrueTarget>, usize), SimError> {
    let t = &s.tunnel;
    // images
    for im in &s.images {
        let depth = s.cameras.iter().find(|c| c.0 == im.camera_name).map_or(BitDepth::U16, |c| c.2);
        // an 8-bit camera exposes longer, so the lining fills its range (times
        // the scenario's exposure: 1 but for a second epoch's)
        let gain = if depth == BitDepth::U8 { 2.5 } else { 1.0 };
        let params = RenderParams { bit_depth: depth, gain: gain * s.render.gain, ..s.render };
        let desc = serde_json::to_string(&ImageDescription {
            camera: im.camera_name.clone(),
            layout: "columns are scan lines, rows are sensor pixels".into(),
            lines: im.lines,
            pixels: im.camera.pixels,
            tunnelrecon_image: im.id.clone(),
        })
        .map_err(|e| SimError::Io {
            path: out.join(format!("images/{}.tif", im.id)),
            source: std::io::Error::other(e),
        })?;
        let path = out.join(format!("images/{}.tif", im.id));
        if let Some(dir) = path.parent() {
            std::fs::create_dir_all(dir).map_err(|source| SimError::Io { path: path.clone(), source })?;
        }
        render_tiff(&path, t, table, &s.features, im, &params, &desc, &|lines| {
            progress(SimProgress::Image { id: im.id.clone(), lines, total: im.lines })
        })?;
    }
    // targets: picked with noise
    let mut rng = Rng::derive(s.seed, 0x7a59);
    let mut targets_truth = Vec::new();
    let mut n_targets = 0;
    for im in &s.images {
        let mut csv = String::from("id,image_row,image_col,x,y,z,role\n");
        for tg in &s.features.targets {
            let Some((_, img, control)) = s.target_roles.iter().find(|r| r.0 == tg.id) else { continue };
            if img != &im.id {
                continue;
            }
            let Some((i, k)) = true_pixel_of(s, table, im, tg.centre[0], tg.centre[1]) else { continue };
            let (p, _) = t.lining_at_sigma(table, tg.centre[1], tg.centre[0]);
            let w = world(t.to_world(p[0], tg.centre[1], p[1]));
            targets_truth.push(picked_target(s, &mut rng, &mut csv, tg, &im.id, *control, (i, k), w));
            n_targets += 1;
        }
        write_file(&out.join(format!("targets/{}.csv", im.id)), csv.as_bytes())?;
    }
    // the features' true pixels, one measure pixel file per image
    for im in &s.images {
        let csv = feature_pixels(s, table, im);
        write_file(&out.join(format!("truth/pixels/{}.csv", im.id)), csv.as_bytes())?;
    }
    Ok((targets_truth, n_targets))
}

/// truth/truth.json and, on a curved tunnel, truth/centre_line.csv.
pub(crate) fn write_truth(out: &Path, truth: &Truth) -> Result<(), SimError> {
    if let Some(line) = &truth.centre_line {
        // the true centre line as an `[axis] file` (docs/profile.md)
        let mut csv = String::from("chainage_m,x,y,z\n");
        for p in line {
            let _ = writeln!(csv, "{:.4},{:.4},{:.4},{:.4}", p[0], p[1], p[2], p[3]);
        }
        write_file(&out.join("truth/centre_line.csv"), csv.as_bytes())?;
    }
    let truth_path = out.join("truth/truth.json");
    let text = serde_json::to_string_pretty(truth)
        .map_err(|e| SimError::Io { path: truth_path.clone(), source: std::io::Error::other(e) })?;
    write_file(&truth_path, text.as_bytes())?;
    Ok(())
}

/// A target as the crew picked it: its pixel with pick noise and its world
/// point with survey noise (`csv` gains its row), and its truth.
#[allow(clippy::too_many_arguments)]
pub(crate) fn picked_target(
    s: &Scenario,
    rng: &mut Rng,
    csv: &mut String,
    tg: &crate::features::CircleTarget,
    image: &str,
    control: bool,
    (i, k): (f64, f64),
    w: [f64; 3],
) -> TrueTarget {
    let (pi, pk) = (i + rng.gauss(0.0, s.pick_noise_px), k + rng.gauss(0.0, s.pick_noise_px));
    let pw = [
        w[0] + rng.gauss(0.0, s.target_noise_m),
        w[1] + rng.gauss(0.0, s.target_noise_m),
        w[2] + rng.gauss(0.0, s.target_noise_m),
    ];
    let role = if control { "control" } else { "check" };
    let _ = writeln!(csv, "{},{:.3},{:.3},{:.4},{:.4},{:.4},{}", tg.id, pi, pk, pw[0], pw[1], pw[2], role);
    TrueTarget {
        id: tg.id.clone(),
        image: image.to_string(),
        role: role.into(),
        image_row: i,
        image_col: k,
        world: w,
        sigma_m: tg.centre[0],
        chainage_m: tg.centre[1],
        picked_image_row: pi,
        picked_image_col: pk,
        picked_world: pw,
    }
}

/// survey.toml's `[cameras.NAME]` table.
pub(crate) fn camera_toml(name: &str, c: &crate::camera::TrueCamera, depth: BitDepth) -> String {
    format!(
        "[cameras.{name}]\npixels = {}\npixel_pitch_um = {:?}\nfocal_length_mm = {:?}\nprincipal_point_px = {:?}\nk1 = {:?}\nk2 = {:?}\npixel_direction = \"{}\"\nbit_depth = {}\n",
        c.pixels,
        c.pixel_pitch_um,
        c.focal_length_mm,
        c.principal_point_px,
        c.k1,
        c.k2,
        if c.ccw { "ccw" } else { "cw" },
        8 * depth.bytes()
    )
}

/// The true (noise-free) pixels of the features an image sees whole, as a
/// `measure` pixel file: each crack's vertices (polyline = the crack id),
/// each gauge bar's centreline at 5 mm steps 5 mm in from its ends
/// (polyline `gauge-<width>mm`, on the image that holds the gauge), the
/// square's corners in order around it (polyline `square-<n>`).
pub fn feature_pixels(s: &Scenario, table: &ArcTable, im: &ImageSpec) -> String {
    let mut csv = String::from("# true pixels of the simulated features (truth/truth.json has their widths and lengths)\nid,image_row,image_col,polyline\n");
    let mut emit = |name: &str, pts: &[[f64; 2]]| {
        let px: Option<Vec<(f64, f64)>> = pts.iter().map(|p| true_pixel_of(s, table, im, p[0], p[1])).collect();
        if let Some(px) = px {
            for (j, (i, k)) in px.iter().enumerate() {
                let _ = writeln!(csv, "{name}.{j},{i:.3},{k:.3},{name}");
            }
        }
    };
    for k in &s.features.cracks {
        emit(&k.id, &k.polyline);
    }
    for (n, m) in s.features.marks.iter().enumerate() {
        let w = m.sigma1_m - m.sigma0_m;
        if (m.c1_m - m.c0_m - 0.05).abs() < 1e-9 {
            let sc = 0.5 * (m.sigma0_m + m.sigma1_m);
            let pts: Vec<[f64; 2]> = (0..=8).map(|q| [sc, m.c0_m + 0.005 + 0.005 * q as f64]).collect();
            emit(&format!("gauge-{:.1}mm", w * 1e3), &pts);
        } else if (w - 0.2).abs() < 1e-9 {
            let c = [[m.sigma0_m, m.c0_m], [m.sigma1_m, m.c0_m], [m.sigma1_m, m.c1_m], [m.sigma0_m, m.c1_m]];
            emit(&format!("square-{n}"), &c);
        }
    }
    csv
}

/// survey.toml's first part: a comment, the name, the blocks, a curved axis
/// (`[axis] model = "curve"`) when `curved`, the cloud and the profile.
pub(crate) fn survey_toml_head(
    comment: &str,
    name: &str,
    block_length_m: f64,
    curved: bool,
    cloud_files: &[String],
) -> String {
    let mut t = String::new();
    let _ = writeln!(t, "{comment}");
    let _ = writeln!(t, "name = \"{name}\"");
    let _ = writeln!(t, "block_length_m = {block_length_m:?}\n");
    if curved {
        // sections normal to the fitted centre line (docs/profile.md)
        let _ = writeln!(t, "[axis]\nmodel = \"curve\"\n");
    }
    let files: Vec<String> = cloud_files.iter().map(|f| format!("\"{f}\"")).collect();
    let _ = writeln!(t, "[cloud]\nfiles = [{}]\n", files.join(", "));
    let _ = writeln!(t, "[profile]\nmodel = \"ellipse\"\nslice_width_m = 0.1\nsections_per_block = 6\n");
    t
}

/// survey.toml's `[output]` table.
pub(crate) const SURVEY_TOML_OUTPUT: &str =
    "[output]\nformat = \"laz\"\nevery = 1\nframe = \"world\"\northo_resolution_m = 0.001\n";

fn survey_toml(s: &Scenario, cloud_files: &[String]) -> String {
    survey_toml_with(
        s,
        &format!(
            "# simulated by tunnelrecon simulate --preset {} --seed {}; the truth is in truth/truth.json",
            s.name, s.seed
        ),
        &format!("simulated tunnel ({} preset, seed {})", s.name, s.seed),
        cloud_files,
    )
}

/// survey.toml with its comment and name: the head, the cameras, the
/// images (with the crew's chainage and line-step errors), the output.
pub(crate) fn survey_toml_with(s: &Scenario, comment: &str, name: &str, cloud_files: &[String]) -> String {
    let mut t = survey_toml_head(comment, name, s.block_length_m, s.tunnel.curve.is_some(), cloud_files);
    for (name, c, depth) in &s.cameras {
        let _ = writeln!(t, "{}", camera_toml(name, c, *depth));
    }
    for im in &s.images {
        let _ = writeln!(
            t,
            "[[images]]\nid = \"{}\"\nfile = \"images/{}.tif\"\ncamera = \"{}\"\nblock = {}\nline_step_m = {:?}\nchainage_start_m = {:.3}\ntargets = \"targets/{}.csv\"\n",
            im.id,
            im.id,
            im.camera_name,
            im.block,
            (im.line_step_m * (1.0 + s.line_step_error) * 1e9).round() / 1e9,
            im.chainage_start_m + s.chainage_start_error_m,
            im.id
        );
    }
    t.push_str(SURVEY_TOML_OUTPUT);
    t
}

/// The true centre line every metre (and at the tunnel's end): `[chainage_m, x, y, z]`.
pub fn centre_line(t: &TrueTunnel) -> Vec<[f64; 4]> {
    let n = t.length_m.ceil() as usize;
    (0..=n)
        .map(|k| {
            let c = (k as f64).min(t.length_m);
            let p = t.to_world(0.0, c, 0.0);
            [c, p[0], p[1], p[2]]
        })
        .collect()
}

/// The truth of a simulated survey (DIR/truth/truth.json).
/// The scenario's 20 cm squares (its 0.2 m wide marks), their corners in
/// world coordinates in order around each square.
pub(crate) fn true_squares(s: &Scenario, table: &ArcTable) -> Vec<TrueSquare> {
    s.features
        .marks
        .iter()
        .filter(|m| (m.sigma1_m - m.sigma0_m - 0.2).abs() < 1e-9)
        .map(|m| TrueSquare { side_m: 0.2, rect_sigma_c: *m, corners_world: rect_corners_world(&s.tunnel, table, m) })
        .collect()
}

/// A surface rectangle's corners in world coordinates, in order around it.
fn rect_corners_world(t: &TrueTunnel, table: &ArcTable, r: &Rect) -> [[f64; 3]; 4] {
    let c = [[r.sigma0_m, r.c0_m], [r.sigma1_m, r.c0_m], [r.sigma1_m, r.c1_m], [r.sigma0_m, r.c1_m]];
    c.map(|p| {
        let (q, _) = t.lining_at_sigma(table, p[1], p[0]);
        t.to_world(q[0], p[1], q[1])
    })
}

pub(crate) fn truth_of(s: &Scenario, table: &ArcTable, targets: Vec<TrueTarget>) -> Truth {
    let t = &s.tunnel;
    let (axis, right, up) = t.basis();
    let sections: Vec<_> = (0..=(t.length_m * 2.0) as usize).map(|k| t.section(k as f64 * 0.5)).collect();
    let sensors = s
        .images
        .iter()
        .map(|im| {
            let cam = &im.camera;
            let b0 = cam.beta(&im.pose, 0.0).to_degrees();
            let b1 = cam.beta(&im.pose, cam.pixels as f64).to_degrees();
            (
                im.id.clone(),
                TrueSensor {
                    camera: im.camera_name.clone(),
                    block: im.block,
                    x_s_m: im.pose.x_s_m,
                    y_s_m: im.pose.y_s_m,
                    theta_deg: im.pose.theta_rad.to_degrees(),
                    beta0_deg: b0,
                    beta1_deg: b1,
                    chainage_start_m: im.chainage_start_m,
                    line_step_m: im.line_step_m,
                    lines: im.lines,
                    sensor_world_first_line: t.to_world(im.pose.x_s_m, im.chainage_start_m, im.pose.y_s_m),
                    intrinsics: *cam,
                },
            )
        })
        .collect();
    // check pixels: a 9 x 9 grid per image with the true world points
    let mut checks = Vec::new();
    for im in &s.images {
        for a in 0..9 {
            for b in 0..9 {
                let i = (im.camera.pixels - 1) as f64 * (0.05 + 0.9 * a as f64 / 8.0);
                let k = (im.lines - 1) as f64 * (0.05 + 0.9 * b as f64 / 8.0);
                if let Some(w) = true_world_of_pixel(s, table, im, i, k) {
                    checks.push(CheckPixel { image: im.id.clone(), image_row: i, image_col: k, world: w });
                }
            }
        }
    }
    let cracks = s
        .features
        .cracks
        .iter()
        .map(|k| {
            let world: Vec<[f64; 3]> = k
                .polyline
                .iter()
                .map(|p| {
                    let (q, _) = t.lining_at_sigma(table, p[1], p[0]);
                    t.to_world(q[0], p[1], q[1])
                })
                .collect();
            let len3d: f64 =
                world.windows(2).map(|w| ((0..3).map(|j| (w[1][j] - w[0][j]).powi(2)).sum::<f64>()).sqrt()).sum();
            TrueCrack {
                id: k.id.clone(),
                width_mm: k.width_m * 1e3,
                length_surface_m: k.length_m(),
                length_3d_m: len3d,
                polyline_sigma_c: k.polyline.clone(),
                polyline_world: world,
            }
        })
        .collect();
    let squares = true_squares(s, table);
    let bars = s
        .features
        .marks
        .iter()
        .filter(|m| (m.c1_m - m.c0_m - 0.05).abs() < 1e-9)
        .map(|m| GaugeBar {
            width_mm: (m.sigma1_m - m.sigma0_m) * 1e3,
            length_mm: 50.0,
            rect_sigma_c: *m,
            corners_world: rect_corners_world(t, table, m),
        })
        .collect();
    Truth {
        schema_version: TRUTH_SCHEMA_VERSION,
        preset: s.name.to_string(),
        seed: s.seed,
        conventions: "section coordinates (x right, y up) relative to the true lining centre on the true axis; chainage from tunnel.origin_world; sigma: arc length ccw along the mean profile from its bottom (the invert)".into(),
        tunnel: t.clone(),
        frame: TruthFrame { origin_world: t.origin_world, axis, right, up, chainage_at_origin_m: 0.0 },
        block_length_m: s.block_length_m,
        sections,
        sensors,
        targets,
        check_pixels: checks,
        cracks,
        squares,
        gauge: Gauge { bars },
        ring_joints: s.features.ring_joints.clone(),
        longitudinal_joints: s.features.longitudinal_joints.clone(),
        lining: lining_truth(s),
        centre_line: t.curve.map(|_| centre_line(t)),
        vehicle: None,
        epoch: None,
        survey_errors: SurveyErrors {
            chainage_start_m: s.chainage_start_error_m,
            line_step_relative: s.line_step_error,
            pick_noise_px: s.pick_noise_px,
            target_noise_m: s.target_noise_m,
        },
    }
}
