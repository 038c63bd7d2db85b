//! ASTM E57 through the pure-Rust `e57` crate: every point cloud of the
//! file in turn, Cartesian coordinates (spherical ones converted), poses
//! applied, intensity scaled to 0-65535. Invalid points are skipped.

use crate::{CloudError, CloudReader, PointChunk};
use std::fs::File;
use std::io::BufReader;
use std::path::{Path, PathBuf};

pub(crate) struct E57Reader {
    path: PathBuf,
    reader: e57::E57Reader<BufReader<File>>,
    clouds: Vec<e57::PointCloud>,
    current: usize,
    /// points of the current scan not yet handed out (the `e57` simple
    /// reader borrows the file and cannot resume, so one scan is buffered)
    buffered: PointChunk,
    served: usize,
    total: u64,
}

fn e57_err(path: &Path, e: e57::Error) -> CloudError {
    CloudError::invalid(path, None, format!("not a valid E57 file: {e}"))
}

impl E57Reader {
    pub(crate) fn open(path: &Path) -> Result<Self, CloudError> {
        let reader = e57::E57Reader::from_file(path).map_err(|e| e57_err(path, e))?;
        let clouds = reader.pointclouds();
        let total = clouds.iter().map(|c| c.records).sum();
        Ok(E57Reader {
            path: path.to_path_buf(),
            reader,
            clouds,
            current: 0,
            buffered: PointChunk::default(),
            served: 0,
            total,
        })
    }

    fn load_next_scan(&mut self) -> Result<(), CloudError> {
        let pc = self.clouds[self.current].clone();
        self.current += 1;
        self.buffered.clear();
        self.served = 0;
        let mut iter = self.reader.pointcloud_simple(&pc).map_err(|e| e57_err(&self.path, e))?;
        iter.apply_pose(true);
        iter.spherical_to_cartesian(true);
        iter.normalize_intensity(true);
        for p in iter {
            let p = p.map_err(|e| e57_err(&self.path, e))?;
            if let e57::CartesianCoordinate::Valid { x, y, z } = p.cartesian {
                let i = p.intensity.map_or(0, |v| (v.clamp(0.0, 1.0) * 65535.0).round() as u16);
                self.buffered.push([x, y, z], i);
            }
        }
        Ok(())
    }
}

impl CloudReader for E57Reader {
    fn path(&self) -> &Path {
        &self.path
    }
    fn len_hint(&self) -> Option<u64> {
        Some(self.total)
    }
    fn read_chunk(&mut self, chunk: &mut PointChunk, max: usize) -> Result<usize, CloudError> {
        chunk.clear();
        while chunk.len() < max {
            if self.served >= self.buffered.len() {
                if self.current >= self.clouds.len() {
                    break;
                }
                self.load_next_scan()?;
                continue;
            }
            let take = (max - chunk.len()).min(self.buffered.len() - self.served);
            let r = self.served..self.served + take;
            chunk.x.extend_from_slice(&self.buffered.x[r.clone()]);
            chunk.y.extend_from_slice(&self.buffered.y[r.clone()]);
            chunk.z.extend_from_slice(&self.buffered.z[r.clone()]);
            chunk.intensity.extend_from_slice(&self.buffered.intensity[r]);
            self.served += take;
        }
        Ok(chunk.len())
    }
}
