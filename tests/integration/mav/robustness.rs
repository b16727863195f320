//! Garbage, wrong CRCs and strangers on the vehicle's port: ignored, counted, never acted on.

use super::{agent_config, sim_config, within};
use cinedome_mav::codec::encode_v2;
use cinedome_mav::mavlink::MavHeader;
use cinedome_mav::mavlink::dialects::ardupilotmega::{
    COMMAND_ACK_DATA, COMMAND_LONG_DATA, HEARTBEAT_DATA, LOCAL_POSITION_NED_DATA, MavAutopilot,
    MavCmd, MavMessage, MavModeFlag, MavResult, MavState, MavType,
};
use cinedome_mav::{LinkHealth, Vehicle};
use cinedome_sitl::spawn_vehicle;
use std::time::Duration;
use tokio::net::UdpSocket;
use tokio_util::sync::CancellationToken;

fn header(system_id: u32) -> MavHeader {
    MavHeader { system_id, component_id: 1, sequence: 0 }
}

fn armed_offboard_heartbeat() -> MavMessage {
    MavMessage::HEARTBEAT(HEARTBEAT_DATA {
        custom_mode: 0x0006_0000,
        mavtype: MavType::MAV_TYPE_QUADROTOR,
        autopilot: MavAutopilot::MAV_AUTOPILOT_PX4,
        base_mode: MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
            | MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED,
        system_status: MavState::MAV_STATE_ACTIVE,
        mavlink_version: 3,
    })
}

fn far_up(system_id: u32) -> Vec<u8> {
    encode_v2(
        header(system_id),
        &MavMessage::LOCAL_POSITION_NED(LOCAL_POSITION_NED_DATA {
            time_boot_ms: 1,
            x: 0.0,
            y: 0.0,
            z: -100.0,
            vx: 0.0,
            vy: 0.0,
            vz: 0.0,
        }),
    )
}

#[tokio::test]
async fn malformed_frames_and_other_systems_are_ignored_and_counted() {
    let shutdown = CancellationToken::new();
    let agent = Vehicle::connect(agent_config(), shutdown.clone()).await.expect("udpin opens");
    let port = agent.local_addr().expect("address");
    let sim = spawn_vehicle(sim_config(), port, &shutdown).await.expect("sim starts");
    within(3.0, "connected", agent.wait_connected()).await.expect("link alive");
    let before = agent.counters();

    let rogue = UdpSocket::bind("127.0.0.1:0").await.expect("rogue socket");
    let mut bad_crc = far_up(1);
    let n = bad_crc.len();
    bad_crc[n - 1] ^= 0x5a;
    let truncated = far_up(1)[..12].to_vec();
    let datagrams: Vec<Vec<u8>> = vec![
        b"definitely not mavlink".to_vec(),
        bad_crc,
        truncated,
        // Another system on the same port claiming to be an armed PX4 in OFFBOARD, 100 m up,
        // and acknowledging an arm command we never got an answer to.
        encode_v2(header(42), &armed_offboard_heartbeat()),
        far_up(42),
        encode_v2(
            header(42),
            &MavMessage::COMMAND_ACK(COMMAND_ACK_DATA {
                command: MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
                result: MavResult::MAV_RESULT_ACCEPTED,
            }),
        ),
    ];
    for d in &datagrams {
        rogue.send_to(d, port).await.expect("loopback send");
    }
    // Also aim a wrong-CRC frame and a command for another system at the sim vehicle.
    let mut arm_other = encode_v2(
        header(245),
        &MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
            param1: 1.0,
            param2: 0.0,
            param3: 0.0,
            param4: 0.0,
            param5: 0.0,
            param6: 0.0,
            param7: 0.0,
            command: MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
            target_system: 7,
            target_component: 1,
            confirmation: 0,
        }),
    );
    rogue.send_to(&arm_other, sim.local_addr).await.expect("loopback send");
    let m = arm_other.len();
    arm_other[m - 2] ^= 0xff;
    rogue.send_to(&arm_other, sim.local_addr).await.expect("loopback send");

    // Nothing comes back to the stranger: the link replies only to its vehicle's address.
    let mut buf = [0u8; 512];
    let got = tokio::time::timeout(Duration::from_millis(1200), rogue.recv_from(&mut buf)).await;
    assert!(got.is_err(), "the agent must not learn a stranger's address: {got:?}");

    let c = agent.counters();
    assert!(c.garbage_bytes > before.garbage_bytes, "{c:?}");
    assert_eq!(c.bad_crc - before.bad_crc, 1, "{c:?}");
    assert!(c.malformed > before.malformed, "{c:?}");
    assert!(c.other_system - before.other_system >= 3, "{c:?}");
    let t = agent.telemetry().borrow().clone();
    assert_eq!((t.link, t.system_id, t.armed), (LinkHealth::Connected, Some(1), false), "{t:?}");
    assert!(
        t.altitude_above_home_m.is_some_and(|a| a < 1.0),
        "stranger's position never used: {t:?}"
    );
    assert_eq!(t.mode_name, "AUTO.LOITER");
    let s = sim.status();
    assert!(!s.state.armed, "the sim ignored an arm command for system 7");
    assert_eq!((s.state.counters.other_target, s.decode.bad_crc), (1, 1), "{s:?}");
    shutdown.cancel();
}
