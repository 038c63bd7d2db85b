//! A whole-run image as `measure` reads it (`recon::measure::SurfaceImage`):
//! its pixels cast on the run's swept lining ([`WholeRunImage::world_of`]),
//! surface coordinates the swept lining's `(arc, chainage)`, and back
//! through the image's inverse ([`WholeRunImage::pixel_of`]: the scan line
//! whose camera plane holds the point, then its pixel).

use crate::whole_run::WholeRunImage;
use tunnelrecon_geometry::lining::{LiningSurface, SurfacePoint};
use tunnelrecon_geometry::v3::{norm, sub};
use tunnelrecon_geometry::P3;
use tunnelrecon_raster::Raster;
use tunnelrecon_recon::measure::SurfaceImage;

/// Lines between the samples of the chainage -> line table (the inverse's
/// first guesses).
const TABLE_STEP: u32 = 16;

/// A whole-run image and its TIFF, measured on the swept lining.
pub struct WholeRunSurface<'a> {
    img: &'a WholeRunImage,
    raster: &'a Raster,
    /// `(chainage of the middle pixel, line)` every [`TABLE_STEP`] lines, increasing
    table: Vec<(f64, f64)>,
}

impl<'a> WholeRunSurface<'a> {
    /// The image `img` with its TIFF `raster` (rows sensor pixels, columns scan lines).
    pub fn new(img: &'a WholeRunImage, raster: &'a Raster) -> Self {
        let mid = 0.5 * (img.camera.pixels as f64 - 1.0);
        let mut table: Vec<(f64, f64)> = (0..raster.width)
            .step_by(TABLE_STEP as usize)
            .filter_map(|k| {
                let w = img.world_of(mid, k as f64)?;
                Some((img.lining.surface_from_world(w)?.chainage_m, k as f64))
            })
            .collect();
        table.sort_by(|a, b| a.0.total_cmp(&b.0));
        WholeRunSurface { img, raster, table }
    }

    /// The line whose middle pixel sees chainage `c` (a first guess).
    fn guess(&self, c: f64) -> f64 {
        let t = &self.table;
        if t.len() < 2 {
            return f64::NAN;
        }
        let j = t.partition_point(|x| x.0 < c).clamp(1, t.len() - 1);
        let (a, b) = (t[j - 1], t[j]);
        if b.0 > a.0 {
            a.1 + (b.1 - a.1) * (c - a.0) / (b.0 - a.0)
        } else {
            a.1
        }
    }
}

impl SurfaceImage for WholeRunSurface<'_> {
    fn rows(&self) -> u32 {
        self.raster.height
    }
    fn cols(&self) -> u32 {
        self.raster.width
    }
    fn value(&self, row: f64, col: f64) -> Option<f64> {
        tunnelrecon_recon::ortho::bilinear(self.raster, row, col)
    }
    fn surface_of(&self, row: f64, col: f64) -> Option<[f64; 2]> {
        let s = self.img.lining.surface_from_world(self.img.world_of(row, col)?)?;
        Some([s.arc_m, s.chainage_m])
    }
    fn pixel_of(&self, sc: [f64; 2]) -> Option<[f64; 2]> {
        let w = self.img.lining.world_from_surface(SurfacePoint { arc_m: sc[0], chainage_m: sc[1] });
        let (i, k) = self.img.pixel_of(w, self.raster.width, self.guess(sc[1]))?;
        Some([i, k])
    }
    fn world_of(&self, row: f64, col: f64) -> Option<P3> {
        self.img.world_of(row, col)
    }
    fn pixel_size_m(&self, row: f64, col: f64) -> [f64; 2] {
        let d = |a: Option<P3>, b: Option<P3>| match (a, b) {
            (Some(a), Some(b)) => norm(sub(a, b)),
            _ => f64::NAN,
        };
        let w = |r: f64, c: f64| self.img.world_of(r, c);
        [d(w(row - 0.5, col), w(row + 0.5, col)), d(w(row, col - 0.5), w(row, col + 0.5))]
    }
    fn saturation(&self) -> f64 {
        if self.raster.bits == 8 {
            255.0
        } else {
            65535.0
        }
    }
}
