//! cinedome-sitl: simulated PX4-like multicopters speaking MAVLink over UDP loopback.
//!
//! Stands in for PX4 SITL, which cannot run on the project's machines, in everything the
//! agent relies on: heartbeats with PX4 custom modes, COMMAND_ACKs and PX4's refusals,
//! the offboard-loss failsafe, first-order velocity response with limits, telemetry at
//! realistic rates from a configured home.
//!
//! # Layout
//! | module | job |
//! | --- | --- |
//! | [`config`] | per-vehicle parameters (named after PX4's) |
//! | [`physics`] | pure point-mass step function |
//! | [`px4`] | PX4 commander behaviour and telemetry, pure (`handle`, `step`, `poll_telemetry`) |
//! | [`shell`] | the tokio UDP shell, port layout, fleets |

pub mod config;
pub mod physics;
pub mod px4;
pub mod shell;

pub use config::{OffboardLossAction, Rates, SimConfig};
pub use px4::{Px4Sim, SimCounters, SimState};
pub use shell::{FleetConfig, SimStatus, SimVehicleHandle, SitlError, spawn_fleet, spawn_vehicle};
