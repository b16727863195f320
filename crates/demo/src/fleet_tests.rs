//! `MavlinkVehicle` (crates/agent) against a `cinedome-sitl` vehicle over UDP loopback.

use std::time::Duration;

use cinedome_agent::vehicle_mav::MavlinkVehicle;
use cinedome_agent::{FlightAction, Vehicle, VehicleHealth, VelocityCommand};
use cinedome_coverage::geometry::Vec3;
use cinedome_sitl::spawn_vehicle;
use tokio::time::Instant;
use tokio_util::sync::CancellationToken;

use crate::config::DemoConfig;

/// Poll `cond` every 50 ms for up to `secs`, streaming `command` meanwhile.
async fn until(
    v: &mut MavlinkVehicle,
    secs: f64,
    command: VelocityCommand,
    mut cond: impl FnMut(&mut MavlinkVehicle) -> bool,
) -> bool {
    let end = Instant::now() + Duration::from_secs_f64(secs);
    while Instant::now() < end {
        v.send_velocity(&command).expect("finite setpoint accepted");
        if cond(v) {
            return true;
        }
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    false
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn mavlink_vehicle_flies_a_sitl_vehicle_in_world_enu() {
    let cfg = DemoConfig { n: 3, ..DemoConfig::default() };
    let i = 2;
    let spawn = cfg.spawn(i);
    let shutdown = CancellationToken::new();
    let mut v = MavlinkVehicle::connect(cfg.link(i), 3.0, shutdown.child_token())
        .await
        .expect("link opens on loopback");
    let port = v.handle().local_addr().expect("udp address");
    assert!(port.ip().is_loopback());
    assert_eq!(v.health(), VehicleHealth::Lost, "no heartbeat yet");
    assert!(v.perform(FlightAction::Start).is_err(), "no action without a vehicle");
    let sim = spawn_vehicle(cfg.vehicle(i), port, &shutdown).await.expect("sim vehicle");
    let hold = VelocityCommand::hold(0.0);
    // On the ground, connected: the spawn point in world ENU, not ready for setpoints.
    assert!(until(&mut v, 5.0, hold, |v| v.position().is_some()).await, "no position");
    let p0 = v.position().expect("position");
    assert!((p0 - spawn).norm() < 0.1, "world position {p0:?} vs spawn {spawn:?}");
    assert_eq!(v.health(), VehicleHealth::NotReady);
    // Start: arm, take off, OFFBOARD; then our setpoints fly it.
    v.perform(FlightAction::Start).expect("start handed to the link");
    let airborne = until(&mut v, 15.0, hold, |v| {
        v.health() == VehicleHealth::Ok && v.position().is_some_and(|p| p.z > 2.5)
    })
    .await;
    assert!(airborne, "not offboard at altitude: {:?}", v.handle().telemetry().borrow());
    let start = v.position().expect("position");
    // North at 1.5 m/s facing north (ENU yaw π/2) for ~2 s.
    let north =
        VelocityCommand { velocity: Vec3::new(0.0, 1.5, 0.0), yaw: std::f64::consts::FRAC_PI_2 };
    assert!(until(&mut v, 2.0, north, |_| false).await.eq(&false));
    let p = v.position().expect("position");
    assert!(p.y - start.y > 1.5, "moved north: {start:?} -> {p:?}");
    assert!((p.x - start.x).abs() < 0.4, "not east: {start:?} -> {p:?}");
    let yaw = v.handle().telemetry().borrow().attitude.expect("attitude").yaw_enu_rad;
    assert!((yaw - std::f64::consts::FRAC_PI_2).abs() < 0.3, "facing north: {yaw}");
    // A NaN setpoint is refused here and never reaches the vehicle.
    let bad = VelocityCommand { velocity: Vec3::new(f64::NAN, 0.0, 0.0), yaw: 0.0 };
    assert!(v.send_velocity(&bad).is_err());
    tokio::time::sleep(Duration::from_millis(100)).await;
    assert_eq!(sim.status().state.counters.rejected_setpoints, 0);
    // Land: the link leaves OFFBOARD and the vehicle comes down.
    v.perform(FlightAction::Land).expect("land handed to the link");
    let landed = until(&mut v, 15.0, hold, |v| {
        v.health() == VehicleHealth::NotReady && v.position().is_some_and(|p| p.z < 0.3)
    })
    .await;
    assert!(landed, "not landed: {:?}", v.position());
    // The vehicle dies: health goes Lost and positions stop.
    sim.kill().await;
    let lost = until(&mut v, 6.0, hold, |v| v.health() == VehicleHealth::Lost).await;
    assert!(lost, "link loss not reported");
    assert!(v.position().is_none(), "a position without a vehicle");
    shutdown.cancel();
}
