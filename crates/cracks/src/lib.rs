//! Cracks found on lining images, with their widths in millimetres.
//!
//! The classical detector (docs/cracks.md):
//! 1. [`filter`]: a multi-scale Hessian ridge filter for dark lines on
//!    `-ln(I)`, scale-normalised, with the gradient term that silences step
//!    edges; tile by tile with a margin.
//! 2. [`trace`]: non-maximum suppression across the ridge (sub-pixel
//!    centre), hysteresis, thinning, 8-connected tracing split at
//!    junctions, spur pruning.
//! 3. Classification: long straight chains (and what lies on their line)
//!    are joints; regular closed-form curves (circle arcs: painted rings,
//!    targets) are dropped; the rest are cracks.
//! 4. Width at each centreline vertex by the area model of
//!    `tunnelrecon_recon::measure::crack_widths` (width = the integral of
//!    the relative darkness across the crack / the crack floor's darkness).
//!
//! On a developed orthophoto, [`lining`] puts a crack on the lining (widths
//! across it at the lining's scale, 3D centreline and length, chainage and
//! arc) and [`figure`] draws the close-ups and overlays as pixels.
//!
//! [`synth`] renders seeded test images with their truth and scores a
//! detection against it.

pub mod figure;
pub mod filter;
pub mod lining;
pub mod nodata;
pub mod synth;
pub mod trace;
pub mod windows;

use std::path::{Path, PathBuf};
use tunnelrecon_geometry::P3;
use tunnelrecon_recon::measure::{crack_widths, SurfaceImage};

/// Errors; each names the file or the parameter.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum CrackError {
    /// An image that cannot be read or used.
    #[error("{}: {message}", path.display())]
    Image {
        /// the file
        path: PathBuf,
        /// what is wrong
        message: String,
    },
    /// A parameter out of range.
    #[error("{name}: {message}")]
    Param {
        /// the option
        name: &'static str,
        /// what is wrong
        message: String,
    },
    /// Writing an output failed.
    #[error("{}: {source}", path.display())]
    Io {
        /// the file
        path: PathBuf,
        /// cause
        source: std::io::Error,
    },
}

/// A grayscale image, intensities as f32, row-major.
#[derive(Debug, Clone)]
pub struct Image {
    /// columns
    pub width: usize,
    /// rows
    pub height: usize,
    /// 255 or 65535
    pub saturation: f64,
    /// `height` rows of `width`
    pub data: Vec<f32>,
}

impl Image {
    /// The `w` x `h` window at row `r0`, column `c0` (inside the image), as
    /// an image: what `windows::detect_windowed` reads from a file, from
    /// memory.
    pub fn window(&self, r0: usize, c0: usize, w: usize, h: usize) -> Image {
        let mut data = Vec::with_capacity(w * h);
        for r in r0..r0 + h {
            data.extend_from_slice(&self.data[r * self.width + c0..r * self.width + c0 + w]);
        }
        Image { width: w, height: h, saturation: self.saturation, data }
    }
}

/// Read an 8- or 16-bit TIFF (one band) or PNG (grey, grey+alpha, RGB,
/// RGBA; colour as the mean of the channels).
///
/// # Errors
/// Unreadable, not TIFF or PNG, other depths, empty.
pub fn read_image(path: &Path) -> Result<Image, CrackError> {
    let bad = |m: String| CrackError::Image { path: path.into(), message: m };
    let mut head = [0u8; 8];
    {
        use std::io::Read;
        let mut f = std::fs::File::open(path).map_err(|e| bad(format!("cannot open: {e}")))?;
        let n = f.read(&mut head).map_err(|e| bad(format!("cannot read: {e}")))?;
        if n == 0 {
            return Err(bad("empty file".into()));
        }
    }
    let img = if head.starts_with(b"\x89PNG") {
        read_png(path).map_err(bad)?
    } else if head.starts_with(b"II") || head.starts_with(b"MM") {
        let r = tunnelrecon_raster::read_tiff(path).map_err(|e| bad(e.to_string()))?;
        Image {
            width: r.width as usize,
            height: r.height as usize,
            saturation: if r.bits == 8 { 255.0 } else { 65535.0 },
            data: r.data.into_iter().map(f32::from).collect(),
        }
    } else if head.starts_with(&[0xFF, 0xD8, 0xFF]) {
        read_jpeg(path).map_err(bad)?
    } else {
        return Err(bad("neither a PNG, a TIFF nor a JPEG (by its first bytes)".into()));
    };
    if img.width < 8 || img.height < 8 {
        return Err(bad(format!(
            "{} x {} pixels: too small to look for cracks (8 x 8 at least)",
            img.width, img.height
        )));
    }
    Ok(img)
}

/// An 8-bit JPEG (baseline or progressive, grey or colour) as its luma.
fn read_jpeg(path: &Path) -> Result<Image, String> {
    use zune_core::colorspace::ColorSpace;
    use zune_core::options::DecoderOptions;
    let bytes = std::fs::read(path).map_err(|e| format!("cannot read: {e}"))?;
    let opts = DecoderOptions::default()
        .jpeg_set_out_colorspace(ColorSpace::Luma)
        .set_max_width(usize::from(u16::MAX))
        .set_max_height(usize::from(u16::MAX));
    let mut dec = zune_jpeg::JpegDecoder::new_with_options(&bytes[..], opts);
    let data = dec.decode().map_err(|e| format!("not a readable JPEG: {e:?}"))?;
    let info = dec.info().ok_or("a JPEG without its frame header")?;
    let (w, h) = (usize::from(info.width), usize::from(info.height));
    if data.len() != w * h {
        return Err(format!("{} samples decoded for {w} x {h} pixels; expected one grey sample each", data.len()));
    }
    Ok(Image { width: w, height: h, saturation: 255.0, data: data.into_iter().map(f32::from).collect() })
}

fn read_png(path: &Path) -> Result<Image, String> {
    let f = std::fs::File::open(path).map_err(|e| format!("cannot open: {e}"))?;
    let mut dec = png::Decoder::new(std::io::BufReader::new(f));
    dec.set_transformations(png::Transformations::EXPAND);
    let mut reader = dec.read_info().map_err(|e| format!("not a readable PNG: {e}"))?;
    let size = reader.output_buffer_size().ok_or("PNG too large for memory")?;
    let mut buf = vec![0u8; size];
    let info = reader.next_frame(&mut buf).map_err(|e| format!("cannot decode the PNG data: {e}"))?;
    let ch = match info.color_type {
        png::ColorType::Grayscale => 1,
        png::ColorType::GrayscaleAlpha => 2,
        png::ColorType::Rgb => 3,
        png::ColorType::Rgba => 4,
        other => return Err(format!("{other:?} PNG after expansion; expected grey or RGB")),
    };
    let colours = if ch >= 3 { 3 } else { 1 };
    let (w, h) = (info.width as usize, info.height as usize);
    let sixteen = info.bit_depth == png::BitDepth::Sixteen;
    let bps = if sixteen { 2 } else { 1 };
    let mut data = Vec::with_capacity(w * h);
    for r in 0..h {
        let line = &buf[r * info.line_size..];
        for c in 0..w {
            let mut s = 0.0f32;
            for k in 0..colours {
                let o = (c * ch + k) * bps;
                s += if sixteen { u16::from_be_bytes([line[o], line[o + 1]]) as f32 } else { line[o] as f32 };
            }
            data.push(s / colours as f32);
        }
    }
    Ok(Image { width: w, height: h, saturation: if sixteen { 65535.0 } else { 255.0 }, data })
}

/// Detector settings (defaults in [`Params::default`]).
#[derive(Debug, Clone)]
pub struct Params {
    /// filter scales (pixels)
    pub sigmas: Vec<f64>,
    /// hysteresis: seed threshold on the response (log-contrast units)
    pub high: f64,
    /// hysteresis: growth threshold
    pub low: f64,
    /// chains with a free end shorter than this (pixels) are spurs
    pub spur_px: usize,
    /// isolated chains shorter than this (pixels) are dropped
    pub min_len_px: usize,
    /// a straight chain at least this long (pixels) is a joint
    pub joint_min_px: f64,
    /// straight: RMS distance to the fitted line at most this (pixels)
    pub joint_rms_px: f64,
    /// chain ends this close (pixels) and heading to each other are joined;
    /// an end this close to another chain's side is extended to it
    pub gap_px: f64,
    /// the value of pixels without data (an ortho's uncovered rows: 0),
    /// filled and kept out of the response (`nodata`); `None`: every pixel
    /// is data
    pub nodata: Option<f32>,
}

impl Default for Params {
    fn default() -> Self {
        Self {
            sigmas: vec![1.0, 1.5, 2.25, 3.4, 5.0, 7.5],
            high: 0.08,
            low: 0.035,
            spur_px: 10,
            min_len_px: 20,
            joint_min_px: 150.0,
            joint_rms_px: 0.8,
            gap_px: 6.0,
            nodata: None,
        }
    }
}

/// One detected crack or joint.
#[derive(Debug, Clone)]
pub struct Line {
    /// sub-pixel centreline `[row, col]`
    pub points: Vec<[f64; 2]>,
    /// length (pixels)
    pub length_px: f64,
    /// width at each vertex of `points` (mm), NaN where not measured
    pub widths_mm: Vec<f64>,
    /// mean of the finite widths (mm)
    pub width_mean_mm: f64,
    /// largest width after a 3-vertex running median (mm)
    pub width_max_mm: f64,
    /// fraction of the centreline with a response above `high`, 0..1
    pub confidence: f64,
}

/// The result on one image.
#[derive(Debug, Clone)]
pub struct Detection {
    /// columns
    pub width: usize,
    /// rows
    pub height: usize,
    /// pixel size (mm)
    pub pixel_mm: f64,
    /// cracks, longest first
    pub cracks: Vec<Line>,
    /// long straight joints, longest first
    pub joints: Vec<Line>,
    /// how many regular curves (rings, targets) were dropped
    pub rings_dropped: usize,
    /// how many bars of crack-width gauge cards (ladders of short, parallel,
    /// equally long straight lines side by side) were dropped
    pub gauge_bars_dropped: usize,
    /// 255 crack, 0 not (empty from [`windows::detect_windowed`])
    pub mask: Vec<u8>,
}

/// The image as a flat lining for the area-model width: rows and columns
/// both at `pixel_m`.
struct Flat<'a> {
    img: &'a Image,
    pixel_m: f64,
}

impl SurfaceImage for Flat<'_> {
    fn rows(&self) -> u32 {
        self.img.height as u32
    }
    fn cols(&self) -> u32 {
        self.img.width as u32
    }
    fn value(&self, row: f64, col: f64) -> Option<f64> {
        let (w, h) = (self.img.width, self.img.height);
        if !(row >= 0.0 && col >= 0.0 && row <= (h - 1) as f64 && col <= (w - 1) as f64) {
            return None;
        }
        Some(trace::bilinear(&self.img.data, w, h, row, col))
    }
    fn surface_of(&self, row: f64, col: f64) -> Option<[f64; 2]> {
        Some([row * self.pixel_m, col * self.pixel_m])
    }
    fn pixel_of(&self, sc: [f64; 2]) -> Option<[f64; 2]> {
        Some([sc[0] / self.pixel_m, sc[1] / self.pixel_m])
    }
    fn world_of(&self, row: f64, col: f64) -> Option<P3> {
        Some([row * self.pixel_m, col * self.pixel_m, 0.0])
    }
    fn pixel_size_m(&self, _row: f64, _col: f64) -> [f64; 2] {
        [self.pixel_m, self.pixel_m]
    }
    fn saturation(&self) -> f64 {
        self.img.saturation
    }
}

/// Check the pixel size: finite and > 0.
///
/// # Errors
/// Otherwise, naming `--pixel-mm`.
pub fn check_pixel_mm(pixel_mm: f64) -> Result<(), CrackError> {
    if !(pixel_mm > 0.0 && pixel_mm.is_finite()) {
        return Err(CrackError::Param {
            name: "--pixel-mm",
            message: format!("{pixel_mm}: must be a finite size > 0"),
        });
    }
    Ok(())
}

fn polyline_length(p: &[[f64; 2]]) -> f64 {
    p.windows(2).map(|w| (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1])).sum()
}

/// RMS distance to the principal line, and the line (centre, unit direction).
fn line_fit(p: &[[f64; 2]]) -> (f64, [f64; 2], [f64; 2]) {
    let n = p.len() as f64;
    let m = [p.iter().map(|q| q[0]).sum::<f64>() / n, p.iter().map(|q| q[1]).sum::<f64>() / n];
    let (mut a, mut b, mut c) = (0.0, 0.0, 0.0);
    for q in p {
        let (x, y) = (q[0] - m[0], q[1] - m[1]);
        a += x * x;
        b += x * y;
        c += y * y;
    }
    let th = 0.5 * (2.0 * b).atan2(a - c);
    let d = [th.cos(), th.sin()];
    let rms = (p.iter().map(|q| ((q[0] - m[0]) * d[1] - (q[1] - m[1]) * d[0]).powi(2)).sum::<f64>() / n).sqrt();
    (rms, m, d)
}

/// RMS residual of an algebraic circle fit and the arc swept (rad).
fn circle_fit(p: &[[f64; 2]]) -> Option<(f64, f64)> {
    // Kasa: x^2 + y^2 + D x + E y + F = 0, least squares (3x3 normal equations)
    let mut ata = [[0.0f64; 3]; 3];
    let mut atb = [0.0f64; 3];
    for q in p {
        let row = [q[0], q[1], 1.0];
        let rhs = -(q[0] * q[0] + q[1] * q[1]);
        for i in 0..3 {
            for j in 0..3 {
                ata[i][j] += row[i] * row[j];
            }
            atb[i] += row[i] * rhs;
        }
    }
    let m = nalgebra_free_solve(ata, atb)?;
    let (cx, cy) = (-m[0] / 2.0, -m[1] / 2.0);
    let r2 = cx * cx + cy * cy - m[2];
    if !(r2 > 0.0) {
        return None;
    }
    let r = r2.sqrt();
    let rms = (p.iter().map(|q| ((q[0] - cx).hypot(q[1] - cy) - r).powi(2)).sum::<f64>() / p.len() as f64).sqrt();
    Some((rms, polyline_length(p) / r))
}

fn nalgebra_free_solve(a: [[f64; 3]; 3], b: [f64; 3]) -> Option<[f64; 3]> {
    let det = |m: [[f64; 3]; 3]| {
        m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1]) - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
            + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
    };
    let d = det(a);
    if d.abs() < 1e-12 {
        return None;
    }
    let mut x = [0.0; 3];
    for k in 0..3 {
        let mut m = a;
        for i in 0..3 {
            m[i][k] = b[i];
        }
        x[k] = det(m) / d;
    }
    Some(x)
}

fn smooth(p: &[[f64; 2]], closed: bool) -> Vec<[f64; 2]> {
    let n = p.len();
    if n < 5 {
        return p.to_vec();
    }
    (0..n)
        .map(|i| {
            if !closed && (i < 2 || i + 2 >= n) {
                return p[i];
            }
            let mut s = [0.0, 0.0];
            for k in 0..5 {
                let j = if closed { (i + n - 2 + k) % n } else { i + k - 2 };
                s[0] += p[j][0];
                s[1] += p[j][1];
            }
            [s[0] / 5.0, s[1] / 5.0]
        })
        .collect()
}

/// Split a polyline where it turns by more than `max_turn` between the
/// directions over `k` points before and after (a crack running into a
/// joint at a crossing, traced as one chain).
fn split_corners(p: &[[f64; 2]], k: usize, max_turn: f64) -> Vec<Vec<[f64; 2]>> {
    if p.len() < 2 * k + 1 {
        return vec![p.to_vec()];
    }
    let turn = |i: usize| {
        let (a, b, c) = (p[i - k], p[i], p[i + k]);
        let (u, v) = ([b[0] - a[0], b[1] - a[1]], [c[0] - b[0], c[1] - b[1]]);
        (u[0] * v[1] - u[1] * v[0]).atan2(u[0] * v[0] + u[1] * v[1]).abs()
    };
    let mut cuts = Vec::new();
    let mut i = k;
    while i + k < p.len() {
        if turn(i) > max_turn {
            // the sharpest point of this corner
            let mut j = i;
            while j + 1 + k < p.len() && turn(j + 1) >= turn(j) {
                j += 1;
            }
            cuts.push(j);
            i = j + k;
        } else {
            i += 1;
        }
    }
    let mut out = Vec::new();
    let mut start = 0;
    for c in cuts {
        out.push(p[start..=c].to_vec());
        start = c;
    }
    out.push(p[start..].to_vec());
    out
}

/// Unit tangent leaving a polyline at its start (`start`) or its end.
fn out_tangent(p: &[[f64; 2]], start: bool) -> [f64; 2] {
    let k = p.len().min(6) - 1;
    let (a, b) = if start { (p[k], p[0]) } else { (p[p.len() - 1 - k], p[p.len() - 1]) };
    let (dr, dc) = (b[0] - a[0], b[1] - a[1]);
    let l = dr.hypot(dc).max(1e-9);
    [dr / l, dc / l]
}

/// Join chains across small gaps: end to end (both heading to each other),
/// longest-first greedy by distance; then an end near another chain's side
/// (a branch stopping short of its trunk) is extended to it.
fn link(lines: &mut Vec<(Vec<[f64; 2]>, f64, bool)>, gap: f64) {
    let cos = 0.5;
    loop {
        let mut best: Option<(f64, usize, bool, usize, bool)> = None;
        for i in 0..lines.len() {
            if lines[i].2 || lines[i].0.len() < 2 {
                continue;
            }
            for j in i + 1..lines.len() {
                if lines[j].2 || lines[j].0.len() < 2 {
                    continue;
                }
                for ei in [true, false] {
                    for ej in [true, false] {
                        let a = if ei { lines[i].0[0] } else { lines[i].0[lines[i].0.len() - 1] };
                        let b = if ej { lines[j].0[0] } else { lines[j].0[lines[j].0.len() - 1] };
                        let d = (b[0] - a[0]).hypot(b[1] - a[1]);
                        if d > gap || best.is_some_and(|bb| bb.0 <= d) {
                            continue;
                        }
                        let (ta, tb) = (out_tangent(&lines[i].0, ei), out_tangent(&lines[j].0, ej));
                        let u = if d > 1e-9 { [(b[0] - a[0]) / d, (b[1] - a[1]) / d] } else { [-tb[0], -tb[1]] };
                        let ok = ta[0] * u[0] + ta[1] * u[1] > cos
                            && -(tb[0] * u[0] + tb[1] * u[1]) > cos
                            && -(ta[0] * tb[0] + ta[1] * tb[1]) > cos;
                        if ok {
                            best = Some((d, i, ei, j, ej));
                        }
                    }
                }
            }
        }
        let Some((_, i, ei, j, ej)) = best else { break };
        let (mut a, sa) = (std::mem::take(&mut lines[i].0), lines[i].1);
        let (mut b, sb) = (std::mem::take(&mut lines[j].0), lines[j].1);
        let (la, lb) = (a.len() as f64, b.len() as f64);
        if ei {
            a.reverse();
        }
        if !ej {
            b.reverse();
        }
        a.extend(b);
        lines[i] = (a, (sa * la + sb * lb) / (la + lb), false);
        lines.swap_remove(j);
    }
    // ends to sides
    for i in 0..lines.len() {
        if lines[i].2 || lines[i].0.len() < 2 {
            continue;
        }
        for start in [true, false] {
            let pts = &lines[i].0;
            let a = if start { pts[0] } else { pts[pts.len() - 1] };
            let t = out_tangent(pts, start);
            let mut best: Option<(f64, [f64; 2])> = None;
            for (j, other) in lines.iter().enumerate() {
                if j == i {
                    continue;
                }
                for q in &other.0 {
                    let (dr, dc) = (q[0] - a[0], q[1] - a[1]);
                    let d = dr.hypot(dc);
                    if d > 0.5 && d <= gap && (t[0] * dr + t[1] * dc) / d > cos && best.is_none_or(|b| d < b.0) {
                        best = Some((d, *q));
                    }
                }
            }
            if let Some((_, q)) = best {
                if start {
                    lines[i].0.insert(0, q);
                } else {
                    lines[i].0.push(q);
                }
            }
        }
    }
}

/// Detect cracks and joints on an image whose pixels are `pixel_mm` wide.
///
/// # Errors
/// A bad pixel size.
pub fn detect(img: &Image, pixel_mm: f64, p: &Params) -> Result<Detection, CrackError> {
    check_pixel_mm(pixel_mm)?;
    let (w, h) = (img.width, img.height);
    // no-data filled before the filter, kept out of its response after it
    let gaps = p.nodata.and_then(|v| nodata::mask(&img.data, v));
    let filled = gaps.as_ref().map(|m| {
        let data = nodata::fill(&img.data, m, w, h).unwrap_or_else(|| vec![1.0; w * h]);
        Image { width: w, height: h, saturation: img.saturation, data }
    });
    let img = filled.as_ref().unwrap_or(img);
    let mut rd = filter::ridge(&img.data, w, h, &p.sigmas);
    if let Some(m) = &gaps {
        nodata::suppress(&mut rd.response, m, w, h);
    }
    let (skel, offset) = trace::centreline(&rd, p.low, p.high);
    let chains = trace::prune(trace::chains(&skel, w, h), &skel, w, h, p.spur_px, p.min_len_px);
    let mut lines: Vec<(Vec<[f64; 2]>, f64, bool)> = chains
        .iter()
        .map(|ch| {
            let closed = ch.len() > 3 && ch[0] == ch[ch.len() - 1];
            let pts: Vec<[f64; 2]> = ch
                .iter()
                .map(|&i| {
                    let n = rd.normal[i];
                    let t = offset[i] as f64;
                    [(i / w) as f64 + t * n[0] as f64, (i % w) as f64 + t * n[1] as f64]
                })
                .collect();
            let strong = ch.iter().filter(|&&i| rd.response[i] as f64 > p.high).count() as f64 / ch.len() as f64;
            (smooth(&pts, closed), strong, closed)
        })
        .flat_map(|(pts, strong, closed)| {
            let parts = split_corners(&pts, 5, 45f64.to_radians());
            let whole = parts.len() == 1;
            parts.into_iter().map(move |q| (q, strong, closed && whole))
        })
        .collect();
    lines.sort_by(|a, b| polyline_length(&b.0).total_cmp(&polyline_length(&a.0)));
    // joints first (on the chains as traced, before any linking): long and
    // straight; then what lies on a joint's line
    let mut joint_lines: Vec<([f64; 2], [f64; 2])> = Vec::new();
    let mut is_joint = vec![false; lines.len()];
    for (k, (pts, _, _)) in lines.iter().enumerate() {
        let (rms, m, d) = line_fit(pts);
        if polyline_length(pts) >= p.joint_min_px && rms <= p.joint_rms_px {
            is_joint[k] = true;
            joint_lines.push((m, d));
        }
    }
    for (k, (pts, _, _)) in lines.iter().enumerate() {
        let (_, _, d) = line_fit(pts);
        is_joint[k] |= joint_lines.iter().any(|(m, jd)| {
            (d[0] * jd[0] + d[1] * jd[1]).abs() > (5f64.to_radians()).cos()
                && pts.iter().all(|q| ((q[0] - m[0]) * jd[1] - (q[1] - m[1]) * jd[0]).abs() <= 2.0)
        });
    }
    let (joint_set, mut lines): (Vec<_>, Vec<_>) = lines.into_iter().zip(is_joint).partition(|(_, j)| *j);
    let joint_set: Vec<(Vec<[f64; 2]>, f64, bool)> = joint_set.into_iter().map(|(l, _)| l).collect();
    let mut lines: Vec<(Vec<[f64; 2]>, f64, bool)> = lines.drain(..).map(|(l, _)| l).collect();
    link(&mut lines, p.gap_px);
    lines.sort_by(|a, b| polyline_length(&b.0).total_cmp(&polyline_length(&a.0)));
    // regular curves (circle arcs over a radian at least): rings, targets
    let is_ring: Vec<bool> = lines
        .iter()
        .map(|(pts, _, _)| {
            polyline_length(pts) >= 40.0 && circle_fit(pts).is_some_and(|(rms, arc)| rms <= 0.5 && arc >= 1.0)
        })
        .collect();
    let is_gauge =
        gauge_bars(&lines.iter().map(|l| l.0.as_slice()).collect::<Vec<_>>(), p.joint_min_px, p.joint_rms_px);
    let is_ring: Vec<bool> = is_ring.iter().zip(&is_gauge).map(|(r, g)| *r || *g).collect();
    let flat = Flat { img, pixel_m: pixel_mm * 1e-3 };
    let measure = |pts: &[[f64; 2]], strong: f64| -> Line {
        // vertices every ~2 px for the widths
        let step = 2usize;
        let mut verts: Vec<[f64; 2]> = pts.iter().step_by(step).cloned().collect();
        if let Some(last) = pts.last() {
            if verts.last() != Some(last) {
                verts.push(*last);
            }
        }
        let cw = crack_widths(&flat, &verts, None);
        let widths_mm: Vec<f64> = cw.vertices.iter().map(|v| v.width_m * 1e3).collect();
        Line {
            length_px: polyline_length(pts),
            points: verts,
            widths_mm,
            width_mean_mm: f64::NAN,
            width_max_mm: f64::NAN,
            confidence: strong,
        }
    };
    let mut cracks: Vec<Line> =
        lines.iter().zip(&is_ring).filter(|(_, r)| !**r).map(|((pts, strong, _), _)| measure(pts, *strong)).collect();
    // what linking and splitting left shorter than an isolated chain may be
    cracks.retain(|c| c.length_px >= p.min_len_px as f64);
    drop_crowded_widths(&mut cracks, pixel_mm);
    for c in &mut cracks {
        summarise_widths(c);
    }
    let joints: Vec<Line> = joint_set
        .iter()
        .map(|(pts, strong, _)| Line {
            points: pts.clone(),
            length_px: polyline_length(pts),
            widths_mm: vec![],
            width_mean_mm: f64::NAN,
            width_max_mm: f64::NAN,
            confidence: *strong,
        })
        .collect();
    let gauge_bars_dropped = is_gauge.iter().filter(|g| **g).count();
    let rings_dropped = is_ring.iter().filter(|r| **r).count() - gauge_bars_dropped;
    let mask = render_mask(w, h, &cracks, pixel_mm);
    Ok(Detection { width: w, height: h, pixel_mm, cracks, joints, rings_dropped, gauge_bars_dropped, mask })
}

/// The bars of crack-width gauge cards: at least four short straight lines
/// (at least 8 px, shorter than a joint, RMS to their line within
/// `rms_px`), parallel within 5 degrees, their lengths within 25 % of each
/// other, side by side (midpoints offset along them by at most a quarter of
/// the length, across by at most three lengths), linked into one ladder.
/// A crack is none of this: it is not straight, or not one of four equal
/// parallel neighbours.
fn gauge_bars(lines: &[&[[f64; 2]]], joint_min_px: f64, rms_px: f64) -> Vec<bool> {
    let bars: Vec<(usize, [f64; 2], [f64; 2], f64)> = lines
        .iter()
        .enumerate()
        .filter_map(|(k, pts)| {
            let len = polyline_length(pts);
            if !(8.0..joint_min_px).contains(&len) || pts.len() < 3 {
                return None;
            }
            let (rms, m, d) = line_fit(pts);
            (rms <= rms_px).then_some((k, m, d, len))
        })
        .collect();
    // union-find over the side-by-side relation
    let mut parent: Vec<usize> = (0..bars.len()).collect();
    fn root(p: &mut [usize], mut i: usize) -> usize {
        while p[i] != i {
            p[i] = p[p[i]];
            i = p[i];
        }
        i
    }
    for i in 0..bars.len() {
        for j in i + 1..bars.len() {
            let ((_, mi, di, li), (_, mj, dj, lj)) = (bars[i], bars[j]);
            let v = [mj[0] - mi[0], mj[1] - mi[1]];
            let along = (v[0] * di[0] + v[1] * di[1]).abs();
            let across = (v[0] * di[1] - v[1] * di[0]).abs();
            if (di[0] * dj[0] + di[1] * dj[1]).abs() > 5f64.to_radians().cos()
                && lj >= 0.8 * li
                && lj <= 1.25 * li
                && along <= 0.25 * li
                && across <= 3.0 * li
            {
                let (a, b) = (root(&mut parent, i), root(&mut parent, j));
                parent[a] = b;
            }
        }
    }
    let mut size = vec![0usize; bars.len()];
    for i in 0..bars.len() {
        let r = root(&mut parent, i);
        size[r] += 1;
    }
    let mut out = vec![false; lines.len()];
    for i in 0..bars.len() {
        let r = root(&mut parent, i);
        if size[r] >= 4 {
            out[bars[i].0] = true;
        }
    }
    out
}

/// A width profile that holds another crack is not that crack's width: at
/// each vertex, a point of another crack (or of the same crack, more than
/// `2 r` away along it) within `r` = the measured width + 4 px makes the
/// width NaN (junctions, crossings, a branch running beside its trunk).
fn drop_crowded_widths(cracks: &mut [Line], pixel_mm: f64) {
    let cell = 16.0;
    // cell -> (crack, vertex, point)
    type Cell = Vec<(usize, usize, [f64; 2])>;
    let mut grid: std::collections::HashMap<(i64, i64), Cell> = Default::default();
    for (ci, c) in cracks.iter().enumerate() {
        for (k, p) in c.points.iter().enumerate() {
            grid.entry(((p[0] / cell).floor() as i64, (p[1] / cell).floor() as i64)).or_default().push((ci, k, *p));
        }
    }
    for ci in 0..cracks.len() {
        for k in 0..cracks[ci].points.len() {
            let w = cracks[ci].widths_mm[k];
            if !w.is_finite() {
                continue;
            }
            let v = cracks[ci].points[k];
            let r = w / pixel_mm + 4.0;
            let reach = (r / cell).ceil() as i64;
            let (gi, gj) = ((v[0] / cell).floor() as i64, (v[1] / cell).floor() as i64);
            let mut crowded = false;
            'look: for a in gi - reach..=gi + reach {
                for b in gj - reach..=gj + reach {
                    for (cj, kj, q) in grid.get(&(a, b)).map(|x| x.as_slice()).unwrap_or(&[]) {
                        // vertices are ~2 px apart along a crack
                        let same_near = *cj == ci && (2.0 * (*kj as f64 - k as f64).abs()) <= 2.0 * r;
                        if !same_near && (q[0] - v[0]).hypot(q[1] - v[1]) <= r {
                            crowded = true;
                            break 'look;
                        }
                    }
                }
            }
            if crowded {
                cracks[ci].widths_mm[k] = f64::NAN;
            }
        }
    }
}

/// Mean of the finite widths; the largest after a 3-vertex running median
/// (sets `width_mean_mm` and `width_max_mm` from `widths_mm`).
pub fn summarise_widths(c: &mut Line) {
    let fin: Vec<f64> = c.widths_mm.iter().cloned().filter(|v| v.is_finite()).collect();
    c.width_mean_mm = if fin.is_empty() { f64::NAN } else { fin.iter().sum::<f64>() / fin.len() as f64 };
    let mut wmax = f64::NAN;
    for k in 0..fin.len() {
        let mut win: Vec<f64> = fin[k.saturating_sub(1)..(k + 2).min(fin.len())].to_vec();
        win.sort_by(f64::total_cmp);
        let med = win[win.len() / 2];
        if !(wmax >= med) {
            wmax = med;
        }
    }
    c.width_max_mm = wmax;
}

/// The crack mask: every pixel whose centre lies within half the local
/// width (at least half a pixel) of a crack's centreline.
fn render_mask(w: usize, h: usize, cracks: &[Line], pixel_mm: f64) -> Vec<u8> {
    let mut m = vec![0u8; w * h];
    for c in cracks {
        for (k, seg) in c.points.windows(2).enumerate() {
            let wa = c.widths_mm.get(k).cloned().unwrap_or(f64::NAN);
            let rad = if wa.is_finite() { (0.5 * wa / pixel_mm).max(0.5) } else { 0.5 };
            let len = (seg[1][0] - seg[0][0]).hypot(seg[1][1] - seg[0][1]);
            let n = (len / 0.5).ceil().max(1.0) as usize;
            for q in 0..=n {
                let t = q as f64 / n as f64;
                let (r, cc) = (seg[0][0] + t * (seg[1][0] - seg[0][0]), seg[0][1] + t * (seg[1][1] - seg[0][1]));
                let (r0, r1) = ((r - rad).round().max(0.0) as usize, ((r + rad).round() as usize).min(h - 1));
                let (c0, c1) = ((cc - rad).round().max(0.0) as usize, ((cc + rad).round() as usize).min(w - 1));
                for y in r0..=r1 {
                    for x in c0..=c1 {
                        if (y as f64 - r).hypot(x as f64 - cc) <= rad {
                            m[y * w + x] = 255;
                        }
                    }
                }
            }
        }
    }
    m
}

fn fmt(v: f64, digits: usize) -> String {
    if v.is_finite() {
        format!("{v:.digits$}")
    } else {
        String::new()
    }
}

/// `cracks.csv`: `crack,block,length_m,width_mean_mm,width_max_mm,confidence`
/// (block empty for an image).
pub fn cracks_csv(d: &Detection) -> String {
    let mut s = String::from("crack,block,length_m,width_mean_mm,width_max_mm,confidence\n");
    for (k, c) in d.cracks.iter().enumerate() {
        s += &format!(
            "{k},,{},{},{},{}\n",
            fmt(c.length_px * d.pixel_mm * 1e-3, 5),
            fmt(c.width_mean_mm, 3),
            fmt(c.width_max_mm, 3),
            fmt(c.confidence, 3)
        );
    }
    s
}

/// `joints.csv`: `joint,length_m,angle_deg,row0,col0,row1,col1` (angle of
/// the joint to the image's columns axis, degrees in (-90, 90]).
pub fn joints_csv(d: &Detection) -> String {
    let mut s = String::from("joint,length_m,angle_deg,row0,col0,row1,col1\n");
    for (k, j) in d.joints.iter().enumerate() {
        let (a, b) = (j.points[0], j.points[j.points.len() - 1]);
        let mut ang = (-(b[0] - a[0])).atan2(b[1] - a[1]).to_degrees();
        if ang <= -90.0 {
            ang += 180.0;
        } else if ang > 90.0 {
            ang -= 180.0;
        }
        s += &format!(
            "{k},{},{:.2},{:.1},{:.1},{:.1},{:.1}\n",
            fmt(j.length_px * d.pixel_mm * 1e-3, 5),
            ang,
            a[0],
            a[1],
            b[0],
            b[1]
        );
    }
    s
}

/// Write `mask.png`, `cracks.csv` and `joints.csv` into `dir` (created),
/// each atomically. Returns the files written.
///
/// # Errors
/// I/O, naming the file.
pub fn write_outputs(dir: &Path, d: &Detection) -> Result<Vec<PathBuf>, CrackError> {
    std::fs::create_dir_all(dir).map_err(|source| CrackError::Io { path: dir.into(), source })?;
    tunnelrecon_core::atomic::remove_stale_temps(dir);
    let mask = dir.join("mask.png");
    tunnelrecon_raster::write_png_gray8(&mask, d.width as u32, d.height as u32, &d.mask)
        .map_err(|e| CrackError::Io { path: mask.clone(), source: std::io::Error::other(e.to_string()) })?;
    let mut out = vec![mask];
    for (name, text) in [("cracks.csv", cracks_csv(d)), ("joints.csv", joints_csv(d))] {
        let p = dir.join(name);
        tunnelrecon_core::atomic::write_atomic(&p, text.as_bytes())
            .map_err(|source| CrackError::Io { path: p.clone(), source })?;
        out.push(p);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::gauge_bars;

    fn bar(row: f64, col: f64, len: f64, turn: f64) -> Vec<[f64; 2]> {
        (0..=(len as usize)).map(|k| [row + k as f64 * turn.sin(), col + k as f64 * turn.cos()]).collect()
    }

    #[test]
    fn a_ladder_of_equal_parallel_bars_is_a_gauge_and_cracks_are_not() {
        // a gauge card: six 44 px bars 17 px apart, a little turned
        let mut lines: Vec<Vec<[f64; 2]>> = (0..6).map(|k| bar(100.0 + 17.0 * k as f64, 50.0, 44.0, 0.02)).collect();
        // three parallel bars only; a wavy crack; a straight crack beside nothing
        lines.extend((0..3).map(|k| bar(400.0 + 17.0 * k as f64, 50.0, 44.0, 0.0)));
        lines.push((0..80).map(|k| [600.0 + 3.0 * (k as f64 * 0.3).sin(), 50.0 + k as f64]).collect());
        lines.push(bar(700.0, 50.0, 60.0, 0.3));
        // bars of other lengths beside a bar: not one ladder
        lines.extend(
            [40.0, 20.0, 70.0, 110.0].iter().enumerate().map(|(k, l)| bar(800.0 + 17.0 * k as f64, 50.0, *l, 0.0)),
        );
        let refs: Vec<&[[f64; 2]]> = lines.iter().map(|l| l.as_slice()).collect();
        let g = gauge_bars(&refs, 150.0, 0.8);
        assert_eq!(g[..6], [true; 6]);
        assert!(g[6..].iter().all(|x| !x), "{g:?}");
    }
}
