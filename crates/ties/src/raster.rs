//! The MLS intensity developed on the lining, per block: a raster of arc
//! (rows, `sigma`) x chainage (columns) at the cloud's resolution, from
//! the points within `max_offset_m` of the lining only (the road, kerbs,
//! trays, lamps and outliers stand off it), each cell the mean intensity of
//! its points; a cell without points takes the mean of its neighbours
//! when at least 4 of the 8 have points (the scan pattern's gaps), else it
//! is a hole (NaN).

use rayon::prelude::*;

/// The lining the rasters and the ties are developed on.
pub trait Surface: Sync {
    /// A world point developed: `(sigma, chainage, offset along the outward normal)` (m).
    fn develop(&self, w: [f64; 3]) -> Option<[f64; 3]>;
    /// The lining point at `(sigma, chainage)` (world).
    fn world(&self, sigma_m: f64, c_m: f64) -> [f64; 3];
    /// The first hit of the world ray `o + s d` (`d` unit) on the lining.
    fn cast(&self, o: [f64; 3], d: [f64; 3]) -> Option<[f64; 3]>;
}

/// The half-size of the local mean that [`band_pass`] removes (8 cells:
/// 17 x 17, 0.34 m at 20 mm): the laser's and the camera's shading (range,
/// incidence, the flash's fall-off) and the metre-scale stains differ
/// between the two.
pub const HIGH_PASS_CELLS: usize = 8;

/// The half-size of the local mean that [`band_pass`] keeps (1 cell: 3 x
/// 3): the laser's own noise and the speckle it aliases, averaged.
pub const LOW_PASS_CELLS: usize = 1;

/// Each value's local mean within [`LOW_PASS_CELLS`] less the mean within
/// `w` cells (of the values not NaN), NaN where the value is NaN (integral
/// images): the texture between 3 and `2 w + 1` cells, what both sensors see.
pub fn band_pass(v: &[f32], rows: usize, cols: usize, w: usize) -> Vec<f32> {
    let mut s = vec![0.0f64; (rows + 1) * (cols + 1)];
    let mut n = vec![0u32; (rows + 1) * (cols + 1)];
    for r in 0..rows {
        for q in 0..cols {
            let x = v[r * cols + q];
            let (a, c) = if x.is_nan() { (0.0, 0) } else { (f64::from(x), 1) };
            let j = (r + 1) * (cols + 1) + q + 1;
            s[j] = a + s[j - 1] + s[j - cols - 1] - s[j - cols - 2];
            n[j] = c + n[j - 1] + n[j - cols - 1] - n[j - cols - 2];
        }
    }
    let mean = |r: usize, q: usize, w: usize| {
        let (r0, r1, q0, q1) = (r.saturating_sub(w), (r + w + 1).min(rows), q.saturating_sub(w), (q + w + 1).min(cols));
        let at = |rr: usize, qq: usize| rr * (cols + 1) + qq;
        let sum = s[at(r1, q1)] - s[at(r0, q1)] - s[at(r1, q0)] + s[at(r0, q0)];
        let cnt = n[at(r1, q1)] - n[at(r0, q1)] - n[at(r1, q0)] + n[at(r0, q0)];
        sum / f64::from(cnt)
    };
    let mut out = vec![f32::NAN; rows * cols];
    for r in 0..rows {
        for q in 0..cols {
            if !v[r * cols + q].is_nan() {
                out[r * cols + q] = (mean(r, q, LOW_PASS_CELLS) - mean(r, q, w)) as f32;
            }
        }
    }
    out
}

/// One block's developed intensity.
#[derive(Debug, Clone)]
pub struct IntensityRaster {
    /// the block's index
    pub block: usize,
    /// sigma of row 0's lower edge (m)
    pub sigma0_m: f64,
    /// chainage of column 0's lower edge (m)
    pub c0_m: f64,
    /// cell size (m)
    pub cell_m: f64,
    /// rows (sigma)
    pub rows: usize,
    /// columns (chainage)
    pub cols: usize,
    /// row-major means, NaN for a hole
    pub values: Vec<f32>,
    /// the means band-passed ([`band_pass`]): what is matched
    pub detail: Vec<f32>,
    sum: Vec<f64>,
    n: Vec<u32>,
}

impl IntensityRaster {
    /// An empty raster over `sigma` x `c` (m).
    pub fn new(block: usize, sigma: (f64, f64), c: (f64, f64), cell_m: f64) -> IntensityRaster {
        let rows = ((sigma.1 - sigma.0) / cell_m).ceil().max(1.0) as usize;
        let cols = ((c.1 - c.0) / cell_m).ceil().max(1.0) as usize;
        IntensityRaster {
            block,
            sigma0_m: sigma.0,
            c0_m: c.0,
            cell_m,
            rows,
            cols,
            values: vec![f32::NAN; rows * cols],
            detail: Vec::new(),
            sum: vec![0.0; rows * cols],
            n: vec![0; rows * cols],
        }
    }
    /// The cell of `(sigma, c)`, if inside.
    pub fn cell_of(&self, sigma: f64, c: f64) -> Option<(usize, usize)> {
        let r = ((sigma - self.sigma0_m) / self.cell_m).floor();
        let q = ((c - self.c0_m) / self.cell_m).floor();
        (r >= 0.0 && q >= 0.0 && (r as usize) < self.rows && (q as usize) < self.cols)
            .then_some((r as usize, q as usize))
    }
    /// The centre `(sigma, c)` of cell `(r, q)`.
    pub fn centre(&self, r: usize, q: usize) -> (f64, f64) {
        (self.sigma0_m + (r as f64 + 0.5) * self.cell_m, self.c0_m + (q as f64 + 0.5) * self.cell_m)
    }
    /// The mean at `(r, q)` (NaN for a hole or outside).
    pub fn value(&self, r: isize, q: isize) -> f32 {
        if r < 0 || q < 0 || r as usize >= self.rows || q as usize >= self.cols {
            return f32::NAN;
        }
        self.values[r as usize * self.cols + q as usize]
    }
    fn add(&mut self, sigma: f64, c: f64, intensity: f64) {
        if let Some((r, q)) = self.cell_of(sigma, c) {
            self.sum[r * self.cols + q] += intensity;
            self.n[r * self.cols + q] += 1;
        }
    }
    fn finish(&mut self) {
        for (v, (s, n)) in self.values.iter_mut().zip(self.sum.iter().zip(&self.n)) {
            *v = if *n > 0 { (*s / *n as f64) as f32 } else { f32::NAN };
        }
        // a cell between the points (at least 4 of its 8 neighbours with
        // data: the scan pattern's gaps) takes their mean; wider gaps stay holes
        let mut filled = self.values.clone();
        for r in 0..self.rows {
            for q in 0..self.cols {
                if !self.values[r * self.cols + q].is_nan() {
                    continue;
                }
                let (mut s, mut n) = (0.0f64, 0);
                for (dr, dq) in [(-1, -1), (-1, 0), (-1, 1), (0, -1), (0, 1), (1, -1), (1, 0), (1, 1)] {
                    let v = self.value(r as isize + dr, q as isize + dq);
                    if !v.is_nan() {
                        s += f64::from(v);
                        n += 1;
                    }
                }
                if n >= 4 {
                    filled[r * self.cols + q] = (s / f64::from(n)) as f32;
                }
            }
        }
        self.detail = band_pass(&filled, self.rows, self.cols, HIGH_PASS_CELLS);
        self.values = filled;
    }
    /// The raster's cells given their values (row-major, NaN a hole; an
    /// image developed on its grid: the image-to-image ties), gaps filled
    /// and band-passed as the points' means are.
    pub fn set_values(&mut self, values: &[f32]) {
        for (j, v) in values.iter().enumerate().take(self.rows * self.cols) {
            (self.sum[j], self.n[j]) = if v.is_nan() { (0.0, 0) } else { (f64::from(*v), 1) };
        }
        self.finish();
    }
    /// The detail at `(r, q)` (NaN for a hole or outside).
    pub fn detail(&self, r: isize, q: isize) -> f32 {
        if r < 0 || q < 0 || r as usize >= self.rows || q as usize >= self.cols {
            return f32::NAN;
        }
        self.detail[r as usize * self.cols + q as usize]
    }
    /// The fraction of holes among the cells.
    pub fn holes(&self) -> f64 {
        self.values.iter().filter(|v| v.is_nan()).count() as f64 / self.values.len() as f64
    }
}

/// The rasters of consecutive blocks, each `margin_m` longer at both ends
/// (a patch near a block's edge fits in one of them).
#[derive(Debug, Clone)]
pub struct RasterSet {
    /// per block
    pub rasters: Vec<IntensityRaster>,
    /// points within this of the lining are the lining's (m)
    pub max_offset_m: f64,
    /// lining points seen, points left out
    pub counts: (u64, u64),
}

impl RasterSet {
    /// Empty rasters for the blocks between consecutive `edges_m`, over
    /// `sigma` (m), cells of `cell_m`.
    pub fn new(edges_m: &[f64], margin_m: f64, sigma: (f64, f64), cell_m: f64, max_offset_m: f64) -> RasterSet {
        let rasters = edges_m
            .windows(2)
            .enumerate()
            .map(|(b, w)| IntensityRaster::new(b, sigma, (w[0] - margin_m, w[1] + margin_m), cell_m))
            .collect();
        RasterSet { rasters, max_offset_m, counts: (0, 0) }
    }
    /// Add a chunk of points (world, intensity): developed on `surface`
    /// (in parallel), kept where within `max_offset_m` of it.
    pub fn add_points(&mut self, surface: &dyn Surface, points: &[[f64; 3]], intensity: &[u16]) {
        let dev: Vec<Option<[f64; 3]>> = points.par_iter().map(|p| surface.develop(*p)).collect();
        for (d, i) in dev.iter().zip(intensity) {
            match d {
                Some([s, c, off]) if off.abs() <= self.max_offset_m => {
                    self.counts.0 += 1;
                    for r in self.rasters.iter_mut() {
                        r.add(*s, *c, f64::from(*i));
                    }
                }
                _ => self.counts.1 += 1,
            }
        }
    }
    /// The means, once every point is in.
    pub fn finish(&mut self) {
        self.rasters.iter_mut().for_each(IntensityRaster::finish);
    }
    /// The raster whose chainages hold `[c0, c1]` with its centre nearest.
    pub fn covering(&self, c0: f64, c1: f64) -> Option<&IntensityRaster> {
        self.rasters.iter().filter(|r| r.c0_m <= c0 && r.c0_m + r.cols as f64 * r.cell_m >= c1).min_by(|a, b| {
            let mid = |r: &IntensityRaster| (r.c0_m + 0.5 * r.cols as f64 * r.cell_m - 0.5 * (c0 + c1)).abs();
            mid(a).total_cmp(&mid(b))
        })
    }
}
