//! Minimum separation through the core, on virtual time: live neighbours, ghosts of
//! dropped ones, coincident positions, and no effect beyond the influence distance.

use std::f64::consts::PI;

use cinedome_coverage::density::{DensityField, Hotspot};
use cinedome_coverage::geometry::{Spherical, Vec3};
use cinedome_wire::{AgentState, DensityUpdate, SCHEMA_VERSION};

use crate::config::{AgentConfig, AgentLaw};
use crate::core::{Agent, Tick};
use crate::loopback::LoopbackSwarm;
use crate::separation::approach_gain;

const T0: f64 = 1_000.0;
const DT: f64 = 0.1;

fn config() -> AgentConfig {
    let mut cfg = AgentConfig {
        law: AgentLaw::Lloyd,
        auto_start: true,
        rate_hz: 10.0,
        ..AgentConfig::default()
    };
    cfg.gains.kappa = 2.0;
    cfg.limits.max_speed = 5.0;
    cfg.limits.max_vertical_speed = 5.0;
    cfg.limits.min_altitude = -100.0;
    cfg
}

fn on_dome(polar: f64, azimuth: f64) -> Vec3 {
    Spherical { polar, azimuth }.unit() * 8.0
}

/// The state agent `id` at `x` publishes at `now` (what a neighbour would receive).
fn state_of(id: u32, x: Vec3, now: f64) -> AgentState {
    let mut a = Agent::new(id, config()).unwrap();
    a.on_own_position(x, now).unwrap();
    a.tick(now).state
}

fn tick_at(a: &mut Agent, x: Vec3, now: f64) -> Tick {
    a.on_own_position(x, now).unwrap();
    a.tick(now)
}

/// Two agents on opposite sides of a narrow hot spot at the pole: each one's centroid is
/// at the shared boundary, so coverage flies them head-on into each other. κ is high so
/// that coverage (saturated at 5 m/s) overpowers the 2 m/s repulsion down to
/// min-distance: the hard part of the barrier is what stops them. Returns the closest
/// they came.
fn head_on_through_a_hot_spot(separation: bool) -> f64 {
    let mut cfg = config();
    cfg.gains.kappa = 8.0;
    cfg.separation.enabled = separation;
    let xs = vec![on_dome(0.5, 0.0), on_dome(0.5, PI)];
    let mut swarm = LoopbackSwarm::new(&cfg, xs, T0).unwrap();
    let hot = Hotspot::fixed(Spherical { polar: 0.0, azimuth: 0.0 }, 0.3, 10.0);
    let field = DensityField { floor: 0.0, hotspots: vec![hot] };
    swarm.broadcast_density(&DensityUpdate {
        schema: SCHEMA_VERSION,
        version: 1,
        epoch: T0,
        field,
    });
    let mut closest = f64::INFINITY;
    for _ in 0..150 {
        swarm.step(DT);
        closest = closest.min((swarm.positions[0] - swarm.positions[1]).norm());
        for t in swarm.last_ticks.iter().flatten() {
            assert!(t.command.velocity.iter().all(|c| c.is_finite()));
        }
    }
    closest
}

#[test]
fn two_agents_flown_head_on_by_coverage_never_come_within_the_minimum_distance() {
    let d_min = config().separation.min_distance;
    let without = head_on_through_a_hot_spot(false);
    assert!(without < d_min - 0.5, "the scenario must collide without separation: {without} m");
    let with = head_on_through_a_hot_spot(true);
    assert!(with >= d_min - 1e-6, "came to {with} m (min-distance {d_min} m)");
    assert!(with < d_min + 0.1, "held apart by more than the barrier: {with} m");
}

#[test]
fn a_dropped_neighbour_is_avoided_for_ghost_hold_then_forgotten() {
    let mut cfg = config();
    cfg.separation.ghost_hold = 3.0;
    let x = on_dome(0.6, 0.3);
    let mut a = Agent::new(1, cfg.clone()).unwrap();
    // The same agent that never heard the neighbour.
    let mut reference = Agent::new(1, cfg.clone()).unwrap();
    let v0 = tick_at(&mut reference, x, T0).command.velocity;
    assert!(v0.norm() > 1.0, "a lone agent heads for its centroid: {v0:?}");
    // A neighbour 2 m ahead on that course, heard once, then silent (its link died).
    let ahead = x + v0.normalize() * 2.0;
    a.on_neighbour_state(state_of(2, ahead, T0), T0).unwrap();
    tick_at(&mut a, x, T0);
    let sep = &cfg.separation;
    let alpha = approach_gain(sep, cfg.limits.max_speed, cfg.period());
    let allowed = alpha * (2.0 - sep.min_distance);
    assert!(v0.norm() > allowed + 0.5, "the reference must fly at the ghost: {v0:?}");

    let mut dropped_at = None;
    let (mut ghost_ticks, mut forgotten_ticks) = (0, 0);
    for k in 1..=60 {
        let now = T0 + f64::from(k) * DT;
        let t = tick_at(&mut a, x, now);
        let r = tick_at(&mut reference, x, now);
        if dropped_at.is_none() && a.heard().is_empty() {
            assert!(now - T0 > cfg.timeouts.neighbour, "dropped before the timeout");
            dropped_at = Some(now);
        }
        let Some(at) = dropped_at else { continue };
        if now - at < sep.ghost_hold - DT / 2.0 {
            ghost_ticks += 1;
            assert_eq!(a.ghosts(), vec![2], "at {:.1} s after the drop", now - at);
            let approach = t.command.velocity.dot(&v0.normalize());
            assert!(approach <= allowed + 1e-9, "flies at the ghost at {approach} m/s");
            assert_ne!(t.command, r.command);
        } else if now - at > sep.ghost_hold + DT / 2.0 {
            forgotten_ticks += 1;
            assert!(a.ghosts().is_empty(), "{:.1} s after the drop", now - at);
            assert_eq!(t.command, r.command, "a forgotten ghost leaves no trace");
        }
    }
    assert!(ghost_ticks >= 25 && forgotten_ticks >= 10, "{ghost_ticks} {forgotten_ticks}");
    let c = a.counters();
    assert_eq!((c.ghosts_added, c.ghosts_forgotten, c.leaves), (1, 1, 1));
    assert!(c.separation_interventions >= 25, "{c:?}");
    assert_eq!(reference.counters().separation_interventions, 0);
}

#[test]
fn a_neighbour_whose_token_goes_is_a_ghost_until_it_is_heard_again() {
    let x = on_dome(0.6, 0.3);
    let y = x + Vec3::new(1.0, 0.5, 0.0);
    let mut a = Agent::new(1, config()).unwrap();
    a.on_neighbour_state(state_of(2, y, T0), T0).unwrap();
    a.on_neighbour_left(2, T0 + 0.05);
    assert!(a.heard().is_empty());
    assert_eq!(a.ghosts(), vec![2]);
    let t = tick_at(&mut a, x, T0 + DT);
    let away = (x - y).normalize();
    assert!(t.command.velocity.dot(&away) > 1.0, "inside min-distance of a ghost: moves away");
    assert_eq!(a.counters().separation_breaches, 1);
    // It comes back: a live neighbour again, no longer a ghost.
    a.on_neighbour_state(state_of(2, y, T0 + 0.15), T0 + 0.15).unwrap();
    assert_eq!((a.heard(), a.ghosts()), (vec![2], vec![]));
    // With ghost-hold = 0 a dropped agent is forgotten at once.
    let mut cfg = config();
    cfg.separation.ghost_hold = 0.0;
    let mut b = Agent::new(1, cfg).unwrap();
    b.on_neighbour_state(state_of(2, y, T0), T0).unwrap();
    b.on_neighbour_left(2, T0 + 0.05);
    assert!(b.ghosts().is_empty() && b.counters().ghosts_added == 0);
}

#[test]
fn coincident_agents_get_finite_commands_that_split_them() {
    let x = on_dome(0.5, 1.0);
    let mut a1 = Agent::new(1, config()).unwrap();
    let mut a2 = Agent::new(2, config()).unwrap();
    let s1 = tick_at(&mut a1, x, T0).state;
    let s2 = tick_at(&mut a2, x, T0).state;
    a1.on_neighbour_state(s2, T0).unwrap();
    a2.on_neighbour_state(s1, T0).unwrap();
    // Ticked at the states' own time: no extrapolation, the positions coincide exactly.
    let v1 = tick_at(&mut a1, x, T0).command.velocity;
    let v2 = tick_at(&mut a2, x, T0).command.velocity;
    for v in [v1, v2] {
        assert!(v.iter().all(|c| c.is_finite()) && v.norm() > 1.0, "{v:?}");
    }
    assert!(v1.x > 0.0 && v2.x < 0.0, "the smaller id goes east: {v1:?} {v2:?}");
    assert_eq!(a1.counters().separation_breaches, 1);
}

#[test]
fn beyond_the_influence_distance_the_command_is_identical_to_no_separation() {
    let x = on_dome(0.6, 0.3);
    let mut off = config();
    off.separation.enabled = false;
    let check = |y: Vec3| {
        let mut on = Agent::new(1, config()).unwrap();
        let mut without = Agent::new(1, off.clone()).unwrap();
        for a in [&mut on, &mut without] {
            a.on_neighbour_state(state_of(2, y, T0), T0).unwrap();
        }
        let (t_on, t_off) = (tick_at(&mut on, x, T0 + DT), tick_at(&mut without, x, T0 + DT));
        (t_on, t_off, on.counters().separation_interventions)
    };
    // 5 m away (its state extrapolated by its own velocity for 0.1 s stays beyond 3 m).
    let far = x + Vec3::new(0.0, 5.0, 0.0);
    let (t_on, t_off, n) = check(far);
    assert_eq!(t_on, t_off, "separation changed a command with nobody within reach");
    assert_eq!(n, 0);
    // The same neighbour 2 m away does change it.
    let (t_on, t_off, n) = check(x + Vec3::new(0.0, 2.0, 0.0));
    assert_ne!(t_on.command, t_off.command);
    assert_eq!(n, 1);
}
