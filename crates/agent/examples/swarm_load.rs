//! Messages per second per agent at 1,000 agents in one process, with the bin
//! subscriptions the Zenoh driver would declare.
//!
//! `cargo run -p cinedome-agent --example swarm_load [-- N STEPS]`

// A measuring tool: it prints its results, and a failed setup is a panic with a message.
#![allow(clippy::print_stdout, clippy::unwrap_used)]

use std::time::Instant;

use cinedome_agent::config::{AgentConfig, AgentLaw};

/// The law from `$LAW` (default tvd-d1-tangent).
fn law() -> AgentLaw {
    std::env::var("LAW").ok().and_then(|l| l.parse().ok()).unwrap_or(AgentLaw::TvdD1Tangent)
}
use cinedome_agent::loopback::LoopbackSwarm;
use cinedome_coverage::geometry::{Spherical, Vec3};
use cinedome_wire::BinSelector;

fn main() {
    let mut args = std::env::args().skip(1);
    let n: usize = args.next().and_then(|a| a.parse().ok()).unwrap_or(1000);
    let steps: usize = args.next().and_then(|a| a.parse().ok()).unwrap_or(20);
    let mut cfg = AgentConfig { law: law(), auto_start: true, ..AgentConfig::default() };
    cfg.limits.min_altitude = -100.0;
    let rate = cfg.rate_hz;
    // Fibonacci spiral over the dome: a roughly even, irregular start.
    let positions: Vec<Vec3> = (0..n)
        .map(|i| {
            let z = 1.0 - (i as f64 + 0.5) / n as f64;
            Spherical { polar: z.acos(), azimuth: i as f64 * 2.399_963 }.unit() * cfg.dome.radius
        })
        .collect();
    let mut swarm = LoopbackSwarm::new(&cfg, positions, 1000.0).expect("config");
    // Warm up: the first tick listens to the whole dome, then interests shrink.
    for _ in 0..3 {
        swarm.step(1.0 / rate);
    }
    let before: u64 = swarm.delivered.iter().sum();
    let started = Instant::now();
    for _ in 0..steps {
        swarm.step(1.0 / rate);
    }
    let wall = started.elapsed().as_secs_f64();
    let delivered = swarm.delivered.iter().sum::<u64>() - before;
    let per_agent_step = delivered as f64 / (n * steps) as f64;
    let mut subs: Vec<usize> = swarm.agents.iter().map(|a| a.interest().len()).collect();
    subs.sort_unstable();
    let whole = swarm.agents.iter().filter(|a| a.interest() == [BinSelector::All]).count();
    let mut heard: Vec<usize> = swarm.agents.iter().map(|a| a.heard().len()).collect();
    heard.sort_unstable();
    let neighbours: f64 =
        swarm.last_ticks.iter().flatten().map(|t| t.state.neighbours.len() as f64).sum::<f64>()
            / n as f64;
    println!("agents: {n}, rate {rate} Hz, {steps} steps");
    println!(
        "states received per agent: {per_agent_step:.1} per tick = {:.0} msg/s (published: {rate} msg/s)",
        per_agent_step * rate
    );
    println!(
        "without bins every agent would receive {} per tick = {:.0} msg/s",
        n - 1,
        (n - 1) as f64 * rate
    );
    println!(
        "agents tracked per agent: median {}, max {}; Delaunay neighbours: mean {neighbours:.1}",
        heard[n / 2],
        heard[n - 1]
    );
    println!(
        "subscriptions per agent: median {}, max {}; agents listening to the whole dome: {whole}",
        subs[n / 2],
        subs[n - 1]
    );
    println!(
        "simulation: {:.1} ms per swarm step ({:.3} ms per agent tick, debug core + opt-3 math)",
        wall * 1e3 / steps as f64,
        wall * 1e3 / (steps * n) as f64
    );
}
