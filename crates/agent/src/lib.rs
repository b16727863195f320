//! The per-drone cinedome agent: a sans-I/O core and its tokio + Zenoh driver.
//!
//! # Layout
//! * [`core`]: [`Agent`] — events in (`on_*`), [`Agent::tick`] out; no I/O, no clock.
//! * [`control`]: eq 17 from the agent's own cell.
//! * [`separation`]: minimum separation from other drones and the ghosts of dropped ones.
//! * [`config`]: `configs/agent.toml`, validated.
//! * [`neighbours`], [`target`], [`interest`], [`limits`], [`counters`]: pieces of the core.
//! * [`driver`], [`session`]: the tokio + Zenoh driver.
//! * [`vehicle`]: the [`Vehicle`] trait and the in-memory [`KinematicVehicle`].

pub mod config;
pub mod control;
pub mod core;
pub mod counters;
pub mod driver;
pub mod interest;
pub mod limits;
pub mod loopback;
pub mod neighbours;
pub mod separation;
pub mod session;
pub mod target;
pub mod vehicle;
pub mod vehicle_mav;

pub use crate::core::{Agent, Rejection, Tick};
pub use config::{AgentConfig, AgentLaw, ConfigError};
pub use vehicle::{FlightAction, KinematicVehicle, Vehicle, VehicleHealth, VelocityCommand};
