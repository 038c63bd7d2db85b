//! The developed orthophoto of images with per-line poses (whole-run
//! images) on a lining swept along a curved centre line
//! (docs/trajectory.md, "The developed ortho of whole-run images").
//!
//! # Developed coordinates
//! Columns are chainage along the centre line (its 3-D arc length) at
//! `resolution_m`, rows the arc of the lining's profile at that chainage
//! (the [`LiningSurface`]'s own arc: for the ellipse model the block
//! ortho's, counter-clockwise from the bottom), decreasing with the row:
//! `s = arc_origin_m - (row + 0.5) res`, `c = chainage_origin_m + (col +
//! 0.5) res`, the world point the lining's `world_from_surface(s, c)` (the
//! profile at `c` in the centre line's section frame there). Along a
//! column the rows are true lengths; along a row the lining's length per
//! metre of chainage is `1 + x / R` at section abscissa `x` on a curve of
//! radius `R` (the outer wall longer, the inner shorter): the sidecar
//! records the range.
//!
//! # Inverse mapping
//! Every output pixel's world point is sent through the inverse of the
//! owning image ([`crate::inverse::pixel_of_world`]: the scan line whose
//! camera plane holds it, the sensor pixel of its in-plane angle; the
//! previous row's line the next row's first guess), and the image is
//! sampled bilinearly there; down a column each row's point is inverted
//! from the previous row's line and pose
//! ([`crate::inverse::pixel_of_world_tracked`]: one pose a pixel). The owner is the block's stitching (one
//! [`Assignment`] on the arcs, the images' arcs at their middle lines in
//! the block), blended over `feather_m` across a seam. Pixels no image
//! sees (outside the lines, the sensor, or the stitching's arcs) are no
//! data (0).

use crate::inverse::{pixel_of_world_tracked, Track};
use crate::ortho::{bilinear, on_16_bit, quantised, write_column_tiles, OrthoParams, OrthoResult, PreviewSums};
use crate::stitch::Assignment;
use crate::ReconError;
use rayon::prelude::*;
use std::path::Path;
use std::sync::Arc;
use tunnelrecon_camera::{Intrinsics, LinePoses};
use tunnelrecon_geometry::lining::{LiningSurface, SurfacePoint};
use tunnelrecon_geometry::{Profile, ProfileModel, P3};
use tunnelrecon_raster::{Raster, TiledTiffWriter};

/// Ortho columns rendered together, row by row (their scan lines share the
/// source images' cache lines).
const COLUMNS_TOGETHER: usize = 16;

/// One image with per-line poses, as the ortho reads it.
pub struct SweptView<'a> {
    /// its camera
    pub camera: &'a Intrinsics,
    /// every scan line's pose
    pub poses: &'a dyn LinePoses,
    /// its scan lines
    pub lines: u32,
    /// a first guess of the scan line that sees chainage `c` (NaN where
    /// the image does not reach it)
    pub line_guess: &'a (dyn Fn(f64) -> f64 + Sync),
    /// the image
    pub raster: &'a Raster,
}

/// The geometry of a swept lining's orthophoto: ortho pixel <-> (arc,
/// chainage) <-> world.
#[derive(Clone)]
pub struct SweptOrthoGeometry {
    /// pixel size (m)
    pub resolution_m: f64,
    /// chainage at the outer edge of column 0 (m)
    pub chainage_origin_m: f64,
    /// arc at the outer edge of row 0 (m); arcs decrease with the row
    pub arc_origin_m: f64,
    /// the lining
    pub lining: Arc<dyn LiningSurface>,
}

impl std::fmt::Debug for SweptOrthoGeometry {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SweptOrthoGeometry")
            .field("resolution_m", &self.resolution_m)
            .field("chainage_origin_m", &self.chainage_origin_m)
            .field("arc_origin_m", &self.arc_origin_m)
            .finish_non_exhaustive()
    }
}

impl SweptOrthoGeometry {
    /// Arc and chainage of ortho pixel (row, col), fractional allowed.
    pub fn arc_chainage(&self, row: f64, col: f64) -> (f64, f64) {
        (self.arc_origin_m - (row + 0.5) * self.resolution_m, self.chainage_origin_m + (col + 0.5) * self.resolution_m)
    }
    /// Ortho pixel (row, col) of an arc and chainage.
    pub fn pixel_of(&self, arc_m: f64, c_m: f64) -> (f64, f64) {
        (
            (self.arc_origin_m - arc_m) / self.resolution_m - 0.5,
            (c_m - self.chainage_origin_m) / self.resolution_m - 0.5,
        )
    }
    /// World point of ortho pixel (row, col).
    pub fn pixel_to_world(&self, row: f64, col: f64) -> P3 {
        let (s, c) = self.arc_chainage(row, col);
        self.lining.world_from_surface(SurfacePoint { arc_m: s, chainage_m: c })
    }
    /// Ortho pixel (row, col) of a world point (projected onto the lining's
    /// section at its station); `None` off the centre line.
    pub fn world_to_pixel(&self, w: P3) -> Option<(f64, f64)> {
        let s = self.lining.surface_from_world(w)?;
        Some(self.pixel_of(s.arc_m, s.chainage_m))
    }
}

/// The lining's length per metre of chainage along a row (fixed arc),
/// lowest and highest, at 21 arcs over `arcs_m` and every metre of
/// `chainage_m`.
pub fn chainage_scale_range(lining: &dyn LiningSurface, arcs_m: [f64; 2], chainage_m: [f64; 2]) -> [f64; 2] {
    let n = ((chainage_m[1] - chainage_m[0]).ceil().max(1.0)) as usize;
    let mut r = [f64::INFINITY, f64::NEG_INFINITY];
    for q in 0..=n {
        let c = chainage_m[0] + (chainage_m[1] - chainage_m[0]) * q as f64 / n as f64;
        for j in 0..=20 {
            let s = arcs_m[0] + (arcs_m[1] - arcs_m[0]) * j as f64 / 20.0;
            let m = lining.metric_at(SurfacePoint { arc_m: s, chainage_m: c })[1];
            r = [r[0].min(m), r[1].max(m)];
        }
    }
    r
}

/// Render the orthophoto of `views` on `lining` to `path` (see the module
/// docs). Each row's section point is linear in the chainage across a tile
/// of 256 columns, between the profile's points at the tile's edges; also
/// returned: that interpolation's largest distance from the exact point
/// (m), checked at every 64th row of each tile's middle column.
///
/// # Errors
/// Writing the TIFF.
pub fn render_swept(
    path: &Path,
    views: &[SweptView],
    lining: &dyn LiningSurface,
    asg: &Assignment,
    p: &OrthoParams,
    progress: &dyn Fn(u32, u32),
) -> Result<(OrthoResult, f64), ReconError> {
    let tile = 256u32;
    let mut w =
        TiledTiffWriter::create(path, p.width, p.height, tile, p.bit_depth, "tunnelrecon developed orthophoto")?;
    let (nx, ny) = w.tiles();
    let mut prev = PreviewSums::new(p);
    let scale = p.bit_depth.max_value();
    let height = p.height as usize;
    let mut covered = 0u64;
    let mut interp_max_m = 0.0f64;
    for tx in 0..nx {
        let cols: Vec<u32> = (tx * tile..((tx + 1) * tile).min(p.width)).collect();
        // the section points of every row at the tile's two edges (the profile's point at an
        // arc is the costly part: an ellipse's arc is an integral), linear in the chainage between
        let edge = |c: f64| -> Option<Vec<[f64; 2]>> {
            let prof = lining.tangent_prism(c)?.profile;
            Some(
                (0..height)
                    .into_par_iter()
                    .map(|row| prof.point_at_arc(p.arc_origin_m - (row as f64 + 0.5) * p.resolution_m).0)
                    .collect(),
            )
        };
        let c_a = p.chainage_origin_m + (tx * tile) as f64 * p.resolution_m;
        let c_b = p.chainage_origin_m + ((tx + 1) * tile).min(p.width) as f64 * p.resolution_m;
        let (Some(sec_a), Some(sec_b)) = (edge(c_a), edge(c_b)) else {
            for ty in 0..ny {
                w.write_tile_u16(tx, ty, &vec![0u16; (tile * tile) as usize])?;
            }
            continue;
        };
        let sec_at = |row: usize, c: f64| -> [f64; 2] {
            let t = (c - c_a) / (c_b - c_a);
            let (a, b) = (sec_a[row], sec_b[row]);
            [a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])]
        };
        // the interpolation against the exact profile at the tile's middle column, every 64th row
        let c_mid = p.chainage_origin_m + (cols[cols.len() / 2] as f64 + 0.5) * p.resolution_m;
        if let Some(pr) = lining.tangent_prism(c_mid) {
            for row in (0..height).step_by(64) {
                let e = pr.profile.point_at_arc(p.arc_origin_m - (row as f64 + 0.5) * p.resolution_m).0;
                let q = sec_at(row, c_mid);
                interp_max_m = interp_max_m.max((e[0] - q[0]).hypot(e[1] - q[1]));
            }
        }
        let columns: Vec<(Vec<u16>, u64)> = cols
            .par_chunks(COLUMNS_TOGETHER)
            .flat_map_iter(|chunk| {
                struct Col {
                    c: f64,
                    prism: tunnelrecon_geometry::Prismatic,
                    convex: bool,
                    guess: Vec<f64>,
                    track: Vec<Option<Track>>,
                    out: Vec<u16>,
                    n: u64,
                }
                let mut state: Vec<Option<Col>> = chunk
                    .iter()
                    .map(|&col| {
                        let c = p.chainage_origin_m + (col as f64 + 0.5) * p.resolution_m;
                        let prism = lining.tangent_prism(c)?;
                        let convex = matches!(prism.profile, ProfileModel::Ellipse(_));
                        let guess = views.iter().map(|v| (v.line_guess)(c)).collect();
                        let track = vec![None; views.len()];
                        Some(Col { c, prism, convex, guess, track, out: vec![0u16; height], n: 0 })
                    })
                    .collect();
                for row in 0..height {
                    let s = p.arc_origin_m - (row as f64 + 0.5) * p.resolution_m;
                    for col in state.iter_mut().flatten() {
                        let q = sec_at(row, col.c);
                        let f = &col.prism.alignment;
                        let pt = [0, 1, 2].map(|j| f.origin_world[j] + f.right[j] * q[0] + f.up[j] * q[1]);
                        let occluder = if col.convex { None } else { Some(lining) };
                        let (mut acc, mut wsum) = (0.0, 0.0);
                        for (m, wt) in asg.weights(s, p.feather_m) {
                            let (Some(v), Some(g)) = (views.get(m), col.guess.get_mut(m)) else { continue };
                            if !g.is_finite() {
                                continue;
                            }
                            let Some((i, k)) =
                                pixel_of_world_tracked(v.camera, v.poses, v.lines, occluder, pt, &mut col.track[m], *g)
                            else {
                                continue;
                            };
                            if let Some(val) = bilinear(v.raster, i, k) {
                                acc += wt * on_16_bit(v.raster, val);
                                wsum += wt;
                            }
                        }
                        if wsum > 0.0 {
                            col.out[row] = quantised(acc / wsum, scale);
                            col.n += 1;
                        }
                    }
                }
                state
                    .into_iter()
                    .map(|c| c.map_or_else(|| (vec![0u16; height], 0), |c| (c.out, c.n)))
                    .collect::<Vec<_>>()
            })
            .collect();
        for (q, (data, n)) in columns.iter().enumerate() {
            covered += n;
            prev.add_column(cols[q], data, scale);
        }
        let data: Vec<&[u16]> = columns.iter().map(|c| c.0.as_slice()).collect();
        write_column_tiles(&mut w, tx, ny, tile, &data, height)?;
        progress(cols.last().map_or(0, |c| c + 1), p.width);
    }
    w.finish()?;
    let r = OrthoResult {
        covered_fraction: covered as f64 / (p.width as f64 * p.height as f64),
        preview_width: prev.pw,
        preview_height: prev.ph,
        preview: prev.preview(),
    };
    Ok((r, interp_max_m))
}
