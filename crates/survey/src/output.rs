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

/// Remove the temporary files (`.NAME.PID.tmp`) that a killed process left
/// under `dir`: those whose process is gone. A file being written by a live
/// process is kept. (Only where `/proc` tells which processes live.)
pub fn remove_stale_temps(dir: &Path) {
    if !Path::new("/proc/self").exists() {
        return;
    }
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        let Ok(rd) = std::fs::read_dir(&d) else { continue };
        for e in rd.flatten() {
            let p = e.path();
            if p.is_dir() {
                stack.push(p);
                continue;
            }
            let name = e.file_name().to_string_lossy().into_owned();
            let Some(stem) = name.strip_prefix('.').and_then(|n| n.strip_suffix(".tmp")) else { continue };
            let Some(pid) = stem.rsplit('.').next().and_then(|s| s.parse::<u32>().ok()) else { continue };
            if pid != std::process::id() && !Path::new(&format!("/proc/{pid}")).exists() {
                tracing::info!("removing {} (left by a killed process)", p.display());
                let _ = std::fs::remove_file(&p);
            }
        }
    }
}
