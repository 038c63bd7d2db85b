use crate::{CloudError, PointChunk};
use std::path::Path;

/// Points per chunk when the caller has no preference.
pub const DEFAULT_CHUNK: usize = 1 << 16;

/// Point-cloud file formats.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    /// ASPRS LAS 1.0-1.4
    Las,
    /// LASzip-compressed LAS
    Laz,
    /// ASTM E57
    E57,
    /// Stanford PLY (ascii or binary)
    Ply,
    /// ASCII columns x y z [intensity]
    Xyz,
}

impl Format {
    /// The format of a path, by extension.
    ///
    /// # Errors
    /// An unknown extension.
    pub fn of(path: &Path) -> Result<Format, CloudError> {
        let ext = path.extension().and_then(|e| e.to_str()).unwrap_or("").to_ascii_lowercase();
        Ok(match ext.as_str() {
            "las" => Format::Las,
            "laz" => Format::Laz,
            "e57" => Format::E57,
            "ply" => Format::Ply,
            "xyz" | "txt" | "csv" | "asc" | "pts" => Format::Xyz,
            _ => return Err(CloudError::UnsupportedFormat { path: path.to_path_buf(), ext }),
        })
    }
}

/// A source of points, read a chunk at a time.
pub trait CloudReader {
    /// The file being read.
    fn path(&self) -> &Path;
    /// The number of points, when the header says.
    fn len_hint(&self) -> Option<u64>;
    /// Append up to `max` points to `chunk` (after clearing it); returns
    /// how many were read, 0 at the end.
    ///
    /// # Errors
    /// A read error, invalid or truncated content, a non-finite coordinate.
    fn read_chunk(&mut self, chunk: &mut PointChunk, max: usize) -> Result<usize, CloudError>;
}

/// Checks every point for finite coordinates, counts points and reports an
/// empty cloud, whatever the format.
struct Validated {
    inner: Box<dyn CloudReader>,
    read: u64,
}

impl CloudReader for Validated {
    fn path(&self) -> &Path {
        self.inner.path()
    }
    fn len_hint(&self) -> Option<u64> {
        self.inner.len_hint()
    }
    fn read_chunk(&mut self, chunk: &mut PointChunk, max: usize) -> Result<usize, CloudError> {
        let n = self.inner.read_chunk(chunk, max)?;
        for i in 0..n {
            let (x, y, z) = (chunk.x[i], chunk.y[i], chunk.z[i]);
            if !(x.is_finite() && y.is_finite() && z.is_finite()) {
                return Err(CloudError::NonFinite {
                    path: self.path().to_path_buf(),
                    index: self.read + i as u64,
                    line: None,
                    x,
                    y,
                    z,
                });
            }
        }
        if n == 0 && self.read == 0 {
            return Err(CloudError::Empty { path: self.path().to_path_buf() });
        }
        self.read += n as u64;
        Ok(n)
    }
}

/// Open a cloud by its extension (.las, .laz, .e57, .ply, .xyz/.txt/.csv/.asc).
///
/// # Errors
/// A missing or unreadable file, an unsupported format, a bad header.
pub fn open(path: &Path) -> Result<Box<dyn CloudReader>, CloudError> {
    let meta = std::fs::metadata(path).map_err(|e| CloudError::io(path, e))?;
    if meta.is_dir() {
        return Err(CloudError::invalid(path, None, "is a folder; expected a point-cloud file"));
    }
    let inner: Box<dyn CloudReader> = match Format::of(path)? {
        Format::Las | Format::Laz => Box::new(crate::las_io::LasReader::open(path)?),
        Format::Ply => Box::new(crate::ply::PlyReader::open(path)?),
        Format::Xyz => Box::new(crate::xyz::XyzReader::open(path)?),
        Format::E57 => Box::new(crate::e57_io::E57Reader::open(path)?),
    };
    Ok(Box::new(Validated { inner, read: 0 }))
}

/// Read a whole (small) cloud into one chunk.
///
/// # Errors
/// As [`open`] and [`CloudReader::read_chunk`].
pub fn read_all(path: &Path) -> Result<PointChunk, CloudError> {
    let mut r = open(path)?;
    let mut all = PointChunk::default();
    let mut chunk = PointChunk::with_capacity(DEFAULT_CHUNK);
    while r.read_chunk(&mut chunk, DEFAULT_CHUNK)? > 0 {
        all.extend_from(&chunk);
    }
    Ok(all)
}
