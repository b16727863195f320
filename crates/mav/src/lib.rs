//! cinedome-mav: one vehicle over MAVLink (PX4 or ArduPilot), on tokio.
//!
//! ```no_run
//! # async fn demo() -> Result<(), cinedome_mav::VehicleError> {
//! use cinedome_mav::{Vehicle, VehicleConfig};
//! let config = VehicleConfig { connection: "udpin:127.0.0.1:14540".into(), ..Default::default() };
//! let shutdown = tokio_util::sync::CancellationToken::new();
//! let vehicle = Vehicle::connect(config, shutdown.clone()).await?;
//! vehicle.wait_connected().await?;
//! vehicle.start(5.0).await?; // arm, take off, OFFBOARD
//! vehicle.set_velocity([1.0, 0.0, 0.0], 0.0, tokio::time::Instant::now()); // east at 1 m/s, facing east
//! # Ok(()) }
//! ```
//!
//! # Layout
//! | module | job |
//! | --- | --- |
//! | [`address`] | connection strings (`udpin:`, `udpout:`, `tcpout:`, `serial:`) |
//! | [`codec`] | MAVLink framing with counted rejections (CRC, truncation, unknown ids) |
//! | [`frames`] | ENU ↔ NED and geodetic → world ENU: the only place axes are swapped |
//! | [`autopilot`] | PX4 / ArduPilot mode encodings |
//! | [`config`] | serde/TOML configuration with field-naming validation |
//! | [`filter`] | the setpoint filter: no NaN, speed clamp, minimum altitude, geofence |
//! | [`command`] | COMMAND_LONG / COMMAND_ACK with retries |
//! | [`link`] | the sans-I/O state machine (sequence, watchdog, heartbeat loss) |
//! | [`telemetry`] | the snapshot and counters the caller sees |
//! | [`transport`], [`driver`] | the thin tokio shell |

pub mod address;
pub mod autopilot;
pub mod codec;
pub mod command;
pub mod config;
pub mod driver;
pub mod error;
pub mod filter;
pub mod fleet;
pub mod frames;
pub mod link;
pub mod telemetry;
pub mod transport;

pub use autopilot::{Autopilot, FlightMode};
pub use config::{FailsafeAction, Geofence, Limits, VehicleConfig, WatchdogConfig, WorldConfig};
pub use driver::{Vehicle, VehicleHandle};
pub use error::VehicleError;
pub use fleet::FleetLayout;
pub use frames::{Enu, Geodetic, Ned};
pub use link::TYPE_MASK_VELOCITY_YAW;
/// The MAVLink crate, re-exported so users share our exact version and dialect.
pub use mavlink;
pub use telemetry::{Attitude, Battery, Counters, LinkHealth, Phase, Telemetry};
