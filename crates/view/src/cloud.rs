//! Points for the app: a block's stitched cloud decimated for WebGL (the
//! level of detail is the point budget the app asks for), and each
//! section's LiDAR points in its block frame, under its fit.

use std::path::{Path, PathBuf};
use tunnelrecon_cloud::{open, CloudError, PointChunk, DEFAULT_CHUNK};
use tunnelrecon_geometry::BlockFrame;

/// The largest point budget of one cloud request.
pub const MAX_POINTS: usize = 4_000_000;

/// Every `n`-th point of `path` so that at most `budget` remain (the
/// header's count sets `n`), as little-endian f32 quadruples `x, y, z,
/// intensity / 65535`, the coordinates relative to `origin` (so that
/// f32 keeps millimetres).
///
/// # Errors
/// The cloud cannot be read.
pub fn decimated(path: &Path, budget: usize, origin: [f64; 3]) -> Result<(usize, Vec<u8>), CloudError> {
    let mut r = open(path)?;
    let total = r.len_hint().unwrap_or(0) as usize;
    let step = total.div_ceil(budget.max(1)).max(1);
    let mut out = Vec::with_capacity(16 * total.div_ceil(step));
    let mut chunk = PointChunk::default();
    let (mut seen, mut kept) = (0usize, 0usize);
    loop {
        chunk.clear();
        let n = r.read_chunk(&mut chunk, DEFAULT_CHUNK)?;
        if n == 0 {
            break;
        }
        for i in 0..chunk.len() {
            if (seen + i) % step == 0 && kept < budget {
                let p = chunk.point(i);
                for k in 0..3 {
                    out.extend_from_slice(&((p[k] - origin[k]) as f32).to_le_bytes());
                }
                out.extend_from_slice(&(chunk.intensity[i] as f32 / 65535.0).to_le_bytes());
                kept += 1;
            }
        }
        seen += chunk.len();
    }
    Ok((kept, out))
}

/// A section's slice: its block frame and chainage interval.
#[derive(Debug, Clone)]
pub struct Slice {
    /// the block frame
    pub frame: BlockFrame,
    /// chainage interval (m)
    pub from_m: f64,
    /// chainage interval (m)
    pub to_m: f64,
}

/// One pass over the LiDAR files: the points of every slice, in block-frame
/// section coordinates `[x, y]` (right, up), at most `per_slice` each (every
/// n-th of the slice's points, in file order).
///
/// # Errors
/// A cloud file cannot be read.
pub fn section_points(files: &[PathBuf], slices: &[Slice], per_slice: usize) -> Result<Vec<Vec<[f32; 2]>>, CloudError> {
    let mut all: Vec<Vec<[f32; 2]>> = vec![Vec::new(); slices.len()];
    let mut chunk = PointChunk::default();
    for f in files {
        let mut r = open(f)?;
        loop {
            chunk.clear();
            if r.read_chunk(&mut chunk, DEFAULT_CHUNK)? == 0 {
                break;
            }
            for i in 0..chunk.len() {
                let p = chunk.point(i);
                for (k, s) in slices.iter().enumerate() {
                    let l = s.frame.block_from_world(p);
                    if l[1] >= s.from_m && l[1] <= s.to_m {
                        all[k].push([l[0] as f32, l[2] as f32]);
                    }
                }
            }
        }
    }
    for v in &mut all {
        let step = v.len().div_ceil(per_slice.max(1)).max(1);
        if step > 1 {
            *v = v.iter().step_by(step).copied().collect();
        }
    }
    Ok(all)
}
