//! Measurements on a calibrated image or an orthophoto: pixels to world
//! points, polyline lengths, crack widths in millimetres.
//!
//! # Files, one procedure each
//! - `images`: the two [`SurfaceImage`]s (a calibrated line-scan image, an
//!   orthophoto): pixel <-> lining <-> world, bilinear values.
//! - `crack`: crack widths by the area method (its docs say how).

mod crack;
mod images;

pub use crack::{crack_widths, CrackWidth, VertexWidth};
pub use images::{LineScanImage, OrthoImage};

use tunnelrecon_geometry::P3;

/// An image whose pixels lie on the lining: (row, col) <-> surface
/// coordinates (arc `s`, chainage `c`, m) <-> world.
pub trait SurfaceImage: Sync {
    /// rows (TIFF height)
    fn rows(&self) -> u32;
    /// columns (TIFF width)
    fn cols(&self) -> u32;
    /// the intensity at a fractional pixel (bilinear), `None` outside the
    /// image or on no-data
    fn value(&self, row: f64, col: f64) -> Option<f64>;
    /// surface coordinates `[s, c]` of a pixel
    fn surface_of(&self, row: f64, col: f64) -> Option<[f64; 2]>;
    /// the pixel `[row, col]` of surface coordinates
    fn pixel_of(&self, sc: [f64; 2]) -> Option<[f64; 2]>;
    /// the world point of a pixel
    fn world_of(&self, row: f64, col: f64) -> Option<P3>;
    /// the pixel's size on the lining along `s` and along `c` (m)
    fn pixel_size_m(&self, row: f64, col: f64) -> [f64; 2];
    /// the value at which the sensor clips (255 or 65535)
    fn saturation(&self) -> f64;
}

/// The 3D length of a polyline of world points (sum of the chords).
pub fn length_m(points: &[P3]) -> f64 {
    points.windows(2).map(|w| ((0..3).map(|k| (w[1][k] - w[0][k]).powi(2)).sum::<f64>()).sqrt()).sum()
}

/// The square-target check: four corners in order around the square; the
/// four sides and the two diagonals (m).
pub fn square_check(c: &[P3; 4]) -> ([f64; 4], [f64; 2]) {
    let d = |a: P3, b: P3| ((0..3).map(|k| (a[k] - b[k]).powi(2)).sum::<f64>()).sqrt();
    ([d(c[0], c[1]), d(c[1], c[2]), d(c[2], c[3]), d(c[3], c[0])], [d(c[0], c[2]), d(c[1], c[3])])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn square_sides_and_diagonals() {
        let (s, d) = square_check(&[[0.0, 0.0, 0.0], [0.2, 0.0, 0.0], [0.2, 0.2, 0.0], [0.0, 0.2, 0.0]]);
        assert!(s.iter().all(|v| (v - 0.2).abs() < 1e-12));
        assert!(d.iter().all(|v| (v - 0.2 * 2f64.sqrt()).abs() < 1e-12));
        assert!((length_m(&[[0.0; 3], [3.0, 4.0, 0.0], [3.0, 4.0, 1.0]]) - 6.0).abs() < 1e-12);
    }
}
