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
//! camera plane holds it, the sensor pixel of its in-plane angle), and the
//! image is sampled bilinearly there. [`SweptInverse::Exact`] inverts
//! every pixel, down each column from the previous row's line and pose
//! ([`crate::inverse::pixel_of_world_tracked`]: one pose a pixel).
//! [`SweptInverse::Approximate`] (the ortho stage's) inverts exactly only
//! the nodes of cells of 16 x 16 pixels (corners, centre, edge midpoints)
//! and interpolates `(i, k)` bilinearly between the corners; a cell whose
//! interpolation is off the exact inverse at its centre or an edge midpoint
//! by more than the tolerance, or whose nodes disagree about seeing the
//! point (outside the sensor, the lines or the image's sampled support,
//! hidden by a non-convex lining), is inverted exactly per pixel; a cell
//! no node sees is no data. The owner is the block's stitching (one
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

/// A block's straight lining read as a swept one (its tangent prism at a
/// chainage is itself, its origin moved there): the tests' and the bench's
/// lining for whole-run images on a straight tunnel.
pub struct PrismAsSwept(pub tunnelrecon_geometry::Prismatic);

impl LiningSurface for PrismAsSwept {
    fn profile_at(&self, c: f64) -> std::borrow::Cow<'_, ProfileModel> {
        self.0.profile_at(c)
    }
    fn cast(&self, ray: &tunnelrecon_geometry::lining::Ray3) -> Option<tunnelrecon_geometry::lining::SurfaceHit> {
        self.0.cast(ray)
    }
    fn world_from_surface(&self, s: SurfacePoint) -> P3 {
        self.0.world_from_surface(s)
    }
    fn surface_from_world(&self, p: P3) -> Option<SurfacePoint> {
        self.0.surface_from_world(p)
    }
    fn metric_at(&self, s: SurfacePoint) -> [f64; 2] {
        self.0.metric_at(s)
    }
    fn tangent_prism(&self, c: f64) -> Option<tunnelrecon_geometry::Prismatic> {
        Some(tunnelrecon_geometry::Prismatic::new(self.0.profile.clone(), self.0.alignment.with_origin_at(c)))
    }
}

/// A smooth textured image of `lines` scan lines and `pixels` sensor
/// pixels (16-bit; `f` scales the texture's frequency along the sensor):
/// the tests' and the bench's.
pub fn demo_texture(lines: u32, pixels: u32, f: f64) -> Raster {
    Raster {
        width: lines,
        height: pixels,
        bits: 16,
        data: (0..pixels as usize * lines as usize)
            .map(|q| {
                let (i, k) = ((q / lines as usize) as f64, (q % lines as usize) as f64);
                (20000.0 + 8000.0 * (i / 37.0 * f).sin() * (k / 23.0).cos() + 3000.0 * (k / 7.0).sin()) as u16
            })
            .collect(),
    }
}

/// How [`render_swept`] sends each ortho pixel into its image.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SweptInverse {
    /// every pixel through the tracked inverse, down each column (the
    /// reference: one pose a pixel)
    Exact,
    /// the exact inverse on the corners of cells of `cell_px` x `cell_px`
    /// pixels, `(i, k)` bilinear inside, each cell checked at its centre and
    /// edge midpoints: more than `tolerance` (sensor pixels in `i`, lines in
    /// `k`) off there, or nodes that disagree about seeing the point, and
    /// the cell is exact (see the module docs)
    Approximate {
        /// the cells' side (ortho pixels; made even, at least 2)
        cell_px: u32,
        /// the largest interpolation error accepted at a check point (px, lines)
        tolerance: f64,
    },
}

impl SweptInverse {
    /// What the ortho stage uses: 16 px cells checked to 0.025 px / line (a
    /// kink between the check points can double the error there: within the
    /// 0.05 px / line of the inverse's own test bound).
    pub const DEFAULT: SweptInverse = SweptInverse::Approximate { cell_px: 16, tolerance: 0.025 };
}

/// The cells of [`SweptInverse::Approximate`], counted per image (a cell
/// an image's stitching weighs somewhere in).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct CellCounts {
    /// interpolated between its corners
    pub interpolated: u64,
    /// exact per pixel: the check failed or the nodes disagree about visibility
    pub exact: u64,
    /// no node sees the lining: no data
    pub empty: u64,
}

impl CellCounts {
    fn add(&mut self, o: CellCounts) {
        self.interpolated += o.interpolated;
        self.exact += o.exact;
        self.empty += o.empty;
    }
}

/// What [`render_swept`] measured besides the ortho.
#[derive(Debug, Clone, Copy, Default)]
pub struct SweptReport {
    /// the section points' interpolation across a tile: its largest
    /// distance from the exact point (m), checked at every 64th row of each
    /// tile's middle column
    pub interpolation_max_m: f64,
    /// the approximate inverse's cells (zero for [`SweptInverse::Exact`])
    pub cells: CellCounts,
}

/// An ortho column's samples and how many have data.
type Column = (Vec<u16>, u64);

/// A pixel's position in an image, `(i, k)`: sensor pixel and scan line.
type Position = Option<(f64, f64)>;

/// The lining at one ortho column: its chainage and tangent prism.
struct ColumnGeom {
    c: f64,
    prism: tunnelrecon_geometry::Prismatic,
    convex: bool,
}

/// What every column of one tile of 256 shares: the views, the section
/// points of every row at the tile's two edges (the profile's point at an
/// arc is the costly part: an ellipse's arc is an integral), linear in the
/// chainage between, and the stitching's weights per row.
struct TileCtx<'a> {
    views: &'a [SweptView<'a>],
    lining: &'a dyn LiningSurface,
    p: &'a OrthoParams,
    c_a: f64,
    c_b: f64,
    sec_a: Vec<[f64; 2]>,
    sec_b: Vec<[f64; 2]>,
    /// per row, up to two images and their weights (0: none)
    weights: &'a [[(usize, f64); 2]],
}

impl TileCtx<'_> {
    fn chainage(&self, col: u32) -> f64 {
        self.p.chainage_origin_m + (col as f64 + 0.5) * self.p.resolution_m
    }
    fn sec_at(&self, row: usize, c: f64) -> [f64; 2] {
        let t = (c - self.c_a) / (self.c_b - self.c_a);
        let (a, b) = (self.sec_a[row], self.sec_b[row]);
        [a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])]
    }
    fn column(&self, col: u32) -> Option<ColumnGeom> {
        let c = self.chainage(col);
        let prism = self.lining.tangent_prism(c)?;
        let convex = matches!(prism.profile, ProfileModel::Ellipse(_));
        Some(ColumnGeom { c, prism, convex })
    }
    /// Whether image `m` weighs in row `row`.
    fn wants(&self, row: usize, m: usize) -> bool {
        self.weights[row].iter().any(|&(v, w)| v == m && w > 0.0)
    }
    /// The tracked inverse of row `row`'s point in column `g` into image `m`.
    fn inverse(&self, m: usize, g: &ColumnGeom, row: usize, track: &mut Option<Track>, guess: f64) -> Position {
        let v = &self.views[m];
        let q = self.sec_at(row, g.c);
        let f = &g.prism.alignment;
        let pt = [0, 1, 2].map(|j| f.origin_world[j] + f.right[j] * q[0] + f.up[j] * q[1]);
        let occluder = if g.convex { None } else { Some(self.lining) };
        pixel_of_world_tracked(v.camera, v.poses, v.lines, occluder, pt, track, guess)
    }
}

/// The positions of one band of rows of a strip of columns, per image,
/// row-major (`(row - first row) * strip width + column in strip`); `None`
/// where the image does not see the pixel or does not weigh in its row.
type BandSink<'s> = dyn FnMut(std::ops::Range<usize>, &[Vec<Position>]) + 's;

/// Positions of `cols` (one strip), band by band, handed to `sink`; the
/// approximate inverse's cells counted.
fn strip_positions(ctx: &TileCtx, cols: std::ops::Range<u32>, mode: SweptInverse, sink: &mut BandSink) -> CellCounts {
    let (w, height, nv) = (cols.len(), ctx.p.height as usize, ctx.views.len());
    let geoms: Vec<std::cell::OnceCell<Option<ColumnGeom>>> = (0..w).map(|_| std::cell::OnceCell::new()).collect();
    let geom = |q: usize| geoms[q].get_or_init(|| ctx.column(cols.start + q as u32)).as_ref();
    let guesses: Vec<Vec<f64>> = ctx
        .views
        .iter()
        .map(|v| (0..w).map(|q| (v.line_guess)(ctx.chainage(cols.start + q as u32))).collect())
        .collect();
    let mut pos: Vec<Vec<Position>> = vec![Vec::new(); nv];
    let mut counts = CellCounts::default();
    match mode {
        SweptInverse::Exact => {
            // down each column from the last row's line and pose
            let mut tracks: Vec<Vec<Option<Track>>> = vec![vec![None; w]; nv];
            for y0 in (0..height).step_by(COLUMNS_TOGETHER) {
                let rows = y0..(y0 + COLUMNS_TOGETHER).min(height);
                for (m, out) in pos.iter_mut().enumerate() {
                    out.clear();
                    out.resize(rows.len() * w, None);
                    for q in 0..w {
                        let (Some(g), guess) = (geom(q), guesses[m][q]) else { continue };
                        if !guess.is_finite() {
                            continue;
                        }
                        for row in rows.clone().filter(|&r| ctx.wants(r, m)) {
                            out[(row - y0) * w + q] = ctx.inverse(m, g, row, &mut tracks[m][q], guess);
                        }
                    }
                }
                sink(rows, &pos);
            }
        }
        SweptInverse::Approximate { cell_px, tolerance } => {
            let cell = (cell_px.max(2) & !1) as usize;
            // the node columns: the strip's first, the next strip's first (or the last column), and between
            let x0 = cols.start;
            let x1 = (cols.start + cell as u32).min(ctx.p.width - 1);
            let xm = (x0 + x1) / 2;
            let g1 = ctx.column(x1);
            let node_geom = |j: usize| match j {
                0 => geom(0),
                1 => geom((xm - x0) as usize),
                _ => {
                    if x1 - x0 < w as u32 {
                        geom((x1 - x0) as usize)
                    } else {
                        g1.as_ref()
                    }
                }
            };
            let node_guess: Vec<[f64; 3]> =
                ctx.views.iter().map(|v| [x0, xm, x1].map(|x| (v.line_guess)(ctx.chainage(x)))).collect();
            let mut node_tracks: Vec<[Option<Track>; 3]> = vec![[None; 3]; nv];
            // the last band's bottom nodes (row, positions), the next band's top
            let mut last: Vec<Option<(usize, [Position; 3])>> = vec![None; nv];
            let (du, span_x) = (1.0 / (x1 - x0).max(1) as f64, (x1 - x0) as usize);
            for y0 in (0..height).step_by(cell) {
                let rows = y0..(y0 + cell).min(height);
                let y1 = (y0 + cell).min(height - 1);
                let ym = (y0 + y1) / 2;
                for (m, out) in pos.iter_mut().enumerate() {
                    out.clear();
                    out.resize(rows.len() * w, None);
                    if !rows.clone().any(|r| ctx.wants(r, m)) {
                        continue;
                    }
                    // a node sees the pixel where the image can be sampled there (bilinear's support)
                    let r = ctx.views[m].raster;
                    let (hi_i, hi_k) = (r.height as f64 - 1.0, r.width as f64 - 1.0);
                    let mut node_row = |row: usize| -> [Position; 3] {
                        std::array::from_fn(|j| {
                            let g = node_geom(j)?;
                            let guess = node_guess[m][j];
                            if !guess.is_finite() {
                                return None;
                            }
                            ctx.inverse(m, g, row, &mut node_tracks[m][j], guess)
                                .filter(|&(i, k)| i >= 0.0 && k >= 0.0 && i <= hi_i && k <= hi_k)
                        })
                    };
                    let top = match last[m] {
                        Some((r, v)) if r == y0 => v,
                        _ => node_row(y0),
                    };
                    let mid = node_row(ym);
                    let bot = if y1 == y0 { top } else { node_row(y1) };
                    last[m] = Some((y1, bot));
                    let nodes = [top, mid, bot];
                    let seen = nodes.iter().flatten().filter(|x| x.is_some()).count();
                    if seen == 0 {
                        counts.empty += 1;
                        continue;
                    }
                    let corners = match (top[0], top[2], bot[0], bot[2]) {
                        (Some(a), Some(b), Some(c), Some(d)) if seen == 9 => Some([a, b, c, d]),
                        _ => None,
                    };
                    let dv = 1.0 / (y1 - y0).max(1) as f64;
                    let lerp = |c: &[(f64, f64); 4], u: f64, t: f64| -> (f64, f64) {
                        let top = (c[0].0 + u * (c[1].0 - c[0].0), c[0].1 + u * (c[1].1 - c[0].1));
                        let bot = (c[2].0 + u * (c[3].0 - c[2].0), c[2].1 + u * (c[3].1 - c[2].1));
                        (top.0 + t * (bot.0 - top.0), top.1 + t * (bot.1 - top.1))
                    };
                    // the check: the centre and the edge midpoints against the interpolation
                    let um = (xm - x0) as f64 * du;
                    let tm = (ym - y0) as f64 * dv;
                    let fits = corners.filter(|c| {
                        [(0, 1, um, 0.0), (1, 0, 0.0, tm), (1, 1, um, tm), (1, 2, 1.0, tm), (2, 1, um, 1.0)].iter().all(
                            |&(a, b, u, t)| {
                                let (Some(e), q) = (nodes[a][b], lerp(c, if span_x == 0 { 0.0 } else { u }, t)) else {
                                    return false;
                                };
                                (e.0 - q.0).abs() <= tolerance && (e.1 - q.1).abs() <= tolerance
                            },
                        )
                    });
                    if let Some(c) = fits {
                        counts.interpolated += 1;
                        for row in rows.clone().filter(|&r| ctx.wants(r, m)) {
                            let t = (row - y0) as f64 * dv;
                            for (q, o) in out[(row - y0) * w..(row - y0 + 1) * w].iter_mut().enumerate() {
                                *o = Some(lerp(&c, q as f64 * du, t));
                            }
                        }
                        continue;
                    }
                    // exact per pixel, down each column from the nodes' line
                    counts.exact += 1;
                    let near: Vec<f64> = nodes.iter().flatten().flatten().map(|x| x.1).collect();
                    let seed = near.iter().sum::<f64>() / near.len() as f64;
                    for q in 0..w {
                        let Some(g) = geom(q) else { continue };
                        if !guesses[m][q].is_finite() {
                            continue;
                        }
                        let mut track = None;
                        for row in rows.clone().filter(|&r| ctx.wants(r, m)) {
                            out[(row - y0) * w + q] = ctx.inverse(m, g, row, &mut track, seed);
                        }
                    }
                }
                sink(rows, &pos);
            }
        }
    }
    counts
}

/// An ellipse's rows are found from the row before (one piece of its arc
/// quadrature instead of the whole arc from its origin), anchored on the
/// exact point every this many rows.
const ANCHOR_ROWS: usize = 64;

/// The section points of every row at chainage `c` (`None` off the lining).
fn edge_sections(lining: &dyn LiningSurface, p: &OrthoParams, c: f64) -> Option<Vec<[f64; 2]>> {
    let prof = lining.tangent_prism(c)?.profile;
    let (height, res) = (p.height as usize, p.resolution_m);
    let arc = |row: usize| p.arc_origin_m - (row as f64 + 0.5) * res;
    Some(match &prof {
        ProfileModel::Ellipse(e) => (0..height.div_ceil(ANCHOR_ROWS))
            .into_par_iter()
            .flat_map_iter(|a| {
                let r0 = a * ANCHOR_ROWS;
                let p0 = prof.point_at_arc(arc(r0)).0;
                let mut t = e.param_toward(p0);
                (r0..(r0 + ANCHOR_ROWS).min(height)).map(move |row| {
                    if row == r0 {
                        return p0;
                    }
                    t = e.param_at_arc(t, -res);
                    e.point_at(t)
                })
            })
            .collect(),
        _ => (0..height).into_par_iter().map(|row| prof.point_at_arc(arc(row)).0).collect(),
    })
}

/// The stitching's images and weights of every row.
fn row_weights(asg: &Assignment, p: &OrthoParams) -> Vec<[(usize, f64); 2]> {
    (0..p.height as usize)
        .map(|row| {
            let s = p.arc_origin_m - (row as f64 + 0.5) * p.resolution_m;
            let mut w = [(0usize, 0.0f64); 2];
            for (slot, x) in w.iter_mut().zip(asg.weights(s, p.feather_m)) {
                *slot = x;
            }
            w
        })
        .collect()
}

/// The tile of 256 columns at `tx`: its context, `None` where the lining
/// has no prism at an edge; with the section interpolation's largest error
/// (m) at its middle column. `last`: the last tile's right edge, then this
/// one's.
fn tile_ctx<'a>(
    views: &'a [SweptView<'a>],
    lining: &'a dyn LiningSurface,
    p: &'a OrthoParams,
    weights: &'a [[(usize, f64); 2]],
    tx: u32,
    tile: u32,
    last: &mut Option<(f64, Vec<[f64; 2]>)>,
) -> Option<(TileCtx<'a>, f64)> {
    let c_a = p.chainage_origin_m + (tx * tile) as f64 * p.resolution_m;
    let c_b = p.chainage_origin_m + ((tx + 1) * tile).min(p.width) as f64 * p.resolution_m;
    // the last tile's right edge is this one's left
    let sec_a = match last.take() {
        Some((c, sec)) if c == c_a => sec,
        _ => edge_sections(lining, p, c_a)?,
    };
    let sec_b = edge_sections(lining, p, c_b)?;
    *last = Some((c_b, sec_b.clone()));
    let ctx = TileCtx { views, lining, p, c_a, c_b, sec_a, sec_b, weights };
    // the interpolation against the exact profile at the tile's middle column, every 64th row
    let mid = tx * tile + (((tx + 1) * tile).min(p.width) - tx * tile) / 2;
    let c_mid = ctx.chainage(mid);
    let mut worst = 0.0f64;
    if let Some(pr) = lining.tangent_prism(c_mid) {
        for row in (0..p.height as usize).step_by(64) {
            let e = pr.profile.point_at_arc(p.arc_origin_m - (row as f64 + 0.5) * p.resolution_m).0;
            let q = ctx.sec_at(row, c_mid);
            worst = worst.max((e[0] - q[0]).hypot(e[1] - q[1]));
        }
    }
    Some((ctx, worst))
}

/// The strips of a tile's columns: `COLUMNS_TOGETHER` wide for the exact
/// inverse, a cell wide for the approximate one.
fn strips(cols: std::ops::Range<u32>, mode: SweptInverse) -> Vec<std::ops::Range<u32>> {
    let step = match mode {
        SweptInverse::Exact => COLUMNS_TOGETHER as u32,
        SweptInverse::Approximate { cell_px, .. } => cell_px.max(2) & !1,
    };
    (cols.start..cols.end).step_by(step as usize).map(|a| a..(a + step).min(cols.end)).collect()
}

/// Render the orthophoto of `views` on `lining` to `path` (see the module
/// docs), every pixel inverted as `mode` says. Each row's section point is
/// linear in the chainage across a tile of 256 columns, between the
/// profile's points at the tile's edges; the report gives that
/// interpolation's largest error and the approximate inverse's cells.
///
/// # Errors
/// Writing the TIFF.
pub fn render_swept(
    path: &Path,
    views: &[SweptView],
    lining: &dyn LiningSurface,
    asg: &Assignment,
    p: &OrthoParams,
    mode: SweptInverse,
    progress: &dyn Fn(u32, u32),
) -> Result<(OrthoResult, SweptReport), ReconError> {
    let tile = 256u32;
    let mut w =
        TiledTiffWriter::create(path, p.width, p.height, tile, p.bit_depth, "tunnelrecon developed orthophoto")?;
    let (nx, ny) = w.tiles();
    let mut prev = PreviewSums::new(p);
    let scale = p.bit_depth.max_value();
    let height = p.height as usize;
    let weights = row_weights(asg, p);
    let mut covered = 0u64;
    let mut report = SweptReport::default();
    let mut last = None;
    for tx in 0..nx {
        let cols = tx * tile..((tx + 1) * tile).min(p.width);
        let Some((ctx, interp)) = tile_ctx(views, lining, p, &weights, tx, tile, &mut last) else {
            for ty in 0..ny {
                w.write_tile_u16(tx, ty, &vec![0u16; (tile * tile) as usize])?;
            }
            continue;
        };
        report.interpolation_max_m = report.interpolation_max_m.max(interp);
        let done: Vec<(Vec<Column>, CellCounts)> = strips(cols.clone(), mode)
            .into_par_iter()
            .map(|strip| {
                let sw = strip.len();
                let mut out: Vec<Column> = vec![(vec![0u16; height], 0); sw];
                let counts = strip_positions(&ctx, strip, mode, &mut |rows, pos| {
                    for row in rows.clone() {
                        let ws = &ctx.weights[row];
                        for (q, (col, n)) in out.iter_mut().enumerate() {
                            let (mut acc, mut wsum) = (0.0, 0.0);
                            for &(m, wt) in ws.iter().filter(|x| x.1 > 0.0) {
                                let (Some(v), Some(Some((i, k)))) =
                                    (views.get(m), pos[m].get((row - rows.start) * sw + q))
                                else {
                                    continue;
                                };
                                if let Some(val) = bilinear(v.raster, *i, *k) {
                                    acc += wt * on_16_bit(v.raster, val);
                                    wsum += wt;
                                }
                            }
                            if wsum > 0.0 {
                                col[row] = quantised(acc / wsum, scale);
                                *n += 1;
                            }
                        }
                    }
                });
                (out, counts)
            })
            .collect();
        let columns: Vec<Column> = done
            .into_iter()
            .flat_map(|(c, counts)| {
                report.cells.add(counts);
                c
            })
            .collect();
        for (q, (data, n)) in columns.iter().enumerate() {
            covered += n;
            prev.add_column(cols.start + q as u32, data, scale);
        }
        let data: Vec<&[u16]> = columns.iter().map(|c| c.0.as_slice()).collect();
        write_column_tiles(&mut w, tx, ny, tile, &data, height)?;
        progress(cols.end, p.width);
    }
    w.finish()?;
    let r = OrthoResult {
        covered_fraction: covered as f64 / (p.width as f64 * p.height as f64),
        preview_width: prev.pw,
        preview_height: prev.ph,
        preview: prev.preview(),
    };
    Ok((r, report))
}

/// The position `(i, k)` in `view` of every ortho pixel (row-major, `None`
/// where it does not see it) as `mode` finds it, the view weighing in
/// every row: what [`render_swept`] samples, for its oracle tests and the
/// bench.
pub fn swept_positions(
    view: SweptView,
    lining: &dyn LiningSurface,
    p: &OrthoParams,
    mode: SweptInverse,
) -> (Vec<Position>, CellCounts) {
    let (width, height) = (p.width as usize, p.height as usize);
    let weights = vec![[(0usize, 1.0f64), (0, 0.0)]; height];
    let views = [view];
    let mut all: Vec<Position> = vec![None; width * height];
    let mut counts = CellCounts::default();
    let (tile, mut last) = (256u32, None);
    for tx in 0..p.width.div_ceil(tile) {
        let cols = tx * tile..((tx + 1) * tile).min(p.width);
        let Some((ctx, _)) = tile_ctx(&views, lining, p, &weights, tx, tile, &mut last) else { continue };
        for strip in strips(cols, mode) {
            let (x0, sw) = (strip.start as usize, strip.len());
            counts.add(strip_positions(&ctx, strip, mode, &mut |rows, pos| {
                for row in rows.clone() {
                    for q in 0..sw {
                        all[row * width + x0 + q] = pos[0][(row - rows.start) * sw + q];
                    }
                }
            }));
        }
    }
    (all, counts)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mapping::cast_pixel;
    use crate::mapping::lofted_tests::masonry;
    use crate::mapping::tests::sensor;
    use nalgebra::{Isometry3, UnitQuaternion, Vector3};
    use std::ops::Range;
    use tunnelrecon_camera::trajectory::{Mount, MountedPoses};
    use tunnelrecon_camera::Direction;
    use tunnelrecon_geometry::lining::Prismatic;
    use tunnelrecon_raster::BitDepth;

    /// The swaying vehicle's poses with a jolt: the sensor turned by
    /// `jolt_deg` in its scan plane over three lines at line `at`.
    struct Jolted(MountedPoses, f64, f64);
    impl LinePoses for Jolted {
        fn lines(&self) -> Range<f64> {
            self.0.lines()
        }
        fn world_from_camera(&self, k: f64) -> Isometry3<f64> {
            let t = ((k - self.1) / 3.0).clamp(0.0, 1.0);
            let a = self.2.to_radians() * t * t * (3.0 - 2.0 * t);
            self.0.world_from_camera(k) * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), a)
        }
        fn smooth(&self) -> bool {
            true
        }
        fn knots(&self) -> Vec<f64> {
            self.0.knots()
        }
    }

    const LINES: u32 = 800;

    /// The ortho of a 2 mm-line image over its first lines and a little
    /// before them (no lines there), over the sensor's arcs and 5 cm beyond.
    fn extent(lining: &dyn LiningSurface, poses: &dyn LinePoses) -> OrthoParams {
        let s = sensor(-1.5, 1.0, 159.0, Direction::Ccw);
        let arc = |i: f64| {
            lining
                .surface_from_world(cast_pixel(&s.camera, poses, lining, i, 300.0).unwrap().point_world)
                .unwrap()
                .arc_m
        };
        let (a, b) = (arc(0.0), arc(767.0));
        OrthoParams::of_extent(0.001, [3.35, 4.3], [a.min(b) - 0.05, a.max(b) + 0.05], BitDepth::U16).unwrap()
    }

    /// Every pixel's position, exact and approximate: the largest
    /// difference (px in i, lines in k), the pixels seen by one only (where
    /// the image can be sampled), the pixels seen, and the cells.
    fn compare(lining: &dyn LiningSurface, poses: &dyn LinePoses, tolerance: f64) -> (f64, usize, usize, CellCounts) {
        let s = sensor(-1.5, 1.0, 159.0, Direction::Ccw);
        let p = extent(lining, poses);
        let raster = Raster { width: LINES, height: 768, bits: 16, data: vec![0; 768 * LINES as usize] };
        let guess = |c: f64| if (2.0..5.0).contains(&c) { (c - 3.0) / 0.002 } else { f64::NAN };
        let view = || SweptView { camera: &s.camera, poses, lines: LINES, line_guess: &guess, raster: &raster };
        let (exact, none) = swept_positions(view(), lining, &p, SweptInverse::Exact);
        assert_eq!(none, CellCounts::default());
        let (fast, cells) = swept_positions(view(), lining, &p, SweptInverse::Approximate { cell_px: 16, tolerance });
        eprintln!("{} x {} px, cells {cells:?}", p.width, p.height);
        let (mut worst, mut mask, mut seen) = (0.0f64, 0, 0);
        // a position is seen where the image can be sampled (bilinear's support)
        let support = |x: &Position| x.filter(|&(i, k)| i >= 0.0 && k >= 0.0 && i <= 767.0 && k <= (LINES - 1) as f64);
        for (e, f) in exact.iter().zip(&fast) {
            match (support(e), support(f)) {
                (Some(e), Some(f)) => {
                    worst = worst.max((e.0 - f.0).abs()).max((e.1 - f.1).abs());
                    seen += 1;
                }
                (None, None) => {}
                _ => mask += 1,
            }
        }
        eprintln!("worst {worst:.2e} px / line, {seen} pixels seen, {mask} by one only");
        (worst, mask, seen, cells)
    }

    fn mount() -> Mount {
        Mount { lever_arm_m: [0.5, 1.5, 2.0], boresight_deg: [159.0, 0.3, -0.3] }
    }

    /// The test camera on the swaying vehicle, and its straight lining.
    fn swaying() -> (crate::Sensor, MountedPoses, PrismAsSwept) {
        let s = sensor(-1.5, 1.0, 159.0, Direction::Ccw);
        let poses = crate::mapping::demo_trajectory_poses(&s.frame, 3.0, LINES, 0.002, mount());
        let lining = PrismAsSwept(Prismatic::new(s.profile.clone(), s.frame));
        (s, poses, lining)
    }

    #[test]
    fn the_approximate_inverse_is_the_exact_one_on_a_swaying_trajectory() {
        let (_, poses, lining) = swaying();
        let (worst, mask, seen, cells) = compare(&lining, &poses, 0.025);
        // the ortho starts 5 cm before the first line and runs past the last, beyond the sensor's ends
        assert!(seen > 1_000_000 && cells.interpolated > 10 * cells.exact && cells.exact > 0, "{seen} {cells:?}");
        assert!(cells.empty > 0, "{cells:?}");
        assert_eq!(mask, 0, "pixels seen by one inverse only");
        assert!(worst < 0.05, "worst {worst} px / line");
    }

    #[test]
    fn the_approximate_inverse_is_the_exact_one_on_a_non_convex_lining() {
        // the niche's far side is hidden from the camera: the cells across its edge go exact
        let (s, poses, ellipse) = swaying();
        let hit = cast_pixel(&s.camera, &poses, &ellipse, 400.0, 300.0).unwrap().point_world;
        let l = s.frame.block_from_world(hit);
        let prof = ProfileModel::Measured(masonry(0.0, 0.0, (l[2] - 0.3).atan2(l[0]), 0.25, 4000));
        let lining = PrismAsSwept(Prismatic::new(prof, s.frame));
        let (worst, mask, seen, cells) = compare(&lining, &poses, 0.025);
        assert!(seen > 500_000 && cells.exact > 0, "{seen} {cells:?}");
        assert_eq!(mask, 0, "pixels seen by one inverse only");
        assert!(worst < 0.05, "worst {worst} px / line");
    }

    #[test]
    fn the_approximate_ortho_is_the_exact_one_within_a_grey_level() {
        // two images of one camera (different textures) stitched at a seam mid-arc, blended over 2 cm
        use crate::stitch::Seam;
        let (s, poses, lining) = swaying();
        let p = extent(&lining, &poses);
        let rasters = [demo_texture(LINES, 768, 1.0), demo_texture(LINES, 768, 1.7)];
        let guess = |c: f64| if (2.0..5.0).contains(&c) { (c - 3.0) / 0.002 } else { f64::NAN };
        let views: Vec<SweptView> = rasters
            .iter()
            .map(|r| SweptView { camera: &s.camera, poses: &poses, lines: LINES, line_guess: &guess, raster: r })
            .collect();
        let (top, bottom) = (p.arc_origin_m, p.arc_origin_m - p.height as f64 * p.resolution_m);
        let mid = 0.5 * (top + bottom);
        let asg = Assignment {
            intervals: vec![(bottom, mid, 0), (mid, top, 1)],
            seams: vec![Seam { arc_m: mid, below: 0, above: 1, footprint_below_m: 0.001, footprint_above_m: 0.001 }],
        };
        let dir = std::env::temp_dir().join(format!("tunnelrecon-swept-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let render = |name: &str, mode| {
            let path = dir.join(name);
            let (r, rep) = render_swept(&path, &views, &lining, &asg, &p, mode, &|_, _| {}).unwrap();
            (tunnelrecon_raster::read_tiff(&path).unwrap(), r, rep)
        };
        let (exact, re, _) = render("exact.tif", SweptInverse::Exact);
        let (fast, rf, rep) = render("fast.tif", SweptInverse::DEFAULT);
        std::fs::remove_dir_all(&dir).unwrap();
        assert_eq!(re.covered_fraction, rf.covered_fraction);
        assert!(re.covered_fraction > 0.5 && rep.cells.interpolated > 0, "{re:?} {rep:?}");
        let (mut worst, mut mask, mut off) = (0i32, 0, 0);
        for (a, b) in exact.data.iter().zip(&fast.data) {
            mask += usize::from((*a == 0) != (*b == 0));
            let d = (*a as i32 - *b as i32).abs();
            worst = worst.max(d);
            off += usize::from(d > 0);
        }
        eprintln!("ortho: worst {worst} grey levels, {off} pixels differ, {mask} masked differently");
        assert!(mask == 0 && worst <= 1, "worst {worst} grey levels, {mask} pixels masked differently");
    }

    #[test]
    fn an_ellipse_s_rows_from_the_row_before_are_its_points_at_their_arcs() {
        let s = sensor(-1.5, 1.0, 159.0, Direction::Ccw);
        let lining = PrismAsSwept(Prismatic::new(s.profile.clone(), s.frame));
        let p = OrthoParams::of_extent(0.001, [3.0, 3.1], [2.0, 14.0], BitDepth::U16).unwrap();
        let rows = edge_sections(&lining, &p, 3.05).unwrap();
        assert_eq!(rows.len(), p.height as usize);
        let worst = rows.iter().enumerate().fold(0.0f64, |w, (row, q)| {
            let e = s.profile.point_at_arc(p.arc_origin_m - (row as f64 + 0.5) * p.resolution_m).0;
            w.max((e[0] - q[0]).hypot(e[1] - q[1]))
        });
        assert!(worst < 1e-9, "{worst} m");
    }

    #[test]
    fn the_cell_check_splits_where_a_jolt_bends_the_lines() {
        let s = sensor(-1.5, 1.0, 159.0, Direction::Ccw);
        let base = crate::mapping::demo_trajectory_poses(&s.frame, 3.0, LINES, 0.002, mount());
        let poses = Jolted(base, 250.3, 0.2);
        let lining = PrismAsSwept(Prismatic::new(s.profile.clone(), s.frame));
        let (worst, mask, _, cells) = compare(&lining, &poses, 0.025);
        assert!(mask == 0 && worst < 0.05, "checked: worst {worst}, {mask} pixels masked differently, {cells:?}");
        // without the check (any error accepted) the cells across the jolt are off
        let (unchecked, _, _, _) = compare(&lining, &poses, f64::INFINITY);
        assert!(unchecked > 0.2, "unchecked: worst {unchecked}");
    }
}
