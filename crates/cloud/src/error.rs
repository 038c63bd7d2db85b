use std::path::PathBuf;
use thiserror::Error;

/// Errors reading or writing clouds. Every variant names the file.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum CloudError {
    /// The file cannot be opened, read or written.
    #[error("{}: {source}", path.display())]
    Io {
        /// the file
        path: PathBuf,
        /// the cause
        source: std::io::Error,
    },
    /// The extension is not one tunnelrecon reads or writes.
    #[error("{}: unsupported point-cloud format {ext:?}; expected .las, .laz, .e57, .ply, .xyz, .txt, .csv or .asc", path.display())]
    UnsupportedFormat {
        /// the file
        path: PathBuf,
        /// its extension
        ext: String,
    },
    /// The file's content is not valid for its format.
    #[error("{}{}: {message}", path.display(), line.map(|l| format!(", line {l}")).unwrap_or_default())]
    Invalid {
        /// the file
        path: PathBuf,
        /// the line (text formats)
        line: Option<u64>,
        /// what is wrong and what was expected
        message: String,
    },
    /// A coordinate is NaN or infinite.
    #[error("{}: point {index}{} has a non-finite coordinate ({x}, {y}, {z}); every coordinate must be a finite number", path.display(), line.map(|l| format!(" (line {l})")).unwrap_or_default())]
    NonFinite {
        /// the file
        path: PathBuf,
        /// zero-based point index
        index: u64,
        /// line, for text formats
        line: Option<u64>,
        /// the coordinates
        x: f64,
        /// y
        y: f64,
        /// z
        z: f64,
    },
    /// The file is shorter than its header says.
    #[error("{}: truncated: the header announces {expected} points but the file holds {found}; the file was cut short (copy it again)", path.display())]
    Truncated {
        /// the file
        path: PathBuf,
        /// points announced
        expected: u64,
        /// points present
        found: u64,
    },
    /// The cloud holds no points.
    #[error("{}: the cloud holds no points", path.display())]
    Empty {
        /// the file
        path: PathBuf,
    },
}

impl CloudError {
    pub(crate) fn io(path: &std::path::Path, source: std::io::Error) -> Self {
        CloudError::Io { path: path.to_path_buf(), source }
    }
    pub(crate) fn invalid(path: &std::path::Path, line: Option<u64>, message: impl Into<String>) -> Self {
        CloudError::Invalid { path: path.to_path_buf(), line, message: message.into() }
    }
}
