//! CPU per tick of one agent with 8 neighbours, for each law.
//!
//! `cargo bench -p cinedome-agent --bench tick`. At 50 Hz the CPU share of one core is
//! (time per tick) × 50.

// A measuring tool: it prints its results, and a failed setup is a panic with a message.
#![allow(clippy::print_stdout, clippy::unwrap_used)]

use cinedome_agent::config::{AgentConfig, AgentLaw};
use cinedome_agent::core::Agent;
use cinedome_agent::loopback::LoopbackSwarm;
use cinedome_coverage::density::{DensityField, Hotspot};
use cinedome_coverage::geometry::{Spherical, Vec3};
use cinedome_wire::{DensityUpdate, SCHEMA_VERSION};

fn main() {
    divan::main();
}

/// An agent that hears 8 neighbours around it, after the swarm spread a little.
fn agent_with_8_neighbours(law: AgentLaw) -> (Agent, f64) {
    let mut cfg = AgentConfig { law, auto_start: true, rate_hz: 50.0, ..AgentConfig::default() };
    cfg.limits.min_altitude = -100.0;
    if let Some(tol) = std::env::var("REL_TOL").ok().and_then(|t| t.parse().ok()) {
        cfg.quadrature.rel_tol = tol;
    }
    if let Some(depth) = std::env::var("MAX_DEPTH").ok().and_then(|t| t.parse().ok()) {
        cfg.quadrature.max_depth = depth;
    }
    // The centre agent and a ring of 8 around it.
    let mut positions = vec![Spherical { polar: 0.8, azimuth: 0.0 }.unit() * 8.0];
    for k in 0..8 {
        let a = f64::from(k) * std::f64::consts::TAU / 8.0;
        let s = Spherical { polar: 0.8 + 0.25 * a.cos(), azimuth: 0.3 * a.sin() / 0.8_f64.sin() };
        positions.push(s.unit() * 8.0);
    }
    let mut swarm = LoopbackSwarm::new(&cfg, positions, 1000.0).unwrap();
    let density = DensityUpdate {
        schema: SCHEMA_VERSION,
        version: 1,
        epoch: 1000.0,
        field: DensityField {
            floor: 0.05,
            hotspots: vec![Hotspot {
                azimuth_rate: -std::f64::consts::PI / 10.0,
                ..Hotspot::fixed(Spherical { polar: 0.8, azimuth: 0.2 }, 2.2, 10.0)
            }],
        },
    };
    swarm.broadcast_density(&density);
    for _ in 0..3 {
        swarm.step(0.02);
    }
    let now = swarm.now;
    let agent = swarm.agents.swap_remove(0);
    (agent, now)
}

#[divan::bench(args = [AgentLaw::Lloyd, AgentLaw::TvdD0, AgentLaw::TvdD1, AgentLaw::TvdD1Tangent])]
fn tick_with_8_neighbours(bencher: divan::Bencher, law: AgentLaw) {
    let (mut agent, mut now) = agent_with_8_neighbours(law);
    assert_eq!(agent.heard().len(), 8);
    let x = Spherical { polar: 0.8, azimuth: 0.0 }.unit() * 8.0 + Vec3::new(0.0, 0.0, 0.01);
    bencher.bench_local(|| {
        now += 0.02;
        let _ = agent.on_own_position(x, now);
        // Neighbours stay fresh: the timeout is 1 s, a bench run a few thousand ticks.
        divan::black_box(agent.tick(now.min(1000.5)))
    });
}

/// The coverage math of one tick alone (cell + integrals + law), same agent.
#[divan::bench(args = [AgentLaw::Lloyd, AgentLaw::TvdD1Tangent])]
fn cell_and_law_only(bencher: divan::Bencher, law: AgentLaw) {
    use cinedome_agent::control::{SteeringInput, steer};
    use cinedome_coverage::geometry::Hemisphere;
    use cinedome_coverage::quadrature::QuadratureConfig;
    let mut positions = Vec::new();
    for k in 0..8 {
        let a = f64::from(k) * std::f64::consts::TAU / 8.0;
        let s = Spherical { polar: 0.8 + 0.25 * a.cos(), azimuth: 0.3 * a.sin() / 0.8_f64.sin() };
        positions.push((k + 1, s.unit() * 8.0));
    }
    let dome = Hemisphere::new(Vec3::zeros(), 8.0).unwrap();
    let density = DensityField {
        floor: 0.05,
        hotspots: vec![Hotspot::fixed(Spherical { polar: 0.8, azimuth: 0.2 }, 2.2, 10.0)],
    };
    let q = QuadratureConfig { rel_tol: 1e-6, max_depth: 6, ..QuadratureConfig::default() };
    let w = |_| Some(Vec3::new(0.01, 0.0, 0.0));
    bencher.bench_local(|| {
        let input = SteeringInput {
            dome: &dome,
            id: 0,
            position: Spherical { polar: 0.8, azimuth: 0.0 }.unit() * 8.0,
            candidates: &positions,
            neighbour_tracking: &w,
            density: &density,
            t: 0.0,
            law,
            kappa: 1.0,
            kappa_n: 1.0,
            radius: 8.0,
            feed_forward: Vec3::zeros(),
            max_speed: 3.0,
            quadrature: &q,
        };
        divan::black_box(steer(&input).unwrap())
    });
}
