//! Frames from the vehicle: lock-on, heartbeat tracking, telemetry, command ACKs.

use super::{Link, StartStep};
use crate::autopilot::{Autopilot, FlightMode};
use crate::codec::Frame;
use crate::frames::{Geodetic, enu_from_ned, yaw_enu_from_ned};
use crate::telemetry::{Attitude, Battery, LinkHealth, Phase};
use mavlink::dialects::ardupilotmega::{
    HEARTBEAT_DATA, MavAutopilot, MavMessage, MavModeFlag, MavType,
};
use std::time::Instant;
use tracing::{info, warn};

/// What became of one frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Disposition {
    /// From our vehicle's autopilot: used.
    Accepted,
    /// From someone else: ignored (and counted).
    Ignored,
}

fn is_vehicle_heartbeat(hb: &HEARTBEAT_DATA) -> Option<Autopilot> {
    let vehicle_type = !matches!(
        hb.mavtype,
        MavType::MAV_TYPE_GCS
            | MavType::MAV_TYPE_ONBOARD_CONTROLLER
            | MavType::MAV_TYPE_GIMBAL
            | MavType::MAV_TYPE_CAMERA
    );
    match hb.autopilot {
        MavAutopilot::MAV_AUTOPILOT_PX4 if vehicle_type => Some(Autopilot::Px4),
        MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA if vehicle_type => Some(Autopilot::ArduPilot),
        _ => None,
    }
}

fn finite3(v: [f64; 3]) -> Option<[f64; 3]> {
    v.iter().all(|c| c.is_finite()).then_some(v)
}

impl Link {
    /// A decoded frame arrived. Returns whether it came from our vehicle (the driver uses
    /// that to learn the UDP reply address only from the vehicle, never from a stranger).
    pub fn handle_frame(&mut self, frame: &Frame, now: Instant) -> Disposition {
        let sys = frame.header.system_id;
        let comp = frame.header.component_id;
        let Ok(sys8) = u8::try_from(sys) else {
            self.counters.other_system += 1;
            return Disposition::Ignored;
        };
        let locked = self.telemetry.system_id;
        if let MavMessage::HEARTBEAT(hb) = &frame.message {
            let Some(autopilot) = is_vehicle_heartbeat(hb) else {
                if locked == Some(sys8) {
                    self.counters.other_component += 1;
                } else {
                    self.counters.other_system += 1;
                }
                return Disposition::Ignored;
            };
            let wanted = locked.or(self.cfg.system_id);
            if wanted.is_some_and(|w| w != sys8) || sys8 == self.cfg.own_system_id {
                self.counters.other_system += 1;
                return Disposition::Ignored;
            }
            if locked.is_some() && comp != self.target_component {
                self.counters.other_component += 1;
                return Disposition::Ignored;
            }
            self.on_heartbeat(sys8, comp, autopilot, hb, now);
            return Disposition::Accepted;
        }
        if locked != Some(sys8) {
            self.counters.other_system += 1;
            return Disposition::Ignored;
        }
        if comp != self.target_component {
            self.counters.other_component += 1;
            return Disposition::Ignored;
        }
        if self.telemetry.link == LinkHealth::Lost {
            // Telemetry still counts, but only a heartbeat brings the link back.
        }
        match &frame.message {
            MavMessage::COMMAND_ACK(ack) => {
                if let Some((seq, spec, outcome)) =
                    self.commands.on_ack(now, ack.command, ack.result)
                {
                    self.on_command_done(seq, spec, outcome, now);
                    self.flush_commands(now);
                }
            }
            MavMessage::LOCAL_POSITION_NED(p) => {
                let p_ned = finite3([f64::from(p.x), f64::from(p.y), f64::from(p.z)]);
                let v_ned = finite3([f64::from(p.vx), f64::from(p.vy), f64::from(p.vz)]);
                self.telemetry.position_ned = p_ned;
                self.telemetry.velocity_enu = v_ned.map(enu_from_ned);
                if let Some(p_ned) = p_ned {
                    if let Some(world) = self.anchor.world_from_local(p_ned) {
                        self.telemetry.position_enu = Some(world);
                    }
                    if self.telemetry.geodetic.is_none() {
                        self.telemetry.altitude_above_home_m = Some(-p_ned[2]);
                    }
                }
                self.check_climb(now);
            }
            MavMessage::GLOBAL_POSITION_INT(g) => {
                let fix = Geodetic::from_mavlink(g.lat, g.lon, g.alt);
                self.telemetry.geodetic = Some(fix);
                self.telemetry.altitude_above_home_m = Some(f64::from(g.relative_alt) * 1e-3);
                if let Some(world) = self.anchor.world_from_geodetic(&fix) {
                    self.telemetry.position_enu = finite3(world);
                    if self.telemetry.position_ned.is_none() {
                        let v_ned = [
                            f64::from(g.vx) * 0.01,
                            f64::from(g.vy) * 0.01,
                            f64::from(g.vz) * 0.01,
                        ];
                        self.telemetry.velocity_enu = Some(enu_from_ned(v_ned));
                    }
                }
                self.check_climb(now);
            }
            MavMessage::ATTITUDE(a) => {
                let v = [f64::from(a.roll), f64::from(a.pitch), f64::from(a.yaw)];
                self.telemetry.attitude = finite3(v).map(|v| Attitude {
                    roll_rad: v[0],
                    pitch_rad: v[1],
                    yaw_enu_rad: yaw_enu_from_ned(v[2]),
                });
            }
            MavMessage::SYS_STATUS(s) if s.voltage_battery != u16::MAX => {
                self.telemetry.battery = Some(Battery {
                    voltage_v: f64::from(s.voltage_battery) * 1e-3,
                    current_a: (s.current_battery >= 0)
                        .then(|| f64::from(s.current_battery) * 0.01),
                    remaining_pct: (s.battery_remaining >= 0)
                        .then(|| f64::from(s.battery_remaining)),
                });
            }
            MavMessage::BATTERY_STATUS(b) => {
                let cells: Vec<f64> = b
                    .voltages
                    .iter()
                    .take_while(|&&mv| mv != u16::MAX)
                    .map(|&mv| f64::from(mv) * 1e-3)
                    .collect();
                if !cells.is_empty() {
                    self.telemetry.battery = Some(Battery {
                        voltage_v: cells.iter().sum(),
                        current_a: (b.current_battery >= 0)
                            .then(|| f64::from(b.current_battery) * 0.01),
                        remaining_pct: (b.battery_remaining >= 0)
                            .then(|| f64::from(b.battery_remaining)),
                    });
                }
            }
            _ => {}
        }
        Disposition::Accepted
    }

    fn on_heartbeat(
        &mut self,
        sys: u8,
        comp: u8,
        autopilot: Autopilot,
        hb: &HEARTBEAT_DATA,
        now: Instant,
    ) {
        let armed = hb.base_mode.contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED);
        let mode = autopilot.flight_mode(hb.custom_mode);
        let mode_name = autopilot.mode_name(hb.custom_mode);
        let t = &mut self.telemetry;
        match t.link {
            LinkHealth::WaitingForHeartbeat => {
                info!(system_id = sys, component_id = comp, ?autopilot, mode = %mode_name, armed, "vehicle detected");
                t.system_id = Some(sys);
                self.target_component = comp;
            }
            LinkHealth::Lost => {
                self.counters.reconnects += 1;
                info!(system_id = sys, mode = %mode_name, armed, "vehicle heartbeat back: reconnected (not commanding until asked)");
            }
            LinkHealth::Connected => {
                if t.armed != armed || t.mode_name != mode_name {
                    info!(system_id = sys, from = %t.mode_name, to = %mode_name, was_armed = t.armed, armed, "vehicle mode change");
                }
            }
        }
        let t = &mut self.telemetry;
        let was = t.link;
        t.link = LinkHealth::Connected;
        t.autopilot = Some(autopilot);
        t.armed = armed;
        t.mode = Some(mode);
        t.mode_name = mode_name;
        t.last_heartbeat = Some(now);
        if was != LinkHealth::Connected {
            self.set_phase(Phase::Idle, now);
        }
        // Confirmation of OFFBOARD, or the vehicle leaving it on its own.
        if let Some(super::Operation {
            kind: super::OpKind::Start { step: StartStep::ConfirmOffboard, .. },
            ..
        }) = self.op
        {
            if mode == FlightMode::Offboard {
                self.offboard_confirmed(now);
            }
        } else if self.telemetry.phase == Phase::Offboard
            && (mode != FlightMode::Offboard || !armed)
        {
            warn!(system_id = sys, mode = %self.telemetry.mode_name, armed, "vehicle left OFFBOARD/GUIDED on its own: stopped streaming");
            self.set_phase(Phase::Idle, now);
        }
    }
}
