#![allow(clippy::float_cmp)] // setpoints carry exact values by construction
//! The link against a scripted autopilot, in virtual time.

use super::*;
use crate::autopilot::Autopilot;
use crate::codec::Frame;
use mavlink::MavlinkVersion;
use mavlink::dialects::ardupilotmega::MavCmd;
use mavlink::dialects::ardupilotmega::{COMMAND_ACK_DATA, LOCAL_POSITION_NED_DATA, MavResult};

const PX4_LOITER: u32 = 0x0304_0000;
const PX4_OFFBOARD: u32 = 0x0006_0000;

struct Harness {
    link: Link,
    now: Instant,
    sent: Vec<MavMessage>,
    events: Vec<(OpId, Result<(), VehicleError>)>,
}

impl Harness {
    fn new() -> Self {
        let cfg =
            VehicleConfig { connection: "udpin:127.0.0.1:0".into(), ..VehicleConfig::default() };
        let now = Instant::now();
        Harness { link: Link::new(cfg, now), now, sent: Vec::new(), events: Vec::new() }
    }

    fn pump(&mut self) {
        self.link.handle_timeout(self.now);
        while let Some(m) = self.link.poll_transmit() {
            self.sent.push(m);
        }
        while let Some(LinkEvent::Done { id, result }) = self.link.poll_event() {
            self.events.push((id, result));
        }
    }

    /// Advance virtual time in 10 ms steps.
    fn advance(&mut self, d: Duration) {
        let end = self.now + d;
        while self.now < end {
            self.now += Duration::from_millis(10);
            self.pump();
        }
    }

    fn frame(&mut self, sys: u32, message: MavMessage) -> Disposition {
        let f = Frame {
            header: MavHeader { system_id: sys, component_id: 1, sequence: 0 },
            version: MavlinkVersion::V2,
            message,
        };
        let d = self.link.handle_frame(&f, self.now);
        self.pump();
        d
    }

    fn heartbeat(&mut self, sys: u32, custom_mode: u32, armed: bool) -> Disposition {
        self.heartbeat_from(MavAutopilot::MAV_AUTOPILOT_PX4, sys, custom_mode, armed)
    }

    fn heartbeat_from(
        &mut self,
        autopilot: MavAutopilot,
        sys: u32,
        custom_mode: u32,
        armed: bool,
    ) -> Disposition {
        let mut base_mode = MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED;
        if armed {
            base_mode |= MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED;
        }
        self.frame(
            sys,
            MavMessage::HEARTBEAT(HEARTBEAT_DATA {
                custom_mode,
                mavtype: MavType::MAV_TYPE_QUADROTOR,
                autopilot,
                base_mode,
                system_status: MavState::MAV_STATE_STANDBY,
                mavlink_version: 3,
            }),
        )
    }

    fn ack(&mut self, command: MavCmd, result: MavResult) {
        self.frame(1, MavMessage::COMMAND_ACK(COMMAND_ACK_DATA { command, result }));
    }

    fn altitude(&mut self, up_m: f32) {
        self.frame(
            1,
            MavMessage::LOCAL_POSITION_NED(LOCAL_POSITION_NED_DATA {
                time_boot_ms: 0,
                x: 0.0,
                y: 0.0,
                z: -up_m,
                vx: 0.0,
                vy: 0.0,
                vz: 0.0,
            }),
        );
    }

    fn take_commands(&mut self) -> Vec<COMMAND_LONG_DATA> {
        let out = self
            .sent
            .iter()
            .filter_map(|m| match m {
                MavMessage::COMMAND_LONG(c) => Some(c.clone()),
                _ => None,
            })
            .collect();
        self.sent.retain(|m| !matches!(m, MavMessage::COMMAND_LONG(_)));
        out
    }

    fn take_setpoints(&mut self) -> Vec<SET_POSITION_TARGET_LOCAL_NED_DATA> {
        let out = self
            .sent
            .iter()
            .filter_map(|m| match m {
                MavMessage::SET_POSITION_TARGET_LOCAL_NED(s) => Some(s.clone()),
                _ => None,
            })
            .collect();
        self.sent.retain(|m| !matches!(m, MavMessage::SET_POSITION_TARGET_LOCAL_NED(_)));
        out
    }

    /// Connect and fly the full PX4 start sequence into OFFBOARD.
    fn fly_into_offboard(&mut self) {
        self.heartbeat(1, PX4_LOITER, false);
        self.link.handle_request(1, Request::Start { altitude_m: 5.0 }, self.now);
        self.pump();
        let c = self.take_commands();
        assert_eq!(c.len(), 1);
        assert_eq!(c[0].command, MavCmd::MAV_CMD_COMPONENT_ARM_DISARM);
        assert_eq!((c[0].target_system, c[0].param1), (1, 1.0));
        self.heartbeat(1, PX4_LOITER, true);
        self.ack(MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, MavResult::MAV_RESULT_ACCEPTED);
        let c = self.take_commands();
        assert_eq!(c[0].command, MavCmd::MAV_CMD_NAV_TAKEOFF);
        assert_eq!(self.link.telemetry().phase, Phase::TakingOff);
        self.ack(MavCmd::MAV_CMD_NAV_TAKEOFF, MavResult::MAV_RESULT_ACCEPTED);
        assert!(self.take_setpoints().is_empty(), "no setpoints during the autopilot's take-off");
        self.altitude(4.8);
        assert_eq!(self.link.telemetry().phase, Phase::EnteringOffboard);
        // The stream runs before OFFBOARD is asked for.
        self.advance(Duration::from_millis(500));
        assert!(self.take_commands().is_empty(), "no OFFBOARD request during the warm-up");
        let n = self.take_setpoints().len();
        assert!((9..=12).contains(&n), "20 Hz stream, got {n}");
        self.advance(Duration::from_millis(600));
        let c = self.take_commands();
        assert_eq!(c.len(), 1);
        assert_eq!((c[0].command, c[0].param2), (MavCmd::MAV_CMD_DO_SET_MODE, 6.0));
        self.ack(MavCmd::MAV_CMD_DO_SET_MODE, MavResult::MAV_RESULT_ACCEPTED);
        assert!(self.events.is_empty(), "waits for the heartbeat to show OFFBOARD");
        self.heartbeat(1, PX4_OFFBOARD, true);
        assert_eq!(self.link.telemetry().phase, Phase::Offboard);
        assert!(matches!(self.events.pop(), Some((1, Ok(())))));
    }
}

#[test]
fn detects_px4_and_ignores_other_systems() {
    let mut h = Harness::new();
    assert_eq!(h.link.telemetry().link, LinkHealth::WaitingForHeartbeat);
    assert_eq!(h.heartbeat(1, PX4_LOITER, false), Disposition::Accepted);
    let t = h.link.telemetry();
    assert_eq!(
        (t.link, t.autopilot, t.system_id, t.phase),
        (LinkHealth::Connected, Some(Autopilot::Px4), Some(1), Phase::Idle)
    );
    assert_eq!(t.mode_name, "AUTO.LOITER");
    // Another vehicle on the same port: ignored, counted, never acted on.
    assert_eq!(h.heartbeat(2, PX4_OFFBOARD, true), Disposition::Ignored);
    h.altitude(3.0); // from system 1: fine
    assert_eq!(
        h.frame(
            2,
            MavMessage::COMMAND_ACK(COMMAND_ACK_DATA {
                command: MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
                result: MavResult::MAV_RESULT_ACCEPTED,
            })
        ),
        Disposition::Ignored
    );
    let t = h.link.telemetry();
    assert!(!t.armed && t.mode_name == "AUTO.LOITER");
    assert_eq!(h.link.counters().other_system, 2);
}

#[test]
fn own_heartbeat_at_1hz_as_onboard_controller() {
    let mut h = Harness::new();
    h.advance(Duration::from_millis(3005));
    let hbs: Vec<_> = h
        .sent
        .iter()
        .filter_map(|m| match m {
            MavMessage::HEARTBEAT(hb) => Some(hb.clone()),
            _ => None,
        })
        .collect();
    assert_eq!(hbs.len(), 4, "t = 0, 1, 2, 3 s");
    assert_eq!(hbs[0].mavtype, MavType::MAV_TYPE_ONBOARD_CONTROLLER);
}

#[test]
fn full_px4_start_sequence_and_setpoint_encoding() {
    let mut h = Harness::new();
    h.fly_into_offboard();
    h.frame(
        1,
        MavMessage::LOCAL_POSITION_NED(LOCAL_POSITION_NED_DATA {
            time_boot_ms: 0,
            x: 0.0,
            y: 0.0,
            z: -10.0,
            vx: 0.0,
            vy: 0.0,
            vz: 0.0,
        }),
    );
    h.take_setpoints();
    // East 1 m/s, north 2 m/s, up 0.5 m/s, facing north (ENU yaw π/2).
    h.link.set_velocity(
        VelocityCommand {
            velocity_enu: [1.0, 2.0, 0.5],
            yaw_enu_rad: std::f64::consts::FRAC_PI_2,
            at: h.now,
        },
        h.now,
    );
    h.advance(Duration::from_millis(10));
    let sp = h.take_setpoints();
    assert_eq!(sp.len(), 1, "forwarded within 10 ms, not at the next 50 ms stream slot");
    let s = sp[0].clone();
    assert_eq!(s.type_mask.bits(), 0x09C7);
    assert_eq!(s.coordinate_frame, MavFrame::MAV_FRAME_LOCAL_NED);
    assert_eq!((s.vx, s.vy, s.vz), (2.0, 1.0, -0.5), "NED: north, east, down");
    assert!(s.yaw.abs() < 1e-6, "facing north is NED yaw 0");
    assert_eq!(s.target_system, 1);
}

#[test]
fn nan_and_excess_are_filtered_and_counted() {
    let mut h = Harness::new();
    h.fly_into_offboard();
    h.altitude(10.0);
    h.take_setpoints();
    h.link.set_velocity(
        VelocityCommand { velocity_enu: [f64::NAN, 0.0, 0.0], yaw_enu_rad: 0.0, at: h.now },
        h.now,
    );
    h.advance(Duration::from_millis(10));
    let s = h.take_setpoints()[0].clone();
    assert_eq!((s.vx, s.vy, s.vz), (0.0, 0.0, 0.0));
    h.advance(Duration::from_millis(20));
    h.link.set_velocity(
        VelocityCommand { velocity_enu: [100.0, 0.0, 0.0], yaw_enu_rad: 0.0, at: h.now },
        h.now,
    );
    h.advance(Duration::from_millis(10));
    let s = h.take_setpoints()[0].clone();
    assert!((f64::from(s.vy) - 5.0).abs() < 1e-6, "clamped to max-speed east: {s:?}");
    let c = h.link.counters();
    assert_eq!((c.setpoints_non_finite, c.speed_clamped), (1, 1));
}

#[test]
fn watchdog_zero_velocity_then_hold() {
    let mut h = Harness::new();
    h.fly_into_offboard();
    h.altitude(10.0);
    h.take_setpoints();
    h.link.set_velocity(
        VelocityCommand { velocity_enu: [1.0, 0.0, 0.0], yaw_enu_rad: 0.0, at: h.now },
        h.now,
    );
    h.advance(Duration::from_millis(300));
    assert!(h.take_setpoints().iter().all(|s| s.vy == 1.0), "fresh command flown");
    h.advance(Duration::from_millis(400)); // 0.7 s since the last command
    let sp = h.take_setpoints();
    assert!(
        sp.last().is_some_and(|s| s.vx == 0.0 && s.vy == 0.0 && s.vz == 0.0),
        "zero after stale-after"
    );
    assert_eq!(h.link.counters().watchdog_zero, 1);
    assert!(h.take_commands().is_empty());
    h.heartbeat(1, PX4_OFFBOARD, true);
    h.advance(Duration::from_millis(1200));
    h.heartbeat(1, PX4_OFFBOARD, true);
    h.advance(Duration::from_millis(1200)); // 3.1 s
    let c = h.take_commands();
    assert_eq!(c.len(), 1);
    assert_eq!(
        (c[0].command, c[0].param2, c[0].param3),
        (MavCmd::MAV_CMD_DO_SET_MODE, 4.0, 3.0),
        "AUTO.LOITER"
    );
    assert_eq!(h.link.telemetry().phase, Phase::LeavingOffboard);
    h.ack(MavCmd::MAV_CMD_DO_SET_MODE, MavResult::MAV_RESULT_ACCEPTED);
    assert_eq!(h.link.telemetry().phase, Phase::Idle);
    h.take_setpoints();
    h.advance(Duration::from_millis(500));
    assert!(h.take_setpoints().is_empty(), "stream stops once the autopilot holds");
    assert_eq!(h.link.counters().watchdog_actions, 1);
}

#[test]
fn heartbeat_loss_stops_commanding_and_reconnects() {
    let mut h = Harness::new();
    h.fly_into_offboard();
    h.altitude(10.0);
    // Telemetry keeps coming but heartbeats stop: after 3 s, lost.
    for _ in 0..31 {
        h.link.set_velocity(
            VelocityCommand { velocity_enu: [1.0, 0.0, 0.0], yaw_enu_rad: 0.0, at: h.now },
            h.now,
        );
        h.advance(Duration::from_millis(100));
    }
    let t = h.link.telemetry();
    assert_eq!((t.link, t.phase), (LinkHealth::Lost, Phase::Lost));
    h.take_setpoints();
    h.link.set_velocity(
        VelocityCommand { velocity_enu: [1.0, 0.0, 0.0], yaw_enu_rad: 0.0, at: h.now },
        h.now,
    );
    h.advance(Duration::from_millis(500));
    assert!(h.take_setpoints().is_empty(), "no commanding while lost");
    h.link.handle_request(9, Request::Hold, h.now);
    h.pump();
    assert!(matches!(h.events.pop(), Some((9, Err(VehicleError::NotConnected)))));
    h.heartbeat(1, PX4_LOITER, true);
    let t = h.link.telemetry();
    assert_eq!((t.link, t.phase), (LinkHealth::Connected, Phase::Idle));
    let c = h.link.counters();
    assert_eq!((c.link_losses, c.reconnects), (1, 1));
}

#[test]
fn command_timeouts_retry_then_fail_the_request() {
    let mut h = Harness::new();
    h.heartbeat(1, PX4_LOITER, false);
    h.link.handle_request(3, Request::Start { altitude_m: 5.0 }, h.now);
    h.pump();
    // Keep the link alive, never ACK.
    for _ in 0..5 {
        h.advance(Duration::from_millis(1000));
        h.heartbeat(1, PX4_LOITER, false);
    }
    let c = h.take_commands();
    assert_eq!(c.len(), 4, "first send + 3 retries");
    assert_eq!(c.iter().map(|c| c.confirmation).collect::<Vec<_>>(), vec![0, 1, 2, 3]);
    assert!(matches!(h.events.pop(), Some((3, Err(VehicleError::CommandTimedOut { .. })))));
    assert_eq!(h.link.telemetry().phase, Phase::Idle);
}

#[test]
fn offboard_refused_fails_start() {
    let mut h = Harness::new();
    h.heartbeat(1, PX4_LOITER, true);
    h.altitude(5.0);
    h.link.handle_request(4, Request::Start { altitude_m: 5.0 }, h.now);
    h.pump();
    assert_eq!(
        h.link.telemetry().phase,
        Phase::EnteringOffboard,
        "airborne and armed: straight to the warm-up"
    );
    h.advance(Duration::from_millis(1100));
    h.ack(MavCmd::MAV_CMD_DO_SET_MODE, MavResult::MAV_RESULT_TEMPORARILY_REJECTED);
    assert!(matches!(h.events.pop(), Some((4, Err(VehicleError::CommandRejected { .. })))));
    assert_eq!(h.link.telemetry().phase, Phase::Idle);
}

#[test]
fn vehicle_leaving_offboard_stops_the_stream() {
    let mut h = Harness::new();
    h.fly_into_offboard();
    h.heartbeat(1, PX4_LOITER, true);
    assert_eq!(h.link.telemetry().phase, Phase::Idle);
    h.take_setpoints();
    h.advance(Duration::from_millis(300));
    assert!(h.take_setpoints().is_empty());
}

#[test]
fn ardupilot_guided_sequence() {
    const AP: MavAutopilot = MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA;
    const LOITER: u32 = 5;
    const GUIDED: u32 = 4;
    let mut h = Harness::new();
    h.heartbeat_from(AP, 1, LOITER, false);
    assert_eq!(h.link.telemetry().autopilot, Some(Autopilot::ArduPilot));
    assert_eq!(h.link.telemetry().mode_name, "LOITER");
    h.link.handle_request(5, Request::Start { altitude_m: 6.0 }, h.now);
    h.pump();
    // GUIDED first (ArduPilot takes off only in GUIDED), then arm, then take off.
    let c = h.take_commands();
    assert_eq!((c[0].command, c[0].param1, c[0].param2), (MavCmd::MAV_CMD_DO_SET_MODE, 1.0, 4.0));
    h.heartbeat_from(AP, 1, GUIDED, false);
    h.ack(MavCmd::MAV_CMD_DO_SET_MODE, MavResult::MAV_RESULT_ACCEPTED);
    let c = h.take_commands();
    assert_eq!(c[0].command, MavCmd::MAV_CMD_COMPONENT_ARM_DISARM);
    h.heartbeat_from(AP, 1, GUIDED, true);
    h.ack(MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, MavResult::MAV_RESULT_ACCEPTED);
    let c = h.take_commands();
    assert_eq!(c[0].command, MavCmd::MAV_CMD_NAV_TAKEOFF);
    assert_eq!(c[0].param7, 6.0, "ArduPilot takes the height above home");
    h.ack(MavCmd::MAV_CMD_NAV_TAKEOFF, MavResult::MAV_RESULT_ACCEPTED);
    h.altitude(5.5);
    // Already GUIDED: our setpoints fly it from here, no OFFBOARD request.
    assert_eq!(h.link.telemetry().phase, Phase::Offboard);
    assert!(matches!(h.events.pop(), Some((5, Ok(())))));
    assert!(h.take_commands().is_empty());
    h.take_setpoints();
    h.link.set_velocity(
        VelocityCommand { velocity_enu: [0.0, 1.0, 0.0], yaw_enu_rad: 0.0, at: h.now },
        h.now,
    );
    h.advance(Duration::from_millis(10));
    let sp = h.take_setpoints();
    assert_eq!((sp[0].vx, sp[0].vy, sp[0].type_mask.bits()), (1.0, 0.0, 0x09C7));
    // Land is ArduPilot's LAND mode.
    h.link.handle_request(6, Request::Land, h.now);
    h.pump();
    let c = h.take_commands();
    assert_eq!((c[0].command, c[0].param2), (MavCmd::MAV_CMD_DO_SET_MODE, 9.0));
}

#[test]
fn geodetic_origin_puts_positions_in_world_enu() {
    use mavlink::dialects::ardupilotmega::GLOBAL_POSITION_INT_DATA;
    let origin = crate::frames::Geodetic { lat_deg: 47.0, lon_deg: 8.0, alt_m: 400.0 };
    let cfg = VehicleConfig {
        connection: "udpin:127.0.0.1:0".into(),
        world: crate::config::WorldConfig::Origin(origin),
        ..VehicleConfig::default()
    };
    let mut h = Harness::new();
    h.link = Link::new(cfg, h.now);
    h.heartbeat(1, PX4_LOITER, false);
    // 100 m north and 10 m up of the origin.
    let fix = origin.offset_by_enu([0.0, 100.0, 10.0]);
    h.frame(
        1,
        MavMessage::GLOBAL_POSITION_INT(GLOBAL_POSITION_INT_DATA {
            time_boot_ms: 0,
            lat: (fix.lat_deg * 1e7).round() as i32,
            lon: (fix.lon_deg * 1e7).round() as i32,
            alt: (fix.alt_m * 1e3).round() as i32,
            relative_alt: 10_000,
            vx: 100,
            vy: 0,
            vz: 0,
            hdg: 0,
        }),
    );
    let t = h.link.telemetry();
    let p = t.position_enu.expect("world position from GLOBAL_POSITION_INT");
    assert!(
        p[0].abs() < 0.05 && (p[1] - 100.0).abs() < 0.05 && (p[2] - 10.0).abs() < 0.05,
        "{p:?}"
    );
    assert_eq!(t.velocity_enu, Some([0.0, 1.0, 0.0]), "1 m/s north in NED is +y in ENU");
    assert_eq!(t.altitude_above_home_m, Some(10.0));
}
