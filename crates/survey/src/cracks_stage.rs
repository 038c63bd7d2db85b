//! `cracks RUN`: cracks found on the developed orthophotos of a run, a
//! window at a time (`cracks::windows`), put on the lining in 3D through
//! each ortho's geometry (its sidecar; the lofted lining for the measured
//! and design models).
//!
//! Written into DIR (created; each file atomically): `cracks.csv`
//! (`crack,block,length_m,width_mean_mm,width_max_mm,confidence`, longest
//! first within a block, blocks in order), `cracks.geojson` (3D LineStrings,
//! world, [`CracksRecord`]), `joints.csv` (the long straight joints, by
//! block), `overlay-block-KK.png` (the ortho's preview, cracks red,
//! joints blue) and `crack-NNNN.png`, a close-up of each block's
//! [`FIGURE_CRACKS`] longest cracks (NNNN cracks.csv's `crack`).

use crate::SurveyError;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use tunnelrecon_cracks::figure::{self, close_up_window};
use tunnelrecon_cracks::lining::on_lining;
use tunnelrecon_cracks::windows::{detect_windowed, WindowParams};
use tunnelrecon_cracks::{CrackError, Image, Line, Params};
use tunnelrecon_recon::ortho_lofted::OrthoSurface;
use tunnelrecon_rundir::{CrackFeature, CrackProperties, CracksRecord, LineString, RunDir};

/// The settings of `cracks`.
#[derive(Debug, Clone, Default)]
pub struct CracksParams {
    /// the detector's
    pub detector: Params,
    /// the windows the orthos are read in
    pub windows: WindowParams,
}

impl CracksParams {
    /// The settings of `run`'s cracks stage (`[cracks]`).
    pub fn of_survey(survey: &crate::Survey) -> Self {
        CracksParams {
            detector: Params { high: survey.cracks.high, low: survey.cracks.low, ..Params::default() },
            windows: WindowParams::default(),
        }
    }
}

pub use tunnelrecon_cracks::lining::{length_3d, FoundCrack};

/// What `cracks` found.
#[derive(Debug, Clone, Default)]
pub struct CracksSummary {
    /// the cracks, blocks in order, longest first within a block
    pub cracks: Vec<FoundCrack>,
    /// joints per block: (block, pieces, total length m)
    pub joints: Vec<(usize, usize, f64)>,
    /// the files written
    pub files: Vec<PathBuf>,
}

fn bad(path: &Path, source: CrackError) -> SurveyError {
    SurveyError::Cracks { path: path.to_path_buf(), source }
}

/// Find the cracks on block `block`'s orthophoto (every block's with an
/// ortho when `None`) of `run`, and write them into `out`.
///
/// # Errors
/// A run folder without its orthos (the stage named), an unreadable ortho,
/// a bad setting, or I/O.
pub fn run(
    run: &Path,
    block: Option<usize>,
    out: &Path,
    p: &CracksParams,
    progress: &(dyn Fn(usize, usize, usize) + Sync),
) -> Result<CracksSummary, SurveyError> {
    let rd = RunDir::new(run);
    let profile = rd.load_profile()?;
    let blocks: Vec<usize> = match block {
        Some(k) => {
            if profile.block(k).is_none() {
                return Err(SurveyError::BlockNotInProfile {
                    path: rd.profile_json(),
                    key: "--block".into(),
                    block: k,
                    n_blocks: profile.blocks.len(),
                });
            }
            vec![k]
        }
        None => profile.blocks.iter().map(|b| b.block).filter(|&k| rd.ortho_json(k).is_file()).collect(),
    };
    if blocks.is_empty() {
        return Err(SurveyError::NoOrtho { path: rd.ortho_dir() });
    }
    // read everything before anything is written
    let mut surfaces = Vec::new();
    for &k in &blocks {
        let rec = rd.load_ortho(k)?;
        surfaces.push((k, rec, rd.ortho_surface(k)?));
    }
    let (cracks, joints_of) = find_cracks(&rd, &surfaces, p, progress)?;
    let mut summary = CracksSummary { cracks, ..CracksSummary::default() };
    for ((k, _, surface), joints) in surfaces.iter().zip(&joints_of) {
        let pixel_mm = surface.resolution_m() * 1e3;
        let jl: f64 = joints.iter().map(|j| j.length_px).sum::<f64>() * pixel_mm * 1e-3;
        summary.joints.push((*k, joints.len(), jl));
    }
    // the outputs
    std::fs::create_dir_all(out).map_err(|source| SurveyError::Write { path: out.to_path_buf(), source })?;
    tunnelrecon_core::atomic::remove_stale_temps(out);
    let write = |name: &str, bytes: &[u8]| -> Result<PathBuf, SurveyError> {
        let path = out.join(name);
        tunnelrecon_core::atomic::write_atomic(&path, bytes)
            .map_err(|source| SurveyError::Write { path: path.clone(), source })?;
        Ok(path)
    };
    let fmt = |v: f64, d: usize| if v.is_finite() { format!("{v:.d$}") } else { String::new() };
    let mut csv = String::from("crack,block,length_m,width_mean_mm,width_max_mm,confidence\n");
    let mut features = Vec::new();
    for (i, c) in summary.cracks.iter().enumerate() {
        let _ = writeln!(
            csv,
            "{i},{},{},{},{},{}",
            c.block,
            fmt(c.length_m, 5),
            fmt(c.line.width_mean_mm, 3),
            fmt(c.line.width_max_mm, 3),
            fmt(c.line.confidence, 3)
        );
        let opt = |v: f64| v.is_finite().then_some(v);
        features.push(CrackFeature {
            kind: "Feature".into(),
            geometry: LineString { kind: "LineString".into(), coordinates: c.world.clone() },
            properties: CrackProperties {
                crack: i,
                block: c.block,
                length_m: c.length_m,
                width_mean_mm: opt(c.line.width_mean_mm),
                width_max_mm: opt(c.line.width_max_mm),
                confidence: c.line.confidence,
                chainage_m: c.chainage_m,
                arc_m: c.arc_m,
                width_per_vertex_mm: c.widths_on_lining_mm.iter().map(|w| opt(*w)).collect(),
                ortho_pixels: c.line.points.clone(),
            },
        });
    }
    let geojson = serde_json::to_string_pretty(&CracksRecord::new(features))
        .map_err(|e| SurveyError::Write { path: out.join("cracks.geojson"), source: std::io::Error::other(e) })?;
    let mut joints_csv = String::from("joint,block,length_m,chainage0_m,arc0_m,chainage1_m,arc1_m\n");
    let mut n = 0;
    for ((k, _, s), joints) in surfaces.iter().zip(&joints_of) {
        for j in joints {
            let (a, b) = (j.points[0], j.points[j.points.len() - 1]);
            let ((a0, c0), (a1, c1)) = (s.arc_chainage(a[0], a[1]), s.arc_chainage(b[0], b[1]));
            let _ =
                writeln!(joints_csv, "{n},{k},{:.5},{c0:.4},{a0:.4},{c1:.4},{a1:.4}", j.length_px * s.resolution_m());
            n += 1;
        }
    }
    let mut files = vec![
        write("cracks.csv", csv.as_bytes())?,
        write("cracks.geojson", geojson.as_bytes())?,
        write("joints.csv", joints_csv.as_bytes())?,
    ];
    for ((k, rec, _), joints) in surfaces.iter().zip(&joints_of) {
        let cracks: Vec<&Line> = summary.cracks.iter().filter(|c| c.block == *k).map(|c| &c.line).collect();
        let preview = rd.ortho_dir().join(&rec.preview);
        let path = out.join(format!("overlay-block-{k:02}.png"));
        overlay(&preview, rec.width_px, rec.height_px, &cracks, joints, &path)?;
        files.push(path);
    }
    // a close-up of each block's longest cracks (the report's figure of a crack)
    for (k, rec, _) in &surfaces {
        let tif = rd.ortho_dir().join(&rec.file);
        let mut win = None;
        for (i, c) in summary.cracks.iter().enumerate().filter(|(_, c)| c.block == *k).take(FIGURE_CRACKS) {
            if win.is_none() {
                win = Some(tunnelrecon_raster::TiffWindows::open(&tif).map_err(|source| SurveyError::Image {
                    path: tif.clone(),
                    key: "ortho",
                    source,
                })?);
            }
            let Some(w) = win.as_mut() else { continue };
            let path = out.join(crack_figure_name(i));
            close_up(w, &c.line.points, &path).map_err(|source| SurveyError::Image {
                path: tif.clone(),
                key: "ortho",
                source,
            })?;
            files.push(path);
        }
    }
    summary.files = files;
    Ok(summary)
}

/// A block's ortho record and its surface, as `find_cracks` takes them.
pub type BlockOrtho = (usize, tunnelrecon_rundir::OrthoRecord, OrthoSurface);

/// The cracks (blocks in `surfaces`' order, longest first within a block)
/// and each block's joints found on the orthophotos of `surfaces` of the
/// run `rd`, a window at a time; nothing is written. `change` finds a run's
/// cracks with this where the run has no cracks stage.
///
/// # Errors
/// An unreadable ortho, a bad setting.
pub fn find_cracks(
    rd: &RunDir,
    surfaces: &[BlockOrtho],
    p: &CracksParams,
    progress: &(dyn Fn(usize, usize, usize) + Sync),
) -> Result<(Vec<FoundCrack>, Vec<Vec<Line>>), SurveyError> {
    let mut cracks = Vec::new();
    // each block's joints, in the order of `surfaces`
    let mut joints_of = Vec::new();
    for (k, rec, surface) in surfaces {
        let tif = rd.ortho_dir().join(&rec.file);
        let mut win = tunnelrecon_raster::TiffWindows::open(&tif).map_err(|source| SurveyError::Image {
            path: tif.clone(),
            key: "ortho",
            source,
        })?;
        let info = win.info();
        let saturation = if info.bits == 8 { 255.0 } else { 65535.0 };
        let pixel_mm = surface.resolution_m() * 1e3;
        let mut read_err = None;
        // the orthos' uncovered pixels are 0 (docs/formats.md): no data
        let detector = Params { nodata: Some(0.0), ..p.detector.clone() };
        let d = detect_windowed(
            info.width as usize,
            info.height as usize,
            pixel_mm,
            &detector,
            p.windows,
            // the windows lie inside the image (detect_windowed clips them)
            |r0, c0, w, h| match win.read_window(r0 as i64, c0 as i64, h as u32, w as u32) {
                Ok(v) => Ok(Image { width: w, height: h, saturation, data: v.into_iter().map(f32::from).collect() }),
                Err(e) => {
                    let message = e.to_string();
                    read_err = Some(e);
                    Err(CrackError::Image { path: tif.clone(), message })
                }
            },
            &|done, total| progress(*k, done, total),
        );
        if let Some(source) = read_err {
            return Err(SurveyError::Image { path: tif.clone(), key: "ortho", source });
        }
        let d = d.map_err(|e| bad(&tif, e))?;
        cracks.extend(d.cracks.into_iter().map(|line| on_lining(*k, line, surface)));
        joints_of.push(d.joints);
    }
    Ok((cracks, joints_of))
}

/// The close-up's largest side (px).
pub use tunnelrecon_cracks::figure::CLOSE_UP_PX;

/// How many of each block's cracks (the longest) get a close-up.
pub const FIGURE_CRACKS: usize = 3;

/// The close-up's file name in DIR of crack `i` (cracks.csv's `crack`).
pub fn crack_figure_name(i: usize) -> String {
    format!("crack-{i:04}.png")
}

/// A close-up of the ortho `window` (`tunnelrecon_cracks::figure::close_up_window`),
/// read from `win`: `figure::render_close_up` of its samples, each of
/// `lines` (`[row, col]` in the ortho) blended red. Returns `(width,
/// height, rgb)`.
///
/// # Errors
/// The ortho's read error.
pub(crate) fn render_close_up(
    win: &mut tunnelrecon_raster::TiffWindows,
    window: (i64, i64, u32, u32),
    lines: &[&[[f64; 2]]],
) -> Result<(usize, usize, Vec<u8>), tunnelrecon_raster::RasterError> {
    let v = win.read_window(window.0, window.1, window.2, window.3)?;
    Ok(figure::render_close_up(&v, window, lines))
}

/// The ortho around a crack's centreline (`pts`, `[row, col]`), 8-bit
/// stretched between its 1st and 99th percentiles (no-data 0 left out),
/// the centreline blended red at half strength over it so that the crack
/// stays visible; at most [`CLOSE_UP_PX`] on a side (box means of a whole
/// factor) from at most [`figure::CLOSE_UP_READ_PX`] of the ortho on a side.
fn close_up(
    win: &mut tunnelrecon_raster::TiffWindows,
    pts: &[[f64; 2]],
    path: &Path,
) -> Result<(), tunnelrecon_raster::RasterError> {
    let window = close_up_window(pts);
    let (w, h, rgb) = render_close_up(win, window, &[pts])?;
    // atomic
    tunnelrecon_raster::write_png_rgb8(path, w as u32, h as u32, &rgb)
}

/// The ortho's preview with the cracks drawn red and the joints blue.
fn overlay(
    preview: &Path,
    width_px: u32,
    height_px: u32,
    cracks: &[&Line],
    joints: &[Line],
    path: &Path,
) -> Result<(), SurveyError> {
    let img = tunnelrecon_cracks::read_image(preview).map_err(|e| bad(preview, e))?;
    let (w, h) = (img.width, img.height);
    let rgb = figure::overlay_rgb(&img, width_px, height_px, cracks, joints);
    tunnelrecon_raster::write_png_rgb8(path, w as u32, h as u32, &rgb)
        .map_err(|e| SurveyError::Write { path: path.to_path_buf(), source: std::io::Error::other(e.to_string()) })
}
