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

/// Whether `path` is `-`: standard output, for the outputs that write text (CSV, JSON).
pub fn is_stdout(path: &Path) -> bool {
    path.as_os_str() == "-"
}

/// Refuse `-` for an output that is not text (a recording, a plot), naming the flag.
pub fn not_stdout(what: &str, path: &Path) -> Result<()> {
    if is_stdout(path) {
        return Err(Error::input(format!("{what}: standard output (-) takes text only (CSV, JSON); give a file name")));
    }
    Ok(())
}

/// Refuse two outputs on one file (one would overwrite the other, or the recording would be
/// lost under the summary): `outputs` are (flag, path) pairs; `-` (standard output) is exempt.
/// Paths are compared as absolute paths with `.` and `..` resolved, and through the file system
/// when both exist (a link, another spelling).
pub fn check_distinct(outputs: &[(&str, &Path)]) -> Result<()> {
    let key = |p: &Path| -> PathBuf {
        let abs = std::path::absolute(p).unwrap_or_else(|_| p.to_path_buf());
        let mut out = PathBuf::new();
        for c in abs.components() {
            match c {
                std::path::Component::CurDir => {}
                std::path::Component::ParentDir => {
                    out.pop();
                }
                c => out.push(c),
            }
        }
        out
    };
    for (i, (wa, a)) in outputs.iter().enumerate() {
        for (wb, b) in &outputs[..i] {
            if is_stdout(a) || is_stdout(b) {
                continue;
            }
            let same = key(a) == key(b) || matches!((fs::canonicalize(a), fs::canonicalize(b)), (Ok(x), Ok(y)) if x == y);
            if same {
                return Err(Error::input(format!("{wb} and {wa} name the same file (one would overwrite the other): {}", a.display())));
            }
        }
    }
    Ok(())
}

/// Check, before a run, that `path` can be created: its folder exists and is writable, it is not
/// a folder, and it does not exist unless `overwrite`. `what` names the flag (e.g. "--csv").
pub fn check_writable(what: &str, path: &Path, overwrite: bool) -> Result<()> {
    if is_stdout(path) {
        return Ok(());
    }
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

/// Write `bytes` to `path` atomically (temporary file beside it, then rename), or to standard
/// output when `path` is `-`. `what` names the output in errors.
pub fn write_atomic(what: &str, path: &Path, bytes: &[u8]) -> Result<()> {
    if is_stdout(path) {
        let mut out = std::io::stdout().lock();
        // A closed pipe (`| head`) is the reader's choice, not a failure of the work.
        return match out.write_all(bytes).and_then(|()| out.flush()) {
            Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => Err(Error::io(format!("cannot write {what}"), path, e)),
            _ => Ok(()),
        };
    }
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
    // The temporary file is private (0600); the output gets the mode of any new file here
    // (the user's umask), as the recordings do.
    #[cfg(unix)]
    if let Some(mode) = new_file_mode(&dir) {
        use std::os::unix::fs::PermissionsExt;
        let _ = fs::set_permissions(tmp.path(), fs::Permissions::from_mode(mode));
    }
    tmp.persist(path).map_err(|e| Error::io(format!("cannot write {what}"), path, e.error))?;
    Ok(())
}

/// The permission bits a new file created in `dir` gets (0666 less the umask), found by
/// creating one: the process's umask cannot be read without changing it.
#[cfg(unix)]
fn new_file_mode(dir: &Path) -> Option<u32> {
    use std::os::unix::fs::PermissionsExt;
    static MODE: std::sync::OnceLock<Option<u32>> = std::sync::OnceLock::new();
    *MODE.get_or_init(|| {
        let probe = dir.join(format!(".quadcpg-mode-probe-{}", std::process::id()));
        let f = fs::OpenOptions::new().write(true).create_new(true).open(&probe).ok()?;
        let mode = f.metadata().ok().map(|m| m.permissions().mode() & 0o777);
        drop(f);
        let _ = fs::remove_file(&probe);
        mode
    })
}
