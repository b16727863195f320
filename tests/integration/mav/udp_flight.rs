//! Fly a simulated PX4 over real UDP on loopback.

use super::{agent_config, sim_config, telemetry_until, within};
use cinedome_mav::autopilot::px4_mode_name;
use cinedome_mav::{Autopilot, FlightMode, LinkHealth, Phase, Vehicle, VehicleHandle};
use cinedome_sitl::{SimVehicleHandle, spawn_vehicle};
use std::time::Duration;
use tokio::time::Instant;
use tokio_util::sync::CancellationToken;

async fn agent_and_sim(shutdown: &CancellationToken) -> (VehicleHandle, SimVehicleHandle) {
    let agent = within(2.0, "connect", Vehicle::connect(agent_config(), shutdown.child_token()))
        .await
        .expect("udpin opens");
    let port = agent.local_addr().expect("UDP socket has an address");
    assert!(port.ip().is_loopback());
    let sim = spawn_vehicle(sim_config(), port, shutdown).await.expect("sim vehicle starts");
    (agent, sim)
}

/// Send `velocity_enu` (facing `yaw`) at 20 Hz for `secs`.
async fn command_for(agent: &VehicleHandle, velocity_enu: [f64; 3], yaw: f64, secs: f64) {
    let end = Instant::now() + Duration::from_secs_f64(secs);
    let mut tick = tokio::time::interval(Duration::from_millis(50));
    while Instant::now() < end {
        tick.tick().await;
        agent.set_velocity(velocity_enu, yaw, Instant::now());
    }
}

async fn fly_into_offboard(agent: &VehicleHandle) {
    let t = within(3.0, "vehicle heartbeat", agent.wait_connected()).await.expect("link alive");
    assert_eq!(
        (t.autopilot, t.system_id),
        (Some(Autopilot::Px4), Some(1)),
        "PX4 detected with its system id"
    );
    within(10.0, "start (arm, take off, OFFBOARD)", agent.start(3.0))
        .await
        .expect("start succeeds");
    let t = agent.telemetry().borrow().clone();
    assert!(t.armed);
    assert_eq!(t.phase, Phase::Offboard);
    assert!(t.altitude_above_home_m.is_some_and(|a| a > 2.5), "{t:?}");
}

#[tokio::test]
async fn flies_sim_vehicle_where_commanded_then_its_failsafe_engages_when_the_agent_stops() {
    let shutdown = CancellationToken::new();
    let (agent, sim) = agent_and_sim(&shutdown).await;
    fly_into_offboard(&agent).await;
    let mut rx = agent.telemetry();
    telemetry_until(&mut rx, 2.0, "OFFBOARD in heartbeat", |t| {
        t.mode == Some(FlightMode::Offboard)
    })
    .await;
    let start = rx.borrow().position_enu.expect("position known");
    // A caller bug: NaN and infinity. They must never reach the vehicle.
    agent.set_velocity([f64::NAN, 0.0, f64::INFINITY], f64::NAN, Instant::now());
    tokio::time::sleep(Duration::from_millis(60)).await;
    // East at 2 m/s, facing east (ENU yaw 0), for 2 s.
    command_for(&agent, [2.0, 0.0, 0.0], 0.0, 2.0).await;
    assert!(agent.counters().setpoints_non_finite >= 1);
    assert_eq!(
        sim.status().state.counters.rejected_setpoints,
        0,
        "no NaN setpoint ever left the link"
    );
    assert!(sim.status().state.counters.setpoints > 40);
    let t = rx.borrow().clone();
    let p = t.position_enu.expect("position");
    assert!(p[0] - start[0] > 2.0, "moved east: {start:?} -> {p:?}");
    assert!((p[1] - start[1]).abs() < 0.3, "not north: {start:?} -> {p:?}");
    let v = t.velocity_enu.expect("velocity");
    assert!((v[0] - 2.0).abs() < 0.3, "{v:?}");
    let yaw = t.attitude.expect("attitude").yaw_enu_rad;
    assert!(yaw.abs() < 0.2, "facing east: {yaw}");
    // The sim agrees (its local frame is NED: east is y).
    let s = sim.status().state;
    assert!(s.body.position_ned[1] > 2.0, "{:?}", s.body);
    assert_eq!(px4_mode_name(s.custom_mode), "OFFBOARD");
    // Stop the agent: no more setpoints; PX4's offboard-loss failsafe (COM_OF_LOSS_T) holds.
    agent.shutdown();
    within(2.0, "agent task ends", agent.closed()).await;
    let mut status = sim.watch();
    within(
        2.0,
        "offboard-loss failsafe",
        status.wait_for(|s| px4_mode_name(s.state.custom_mode) == "AUTO.LOITER"),
    )
    .await
    .expect("sim alive");
    assert_eq!(sim.status().state.counters.offboard_losses, 1);
    shutdown.cancel();
}

#[tokio::test]
async fn watchdog_streams_zero_then_holds_when_commands_go_stale() {
    let shutdown = CancellationToken::new();
    let (agent, sim) = agent_and_sim(&shutdown).await;
    fly_into_offboard(&agent).await;
    command_for(&agent, [0.0, 1.5, 0.0], 1.0, 1.0).await;
    // The caller goes silent (but the link keeps running).
    let mut status = sim.watch();
    within(
        3.0,
        "watchdog hold",
        status.wait_for(|s| px4_mode_name(s.state.custom_mode) == "AUTO.LOITER"),
    )
    .await
    .expect("sim alive");
    let s = sim.status().state;
    assert_eq!(
        s.counters.offboard_losses, 0,
        "the link held the vehicle itself; PX4 never lost setpoints"
    );
    let c = agent.counters();
    assert_eq!((c.watchdog_zero, c.watchdog_actions), (1, 1));
    let mut rx = agent.telemetry();
    telemetry_until(&mut rx, 2.0, "phase idle after hold", |t| t.phase == Phase::Idle).await;
    // Explicit land: the vehicle comes down and disarms.
    within(3.0, "land", agent.land()).await.expect("land accepted");
    telemetry_until(&mut rx, 10.0, "landed and disarmed", |t| !t.armed).await;
    shutdown.cancel();
}

#[tokio::test]
async fn reports_link_lost_when_the_vehicle_dies_and_reconnects_when_it_returns() {
    let shutdown = CancellationToken::new();
    let (agent, sim) = agent_and_sim(&shutdown).await;
    let mut rx = agent.telemetry();
    within(3.0, "connected", agent.wait_connected()).await.expect("link alive");
    sim.kill().await;
    let t = telemetry_until(&mut rx, 3.0, "link lost", |t| t.link == LinkHealth::Lost).await;
    assert_eq!(t.phase, Phase::Lost);
    assert!(
        matches!(agent.hold().await, Err(cinedome_mav::VehicleError::NotConnected)),
        "no commanding while lost"
    );
    // The vehicle comes back (new process, new source port, same system id).
    let port = agent.local_addr().expect("address");
    let sim2 = spawn_vehicle(sim_config(), port, &shutdown).await.expect("sim restarts");
    assert_ne!(sim2.local_addr, sim.local_addr);
    let t = telemetry_until(&mut rx, 3.0, "reconnected", |t| t.link == LinkHealth::Connected).await;
    assert_eq!(t.system_id, Some(1));
    let c = agent.counters();
    assert_eq!((c.link_losses, c.reconnects), (1, 1));
    // And it is flyable again: replies go to the new address.
    within(10.0, "start after reconnect", agent.start(2.0)).await.expect("start succeeds");
    shutdown.cancel();
}
