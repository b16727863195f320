//! The sans-I/O link against the sans-I/O sim, through real MAVLink bytes, in virtual time:
//! a whole flight in milliseconds of wall time, bit-for-bit repeatable.

use cinedome_mav::codec::{Decoder, Framing, encode_v2};
use cinedome_mav::link::{Link, LinkEvent, Request, VelocityCommand};
use cinedome_mav::{Phase, VehicleConfig};
use cinedome_sitl::Px4Sim;
use std::time::{Duration, Instant};

/// Link and sim joined by byte pipes; 10 ms steps.
pub struct VirtualLoop {
    pub link: Link,
    pub sim: Px4Sim,
    agent_rx: Decoder,
    sim_rx: Decoder,
    base: Instant,
    pub t: Duration,
    /// Every frame the link sent, as bytes (for the pymavlink check).
    pub sent_bytes: Vec<Vec<u8>>,
    pub done: Vec<Result<(), cinedome_mav::VehicleError>>,
    seq: u8,
}

impl VirtualLoop {
    pub fn new(cfg: VehicleConfig) -> Self {
        let base = Instant::now();
        VirtualLoop {
            link: Link::new(cfg, base),
            sim: Px4Sim::new(super::sim_config()),
            agent_rx: Decoder::new(Framing::Datagram),
            sim_rx: Decoder::new(Framing::Datagram),
            base,
            t: Duration::ZERO,
            sent_bytes: Vec::new(),
            done: Vec::new(),
            seq: 0,
        }
    }

    pub fn now(&self) -> Instant {
        self.base + self.t
    }

    pub fn step(&mut self) {
        self.t += Duration::from_millis(10);
        let now = self.now();
        for m in self.sim.poll_telemetry(self.t) {
            let bytes = encode_v2(self.sim.header(), &m);
            for f in self.agent_rx.push(&bytes) {
                self.link.handle_frame(&f, now);
            }
        }
        self.link.handle_timeout(now);
        while let Some(m) = self.link.poll_transmit() {
            let mut h = self.link.own_header();
            h.sequence = self.seq;
            self.seq = self.seq.wrapping_add(1);
            let bytes = encode_v2(h, &m);
            for f in self.sim_rx.push(&bytes) {
                for reply in self.sim.handle(self.t, &f.header, &f.message) {
                    let rb = encode_v2(self.sim.header(), &reply);
                    for rf in self.agent_rx.push(&rb) {
                        self.link.handle_frame(&rf, now);
                    }
                }
            }
            self.sent_bytes.push(bytes);
        }
        while let Some(LinkEvent::Done { result, .. }) = self.link.poll_event() {
            self.done.push(result);
        }
    }

    pub fn run_for(&mut self, secs: f64) {
        let end = self.t + Duration::from_secs_f64(secs);
        while self.t < end {
            self.step();
        }
    }

    pub fn run_until(&mut self, max_secs: f64, mut pred: impl FnMut(&Self) -> bool) -> bool {
        let end = self.t + Duration::from_secs_f64(max_secs);
        while self.t < end {
            if pred(self) {
                return true;
            }
            self.step();
        }
        pred(self)
    }

    pub fn command(&mut self, velocity_enu: [f64; 3], yaw_enu_rad: f64) {
        let now = self.now();
        self.link.set_velocity(VelocityCommand { velocity_enu, yaw_enu_rad, at: now }, now);
    }
}

/// Connect, start, reach OFFBOARD.
pub fn flying_loop() -> VirtualLoop {
    let mut l = VirtualLoop::new(super::agent_config());
    assert!(l.run_until(2.0, |l| l.link.telemetry().system_id == Some(1)), "PX4 detected");
    l.link.handle_request(1, Request::Start { altitude_m: 4.0 }, l.now());
    assert!(l.run_until(10.0, |l| !l.done.is_empty()), "start finished");
    assert!(matches!(l.done.pop(), Some(Ok(()))));
    assert_eq!(l.link.telemetry().phase, Phase::Offboard);
    l
}

#[test]
fn whole_flight_in_virtual_time_onto_a_point_and_home() {
    let wall = std::time::Instant::now();
    let mut l = flying_loop();
    // A simple P controller toward world ENU (10, 5, 6), facing the origin.
    let goal = [10.0, 5.0, 6.0];
    for _ in 0..(20 * 20) {
        let p = l.link.telemetry().position_enu.expect("position");
        let v = [(goal[0] - p[0]) * 0.8, (goal[1] - p[1]) * 0.8, (goal[2] - p[2]) * 0.8];
        let yaw = (-p[1]).atan2(-p[0]);
        l.command(v, yaw);
        l.run_for(0.05);
    }
    let p = l.link.telemetry().position_enu.expect("position");
    let err =
        ((p[0] - goal[0]).powi(2) + (p[1] - goal[1]).powi(2) + (p[2] - goal[2]).powi(2)).sqrt();
    assert!(err < 0.3, "reached the goal: {p:?}");
    // The sim's NED frame agrees with our ENU view.
    let s = l.sim.state();
    assert!(
        (s.body.position_ned[0] - 5.0).abs() < 0.3 && (s.body.position_ned[1] - 10.0).abs() < 0.3
    );
    assert!((s.body.altitude() - 6.0).abs() < 0.3);
    // Return to launch: the vehicle comes home and lands.
    l.link.handle_request(2, Request::ReturnToLaunch, l.now());
    assert!(l.run_until(60.0, |l| !l.sim.state().armed), "landed and disarmed");
    let s = l.sim.state();
    assert!(s.body.position_ned[0].hypot(s.body.position_ned[1]) < 1.0, "{:?}", s.body);
    assert!(wall.elapsed() < Duration::from_secs(5), "virtual time is fast: {:?}", wall.elapsed());
}

#[test]
fn geofence_and_floor_hold_against_a_runaway_caller() {
    let mut cfg = super::agent_config();
    cfg.limits.geofence =
        Some(cinedome_mav::Geofence::Box { min_enu: [-5.0, -5.0, 0.0], max_enu: [5.0, 5.0, 8.0] });
    let mut l = VirtualLoop::new(cfg);
    assert!(l.run_until(2.0, |l| l.link.telemetry().system_id == Some(1)));
    l.link.handle_request(1, Request::Start { altitude_m: 3.0 }, l.now());
    assert!(l.run_until(10.0, |l| !l.done.is_empty()));
    // The caller insists on flying east and down at full speed for 10 s.
    for _ in 0..200 {
        l.command([20.0, 0.0, -20.0], 0.0);
        l.run_for(0.05);
    }
    let p = l.link.telemetry().position_enu.expect("position");
    assert!(p[0] <= 5.2, "fence held: {p:?}");
    assert!(p[2] >= 0.9, "floor held (min-altitude 1 m): {p:?}");
    let c = l.link.counters();
    assert!(c.fence_limited > 0 && c.altitude_limited > 0 && c.speed_clamped > 0, "{c:?}");
}
