//! Measuring on a block's orthophoto by clicking: pixels to world points,
//! chainages, 3D lengths, crack widths, square checks, with the
//! calibration's uncertainty.
//!
//! The mapping is the run's own: [`OrthoSurface`] (the sidecar's geometry,
//! or the lofted lining) as `tunnelrecon measure --ortho` uses it, and the
//! crack widths and square checks are `tunnelrecon_recon::measure`'s. The
//! widths read a window of the TIFF around the polyline (its tiles only).
//!
//! # Uncertainty
//! Each point's image is the one the orthophoto took it from (the seams'
//! rows); its position uncertainty is that image's check-target RMSE
//! (`sensors/<image>.json` `check_rmse_m`, the error of the calibration on
//! the lining at targets it did not use; the control RMSE where there are
//! no check targets). A length's is `sqrt(s1^2 + s2^2)` of its two ends
//! (independent ends: an upper bound for two points of one image, whose
//! calibration error moves both the same way).

use serde::{Deserialize, Serialize};
use std::sync::Mutex;
use tunnelrecon_raster::{Raster, TiffWindows};
use tunnelrecon_recon::measure::{crack_widths, length_m, square_check, CrackWidth, OrthoImage};
use tunnelrecon_recon::ortho_lofted::OrthoSurface;
use tunnelrecon_rundir::{OrthoRecord, SensorRecord};

/// What a click measures.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Kind {
    /// points (each on its own)
    Point,
    /// a polyline's 3D length
    Length,
    /// a crack polyline: length and width profile
    Crack,
    /// four corners of a square target: sides and diagonals
    Square,
}

/// A measurement request: `POST /api/blocks/{k}/measure`.
#[derive(Debug, Clone, Deserialize)]
pub struct Request {
    /// what to measure
    pub kind: Kind,
    /// orthophoto pixels `[row, col]` (fractional; pixel centres are integers)
    pub pixels: Vec<[f64; 2]>,
    /// the crack floor's darkness, when known (else estimated, as `measure`)
    #[serde(default)]
    pub contrast: Option<f64>,
}

/// One measured point.
#[derive(Debug, Clone, Serialize)]
pub struct Point {
    /// the pixel `[row, col]`
    pub pixel: [f64; 2],
    /// world (m)
    pub world: [f64; 3],
    /// developed arc (m)
    pub arc_m: f64,
    /// chainage (m)
    pub chainage_m: f64,
    /// the image the orthophoto took the pixel from
    pub image: Option<String>,
    /// its position uncertainty on the lining (m, 1 sigma; see the module docs)
    pub sigma_m: Option<f64>,
}

/// The answer.
#[derive(Debug, Clone, Serialize)]
pub struct Response {
    /// the points
    pub points: Vec<Point>,
    /// 3D length of the polyline (m)
    pub length_m: f64,
    /// its uncertainty from the calibration (m; ends independent)
    pub length_sigma_m: Option<f64>,
    /// crack widths (kind `crack`)
    pub widths: Option<CrackWidth>,
    /// square check (kind `square`): sides and diagonals (m)
    pub square: Option<([f64; 4], [f64; 2])>,
}

/// A block's orthophoto, for measurements.
pub struct OrthoMeasure {
    /// pixel <-> world
    pub surface: OrthoSurface,
    /// the sidecar
    pub record: OrthoRecord,
    /// image id -> its position uncertainty (m)
    pub sigma_m: Vec<(String, f64)>,
    reader: Mutex<TiffWindows>,
}

impl std::fmt::Debug for OrthoMeasure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("OrthoMeasure").field("block", &self.record.block).finish()
    }
}

/// A request the orthophoto cannot answer (HTTP 422).
#[derive(Debug, Clone, PartialEq)]
pub struct Refused(pub String);

impl OrthoMeasure {
    /// The block's measurement state.
    pub fn new(surface: OrthoSurface, record: OrthoRecord, sensors: &[SensorRecord], reader: TiffWindows) -> Self {
        let sigma_m = record
            .images
            .iter()
            .filter_map(|id| {
                let s = sensors.iter().find(|s| &s.image == id)?;
                Some((id.clone(), s.check_rmse_m.filter(|v| v.is_finite()).unwrap_or(s.rmse_m)))
            })
            .collect();
        OrthoMeasure { surface, record, sigma_m, reader: Mutex::new(reader) }
    }

    /// The image the orthophoto took pixel (`row`, `col`) from: the seams
    /// (at the knot nearest the column for a lofted lining) split the rows.
    pub fn image_at(&self, row: f64, col: f64) -> Option<&str> {
        let seams = self
            .record
            .seams_along
            .iter()
            .min_by(|a, b| (a.col - col).abs().total_cmp(&(b.col - col).abs()))
            .map_or(&self.record.seams, |k| &k.seams);
        if seams.is_empty() {
            return (self.record.images.len() == 1).then(|| self.record.images[0].as_str());
        }
        // rows grow as arcs decrease: below a seam = a larger row
        let mut sorted: Vec<_> = seams.iter().collect();
        sorted.sort_by(|a, b| a.row.total_cmp(&b.row));
        match sorted.iter().find(|s| row < s.row) {
            Some(s) => Some(s.above.as_str()),
            None => sorted.last().map(|s| s.below.as_str()),
        }
    }

    /// Measure.
    ///
    /// # Errors
    /// [`Refused`]: no or too many pixels, a pixel outside the image or off
    /// the lining, a square without four corners, a bad contrast.
    pub fn measure(&self, req: &Request) -> Result<Response, Refused> {
        let (rows, cols) = (self.record.height_px as f64, self.record.width_px as f64);
        let n = req.pixels.len();
        let need = match req.kind {
            Kind::Point => 1,
            Kind::Length | Kind::Crack => 2,
            Kind::Square => 4,
        };
        if n < need || n > 10_000 || (req.kind == Kind::Square && n != 4) {
            return Err(Refused(format!(
                "{} pixels for a {:?} measurement: needs {}",
                n,
                req.kind,
                if req.kind == Kind::Square { "4 corners".to_string() } else { format!("{need} to 10000") }
            )));
        }
        if let Some(c) = req.contrast {
            if !(c > 0.0 && c <= 1.0) {
                return Err(Refused(format!("contrast {c}: the crack floor's darkness is in (0, 1]")));
            }
        }
        let mut points = Vec::with_capacity(n);
        for (k, &[row, col]) in req.pixels.iter().enumerate() {
            if !(row >= -0.5 && row <= rows - 0.5 && col >= -0.5 && col <= cols - 0.5) {
                return Err(Refused(format!(
                    "pixel {k} (row {row}, col {col}) is outside the {} x {} orthophoto",
                    self.record.height_px, self.record.width_px
                )));
            }
            let world = self
                .surface
                .pixel_to_world(row, col)
                .ok_or_else(|| Refused(format!("pixel {k} (row {row}, col {col}) is off the lining")))?;
            let (arc_m, chainage_m) = self.surface.arc_chainage(row, col);
            let image = self.image_at(row, col).map(String::from);
            let sigma_m = image.as_ref().and_then(|i| self.sigma_m.iter().find(|(id, _)| id == i)).map(|(_, s)| *s);
            points.push(Point { pixel: [row, col], world, arc_m, chainage_m, image, sigma_m });
        }
        let world: Vec<[f64; 3]> = points.iter().map(|p| p.world).collect();
        let length_sigma_m = match (points.first().and_then(|p| p.sigma_m), points.last().and_then(|p| p.sigma_m)) {
            (Some(a), Some(b)) if n >= 2 => Some(a.hypot(b)),
            _ => None,
        };
        let widths = if req.kind == Kind::Crack { Some(self.widths(&req.pixels, req.contrast)?) } else { None };
        let square = (req.kind == Kind::Square).then(|| square_check(&[world[0], world[1], world[2], world[3]]));
        Ok(Response { length_m: length_m(&world), points, length_sigma_m, widths, square })
    }

    /// The widths of a crack polyline, from a window of the TIFF around it.
    fn widths(&self, pixels: &[[f64; 2]], contrast: Option<f64>) -> Result<CrackWidth, Refused> {
        let size = [self.record.height_px, self.record.width_px];
        let (origin, [wr, wc]) = OrthoImage::window_around(pixels, self.surface.resolution_m(), size);
        let (lo_r, lo_c) = (origin[0], origin[1]);
        if wr as u64 * wc as u64 > 64_000_000 {
            return Err(Refused(format!("a crack over {wr} x {wc} px: draw it in parts of at most 64 Mpx")));
        }
        let data = {
            let mut r = self.reader.lock().unwrap_or_else(|p| p.into_inner());
            r.read_window(lo_r as i64, lo_c as i64, wr, wc).map_err(|e| Refused(e.to_string()))?
        };
        let raster = Raster { width: wc, height: wr, bits: self.record.bit_depth as u8, data };
        let img = OrthoImage::window(self.surface.clone(), &raster, origin, size);
        Ok(crack_widths(&img, pixels, contrast))
    }
}
