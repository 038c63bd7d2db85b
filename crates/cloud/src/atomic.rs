use crate::CloudError;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

/// A file written under a temporary name beside its target and renamed into
/// place by [`AtomicFile::commit`]. Dropped without commit, the temporary is
/// removed: no half-written file ever carries the final name.
#[derive(Debug)]
pub struct AtomicFile {
    target: PathBuf,
    temp: PathBuf,
    file: Option<BufWriter<File>>,
}

impl AtomicFile {
    /// Create the temporary file for `target`.
    ///
    /// # Errors
    /// The folder is missing or not writable.
    pub fn create(target: &Path) -> Result<Self, CloudError> {
        let name = target.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_else(|| "out".into());
        let temp = target.with_file_name(format!(".{name}.{}.tmp", std::process::id()));
        let file = File::create(&temp).map_err(|e| CloudError::io(target, e))?;
        Ok(AtomicFile { target: target.to_path_buf(), temp, file: Some(BufWriter::with_capacity(1 << 20, file)) })
    }
    /// The writer.
    pub fn writer(&mut self) -> &mut BufWriter<File> {
        self.file.as_mut().expect("writer used after commit")
    }
    /// Take the buffered file out (for writers that own their stream); the
    /// temporary stays registered and is renamed by [`AtomicFile::commit_path`].
    pub fn take(&mut self) -> BufWriter<File> {
        self.file.take().expect("writer taken twice")
    }
    /// The final path.
    pub fn target(&self) -> &Path {
        &self.target
    }
    /// Flush, sync and rename into place.
    ///
    /// # Errors
    /// The disk is full or the rename fails.
    pub fn commit(mut self) -> Result<(), CloudError> {
        if let Some(f) = self.file.take() {
            let f = f.into_inner().map_err(|e| CloudError::io(&self.target, e.into_error()))?;
            f.sync_all().map_err(|e| CloudError::io(&self.target, e))?;
        }
        self.commit_path()
    }
    /// Rename the (already flushed and closed) temporary into place.
    ///
    /// # Errors
    /// The rename fails.
    pub fn commit_path(mut self) -> Result<(), CloudError> {
        std::fs::rename(&self.temp, &self.target).map_err(|e| CloudError::io(&self.target, e))?;
        self.temp = PathBuf::new();
        Ok(())
    }
    /// The temporary path.
    pub fn temp_path(&self) -> &Path {
        &self.temp
    }
}

impl Drop for AtomicFile {
    fn drop(&mut self) {
        if !self.temp.as_os_str().is_empty() {
            self.file.take();
            let _ = std::fs::remove_file(&self.temp);
        }
    }
}
