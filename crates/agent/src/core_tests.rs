//! The core on virtual time: no network, no clock.

use cinedome_coverage::density::{DensityField, Hotspot};
use cinedome_coverage::geometry::{Spherical, Vec3};
use cinedome_wire::{
    CommandKind, DensityUpdate, InputHealth, Mode, SCHEMA_VERSION, SwarmCommand, Target, WireError,
};

use crate::config::{AgentConfig, AgentLaw, LostTargetAction};
use crate::core::Agent;
use crate::counters::Channel;
use crate::loopback::LoopbackSwarm;
use crate::vehicle::FlightAction;

const T0: f64 = 1_000.0;

fn config(law: AgentLaw) -> AgentConfig {
    let mut cfg = AgentConfig { law, auto_start: true, rate_hz: 10.0, ..AgentConfig::default() };
    cfg.gains.kappa = 2.0;
    cfg.gains.kappa_n = 2.0;
    cfg.limits.max_speed = 5.0;
    cfg.limits.max_vertical_speed = 5.0;
    cfg.limits.min_altitude = -100.0;
    cfg
}

/// n agents in a tight cluster off the pole of the r = 8 dome.
fn cluster(n: usize) -> Vec<Vec3> {
    (0..n)
        .map(|i| {
            let a = i as f64 * 2.399;
            let s = Spherical { polar: 0.3 + 0.05 * (i as f64).sqrt(), azimuth: a };
            s.unit() * 8.0
        })
        .collect()
}

fn e_cvt(swarm: &LoopbackSwarm) -> f64 {
    swarm
        .last_ticks
        .iter()
        .zip(&swarm.silent)
        .filter(|(_, s)| !**s)
        .filter_map(|(t, _)| t.as_ref())
        .map(|t| (t.state.projection - t.state.centroid).norm())
        .sum()
}

fn run(swarm: &mut LoopbackSwarm, seconds: f64) {
    let steps = (seconds / 0.1).round() as usize;
    for _ in 0..steps {
        swarm.step(0.1);
        for t in swarm.last_ticks.iter().flatten() {
            let v = t.command.velocity;
            assert!(v.iter().all(|c| c.is_finite()) && v.norm() <= 5.0 + 1e-9, "{v:?}");
        }
    }
}

#[test]
fn a_loopback_swarm_spreads_and_stays_on_the_dome() {
    let cfg = config(AgentLaw::TvdD0);
    let mut swarm = LoopbackSwarm::new(&cfg, cluster(8), T0).unwrap();
    swarm.step(0.1);
    let start = e_cvt(&swarm);
    run(&mut swarm, 15.0);
    let end = e_cvt(&swarm);
    assert!(end < 0.05 * start && end < 0.4, "E_CVT {start} -> {end}");
    for x in swarm.live_positions() {
        assert!((x.norm() - 8.0).abs() < 0.05, "off the dome: {x:?}");
    }
    for t in swarm.last_ticks.iter().flatten() {
        assert!(!t.state.neighbours.is_empty());
        assert_eq!(t.state.mode, Mode::Active);
    }
}

#[test]
fn a_silent_agent_is_dropped_after_the_timeout_and_the_rest_respread() {
    let cfg = config(AgentLaw::Lloyd);
    let mut swarm = LoopbackSwarm::new(&cfg, cluster(7), T0).unwrap();
    run(&mut swarm, 12.0);
    swarm.silent[3] = true;
    run(&mut swarm, cfg.timeouts.neighbour * 0.5);
    assert!(swarm.agents.iter().any(|a| a.heard().contains(&3)), "dropped before the timeout");
    run(&mut swarm, cfg.timeouts.neighbour + 0.3);
    for (i, a) in swarm.agents.iter().enumerate() {
        if i != 3 {
            assert!(!a.heard().contains(&3), "agent {i} still hears 3");
            assert!(a.counters().leaves >= 1);
        }
    }
    let right_after = e_cvt(&swarm);
    run(&mut swarm, 12.0);
    let end = e_cvt(&swarm);
    assert!(end < 0.3 && end < right_after, "E_CVT after the drop {right_after} -> {end}");
    // A new agent joins next to agent 0 and is absorbed.
    let x = swarm.positions[0] * 0.99 + Vec3::new(0.3, 0.2, 0.0);
    let new = swarm.join(&cfg, x).unwrap();
    run(&mut swarm, 12.0);
    assert!(swarm.agents[0].heard().contains(&u32::try_from(new).unwrap()));
    assert!(e_cvt(&swarm) < 0.3, "E_CVT with the new agent {}", e_cvt(&swarm));
}

fn target(stamp: f64) -> Target {
    Target {
        schema: SCHEMA_VERSION,
        stamp,
        position: Vec3::zeros(),
        velocity: Vec3::zeros(),
        radius: None,
        prediction: vec![],
    }
}

#[test]
fn a_lost_target_holds_then_takes_the_configured_action() {
    let mut cfg = config(AgentLaw::Lloyd);
    cfg.timeouts.target = 1.0;
    cfg.timeouts.target_hold = 2.0;
    cfg.timeouts.target_lost_action = LostTargetAction::Return;
    let mut a = Agent::new(1, cfg).unwrap();
    let x = Spherical { polar: 0.5, azimuth: 0.0 }.unit() * 8.0;
    let mut now = T0;
    assert_eq!(a.tick(now).action, Some(FlightAction::Start));
    a.on_target(target(now), now).unwrap();
    for _ in 0..5 {
        now += 0.1;
        a.on_own_position(x, now).unwrap();
        let t = a.tick(now);
        assert_eq!(t.state.mode, Mode::Active);
        assert!(t.command.velocity.norm() > 0.1, "a lone agent moves toward its centroid");
    }
    now += 1.1;
    a.on_own_position(x, now).unwrap();
    let t = a.tick(now);
    assert_eq!((t.state.mode, t.action), (Mode::Hold, Some(FlightAction::Hold)));
    assert_eq!(t.command.velocity, Vec3::zeros());
    assert_eq!(t.state.health.target, InputHealth::Stale);
    now += 2.1;
    a.on_own_position(x, now).unwrap();
    let t = a.tick(now);
    assert_eq!((t.state.mode, t.action), (Mode::Returning, Some(FlightAction::ReturnToLaunch)));
    // The target coming back does not undo the action; `start` does.
    a.on_target(target(now), now).unwrap();
    assert_eq!(a.tick(now + 0.1).state.mode, Mode::Returning);
    let cmd =
        SwarmCommand { schema: 1, seq: 4, command: CommandKind::Start, target: None, stamp: now };
    let ack = a.on_swarm_command(cmd, now).unwrap();
    assert!(ack.accepted && ack.mode == Mode::Active && ack.seq == 4);
}

#[test]
fn a_target_back_within_the_hold_resumes() {
    let mut cfg = config(AgentLaw::Lloyd);
    cfg.timeouts.target = 0.5;
    let mut a = Agent::new(1, cfg).unwrap();
    let x = Spherical { polar: 0.5, azimuth: 0.0 }.unit() * 8.0;
    a.on_target(target(T0), T0).unwrap();
    a.on_own_position(x, T0 + 1.0).unwrap();
    assert_eq!(a.tick(T0 + 1.0).state.mode, Mode::Hold);
    a.on_target(target(T0 + 1.1), T0 + 1.1).unwrap();
    a.on_own_position(x, T0 + 1.2).unwrap();
    let t = a.tick(T0 + 1.2);
    assert_eq!((t.state.mode, t.action), (Mode::Active, Some(FlightAction::Start)));
}

#[test]
fn commands_change_modes_only_for_their_target_and_are_acked() {
    let mut a = Agent::new(2, AgentConfig::default()).unwrap();
    assert_eq!(a.mode(), Mode::Idle);
    let cmd = |command, target| SwarmCommand { schema: 1, seq: 7, command, target, stamp: T0 };
    let ack = a.on_swarm_command(cmd(CommandKind::Start, None), T0).unwrap();
    assert!(!ack.accepted && ack.reason.is_some(), "no position yet: {ack:?}");
    a.on_own_position(Vec3::new(0.0, 3.0, 7.0), T0).unwrap();
    assert!(a.on_swarm_command(cmd(CommandKind::Land, Some(5)), T0).is_none());
    assert_eq!(a.mode(), Mode::Idle);
    let ack = a.on_swarm_command(cmd(CommandKind::Start, Some(2)), T0).unwrap();
    assert!(ack.accepted && ack.mode == Mode::Active);
    assert_eq!(a.tick(T0).action, Some(FlightAction::Start));
    let ack = a.on_swarm_command(cmd(CommandKind::Land, None), T0).unwrap();
    assert_eq!(ack.mode, Mode::Landing);
    let t = a.tick(T0 + 0.1);
    assert_eq!((t.action, t.command.velocity), (Some(FlightAction::Land), Vec3::zeros()));
}

fn density(version: u64, polar: f64) -> DensityUpdate {
    DensityUpdate {
        schema: SCHEMA_VERSION,
        version,
        epoch: T0,
        field: DensityField {
            floor: 0.01,
            hotspots: vec![Hotspot::fixed(Spherical { polar, azimuth: 0.0 }, 2.2, 10.0)],
        },
    }
}

#[test]
fn bad_inputs_are_counted_and_never_reach_the_command() {
    let mut a = Agent::new(1, config(AgentLaw::TvdD1)).unwrap();
    assert!(a.on_own_position(Vec3::new(f64::NAN, 0.0, 8.0), T0).is_err());
    a.on_own_position(Vec3::new(1.0, 0.0, 7.9), T0).unwrap();
    let mut d = density(3, 0.4);
    d.field.hotspots[0].sigma = -1.0;
    assert!(a.on_density(d, T0).is_err());
    let mut t = target(T0);
    t.velocity.x = f64::INFINITY;
    assert!(a.on_target(t, T0).is_err());
    a.on_undecodable(Channel::State, &WireError::NotJson("x".into()));
    a.on_undecodable(Channel::Command, &WireError::UnsupportedVersion { found: 9, supported: 1 });
    // A neighbour at our very position and one with our id.
    let mut swarm =
        LoopbackSwarm::new(&config(AgentLaw::TvdD1), vec![Vec3::new(1.0, 0.0, 7.9)], T0).unwrap();
    swarm.step(0.1);
    let mut twin = swarm.last_ticks[0].clone().unwrap().state;
    twin.id = 7;
    a.on_neighbour_state(twin.clone(), T0).unwrap();
    twin.id = 1;
    assert!(a.on_neighbour_state(twin.clone(), T0).is_err());
    twin.id = 8;
    twin.centroid.y = f64::NAN;
    assert!(a.on_neighbour_state(twin, T0).is_err());
    let tick = a.tick(T0 + 0.1);
    assert!(tick.command.velocity.iter().all(|c| c.is_finite()));
    assert_eq!(a.counters().rejected_total(), 7, "{:?}", a.counters());
    assert_eq!(tick.state.health.rejected, 7);
    assert_eq!(a.counters().rejected_on(Channel::State), 3);
}

#[test]
fn densities_switch_only_to_greater_versions() {
    let mut a = Agent::new(1, config(AgentLaw::TvdD0)).unwrap();
    assert_eq!(a.density_version(), 0);
    assert!(a.on_density(density(5, 0.4), T0).unwrap());
    assert!(!a.on_density(density(5, 0.9), T0).unwrap());
    assert!(!a.on_density(density(4, 0.9), T0).unwrap());
    assert_eq!(a.density_version(), 5);
    assert!(a.on_density(density(6, 0.9), T0).unwrap());
}

#[test]
fn a_hot_spot_pulls_the_swarm() {
    let cfg = config(AgentLaw::TvdD1Tangent);
    let mut swarm = LoopbackSwarm::new(&cfg, cluster(8), T0).unwrap();
    run(&mut swarm, 8.0);
    let hot = Spherical { polar: 1.0, azimuth: 2.0 }.unit();
    let mean_angle = |s: &LoopbackSwarm| {
        let xs = s.live_positions();
        xs.iter().map(|x| x.normalize().dot(&hot).acos()).sum::<f64>() / xs.len() as f64
    };
    let before = mean_angle(&swarm);
    let mut d = density(1, 1.0);
    d.field.hotspots[0].azimuth = 2.0;
    d.epoch = swarm.now;
    swarm.broadcast_density(&d);
    run(&mut swarm, 10.0);
    let after = mean_angle(&swarm);
    assert!(after < before - 0.2, "mean angle to the hot spot {before} -> {after}");
    assert!(swarm.last_ticks.iter().flatten().all(|t| t.state.density_version == 1));
}

#[test]
fn large_swarms_listen_to_a_bounded_part_of_the_dome() {
    let cfg = config(AgentLaw::Lloyd);
    // 300 agents roughly spread (a Fibonacci spiral on the dome).
    let n = 300;
    let positions: Vec<Vec3> = (0..n)
        .map(|i| {
            let z = 1.0 - (i as f64 + 0.5) / n as f64;
            let s = Spherical { polar: z.acos(), azimuth: i as f64 * 2.399_963 };
            s.unit() * 8.0
        })
        .collect();
    let mut swarm = LoopbackSwarm::new(&cfg, positions, T0).unwrap();
    run(&mut swarm, 0.5);
    let before: u64 = swarm.delivered.iter().sum();
    run(&mut swarm, 1.0);
    let per_agent_per_step =
        (swarm.delivered.iter().sum::<u64>() - before) as f64 / (n as f64 * 10.0);
    assert!(per_agent_per_step < 0.3 * n as f64, "{per_agent_per_step} states per agent per step");
    for (i, a) in swarm.agents.iter().enumerate() {
        let t = swarm.last_ticks[i].as_ref().unwrap();
        for j in &t.state.neighbours {
            assert!(a.heard().contains(j));
        }
        assert!(t.state.neighbours.len() >= 3, "agent {i}: {:?}", t.state.neighbours);
    }
}

#[test]
fn early_ticks_keep_the_schedule() {
    let mut a = Agent::new(1, config(AgentLaw::Lloyd)).unwrap();
    assert_eq!(a.poll_timeout(), f64::NEG_INFINITY);
    a.tick(T0);
    assert!((a.poll_timeout() - (T0 + 0.1)).abs() < 1e-9);
    a.tick(T0 + 0.03); // a density arrived
    assert!((a.poll_timeout() - (T0 + 0.1)).abs() < 1e-9);
    a.tick(T0 + 0.1);
    assert!((a.poll_timeout() - (T0 + 0.2)).abs() < 1e-9);
    a.tick(T0 + 5.0); // the loop stalled
    assert!((a.poll_timeout() - (T0 + 5.1)).abs() < 1e-9);
}
