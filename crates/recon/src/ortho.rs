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

fn bilinear(r: &Raster, i: f64, k: f64) -> Option<f64> {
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
        .map(|s| s.profile)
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
    // preview: stretched between the 1st and 99th percentile of the data
    let vals: Vec<f64> = prev_sum.iter().zip(&prev_n).filter(|(_, &n)| n > 0).map(|(s, &n)| s / n as f64).collect();
    let mut sorted = vals.clone();
    sorted.sort_by(f64::total_cmp);
    let (lo, hi) = if sorted.is_empty() {
        (0.0, 1.0)
    } else {
        (sorted[sorted.len() / 100], sorted[sorted.len() * 99 / 100].max(sorted[sorted.len() / 100] + 1e-9))
    };
    let preview: Vec<u8> = prev_sum
        .iter()
        .zip(&prev_n)
        .map(|(s, &n)| if n == 0 { 0 } else { ((s / n as f64 - lo) / (hi - lo) * 254.0 + 1.0).clamp(1.0, 255.0) as u8 })
        .collect();
    Ok(OrthoResult {
        covered_fraction: covered as f64 / (p.width as f64 * p.height as f64),
        preview_width: pw,
        preview_height: ph,
        preview,
    })
}

/// The geometry of an orthophoto: ortho pixel <-> (arc, chainage) <-> world.
#[derive(Debug, Clone, Copy, Serialize, serde::Deserialize)]
pub struct OrthoGeometry {
    /// pixel size (m)
    pub resolution_m: f64,
    /// chainage at the outer edge of column 0 (m)
    pub chainage_origin_m: f64,
    /// arc coordinate at the outer edge of row 0 (m); arcs decrease with the row
    pub arc_origin_m: f64,
    /// the block's representative ellipse (block-frame section coordinates)
    pub profile: tunnelrecon_geometry::Ellipse,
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
        Prismatic::new(ProfileModel::from(self.profile), self.frame)
    }
}
