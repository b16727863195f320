//! Errors of the vehicle link.

use crate::config::ConfigError;
use thiserror::Error;

/// Why a vehicle operation failed.
#[derive(Debug, Error)]
pub enum VehicleError {
    /// Bad configuration.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// Could not open the transport.
    #[error("cannot open {address}: {source}")]
    Io {
        /// The connection string.
        address: String,
        /// The I/O error.
        source: std::io::Error,
    },
    /// No vehicle heartbeat yet (or the link is lost).
    #[error("no vehicle connected")]
    NotConnected,
    /// The heartbeat was lost while the operation ran.
    #[error("vehicle heartbeat lost")]
    LinkLost,
    /// The autopilot answered with a failure.
    #[error("{command} rejected by the autopilot: {result}")]
    CommandRejected {
        /// The command name.
        command: String,
        /// The MAV_RESULT name.
        result: String,
    },
    /// No COMMAND_ACK after all retries.
    #[error("{command}: no COMMAND_ACK after all retries")]
    CommandTimedOut {
        /// The command name.
        command: String,
    },
    /// The climb did not reach the target altitude in time.
    #[error("take-off did not reach {target_m} m within the take-off timeout")]
    TakeoffTimedOut {
        /// Target altitude above home.
        target_m: f64,
    },
    /// The vehicle accepted a mode change but never reported the mode.
    #[error("vehicle did not enter {mode}")]
    ModeNotConfirmed {
        /// The mode asked for.
        mode: String,
    },
    /// A newer request replaced this one.
    #[error("superseded by a newer request")]
    Superseded,
    /// An argument was out of range.
    #[error("invalid argument: {0}")]
    InvalidArgument(String),
    /// The link task is gone (shut down).
    #[error("vehicle link shut down")]
    Shutdown,
}
