use super::*;
use cinedome_mav::mavlink::dialects::ardupilotmega::PositionTargetTypemask;

fn header() -> MavHeader {
    MavHeader { system_id: 245, component_id: 191, sequence: 0 }
}

fn command(command: MavCmd, params: [f32; 7]) -> MavMessage {
    MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
        param1: params[0],
        param2: params[1],
        param3: params[2],
        param4: params[3],
        param5: params[4],
        param6: params[5],
        param7: params[6],
        command,
        target_system: 1,
        target_component: 1,
        confirmation: 0,
    })
}

fn setpoint(v_ned: [f32; 3], yaw: f32) -> MavMessage {
    MavMessage::SET_POSITION_TARGET_LOCAL_NED(SET_POSITION_TARGET_LOCAL_NED_DATA {
        time_boot_ms: 0,
        x: 0.0,
        y: 0.0,
        z: 0.0,
        vx: v_ned[0],
        vy: v_ned[1],
        vz: v_ned[2],
        afx: 0.0,
        afy: 0.0,
        afz: 0.0,
        yaw,
        yaw_rate: 0.0,
        type_mask: PositionTargetTypemask::from_bits_truncate(0x09C7),
        target_system: 1,
        target_component: 1,
        coordinate_frame: MavFrame::MAV_FRAME_LOCAL_NED,
    })
}

fn ack(replies: &[MavMessage]) -> Option<MavResult> {
    replies.iter().find_map(|m| match m {
        MavMessage::COMMAND_ACK(a) => Some(a.result),
        _ => None,
    })
}

fn ms(v: u64) -> Duration {
    Duration::from_millis(v)
}

const ARM: [f32; 7] = [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];
const OFFBOARD: [f32; 7] = [1.0, 6.0, 0.0, 0.0, 0.0, 0.0, 0.0];

/// Arm, take off to 3 m, and return the time.
fn airborne(sim: &mut Px4Sim) -> Duration {
    assert_eq!(
        ack(&sim.handle(ms(0), &header(), &command(MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, ARM))),
        Some(MavResult::MAV_RESULT_ACCEPTED)
    );
    let takeoff = [0.0, 0.0, 0.0, f32::NAN, f32::NAN, f32::NAN, 488.0 + 3.0];
    assert_eq!(
        ack(&sim.handle(ms(10), &header(), &command(MavCmd::MAV_CMD_NAV_TAKEOFF, takeoff))),
        Some(MavResult::MAV_RESULT_ACCEPTED)
    );
    assert_eq!(px4_mode_name(sim.state().custom_mode), "AUTO.TAKEOFF");
    sim.step(ms(5000));
    let s = sim.state();
    assert!((s.body.altitude() - 3.0).abs() < 0.2, "{:?}", s.body);
    assert_eq!(px4_mode_name(s.custom_mode), "AUTO.LOITER", "PX4 loiters after take-off");
    ms(5000)
}

#[test]
fn takeoff_refused_when_disarmed() {
    let mut sim = Px4Sim::new(SimConfig::default());
    let r = sim.handle(ms(0), &header(), &command(MavCmd::MAV_CMD_NAV_TAKEOFF, [0.0; 7]));
    assert_eq!(ack(&r), Some(MavResult::MAV_RESULT_DENIED));
}

#[test]
fn offboard_needs_a_setpoint_stream_then_follows_it() {
    let mut sim = Px4Sim::new(SimConfig::default());
    let t0 = airborne(&mut sim);
    // No stream: refused.
    let r = sim.handle(t0, &header(), &command(MavCmd::MAV_CMD_DO_SET_MODE, OFFBOARD));
    assert_eq!(ack(&r), Some(MavResult::MAV_RESULT_TEMPORARILY_REJECTED));
    // One setpoint is not a stream (> 2 Hz needed).
    sim.handle(t0, &header(), &setpoint([0.0; 3], 0.0));
    let r = sim.handle(t0 + ms(10), &header(), &command(MavCmd::MAV_CMD_DO_SET_MODE, OFFBOARD));
    assert_eq!(ack(&r), Some(MavResult::MAV_RESULT_TEMPORARILY_REJECTED));
    // 20 Hz for half a second: accepted.
    let mut t = t0;
    for _ in 0..10 {
        t += ms(50);
        sim.handle(t, &header(), &setpoint([0.0; 3], 0.0));
    }
    let r = sim.handle(t, &header(), &command(MavCmd::MAV_CMD_DO_SET_MODE, OFFBOARD));
    assert_eq!(ack(&r), Some(MavResult::MAV_RESULT_ACCEPTED));
    // Fly north at 2 m/s for 3 s.
    let start = sim.state().body.position_ned;
    for _ in 0..60 {
        t += ms(50);
        sim.handle(t, &header(), &setpoint([2.0, 0.0, 0.0], 0.5));
    }
    let s = sim.state();
    assert_eq!(px4_mode_name(s.custom_mode), "OFFBOARD");
    assert!(s.body.position_ned[0] - start[0] > 4.0, "moved north: {:?}", s.body);
    assert!((s.body.velocity_ned[0] - 2.0).abs() < 0.05);
    assert!((s.body.yaw_ned_rad - 0.5).abs() < 1e-6);
    // Stop streaming: after COM_OF_LOSS_T the failsafe holds.
    sim.step(t + ms(400));
    assert_eq!(px4_mode_name(sim.state().custom_mode), "OFFBOARD");
    sim.step(t + ms(700));
    assert_eq!(px4_mode_name(sim.state().custom_mode), "AUTO.LOITER");
    assert_eq!(sim.state().counters.offboard_losses, 1);
    sim.step(t + ms(5000));
    assert!(sim.state().body.velocity_ned[0].abs() < 0.05, "holding");
}

#[test]
fn land_then_auto_disarm() {
    let mut sim = Px4Sim::new(SimConfig::default());
    let t0 = airborne(&mut sim);
    let r = sim.handle(t0, &header(), &command(MavCmd::MAV_CMD_NAV_LAND, [0.0; 7]));
    assert_eq!(ack(&r), Some(MavResult::MAV_RESULT_ACCEPTED));
    sim.step(t0 + ms(5000));
    assert!(sim.state().body.on_ground());
    assert!(sim.state().armed, "still armed right after touchdown");
    sim.step(t0 + ms(9000));
    assert!(!sim.state().armed, "COM_DISARM_LAND");
}

#[test]
fn rtl_returns_home_and_lands() {
    let cfg = SimConfig { rtl_altitude: 5.0, ..SimConfig::default() };
    let mut sim = Px4Sim::new(cfg);
    let mut t = airborne(&mut sim);
    for _ in 0..10 {
        t += ms(50);
        sim.handle(t, &header(), &setpoint([0.0; 3], 0.0));
    }
    sim.handle(t, &header(), &command(MavCmd::MAV_CMD_DO_SET_MODE, OFFBOARD));
    for _ in 0..100 {
        t += ms(50);
        sim.handle(t, &header(), &setpoint([0.0, 3.0, 0.0], 0.0));
    }
    assert!(sim.state().body.position_ned[1] > 10.0);
    let r = sim.handle(t, &header(), &command(MavCmd::MAV_CMD_NAV_RETURN_TO_LAUNCH, [0.0; 7]));
    assert_eq!(ack(&r), Some(MavResult::MAV_RESULT_ACCEPTED));
    sim.step(t + ms(30_000));
    let s = sim.state();
    assert!(s.body.on_ground() && s.body.position_ned[1].abs() < 1.0, "{:?}", s.body);
}

#[test]
fn ignores_other_targets_and_bad_setpoints() {
    let mut sim = Px4Sim::new(SimConfig::default());
    let mut other = command(MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, ARM);
    if let MavMessage::COMMAND_LONG(c) = &mut other {
        c.target_system = 7;
    }
    assert!(sim.handle(ms(0), &header(), &other).is_empty());
    assert!(!sim.state().armed);
    sim.handle(ms(1), &header(), &setpoint([f32::NAN, 0.0, 0.0], 0.0));
    let c = sim.state().counters;
    assert_eq!((c.other_target, c.rejected_setpoints, c.setpoints), (1, 1, 0));
}

#[test]
fn telemetry_rates() {
    let mut sim = Px4Sim::new(SimConfig::default());
    let mut counts = std::collections::HashMap::new();
    for k in 0..=1000u64 {
        for m in sim.poll_telemetry(ms(k * 10)) {
            *counts.entry(m.message_name()).or_insert(0) += 1;
        }
    }
    use cinedome_mav::mavlink::Message;
    let n = |name: &str| counts.get(name).copied().unwrap_or(0);
    // 10 s of sim time.
    assert!((10..=12).contains(&n("HEARTBEAT")), "{counts:?}");
    assert!((280..=320).contains(&n("LOCAL_POSITION_NED")), "{counts:?}");
    assert!((480..=520).contains(&n("ATTITUDE")), "{counts:?}");
    assert!((95..=110).contains(&n("GLOBAL_POSITION_INT")), "{counts:?}");
    assert!((18..=22).contains(&n("BATTERY_STATUS")), "{counts:?}");
}
