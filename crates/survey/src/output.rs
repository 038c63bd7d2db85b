//! The output folder: atomic writes and stable names.
//!
//! The writing itself is [`tunnelrecon_core::atomic`]'s (one implementation
//! for every crate); these wrappers create the folder and name the file in a
//! [`SurveyError`].

use crate::SurveyError;
use std::path::Path;

/// Write a file atomically: to a temporary name beside it, synced, then
/// renamed, so no half-written file ever carries the final name. Creates
/// the folder (and parents) first.
///
/// # Errors
/// The folder cannot be created or written (named in the error).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), SurveyError> {
    let err = |source| SurveyError::Write { path: path.to_path_buf(), source };
    if let Some(dir) = path.parent() {
        if !dir.as_os_str().is_empty() {
            std::fs::create_dir_all(dir).map_err(err)?;
        }
    }
    tunnelrecon_core::write_atomic(path, bytes).map_err(err)
}

/// Create the output folder (and parents).
///
/// # Errors
/// It cannot be created.
pub fn ensure_dir(dir: &Path) -> Result<(), SurveyError> {
    std::fs::create_dir_all(dir).map_err(|source| SurveyError::Write { path: dir.to_path_buf(), source })
}

/// Remove the temporary files (`.NAME.PID.tmp`) that a killed process left
/// under `dir`: those whose process is gone ([`tunnelrecon_core::remove_stale_temps`]),
/// logging each.
pub fn remove_stale_temps(dir: &Path) {
    for p in tunnelrecon_core::remove_stale_temps(dir) {
        tracing::info!("removing {} (left by a killed process)", p.display());
    }
}
