use crate::ProfileError;
use std::path::PathBuf;
use tunnelrecon_cloud::{open, PointChunk, DEFAULT_CHUNK};

/// A cloud that can be streamed more than once (the profile stage makes a
/// few passes; nothing but the slices is held in memory).
pub trait PointSource {
    /// Total number of points if known without reading.
    fn len_hint(&self) -> Option<u64>;
    /// Stream every point once, chunk by chunk.
    ///
    /// # Errors
    /// Read errors, or what `f` returns.
    fn pass(&mut self, f: &mut dyn FnMut(&PointChunk) -> Result<(), ProfileError>) -> Result<(), ProfileError>;
}

/// Points already in memory.
pub struct MemorySource(pub PointChunk);

impl PointSource for MemorySource {
    fn len_hint(&self) -> Option<u64> {
        Some(self.0.len() as u64)
    }
    fn pass(&mut self, f: &mut dyn FnMut(&PointChunk) -> Result<(), ProfileError>) -> Result<(), ProfileError> {
        f(&self.0)
    }
}

/// One or more cloud files. A cloud of at most `cache_points` points is
/// kept in memory after the first pass (decoding LAZ costs more than the
/// fit); a bigger one is decoded again for each pass, in bounded memory.
pub struct FileSource {
    files: Vec<PathBuf>,
    total: Option<u64>,
    cache_points: u64,
    cache: Option<Vec<PointChunk>>,
}

/// Default in-memory limit of [`FileSource`]: 20 million points (~520 MB).
pub const DEFAULT_CACHE_POINTS: u64 = 20_000_000;

impl FileSource {
    /// Open (and check) every file once.
    ///
    /// # Errors
    /// A missing, unreadable or unsupported file.
    pub fn new(files: Vec<PathBuf>) -> Result<Self, ProfileError> {
        let mut total = Some(0u64);
        for f in &files {
            let r = open(f)?;
            total = match (total, r.len_hint()) {
                (Some(t), Some(n)) => Some(t + n),
                _ => None,
            };
        }
        Ok(FileSource { files, total, cache_points: DEFAULT_CACHE_POINTS, cache: None })
    }

    /// Change the in-memory limit (0: always stream from the files).
    pub fn with_cache_points(mut self, n: u64) -> Self {
        self.cache_points = n;
        self
    }
}

impl PointSource for FileSource {
    fn len_hint(&self) -> Option<u64> {
        self.total
    }
    fn pass(&mut self, f: &mut dyn FnMut(&PointChunk) -> Result<(), ProfileError>) -> Result<(), ProfileError> {
        if let Some(chunks) = &self.cache {
            for c in chunks {
                f(c)?;
            }
            return Ok(());
        }
        let keep = self.total.is_some_and(|t| t <= self.cache_points);
        let mut kept = Vec::new();
        let mut chunk = PointChunk::with_capacity(DEFAULT_CHUNK * 4);
        for path in &self.files {
            let mut r = open(path)?;
            while r.read_chunk(&mut chunk, DEFAULT_CHUNK * 4)? > 0 {
                f(&chunk)?;
                if keep {
                    kept.push(chunk.clone());
                }
            }
        }
        if keep {
            self.cache = Some(kept);
        }
        Ok(())
    }
}
