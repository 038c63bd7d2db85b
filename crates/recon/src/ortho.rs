//! The developed orthophoto of a block.
//!
//! Columns are chainage, rows are arc length along the block's profile from
//! the lowest covered point of the left wall, over the crown, to the right
//! wall. Every output pixel is inverse-mapped: its arc position gives a
//! point of the profile, seen by sensor pixel `i` of the image that owns
//! that arc ([`crate::stitch`]); its chainage gives the scan line `k`; the
//! image is sampled bilinearly at `(i, k)`. Across a seam the two images
//! are blended linearly over `feather_m`.

use crate::stitch::Assignment;
use crate::{ReconError, Sensor};
use rayon::prelude::*;
use serde::Serialize;
use std::path::Path;
use tunnelrecon_geometry::lining::{LiningSurface, SurfacePoint};
use tunnelrecon_geometry::{Prismatic, Profile, ProfileModel};
use tunnelrecon_raster::{BitDepth, Raster, TiledTiffWriter};

/// Parameters of [`render`].
#[derive(Debug, Clone, Copy)]
pub struct OrthoParams {
    /// pixel size (m), default 0.001
    pub resolution_m: f64,
    /// seam blending width (m), default 0.02
    pub feather_m: f64,
    /// chainage of the outer edge of column 0 (m)
    pub chainage_origin_m: f64,
    /// columns
    pub width: u32,
    /// arc coordinate of the outer edge of row 0 (m); arcs decrease downward
    pub arc_origin_m: f64,
    /// rows
    pub height: u32,
    /// output depth
    pub bit_depth: BitDepth,
    /// largest side of the preview (px)
    pub preview_max_px: u32,
}

/// What [`render`] produced besides the TIFF.
#[derive(Debug, Clone, Serialize)]
pub struct OrthoResult {
    /// output pixels with data
    pub covered_fraction: f64,
    /// preview width
    pub preview_width: u32,
    /// preview height
    pub preview_height: u32,
    /// the preview (8 bit)
    #[serde(skip)]
    pub preview: Vec<u8>,
}

/// The image sampled bilinearly at fractional (row `i`, column `k`); `None`
/// outside it. The ellipse's and the lofted lining's orthos share it.
pub fn bilinear(r: &Raster, i: f64, k: f64) -> Option<f64> {
    let (h, w) = (r.height as f64, r.width as f64);
    if !(i >= 0.0 && k >= 0.0 && i <= h - 1.0 && k <= w - 1.0) {
        return None;
    }
    let (i0, k0) = (i.floor() as u32, k.floor() as u32);
    let (i1, k1) = ((i0 + 1).min(r.height - 1), (k0 + 1).min(r.width - 1));
    let (fi, fk) = (i - i0 as f64, k - k0 as f64);
    let g = |a: u32, b: u32| r.get(a, b) as f64;
    let top = g(i0, k0) + fk * (g(i0, k1) - g(i0, k0));
    let bot = g(i1, k0) + fk * (g(i1, k1) - g(i1, k0));
    Some(top + fi * (bot - top))
}

/// Render the orthophoto to `path`. `rasters[m]` is loaded on demand by
/// `load(m)` and dropped when the rows no longer need it (so at most the
/// images of two neighbouring arc intervals are in memory).
///
/// # Errors
/// Loading an image, writing the TIFF.
pub fn render(
    path: &Path,
    sensors: &[&Sensor],
    asg: &Assignment,
    p: &OrthoParams,
    load: &dyn Fn(usize) -> Result<Raster, ReconError>,
    progress: &dyn Fn(u32, u32),
) -> Result<OrthoResult, ReconError> {
    let tile = 256u32;
    let mut w =
        TiledTiffWriter::create(path, p.width, p.height, tile, p.bit_depth, "tunnelrecon developed orthophoto")?;
    let (nx, ny) = w.tiles();
    let profile = sensors
        .first()
        .map(|s| s.profile.clone())
        .ok_or_else(|| ReconError::Invalid("an orthophoto needs at least one image".into()))?;
    let factor = p.width.max(p.height).div_ceil(p.preview_max_px.max(1)).max(1);
    let (pw, ph) = (p.width.div_ceil(factor), p.height.div_ceil(factor));
    let mut prev_sum = vec![0.0f64; (pw * ph) as usize];
    let mut prev_n = vec![0u32; (pw * ph) as usize];
    let mut cache: Vec<Option<Raster>> = (0..sensors.len()).map(|_| None).collect();
    let mut covered = 0u64;
    let scale = p.bit_depth.max_value();
    for ty in 0..ny {
        let r0 = ty * tile;
        let rows: Vec<u32> = (r0..(r0 + tile).min(p.height)).collect();
        // per row: the weights and sensor pixel of each contributing image
        let row_src: Vec<Vec<(usize, f64, f64)>> = rows
            .iter()
            .map(|&r| {
                let s = p.arc_origin_m - (r as f64 + 0.5) * p.resolution_m;
                let (pt, _) = profile.point_at_arc(s);
                let mut src: Vec<(usize, f64)> = Vec::new();
                if let Some(o) = asg.owner(s) {
                    src.push((o, 1.0));
                }
                for seam in &asg.seams {
                    let d = s - seam.arc_m;
                    if d.abs() < 0.5 * p.feather_m {
                        let wa = (d / p.feather_m + 0.5).clamp(0.0, 1.0);
                        src = vec![(seam.below, 1.0 - wa), (seam.above, wa)];
                    }
                }
                src.into_iter()
                    .filter_map(|(m, wt)| sensors[m].pixel_of_section(pt).map(|i| (m, wt, i)))
                    .filter(|x| x.1 > 0.0)
                    .collect()
            })
            .collect();
        let needed: std::collections::BTreeSet<usize> = row_src.iter().flatten().map(|x| x.0).collect();
        for (m, slot) in cache.iter_mut().enumerate() {
            if !needed.contains(&m) {
                *slot = None;
            } else if slot.is_none() {
                *slot = Some(load(m)?);
            }
        }
        // the band, row-major
        let width = p.width as usize;
        let mut band = vec![0u16; rows.len() * width];
        let cache_ref = &cache;
        let band_cov: u64 = band
            .par_chunks_mut(width)
            .zip(row_src.par_iter())
            .map(|(out, src)| {
                let mut n = 0u64;
                for (col, v) in out.iter_mut().enumerate() {
                    let c = p.chainage_origin_m + (col as f64 + 0.5) * p.resolution_m;
                    let (mut acc, mut wsum) = (0.0, 0.0);
                    for &(m, wt, i) in src {
                        let Some(r) = &cache_ref[m] else { continue };
                        let k = sensors[m].line_of_chainage(c);
                        if let Some(val) = bilinear(r, i, k) {
                            // 8-bit images on the 16-bit scale
                            let v16 = if r.bits == 8 { val * 257.0 } else { val };
                            acc += wt * v16;
                            wsum += wt;
                        }
                    }
                    if wsum > 0.0 {
                        let v16 = acc / wsum;
                        *v = if scale < 300.0 {
                            (v16 / 257.0).round().clamp(1.0, 255.0) as u16
                        } else {
                            v16.round().clamp(1.0, 65535.0) as u16
                        };
                        n += 1;
                    }
                }
                n
            })
            .sum();
        covered += band_cov;
        for (q, &r) in rows.iter().enumerate() {
            let pr = (r / factor) as usize;
            for col in 0..width {
                let v = band[q * width + col];
                if v > 0 {
                    let idx = pr * pw as usize + col / factor as usize;
                    prev_sum[idx] += v as f64 / scale;
                    prev_n[idx] += 1;
                }
            }
        }
        for tx in 0..nx {
            let mut buf = vec![0u16; (tile * tile) as usize];
            for (q, _) in rows.iter().enumerate() {
                for cc in 0..tile {
                    let col = (tx * tile + cc) as usize;
                    if col < width {
                        buf[q * tile as usize + cc as usize] = band[q * width + col];
                    }
                }
            }
            w.write_tile_u16(tx, ty, &buf)?;
        }
        progress(rows.last().map_or(0, |r| r + 1), p.height);
    }
    w.finish()?;
    let preview = stretched_preview(&prev_sum, &prev_n);
    Ok(OrthoResult {
        covered_fraction: covered as f64 / (p.width as f64 * p.height as f64),
        preview_width: pw,
        preview_height: ph,
        preview,
    })
}

/// A sample on the 16-bit scale (8-bit images times 257).
pub(crate) fn on_16_bit(r: &Raster, val: f64) -> f64 {
    if r.bits == 8 {
        val * 257.0
    } else {
        val
    }
}

/// A blended sample (16-bit scale) as the output depth stores it (full
/// scale `scale`), at least 1 (0 is no data).
pub(crate) fn quantised(v16: f64, scale: f64) -> u16 {
    if scale < 300.0 {
        (v16 / 257.0).round().clamp(1.0, 255.0) as u16
    } else {
        v16.round().clamp(1.0, 65535.0) as u16
    }
}

/// The preview's sums: every `factor`-th pixel cell of a `pw` x `ph` grid.
pub(crate) struct PreviewSums {
    pub(crate) factor: u32,
    pub(crate) pw: u32,
    pub(crate) ph: u32,
    sum: Vec<f64>,
    n: Vec<u32>,
}

impl PreviewSums {
    /// The sums of a `p.width` x `p.height` ortho, at most `p.preview_max_px` a side.
    pub(crate) fn new(p: &OrthoParams) -> Self {
        let factor = p.width.max(p.height).div_ceil(p.preview_max_px.max(1)).max(1);
        let (pw, ph) = (p.width.div_ceil(factor), p.height.div_ceil(factor));
        PreviewSums { factor, pw, ph, sum: vec![0.0; (pw * ph) as usize], n: vec![0; (pw * ph) as usize] }
    }
    /// Add ortho column `col`'s samples (full scale `scale`).
    pub(crate) fn add_column(&mut self, col: u32, data: &[u16], scale: f64) {
        let pc = (col / self.factor) as usize;
        for (row, &v) in data.iter().enumerate() {
            if v > 0 {
                let idx = (row / self.factor as usize) * self.pw as usize + pc;
                self.sum[idx] += v as f64 / scale;
                self.n[idx] += 1;
            }
        }
    }
    /// The 8-bit preview.
    pub(crate) fn preview(&self) -> Vec<u8> {
        stretched_preview(&self.sum, &self.n)
    }
}

/// Write tile column `tx` of `ny` tiles from its columns' samples (each
/// `height` rows; rows past it and columns past the slice are 0).
pub(crate) fn write_column_tiles(
    w: &mut TiledTiffWriter,
    tx: u32,
    ny: u32,
    tile: u32,
    columns: &[&[u16]],
    height: usize,
) -> Result<(), ReconError> {
    for ty in 0..ny {
        let mut buf = vec![0u16; (tile * tile) as usize];
        for (q, data) in columns.iter().enumerate() {
            for rr in 0..tile as usize {
                let row = ty as usize * tile as usize + rr;
                if row < height {
                    buf[rr * tile as usize + q] = data[row];
                }
            }
        }
        w.write_tile_u16(tx, ty, &buf)?;
    }
    Ok(())
}

/// The 8-bit preview of summed samples: each cell's mean stretched between
/// the 1st and 99th percentile of the cells with data (0: no data).
pub(crate) fn stretched_preview(prev_sum: &[f64], prev_n: &[u32]) -> Vec<u8> {
    let mut sorted: Vec<f64> =
        prev_sum.iter().zip(prev_n).filter(|(_, &n)| n > 0).map(|(s, &n)| s / n as f64).collect();
    sorted.sort_by(f64::total_cmp);
    let (lo, hi) = if sorted.is_empty() {
        (0.0, 1.0)
    } else {
        (sorted[sorted.len() / 100], sorted[sorted.len() * 99 / 100].max(sorted[sorted.len() / 100] + 1e-9))
    };
    prev_sum
        .iter()
        .zip(prev_n)
        .map(|(s, &n)| if n == 0 { 0 } else { ((s / n as f64 - lo) / (hi - lo) * 254.0 + 1.0).clamp(1.0, 255.0) as u8 })
        .collect()
}

/// The geometry of an orthophoto: ortho pixel <-> (arc, chainage) <-> world.
#[derive(Debug, Clone, Serialize, serde::Deserialize)]
pub struct OrthoGeometry {
    /// pixel size (m)
    pub resolution_m: f64,
    /// chainage at the outer edge of column 0 (m)
    pub chainage_origin_m: f64,
    /// arc coordinate at the outer edge of row 0 (m); arcs decrease with the row
    pub arc_origin_m: f64,
    /// the block's representative profile (block-frame section coordinates)
    pub profile: ProfileModel,
    /// the block frame
    pub frame: tunnelrecon_geometry::BlockFrame,
}

impl OrthoGeometry {
    /// Arc and chainage of ortho pixel (row, col), fractional allowed
    /// (integers are pixel centres).
    pub fn arc_chainage(&self, row: f64, col: f64) -> (f64, f64) {
        (self.arc_origin_m - (row + 0.5) * self.resolution_m, self.chainage_origin_m + (col + 0.5) * self.resolution_m)
    }
    /// World point of ortho pixel (row, col).
    pub fn pixel_to_world(&self, row: f64, col: f64) -> [f64; 3] {
        let (s, c) = self.arc_chainage(row, col);
        self.surface().world_from_surface(SurfacePoint { arc_m: s, chainage_m: c })
    }
    /// Ortho pixel (row, col) of a world point (projected onto the profile).
    pub fn world_to_pixel(&self, w: [f64; 3]) -> (f64, f64) {
        let SurfacePoint { arc_m: s, chainage_m: c } = self.surface().surface_point_of(w);
        ((self.arc_origin_m - s) / self.resolution_m - 0.5, (c - self.chainage_origin_m) / self.resolution_m - 0.5)
    }
    /// The lining the orthophoto develops: the block's profile along its axis.
    pub fn surface(&self) -> Prismatic {
        Prismatic::new(self.profile.clone(), self.frame)
    }
}

impl OrthoParams {
    /// The parameters of the orthophoto that covers a block's images: every
    /// scan line of every image (from the outer edge of the first line to
    /// that of the last) within `chainage_limits_m` (the block's chainage
    /// range), and every sensor pixel's arc. `maps[m]` is the mapping of
    /// `sensors[m]`, which has `lines[m]` scan lines. The chainage origin is
    /// floored and the arc origin ceiled to a multiple of `resolution_m`, so
    /// the pixel grids of neighbouring blocks line up. `feather_m` 0.02 and
    /// `preview_max_px` 4096 are the defaults.
    ///
    /// # Errors
    /// No image, slices of different lengths, a resolution that is not a
    /// positive length, or an extent that is not finite.
    pub fn covering(
        sensors: &[&Sensor],
        maps: &[crate::ImageMapping],
        lines: &[u32],
        chainage_limits_m: [f64; 2],
        resolution_m: f64,
        bit_depth: BitDepth,
    ) -> Result<OrthoParams, ReconError> {
        if sensors.is_empty() || maps.len() != sensors.len() || lines.len() != sensors.len() {
            return Err(ReconError::Invalid(format!(
                "an orthophoto's extent needs one mapping and one line count per image (got {} images, {} mappings, {} line counts)",
                sensors.len(),
                maps.len(),
                lines.len()
            )));
        }
        if !(resolution_m > 0.0 && resolution_m.is_finite()) {
            return Err(ReconError::Invalid(format!(
                "ortho resolution {resolution_m} m: must be a positive length in metres"
            )));
        }
        let res = resolution_m;
        let (mut c_lo, mut c_hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for (s, &n) in sensors.iter().zip(lines) {
            let (a, b) = (s.chainage_of_line(-0.5), s.chainage_of_line(n as f64 - 0.5));
            c_lo = c_lo.min(a.min(b));
            c_hi = c_hi.max(a.max(b));
        }
        c_lo = c_lo.max(chainage_limits_m[0]);
        c_hi = c_hi.min(chainage_limits_m[1]);
        let (s_lo, s_hi) = maps
            .iter()
            .flat_map(|m| m.arc_m.iter())
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), v| (l.min(*v), h.max(*v)));
        let c0 = (c_lo / res).floor() * res;
        let a0 = (s_hi / res).ceil() * res;
        if ![c0, c_hi, a0, s_lo].iter().all(|v| v.is_finite()) {
            return Err(ReconError::Invalid(format!(
                "the images cover no finite extent (chainage {c_lo} .. {c_hi} m, arc {s_lo} .. {s_hi} m): no pixels or lines, or chainage limits {chainage_limits_m:?} outside the images"
            )));
        }
        let width = ((c_hi - c0) / res).ceil().max(1.0) as u32;
        let height = ((a0 - s_lo) / res).ceil().max(1.0) as u32;
        Ok(OrthoParams {
            resolution_m: res,
            feather_m: 0.02,
            chainage_origin_m: c0,
            width,
            arc_origin_m: a0,
            height,
            bit_depth,
            preview_max_px: 4096,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mapping::tests::sensor;
    use crate::ImageMapping;
    use tunnelrecon_camera::Direction;

    #[test]
    fn covering_spans_every_line_and_pixel_on_a_grid_aligned_to_the_resolution() {
        // two images, the second further along and on the other wall
        let a = sensor(-1.5, 1.0, 159.0, Direction::Ccw);
        let mut b = sensor(1.5, 1.0, 21.0, Direction::Cw);
        b.chainage_start_m = 4.0;
        let maps = [ImageMapping::new(&a).unwrap(), ImageMapping::new(&b).unwrap()];
        let res = 0.001;
        let p = OrthoParams::covering(&[&a, &b], &maps, &[1000, 1500], [0.0, 100.0], res, BitDepth::U8).unwrap();
        // chainage: a's first line edge 3.0 - 0.001 to b's last 4.0 + 0.002 * 1499.5
        let (c_lo, c_hi) = (3.0 - 0.5 * 0.002, 4.0 + 0.002 * 1499.5);
        assert!(p.chainage_origin_m <= c_lo && c_lo - p.chainage_origin_m < res);
        assert!((p.chainage_origin_m / res - (p.chainage_origin_m / res).round()).abs() < 1e-6);
        let c_end = p.chainage_origin_m + p.width as f64 * res;
        assert!(c_end >= c_hi - 1e-9 && c_end - c_hi < res);
        // arc: the brute-force range of both images' pixel arcs
        let arcs: Vec<f64> = maps.iter().flat_map(|m| m.arc_m.iter().copied()).collect();
        let (s_lo, s_hi) = (
            arcs.iter().copied().fold(f64::INFINITY, f64::min),
            arcs.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        );
        assert!(p.arc_origin_m >= s_hi && p.arc_origin_m - s_hi < res);
        let a_end = p.arc_origin_m - p.height as f64 * res;
        assert!(a_end <= s_lo + 1e-9 && s_lo - a_end < res);
        assert_eq!((p.feather_m, p.preview_max_px, p.bit_depth), (0.02, 4096, BitDepth::U8));
        // the block's chainage range clips the extent
        let q = OrthoParams::covering(&[&a, &b], &maps, &[1000, 1500], [3.5, 4.5], res, BitDepth::U16).unwrap();
        assert!((q.chainage_origin_m - 3.5).abs() < 1e-9);
        assert_eq!(q.width, 1000);
    }

    #[test]
    fn covering_without_images_or_with_a_bad_resolution_is_an_error() {
        let a = sensor(-1.5, 1.0, 159.0, Direction::Ccw);
        let maps = [ImageMapping::new(&a).unwrap()];
        assert!(OrthoParams::covering(&[], &[], &[], [0.0, 1.0], 0.001, BitDepth::U8).is_err());
        assert!(OrthoParams::covering(&[&a], &maps, &[], [0.0, 1.0], 0.001, BitDepth::U8).is_err());
        for res in [0.0, -0.001, f64::NAN] {
            assert!(OrthoParams::covering(&[&a], &maps, &[10], [0.0, 100.0], res, BitDepth::U8).is_err());
        }
        assert!(OrthoParams::covering(&[&a], &maps, &[10], [0.0, 100.0], 0.001, BitDepth::U8).is_ok());
    }
}
