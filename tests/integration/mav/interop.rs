#![allow(clippy::float_cmp)] // pymavlink returns the exact floats we sent
//! pymavlink (an independent MAVLink implementation) decodes what we send, and we decode
//! what it builds. Needs `$CINEDOME_PYTHON` with pymavlink 2.4.50: `tests/run.sh` sets it.

use super::virtual_time::flying_loop;
use cinedome_mav::codec::{Decoder, Framing};
use cinedome_mav::mavlink::dialects::ardupilotmega::{
    MavAutopilot, MavCmd, MavFrame, MavMessage, MavResult,
};
use serde_json::Value;
use std::path::PathBuf;
use std::process::Command;

fn python() -> String {
    match std::env::var("CINEDOME_PYTHON") {
        Ok(p) if !p.is_empty() => p,
        _ => panic!(
            "CINEDOME_PYTHON is not set: run the tests through tests/run.sh, which creates a venv with pymavlink==2.4.50 and sets it"
        ),
    }
}

fn script() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("integration/py/mav_interop.py")
}

fn run_python(args: &[&str]) -> String {
    let out =
        Command::new(python()).arg(script()).args(args).output().expect("CINEDOME_PYTHON runs");
    assert!(
        out.status.success(),
        "pymavlink script failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).expect("utf-8 output")
}

fn num(v: &Value, key: &str) -> f64 {
    v.get(key).and_then(Value::as_f64).unwrap_or(f64::NAN)
}

#[test]
fn pymavlink_decodes_our_heartbeat_commands_and_setpoints() {
    let mut l = flying_loop();
    l.run_for(0.2);
    // East 1, north 2, up 0.5 m/s, facing north: NED (2, 1, -0.5), yaw 0.
    l.command([1.0, 2.0, 0.5], std::f64::consts::FRAC_PI_2);
    l.run_for(0.02);
    let path =
        std::env::temp_dir().join(format!("cinedome-mav-interop-{}.bin", std::process::id()));
    std::fs::write(&path, l.sent_bytes.concat()).expect("temp file");
    let out = run_python(&["decode", path.to_str().expect("utf-8 path")]);
    let _ = std::fs::remove_file(&path);
    let msgs: Vec<Value> =
        out.lines().map(|l| serde_json::from_str(l).expect("json line")).collect();
    let last = msgs.last().expect("summary line");
    assert_eq!(num(last, "bad"), 0.0, "pymavlink rejected some of our bytes");
    let of_type = |t: &str| -> Vec<&Value> {
        msgs.iter().filter(|m| m.get("mavpackettype").and_then(Value::as_str) == Some(t)).collect()
    };
    assert_eq!(
        of_type("HEARTBEAT").len()
            + of_type("COMMAND_LONG").len()
            + of_type("SET_POSITION_TARGET_LOCAL_NED").len(),
        msgs.len() - 1
    );

    let hbs = of_type("HEARTBEAT");
    let hb = hbs.first().expect("a heartbeat");
    assert_eq!(
        (num(hb, "type"), num(hb, "autopilot")),
        (18.0, 8.0),
        "MAV_TYPE_ONBOARD_CONTROLLER, MAV_AUTOPILOT_INVALID"
    );
    assert_eq!(
        (num(hb, "_sysid"), num(hb, "_compid"), num(hb, "mavlink_version")),
        (245.0, 191.0, 3.0)
    );

    let cmds = of_type("COMMAND_LONG");
    let arm = cmds.iter().find(|c| num(c, "command") == 400.0).expect("ARM_DISARM");
    assert_eq!(
        (num(arm, "param1"), num(arm, "target_system"), num(arm, "target_component")),
        (1.0, 1.0, 1.0)
    );
    assert!(cmds.iter().any(|c| num(c, "command") == 22.0), "NAV_TAKEOFF");
    let mode = cmds.iter().find(|c| num(c, "command") == 176.0).expect("DO_SET_MODE");
    assert_eq!((num(mode, "param1"), num(mode, "param2")), (1.0, 6.0), "custom mode, PX4 OFFBOARD");

    let sps = of_type("SET_POSITION_TARGET_LOCAL_NED");
    let sp = sps.last().expect("a setpoint");
    assert_eq!(num(sp, "type_mask"), f64::from(0x09C7));
    assert_eq!(num(sp, "coordinate_frame"), 1.0, "MAV_FRAME_LOCAL_NED");
    assert_eq!((num(sp, "vx"), num(sp, "vy"), num(sp, "vz")), (2.0, 1.0, -0.5));
    assert!(num(sp, "yaw").abs() < 1e-6);
    assert_eq!((num(sp, "target_system"), num(sp, "target_component")), (1.0, 1.0));
}

#[test]
fn we_decode_frames_pymavlink_builds() {
    let out = run_python(&["encode"]);
    let mut decoder = Decoder::new(Framing::Datagram);
    let mut msgs = Vec::new();
    for line in out.lines() {
        let bytes: Vec<u8> = (0..line.len())
            .step_by(2)
            .map(|i| u8::from_str_radix(&line[i..i + 2], 16).expect("hex"))
            .collect();
        msgs.extend(decoder.push(&bytes));
    }
    let c = decoder.counters();
    assert_eq!((c.frames_ok, c.bad_crc, c.malformed, c.parse_error), (6, 0, 0, 0), "{c:?}");
    assert!(msgs.iter().all(|f| f.header.system_id == 1 && f.header.component_id == 1));
    let m: Vec<&MavMessage> = msgs.iter().map(|f| &f.message).collect();
    match m[0] {
        MavMessage::HEARTBEAT(h) => {
            assert_eq!(
                (h.autopilot, h.custom_mode),
                (MavAutopilot::MAV_AUTOPILOT_PX4, 0x0006_0000)
            );
        }
        other => panic!("expected HEARTBEAT, got {other:?}"),
    }
    match m[1] {
        MavMessage::COMMAND_ACK(a) => {
            assert_eq!(
                (a.command, a.result),
                (MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, MavResult::MAV_RESULT_ACCEPTED)
            );
        }
        other => panic!("expected COMMAND_ACK, got {other:?}"),
    }
    match m[2] {
        MavMessage::LOCAL_POSITION_NED(p) => {
            assert_eq!((p.x, p.y, p.z, p.vz), (1.5, -2.0, -10.0, -0.75))
        }
        other => panic!("expected LOCAL_POSITION_NED, got {other:?}"),
    }
    match m[3] {
        MavMessage::GLOBAL_POSITION_INT(g) => assert_eq!(
            (g.lat, g.lon, g.relative_alt, g.hdg),
            (473_977_420, 85_455_940, 10_000, 9000)
        ),
        other => panic!("expected GLOBAL_POSITION_INT, got {other:?}"),
    }
    match m[4] {
        MavMessage::ATTITUDE(a) => assert_eq!((a.roll, a.pitch, a.yaw), (0.1, -0.2, 1.0)),
        other => panic!("expected ATTITUDE, got {other:?}"),
    }
    match m[5] {
        MavMessage::SET_POSITION_TARGET_LOCAL_NED(s) => {
            assert_eq!(
                (s.type_mask.bits(), s.coordinate_frame),
                (0x09C7, MavFrame::MAV_FRAME_LOCAL_NED)
            );
            assert_eq!((s.vx, s.vy, s.vz, s.yaw), (2.0, 1.0, -0.5, 0.0));
        }
        other => panic!("expected SET_POSITION_TARGET_LOCAL_NED, got {other:?}"),
    }
}
