//! Errors for bad input to the coverage math. Every public entry point validates
//! its input and returns one of these instead of panicking or producing NaN.

use thiserror::Error;

/// Why a coverage computation refused its input.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum CoverageError {
    /// A radius, sigma, gain or tolerance that must be positive and finite was not.
    #[error("{what} must be positive and finite, got {value}")]
    NotPositive { what: &'static str, value: f64 },
    /// A coordinate or parameter was NaN or infinite.
    #[error("{what} is not finite: {value:?}")]
    NotFinite { what: &'static str, value: [f64; 3] },
    /// An agent sits at the dome centre, where its projection on the dome is undefined.
    #[error("agent {agent} is at the dome centre: its projection on the dome is undefined")]
    AtCentre { agent: u32 },
    /// An agent's projection is below the dome's equator plane.
    #[error("agent {agent} is below the equator (polar angle {polar_deg:.3}° > 90°)")]
    BelowEquator { agent: u32, polar_deg: f64 },
    /// Two agents project onto the same point of the dome: their bisector is undefined.
    #[error("agents {a} and {b} project to the same point of the dome")]
    Coincident { a: u32, b: u32 },
    /// No agents at all.
    #[error("the swarm is empty")]
    EmptySwarm,
    /// The same agent id was given twice.
    #[error("agent id {0} appears more than once")]
    DuplicateId(u32),
    /// An invalid value with a free-form explanation (names the field).
    #[error("{0}")]
    Invalid(String),
}

pub(crate) fn check_positive(what: &'static str, value: f64) -> Result<f64, CoverageError> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(CoverageError::NotPositive { what, value })
    }
}

pub(crate) fn check_finite3(
    what: &'static str,
    v: &nalgebra::Vector3<f64>,
) -> Result<(), CoverageError> {
    if v.iter().all(|c| c.is_finite()) {
        Ok(())
    } else {
        Err(CoverageError::NotFinite { what, value: [v.x, v.y, v.z] })
    }
}
