//! The output folder: atomic writes and stable names.

use crate::SurveyError;
use std::io::Write;
use std::path::Path;

/// Write a file atomically: to a temporary name beside it, synced, then
/// renamed, so no half-written file ever carries the final name.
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
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let tmp = path.with_file_name(format!(".{name}.{}.tmp", std::process::id()));
    let result = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if let Err(e) = result {
        let _ = std::fs::remove_file(&tmp);
        return Err(err(e));
    }
    Ok(())
}

/// Create the output folder (and parents).
///
/// # Errors
/// It cannot be created.
pub fn ensure_dir(dir: &Path) -> Result<(), SurveyError> {
    std::fs::create_dir_all(dir).map_err(|source| SurveyError::Write { path: dir.to_path_buf(), source })
}
