//! The demo's settings and the agent, link and vehicle configurations derived from them.

use std::path::PathBuf;

use cinedome_agent::AgentLaw;
use cinedome_agent::config::{AgentConfig, ZenohConfig};
use cinedome_coverage::geometry::Vec3;
use cinedome_mav::frames::Geodetic;
use cinedome_mav::{FailsafeAction, Limits, VehicleConfig, WatchdogConfig, WorldConfig};
use cinedome_sitl::{Rates, SimConfig};

use crate::{DemoError, Result};

/// What to run.
#[derive(Debug, Clone, PartialEq)]
pub struct DemoConfig {
    /// Number of vehicles and agents (2..=32).
    pub n: usize,
    /// Scripted time after `swarm start` (s, ≥ 15).
    pub duration: f64,
    /// Output directory (created).
    pub out: PathBuf,
    /// Swarm name (the `<swarm>` key chunk).
    pub swarm: String,
    /// Control law of every agent.
    pub law: AgentLaw,
    /// Agent control rate (Hz).
    pub rate_hz: f64,
    /// Dome radius r (m).
    pub radius: f64,
    /// The subject walks a circle of this radius (m) ...
    pub subject_radius: f64,
    /// ... in this many seconds.
    pub subject_period: f64,
    /// Vehicles start on a ring of this radius around the subject's first position (m).
    pub spawn_radius: f64,
    /// Take-off altitude of `swarm start` (m above home).
    pub takeoff_altitude: f64,
    /// Which agent drops out and comes back.
    pub dropout_agent: u32,
    /// Recorder sampling period (s).
    pub sample_period: f64,
    /// Write figures (SVG + PNG).
    pub plots: bool,
}

impl Default for DemoConfig {
    fn default() -> Self {
        DemoConfig {
            n: 6,
            duration: 75.0,
            out: PathBuf::from("out/demo"),
            swarm: "demo".into(),
            law: AgentLaw::TvdD1Tangent,
            rate_hz: 20.0,
            radius: 8.0,
            subject_radius: 3.0,
            subject_period: 90.0,
            spawn_radius: 5.0,
            takeoff_altitude: 3.0,
            dropout_agent: 1,
            sample_period: 0.2,
            plots: true,
        }
    }
}

fn invalid(field: &'static str, reason: impl Into<String>) -> DemoError {
    DemoError::Invalid { field, reason: reason.into() }
}

fn positive(field: &'static str, v: f64) -> Result<()> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(invalid(field, format!("must be > 0, got {v}")))
    }
}

impl DemoConfig {
    /// Check every setting; the error names it.
    pub fn validate(&self) -> Result<()> {
        if !(2..=32).contains(&self.n) {
            return Err(invalid("n", format!("must be in 2..=32, got {}", self.n)));
        }
        if !(self.duration.is_finite() && self.duration >= 15.0) {
            return Err(invalid("duration", format!("must be ≥ 15 s, got {}", self.duration)));
        }
        for (field, v) in [
            ("rate-hz", self.rate_hz),
            ("radius", self.radius),
            ("subject-radius", self.subject_radius),
            ("subject-period", self.subject_period),
            ("spawn-radius", self.spawn_radius),
            ("takeoff-altitude", self.takeoff_altitude),
            ("sample-period", self.sample_period),
        ] {
            positive(field, v)?;
        }
        if self.spawn_radius >= self.radius {
            return Err(invalid("spawn-radius", "must be inside the dome radius"));
        }
        if self.dropout_agent as usize >= self.n {
            return Err(invalid("dropout-agent", format!("must be < n = {}", self.n)));
        }
        cinedome_wire::Keys::new(&self.swarm).map_err(|e| invalid("swarm", e.to_string()))?;
        Ok(())
    }

    /// The subject's circle: centred so that it starts at the world origin.
    pub fn subject_center(&self) -> Vec3 {
        Vec3::new(-self.subject_radius, 0.0, 0.0)
    }

    /// Spawn point of vehicle `i` (world ENU): a ring around the origin, 30° offset so
    /// that no vehicle starts on the subject's path.
    pub fn spawn(&self, i: usize) -> Vec3 {
        let a = std::f64::consts::TAU * i as f64 / self.n as f64 + 0.5;
        Vec3::new(self.spawn_radius * a.cos(), self.spawn_radius * a.sin(), 0.0)
    }

    /// The agent's configuration: a loopback peer connecting to `hub`.
    pub fn agent(&self, hub: &str) -> Result<AgentConfig> {
        let mut cfg = AgentConfig {
            swarm: self.swarm.clone(),
            law: self.law,
            rate_hz: self.rate_hz,
            auto_start: false,
            zenoh: ZenohConfig {
                mode: "peer".into(),
                listen: vec!["tcp/127.0.0.1:0".into()],
                connect: vec![hub.to_owned()],
                multicast_scouting: false,
                lease_ms: 1000,
            },
            ..AgentConfig::default()
        };
        cfg.dome.radius = self.radius;
        cfg.dome.center = [0.0; 3];
        cfg.limits.max_speed = 3.0;
        cfg.limits.max_vertical_speed = 2.0;
        cfg.limits.min_altitude = 1.5;
        cfg.timeouts.neighbour = 1.0;
        cfg.validate()?;
        Ok(cfg)
    }

    /// Vehicle `i`'s link: an ephemeral loopback port, world = spawn offset, and a
    /// watchdog that lands the vehicle when its agent stops commanding.
    pub fn link(&self, i: usize) -> VehicleConfig {
        let s = self.spawn(i);
        VehicleConfig {
            connection: "udpin:127.0.0.1:0".into(),
            system_id: Some(system_id(i)),
            heartbeat_interval: 0.5,
            heartbeat_timeout: 3.0,
            command_timeout: 0.5,
            offboard_warmup: 0.5,
            takeoff_timeout: 20.0,
            world: WorldConfig::OffsetEnu([s.x, s.y, s.z]),
            limits: Limits { max_speed: 4.0, min_altitude: 1.2, ..Limits::default() },
            // A dead agent's drone is an obstacle the others do not see: land it soon.
            watchdog: WatchdogConfig {
                stale_after: 0.3,
                action_after: 0.6,
                action: FailsafeAction::Land,
            },
            ..VehicleConfig::default()
        }
    }

    /// Simulated vehicle `i`: PX4-like, homed at its spawn point.
    pub fn vehicle(&self, i: usize) -> SimConfig {
        SimConfig {
            system_id: system_id(i),
            home: origin().offset_by_enu({
                let s = self.spawn(i);
                [s.x, s.y, s.z]
            }),
            takeoff_speed: 2.5,
            land_speed: 2.5,
            disarm_after_land: 1.0,
            rates: Rates { heartbeat: 2.0, ..Rates::default() },
            ..SimConfig::default()
        }
    }
}

/// MAVLink system id of vehicle `i`.
pub fn system_id(i: usize) -> u8 {
    u8::try_from(i + 1).unwrap_or(u8::MAX - 1)
}

/// The world frame's geodetic origin (PX4 SITL's default home).
pub fn origin() -> Geodetic {
    Geodetic { lat_deg: 47.397742, lon_deg: 8.545594, alt_m: 488.0 }
}
