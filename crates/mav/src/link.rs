//! The vehicle link as a pure state machine: frames, requests and time go in, frames to
//! send and finished operations come out. No sockets, no clock: `now` is passed in, so the
//! whole connect → arm → take off → offboard → land sequence, the watchdog and heartbeat
//! loss are tested in microseconds (see `tests` below) and the async driver only moves
//! bytes and time (quinn-proto's shape: `handle_*`, `poll_*`, `poll_timeout`).
//!
//! The phase diagram is on [`Phase`]. Safety rules enforced here:
//! - setpoints go out only in the streaming phases, and always through [`filter`];
//! - the caller's command stream is watched: stale → zero velocity → configured action;
//! - no vehicle heartbeat for `heartbeat-timeout` → stop commanding (phase `Lost`) until
//!   the vehicle's heartbeat returns;
//! - frames from other systems, or other components of our system, never act on the link.

use crate::autopilot::FlightMode;
use crate::command::CommandTracker;
use crate::config::{FailsafeAction, VehicleConfig};
use crate::error::VehicleError;
use crate::filter::filter;
use crate::frames::{Enu, WorldAnchor, ned_from_enu, yaw_ned_from_enu};
use crate::telemetry::{Counters, LinkHealth, Phase, Telemetry};
use mavlink::MavHeader;
use mavlink::dialects::ardupilotmega::{
    COMMAND_LONG_DATA, HEARTBEAT_DATA, MavAutopilot, MavFrame, MavMessage, MavModeFlag, MavState,
    MavType, PositionTargetTypemask, SET_POSITION_TARGET_LOCAL_NED_DATA,
};
use std::collections::VecDeque;
use std::time::{Duration, Instant};
use tracing::{info, warn};

mod inbound;
mod sequence;
pub use inbound::Disposition;

/// SET_POSITION_TARGET_LOCAL_NED type_mask: use vx, vy, vz and yaw; ignore position,
/// acceleration and yaw rate (0x09C7 = bits 0,1,2,6,7,8,11).
pub const TYPE_MASK_VELOCITY_YAW: u16 = 0x09C7;

/// Identifies one caller request so its result can be routed back.
pub type OpId = u64;

/// A caller request.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Request {
    /// Arm, take off to `altitude_m` above home, enter OFFBOARD/GUIDED.
    Start {
        /// Target altitude above home, metres.
        altitude_m: f64,
    },
    /// Hold position (autopilot's hold mode).
    Hold,
    /// Land.
    Land,
    /// Return to launch.
    ReturnToLaunch,
}

/// Something the driver must hand back to a caller.
#[derive(Debug)]
pub enum LinkEvent {
    /// A request finished.
    Done {
        /// The request.
        id: OpId,
        /// Its result.
        result: Result<(), VehicleError>,
    },
}

/// The caller's latest velocity command.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VelocityCommand {
    /// World ENU velocity, m/s.
    pub velocity_enu: Enu,
    /// Absolute yaw, ENU convention, radians.
    pub yaw_enu_rad: f64,
    /// When the caller issued it.
    pub at: Instant,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum StartStep {
    SetGuided,
    Arm,
    Takeoff,
    Climb,
    Warmup,
    SetOffboard,
    ConfirmOffboard,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum OpKind {
    Start { altitude_m: f64, step: StartStep },
    SetMode { mode: FlightMode },
}

#[derive(Debug, Clone, Copy)]
struct Operation {
    /// `None` for the watchdog's own actions.
    id: Option<OpId>,
    /// Tag for command ACK routing (unique per operation).
    seq: u64,
    kind: OpKind,
    /// Deadline for the current step (climb, warm-up, confirmation).
    deadline: Option<Instant>,
}

/// The sans-I/O vehicle link.
#[derive(Debug)]
pub struct Link {
    cfg: VehicleConfig,
    anchor: WorldAnchor,
    boot: Instant,
    telemetry: Telemetry,
    counters: Counters,
    commands: CommandTracker<u64>,
    target_component: u8,
    op: Option<Operation>,
    op_seq: u64,
    last_command: Option<VelocityCommand>,
    next_heartbeat_at: Instant,
    next_setpoint_at: Option<Instant>,
    last_setpoint_at: Option<Instant>,
    offboard_since: Option<Instant>,
    stale: bool,
    outbox: VecDeque<MavMessage>,
    events: VecDeque<LinkEvent>,
}

impl Link {
    /// A link for a validated configuration, starting at `now`.
    pub fn new(cfg: VehicleConfig, now: Instant) -> Self {
        let anchor = cfg.world.anchor();
        let commands =
            CommandTracker::new(VehicleConfig::secs(cfg.command_timeout), cfg.command_retries);
        Link {
            cfg,
            anchor,
            boot: now,
            telemetry: Telemetry::default(),
            counters: Counters::default(),
            commands,
            target_component: 1,
            op: None,
            op_seq: 0,
            last_command: None,
            next_heartbeat_at: now,
            next_setpoint_at: None,
            last_setpoint_at: None,
            offboard_since: None,
            stale: false,
            outbox: VecDeque::new(),
            events: VecDeque::new(),
        }
    }

    /// The current snapshot.
    pub fn telemetry(&self) -> &Telemetry {
        &self.telemetry
    }

    /// Counters (decoder counters are merged in by the driver).
    pub fn counters(&self) -> Counters {
        let mut c = self.counters;
        c.command_resends = self.commands.resends;
        c
    }

    /// Our MAVLink header (sequence is filled by the driver).
    pub fn own_header(&self) -> MavHeader {
        MavHeader {
            system_id: u32::from(self.cfg.own_system_id),
            component_id: self.cfg.own_component_id,
            sequence: 0,
        }
    }

    /// The next frame to send.
    pub fn poll_transmit(&mut self) -> Option<MavMessage> {
        self.outbox.pop_front()
    }

    /// The next finished request.
    pub fn poll_event(&mut self) -> Option<LinkEvent> {
        self.events.pop_front()
    }

    /// When `handle_timeout` must next be called.
    pub fn poll_timeout(&self) -> Instant {
        let mut t = self.next_heartbeat_at;
        let mut consider = |c: Option<Instant>| {
            if let Some(c) = c {
                t = t.min(c);
            }
        };
        if self.telemetry.link == LinkHealth::Connected {
            consider(
                self.telemetry.last_heartbeat.map(|h| h + self.secs(self.cfg.heartbeat_timeout)),
            );
        }
        if self.streaming() {
            consider(self.next_setpoint_at);
        }
        consider(self.commands.poll_timeout());
        consider(self.op.and_then(|o| o.deadline));
        if self.telemetry.phase == Phase::Offboard
            && let Some(r) = self.watchdog_reference()
        {
            if !self.stale {
                consider(Some(r + self.secs(self.cfg.watchdog.stale_after)));
            }
            consider(Some(r + self.secs(self.cfg.watchdog.action_after)));
        }
        t
    }

    fn secs(&self, v: f64) -> Duration {
        VehicleConfig::secs(v)
    }

    fn streaming(&self) -> bool {
        matches!(
            self.telemetry.phase,
            Phase::EnteringOffboard | Phase::Offboard | Phase::LeavingOffboard
        )
    }

    fn set_phase(&mut self, phase: Phase, now: Instant) {
        if self.telemetry.phase == phase {
            return;
        }
        info!(system_id = ?self.telemetry.system_id, from = ?self.telemetry.phase, to = ?phase, "vehicle link phase");
        let was_streaming = self.streaming();
        self.telemetry.phase = phase;
        if phase == Phase::Offboard {
            self.offboard_since = Some(now);
            self.stale = false;
        }
        if self.streaming() && !was_streaming {
            self.next_setpoint_at = Some(now);
        }
        if !self.streaming() {
            self.next_setpoint_at = None;
        }
    }

    /// The caller's new velocity command (world ENU, absolute ENU yaw).
    pub fn set_velocity(&mut self, command: VelocityCommand, now: Instant) {
        self.last_command = Some(command);
        if self.telemetry.phase == Phase::Offboard {
            if self.stale
                && now.saturating_duration_since(command.at)
                    < self.secs(self.cfg.watchdog.stale_after)
            {
                info!(system_id = ?self.telemetry.system_id, "velocity commands resumed");
                self.stale = false;
            }
            // Forward at once (lower latency), at most every 10 ms.
            let earliest = self.last_setpoint_at.map(|t| t + Duration::from_millis(10));
            match earliest {
                Some(t) if now < t => {
                    self.next_setpoint_at = Some(self.next_setpoint_at.map_or(t, |n| n.min(t)));
                }
                _ => self.emit_setpoint(now),
            }
        }
    }

    /// A caller request. The result arrives later as [`LinkEvent::Done`] with `id`.
    pub fn handle_request(&mut self, id: OpId, request: Request, now: Instant) {
        if self.telemetry.link != LinkHealth::Connected {
            self.events.push_back(LinkEvent::Done { id, result: Err(VehicleError::NotConnected) });
            return;
        }
        match request {
            Request::Start { altitude_m } => {
                if !(altitude_m.is_finite() && altitude_m > 0.0) {
                    let msg = format!("take-off altitude {altitude_m} must be finite and > 0");
                    self.events.push_back(LinkEvent::Done {
                        id,
                        result: Err(VehicleError::InvalidArgument(msg)),
                    });
                    return;
                }
                self.supersede();
                let step = self.first_start_step(altitude_m);
                info!(system_id = ?self.telemetry.system_id, altitude_m, "start requested");
                self.begin(Some(id), OpKind::Start { altitude_m, step }, now);
            }
            Request::Hold => self.request_mode(Some(id), FlightMode::Hold, now),
            Request::Land => self.request_mode(Some(id), FlightMode::Land, now),
            Request::ReturnToLaunch => self.request_mode(Some(id), FlightMode::ReturnToLaunch, now),
        }
    }

    /// Time passed: heartbeats, setpoints, retries, deadlines, watchdog, heartbeat loss.
    pub fn handle_timeout(&mut self, now: Instant) {
        if now >= self.next_heartbeat_at {
            self.outbox.push_back(own_heartbeat());
            self.next_heartbeat_at = now + self.secs(self.cfg.heartbeat_interval);
        }
        if self.telemetry.link == LinkHealth::Connected {
            let timeout = self.secs(self.cfg.heartbeat_timeout);
            if self.telemetry.last_heartbeat.is_some_and(|h| now >= h + timeout) {
                self.on_link_lost(now);
            }
        }
        if let Some((seq, spec, outcome)) = self.commands.poll_expired(now) {
            self.on_command_done(seq, spec, outcome, now);
        }
        if let Some(Operation {
            kind: OpKind::Start { altitude_m, step }, deadline: Some(d), ..
        }) = self.op
            && now >= d
        {
            match step {
                StartStep::Warmup => self.goto_step(StartStep::SetOffboard, now),
                StartStep::Climb => {
                    self.finish(Err(VehicleError::TakeoffTimedOut { target_m: altitude_m }));
                    self.set_phase(Phase::Idle, now);
                }
                StartStep::ConfirmOffboard => {
                    self.finish(Err(VehicleError::ModeNotConfirmed { mode: "OFFBOARD".into() }));
                    self.set_phase(Phase::Idle, now);
                }
                _ => self.set_deadline(None),
            }
        }
        self.run_watchdog(now);
        if self.streaming() && self.next_setpoint_at.is_some_and(|t| now >= t) {
            self.emit_setpoint(now);
        }
        self.flush_commands(now);
    }

    fn watchdog_reference(&self) -> Option<Instant> {
        let since = self.offboard_since?;
        Some(self.last_command.map_or(since, |c| c.at.max(since)))
    }

    fn run_watchdog(&mut self, now: Instant) {
        if self.telemetry.phase != Phase::Offboard || self.op.is_some() {
            return;
        }
        let Some(reference) = self.watchdog_reference() else { return };
        let age = now.saturating_duration_since(reference);
        let w = self.cfg.watchdog;
        if age >= self.secs(w.stale_after) && !self.stale {
            self.stale = true;
            self.counters.watchdog_zero += 1;
            warn!(system_id = ?self.telemetry.system_id, age_s = age.as_secs_f64(), "velocity commands stale: streaming zero velocity");
            self.emit_setpoint(now);
        }
        if age >= self.secs(w.action_after) {
            self.counters.watchdog_actions += 1;
            let mode = match w.action {
                FailsafeAction::Hold => FlightMode::Hold,
                FailsafeAction::Land => FlightMode::Land,
                FailsafeAction::Return => FlightMode::ReturnToLaunch,
            };
            warn!(system_id = ?self.telemetry.system_id, action = ?w.action, "velocity commands stale too long: failsafe action");
            // Restart the watchdog period so that a refused action is retried later.
            self.offboard_since = Some(now);
            self.request_mode(None, mode, now);
        }
    }

    fn flush_commands(&mut self, now: Instant) {
        while let Some((spec, confirmation)) = self.commands.poll_transmit(now) {
            self.counters.commands_sent += 1;
            let p = spec.params;
            self.outbox.push_back(MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
                param1: p[0],
                param2: p[1],
                param3: p[2],
                param4: p[3],
                param5: p[4],
                param6: p[5],
                param7: p[6],
                command: spec.command,
                target_system: self.telemetry.system_id.unwrap_or(0),
                target_component: self.target_component,
                confirmation,
            }));
        }
    }

    fn emit_setpoint(&mut self, now: Instant) {
        let fresh = self.telemetry.phase == Phase::Offboard && !self.stale;
        let current_yaw = self.telemetry.attitude.map_or(f64::NAN, |a| a.yaw_enu_rad);
        let (velocity, yaw) = match self.last_command {
            Some(c) if fresh => (c.velocity_enu, c.yaw_enu_rad),
            Some(c) if c.yaw_enu_rad.is_finite() => ([0.0; 3], c.yaw_enu_rad),
            _ => ([0.0; 3], current_yaw),
        };
        let (safe, report) =
            filter(velocity, yaw, self.telemetry.position_enu, current_yaw, &self.cfg.limits);
        let c = &mut self.counters;
        c.setpoints_non_finite += u64::from(report.rejected_non_finite);
        c.yaw_non_finite += u64::from(report.yaw_replaced && fresh);
        c.speed_clamped += u64::from(report.speed_clamped);
        c.altitude_limited += u64::from(report.altitude_limited);
        c.fence_limited += u64::from(report.fence_limited);
        c.no_position += u64::from(report.no_position);
        c.setpoints_sent += 1;
        let v_ned = ned_from_enu(safe.velocity_enu);
        let time_boot_ms = now.saturating_duration_since(self.boot).as_millis() as u32;
        self.outbox.push_back(MavMessage::SET_POSITION_TARGET_LOCAL_NED(
            SET_POSITION_TARGET_LOCAL_NED_DATA {
                time_boot_ms,
                x: 0.0,
                y: 0.0,
                z: 0.0,
                vx: v_ned[0] as f32,
                vy: v_ned[1] as f32,
                vz: v_ned[2] as f32,
                afx: 0.0,
                afy: 0.0,
                afz: 0.0,
                yaw: yaw_ned_from_enu(safe.yaw_enu_rad) as f32,
                yaw_rate: 0.0,
                type_mask: PositionTargetTypemask::from_bits_truncate(TYPE_MASK_VELOCITY_YAW),
                target_system: self.telemetry.system_id.unwrap_or(0),
                target_component: self.target_component,
                coordinate_frame: MavFrame::MAV_FRAME_LOCAL_NED,
            },
        ));
        self.last_setpoint_at = Some(now);
        self.next_setpoint_at =
            Some(now + Duration::from_secs_f64(1.0 / self.cfg.setpoint_rate_hz));
    }

    fn on_link_lost(&mut self, now: Instant) {
        self.counters.link_losses += 1;
        warn!(system_id = ?self.telemetry.system_id, "vehicle heartbeat lost: stopped commanding");
        self.telemetry.link = LinkHealth::Lost;
        self.commands.clear();
        if let Some(op) = self.op.take()
            && let Some(id) = op.id
        {
            self.events.push_back(LinkEvent::Done { id, result: Err(VehicleError::LinkLost) });
        }
        self.set_phase(Phase::Lost, now);
    }
}

/// Our HEARTBEAT: an onboard controller, not a GCS (a GCS heartbeat would mask PX4's
/// GCS-link-loss failsafe).
pub fn own_heartbeat() -> MavMessage {
    MavMessage::HEARTBEAT(HEARTBEAT_DATA {
        custom_mode: 0,
        mavtype: MavType::MAV_TYPE_ONBOARD_CONTROLLER,
        autopilot: MavAutopilot::MAV_AUTOPILOT_INVALID,
        base_mode: MavModeFlag::empty(),
        system_status: MavState::MAV_STATE_ACTIVE,
        mavlink_version: 3,
    })
}

#[cfg(test)]
mod tests;
