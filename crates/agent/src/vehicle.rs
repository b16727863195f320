//! The vehicle side of an agent: where the drone is, and velocity setpoints to it.
//!
//! The trait is deliberately small so that a MAVLink implementation (crates/mav) can sit
//! behind it: non-blocking calls that read the latest telemetry and hand the newest
//! setpoint to the link's own task.

use cinedome_coverage::geometry::Vec3;
use thiserror::Error;
use tokio::time::Instant;

/// A velocity setpoint. `velocity` in world ENU (m/s); `yaw` is the absolute heading in
/// ENU (radians from +x/east toward +y/north) that faces the subject. A MAVLink vehicle
/// converts both to NED (yaw_ned = π/2 − yaw_enu).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VelocityCommand {
    pub velocity: Vec3,
    pub yaw: f64,
}

impl VelocityCommand {
    /// Zero velocity at this heading.
    pub fn hold(yaw: f64) -> Self {
        VelocityCommand { velocity: Vec3::zeros(), yaw }
    }
}

/// A one-off request the autopilot executes itself, emitted once on a mode change.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FlightAction {
    /// Operator `start`: arm, take off to the dome, accept velocity setpoints
    /// (PX4 OFFBOARD / ArduPilot GUIDED).
    Start,
    /// Stop and hold position (velocity setpoints of zero keep coming).
    Hold,
    /// Land where you are.
    Land,
    /// Return to launch.
    ReturnToLaunch,
}

/// The vehicle link as the agent sees it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum VehicleHealth {
    /// Telemetry flowing, setpoints accepted.
    Ok,
    /// Connected but not ready for setpoints (not armed, wrong mode, landing).
    NotReady,
    /// No telemetry (heartbeat lost): the agent holds and reports it.
    Lost,
}

/// Why a vehicle refused a request.
#[derive(Debug, Error)]
pub enum VehicleError {
    #[error("vehicle link lost")]
    Lost,
    #[error("vehicle refused: {0}")]
    Refused(String),
}

/// One drone. Calls are non-blocking.
pub trait Vehicle: Send {
    /// Latest position in the world frame (ENU, m), or `None` until known.
    fn position(&mut self) -> Option<Vec3>;
    /// Hand the newest velocity setpoint to the vehicle.
    fn send_velocity(&mut self, command: &VelocityCommand) -> Result<(), VehicleError>;
    /// Execute a flight action (arm/take off, hold, land, return).
    fn perform(&mut self, action: FlightAction) -> Result<(), VehicleError>;
    /// Link health.
    fn health(&self) -> VehicleHealth;
}

/// A single integrator in memory: x' = v, with the last setpoint held. Landing descends
/// at `descent_speed` to z = 0; return flies to the launch point at `max_speed` and lands.
#[derive(Debug, Clone)]
pub struct KinematicVehicle {
    position: Vec3,
    launch: Vec3,
    velocity: Vec3,
    mode: KinematicMode,
    last: Instant,
    /// Speed of the vehicle's own landing and return legs (m/s).
    pub descent_speed: f64,
    pub max_speed: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum KinematicMode {
    Following,
    Landing,
    Returning,
}

impl KinematicVehicle {
    /// A vehicle at `position` (also its launch point), at rest.
    pub fn new(position: Vec3) -> Self {
        KinematicVehicle {
            position,
            launch: position,
            velocity: Vec3::zeros(),
            mode: KinematicMode::Following,
            last: Instant::now(),
            descent_speed: 1.0,
            max_speed: 3.0,
        }
    }

    /// Advance the integrator to now.
    fn advance(&mut self) {
        let now = Instant::now();
        let dt = now.saturating_duration_since(self.last).as_secs_f64();
        self.last = now;
        self.step(dt);
    }

    /// Advance by `dt` seconds (also used by tests with virtual time).
    pub fn step(&mut self, dt: f64) {
        match self.mode {
            KinematicMode::Following => self.position += self.velocity * dt,
            KinematicMode::Landing => {
                self.position.z = (self.position.z - self.descent_speed * dt).max(0.0);
            }
            KinematicMode::Returning => {
                let above = Vec3::new(self.launch.x, self.launch.y, self.position.z);
                let d = above - self.position;
                let reach = self.max_speed * dt;
                if d.norm() <= reach {
                    self.position = above;
                    self.mode = KinematicMode::Landing;
                } else {
                    self.position += d.normalize() * reach;
                }
            }
        }
    }
}

impl Vehicle for KinematicVehicle {
    fn position(&mut self) -> Option<Vec3> {
        self.advance();
        Some(self.position)
    }

    fn send_velocity(&mut self, command: &VelocityCommand) -> Result<(), VehicleError> {
        self.advance();
        if command.velocity.iter().all(|c| c.is_finite()) {
            self.velocity = command.velocity;
            Ok(())
        } else {
            self.velocity = Vec3::zeros();
            Err(VehicleError::Refused("non-finite velocity".into()))
        }
    }

    fn perform(&mut self, action: FlightAction) -> Result<(), VehicleError> {
        self.advance();
        self.velocity = Vec3::zeros();
        self.mode = match action {
            FlightAction::Start | FlightAction::Hold => KinematicMode::Following,
            FlightAction::Land => KinematicMode::Landing,
            FlightAction::ReturnToLaunch => KinematicMode::Returning,
        };
        Ok(())
    }

    fn health(&self) -> VehicleHealth {
        match self.mode {
            KinematicMode::Following => VehicleHealth::Ok,
            _ => VehicleHealth::NotReady,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn integrates_lands_and_returns() {
        let mut v = KinematicVehicle::new(Vec3::new(1.0, 0.0, 0.0));
        v.velocity = Vec3::new(0.0, 1.0, 2.0);
        v.step(2.0);
        assert!((v.position - Vec3::new(1.0, 2.0, 4.0)).norm() < 1e-12);
        v.mode = KinematicMode::Returning;
        for _ in 0..100 {
            v.step(0.1);
        }
        assert!((v.position - Vec3::new(1.0, 0.0, 0.0)).norm() < 1e-9, "{:?}", v.position);
        assert_eq!(v.mode, KinematicMode::Landing);
    }
}
