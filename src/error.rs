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
    /// Bad input in one field of a spec, named as the spec names it (`speed_ramp`,
    /// `push.period_s`, `cmd_timeline.rows[2].t`): the gate's errors
    /// ([`crate::spec::gate`]). The CLI translates the field to its flag; Python and `eval`
    /// show it as it is (the keyword, the JSON path). Exit code 2.
    #[error("{}", field_message(.field, .msg))]
    Field { field: String, msg: String },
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

    /// An error in the spec's field `field` (exit code 2): `msg` reads after the field's name
    /// ("must be > 0, got -1") or after a colon.
    pub fn field(field: impl Into<String>, msg: impl Into<String>) -> Self {
        Error::Field { field: field.into(), msg: msg.into() }
    }

    /// The same error with its field, and the fields its message names in backticks, renamed
    /// by `rename` (how the CLI names fields by their flags); other errors unchanged.
    pub fn rename_fields(self, rename: impl Fn(&str) -> Option<String>) -> Self {
        match self {
            Error::Field { field, msg } => {
                let pieces: Vec<&str> = msg.split('`').collect();
                let mut out = String::with_capacity(msg.len());
                for (j, piece) in pieces.iter().enumerate() {
                    if j % 2 == 1 && j + 1 < pieces.len() {
                        // Inside a pair of backticks: a field's name.
                        out.push('`');
                        out.push_str(&rename(piece).unwrap_or_else(|| piece.to_string()));
                        out.push('`');
                    } else {
                        if j % 2 == 1 {
                            out.push('`'); // an unpaired backtick, kept
                        }
                        out.push_str(piece);
                    }
                }
                Error::Field { field: rename(&field).unwrap_or(field), msg: out }
            }
            e => e,
        }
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
            Error::Input(_) | Error::Field { .. } => 2,
            Error::Io { input: true, .. } => 2,
            _ => 1,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fields_are_renamed_in_place_and_in_backticks() {
        let flag = |f: &str| (f == "speed" || f == "speed_ramp").then(|| format!("--{}", f.replace('_', "-")));
        let e = Error::field("speed", "cannot be combined with `speed_ramp`, `cmd`: give one").rename_fields(flag);
        assert_eq!(e.to_string(), "--speed cannot be combined with `--speed-ramp`, `cmd`: give one");
        let odd = Error::field("x", "has `one unpaired").rename_fields(flag);
        assert_eq!(odd.to_string(), "x: has `one unpaired");
        assert_eq!(Error::input("speed").rename_fields(flag).to_string(), "speed");
        assert_eq!(e.exit_code(), 2);
    }
}

fn field_message(field: &str, msg: &str) -> String {
    // "speed must be …", "speed_ramp cannot be …"; else "terrain: the slope …".
    if ["must ", "needs ", "cannot ", "is ", "gives ", "takes ", "chooses "].iter().any(|v| msg.starts_with(v)) {
        format!("{field} {msg}")
    } else {
        format!("{field}: {msg}")
    }
}

/// Reject NaN and infinities, naming the field.
pub fn finite(name: &str, v: f64) -> Result<f64> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(Error::field(name, format!("must be a finite number, got {v}")))
    }
}

/// Reject values that are not finite and > 0, naming the field.
pub fn positive(name: &str, v: f64) -> Result<f64> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(Error::field(name, format!("must be a finite number > 0, got {v}")))
    }
}

/// Reject values outside `[lo, hi]` (or not finite), naming the field and the unit.
pub fn within(name: &str, v: f64, lo: f64, hi: f64, unit: &str) -> Result<f64> {
    if v.is_finite() && (lo..=hi).contains(&v) {
        Ok(v)
    } else {
        Err(Error::field(name, format!("must be in [{lo}, {hi}]{unit}, got {v}")))
    }
}
