//! cinedome-demo: the whole system on one machine (`cinedome-sim demo`).
//!
//! [`run`] starts N simulated PX4-like vehicles (`cinedome-sitl`, MAVLink over UDP on
//! 127.0.0.1), one agent per vehicle (`cinedome_agent::driver::run` with a
//! [`cinedome_agent::vehicle_mav::MavlinkVehicle`], each agent with its own Zenoh
//! session), and a scripted operator built from `cinedome-operator`: the subject walks a
//! circle, the state holder answers late joiners, `swarm start` arms and launches the
//! swarm, a moving hot spot is added, garbage is published on the density key, a shot
//! preset replaces the scene, and one agent drops out (its task dies, the link's
//! watchdog lands its vehicle) and later comes back. A recorder on the operator's session
//! follows the agents' states and the vehicles' telemetry and produces the
//! [`DemoSummary`], `metrics.csv` and the simulator's figures.
//!
//! # Layout
//! | module | job |
//! | --- | --- |
//! | [`config`] | [`DemoConfig`] and the agent/vehicle settings derived from it |
//! | [`fleet`] | vehicles, links and agent tasks (spawn, drop out, restart) |
//! | [`script`] | the operator's timeline |
//! | [`recorder`] | states and telemetry → samples, E_S, E_CVT, separation, events |
//! | [`output`] | `summary.json`, `metrics.csv`, figures, the summary table |
//!
//! Zenoh topology: the operator's session listens on `tcp/127.0.0.1:<free port>`; every
//! agent is a peer that listens on an ephemeral loopback port and connects to it (a star
//! that gossip completes); multicast scouting is off everywhere.

pub mod config;
pub mod fleet;
pub mod output;
pub mod recorder;
pub mod script;

pub use config::DemoConfig;
pub use output::{DemoSummary, DropoutReport, Faults};

use thiserror::Error;

/// Why the demo could not run.
#[derive(Debug, Error)]
pub enum DemoError {
    #[error("invalid demo setting {field}: {reason}")]
    Invalid { field: &'static str, reason: String },
    #[error("simulated vehicle: {0}")]
    Sitl(#[from] cinedome_sitl::SitlError),
    #[error("vehicle link: {0}")]
    Link(#[from] cinedome_mav::VehicleError),
    #[error("agent: {0}")]
    Agent(#[from] cinedome_agent::driver::DriverError),
    #[error("agent config: {0}")]
    AgentConfig(#[from] cinedome_agent::ConfigError),
    #[error("operator: {0}")]
    Operator(#[from] cinedome_operator::OperatorError),
    #[error("zenoh: {0}")]
    Zenoh(String),
    #[error("figures and files: {0}")]
    Output(#[from] cinedome_sim::SimError),
    #[error("cannot write {path}: {source}")]
    Io { path: String, source: std::io::Error },
    #[error("{0}")]
    Setup(String),
}

/// Result of the demo's functions.
pub type Result<T> = std::result::Result<T, DemoError>;

/// Run the demo; see the crate docs. Must be called inside a multi-threaded tokio runtime.
pub async fn run(config: DemoConfig) -> Result<DemoSummary> {
    script::run(config).await
}
