//! Output files: checked before any work starts, written under a temporary name and renamed
//! when complete, so that nothing half-written is ever left under the final name. Two cases:
//!
//! - Files written at once (summary JSON, CSV, plots): [`write_atomic`] and [`write_atomic_with`],
//!   through `tempfile` (a unique hidden name beside the target, removed on failure, `persist`ed
//!   into place).
//! - Recordings, written while the run goes on: under [`partial_path`] (`.NAME.partial`), a fixed
//!   name so that a killed run leaves a file that `quadcpg recover` can repair and the next run
//!   can point at.

use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};

use crate::error::{Error, Result};

/// The temporary name used while `path` is being written: `.NAME.partial` beside it.
pub fn partial_path(path: &Path) -> PathBuf {
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    path.with_file_name(format!(".{name}.partial"))
}

/// Check, before a run, that `path` can be created: its folder exists and is writable, it is not
/// a folder, and it does not exist unless `overwrite`. `what` names the flag (e.g. "--csv").
pub fn check_writable(what: &str, path: &Path, overwrite: bool) -> Result<()> {
    if path.as_os_str().is_empty() {
        return Err(Error::input(format!("{what}: empty path")));
    }
    if path.is_dir() {
        return Err(Error::input(format!("{what}: is a directory: {}", path.display())));
    }
    // The final rename would replace a device, FIFO or socket with a regular file.
    if path.exists() && !path.is_file() {
        return Err(Error::input(format!("{what}: not a regular file: {}", path.display())));
    }
    if !overwrite && path.exists() {
        return Err(Error::input(format!("{what}: file exists (use --force to overwrite): {}", path.display())));
    }
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    if !dir.is_dir() {
        return Err(Error::input(format!("{what}: folder does not exist ({}): {}", dir.display(), path.display())));
    }
    // Probe by creating the temporary file itself.
    let probe = partial_path(path);
    match fs::OpenOptions::new().write(true).create(true).truncate(true).open(&probe) {
        Ok(_) => {
            let _ = fs::remove_file(&probe);
            Ok(())
        }
        Err(e) => Err(Error::input(format!("{what}: cannot write ({e}): {}", path.display()))),
    }
}

/// Write `bytes` to `path` atomically (temporary file beside it, then rename). `what` names
/// the output in errors.
pub fn write_atomic(what: &str, path: &Path, bytes: &[u8]) -> Result<()> {
    write_atomic_with(what, path, |tmp| {
        let mut f = fs::OpenOptions::new().write(true).truncate(true).open(tmp)?;
        f.write_all(bytes)?;
        f.sync_all()
    })
}

/// Let `write` fill a temporary file beside `path` (given by path, for writers that open files
/// themselves, such as the plot backends; it keeps `path`'s extension), then rename it to
/// `path`. On any failure the temporary file is removed and nothing is left under `path`.
pub fn write_atomic_with(what: &str, path: &Path, write: impl FnOnce(&Path) -> std::io::Result<()>) -> Result<()> {
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let ext = path.extension().map(|e| format!(".{}", e.to_string_lossy())).unwrap_or_default();
    let tmp = tempfile::Builder::new()
        .prefix(&format!(".{name}."))
        .suffix(&format!(".partial{ext}"))
        .tempfile_in(&dir)
        .map_err(|e| Error::io(format!("cannot write {what}"), path, e))?;
    write(tmp.path()).map_err(|e| Error::io(format!("cannot write {what}"), path, e))?;
    tmp.persist(path).map_err(|e| Error::io(format!("cannot write {what}"), path, e.error))?;
    Ok(())
}
