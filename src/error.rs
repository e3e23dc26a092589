//! The library's error type. Every failure the user can cause is an [`Error::Input`] (exit code 2);
//! failures while working (I/O, diverging physics) are exit code 1. Messages are one line, name the
//! field, flag or file at fault, and put paths last.

use std::path::Path;

/// The result type used throughout quadcpg.
pub type Result<T, E = Error> = std::result::Result<T, E>;

#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// Bad input: a flag, config field, file content or design target. Exit code 2.
    #[error("{0}")]
    Input(String),
    /// The simulation diverged or otherwise failed at a known sim time. Exit code 1.
    #[error("physics diverged at t = {t:.3} s: {reason}")]
    Physics { t: f64, reason: String },
    /// A file could not be read or written. Exit code 1 unless it is an input file (see `io_input`).
    #[error("{what}: {source}: {path}")]
    Io { what: String, path: String, source: std::io::Error, input: bool },
    /// Any other failure while working. Exit code 1.
    #[error("{0}")]
    Runtime(String),
}

impl Error {
    /// An input error (exit code 2) from anything printable.
    pub fn input(msg: impl Into<String>) -> Self {
        Error::Input(msg.into())
    }

    /// A runtime error (exit code 1) from anything printable.
    pub fn runtime(msg: impl Into<String>) -> Self {
        Error::Runtime(msg.into())
    }

    /// An I/O failure on an output file (exit code 1 unless the path itself is bad input).
    pub fn io(what: impl Into<String>, path: &Path, source: std::io::Error) -> Self {
        // A path we cannot create or write is the user's input at fault (exit 2), as the issue asks.
        let input = matches!(
            source.kind(),
            std::io::ErrorKind::NotFound
                | std::io::ErrorKind::PermissionDenied
                | std::io::ErrorKind::AlreadyExists
                | std::io::ErrorKind::IsADirectory
                | std::io::ErrorKind::NotADirectory
                | std::io::ErrorKind::ReadOnlyFilesystem
                | std::io::ErrorKind::InvalidInput
        );
        Error::Io { what: what.into(), path: path.display().to_string(), source, input }
    }

    /// The process exit code for this error: 2 for bad input, 1 for failures while working.
    pub fn exit_code(&self) -> i32 {
        match self {
            Error::Input(_) => 2,
            Error::Io { input: true, .. } => 2,
            _ => 1,
        }
    }
}

/// Reject NaN and infinities, naming the field.
pub fn finite(name: &str, v: f64) -> Result<f64> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(Error::input(format!("{name} must be a finite number, got {v}")))
    }
}

/// Reject values that are not finite and > 0, naming the field.
pub fn positive(name: &str, v: f64) -> Result<f64> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(Error::input(format!("{name} must be a finite number > 0, got {v}")))
    }
}
