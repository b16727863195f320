//! The operator's errors. Every message names the value that was refused.

use std::path::PathBuf;

/// Anything the operator refuses or fails to do.
#[derive(Debug, thiserror::Error)]
pub enum OperatorError {
    /// A value given by the user is out of range, malformed or not finite.
    #[error("invalid {name}: {reason}")]
    Invalid { name: String, reason: String },
    /// A file could not be read.
    #[error("cannot read {path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// A file was read but its content is malformed.
    #[error("malformed {path}: {reason}")]
    Malformed { path: PathBuf, reason: String },
    /// A shot name that no preset file defines.
    #[error("unknown shot {name:?}; known shots: {known}")]
    UnknownShot { name: String, known: String },
    /// A hot spot id that the current density does not hold.
    #[error("no hot spot with id {0}")]
    NoSuchHotspot(u32),
    /// The density or hot spot failed the math crate's validation.
    #[error(transparent)]
    Coverage(#[from] cinedome_coverage::CoverageError),
    /// Zenoh failed (session, publisher, query).
    #[error("zenoh: {0}")]
    Zenoh(String),
    /// Encoding or decoding a message failed.
    #[error("encoding: {0}")]
    Encoding(String),
    /// Recording or replaying a file failed.
    #[error("recording {path}: {reason}")]
    Recording { path: PathBuf, reason: String },
}

impl OperatorError {
    /// A refused value.
    pub fn invalid(name: impl Into<String>, reason: impl Into<String>) -> Self {
        OperatorError::Invalid { name: name.into(), reason: reason.into() }
    }

    pub(crate) fn zenoh(e: impl std::fmt::Display) -> Self {
        OperatorError::Zenoh(e.to_string())
    }
}

/// Result with [`OperatorError`].
pub type Result<T, E = OperatorError> = std::result::Result<T, E>;
