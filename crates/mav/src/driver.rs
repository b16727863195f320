//! The async driver: owns the transport, feeds the [`Link`] state machine with frames,
//! requests and time, and sends what it produces. One tokio task per vehicle.

use crate::address::Address;
use crate::codec::{Decoder, encode_v2};
use crate::config::VehicleConfig;
use crate::error::VehicleError;
use crate::link::{Disposition, Link, LinkEvent, OpId, Request, VelocityCommand};
use crate::telemetry::{Counters, LinkHealth, Telemetry};
use crate::transport::Transport;
use std::collections::HashMap;
use std::net::SocketAddr;
use std::sync::{Arc, Mutex};
use std::time::Duration;
use tokio::sync::{mpsc, oneshot, watch};
use tokio::time::Instant;
use tokio_util::sync::CancellationToken;
use tokio_util::task::TaskTracker;
use tracing::{debug, info, warn};

type Reply = oneshot::Sender<Result<(), VehicleError>>;

/// Entry point: open a vehicle link.
#[derive(Debug)]
pub struct Vehicle;

impl Vehicle {
    /// Validate `config`, open its transport and start the link task. Returns at once
    /// (the vehicle need not be there yet: watch [`VehicleHandle::telemetry`] or call
    /// [`VehicleHandle::wait_connected`]). The task stops when `shutdown` is cancelled.
    pub async fn connect(
        config: VehicleConfig,
        shutdown: CancellationToken,
    ) -> Result<VehicleHandle, VehicleError> {
        let address = config.validate()?;
        let transport = Transport::open(&address)
            .await
            .map_err(|source| VehicleError::Io { address: address.to_string(), source })?;
        let local_addr = transport.local_addr();
        info!(connection = %address, ?local_addr, "vehicle link open");
        let now = Instant::now();
        let link = Link::new(config, now.into_std());
        let (telemetry_tx, telemetry_rx) = watch::channel(Telemetry::default());
        let (velocity_tx, velocity_rx) = watch::channel(None);
        let (request_tx, request_rx) = mpsc::channel(16);
        let counters = Arc::new(Mutex::new(Counters::default()));
        let tracker = TaskTracker::new();
        let driver = Driver {
            link,
            decoder: Decoder::new(transport.framing()),
            transport: Some(transport),
            address,
            telemetry_tx,
            counters: counters.clone(),
            pending: HashMap::new(),
            next_id: 0,
            sequence: 0,
            reopen_at: None,
        };
        tracker.spawn(driver.run(request_rx, velocity_rx, shutdown.clone()));
        tracker.close();
        Ok(VehicleHandle {
            requests: request_tx,
            velocity: Arc::new(velocity_tx),
            telemetry: telemetry_rx,
            counters,
            local_addr,
            shutdown,
            tracker,
        })
    }
}

/// A cheap, cloneable handle on one vehicle link.
///
/// The agent calls [`set_velocity`](Self::set_velocity) at 20–50 Hz from its control
/// task and reads [`telemetry`](Self::telemetry); sequence requests
/// ([`start`](Self::start), [`hold`](Self::hold), [`land`](Self::land),
/// [`return_to_launch`](Self::return_to_launch)) resolve when the autopilot has done them.
#[derive(Debug, Clone)]
pub struct VehicleHandle {
    requests: mpsc::Sender<(Request, Reply)>,
    velocity: Arc<watch::Sender<Option<VelocityCommand>>>,
    telemetry: watch::Receiver<Telemetry>,
    counters: Arc<Mutex<Counters>>,
    local_addr: Option<SocketAddr>,
    shutdown: CancellationToken,
    tracker: TaskTracker,
}

impl VehicleHandle {
    /// Telemetry snapshots (world ENU position/velocity, attitude, battery, armed, mode,
    /// autopilot, link health, phase). Updated whenever something changes.
    pub fn telemetry(&self) -> watch::Receiver<Telemetry> {
        self.telemetry.clone()
    }

    /// The newest velocity command: world ENU m/s and an absolute yaw (ENU convention,
    /// radians from east counter-clockwise), issued at `now`. Never blocks. Only flown in
    /// the `Offboard` phase, always through the setpoint filter; if these stop coming the
    /// watchdog streams zero velocity and then performs the configured action.
    pub fn set_velocity(&self, velocity_enu: [f64; 3], yaw_enu_rad: f64, now: Instant) {
        self.velocity.send_replace(Some(VelocityCommand {
            velocity_enu,
            yaw_enu_rad,
            at: now.into_std(),
        }));
    }

    async fn request(&self, request: Request) -> Result<(), VehicleError> {
        let (tx, rx) = oneshot::channel();
        self.requests.send((request, tx)).await.map_err(|_| VehicleError::Shutdown)?;
        rx.await.map_err(|_| VehicleError::Shutdown)?
    }

    /// Arm, take off to `altitude_m` above home and enter PX4 OFFBOARD (after the setpoint
    /// stream runs) or ArduPilot GUIDED. Resolves when our setpoints fly the vehicle.
    /// If the vehicle is already airborne and armed, only re-enters OFFBOARD/GUIDED.
    pub async fn start(&self, altitude_m: f64) -> Result<(), VehicleError> {
        self.request(Request::Start { altitude_m }).await
    }

    /// Switch to the autopilot's hold mode (PX4 AUTO.LOITER, ArduPilot LOITER).
    pub async fn hold(&self) -> Result<(), VehicleError> {
        self.request(Request::Hold).await
    }

    /// Land (PX4 AUTO.LAND, ArduPilot LAND).
    pub async fn land(&self) -> Result<(), VehicleError> {
        self.request(Request::Land).await
    }

    /// Return to launch (PX4 AUTO.RTL, ArduPilot RTL).
    pub async fn return_to_launch(&self) -> Result<(), VehicleError> {
        self.request(Request::ReturnToLaunch).await
    }

    /// Counters: frames ignored or rejected, setpoints clamped, commands retried, losses.
    pub fn counters(&self) -> Counters {
        self.counters.lock().map(|c| *c).unwrap_or_default()
    }

    /// The local socket address (UDP/TCP), e.g. to find the port of `udpin:127.0.0.1:0`.
    pub fn local_addr(&self) -> Option<SocketAddr> {
        self.local_addr
    }

    /// Wait until a vehicle heartbeat is heard (returns the snapshot at that moment).
    pub async fn wait_connected(&self) -> Result<Telemetry, VehicleError> {
        let mut rx = self.telemetry.clone();
        let t = rx
            .wait_for(|t| t.link == LinkHealth::Connected)
            .await
            .map_err(|_| VehicleError::Shutdown)?;
        Ok(t.clone())
    }

    /// Stop the link task (same as cancelling the token given to `connect`).
    pub fn shutdown(&self) {
        self.shutdown.cancel();
    }

    /// Wait until the link task has stopped.
    pub async fn closed(&self) {
        self.tracker.wait().await;
    }
}

struct Driver {
    link: Link,
    decoder: Decoder,
    transport: Option<Transport>,
    address: Address,
    telemetry_tx: watch::Sender<Telemetry>,
    counters: Arc<Mutex<Counters>>,
    pending: HashMap<OpId, Reply>,
    next_id: OpId,
    sequence: u8,
    /// When to try reopening a closed stream transport.
    reopen_at: Option<Instant>,
}

/// Wait between attempts to reopen a closed TCP/serial transport.
const REOPEN_DELAY: Duration = Duration::from_secs(1);

impl Driver {
    async fn run(
        mut self,
        mut requests: mpsc::Receiver<(Request, Reply)>,
        mut velocity: watch::Receiver<Option<VelocityCommand>>,
        shutdown: CancellationToken,
    ) {
        let mut buf = vec![0u8; 2048];
        let mut requests_open = true;
        let mut velocity_open = true;
        loop {
            let deadline = Instant::from_std(self.link.poll_timeout());
            let connected = self.transport.is_some();
            // A deadline kept across iterations: a fresh 1 s sleep per iteration would
            // never fire while heartbeats wake the loop every 0.5 s.
            let reopen_at = self.reopen_at.unwrap_or_else(Instant::now);
            tokio::select! {
                () = shutdown.cancelled() => break,
                received = recv(&mut self.transport, &mut buf), if connected => {
                    self.on_received(received, &buf);
                }
                request = requests.recv(), if requests_open => match request {
                    Some((request, reply)) => {
                        self.next_id += 1;
                        self.pending.insert(self.next_id, reply);
                        self.link.handle_request(self.next_id, request, Instant::now().into_std());
                    }
                    None => requests_open = false,
                },
                changed = velocity.changed(), if velocity_open => match changed {
                    Ok(()) => {
                        let command = *velocity.borrow_and_update();
                        if let Some(command) = command {
                            self.link.set_velocity(command, Instant::now().into_std());
                        }
                    }
                    Err(_) => velocity_open = false,
                },
                () = tokio::time::sleep_until(reopen_at), if !connected => self.reopen().await,
                () = tokio::time::sleep_until(deadline) => {}
            }
            self.link.handle_timeout(Instant::now().into_std());
            self.flush().await;
        }
        info!(connection = %self.address, "vehicle link shut down");
    }

    fn drop_transport(&mut self) {
        self.transport = None;
        self.reopen_at = Some(Instant::now() + REOPEN_DELAY);
    }

    fn on_received(&mut self, received: std::io::Result<(usize, Option<SocketAddr>)>, buf: &[u8]) {
        match received {
            Ok((0, None)) => {
                warn!(connection = %self.address, "vehicle stream closed; reconnecting");
                self.drop_transport();
            }
            Ok((n, from)) => {
                let now = Instant::now().into_std();
                let mut from_vehicle = false;
                for frame in self.decoder.push(&buf[..n]) {
                    from_vehicle |= self.link.handle_frame(&frame, now) == Disposition::Accepted;
                }
                if let (true, Some(from), Some(t)) = (from_vehicle, from, self.transport.as_mut()) {
                    t.learn_peer(from);
                }
            }
            Err(e) => {
                debug!(connection = %self.address, error = %e, "receive error");
                if self
                    .transport
                    .as_ref()
                    .is_some_and(|t| t.framing() == crate::codec::Framing::Stream)
                {
                    self.drop_transport();
                }
            }
        }
    }

    async fn reopen(&mut self) {
        match Transport::open(&self.address).await {
            Ok(t) => {
                info!(connection = %self.address, "vehicle transport reopened");
                self.decoder = Decoder::new(t.framing());
                self.transport = Some(t);
                self.reopen_at = None;
            }
            Err(e) => {
                debug!(connection = %self.address, error = %e, "reopen failed");
                self.reopen_at = Some(Instant::now() + REOPEN_DELAY);
            }
        }
    }

    async fn flush(&mut self) {
        let mut send_failures = 0;
        while let Some(message) = self.link.poll_transmit() {
            let mut header = self.link.own_header();
            header.sequence = self.sequence;
            self.sequence = self.sequence.wrapping_add(1);
            let bytes = encode_v2(header, &message);
            if let Some(t) = self.transport.as_mut() {
                match t.send(&bytes).await {
                    Ok(_) => {}
                    Err(e) => {
                        send_failures += 1;
                        debug!(error = %e, "send failed");
                    }
                }
            }
        }
        while let Some(LinkEvent::Done { id, result }) = self.link.poll_event() {
            if let Some(reply) = self.pending.remove(&id) {
                let _ = reply.send(result);
            }
        }
        let snapshot = self.link.telemetry();
        self.telemetry_tx.send_if_modified(|t| {
            if t != snapshot {
                *t = snapshot.clone();
                true
            } else {
                false
            }
        });
        let d = self.decoder.counters();
        let mut c = self.link.counters();
        c.frames_ok = d.frames_ok;
        c.bad_crc = d.bad_crc;
        c.unknown_message = d.unknown_message;
        c.parse_error = d.parse_error;
        c.malformed = d.malformed;
        c.garbage_bytes = d.garbage_bytes;
        if let Ok(mut shared) = self.counters.lock() {
            c.send_failures = shared.send_failures + send_failures;
            *shared = c;
        }
    }
}

async fn recv(
    transport: &mut Option<Transport>,
    buf: &mut [u8],
) -> std::io::Result<(usize, Option<SocketAddr>)> {
    match transport {
        Some(t) => t.recv(buf).await,
        None => std::future::pending().await,
    }
}
