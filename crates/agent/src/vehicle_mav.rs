//! [`MavlinkVehicle`]: the agent's [`Vehicle`] on top of a `cinedome_mav` link.
//!
//! Positions are the link's world-ENU positions (the per-vehicle `world.offset-enu` or
//! the geodetic `world.origin` of the [`cinedome_mav::VehicleConfig`]); velocity
//! setpoints go to [`VehicleHandle::set_velocity`] (ENU velocity and ENU yaw, converted
//! to NED in `cinedome_mav::frames` only); flight actions start the link's own sequences
//! (arm/take off/OFFBOARD, hold, land, return) on a task of the current tokio runtime, so
//! every call returns at once as the trait requires.

use std::time::Duration;

use cinedome_coverage::geometry::Vec3;
use cinedome_mav::{LinkHealth, Phase, Telemetry, VehicleConfig, VehicleHandle};
use tokio::sync::watch;
use tokio::time::Instant;
use tokio_util::sync::CancellationToken;

use crate::vehicle::{FlightAction, Vehicle, VehicleError, VehicleHealth, VelocityCommand};

/// Positions older than this (no telemetry change) are not reported.
pub const DEFAULT_POSITION_TIMEOUT: Duration = Duration::from_millis(500);

/// One MAVLink vehicle seen through the agent's [`Vehicle`] trait.
#[derive(Debug)]
pub struct MavlinkVehicle {
    handle: VehicleHandle,
    telemetry: watch::Receiver<Telemetry>,
    /// When the telemetry last changed (LOCAL_POSITION_NED arrives at ~30 Hz).
    updated: Option<Instant>,
    /// Take-off altitude above home for [`FlightAction::Start`] (m).
    pub takeoff_altitude: f64,
    /// Telemetry older than this gives no position.
    pub position_timeout: Duration,
}

impl MavlinkVehicle {
    /// Wrap an open link. `takeoff_altitude` (m above home) is used by `Start`.
    pub fn new(handle: VehicleHandle, takeoff_altitude: f64) -> Self {
        let telemetry = handle.telemetry();
        MavlinkVehicle {
            handle,
            telemetry,
            updated: None,
            takeoff_altitude,
            position_timeout: DEFAULT_POSITION_TIMEOUT,
        }
    }

    /// Open the link described by `config` (see [`cinedome_mav::Vehicle::connect`]).
    pub async fn connect(
        config: VehicleConfig,
        takeoff_altitude: f64,
        shutdown: CancellationToken,
    ) -> Result<Self, cinedome_mav::VehicleError> {
        let handle = cinedome_mav::Vehicle::connect(config, shutdown).await?;
        Ok(Self::new(handle, takeoff_altitude))
    }

    /// The underlying link (telemetry, counters, explicit requests).
    pub fn handle(&self) -> &VehicleHandle {
        &self.handle
    }

    fn refresh(&mut self) {
        if self.telemetry.has_changed().unwrap_or(false) {
            self.telemetry.borrow_and_update();
            self.updated = Some(Instant::now());
        } else if self.updated.is_none() && self.telemetry.borrow().position_enu.is_some() {
            // A snapshot that arrived before we started watching.
            self.updated = Some(Instant::now());
        }
    }

    fn spawn_request(&self, action: FlightAction) -> Result<(), VehicleError> {
        let runtime = tokio::runtime::Handle::try_current()
            .map_err(|_| VehicleError::Refused("no tokio runtime to run the request on".into()))?;
        let handle = self.handle.clone();
        let altitude = self.takeoff_altitude;
        runtime.spawn(async move {
            let result = match action {
                FlightAction::Start => handle.start(altitude).await,
                FlightAction::Hold => handle.hold().await,
                FlightAction::Land => handle.land().await,
                FlightAction::ReturnToLaunch => handle.return_to_launch().await,
            };
            match result {
                Ok(()) => tracing::info!(?action, "vehicle action done"),
                Err(cinedome_mav::VehicleError::Superseded) => {
                    tracing::debug!(?action, "vehicle action superseded by a newer one");
                }
                Err(e) => tracing::warn!(?action, error = %e, "vehicle action failed"),
            }
        });
        Ok(())
    }
}

impl Vehicle for MavlinkVehicle {
    fn position(&mut self) -> Option<Vec3> {
        self.refresh();
        let fresh = self.updated.is_some_and(|at| at.elapsed() <= self.position_timeout);
        let t = self.telemetry.borrow();
        if !fresh || t.link != LinkHealth::Connected {
            return None;
        }
        t.position_enu.map(Vec3::from).filter(|p| p.iter().all(|c| c.is_finite()))
    }

    fn send_velocity(&mut self, command: &VelocityCommand) -> Result<(), VehicleError> {
        let v = command.velocity;
        let yaw = command.yaw;
        if v.iter().all(|c| c.is_finite()) && yaw.is_finite() {
            self.handle.set_velocity([v.x, v.y, v.z], yaw, Instant::now());
            Ok(())
        } else {
            let keep_yaw = if yaw.is_finite() { yaw } else { 0.0 };
            self.handle.set_velocity([0.0; 3], keep_yaw, Instant::now());
            Err(VehicleError::Refused(format!("non-finite setpoint {v:?}, yaw {yaw}")))
        }
    }

    fn perform(&mut self, action: FlightAction) -> Result<(), VehicleError> {
        if self.telemetry.borrow().link != LinkHealth::Connected {
            return Err(VehicleError::Lost);
        }
        self.spawn_request(action)
    }

    fn health(&self) -> VehicleHealth {
        let t = self.telemetry.borrow();
        match (t.link, t.phase) {
            (LinkHealth::Connected, Phase::Offboard) => VehicleHealth::Ok,
            (LinkHealth::Connected, _) => VehicleHealth::NotReady,
            (LinkHealth::WaitingForHeartbeat | LinkHealth::Lost, _) => VehicleHealth::Lost,
        }
    }
}
