//! Output files: checked before any work starts, written under a temporary name and renamed
//! when complete, so that nothing half-written is ever left under the final name.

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
        return Err(Error::input(format!("{what}: folder does not exist: {}", dir.display())));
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

/// Write `bytes` to `path` atomically (temporary file, then rename).
pub fn write_atomic(what: &str, path: &Path, bytes: &[u8]) -> Result<()> {
    let tmp = partial_path(path);
    let res = (|| -> std::io::Result<()> {
        let mut f = fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        fs::rename(&tmp, path)
    })();
    res.map_err(|e| {
        let _ = fs::remove_file(&tmp);
        Error::io(format!("cannot write {what}"), path, e)
    })
}
