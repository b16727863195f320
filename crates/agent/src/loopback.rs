//! Many agents in one process, exchanging states through the same bin subscriptions the
//! Zenoh driver declares, on virtual time: for tests, benchmarks and message counts.
//!
//! Each step every agent reads its (single-integrator) position, ticks, and its state is
//! delivered to the agents whose interest covers the state's bin — exactly the set a
//! Zenoh router would forward it to.

use std::collections::HashMap;

use cinedome_coverage::geometry::Vec3;
use cinedome_wire::{Bin, BinSelector, DensityUpdate, Target};

use crate::config::{AgentConfig, ConfigError};
use crate::core::{Agent, Tick};

/// A swarm of cores on a virtual clock.
#[derive(Debug)]
pub struct LoopbackSwarm {
    pub agents: Vec<Agent>,
    pub positions: Vec<Vec3>,
    /// Agents that no longer tick nor publish (killed), by index.
    pub silent: Vec<bool>,
    pub now: f64,
    /// States delivered to each agent so far.
    pub delivered: Vec<u64>,
    /// The last tick of each agent.
    pub last_ticks: Vec<Option<Tick>>,
}

impl LoopbackSwarm {
    /// Agents with ids 0..n at `positions`, at time `now`.
    pub fn new(cfg: &AgentConfig, positions: Vec<Vec3>, now: f64) -> Result<Self, ConfigError> {
        let agents = (0..positions.len())
            .map(|i| Agent::new(u32::try_from(i).unwrap_or(u32::MAX), cfg.clone()))
            .collect::<Result<Vec<_>, _>>()?;
        let n = positions.len();
        Ok(LoopbackSwarm {
            agents,
            positions,
            silent: vec![false; n],
            now,
            delivered: vec![0; n],
            last_ticks: vec![None; n],
        })
    }

    /// Add an agent (id = its index) at `x`.
    pub fn join(&mut self, cfg: &AgentConfig, x: Vec3) -> Result<usize, ConfigError> {
        let i = self.agents.len();
        self.agents.push(Agent::new(u32::try_from(i).unwrap_or(u32::MAX), cfg.clone())?);
        self.positions.push(x);
        self.silent.push(false);
        self.delivered.push(0);
        self.last_ticks.push(None);
        Ok(i)
    }

    /// Give every live agent the same density.
    pub fn broadcast_density(&mut self, msg: &DensityUpdate) {
        let now = self.now;
        for (a, silent) in self.agents.iter_mut().zip(&self.silent) {
            if !silent {
                let _ = a.on_density(msg.clone(), now);
            }
        }
    }

    /// Give every live agent the same target.
    pub fn broadcast_target(&mut self, msg: &Target) {
        let now = self.now;
        for (a, silent) in self.agents.iter_mut().zip(&self.silent) {
            if !silent {
                let _ = a.on_target(msg.clone(), now);
            }
        }
    }

    /// Advance by `dt`: every live agent ticks at the current time, then the vehicles
    /// move for `dt` with the new commands, then the states are delivered.
    pub fn step(&mut self, dt: f64) {
        let now = self.now;
        let mut published: Vec<(usize, Bin)> = Vec::new();
        for i in 0..self.agents.len() {
            if self.silent[i] {
                continue;
            }
            let _ = self.agents[i].on_own_position(self.positions[i], now);
            let tick = self.agents[i].tick(now);
            self.positions[i] += tick.command.velocity * dt;
            published.push((i, tick.state_bin));
            self.last_ticks[i] = Some(tick);
        }
        // Who listens to what, the way a router indexes subscriptions.
        let mut everything = Vec::new();
        let mut by_ring: HashMap<u32, Vec<usize>> = HashMap::new();
        let mut by_bin: HashMap<Bin, Vec<usize>> = HashMap::new();
        for (j, a) in self.agents.iter().enumerate() {
            if self.silent[j] {
                continue;
            }
            for sel in a.interest() {
                match *sel {
                    BinSelector::All => everything.push(j),
                    BinSelector::Ring(r) => by_ring.entry(r).or_default().push(j),
                    BinSelector::Bin(b) => by_bin.entry(b).or_default().push(j),
                }
            }
        }
        let none = Vec::new();
        for (i, bin) in published {
            let Some(state) = self.last_ticks[i].as_ref().map(|t| t.state.clone()) else {
                continue;
            };
            let ring = by_ring.get(&bin.ring).unwrap_or(&none);
            let cell = by_bin.get(&bin).unwrap_or(&none);
            let mut recipients: Vec<usize> =
                everything.iter().chain(ring).chain(cell).copied().filter(|&j| j != i).collect();
            recipients.sort_unstable();
            recipients.dedup();
            for j in recipients {
                self.delivered[j] += 1;
                let _ = self.agents[j].on_neighbour_state(state.clone(), now);
            }
        }
        self.now += dt;
    }

    /// Positions of the live agents.
    pub fn live_positions(&self) -> Vec<Vec3> {
        self.positions.iter().zip(&self.silent).filter(|(_, s)| !**s).map(|(x, _)| *x).collect()
    }
}
