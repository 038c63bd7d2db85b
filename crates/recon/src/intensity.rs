//! Intensity normalisation of a line-scan image for the point clouds.
//!
//! Two things make raw samples poor point intensities. An 8-bit camera and a
//! 16-bit camera in one block would give intensities on different scales, so
//! 8-bit samples are put on the 16-bit scale (`v * 257`, which maps 255 to
//! 65535 exactly). And the lamps light the lining unevenly: the rows of a
//! line-scan image (one per sensor pixel, the same lining arc on every scan
//! line) near the edge of the light fan are darker on every line. Flattening
//! divides each row by its mean over the whole image and multiplies by the
//! image's mean, so every row has the image's mean brightness while the
//! along-track detail (cracks, joints, stains) stays.
//!
//! # Algorithm
//! - `gain_i = overall / mean_i`, with `mean_i` the mean of row `i` over all
//!   scan lines and `overall` the mean of the `mean_i`; a row that is black
//!   on every line (`mean_i = 0`) keeps gain 1.
//! - `value(i, k) = round(sample(i, k) * (257 if 8-bit else 1) * gain_i)`,
//!   clamped to `0..=65535`.

use tunnelrecon_raster::Raster;

/// Per-row gains of one image and its sample depth: [`Normaliser::value`]
/// gives a pixel's intensity on the 16-bit scale.
#[derive(Debug, Clone, PartialEq)]
pub struct Normaliser {
    gain: Vec<f64>,
    eight_bit: bool,
}

impl Normaliser {
    /// The normalisation of `r`: gains from its row means when `flatten`
    /// (see the module doc), else gain 1 on every row.
    pub fn new(r: &Raster, flatten: bool) -> Self {
        let eight_bit = r.bits == 8;
        if !flatten {
            return Normaliser { gain: vec![1.0; r.height as usize], eight_bit };
        }
        let w = r.width as usize;
        let means: Vec<f64> = (0..r.height as usize)
            .map(|i| r.data[i * w..(i + 1) * w].iter().map(|&v| v as f64).sum::<f64>() / w as f64)
            .collect();
        let overall = means.iter().sum::<f64>() / means.len() as f64;
        Normaliser { gain: means.iter().map(|m| if *m > 0.0 { overall / m } else { 1.0 }).collect(), eight_bit }
    }

    /// The gain of every row (sensor pixel), in row order.
    pub fn gains(&self) -> &[f64] {
        &self.gain
    }

    /// The intensity of pixel (row `i`, scan line `k`) of `r` (the raster
    /// this normaliser was made from) on the 16-bit scale.
    ///
    /// # Panics
    /// When `(i, k)` lies outside the raster, as [`Raster::get`].
    pub fn value(&self, r: &Raster, i: u32, k: u32) -> u16 {
        let v = r.get(i, k) as f64 * if self.eight_bit { 257.0 } else { 1.0 };
        (v * self.gain[i as usize]).round().clamp(0.0, 65535.0) as u16
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn raster(height: u32, width: u32, bits: u8, f: impl Fn(u32, u32) -> u16) -> Raster {
        let data = (0..height).flat_map(|i| (0..width).map(move |k| (i, k))).map(|(i, k)| f(i, k)).collect();
        Raster { width, height, bits, data }
    }

    #[test]
    fn a_flat_field_has_gain_one_and_keeps_its_values() {
        let r = raster(5, 7, 16, |_, _| 1234);
        let n = Normaliser::new(&r, true);
        assert_eq!(n.gains(), &[1.0; 5]);
        for (i, k) in [(0, 0), (4, 6), (2, 3)] {
            assert_eq!(n.value(&r, i, k), 1234);
        }
    }

    #[test]
    fn a_known_fall_off_is_flattened() {
        // rows lit 1, 1/2, 1/4 of full: every row comes out with the mean
        // of the row means (3500) as its mean
        let full = [4000u16, 2000, 1000];
        let r = raster(3, 4, 16, |i, k| if k % 2 == 0 { full[i as usize] } else { full[i as usize] * 2 });
        let n = Normaliser::new(&r, true);
        let means = [6000.0, 3000.0, 1500.0];
        let overall = 3500.0;
        for i in 0..3 {
            assert!((n.gains()[i] - overall / means[i]).abs() < 1e-12);
            // the along-track detail (x2 on odd lines) stays
            let (even, odd) = (n.value(&r, i as u32, 0) as f64, n.value(&r, i as u32, 1) as f64);
            assert!((even - overall * 2.0 / 3.0).abs() <= 0.5, "row {i}: {even}");
            assert!((odd - overall * 4.0 / 3.0).abs() <= 0.5, "row {i}: {odd}");
        }
    }

    #[test]
    fn eight_bit_goes_to_the_sixteen_bit_scale_and_black_rows_keep_gain_one() {
        let r = raster(2, 3, 8, |i, _| if i == 0 { 255 } else { 0 });
        let off = Normaliser::new(&r, false);
        assert_eq!(off.value(&r, 0, 1), 65535);
        let on = Normaliser::new(&r, true);
        assert_eq!(on.gains()[1], 1.0);
        assert_eq!(on.value(&r, 1, 2), 0);
        // row 0 at twice the mean of the row means (255/2): 65535 * 0.5, rounded
        assert_eq!(on.value(&r, 0, 0), (65535.0f64 * 0.5).round() as u16);
    }
}
