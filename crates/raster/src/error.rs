use std::path::{Path, PathBuf};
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

impl RasterError {
    /// The file the error is about.
    pub fn path(&self) -> &Path {
        match self {
            RasterError::Io { path, .. } | RasterError::Unsupported { path, .. } | RasterError::Usage { path, .. } => {
                path
            }
        }
    }

    /// What is wrong, without the file's name (for a caller that names the
    /// file itself).
    pub fn detail(&self) -> String {
        match self {
            RasterError::Io { source, .. } => source.to_string(),
            RasterError::Unsupported { message, .. } | RasterError::Usage { message, .. } => message.clone(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_detail_is_the_message_without_the_file() {
        let e = RasterError::Unsupported { path: PathBuf::from("/x/a.tif"), message: "not a TIFF".into() };
        assert_eq!(e.to_string(), "/x/a.tif: not a TIFF");
        assert_eq!((e.path(), e.detail().as_str()), (Path::new("/x/a.tif"), "not a TIFF"));
        let io = RasterError::Io { path: PathBuf::from("b.tif"), source: std::io::Error::other("gone") };
        assert_eq!((io.to_string().as_str(), io.detail().as_str()), ("b.tif: gone", "gone"));
    }
}
