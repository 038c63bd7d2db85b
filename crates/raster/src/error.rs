use std::path::PathBuf;
use thiserror::Error;

/// Errors reading or writing rasters; each names the file.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum RasterError {
    /// I/O failure.
    #[error("{}: {source}", path.display())]
    Io {
        /// the file
        path: PathBuf,
        /// cause
        source: std::io::Error,
    },
    /// Not a TIFF tunnelrecon can use.
    #[error("{}: {message}", path.display())]
    Unsupported {
        /// the file
        path: PathBuf,
        /// what is wrong and what is expected
        message: String,
    },
    /// Bad use of the writer (a tile out of range, a wrong size).
    #[error("{}: {message}", path.display())]
    Usage {
        /// the file
        path: PathBuf,
        /// what went wrong
        message: String,
    },
}
