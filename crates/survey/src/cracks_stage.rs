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
use tunnelrecon_cracks::windows::{detect_windowed, WindowParams};
use tunnelrecon_cracks::{CrackError, Image, Line, Params};
use tunnelrecon_geometry::P3;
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

/// A crack found on a block's orthophoto, on the lining.
#[derive(Debug, Clone)]
pub struct FoundCrack {
    /// the block
    pub block: usize,
    /// the centreline on the ortho (pixels) and its widths (mm, at the
    /// lining's metric scale)
    pub line: Line,
    /// the centreline in the world (vertices off the lofted lining's feet left out)
    pub world: Vec<P3>,
    /// the widths at the vertices of `world` (mm, NaN where none)
    pub widths_on_lining_mm: Vec<f64>,
    /// 3D length (m)
    pub length_m: f64,
    /// chainage and arc ranges (m)
    pub chainage_m: [f64; 2],
    /// arc range (m)
    pub arc_m: [f64; 2],
}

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

/// 3D length of a world polyline.
pub fn length_3d(w: &[P3]) -> f64 {
    w.windows(2).map(|s| (0..3).map(|k| (s[1][k] - s[0][k]).powi(2)).sum::<f64>().sqrt()).sum()
}

/// The lining's length per ortho pixel across a crack at vertex `k` of
/// `pts` (1 on a prismatic ortho: its rows and columns are arc and
/// chainage at the resolution; a lofted ortho's columns stretch where the
/// lining changes along the chainage).
fn across_scale(surface: &OrthoSurface, pts: &[[f64; 2]], k: usize) -> f64 {
    let OrthoSurface::Lofted(g) = surface else { return 1.0 };
    let (a, b) = (pts[k.saturating_sub(1)], pts[(k + 1).min(pts.len() - 1)]);
    let (dr, dc) = (b[0] - a[0], b[1] - a[1]);
    let n = dr.hypot(dc);
    let Some([sr, sc]) = g.metric_at(pts[k][0], pts[k][1]) else { return 1.0 };
    if n == 0.0 {
        return 1.0;
    }
    // across = the tangent turned by 90 degrees
    let (ar, ac) = (-dc / n, dr / n);
    (ar * sr).hypot(ac * sc)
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
        for mut line in d.cracks {
            let scale: Vec<f64> = (0..line.points.len()).map(|i| across_scale(surface, &line.points, i)).collect();
            for (w, s) in line.widths_mm.iter_mut().zip(&scale) {
                *w *= s;
            }
            if scale.iter().any(|s| *s != 1.0) {
                tunnelrecon_cracks::summarise_widths(&mut line);
            }
            // the vertices on the lining (a lofted lining ends at its feet)
            let (world, widths_on): (Vec<P3>, Vec<f64>) = line
                .points
                .iter()
                .zip(&line.widths_mm)
                .filter_map(|(q, w)| surface.pixel_to_world(q[0], q[1]).map(|p| (p, *w)))
                .unzip();
            let ac: Vec<(f64, f64)> = line.points.iter().map(|q| surface.arc_chainage(q[0], q[1])).collect();
            let range = |f: &dyn Fn(&(f64, f64)) -> f64| {
                ac.iter().map(f).fold([f64::INFINITY, f64::NEG_INFINITY], |r, v| [r[0].min(v), r[1].max(v)])
            };
            cracks.push(FoundCrack {
                block: *k,
                length_m: length_3d(&world),
                world,
                widths_on_lining_mm: widths_on,
                chainage_m: range(&|x| x.1),
                arc_m: range(&|x| x.0),
                line,
            });
        }
        joints_of.push(d.joints);
    }
    Ok((cracks, joints_of))
}

/// How many of each block's cracks (the longest) get a close-up.
pub const FIGURE_CRACKS: usize = 3;

/// The close-up's file name in DIR of crack `i` (cracks.csv's `crack`).
pub fn crack_figure_name(i: usize) -> String {
    format!("crack-{i:04}.png")
}

/// The ortho around a crack's centreline (`pts`, `[row, col]`), 8-bit
/// stretched between its 1st and 99th percentiles (no-data 0 left out),
/// the centreline blended red at half strength over it so that the crack
/// stays visible; at most [`CLOSE_UP_PX`] on a side (box means of a whole
/// factor) from at most [`CLOSE_UP_READ_PX`] of the ortho on a side.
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

/// The ortho window `(row0, col0, rows, cols)` of a close-up of `pts`
/// (`[row, col]`): their extent with a margin, the short side at least a
/// third of the long one, at most [`CLOSE_UP_READ_PX`] a side.
pub(crate) fn close_up_window(pts: &[[f64; 2]]) -> (i64, i64, u32, u32) {
    const MARGIN: f64 = 24.0;
    let lo = |k: usize| pts.iter().map(|p| p[k]).fold(f64::INFINITY, f64::min);
    let hi = |k: usize| pts.iter().map(|p| p[k]).fold(f64::NEG_INFINITY, f64::max);
    // the short side at least a third of the long one: a straight crack
    // keeps some of the lining around it
    let (h0, w0) = (hi(0) - lo(0) + 2.0 * MARGIN, hi(1) - lo(1) + 2.0 * MARGIN);
    let (mr, mc) = (MARGIN + (w0 / 3.0 - h0).max(0.0) / 2.0, MARGIN + (h0 / 3.0 - w0).max(0.0) / 2.0);
    let (r0, c0) = ((lo(0) - mr).floor() as i64, (lo(1) - mc).floor() as i64);
    let rows = ((hi(0) + mr).ceil() as i64 - r0).clamp(1, CLOSE_UP_READ_PX) as u32;
    let cols = ((hi(1) + mc).ceil() as i64 - c0).clamp(1, CLOSE_UP_READ_PX) as u32;
    (r0, c0, rows, cols)
}

/// A close-up of the ortho `window` (see [`close_up_window`]): box means
/// of a whole factor to at most [`CLOSE_UP_PX`] a side, stretched between
/// the 1st and 99th percentiles (no-data 0 left out), each of `lines`
/// (`[row, col]` in the ortho) blended red at half strength. Returns
/// `(width, height, rgb)`.
pub(crate) fn render_close_up(
    win: &mut tunnelrecon_raster::TiffWindows,
    window: (i64, i64, u32, u32),
    lines: &[&[[f64; 2]]],
) -> Result<(usize, usize, Vec<u8>), tunnelrecon_raster::RasterError> {
    let (r0, c0, rows, cols) = window;
    let v = win.read_window(r0, c0, rows, cols)?;
    let f = (rows.max(cols) as usize).div_ceil(CLOSE_UP_PX).max(1);
    let (h, w) = ((rows as usize).div_ceil(f), (cols as usize).div_ceil(f));
    let mut mean = vec![0f64; h * w];
    for y in 0..h {
        for x in 0..w {
            let (mut s, mut n) = (0.0, 0usize);
            for yy in y * f..((y + 1) * f).min(rows as usize) {
                for xx in x * f..((x + 1) * f).min(cols as usize) {
                    let q = v[yy * cols as usize + xx];
                    if q > 0 {
                        s += f64::from(q);
                        n += 1;
                    }
                }
            }
            mean[y * w + x] = if n > 0 { s / n as f64 } else { f64::NAN };
        }
    }
    let mut sorted: Vec<f64> = mean.iter().copied().filter(|m| m.is_finite()).collect();
    sorted.sort_by(f64::total_cmp);
    let pct = |p: f64| sorted.get(((sorted.len() as f64 - 1.0) * p).round() as usize).copied().unwrap_or(0.0);
    let (a, b) = (pct(0.01), pct(0.99).max(pct(0.01) + 1.0));
    let mut rgb: Vec<u8> = mean
        .iter()
        .flat_map(|m| {
            let g = if m.is_finite() { (255.0 * (m - a) / (b - a)).clamp(0.0, 255.0) as u8 } else { 0 };
            [g; 3]
        })
        .collect();
    for seg in lines.iter().flat_map(|pts| pts.windows(2)) {
        let at = |p: [f64; 2]| [(p[0] - r0 as f64) / f as f64, (p[1] - c0 as f64) / f as f64];
        let (p, q) = (at(seg[0]), at(seg[1]));
        let n = ((q[0] - p[0]).hypot(q[1] - p[1]) / 0.5).ceil().max(1.0) as usize;
        for s in 0..=n {
            let t = s as f64 / n as f64;
            let (y, x) = ((p[0] + t * (q[0] - p[0])).floor(), (p[1] + t * (q[1] - p[1])).floor());
            if y >= 0.0 && x >= 0.0 && (y as usize) < h && (x as usize) < w {
                let o = 3 * (y as usize * w + x as usize);
                rgb[o] = rgb[o] / 2 + 127;
                rgb[o + 1] /= 2;
                rgb[o + 2] /= 2;
            }
        }
    }
    Ok((w, h, rgb))
}

/// The close-up's largest side (px).
pub const CLOSE_UP_PX: usize = 1024;
/// The most of the ortho a close-up reads on a side (px).
const CLOSE_UP_READ_PX: i64 = 6000;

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
    let (sr, sc) = (h as f64 / height_px.max(1) as f64, w as f64 / width_px.max(1) as f64);
    let k = 255.0 / img.saturation as f32;
    let mut rgb: Vec<u8> = img.data.iter().flat_map(|v| [(v * k) as u8; 3]).collect();
    let mut draw = |pts: &[[f64; 2]], colour: [u8; 3]| {
        for seg in pts.windows(2) {
            let (a, b) = ([seg[0][0] * sr, seg[0][1] * sc], [seg[1][0] * sr, seg[1][1] * sc]);
            let n = ((b[0] - a[0]).hypot(b[1] - a[1]) / 0.5).ceil().max(1.0) as usize;
            for q in 0..=n {
                let t = q as f64 / n as f64;
                let (r, c) = (a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1]));
                // 2 px wide
                for (dr, dc) in [(0.0, 0.0), (0.5, 0.0), (0.0, 0.5), (0.5, 0.5)] {
                    let (y, x) = ((r + dr).floor(), (c + dc).floor());
                    if y >= 0.0 && x >= 0.0 && (y as usize) < h && (x as usize) < w {
                        let o = 3 * (y as usize * w + x as usize);
                        rgb[o..o + 3].copy_from_slice(&colour);
                    }
                }
            }
        }
    };
    for j in joints {
        draw(&j.points, [40, 90, 255]);
    }
    for c in cracks {
        draw(&c.points, [255, 30, 30]);
    }
    tunnelrecon_raster::write_png_rgb8(path, w as u32, h as u32, &rgb)
        .map_err(|e| SurveyError::Write { path: path.to_path_buf(), source: std::io::Error::other(e.to_string()) })
}
