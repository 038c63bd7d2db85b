//! `measure`: pixels of a calibrated image (or of a block's orthophoto) to
//! world points, polylines with their 3D length and crack widths, square
//! checks; CSV, GeoJSON and PLY out.
//!
//! The pixel file: `id,image_row,image_col[,polyline]` (a header, then one
//! pixel per line; `#` comments). Pixels with the same `polyline` value form
//! a polyline in file order.

use crate::csv::field;
use crate::output::write_atomic;
use crate::SurveyError;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use tunnelrecon_geometry::P3;
use tunnelrecon_recon::measure::{
    crack_widths, length_m, square_check, CrackWidth, LineScanImage, OrthoImage, SurfaceImage,
};
use tunnelrecon_rundir::{
    LineString, MeasureRecord, PolylineFeature, PolylineProperties, RunDir, SquareProperties, WidthProperties,
    SCHEMA_VERSION,
};

/// What the pixels are on.
#[derive(Debug, Clone)]
pub enum Target {
    /// a calibrated image of the run, by id
    Image(String),
    /// the orthophoto of a block
    Ortho(usize),
}

/// A `measure` request.
#[derive(Debug, Clone)]
pub struct Request {
    /// the run folder
    pub run_dir: PathBuf,
    /// the image or orthophoto
    pub target: Target,
    /// the pixel file
    pub pixels: PathBuf,
    /// the output folder
    pub out: PathBuf,
    /// polylines that are square targets (four corners in order): checked, not measured as cracks
    pub squares: Vec<String>,
    /// the cracks' floor darkness, when known (else estimated per crack)
    pub contrast: Option<f64>,
}

/// One pixel as read.
#[derive(Debug, Clone)]
pub struct PixelRow {
    /// id
    pub id: String,
    /// row
    pub row: f64,
    /// column
    pub col: f64,
    /// polyline, if any
    pub polyline: Option<String>,
    /// line in the file
    pub line: usize,
}

/// A measured polyline.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Polyline {
    /// name
    pub name: String,
    /// world vertices
    pub world: Vec<P3>,
    /// 3D length (m)
    pub length_m: f64,
    /// crack widths (not for squares)
    pub widths: Option<CrackWidth>,
    /// square check: sides and diagonals (m)
    pub square: Option<([f64; 4], [f64; 2])>,
}

/// A pixel and the world point it sees.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct MeasuredPoint {
    /// the pixel's id
    pub id: String,
    /// its row (sensor pixel, or orthophoto row)
    pub image_row: f64,
    /// its column (scan line, or orthophoto column)
    pub image_col: f64,
    /// its polyline, if any
    pub polyline: Option<String>,
    /// the world point (m)
    pub world: P3,
}

/// What `measure` found.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Measurement {
    /// the pixels and their world points
    pub points: Vec<MeasuredPoint>,
    /// the polylines
    pub polylines: Vec<Polyline>,
}

/// Read the pixel file, checking it against an image of `rows` x `cols`.
///
/// # Errors
/// Missing file, unknown or missing columns, bad numbers, duplicate ids,
/// pixels outside the image — each naming the file and line.
pub fn read_pixels(path: &Path, rows: u32, cols: u32) -> Result<Vec<PixelRow>, SurveyError> {
    let mut t = crate::csv::Table::read(
        path,
        &["id", "image_row", "image_col"],
        &["polyline"],
        "id,image_row,image_col[,polyline]",
    )?;
    let (ci, cr, cc) = (t.col("id").unwrap_or(0), t.col("image_row").unwrap_or(1), t.col("image_col").unwrap_or(2));
    let cp = t.col("polyline");
    let need = ci.max(cr).max(cc) + 1;
    let mut out = Vec::new();
    for (line, f) in std::mem::take(&mut t.rows) {
        t.check_len(line, &f, need)?;
        let id = t.unique_id(line, &f[ci], "id")?;
        let (row, col) = (t.num(line, &f, cr, "image_row")?, t.num(line, &f, cc, "image_col")?);
        t.pixel_in(line, &format!("id {id}"), (row, col), rows, cols)?;
        let polyline = cp.and_then(|k| f.get(k)).filter(|s| !s.is_empty()).cloned();
        out.push(PixelRow { id, row, col, polyline, line });
    }
    if out.is_empty() {
        return Err(t.bad(
            t.header_line,
            "no pixels after the header".into(),
            "a line id,image_row,image_col per pixel",
        ));
    }
    Ok(out)
}

fn measure_on(img: &dyn SurfaceImage, px: &[PixelRow], req: &Request) -> Result<Measurement, SurveyError> {
    let mut points = Vec::new();
    for p in px {
        let w = img.world_of(p.row, p.col).ok_or_else(|| SurveyError::PixelMisses {
            path: req.pixels.clone(),
            line: p.line,
            id: p.id.clone(),
            row: p.row,
            col: p.col,
        })?;
        points.push(MeasuredPoint {
            id: p.id.clone(),
            image_row: p.row,
            image_col: p.col,
            polyline: p.polyline.clone(),
            world: w,
        });
    }
    // polylines in order of first appearance
    let mut order: Vec<String> = Vec::new();
    let mut groups: BTreeMap<String, Vec<usize>> = BTreeMap::new();
    for (k, p) in px.iter().enumerate() {
        if let Some(name) = &p.polyline {
            if !groups.contains_key(name) {
                order.push(name.clone());
            }
            groups.entry(name.clone()).or_default().push(k);
        }
    }
    for s in &req.squares {
        match groups.get(s) {
            None => {
                return Err(SurveyError::CommandLine {
                    option: "--square",
                    found: format!("{s:?}, no polyline of that name in {}", req.pixels.display()),
                    expected: format!(
                        "a polyline of the pixel file (its polylines: {})",
                        if order.is_empty() { "none".to_string() } else { order.join(", ") }
                    ),
                })
            }
            Some(v) if v.len() != 4 => {
                return Err(SurveyError::Line {
                    path: req.pixels.clone(),
                    line: px[v[0]].line,
                    found: format!("square {s} with {} corners", v.len()),
                    expected: "4 corners, in order around the square".into(),
                })
            }
            _ => {}
        }
    }
    let polylines = order
        .iter()
        .map(|name| {
            let idx = &groups[name];
            let world: Vec<P3> = idx.iter().map(|&k| points[k].world).collect();
            let verts: Vec<[f64; 2]> = idx.iter().map(|&k| [px[k].row, px[k].col]).collect();
            let is_square = req.squares.contains(name);
            Polyline {
                name: name.clone(),
                length_m: length_m(&world),
                widths: (!is_square && verts.len() >= 2).then(|| crack_widths(img, &verts, req.contrast)),
                square: is_square.then(|| square_check(&[world[0], world[1], world[2], world[3]])),
                world,
            }
        })
        .collect();
    Ok(Measurement { points, polylines })
}

fn mm(v: f64) -> String {
    if v.is_finite() {
        format!("{:.3}", v * 1e3)
    } else {
        String::new()
    }
}

/// Write the outputs into `out` (atomically, each file).
fn write_outputs(m: &Measurement, out: &Path, source: &str) -> Result<Vec<PathBuf>, SurveyError> {
    let mut files = Vec::new();
    let mut put = |name: &str, text: String| -> Result<(), SurveyError> {
        let p = out.join(name);
        write_atomic(&p, text.as_bytes())?;
        files.push(p);
        Ok(())
    };
    let mut s = String::from("id,image_row,image_col,polyline,x,y,z\n");
    for MeasuredPoint { id, image_row: r, image_col: c, polyline: pl, world: w } in &m.points {
        let (id, pl) = (field(id), field(pl.as_deref().unwrap_or("")));
        let _ = writeln!(s, "{id},{r},{c},{pl},{:.4},{:.4},{:.4}", w[0], w[1], w[2]);
    }
    put("points.csv", s)?;
    let mut s = String::from("polyline,n_vertices,length_m,width_mean_mm,width_std_mm,footprint_mm,contrast,kind\n");
    for p in &m.polylines {
        let (wm, ws, fp, k) = match &p.widths {
            Some(w) => (
                mm(w.mean_m),
                mm(w.std_m),
                mm(w.footprint_m),
                if w.contrast.is_finite() { format!("{:.3}", w.contrast) } else { String::new() },
            ),
            None => Default::default(),
        };
        let kind = if p.square.is_some() { "square" } else { "crack" };
        let _ = writeln!(s, "{},{},{:.4},{wm},{ws},{fp},{k},{kind}", field(&p.name), p.world.len(), p.length_m);
    }
    put("polylines.csv", s)?;
    let mut s = String::from("polyline,vertex,width_mm,peak_darkness,footprint_mm,centre_offset_mm,note\n");
    for p in &m.polylines {
        if let Some(w) = &p.widths {
            for (j, v) in w.vertices.iter().enumerate() {
                let pk = if v.peak_darkness.is_finite() { format!("{:.4}", v.peak_darkness) } else { String::new() };
                let _ = writeln!(
                    s,
                    "{},{j},{},{pk},{},{},{}",
                    field(&p.name),
                    mm(v.width_m),
                    mm(v.footprint_m),
                    mm(v.centre_offset_m),
                    field(v.note.unwrap_or(""))
                );
            }
        }
    }
    put("widths.csv", s)?;
    if m.polylines.iter().any(|p| p.square.is_some()) {
        let mut s = String::from("polyline,side_1_mm,side_2_mm,side_3_mm,side_4_mm,diagonal_1_mm,diagonal_2_mm\n");
        for p in &m.polylines {
            if let Some((sd, dg)) = &p.square {
                let _ = writeln!(
                    s,
                    "{},{},{},{},{},{},{}",
                    field(&p.name),
                    mm(sd[0]),
                    mm(sd[1]),
                    mm(sd[2]),
                    mm(sd[3]),
                    mm(dg[0]),
                    mm(dg[1])
                );
            }
        }
        put("squares.csv", s)?;
    }
    // GeoJSON: 3D LineStrings in the survey's world coordinates (a
    // projected CRS, as the survey's; RFC 7946 readers that insist on WGS84
    // need the CRS named by the user)
    let features: Vec<PolylineFeature> = m
        .polylines
        .iter()
        .map(|p| PolylineFeature {
            kind: "Feature".into(),
            geometry: LineString { kind: "LineString".into(), coordinates: p.world.clone() },
            properties: PolylineProperties {
                polyline: p.name.clone(),
                n_vertices: p.world.len(),
                length_m: p.length_m,
                source: source.to_string(),
                widths: p.widths.as_ref().map(|w| WidthProperties {
                    width_mean_mm: finite(w.mean_m * 1e3),
                    width_std_mm: finite(w.std_m * 1e3),
                    footprint_mm: finite(w.footprint_m * 1e3),
                    width_per_vertex_mm: w.vertices.iter().map(|v| finite(v.width_m * 1e3)).collect(),
                }),
                square: p.square.as_ref().map(|(sd, dg)| SquareProperties {
                    sides_mm: sd.map(|v| v * 1e3),
                    diagonals_mm: dg.map(|v| v * 1e3),
                }),
            },
        })
        .collect();
    let gj = MeasureRecord {
        schema_version: SCHEMA_VERSION,
        kind: "FeatureCollection".into(),
        name: "tunnelrecon polylines".into(),
        features,
    };
    let text = serde_json::to_string_pretty(&gj)
        .map_err(|e| SurveyError::Write { path: out.join("polylines.geojson"), source: std::io::Error::other(e) })?;
    put("polylines.geojson", text)?;
    // PLY: the vertices and the polylines' edges (ASCII, double coordinates)
    let nv: usize = m.polylines.iter().map(|p| p.world.len()).sum();
    let ne: usize = m.polylines.iter().map(|p| p.world.len().saturating_sub(1)).sum();
    let mut s = format!(
        "ply\nformat ascii 1.0\ncomment tunnelrecon measure: polylines ({source})\nelement vertex {nv}\nproperty double x\nproperty double y\nproperty double z\nproperty int polyline\nelement edge {ne}\nproperty int vertex1\nproperty int vertex2\nend_header\n"
    );
    for (k, p) in m.polylines.iter().enumerate() {
        for w in &p.world {
            let _ = writeln!(s, "{:.4} {:.4} {:.4} {k}", w[0], w[1], w[2]);
        }
    }
    let mut base = 0;
    for p in &m.polylines {
        for j in 1..p.world.len() {
            let _ = writeln!(s, "{} {}", base + j - 1, base + j);
        }
        base += p.world.len();
    }
    put("polylines.ply", s)?;
    Ok(files)
}

fn finite(v: f64) -> Option<f64> {
    v.is_finite().then_some(v)
}

/// An image's TIFF (named in its error).
fn read_image(file: &Path) -> Result<tunnelrecon_raster::Raster, SurveyError> {
    tunnelrecon_raster::read_tiff(file).map_err(|source| SurveyError::Image {
        path: file.to_path_buf(),
        key: "image",
        source,
    })
}

/// Call `f` with calibrated image `id` of the run folder `run_dir` as a
/// surface image: its sensor record, its TIFF, and, for the measured and
/// design models, the lining lofted through the block's curves.
///
/// # Errors
/// The image is not in the run, its TIFF is unreadable or not the camera's
/// height, the profile's lining cannot be lofted; what `f` returns.
fn on_image<R>(
    run_dir: &Path,
    id: &str,
    f: impl FnOnce(&dyn SurfaceImage) -> Result<R, SurveyError>,
) -> Result<R, SurveyError> {
    let run = RunDir::new(run_dir);
    run.check_image(id)?;
    let record = run.load_sensor(id)?;
    if record.mount.is_some() {
        // a whole-run image: its pixels on the swept lining, back through its inverse
        let lining = std::sync::Arc::new(crate::whole_run::SweptLining::of_run(run_dir)?);
        let img = crate::whole_run::WholeRunImage::load(run_dir, id, lining)?;
        let raster = read_image(&record.image_file)?;
        return f(&crate::whole_run_measure::WholeRunSurface::new(&img, &raster));
    }
    let sensor = crate::mapping::sensor_of(id, &record);
    let file = record.image_file;
    let raster = read_image(&file)?;
    if raster.height != sensor.camera.pixels {
        return Err(SurveyError::ImageMismatch {
            image: file,
            key: "camera.pixels".into(),
            found: format!("{} rows", raster.height),
            expected: format!(
                "{} rows, the pixels of the camera in {}",
                sensor.camera.pixels,
                run.sensor_json(id).display()
            ),
        });
    }
    // the measured model's pixels land on the lining lofted through its curves
    let profile = run.load_profile()?;
    if profile.has_lining_curves() {
        let lining = profile.lofted(record.block, record.frame).map_err(|message| SurveyError::Lining {
            path: run.profile_json(),
            block: record.block,
            message,
        })?;
        f(&LineScanImage::on_lining(&sensor, &raster, std::sync::Arc::new(lining)))
    } else {
        f(&LineScanImage::new(&sensor, &raster))
    }
}

/// The world points of fractional pixels `[row, col]` (row = sensor pixel,
/// col = scan line) of calibrated image `id` of a run folder: what `measure`
/// maps each pixel of its file to. A pixel outside the image (measure's
/// bounds: centres at integers, half a pixel beyond them) or whose ray misses
/// the lining is `None`.
///
/// # Errors
/// As `measure` on an image: the image is not in the run, its TIFF is
/// unreadable or not the camera's height, a lining that cannot be lofted.
pub fn map_pixels(run_dir: &Path, id: &str, pixels: &[[f64; 2]]) -> Result<Vec<Option<P3>>, SurveyError> {
    let run = RunDir::new(run_dir);
    run.check_image(id)?;
    if run.load_sensor(id)?.mount.is_some() {
        // a whole-run image: trajectory x calibrated mounting, onto the lining along the centre line
        let lining = std::sync::Arc::new(crate::whole_run::SweptLining::of_run(run_dir)?);
        let img = crate::whole_run::WholeRunImage::load(run_dir, id, lining)?;
        let (rows, cols) = (img.camera.pixels as f64, tunnelrecon_camera::LinePoses::lines(&img.poses).end);
        return Ok(within(pixels, rows, cols, |r, c| img.world_of(r, c)));
    }
    on_image(run_dir, id, |img| Ok(within(pixels, img.rows() as f64, img.cols() as f64, |r, c| img.world_of(r, c))))
}

/// `world(row, col)` of the pixels inside an image of `rows` x `cols`
/// (measure's bounds: pixel centres at integers, half a pixel beyond them;
/// NaN is outside), `None` for the others.
fn within(pixels: &[[f64; 2]], rows: f64, cols: f64, world: impl Fn(f64, f64) -> Option<P3>) -> Vec<Option<P3>> {
    pixels
        .iter()
        .map(|&[r, c]| {
            let inside = r >= -0.5 && r <= rows - 0.5 && c >= -0.5 && c <= cols - 0.5;
            if inside {
                world(r, c)
            } else {
                None
            }
        })
        .collect()
}

/// Run a measurement.
///
/// # Errors
/// The run folder lacks the stage the target needs, the image id is not in
/// the run, the pixel file is bad, an output cannot be written.
pub fn run(req: &Request) -> Result<(Measurement, Vec<PathBuf>), SurveyError> {
    if let Some(c) = req.contrast {
        if !(c > 0.0 && c <= 1.0) {
            return Err(SurveyError::CommandLine {
                option: "--crack-contrast",
                found: format!("{c}"),
                expected: "the crack floor's relative darkness, in (0, 1]".into(),
            });
        }
    }
    let (m, source) = match &req.target {
        Target::Image(id) => on_image(&req.run_dir, id, |img| {
            let px = read_pixels(&req.pixels, img.rows(), img.cols())?;
            Ok((measure_on(img, &px, req)?, format!("image {id}")))
        })?,
        Target::Ortho(k) => {
            let run = RunDir::new(&req.run_dir);
            // the measured and design models' ortho is developed on the lofted lining
            let g = run.ortho_surface(*k)?;
            let tif = run.ortho_tif(*k);
            let image = |source| SurveyError::Image { path: tif.clone(), key: "ortho", source };
            // only the tiles around the pixels: a block's ortho is up to 0.5 Gpx
            let mut reader = tunnelrecon_raster::TiffWindows::open(&tif).map_err(image)?;
            let info = reader.info();
            let px = read_pixels(&req.pixels, info.height, info.width)?;
            let at: Vec<[f64; 2]> = px.iter().map(|p| [p.row, p.col]).collect();
            let size = [info.height, info.width];
            let (origin, [rows, cols]) = OrthoImage::window_around(&at, g.resolution_m(), size);
            let data = reader.read_window(origin[0] as i64, origin[1] as i64, rows, cols).map_err(image)?;
            let raster = tunnelrecon_raster::Raster { width: cols, height: rows, bits: info.bits, data };
            let img = OrthoImage::window(g, &raster, origin, size);
            (measure_on(&img, &px, req)?, format!("orthophoto of block {k}"))
        }
    };
    let files = write_outputs(&m, &req.out, &source)?;
    Ok((m, files))
}
