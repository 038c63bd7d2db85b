//! The images measurements read: a calibrated line-scan image (its pixels
//! cast onto the lining) and an orthophoto (its pixels are lining
//! coordinates), both behind [`SurfaceImage`].

use super::SurfaceImage;
use crate::mapping::cast_pixel;
use crate::ortho_lofted::OrthoSurface;
use crate::Sensor;
use std::sync::Arc;
use tunnelrecon_camera::model::pixel_on_profile;
use tunnelrecon_geometry::lining::{LiningSurface, SurfacePoint};
use tunnelrecon_geometry::Profile;
use tunnelrecon_geometry::P3;
use tunnelrecon_raster::Raster;

/// The value at which a sensor of the raster's bit depth clips.
fn clip_level(r: &Raster) -> f64 {
    if r.bits == 8 {
        255.0
    } else {
        65535.0
    }
}

pub(super) fn bilinear(r: &Raster, row: f64, col: f64, nodata: Option<u16>) -> Option<f64> {
    let (h, w) = (r.height as usize, r.width as usize);
    if !(row >= 0.0 && col >= 0.0 && row <= (h - 1) as f64 && col <= (w - 1) as f64) {
        return None;
    }
    let (r0, c0) = ((row.floor() as usize).min(h.saturating_sub(2)), (col.floor() as usize).min(w.saturating_sub(2)));
    let (fr, fc) = (row - r0 as f64, col - c0 as f64);
    let r1 = (r0 + 1).min(h - 1);
    let c1 = (c0 + 1).min(w - 1);
    let px = |y: usize, x: usize| r.data[y * w + x];
    let v = [px(r0, c0), px(r0, c1), px(r1, c0), px(r1, c1)];
    if nodata.is_some_and(|n| v.contains(&n)) {
        return None;
    }
    let v = v.map(f64::from);
    Some((v[0] * (1.0 - fc) + v[1] * fc) * (1.0 - fr) + (v[2] * (1.0 - fc) + v[3] * fc) * fr)
}

/// A calibrated line-scan image: rows are sensor pixels, columns scan lines.
///
/// On the sensor's own prismatic lining every scan line has the same arc
/// coordinates; on a lining that changes along the tunnel
/// ([`LineScanImage::on_lining`]) world points are cast on it pixel by
/// pixel, while the surface coordinates (which the crack widths sample
/// across) keep the arcs of the image's first line: over a crack's few
/// centimetres the lining's scale along the arc changes by parts per
/// thousand.
pub struct LineScanImage<'a> {
    sensor: &'a Sensor,
    raster: &'a Raster,
    /// arc coordinate of each sensor pixel (NaN where the ray misses)
    arc: Vec<f64>,
    /// the lining, when it is not the sensor's prism
    lining: Option<Arc<dyn LiningSurface>>,
}

impl<'a> LineScanImage<'a> {
    /// Wrap an image and its calibration (the rows must be the sensor's pixels).
    pub fn new(sensor: &'a Sensor, raster: &'a Raster) -> Self {
        let arc = (0..raster.height)
            .map(|i| sensor.section_of_pixel(i as f64).map(|p| sensor.profile.arc_of(p)).unwrap_or(f64::NAN))
            .collect();
        LineScanImage { sensor, raster, arc, lining: None }
    }

    /// The image on a lining that changes along the tunnel (the measured
    /// model's lofted lining, in the sensor's block frame).
    pub fn on_lining(sensor: &'a Sensor, raster: &'a Raster, lining: Arc<dyn LiningSurface>) -> Self {
        let k0 = lining.profile_at(sensor.chainage_of_line(0.0)).into_owned();
        let in_sensor = sensor.sensor_frame().profile_in_sensor(&k0);
        let arc = (0..raster.height)
            .map(|i| {
                pixel_on_profile(&in_sensor, &sensor.camera, &sensor.pose, i as f64)
                    .map(|p| k0.arc_of(sensor.sensor_frame().block_from_sensor(p)))
                    .unwrap_or(f64::NAN)
            })
            .collect();
        LineScanImage { sensor, raster, arc, lining: Some(lining) }
    }

    fn arc_at(&self, row: f64) -> Option<f64> {
        let n = self.arc.len();
        if n < 2 || !(row >= 0.0 && row <= (n - 1) as f64) {
            return None;
        }
        let r0 = (row.floor() as usize).min(n - 2);
        let f = row - r0 as f64;
        let v = self.arc[r0] * (1.0 - f) + self.arc[r0 + 1] * f;
        v.is_finite().then_some(v)
    }

    /// The fractional row of arc `s`: the arcs of the rows are monotonic.
    fn row_of_arc(&self, s: f64) -> Option<f64> {
        let n = self.arc.len();
        let (first, last) = (self.arc.first()?, self.arc.last()?);
        let rising = last > first;
        // binary search for the interval [r, r+1] holding s
        let (mut lo, mut hi) = (0usize, n - 1);
        let before = |v: f64| if rising { v <= s } else { v >= s };
        if !before(*first) || before(*last) && *last != s {
            return None;
        }
        while hi - lo > 1 {
            let mid = (lo + hi) / 2;
            if !self.arc[mid].is_finite() {
                return None;
            }
            if before(self.arc[mid]) {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        let (a, b) = (self.arc[lo], self.arc[hi]);
        (a.is_finite() && b.is_finite() && a != b).then(|| lo as f64 + (s - a) / (b - a))
    }
}

impl SurfaceImage for LineScanImage<'_> {
    fn rows(&self) -> u32 {
        self.raster.height
    }
    fn cols(&self) -> u32 {
        self.raster.width
    }
    fn value(&self, row: f64, col: f64) -> Option<f64> {
        bilinear(self.raster, row, col, None)
    }
    fn surface_of(&self, row: f64, col: f64) -> Option<[f64; 2]> {
        Some([self.arc_at(row)?, self.sensor.chainage_of_line(col)])
    }
    fn pixel_of(&self, sc: [f64; 2]) -> Option<[f64; 2]> {
        Some([self.row_of_arc(sc[0])?, self.sensor.line_of_chainage(sc[1])])
    }
    fn world_of(&self, row: f64, col: f64) -> Option<P3> {
        if let Some(l) = &self.lining {
            return cast_pixel(&self.sensor.camera, &self.sensor.poses(), l.as_ref(), row, col).map(|h| h.point_world);
        }
        let s = SurfacePoint { arc_m: self.arc_at(row)?, chainage_m: self.sensor.chainage_of_line(col) };
        Some(self.sensor.surface().world_from_surface(s))
    }
    fn saturation(&self) -> f64 {
        clip_level(self.raster)
    }
    fn pixel_size_m(&self, row: f64, _col: f64) -> [f64; 2] {
        let r = row.round().clamp(0.0, (self.arc.len().max(2) - 2) as f64) as usize;
        [(self.arc[r + 1] - self.arc[r]).abs(), self.sensor.line_step_m.abs()]
    }
}

/// A developed orthophoto (0 is no data), whole or a window of it.
pub struct OrthoImage<'a> {
    geometry: OrthoSurface,
    raster: &'a Raster,
    /// the raster's first row and column in the orthophoto
    origin: [u32; 2],
    /// the whole orthophoto's rows and columns
    size: [u32; 2],
}

impl<'a> OrthoImage<'a> {
    /// Wrap an orthophoto and its geometry (an [`crate::ortho::OrthoGeometry`]
    /// or a lofted lining's [`crate::ortho_lofted::LoftedOrthoGeometry`]).
    pub fn new(geometry: impl Into<OrthoSurface>, raster: &'a Raster) -> Self {
        OrthoImage { geometry: geometry.into(), raster, origin: [0, 0], size: [raster.height, raster.width] }
    }

    /// A window of an orthophoto of `size` = `[rows, cols]`: `raster` holds
    /// its pixels from `origin` = `[row, col]` on (a window cut inside the
    /// image; the pixels outside it read as no data). Pixel coordinates
    /// stay the whole orthophoto's, so a large orthophoto is measured from
    /// the tiles around the pixels only.
    pub fn window(geometry: impl Into<OrthoSurface>, raster: &'a Raster, origin: [u32; 2], size: [u32; 2]) -> Self {
        OrthoImage { geometry: geometry.into(), raster, origin, size }
    }

    /// The window of an orthophoto of `size` = `[rows, cols]` at
    /// `resolution_m` that measuring at `pixels` (`[row, col]`) reads:
    /// their bounding box with the margin of the widest profile
    /// [`crack_widths`](super::crack_widths) samples (4 x max(6 footprints,
    /// 10 mm) each side, taken as 0.12 m and 8 px), cut to the image;
    /// `(origin, [rows, cols])` for [`OrthoImage::window`]. Measuring in it
    /// gives what the whole image gives.
    pub fn window_around(pixels: &[[f64; 2]], resolution_m: f64, size: [u32; 2]) -> ([u32; 2], [u32; 2]) {
        let margin = (0.12 / resolution_m).ceil() + 8.0;
        let (h, w) = (size[0] as f64, size[1] as f64);
        let lo = |q: usize| (pixels.iter().map(|p| p[q]).fold(f64::INFINITY, f64::min) - margin).floor().max(0.0);
        let hi =
            |q: usize, n: f64| (pixels.iter().map(|p| p[q]).fold(f64::NEG_INFINITY, f64::max) + margin).ceil().min(n);
        let (lo_r, hi_r, lo_c, hi_c) = (lo(0), hi(0, h), lo(1), hi(1, w));
        if pixels.is_empty() || hi_r <= lo_r || hi_c <= lo_c {
            return ([0, 0], [0, 0]);
        }
        ([lo_r as u32, lo_c as u32], [(hi_r - lo_r) as u32, (hi_c - lo_c) as u32])
    }
}

impl SurfaceImage for OrthoImage<'_> {
    fn rows(&self) -> u32 {
        self.size[0]
    }
    fn cols(&self) -> u32 {
        self.size[1]
    }
    fn value(&self, row: f64, col: f64) -> Option<f64> {
        bilinear(self.raster, row - self.origin[0] as f64, col - self.origin[1] as f64, Some(0))
    }
    fn surface_of(&self, row: f64, col: f64) -> Option<[f64; 2]> {
        let (s, c) = self.geometry.arc_chainage(row, col);
        Some([s, c])
    }
    fn pixel_of(&self, sc: [f64; 2]) -> Option<[f64; 2]> {
        let (row, col) = self.geometry.pixel_of(sc[0], sc[1]);
        Some([row, col])
    }
    fn world_of(&self, row: f64, col: f64) -> Option<P3> {
        self.geometry.pixel_to_world(row, col)
    }
    fn pixel_size_m(&self, _row: f64, _col: f64) -> [f64; 2] {
        [self.geometry.resolution_m(), self.geometry.resolution_m()]
    }
    fn saturation(&self) -> f64 {
        clip_level(self.raster)
    }
}
