//! A PX4-like multicopter: commander (arming, modes, failsafes) over the point-mass
//! physics, as a pure function of the MAVLink it receives and the time passed in.
//!
//! What it copies from PX4, because the agent relies on it:
//! - HEARTBEAT with MAV_AUTOPILOT_PX4 and PX4's `custom_mode = sub << 24 | main << 16`;
//! - COMMAND_LONG answered with COMMAND_ACK: ARM_DISARM, NAV_TAKEOFF, NAV_LAND,
//!   NAV_RETURN_TO_LAUNCH, DO_SET_MODE; unknown commands get UNSUPPORTED;
//! - OFFBOARD is refused (TEMPORARILY_REJECTED) unless setpoints arrive at > 2 Hz;
//! - offboard loss: no setpoint for COM_OF_LOSS_T → hold / land / return;
//! - AUTO.TAKEOFF climbs to the NAV_TAKEOFF AMSL altitude (or MIS_TAKEOFF_ALT) then
//!   switches to AUTO.LOITER; AUTO.LAND lands and disarms after COM_DISARM_LAND;
//!   AUTO.RTL climbs to RTL_RETURN_ALT, flies home, lands.

use crate::config::{OffboardLossAction, SimConfig};
use crate::physics::{Body, velocity_toward};
use cinedome_mav::autopilot::{px4_auto, px4_custom_mode, px4_main, px4_mode_name, px4_split};
use cinedome_mav::mavlink::MavHeader;
use cinedome_mav::mavlink::dialects::ardupilotmega::{
    COMMAND_ACK_DATA, COMMAND_LONG_DATA, MavCmd, MavFrame, MavMessage, MavResult,
    SET_POSITION_TARGET_LOCAL_NED_DATA,
};
use std::collections::VecDeque;
use std::time::Duration;
use tracing::{info, warn};

mod telemetry;

/// Largest physics sub-step, s.
const MAX_DT: f64 = 0.01;

/// Counters of what the vehicle ignored.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct SimCounters {
    /// Messages addressed to another system or component.
    pub other_target: u64,
    /// Setpoints refused (NaN in a used field, unsupported frame or mask).
    pub rejected_setpoints: u64,
    /// Setpoints accepted.
    pub setpoints: u64,
    /// Commands answered.
    pub commands: u64,
    /// Offboard-loss failsafes.
    pub offboard_losses: u64,
}

/// A snapshot of the simulated vehicle, for tests and logs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimState {
    /// Sim time since boot.
    pub time: Duration,
    /// Armed.
    pub armed: bool,
    /// PX4 custom_mode word.
    pub custom_mode: u32,
    /// Kinematics.
    pub body: Body,
    /// Counters.
    pub counters: SimCounters,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Target {
    Velocity(cinedome_mav::Ned),
    Position(cinedome_mav::Ned),
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Setpoint {
    target: Target,
    yaw_ned: f64,
    at: Duration,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum RtlStage {
    Climb,
    Return,
    Descend,
}

/// The simulated PX4 vehicle.
#[derive(Debug)]
pub struct Px4Sim {
    cfg: SimConfig,
    body: Body,
    armed: bool,
    custom_mode: u32,
    now: Duration,
    setpoint: Option<Setpoint>,
    recent_setpoints: VecDeque<Duration>,
    hold_ned: cinedome_mav::Ned,
    takeoff_altitude: f64,
    rtl_stage: RtlStage,
    armed_at: Duration,
    airborne_since_arm: bool,
    landed_since: Option<Duration>,
    used_mah: f64,
    counters: SimCounters,
    next_due: [Duration; 5],
}

impl Px4Sim {
    /// A vehicle on the ground at its home, disarmed, in AUTO.LOITER (Hold).
    pub fn new(cfg: SimConfig) -> Self {
        Px4Sim {
            body: Body::default(),
            armed: false,
            custom_mode: px4_custom_mode(px4_main::AUTO, px4_auto::LOITER),
            now: Duration::ZERO,
            setpoint: None,
            recent_setpoints: VecDeque::new(),
            hold_ned: [0.0; 3],
            takeoff_altitude: cfg.default_takeoff_altitude,
            rtl_stage: RtlStage::Climb,
            armed_at: Duration::ZERO,
            airborne_since_arm: false,
            landed_since: None,
            used_mah: 0.0,
            counters: SimCounters::default(),
            next_due: [Duration::ZERO; 5],
            cfg,
        }
    }

    /// The configuration.
    pub fn config(&self) -> &SimConfig {
        &self.cfg
    }

    /// A snapshot.
    pub fn state(&self) -> SimState {
        SimState {
            time: self.now,
            armed: self.armed,
            custom_mode: self.custom_mode,
            body: self.body,
            counters: self.counters,
        }
    }

    /// Our MAVLink header (autopilot component 1).
    pub fn header(&self) -> MavHeader {
        MavHeader { system_id: u32::from(self.cfg.system_id), component_id: 1, sequence: 0 }
    }

    fn set_mode(&mut self, main: u8, sub: u8, why: &str) {
        let new = px4_custom_mode(main, sub);
        if new == self.custom_mode {
            return;
        }
        info!(
            system_id = self.cfg.system_id,
            from = %px4_mode_name(self.custom_mode),
            to = %px4_mode_name(new),
            why,
            "sim vehicle mode change"
        );
        self.custom_mode = new;
        self.hold_ned = self.body.position_ned;
        if (main, sub) == (px4_main::AUTO, px4_auto::RTL) {
            self.rtl_stage = RtlStage::Climb;
        }
    }

    fn mode(&self) -> (u8, u8) {
        let (main, sub) = px4_split(self.custom_mode);
        if main == px4_main::AUTO { (main, sub) } else { (main, 0) }
    }

    /// Setpoints at > 2 Hz and the last one within COM_OF_LOSS_T.
    fn offboard_signal_ok(&self) -> bool {
        let fresh = self.setpoint.is_some_and(|s| {
            self.now.saturating_sub(s.at).as_secs_f64() <= self.cfg.offboard_loss_timeout
        });
        let window = Duration::from_secs(1);
        let in_window =
            self.recent_setpoints.iter().filter(|&&t| self.now.saturating_sub(t) <= window).count();
        fresh && in_window > 2
    }

    /// One incoming message at time `t`; returns the replies (COMMAND_ACKs).
    pub fn handle(
        &mut self,
        t: Duration,
        header: &MavHeader,
        message: &MavMessage,
    ) -> Vec<MavMessage> {
        self.step(t);
        let _ = header;
        match message {
            MavMessage::COMMAND_LONG(cmd) => {
                let ours = (cmd.target_system == self.cfg.system_id || cmd.target_system == 0)
                    && (cmd.target_component == 1 || cmd.target_component == 0);
                if !ours {
                    self.counters.other_target += 1;
                    return Vec::new();
                }
                self.counters.commands += 1;
                let result = self.command(cmd);
                vec![MavMessage::COMMAND_ACK(COMMAND_ACK_DATA { command: cmd.command, result })]
            }
            MavMessage::SET_POSITION_TARGET_LOCAL_NED(sp) => {
                if sp.target_system != self.cfg.system_id {
                    self.counters.other_target += 1;
                } else {
                    self.on_setpoint(sp);
                }
                Vec::new()
            }
            _ => Vec::new(),
        }
    }

    fn on_setpoint(&mut self, sp: &SET_POSITION_TARGET_LOCAL_NED_DATA) {
        let mask = sp.type_mask.bits();
        let position_used = mask & 0x0007 == 0;
        let velocity_used = mask & 0x0038 == 0;
        let yaw_used = mask & 0x0400 == 0;
        let f = |v: f32| f64::from(v);
        let target = if velocity_used {
            Some(Target::Velocity([f(sp.vx), f(sp.vy), f(sp.vz)]))
        } else if position_used {
            Some(Target::Position([f(sp.x), f(sp.y), f(sp.z)]))
        } else {
            None
        };
        let finite = match target {
            Some(Target::Velocity(v) | Target::Position(v)) => v.iter().all(|c| c.is_finite()),
            None => false,
        };
        let yaw = if yaw_used { f(sp.yaw) } else { f64::NAN };
        match (sp.coordinate_frame, target) {
            (MavFrame::MAV_FRAME_LOCAL_NED, Some(target))
                if finite && (!yaw_used || yaw.is_finite()) =>
            {
                self.counters.setpoints += 1;
                let yaw_ned = if yaw_used { yaw } else { self.body.yaw_ned_rad };
                self.setpoint = Some(Setpoint { target, yaw_ned, at: self.now });
                self.recent_setpoints.push_back(self.now);
                while self.recent_setpoints.len() > 64 {
                    self.recent_setpoints.pop_front();
                }
            }
            _ => self.counters.rejected_setpoints += 1,
        }
    }

    fn command(&mut self, cmd: &COMMAND_LONG_DATA) -> MavResult {
        use MavResult::*;
        match cmd.command {
            MavCmd::MAV_CMD_COMPONENT_ARM_DISARM => {
                if cmd.param1 > 0.5 {
                    if !self.armed {
                        self.armed = true;
                        self.armed_at = self.now;
                        self.airborne_since_arm = false;
                        self.landed_since = None;
                        self.hold_ned = self.body.position_ned;
                        info!(system_id = self.cfg.system_id, "sim vehicle armed");
                    }
                    MAV_RESULT_ACCEPTED
                } else if self.body.on_ground() || (cmd.param2 - 21196.0).abs() < 0.5 {
                    self.disarm("commanded");
                    MAV_RESULT_ACCEPTED
                } else {
                    MAV_RESULT_DENIED
                }
            }
            MavCmd::MAV_CMD_NAV_TAKEOFF => {
                if !self.armed {
                    return MAV_RESULT_DENIED;
                }
                let home_amsl = self.cfg.home.alt_m;
                self.takeoff_altitude = if cmd.param7.is_finite() {
                    (f64::from(cmd.param7) - home_amsl).max(0.5)
                } else {
                    self.cfg.default_takeoff_altitude
                };
                self.set_mode(px4_main::AUTO, px4_auto::TAKEOFF, "NAV_TAKEOFF");
                MAV_RESULT_ACCEPTED
            }
            MavCmd::MAV_CMD_NAV_LAND => {
                self.set_mode(px4_main::AUTO, px4_auto::LAND, "NAV_LAND");
                MAV_RESULT_ACCEPTED
            }
            MavCmd::MAV_CMD_NAV_RETURN_TO_LAUNCH => {
                self.set_mode(px4_main::AUTO, px4_auto::RTL, "NAV_RETURN_TO_LAUNCH");
                MAV_RESULT_ACCEPTED
            }
            MavCmd::MAV_CMD_DO_SET_MODE => {
                if (cmd.param1 as u32) & 1 == 0 {
                    return MAV_RESULT_UNSUPPORTED;
                }
                let main = cmd.param2 as u8;
                let sub = cmd.param3 as u8;
                match (main, sub) {
                    (px4_main::OFFBOARD, _) => {
                        if self.offboard_signal_ok() {
                            self.set_mode(px4_main::OFFBOARD, 0, "DO_SET_MODE");
                            MAV_RESULT_ACCEPTED
                        } else {
                            warn!(
                                system_id = self.cfg.system_id,
                                "OFFBOARD refused: no setpoint stream"
                            );
                            MAV_RESULT_TEMPORARILY_REJECTED
                        }
                    }
                    (px4_main::AUTO, px4_auto::TAKEOFF) if !self.armed => {
                        MAV_RESULT_TEMPORARILY_REJECTED
                    }
                    (
                        px4_main::AUTO,
                        px4_auto::LOITER | px4_auto::LAND | px4_auto::RTL | px4_auto::TAKEOFF,
                    )
                    | (px4_main::POSCTL, _) => {
                        self.set_mode(
                            main,
                            if main == px4_main::AUTO { sub } else { 0 },
                            "DO_SET_MODE",
                        );
                        MAV_RESULT_ACCEPTED
                    }
                    _ => MAV_RESULT_UNSUPPORTED,
                }
            }
            _ => MAV_RESULT_UNSUPPORTED,
        }
    }

    fn disarm(&mut self, why: &str) {
        if self.armed {
            info!(system_id = self.cfg.system_id, why, "sim vehicle disarmed");
        }
        self.armed = false;
        self.landed_since = None;
    }

    /// Advance to time `t` (monotonic; an earlier `t` is ignored).
    pub fn step(&mut self, t: Duration) {
        while self.now < t {
            let dt = (t - self.now).as_secs_f64().min(MAX_DT);
            self.now += Duration::from_secs_f64(dt);
            if self.now > t {
                self.now = t;
            }
            self.substep(dt);
        }
    }

    fn substep(&mut self, dt: f64) {
        let cfg = self.cfg.clone();
        let (main, sub) = self.mode();
        let hover_xy = |s: &Self| {
            let v = velocity_toward(s.body.position_ned, s.hold_ned, 3.0, 1.0);
            [v[0], v[1]]
        };
        let mut yaw = self.body.yaw_ned_rad;
        let v_des = if !self.armed {
            [0.0, 0.0, 1.0]
        } else {
            match (main, sub) {
                (px4_main::OFFBOARD, _) => {
                    if self.setpoint.is_some_and(|s| {
                        self.now.saturating_sub(s.at).as_secs_f64() > cfg.offboard_loss_timeout
                    }) {
                        self.counters.offboard_losses += 1;
                        warn!(
                            system_id = cfg.system_id,
                            "offboard setpoints lost (COM_OF_LOSS_T): failsafe"
                        );
                        match cfg.offboard_loss_action {
                            OffboardLossAction::Hold => {
                                self.set_mode(px4_main::AUTO, px4_auto::LOITER, "offboard loss")
                            }
                            OffboardLossAction::Land => {
                                self.set_mode(px4_main::AUTO, px4_auto::LAND, "offboard loss")
                            }
                            OffboardLossAction::Return => {
                                self.set_mode(px4_main::AUTO, px4_auto::RTL, "offboard loss")
                            }
                        }
                        [0.0; 3]
                    } else {
                        match self.setpoint {
                            Some(s) => {
                                yaw = s.yaw_ned;
                                match s.target {
                                    Target::Velocity(v) => v,
                                    Target::Position(p) => velocity_toward(
                                        self.body.position_ned,
                                        p,
                                        cfg.max_speed_horizontal,
                                        cfg.max_speed_up,
                                    ),
                                }
                            }
                            None => [0.0; 3],
                        }
                    }
                }
                (px4_main::AUTO, px4_auto::TAKEOFF) => {
                    if self.body.altitude() >= self.takeoff_altitude - 0.05 {
                        self.set_mode(
                            px4_main::AUTO,
                            px4_auto::LOITER,
                            "take-off altitude reached",
                        );
                        [0.0; 3]
                    } else {
                        let xy = hover_xy(self);
                        let remaining = self.takeoff_altitude - self.body.altitude();
                        [xy[0], xy[1], -cfg.takeoff_speed.min(remaining.max(0.1) * 2.0)]
                    }
                }
                (px4_main::AUTO, px4_auto::LAND) => {
                    let xy = hover_xy(self);
                    [xy[0], xy[1], cfg.land_speed]
                }
                (px4_main::AUTO, px4_auto::RTL) => self.rtl_velocity(),
                // Hold, position control without sticks, and anything else: hold position
                // (on the ground: stay there).
                _ => {
                    if self.body.on_ground() {
                        [0.0, 0.0, 0.5]
                    } else {
                        velocity_toward(self.body.position_ned, self.hold_ned, 3.0, 1.0)
                    }
                }
            }
        };
        self.body.step(&cfg, dt, v_des, yaw);
        self.update_ground_logic();
        let current_a =
            if self.armed { if self.body.on_ground() { 3.0 } else { 15.0 } } else { 0.5 };
        self.used_mah += current_a * dt / 3.6;
    }

    fn rtl_velocity(&mut self) -> cinedome_mav::Ned {
        let cfg = &self.cfg;
        let p = self.body.position_ned;
        let home_distance = p[0].hypot(p[1]);
        match self.rtl_stage {
            RtlStage::Climb => {
                if self.body.altitude() >= cfg.rtl_altitude - 0.1 || home_distance < 1.0 {
                    self.rtl_stage =
                        if home_distance < 1.0 { RtlStage::Descend } else { RtlStage::Return };
                }
                [0.0, 0.0, -cfg.max_speed_up]
            }
            RtlStage::Return => {
                if home_distance < 0.5 {
                    self.rtl_stage = RtlStage::Descend;
                }
                velocity_toward(
                    p,
                    [0.0, 0.0, p[2].min(-cfg.rtl_altitude)],
                    5.0f64.min(cfg.max_speed_horizontal),
                    1.0,
                )
            }
            RtlStage::Descend => {
                let v = velocity_toward(p, [0.0, 0.0, p[2]], 1.0, 1.0);
                [v[0], v[1], cfg.land_speed]
            }
        }
    }

    fn update_ground_logic(&mut self) {
        if !self.armed {
            return;
        }
        if !self.body.on_ground() {
            if self.body.altitude() > 0.5 {
                self.airborne_since_arm = true;
            }
            self.landed_since = None;
            return;
        }
        if self.airborne_since_arm {
            let since = *self.landed_since.get_or_insert(self.now);
            if self.now.saturating_sub(since).as_secs_f64() >= self.cfg.disarm_after_land {
                self.disarm("landed (COM_DISARM_LAND)");
            }
        } else if self.now.saturating_sub(self.armed_at).as_secs_f64() >= self.cfg.disarm_preflight
            && px4_split(self.custom_mode) != (px4_main::AUTO, px4_auto::TAKEOFF)
            && px4_split(self.custom_mode).0 != px4_main::OFFBOARD
        {
            self.disarm("no take-off (COM_DISARM_PRFLT)");
        }
    }
}

#[cfg(test)]
mod tests;
