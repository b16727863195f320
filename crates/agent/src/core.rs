//! The sans-I/O agent: events in, commands and states out, time passed in.
//!
//! ```text
//!            start                 land / target lost + hold time (action = land)
//!   Idle ──────────────▶ Active ───────────────────────────────────▶ Landing
//!    │                   │  ▲  │ hold / target lost                     ▲
//!    │ hold              │  │  ▼                                        │ land
//!    └──────────────────▶│  Hold ───────────────────────────────────────┘
//!                        │     return / target lost (action = return)
//!                        └────────────────────────────────────────────▶ Returning
//! ```
//! `start` leads to Active from every mode. A hold caused by a lost target ends by
//! itself when the target comes back; an operator hold lasts until `start`.
//!
//! All times are seconds on the fleet's shared clock (UNIX time in the driver); the core
//! never reads a clock. [`Agent::poll_timeout`] says when to call [`Agent::tick`] next.
//!
//! Each tick's command: the coverage law (eq 17, [`crate::control`]), then the minimum
//! separation from every heard agent and every ghost ([`crate::separation`]), then the
//! hard limits ([`crate::limits`]).

use cinedome_coverage::density::DensityField;
use cinedome_coverage::geometry::{Hemisphere, Vec3};
use cinedome_coverage::quadrature::QuadratureConfig;
use cinedome_wire::{
    AgentState, Bin, BinSelector, CommandAck, CommandKind, DensityUpdate, Health, InputHealth,
    Mode, SCHEMA_VERSION, SwarmCommand, Target, WireError, WireMessage, bin_of,
};
use thiserror::Error;

use crate::config::{AgentConfig, LostTargetAction};
use crate::control::{Steering, SteeringInput, steer};
use crate::counters::{Channel, Counters};
use crate::interest::Interest;
use crate::limits::{limit_velocity, yaw_toward};
use crate::neighbours::{Insert, NeighbourTable};
use crate::separation::Separation;
use crate::target::TargetTrack;
use crate::vehicle::{FlightAction, VehicleHealth, VelocityCommand};

/// An input the core refused (already counted).
#[derive(Debug, Clone, PartialEq, Error)]
#[error("{channel} input refused ({reason}): {detail}")]
pub struct Rejection {
    pub channel: Channel,
    pub reason: &'static str,
    pub detail: String,
}

/// The output of one control period.
#[derive(Debug, Clone, PartialEq)]
pub struct Tick {
    /// The setpoint for the vehicle: finite, within the limits; zero unless Active.
    pub command: VelocityCommand,
    /// The state to publish, on `state_bin`.
    pub state: AgentState,
    pub state_bin: Bin,
    /// A flight action to hand to the vehicle once (mode changed).
    pub action: Option<FlightAction>,
    /// The wanted subscriptions ([`Agent::interest`]) changed this tick.
    pub interest_changed: bool,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum HoldReason {
    Operator,
    /// Target lost at this time.
    TargetLost {
        since: f64,
    },
}

#[derive(Debug, Clone)]
struct DensityInUse {
    field: DensityField,
    epoch: f64,
    version: u64,
    received: bool,
}

/// One agent.
#[derive(Debug)]
pub struct Agent {
    id: u32,
    cfg: AgentConfig,
    quadrature: QuadratureConfig,
    mode: Mode,
    hold: Option<HoldReason>,
    neighbours: NeighbourTable,
    separation: Separation,
    target: TargetTrack,
    density: DensityInUse,
    own: Option<(Vec3, f64)>,
    vehicle: VehicleHealth,
    interest: Interest,
    counters: Counters,
    seq: u64,
    next_tick: f64,
    yaw: f64,
    pending_action: Option<FlightAction>,
    last: Option<Steering>,
}

impl Agent {
    /// A new agent; validates the configuration.
    pub fn new(id: u32, cfg: AgentConfig) -> Result<Self, crate::config::ConfigError> {
        cfg.validate()?;
        let quadrature = QuadratureConfig {
            rel_tol: cfg.quadrature.rel_tol,
            max_depth: cfg.quadrature.max_depth,
            ..QuadratureConfig::default()
        };
        let (mode, pending_action) = if cfg.auto_start {
            (Mode::Active, Some(FlightAction::Start))
        } else {
            (Mode::Idle, None)
        };
        Ok(Agent {
            id,
            cfg,
            quadrature,
            mode,
            hold: None,
            neighbours: NeighbourTable::default(),
            separation: Separation::new(id),
            target: TargetTrack::default(),
            density: DensityInUse {
                field: DensityField::uniform(),
                epoch: 0.0,
                version: 0,
                received: false,
            },
            own: None,
            vehicle: VehicleHealth::Ok,
            interest: Interest::default(),
            counters: Counters::default(),
            seq: 0,
            next_tick: f64::NEG_INFINITY,
            yaw: 0.0,
            pending_action,
            last: None,
        })
    }

    pub fn id(&self) -> u32 {
        self.id
    }

    pub fn mode(&self) -> Mode {
        self.mode
    }

    pub fn config(&self) -> &AgentConfig {
        &self.cfg
    }

    pub fn counters(&self) -> &Counters {
        &self.counters
    }

    /// Ids of every agent currently heard.
    pub fn heard(&self) -> Vec<u32> {
        self.neighbours.ids().collect()
    }

    /// Ids of the dropped agents whose last positions are still avoided (ghosts).
    pub fn ghosts(&self) -> Vec<u32> {
        self.separation.ghost_ids()
    }

    /// The bins whose states this agent wants.
    pub fn interest(&self) -> &[BinSelector] {
        self.interest.selectors()
    }

    /// Version of the density in use (0 = uniform default).
    pub fn density_version(&self) -> u64 {
        self.density.version
    }

    /// When to call [`Agent::tick`] next (−∞: now).
    pub fn poll_timeout(&self) -> f64 {
        self.next_tick
    }

    fn refuse(&mut self, channel: Channel, reason: &'static str, detail: String) -> Rejection {
        self.counters.reject(channel, reason);
        tracing::debug!(agent = self.id, %channel, reason, %detail, "input refused");
        Rejection { channel, reason, detail }
    }

    /// A payload on `channel` that did not decode (counted and logged).
    pub fn on_undecodable(&mut self, channel: Channel, error: &WireError) -> Rejection {
        self.refuse(channel, error.label(), error.to_string())
    }

    /// A neighbour's state.
    pub fn on_neighbour_state(&mut self, msg: AgentState, now: f64) -> Result<Insert, Rejection> {
        if let Err(e) = msg.validate() {
            return Err(self.refuse(Channel::State, e.label(), e.to_string()));
        }
        if msg.schema != SCHEMA_VERSION {
            return Err(self.refuse(Channel::State, "version", format!("schema {}", msg.schema)));
        }
        if msg.id == self.id {
            tracing::warn!(agent = self.id, "another agent publishes with our id");
            return Err(self.refuse(Channel::State, "own_id", "state with our own id".into()));
        }
        let id = msg.id;
        let outcome = self.neighbours.insert(msg, now);
        match outcome {
            Insert::Joined => {
                self.separation.heard(id);
                self.counters.joins += 1;
                tracing::info!(agent = self.id, neighbour = id, "agent joined");
            }
            Insert::Outdated => self.counters.outdated += 1,
            Insert::Updated => {}
        }
        Ok(outcome)
    }

    /// A neighbour's liveliness token went away: it is dropped from the cell at once.
    /// Its last position is avoided for `separation.ghost-hold` seconds.
    pub fn on_neighbour_left(&mut self, id: u32, now: f64) {
        if let Some(heard) = self.neighbours.remove(id) {
            self.counters.leaves += 1;
            tracing::info!(agent = self.id, neighbour = id, "agent left (liveliness)");
            self.separation.dropped(&heard, now, &self.cfg.separation, &mut self.counters);
        }
    }

    /// The subject's track. Returns whether it replaced the current one.
    pub fn on_target(&mut self, msg: Target, now: f64) -> Result<bool, Rejection> {
        if let Err(e) = msg.validate() {
            return Err(self.refuse(Channel::Target, e.label(), e.to_string()));
        }
        let kept = self.target.update(msg, now);
        if !kept {
            self.counters.outdated += 1;
        }
        Ok(kept)
    }

    /// A density. Returns whether it replaced the one in use (a greater version).
    pub fn on_density(&mut self, msg: DensityUpdate, _now: f64) -> Result<bool, Rejection> {
        if let Err(e) = msg.validate() {
            return Err(self.refuse(Channel::Density, e.label(), e.to_string()));
        }
        if self.density.received && msg.version <= self.density.version {
            if msg.version < self.density.version {
                self.counters.outdated += 1;
            }
            return Ok(false);
        }
        tracing::info!(
            agent = self.id,
            version = msg.version,
            hotspots = msg.field.hotspots.len(),
            "new density"
        );
        self.density = DensityInUse {
            field: msg.field,
            epoch: msg.epoch,
            version: msg.version,
            received: true,
        };
        Ok(true)
    }

    /// The vehicle's position (world ENU).
    pub fn on_own_position(&mut self, x: Vec3, now: f64) -> Result<(), Rejection> {
        if !x.iter().all(|c| c.is_finite()) {
            return Err(self.refuse(Channel::Position, "not_finite", format!("{x:?}")));
        }
        self.own = Some((x, now));
        Ok(())
    }

    /// The vehicle link's health, as the vehicle reports it.
    pub fn on_vehicle_health(&mut self, health: VehicleHealth) {
        if health != self.vehicle {
            tracing::info!(agent = self.id, ?health, "vehicle health changed");
        }
        self.vehicle = health;
    }

    fn enter(&mut self, mode: Mode, action: Option<FlightAction>) {
        if mode != self.mode {
            tracing::info!(agent = self.id, from = ?self.mode, to = ?mode, "mode change");
        }
        self.mode = mode;
        if action.is_some() {
            self.pending_action = action;
        }
    }

    /// A swarm command; returns the ack to publish when it is addressed to this agent.
    pub fn on_swarm_command(&mut self, cmd: SwarmCommand, now: f64) -> Option<CommandAck> {
        if let Err(e) = cmd.validate() {
            self.refuse(Channel::Command, e.label(), e.to_string());
            return None;
        }
        if cmd.target.is_some_and(|t| t != self.id) {
            return None;
        }
        let mut reason = None;
        match cmd.command {
            CommandKind::Start => {
                if self.own.is_none() {
                    reason = Some("no position from the vehicle yet".to_owned());
                } else {
                    self.hold = None;
                    self.enter(Mode::Active, Some(FlightAction::Start));
                }
            }
            CommandKind::Hold => {
                self.hold = Some(HoldReason::Operator);
                self.enter(Mode::Hold, Some(FlightAction::Hold));
            }
            CommandKind::Land => {
                self.hold = None;
                self.enter(Mode::Landing, Some(FlightAction::Land));
            }
            CommandKind::Return => {
                self.hold = None;
                self.enter(Mode::Returning, Some(FlightAction::ReturnToLaunch));
            }
        }
        Some(CommandAck {
            schema: SCHEMA_VERSION,
            id: self.id,
            seq: cmd.seq,
            command: cmd.command,
            accepted: reason.is_none(),
            mode: self.mode,
            reason,
            stamp: now,
        })
    }

    fn own_health(&self, now: f64) -> InputHealth {
        match self.own {
            None => InputHealth::None,
            Some(_) if self.vehicle == VehicleHealth::Lost => InputHealth::Stale,
            Some((_, at)) if now - at <= self.cfg.timeouts.position => InputHealth::Fresh,
            Some(_) => InputHealth::Stale,
        }
    }

    /// Lost-target hold, resume and the configured action.
    fn supervise_target(&mut self, now: f64) {
        let t = &self.cfg.timeouts;
        let health = self.target.health(now, t.target);
        let lost = match health {
            InputHealth::Stale => true,
            InputHealth::None => t.require_target,
            InputHealth::Fresh => false,
        };
        match (self.mode, self.hold, lost) {
            (Mode::Active, _, true) => {
                tracing::warn!(agent = self.id, ?health, "target lost: holding");
                self.hold = Some(HoldReason::TargetLost { since: now });
                self.enter(Mode::Hold, Some(FlightAction::Hold));
            }
            (Mode::Hold, Some(HoldReason::TargetLost { .. }), false) => {
                tracing::info!(agent = self.id, "target back: resuming");
                self.hold = None;
                self.enter(Mode::Active, Some(FlightAction::Start));
            }
            (Mode::Hold, Some(HoldReason::TargetLost { since }), true)
                if health == InputHealth::Stale && now - since >= t.target_hold =>
            {
                match t.target_lost_action {
                    LostTargetAction::Hold => {}
                    LostTargetAction::Land => {
                        self.hold = None;
                        self.enter(Mode::Landing, Some(FlightAction::Land));
                    }
                    LostTargetAction::Return => {
                        self.hold = None;
                        self.enter(Mode::Returning, Some(FlightAction::ReturnToLaunch));
                    }
                }
            }
            _ => {}
        }
    }

    /// The dome now: centre from the target (or the config), radius from the target or config.
    fn dome_now(&self, now: f64) -> (Hemisphere, Vec3) {
        let subject = self.target.at(now);
        let center = subject.map_or(Vec3::from(self.cfg.dome.center), |s| s.position);
        let radius = subject.and_then(|s| s.radius).unwrap_or(self.cfg.dome.radius);
        let feed_forward = subject.map_or(Vec3::zeros(), |s| s.velocity);
        let dome = Hemisphere { center, radius };
        (dome, feed_forward)
    }

    /// One control period.
    pub fn tick(&mut self, now: f64) -> Tick {
        let period = self.cfg.period();
        // An early tick (new density, command) keeps the schedule; a late one restarts it.
        self.next_tick = if !self.next_tick.is_finite() || now >= self.next_tick + period {
            now + period
        } else if now >= self.next_tick {
            self.next_tick + period
        } else {
            self.next_tick
        };
        for heard in self.neighbours.expire(now, self.cfg.timeouts.neighbour) {
            self.counters.leaves += 1;
            tracing::info!(agent = self.id, neighbour = heard.state.id, "agent dropped (timeout)");
            self.separation.dropped(&heard, now, &self.cfg.separation, &mut self.counters);
        }
        self.separation.forget(now, &self.cfg.separation, &mut self.counters);
        self.supervise_target(now);
        let (dome, feed_forward) = self.dome_now(now);
        let own_health = self.own_health(now);
        let radius = dome.radius + self.cfg.dome.radius_offset;
        let steering = match self.own {
            Some((x, _)) if dome.validate().is_ok() => {
                let neighbours = &self.neighbours;
                let tracking = |j: u32| neighbours.get(j).map(|h| h.state.tracking);
                let candidates = neighbours.positions();
                let input = SteeringInput {
                    dome: &dome,
                    id: self.id,
                    position: x,
                    candidates: &candidates,
                    neighbour_tracking: &tracking,
                    density: &self.density.field,
                    t: now - self.density.epoch,
                    law: self.cfg.law,
                    kappa: self.cfg.gains.kappa,
                    kappa_n: self.cfg.gains.kappa_n,
                    radius,
                    feed_forward,
                    max_speed: self.cfg.limits.max_speed,
                    quadrature: &self.quadrature,
                };
                match steer(&input) {
                    Ok(s) => Some(s),
                    Err(e) => {
                        self.counters.control_failures += 1;
                        tracing::warn!(agent = self.id, error = %e, "own cell not computable: holding");
                        None
                    }
                }
            }
            _ => None,
        };
        let position = self.own.map_or(dome.center, |(x, _)| x);
        let wanted = if self.mode == Mode::Active && own_health == InputHealth::Fresh {
            let coverage = steering.as_ref().map_or(Vec3::zeros(), |s| s.velocity);
            // Separation has priority over coverage; the hard limits come last.
            self.separation.command(
                &position,
                coverage,
                &self.neighbours,
                now,
                &self.cfg,
                &mut self.counters,
            )
        } else {
            self.separation.idle();
            Vec3::zeros()
        };
        let velocity = limit_velocity(wanted, &position, &self.cfg.limits);
        self.yaw = yaw_toward(&position, &dome.center, self.yaw);
        let interest_changed = match &steering {
            Some(s) => {
                // Two agents closing at full speed during one period.
                let drift = 2.0 * self.cfg.limits.max_speed * period / radius;
                let needed = 2.0 * s.security_angle + self.cfg.exchange.cap_margin + drift;
                let unit = (s.projection - dome.center) / dome.radius;
                self.interest.update(&unit, needed, self.cfg.exchange.shrink_ratio)
            }
            None => self.interest.reset(),
        };
        let projection = dome.project(&position).unwrap_or(position);
        let state = AgentState {
            schema: SCHEMA_VERSION,
            id: self.id,
            seq: self.seq,
            stamp: now,
            mode: self.mode,
            health: Health {
                vehicle: own_health,
                target: self.target.health(now, self.cfg.timeouts.target),
                density: if self.density.received { InputHealth::Fresh } else { InputHealth::None },
                rejected: self.counters.rejected_total(),
            },
            position,
            velocity,
            projection: steering.as_ref().map_or(projection, |s| s.projection),
            centroid: steering.as_ref().map_or(projection, |s| s.centroid),
            dc_dt: steering.as_ref().map_or(Vec3::zeros(), |s| s.dc_dt),
            tracking: steering.as_ref().map_or(Vec3::zeros(), |s| s.tracking),
            radius,
            mass: steering.as_ref().map_or(0.0, |s| s.mass),
            degenerate: steering.as_ref().is_some_and(|s| s.degenerate),
            neighbours: steering.as_ref().map_or_else(Vec::new, |s| s.neighbours.clone()),
            density_version: self.density.version,
        };
        self.seq += 1;
        self.last = steering;
        Tick {
            command: VelocityCommand { velocity, yaw: self.yaw },
            state_bin: bin_of(&(position - dome.center)),
            state,
            action: self.pending_action.take(),
            interest_changed,
        }
    }
}

#[cfg(test)]
#[path = "core_tests.rs"]
mod tests;

#[cfg(test)]
#[path = "core_separation_tests.rs"]
mod separation_tests;
