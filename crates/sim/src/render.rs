//! Rendering line-scan images from the true geometry.
//!
//! Each pixel `i` of scan line `k` sees the footprint between the rays of
//! its edges `i - 1/2` and `i + 1/2`, cast into the *true* lining at the
//! chainages of the line's exposure `c(k) -/+ step/2`. The footprint is
//! split into `supersample^2` sub-footprints; on each, the features are
//! integrated exactly (see [`crate::features`]) over the concrete texture
//! sampled at its centre. Illumination is a line lamp at the camera:
//! irradiance `cos(incidence) (3 m / range)^1.5`, with `cos^2` vignetting
//! across the view (the paper's darker ceiling edges). Sensor noise is
//! shot noise of a 20 000 e- well plus 10 e- read noise.

use crate::camera::{TrueCamera, TruePose};
use crate::features::Features;
use crate::texture::concrete;
use crate::tunnel::{ArcTable, TrueTunnel};
use rayon::prelude::*;
use serde::Serialize;
use std::path::Path;
use tunnelrecon_geometry::rng::Rng;
use tunnelrecon_raster::{BitDepth, RasterError, TiledTiffWriter};

/// One image to render: camera, pose, along-track sampling.
#[derive(Debug, Clone, Serialize)]
pub struct ImageSpec {
    /// image id
    pub id: String,
    /// camera name
    pub camera_name: String,
    /// intrinsics
    pub camera: TrueCamera,
    /// pose in the section (relative to the true lining centre)
    pub pose: TruePose,
    /// chainage of scan line 0 (m)
    pub chainage_start_m: f64,
    /// along-track step (m per line)
    pub line_step_m: f64,
    /// number of scan lines (the TIFF's width)
    pub lines: u32,
    /// block index
    pub block: usize,
}

/// How to render.
#[derive(Debug, Clone, Copy)]
pub struct RenderParams {
    /// sub-footprints per pixel along each axis (1 or more)
    pub supersample: u32,
    /// add sensor noise
    pub noise: bool,
    /// output depth
    pub bit_depth: BitDepth,
    /// seed of the texture (the wall) and of the noise
    pub seed: u64,
    /// replace the concrete by a uniform reflectance (for measurement tests)
    pub flat_texture: Option<f64>,
    /// illumination on or off (off: the value is the reflectance)
    pub illumination: bool,
    /// exposure gain (the 8-bit cameras of the presets expose 2.5x longer)
    pub gain: f64,
    /// seed of the sensor noise when it is not `seed`'s (a second epoch:
    /// the same wall, another exposure)
    pub noise_seed: Option<u64>,
}

impl Default for RenderParams {
    fn default() -> Self {
        RenderParams {
            supersample: 2,
            noise: true,
            bit_depth: BitDepth::U16,
            seed: 1,
            flat_texture: None,
            illumination: true,
            gain: 1.0,
            noise_seed: None,
        }
    }
}

const FULL_WELL_E: f64 = 20_000.0;
const READ_NOISE_E: f64 = 10.0;
const ROAD_REFLECTANCE: f64 = 0.12;

/// Pre-computed per image: the undistorted tangent of every sub-edge ray.
struct Rays {
    dirs: Vec<[f64; 2]>,
    vignette: Vec<f64>,
}

fn rays(spec: &ImageSpec, ns: u32) -> Rays {
    let n = spec.camera.pixels * ns + 1;
    let mut dirs = Vec::with_capacity(n as usize);
    let mut vignette = Vec::with_capacity(n as usize);
    for e in 0..n {
        let i = -0.5 + e as f64 / ns as f64;
        let b = spec.camera.beta(&spec.pose, i);
        dirs.push([b.cos(), b.sin()]);
        let u = spec.camera.u_of_pixel(i);
        vignette.push(1.0 / (1.0 + u * u));
    }
    Rays { dirs, vignette }
}

/// One scan line: `pixels` values in [0, 1] before noise and quantisation.
fn line_values(
    t: &TrueTunnel,
    table: &ArcTable,
    f: &Features,
    spec: &ImageSpec,
    r: &Rays,
    p: &RenderParams,
    k: u32,
) -> Vec<f64> {
    let ns = p.supersample.max(1);
    let step = spec.line_step_m;
    let c_mid = spec.chainage_start_m + step * k as f64;
    let lf = f.slice(c_mid - 0.5 * step, c_mid + 0.5 * step);
    let origin = [spec.pose.x_s_m, spec.pose.y_s_m];
    let n = spec.camera.pixels as usize;
    let mut acc = vec![0.0; n];
    for j in 0..ns {
        let c0 = c_mid - 0.5 * step + step * j as f64 / ns as f64;
        let c1 = c0 + step / ns as f64;
        let cs = 0.5 * (c0 + c1);
        // hits of every sub-edge ray at this sub-line's chainage
        let hits: Vec<(f64, f64, f64, bool)> = r
            .dirs
            .iter()
            .map(|d| match t.cast(table, cs, origin, *d) {
                Some(h) if h.point[1] >= t.road_y_m => {
                    // the ray leaves the camera outward, along the outward normal
                    let inc = h.normal[0] * d[0] + h.normal[1] * d[1];
                    (h.sigma_m, h.range_m, inc, false)
                }
                _ => {
                    // below the road level: the road surface
                    if d[1] < 0.0 {
                        let s = (t.road_y_m - origin[1]) / d[1];
                        (origin[0] + s * d[0], s, -d[1], true)
                    } else {
                        (0.0, f64::INFINITY, 0.0, true)
                    }
                }
            })
            .collect();
        for i in 0..n {
            for m in 0..ns as usize {
                let e = i * ns as usize + m;
                let (sa, ra, ia, road_a) = hits[e];
                let (sb, rb, ib, road_b) = hits[e + 1];
                let (s0, s1) = if sa <= sb { (sa, sb) } else { (sb, sa) };
                let sm = 0.5 * (s0 + s1);
                let refl = if road_a || road_b {
                    ROAD_REFLECTANCE
                } else {
                    let base = p.flat_texture.unwrap_or_else(|| concrete(sm, cs, p.seed));
                    lf.shade(base, s0, s1, c0, c1)
                };
                let light = if p.illumination {
                    let range = 0.5 * (ra + rb);
                    let inc = (0.5 * (ia + ib)).max(0.0);
                    let vig = 0.5 * (r.vignette[e] + r.vignette[e + 1]);
                    if range.is_finite() {
                        p.gain * 0.9 * inc * (3.0 / range).powf(1.5) * vig * vig
                    } else {
                        0.0
                    }
                } else {
                    1.0
                };
                acc[i] += refl * light;
            }
        }
    }
    let norm = (ns * ns) as f64;
    acc.iter_mut().for_each(|v| *v /= norm);
    acc
}

/// Quantise a line, with sensor noise from the line's own random stream.
pub(crate) fn quantise(values: &[f64], p: &RenderParams, image_seed: u64, k: u32) -> Vec<u16> {
    let mut rng = Rng::derive(p.noise_seed.unwrap_or(p.seed) ^ image_seed, k as u64);
    let max = p.bit_depth.max_value();
    values
        .iter()
        .map(|&v| {
            let mut v = v.clamp(0.0, 1.0);
            if p.noise {
                let e = v * FULL_WELL_E;
                v = (e + rng.normal() * (e + READ_NOISE_E * READ_NOISE_E).sqrt()) / FULL_WELL_E;
            }
            (v.clamp(0.0, 1.0) * max).round() as u16
        })
        .collect()
}

pub(crate) fn image_seed(id: &str) -> u64 {
    id.bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| (h ^ b as u64).wrapping_mul(0x100_0000_01b3))
}

/// Render one scan line to samples (for tests and spot checks).
pub fn render_line(
    t: &TrueTunnel,
    table: &ArcTable,
    f: &Features,
    spec: &ImageSpec,
    p: &RenderParams,
    k: u32,
) -> Vec<u16> {
    let r = rays(spec, p.supersample.max(1));
    quantise(&line_values(t, table, f, spec, &r, p, k), p, image_seed(&spec.id), k)
}

/// Render an image to a tiled TIFF (`lines` wide, `pixels` high), a band of
/// one tile width of scan lines at a time (memory: one band).
/// `progress(lines_done)` is called after each band.
///
/// # Errors
/// I/O errors of the TIFF.
pub fn render_tiff(
    path: &Path,
    t: &TrueTunnel,
    table: &ArcTable,
    f: &Features,
    spec: &ImageSpec,
    p: &RenderParams,
    description: &str,
    progress: &(dyn Fn(u32) + Sync),
) -> Result<(), RasterError> {
    let r = rays(spec, p.supersample.max(1));
    let seed = image_seed(&spec.id);
    let line = |k: u32| quantise(&line_values(t, table, f, spec, &r, p, k), p, seed, k);
    write_lines_tiff(path, spec.lines, spec.camera.pixels, p.bit_depth, description, &line, progress)
}

/// Write a line-scan TIFF (`lines` wide, `pixels` high) from its scan
/// lines, a band of one tile width at a time (memory: one band), the lines
/// of a band in parallel; `progress(lines_done)` after each band.
///
/// # Errors
/// I/O errors of the TIFF.
pub(crate) fn write_lines_tiff(
    path: &Path,
    lines: u32,
    pixels: u32,
    depth: BitDepth,
    description: &str,
    line: &(dyn Fn(u32) -> Vec<u16> + Sync),
    progress: &(dyn Fn(u32) + Sync),
) -> Result<(), RasterError> {
    let tile = 256u32;
    let n = pixels;
    let mut w = TiledTiffWriter::create(path, lines, n, tile, depth, description)?;
    let (nx, ny) = w.tiles();
    for tx in 0..nx {
        let k0 = tx * tile;
        let cols: Vec<Vec<u16>> = (k0..(k0 + tile).min(lines)).into_par_iter().map(line).collect();
        for ty in 0..ny {
            let mut buf = vec![0u16; (tile * tile) as usize];
            for (ci, col) in cols.iter().enumerate() {
                for rr in 0..tile {
                    let i = ty * tile + rr;
                    if i < n {
                        buf[(rr * tile) as usize + ci] = col[i as usize];
                    }
                }
            }
            w.write_tile_u16(tx, ty, &buf)?;
        }
        progress((k0 + tile).min(lines));
    }
    w.finish()
}
