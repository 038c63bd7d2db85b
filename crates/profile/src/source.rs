use crate::precision::{check_sample, SAMPLE_POINTS};
use crate::ProfileError;
use std::path::{Path, PathBuf};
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
    /// Warnings about the data found while reading (e.g. a coarse
    /// coordinate resolution, see the `precision` module), each naming its file.
    fn warnings(&self) -> &[String] {
        &[]
    }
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
/// The first pass checks each file's coordinate resolution on its first
/// points ([`crate::precision`]): too coarse is an error before anything is
/// fitted, coarse a warning.
pub struct FileSource {
    files: Vec<PathBuf>,
    total: Option<u64>,
    cache_points: u64,
    cache: Option<Vec<PointChunk>>,
    checked: bool,
    warnings: Vec<String>,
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
        Ok(FileSource {
            files,
            total,
            cache_points: DEFAULT_CACHE_POINTS,
            cache: None,
            checked: false,
            warnings: Vec::new(),
        })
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
            let mut sample = (!self.checked).then(PointChunk::default);
            while r.read_chunk(&mut chunk, DEFAULT_CHUNK * 4)? > 0 {
                if let Some(s) = &mut sample {
                    for i in 0..chunk.len().min(SAMPLE_POINTS - s.len()) {
                        s.push(chunk.point(i), 0);
                    }
                    if s.len() == SAMPLE_POINTS {
                        check(path, s, &mut self.warnings)?;
                        sample = None;
                    }
                }
                f(&chunk)?;
                if keep {
                    kept.push(chunk.clone());
                }
            }
            if let Some(s) = &sample {
                check(path, s, &mut self.warnings)?;
            }
        }
        self.checked = true;
        if keep {
            self.cache = Some(kept);
        }
        Ok(())
    }
    fn warnings(&self) -> &[String] {
        &self.warnings
    }
}

fn check(path: &Path, sample: &PointChunk, warnings: &mut Vec<String>) -> Result<(), ProfileError> {
    for w in check_sample(&path.display().to_string(), sample)? {
        tracing::warn!("{w}");
        warnings.push(w);
    }
    Ok(())
}
