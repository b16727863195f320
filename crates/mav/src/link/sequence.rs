//! The start sequence and mode-change operations: which command each step sends and what
//! an ACK, a refusal or a timeout leads to (the arrows of the diagram on [`Phase`]).

use super::{Link, LinkEvent, OpId, OpKind, Operation, StartStep};
use crate::autopilot::{Autopilot, FlightMode};
use crate::command::{CommandOutcome, CommandSpec};
use crate::error::VehicleError;
use crate::telemetry::Phase;
use mavlink::dialects::ardupilotmega::{MavCmd, MavModeFlag};
use std::time::Instant;
use tracing::{info, warn};

impl Link {
    pub(super) fn airborne_at(&self, altitude_m: f64) -> bool {
        self.telemetry.armed
            && self
                .telemetry
                .altitude_above_home_m
                .is_some_and(|a| a >= self.cfg.takeoff_done_fraction * altitude_m)
    }

    pub(super) fn first_start_step(&self, altitude_m: f64) -> StartStep {
        let in_guided = self.telemetry.mode == Some(FlightMode::Offboard);
        match self.telemetry.autopilot {
            Some(Autopilot::ArduPilot) if !in_guided => StartStep::SetGuided,
            _ if !self.telemetry.armed => StartStep::Arm,
            _ if !self.airborne_at(altitude_m) => StartStep::Takeoff,
            _ => StartStep::Warmup,
        }
    }

    pub(super) fn request_mode(&mut self, id: Option<OpId>, mode: FlightMode, now: Instant) {
        self.supersede();
        info!(system_id = ?self.telemetry.system_id, ?mode, watchdog = id.is_none(), "mode change requested");
        if self.streaming() {
            self.set_phase(Phase::LeavingOffboard, now);
        }
        self.begin(id, OpKind::SetMode { mode }, now);
    }

    /// Fail the running operation because a newer one replaces it.
    pub(super) fn supersede(&mut self) {
        self.commands.clear();
        if let Some(op) = self.op.take()
            && let Some(id) = op.id
        {
            self.events.push_back(LinkEvent::Done { id, result: Err(VehicleError::Superseded) });
        }
    }

    pub(super) fn finish(&mut self, result: Result<(), VehicleError>) {
        if let Some(op) = self.op.take() {
            if let Err(e) = &result {
                warn!(system_id = ?self.telemetry.system_id, error = %e, "vehicle operation failed");
            }
            if let Some(id) = op.id {
                self.events.push_back(LinkEvent::Done { id, result });
            }
        }
    }

    pub(super) fn begin(&mut self, id: Option<OpId>, kind: OpKind, now: Instant) {
        self.op_seq += 1;
        self.op = Some(Operation { id, seq: self.op_seq, kind, deadline: None });
        self.enter_step(now);
    }

    pub(super) fn submit(&mut self, command: MavCmd, params: [f32; 7]) {
        if let Some(op) = self.op {
            self.commands.submit(op.seq, CommandSpec { command, params });
        }
    }

    pub(super) fn set_mode_command(&mut self, mode: FlightMode) -> bool {
        let Some(ap) = self.telemetry.autopilot else { return false };
        let Some((p2, p3)) = ap.set_mode_params(mode) else { return false };
        let custom = MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED.bits();
        self.submit(MavCmd::MAV_CMD_DO_SET_MODE, [f32::from(custom), p2, p3, 0.0, 0.0, 0.0, 0.0]);
        true
    }

    /// Issue what the current step needs.
    pub(super) fn enter_step(&mut self, now: Instant) {
        let Some(op) = self.op else { return };
        match op.kind {
            OpKind::SetMode { mode } => {
                if !self.set_mode_command(mode) {
                    self.finish(Err(VehicleError::InvalidArgument(format!(
                        "mode {mode} not supported"
                    ))));
                }
            }
            OpKind::Start { altitude_m, step } => match step {
                StartStep::SetGuided => {
                    self.set_phase(Phase::Arming, now);
                    self.set_mode_command(FlightMode::Offboard);
                }
                StartStep::Arm => {
                    self.set_phase(Phase::Arming, now);
                    self.submit(
                        MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
                        [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
                    );
                }
                StartStep::Takeoff => {
                    self.set_phase(Phase::TakingOff, now);
                    let nan = f32::NAN;
                    // PX4 wants AMSL in param7, ArduPilot the height above home.
                    let target = match self.telemetry.autopilot {
                        Some(Autopilot::ArduPilot) => altitude_m as f32,
                        _ => {
                            match (self.telemetry.geodetic, self.telemetry.altitude_above_home_m) {
                                (Some(g), Some(rel)) => (g.alt_m - rel + altitude_m) as f32,
                                _ => nan,
                            }
                        }
                    };
                    self.submit(
                        MavCmd::MAV_CMD_NAV_TAKEOFF,
                        [0.0, 0.0, 0.0, nan, nan, nan, target],
                    );
                }
                StartStep::Climb => {
                    self.set_phase(Phase::TakingOff, now);
                    self.set_deadline(Some(now + self.secs(self.cfg.takeoff_timeout)));
                    self.check_climb(now);
                }
                StartStep::Warmup => {
                    self.set_phase(Phase::EnteringOffboard, now);
                    self.set_deadline(Some(now + self.secs(self.cfg.offboard_warmup)));
                }
                StartStep::SetOffboard => {
                    self.set_mode_command(FlightMode::Offboard);
                }
                StartStep::ConfirmOffboard => {
                    self.set_deadline(Some(now + self.secs(self.cfg.heartbeat_timeout)));
                    if self.telemetry.mode == Some(FlightMode::Offboard) {
                        self.offboard_confirmed(now);
                    }
                }
            },
        }
    }

    pub(super) fn set_deadline(&mut self, deadline: Option<Instant>) {
        if let Some(op) = self.op.as_mut() {
            op.deadline = deadline;
        }
    }

    pub(super) fn goto_step(&mut self, step: StartStep, now: Instant) {
        if let Some(Operation { kind: OpKind::Start { step: s, .. }, deadline, .. }) =
            self.op.as_mut()
        {
            *s = step;
            *deadline = None;
        }
        self.enter_step(now);
    }

    pub(super) fn offboard_confirmed(&mut self, now: Instant) {
        self.set_phase(Phase::Offboard, now);
        self.finish(Ok(()));
    }

    pub(super) fn check_climb(&mut self, now: Instant) {
        if let Some(Operation {
            kind: OpKind::Start { altitude_m, step: StartStep::Climb }, ..
        }) = self.op
            && self.airborne_at(altitude_m)
        {
            info!(system_id = ?self.telemetry.system_id, altitude_m, "take-off altitude reached");
            match self.telemetry.autopilot {
                // ArduPilot is already in GUIDED: our setpoints fly it from here.
                Some(Autopilot::ArduPilot) => self.offboard_confirmed(now),
                _ => self.goto_step(StartStep::Warmup, now),
            }
        }
    }

    /// A command finished (ACK, rejection or timeout).
    pub(super) fn on_command_done(
        &mut self,
        seq: u64,
        spec: CommandSpec,
        outcome: CommandOutcome,
        now: Instant,
    ) {
        let Some(op) = self.op else { return };
        if op.seq != seq {
            return;
        }
        let name = format!("{:?}", spec.command);
        if outcome != CommandOutcome::Accepted {
            self.counters.command_failures += 1;
            let err = match outcome {
                CommandOutcome::Rejected(r) => {
                    VehicleError::CommandRejected { command: name, result: format!("{r:?}") }
                }
                _ => VehicleError::CommandTimedOut { command: name },
            };
            let phase = self.telemetry.phase;
            self.finish(Err(err));
            match phase {
                // A refused hold/land while streaming: keep streaming (zero if stale) and
                // let the watchdog try again after a full action period.
                Phase::LeavingOffboard => {
                    self.set_phase(Phase::Offboard, now);
                }
                Phase::Offboard => {}
                _ => self.set_phase(Phase::Idle, now),
            }
            return;
        }
        match op.kind {
            OpKind::SetMode { mode } => {
                info!(system_id = ?self.telemetry.system_id, ?mode, "mode change accepted");
                self.set_phase(Phase::Idle, now);
                self.finish(Ok(()));
            }
            OpKind::Start { altitude_m, step } => {
                let next = match step {
                    StartStep::SetGuided if !self.telemetry.armed => StartStep::Arm,
                    StartStep::SetGuided | StartStep::Arm if !self.airborne_at(altitude_m) => {
                        StartStep::Takeoff
                    }
                    StartStep::SetGuided | StartStep::Arm => StartStep::Climb,
                    StartStep::Takeoff => StartStep::Climb,
                    StartStep::SetOffboard => StartStep::ConfirmOffboard,
                    other => other,
                };
                self.goto_step(next, now);
            }
        }
    }
}
