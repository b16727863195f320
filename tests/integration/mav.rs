//! cinedome-mav against cinedome-sitl: real UDP on 127.0.0.1, virtual time where no
//! socket is involved, pymavlink as an independent MAVLink implementation, and the
//! shipped vehicle configs.

mod configs;
mod fleet;
mod interop;
mod robustness;
mod transports;
mod udp_flight;
mod virtual_time;

use cinedome_mav::{Limits, Telemetry, VehicleConfig, WatchdogConfig, WorldConfig};
use cinedome_sitl::{Rates, SimConfig};
use std::future::Future;
use std::time::Duration;
use tokio::sync::watch;

/// Await `fut` for at most `secs` seconds, failing the test with `what` otherwise.
pub async fn within<T>(secs: f64, what: &str, fut: impl Future<Output = T>) -> T {
    match tokio::time::timeout(Duration::from_secs_f64(secs), fut).await {
        Ok(v) => v,
        Err(_) => panic!("timed out after {secs} s: {what}"),
    }
}

/// Wait until the telemetry satisfies `pred`.
pub async fn telemetry_until(
    rx: &mut watch::Receiver<Telemetry>,
    secs: f64,
    what: &str,
    pred: impl FnMut(&Telemetry) -> bool,
) -> Telemetry {
    within(secs, what, rx.wait_for(pred)).await.expect("vehicle link task alive").clone()
}

/// An agent-side config with short timeouts so the tests take seconds, on an ephemeral
/// loopback port (read it back with `VehicleHandle::local_addr`).
pub fn agent_config() -> VehicleConfig {
    VehicleConfig {
        connection: "udpin:127.0.0.1:0".into(),
        heartbeat_interval: 0.5,
        heartbeat_timeout: 1.5,
        command_timeout: 0.5,
        offboard_warmup: 0.4,
        takeoff_timeout: 10.0,
        world: WorldConfig::OffsetEnu([0.0, 0.0, 0.0]),
        limits: Limits { min_altitude: 1.0, ..Limits::default() },
        watchdog: WatchdogConfig {
            stale_after: 0.3,
            action_after: 1.0,
            ..WatchdogConfig::default()
        },
        ..VehicleConfig::default()
    }
}

/// A quick sim vehicle: faster take-off and 5 Hz heartbeats (PX4 sends 1 Hz; the link's
/// behaviour does not depend on the rate, only the test's duration does).
pub fn sim_config() -> SimConfig {
    SimConfig {
        takeoff_speed: 3.0,
        land_speed: 2.0,
        disarm_after_land: 1.0,
        rates: Rates { heartbeat: 5.0, ..Rates::default() },
        ..SimConfig::default()
    }
}
