//! The async UDP shell around [`Px4Sim`]: one socket per vehicle on 127.0.0.1, physics
//! and telemetry on a 100 Hz tick, commands answered as they arrive.
//!
//! Port layout (mirrors PX4 SITL, where instance i sends to the offboard port 14540+i):
//! vehicle i binds an ephemeral port on 127.0.0.1 and sends everything to
//! 127.0.0.1:(base-port + i); it accepts frames from anyone on loopback. An agent flies it
//! with `--mavlink udpin:127.0.0.1:<base-port + i>` exactly as it would fly PX4 SITL
//! instance i with `udpin:0.0.0.0:<14540 + i>`.

use crate::config::{SimConfig, SimConfigError};
use crate::px4::{Px4Sim, SimState};
use cinedome_mav::codec::{DecodeCounters, Decoder, Framing, encode_v2};
use cinedome_mav::frames::Geodetic;
use std::net::{Ipv4Addr, SocketAddr};
use std::time::Duration;
use thiserror::Error;
use tokio::net::UdpSocket;
use tokio::sync::watch;
use tokio::time::{Instant, MissedTickBehavior};
use tokio_util::sync::CancellationToken;
use tokio_util::task::TaskTracker;
use tracing::{debug, info};

/// Physics and telemetry tick.
const TICK: Duration = Duration::from_millis(10);

/// Why a simulated vehicle could not start.
#[derive(Debug, Error)]
pub enum SitlError {
    /// Bad parameters.
    #[error(transparent)]
    Config(#[from] SimConfigError),
    /// The sim only ever talks to loopback.
    #[error("simulated vehicles only send to 127.0.0.1, not {0}")]
    NotLoopback(SocketAddr),
    /// Port arithmetic overflowed.
    #[error("base port {base} + {n} vehicles exceeds 65535")]
    PortRange {
        /// Base port.
        base: u16,
        /// Vehicle count.
        n: u16,
    },
    /// Socket error.
    #[error("sim vehicle socket: {0}")]
    Io(#[from] std::io::Error),
}

/// What a running vehicle shows to tests and logs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimStatus {
    /// The vehicle.
    pub state: SimState,
    /// Its decoder's counters (bad CRC, malformed ...).
    pub decode: DecodeCounters,
}

/// A running simulated vehicle.
#[derive(Debug, Clone)]
pub struct SimVehicleHandle {
    /// System id.
    pub system_id: u8,
    /// Where it sends from (and receives on).
    pub local_addr: SocketAddr,
    /// Where it sends to.
    pub target: SocketAddr,
    status: watch::Receiver<SimStatus>,
    cancel: CancellationToken,
    tracker: TaskTracker,
}

impl SimVehicleHandle {
    /// The latest status.
    pub fn status(&self) -> SimStatus {
        *self.status.borrow()
    }

    /// A receiver of status updates (every tick).
    pub fn watch(&self) -> watch::Receiver<SimStatus> {
        self.status.clone()
    }

    /// Stop this vehicle (as if its process were killed) and wait for it.
    pub async fn kill(&self) {
        self.cancel.cancel();
        self.tracker.wait().await;
    }
}

/// Start one simulated vehicle sending to `target` (must be loopback).
pub async fn spawn_vehicle(
    cfg: SimConfig,
    target: SocketAddr,
    shutdown: &CancellationToken,
) -> Result<SimVehicleHandle, SitlError> {
    cfg.validate()?;
    if !target.ip().is_loopback() {
        return Err(SitlError::NotLoopback(target));
    }
    let socket = UdpSocket::bind((Ipv4Addr::LOCALHOST, 0)).await?;
    let local_addr = socket.local_addr()?;
    let system_id = cfg.system_id;
    let sim = Px4Sim::new(cfg);
    let (status_tx, status_rx) =
        watch::channel(SimStatus { state: sim.state(), decode: DecodeCounters::default() });
    let cancel = shutdown.child_token();
    let tracker = TaskTracker::new();
    info!(system_id, %local_addr, %target, "sim vehicle up");
    tracker.spawn(run(sim, socket, target, status_tx, cancel.clone()));
    tracker.close();
    Ok(SimVehicleHandle { system_id, local_addr, target, status: status_rx, cancel, tracker })
}

async fn run(
    mut sim: Px4Sim,
    socket: UdpSocket,
    target: SocketAddr,
    status: watch::Sender<SimStatus>,
    cancel: CancellationToken,
) {
    let start = Instant::now();
    let mut tick = tokio::time::interval(TICK);
    tick.set_missed_tick_behavior(MissedTickBehavior::Delay);
    let mut decoder = Decoder::new(Framing::Datagram);
    let mut buf = vec![0u8; 2048];
    let mut sequence: u8 = 0;
    loop {
        let out = tokio::select! {
            () = cancel.cancelled() => break,
            _ = tick.tick() => sim.poll_telemetry(start.elapsed()),
            received = socket.recv_from(&mut buf) => match received {
                Ok((n, _from)) => {
                    let t = start.elapsed();
                    let mut replies = Vec::new();
                    for frame in decoder.push(&buf[..n]) {
                        replies.extend(sim.handle(t, &frame.header, &frame.message));
                    }
                    replies
                }
                Err(e) => {
                    debug!(error = %e, "sim vehicle receive error");
                    Vec::new()
                }
            },
        };
        for message in out {
            let mut header = sim.header();
            header.sequence = sequence;
            sequence = sequence.wrapping_add(1);
            if let Err(e) = socket.send_to(&encode_v2(header, &message), target).await {
                debug!(error = %e, "sim vehicle send error");
            }
        }
        status.send_replace(SimStatus { state: sim.state(), decode: decoder.counters() });
    }
    info!(system_id = sim.config().system_id, "sim vehicle stopped");
}

/// A fleet laid out along east from `home`, vehicle i (0-based) with system id i+1
/// sending to 127.0.0.1:(base_port + i).
#[derive(Debug, Clone)]
pub struct FleetConfig {
    /// Number of vehicles.
    pub n: u8,
    /// Port of vehicle 0's agent.
    pub base_port: u16,
    /// WGS84 position of vehicle 0.
    pub home: Geodetic,
    /// Distance between neighbouring vehicles along east, m.
    pub spacing: f64,
    /// Parameters shared by all vehicles (system id and home are set per vehicle).
    pub template: SimConfig,
}

/// Start a fleet; stops when `shutdown` is cancelled.
pub async fn spawn_fleet(
    fleet: &FleetConfig,
    shutdown: &CancellationToken,
) -> Result<Vec<SimVehicleHandle>, SitlError> {
    if u32::from(fleet.base_port) + u32::from(fleet.n) > 65_535 {
        return Err(SitlError::PortRange { base: fleet.base_port, n: u16::from(fleet.n) });
    }
    if !(fleet.spacing.is_finite() && fleet.spacing >= 0.0) {
        return Err(SitlError::Config(SimConfigError {
            field: "spacing",
            value: fleet.spacing.to_string(),
            reason: "must be finite and >= 0",
        }));
    }
    let mut handles = Vec::new();
    for i in 0..fleet.n {
        let cfg = SimConfig::fleet_member(&fleet.template, fleet.home, i, fleet.spacing);
        let target = SocketAddr::from((Ipv4Addr::LOCALHOST, fleet.base_port + u16::from(i)));
        handles.push(spawn_vehicle(cfg, target, shutdown).await?);
    }
    Ok(handles)
}
