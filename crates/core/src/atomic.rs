//! Atomic file writes: no half-written file ever carries its final name.
//!
//! A file is written to a hidden temporary beside its target, named
//! `.NAME.PID.tmp` (same folder, so the rename stays on one file system),
//! synced, and renamed into place. A write that fails, or a writer dropped
//! before [`AtomicFile::commit`], removes its temporary. A process killed
//! mid-write leaves its temporary behind; [`remove_stale_temps`] removes
//! those whose process is gone, which the next run calls on its folder.
//!
//! # Why not `tempfile::NamedTempFile::persist`
//! The temporary's name is a contract: [`remove_stale_temps`] reads the
//! writer's PID from it to tell a dead writer's leftovers from a live
//! writer's file, and the kill-and-rerun test relies on it. `tempfile` names
//! its files with random characters and creates them with mode 0600, which
//! would change the mode of every output; so this is written once, here.

use std::ffi::OsString;
use std::fs::File;
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};

/// Buffer of the streaming writer: large, since clouds and TIFFs stream
/// gigabytes through it.
const BUFFER_BYTES: usize = 1 << 20;

/// The temporary for `target`: `.NAME.PID.tmp` in the same folder.
///
/// ```
/// let t = tunnelrecon_core::temp_path_for(std::path::Path::new("out/cloud.laz"));
/// let pid = std::process::id();
/// assert_eq!(t, std::path::PathBuf::from(format!("out/.cloud.laz.{pid}.tmp")));
/// ```
pub fn temp_path_for(target: &Path) -> PathBuf {
    let mut name = OsString::from(".");
    name.push(target.file_name().unwrap_or_default());
    name.push(format!(".{}.tmp", std::process::id()));
    target.with_file_name(name)
}

/// A temporary file that becomes its target on [`TempPath::persist`] and is
/// removed if dropped before that (the file itself already closed, or held
/// elsewhere: the LAS writer owns its stream).
#[derive(Debug)]
pub struct TempPath {
    target: PathBuf,
    temp: PathBuf,
    armed: bool,
}

impl TempPath {
    fn beside(target: &Path) -> Self {
        TempPath { target: target.to_path_buf(), temp: temp_path_for(target), armed: true }
    }
    /// The final path.
    pub fn target(&self) -> &Path {
        &self.target
    }
    /// The temporary path.
    pub fn path(&self) -> &Path {
        &self.temp
    }
    /// Rename the temporary onto the target. The file should be flushed,
    /// synced and closed first ([`AtomicFile::commit`] does all of it).
    ///
    /// # Errors
    /// The rename fails; the temporary is then removed.
    pub fn persist(mut self) -> io::Result<()> {
        std::fs::rename(&self.temp, &self.target)?;
        self.armed = false;
        Ok(())
    }
}

impl Drop for TempPath {
    fn drop(&mut self) {
        if self.armed {
            let _ = std::fs::remove_file(&self.temp);
        }
    }
}

/// A buffered file written under [`temp_path_for`] its target and renamed
/// into place by [`AtomicFile::commit`]. Dropped without commit, the
/// temporary is removed.
#[derive(Debug)]
pub struct AtomicFile {
    // declared first so that on drop the file closes before the temporary goes
    file: BufWriter<File>,
    temp: TempPath,
}

impl AtomicFile {
    /// Create the temporary file for `target` (the folder must exist).
    ///
    /// # Errors
    /// The folder is missing or not writable.
    pub fn create(target: &Path) -> io::Result<Self> {
        let temp = TempPath::beside(target);
        let file = File::create(temp.path())?;
        Ok(AtomicFile { file: BufWriter::with_capacity(BUFFER_BYTES, file), temp })
    }
    /// The buffered writer (seekable through `get_mut` after a flush, for
    /// formats that patch a count or an offset in their header).
    pub fn writer(&mut self) -> &mut BufWriter<File> {
        &mut self.file
    }
    /// The final path.
    pub fn target(&self) -> &Path {
        self.temp.target()
    }
    /// The temporary path.
    pub fn temp_path(&self) -> &Path {
        self.temp.path()
    }
    /// Flush, sync, close and rename into place.
    ///
    /// # Errors
    /// The disk is full or the rename fails; the temporary is then removed.
    pub fn commit(self) -> io::Result<()> {
        let AtomicFile { file, temp } = self;
        let file = file.into_inner().map_err(|e| e.into_error())?;
        file.sync_all()?;
        drop(file);
        temp.persist()
    }
    /// Split into the stream and the pending rename, for a writer that must
    /// own its stream (and hand it back to be synced before
    /// [`TempPath::persist`]).
    pub fn into_parts(self) -> (BufWriter<File>, TempPath) {
        (self.file, self.temp)
    }
}

impl Write for AtomicFile {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        self.file.write(buf)
    }
    fn write_all(&mut self, buf: &[u8]) -> io::Result<()> {
        self.file.write_all(buf)
    }
    fn flush(&mut self) -> io::Result<()> {
        self.file.flush()
    }
}

/// Write `bytes` to `path` atomically: to its temporary, synced, renamed.
/// The folder must exist.
///
/// # Errors
/// The folder is missing or not writable, the disk is full, or the rename
/// fails; no temporary is left behind and the target is untouched.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> io::Result<()> {
    let temp = TempPath::beside(path);
    let mut file = File::create(temp.path())?;
    file.write_all(bytes)?;
    file.sync_all()?;
    drop(file);
    temp.persist()
}

/// Remove the temporaries (`.NAME.PID.tmp`) that killed processes left
/// anywhere under `dir`: those whose process is gone. A file being written
/// by a live process (or this one) is kept. Returns the files removed.
/// Only where `/proc` tells which processes live; elsewhere nothing is
/// removed.
pub fn remove_stale_temps(dir: &Path) -> Vec<PathBuf> {
    let mut removed = Vec::new();
    if !Path::new("/proc/self").exists() {
        return removed;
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
            if pid != std::process::id()
                && !Path::new(&format!("/proc/{pid}")).exists()
                && std::fs::remove_file(&p).is_ok()
            {
                removed.push(p);
            }
        }
    }
    removed
}

#[cfg(test)]
mod tests {
    use super::*;

    fn names(dir: &Path) -> Vec<String> {
        let mut v: Vec<String> =
            std::fs::read_dir(dir).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
        v.sort();
        v
    }

    #[test]
    fn the_temporary_never_carries_the_final_name() {
        let dir = tempfile::tempdir().unwrap();
        let target = dir.path().join("cloud.xyz");
        let mut f = AtomicFile::create(&target).unwrap();
        assert_ne!(f.temp_path(), target.as_path());
        assert_eq!(f.temp_path().parent(), target.parent());
        assert_eq!(
            f.temp_path().file_name().unwrap().to_string_lossy(),
            format!(".cloud.xyz.{}.tmp", std::process::id())
        );
        f.write_all(b"1,2,3\n").unwrap();
        f.writer().flush().unwrap();
        // written and flushed, yet only the temporary exists
        assert!(!target.exists());
        assert_eq!(std::fs::read(f.temp_path()).unwrap(), b"1,2,3\n");
        let temp = f.temp_path().to_path_buf();
        f.commit().unwrap();
        assert_eq!(std::fs::read(&target).unwrap(), b"1,2,3\n");
        assert!(!temp.exists());
        assert_eq!(names(dir.path()), ["cloud.xyz"]);
    }

    #[test]
    fn write_atomic_replaces_the_target_whole() {
        let dir = tempfile::tempdir().unwrap();
        let target = dir.path().join("a.json");
        std::fs::write(&target, b"old old old").unwrap();
        write_atomic(&target, b"new").unwrap();
        assert_eq!(std::fs::read(&target).unwrap(), b"new");
        assert_eq!(names(dir.path()), ["a.json"]);
    }

    #[test]
    fn a_failed_write_leaves_no_temporary_and_no_target() {
        let dir = tempfile::tempdir().unwrap();
        // the rename fails: the target is a folder that is not empty
        let target = dir.path().join("taken");
        std::fs::create_dir(&target).unwrap();
        std::fs::write(target.join("inside"), b"x").unwrap();
        assert!(write_atomic(&target, b"bytes").is_err());
        let mut f = AtomicFile::create(&target).unwrap();
        f.write_all(b"bytes").unwrap();
        assert!(f.commit().is_err());
        assert_eq!(names(dir.path()), ["taken"]);
        assert!(target.is_dir());
        // the folder does not exist: nothing is created
        let missing = dir.path().join("no").join("such.json");
        assert!(write_atomic(&missing, b"bytes").is_err());
        assert!(AtomicFile::create(&missing).is_err());
        assert_eq!(names(dir.path()), ["taken"]);
    }

    #[test]
    fn a_writer_dropped_before_commit_leaves_nothing() {
        let dir = tempfile::tempdir().unwrap();
        let target = dir.path().join("half.ply");
        let mut f = AtomicFile::create(&target).unwrap();
        f.write_all(&[7u8; 3000]).unwrap();
        drop(f);
        let (mut w, pending) = AtomicFile::create(&target).unwrap().into_parts();
        w.write_all(b"streamed").unwrap();
        drop(w);
        assert!(pending.path().exists());
        drop(pending);
        assert_eq!(names(dir.path()), Vec::<String>::new());
    }

    #[test]
    fn into_parts_then_persist_renames() {
        let dir = tempfile::tempdir().unwrap();
        let target = dir.path().join("c.las");
        let (mut w, pending) = AtomicFile::create(&target).unwrap().into_parts();
        w.write_all(b"LASF").unwrap();
        w.into_inner().unwrap().sync_all().unwrap();
        assert_eq!(pending.target(), target.as_path());
        pending.persist().unwrap();
        assert_eq!(std::fs::read(&target).unwrap(), b"LASF");
        assert_eq!(names(dir.path()), ["c.las"]);
    }

    #[cfg(target_os = "linux")]
    #[test]
    fn a_dead_writers_temporary_is_removed_and_a_live_ones_kept() {
        let dir = tempfile::tempdir().unwrap();
        let sub = dir.path().join("clouds");
        std::fs::create_dir(&sub).unwrap();
        let mut dead = std::process::Command::new("true").spawn().unwrap();
        let dead_pid = dead.id();
        dead.wait().unwrap();
        let mut live = std::process::Command::new("sleep").arg("30").spawn().unwrap();
        let live_pid = live.id();
        let me = std::process::id();
        let stale = sub.join(format!(".block_000.laz.{dead_pid}.tmp"));
        let busy = sub.join(format!(".block_001.laz.{live_pid}.tmp"));
        let mine = dir.path().join(format!(".profile.json.{me}.tmp"));
        let other = dir.path().join(".hidden.tmp"); // no pid: not ours
        let output = dir.path().join("sections.csv");
        for p in [&stale, &busy, &mine, &other, &output] {
            std::fs::write(p, b"x").unwrap();
        }
        let removed = remove_stale_temps(dir.path());
        live.kill().unwrap();
        live.wait().unwrap();
        assert_eq!(removed, vec![stale.clone()]);
        assert!(!stale.exists());
        for p in [&busy, &mine, &other, &output] {
            assert!(p.exists(), "{} was removed", p.display());
        }
    }
}
