//! Errors of the simulator. Every public entry point returns one of these instead of
//! panicking; scenario errors name the offending field.

use std::path::PathBuf;

use cinedome_coverage::CoverageError;
use thiserror::Error;

/// Why a simulation could not be set up, run or written out.
#[derive(Debug, Error)]
pub enum SimError {
    /// A scenario field is missing, malformed or out of range (the message names it).
    #[error("{0}")]
    Scenario(String),
    /// The scenario file is not valid TOML for the schema.
    #[error("{path}: {message}")]
    Parse { path: PathBuf, message: String },
    /// The coverage math refused its input (for example two agents at the same point).
    #[error("coverage at t = {t:.3} s: {source}")]
    Coverage {
        t: f64,
        #[source]
        source: CoverageError,
    },
    /// The state became non-finite (a diverging law or a too large time step).
    #[error("agent {agent} left the finite world at t = {t:.3} s (time step too large?)")]
    Diverged { agent: usize, t: f64 },
    /// Reading or writing a file failed.
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// Drawing a figure failed.
    #[error("plot {path}: {message}")]
    Plot { path: PathBuf, message: String },
    /// Serializing a result failed.
    #[error("json: {0}")]
    Json(#[from] serde_json::Error),
}

impl SimError {
    /// A scenario error with a field name and a reason.
    pub(crate) fn field(field: impl AsRef<str>, reason: impl AsRef<str>) -> Self {
        SimError::Scenario(format!("scenario.{} {}", field.as_ref(), reason.as_ref()))
    }

    pub(crate) fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        SimError::Io { path: path.into(), source }
    }
}

/// `value` must be finite and > 0.
pub(crate) fn positive(field: &str, value: f64) -> Result<f64, SimError> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(SimError::field(field, format!("must be > 0 and finite, got {value}")))
    }
}

/// `value` must be finite and ≥ 0.
pub(crate) fn non_negative(field: &str, value: f64) -> Result<f64, SimError> {
    if value.is_finite() && value >= 0.0 {
        Ok(value)
    } else {
        Err(SimError::field(field, format!("must be ≥ 0 and finite, got {value}")))
    }
}

/// `value` must be finite.
pub(crate) fn finite(field: &str, value: f64) -> Result<f64, SimError> {
    if value.is_finite() {
        Ok(value)
    } else {
        Err(SimError::field(field, format!("must be finite, got {value}")))
    }
}
