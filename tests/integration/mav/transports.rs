//! The stream and udpout transports: a TCP "autopilot" (ArduPilot SITL serves TCP 5760)
//! and a UDP listener (mavlink-router style endpoint), both on loopback.

use super::{agent_config, within};
use cinedome_mav::codec::{Decoder, Framing, encode_v2};
use cinedome_mav::mavlink::MavHeader;
use cinedome_mav::mavlink::dialects::ardupilotmega::{
    HEARTBEAT_DATA, MavAutopilot, MavMessage, MavModeFlag, MavState, MavType,
};
use cinedome_mav::{Autopilot, LinkHealth, Vehicle, VehicleConfig};
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::{TcpListener, UdpSocket};
use tokio_util::sync::CancellationToken;

fn ardupilot_heartbeat() -> Vec<u8> {
    encode_v2(
        MavHeader { system_id: 3, component_id: 1, sequence: 0 },
        &MavMessage::HEARTBEAT(HEARTBEAT_DATA {
            custom_mode: 5,
            mavtype: MavType::MAV_TYPE_QUADROTOR,
            autopilot: MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA,
            base_mode: MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
            system_status: MavState::MAV_STATE_STANDBY,
            mavlink_version: 3,
        }),
    )
}

fn is_our_heartbeat(bytes: &[u8], framing: Framing) -> bool {
    let mut d = Decoder::new(framing);
    d.push(bytes).iter().any(|f| {
        matches!(&f.message, MavMessage::HEARTBEAT(h) if h.mavtype == MavType::MAV_TYPE_ONBOARD_CONTROLLER)
            && f.header.system_id == 245
    })
}

#[tokio::test]
async fn tcpout_detects_ardupilot_from_a_byte_stream() {
    let listener = TcpListener::bind("127.0.0.1:0").await.expect("listener");
    let addr = listener.local_addr().expect("address");
    let shutdown = CancellationToken::new();
    let cfg = VehicleConfig { connection: format!("tcpout:{addr}"), ..agent_config() };
    let agent = within(2.0, "tcp connect", Vehicle::connect(cfg, shutdown.clone()))
        .await
        .expect("connects");
    let (mut stream, _) = within(2.0, "accept", listener.accept()).await.expect("accepted");
    // The heartbeat split in two writes, as a stream may deliver it.
    let hb = ardupilot_heartbeat();
    stream.write_all(&hb[..5]).await.expect("write");
    stream.flush().await.expect("flush");
    stream.write_all(&hb[5..]).await.expect("write");
    let t = within(2.0, "detected over TCP", agent.wait_connected()).await.expect("link alive");
    assert_eq!(
        (t.link, t.autopilot, t.system_id),
        (LinkHealth::Connected, Some(Autopilot::ArduPilot), Some(3))
    );
    let mut buf = vec![0u8; 1024];
    let n = within(2.0, "our heartbeat over TCP", stream.read(&mut buf)).await.expect("read");
    assert!(is_our_heartbeat(&buf[..n], Framing::Stream));
    // The autopilot drops the connection (e.g. SITL restarted): the link dials again.
    drop(stream);
    let (mut stream, _) =
        within(4.0, "reconnect over TCP", listener.accept()).await.expect("accepted again");
    let n = within(3.0, "our heartbeat on the new connection", stream.read(&mut buf))
        .await
        .expect("read");
    assert!(is_our_heartbeat(&buf[..n], Framing::Stream));
    shutdown.cancel();
}

#[tokio::test]
async fn udpout_sends_our_heartbeat_to_the_endpoint() {
    let endpoint = UdpSocket::bind("127.0.0.1:0").await.expect("endpoint");
    let addr = endpoint.local_addr().expect("address");
    let shutdown = CancellationToken::new();
    let cfg = VehicleConfig { connection: format!("udpout:{addr}"), ..agent_config() };
    let agent = Vehicle::connect(cfg, shutdown.clone()).await.expect("udpout opens");
    assert!(
        agent.local_addr().is_some_and(|a| a.ip().is_loopback()),
        "loopback target, loopback socket"
    );
    let mut buf = vec![0u8; 1024];
    let (n, from) =
        within(2.0, "heartbeat arrives", endpoint.recv_from(&mut buf)).await.expect("recv");
    assert!(is_our_heartbeat(&buf[..n], Framing::Datagram));
    // The endpoint answers as an autopilot: the link detects it.
    endpoint.send_to(&ardupilot_heartbeat(), from).await.expect("send");
    let t = within(2.0, "detected over udpout", agent.wait_connected()).await.expect("link alive");
    assert_eq!(t.autopilot, Some(Autopilot::ArduPilot));
    shutdown.cancel();
}
