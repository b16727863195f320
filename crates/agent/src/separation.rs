//! Minimum separation between drones (collision avoidance). Pure: positions and time in,
//! a velocity out; no I/O, no clock.
//!
//! Every other drone the agent knows of is an [`Obstacle`]:
//! * each heard neighbour, at its last published position moved on by its published
//!   velocity for the state's age on the shared clock (`now − stamp`, clamped to
//!   0..[`PREDICTION_CAP`]), which makes up for the one period a state is old;
//! * each *ghost*: the last position heard from a neighbour that was dropped (timeout or
//!   liveliness token gone). The drone may still physically be there, hovering or landing
//!   under its own failsafe, so it is avoided, not moved, for `separation.ghost-hold`
//!   seconds after the drop, then forgotten. A state from it ends the ghost at once.
//!
//! With x the own position, for each obstacle j within the influence distance D:
//! d_j = ‖x − x_j‖, n_j = (x − x_j)/d_j (away from j), d_min the minimum distance,
//! v_r = min(repulsion-speed, max-speed), T the control period:
//!
//! 1. Repulsion u_r = Σ_j s(d_j) n_j, its norm capped at v_r, with the barrier
//!    s(d) = v_r ((D − d)/(D − d_min))² on [d_min, D] (zero with zero slope at D, so the
//!    command stays continuous when a drone enters the influence) and s = v_r inside d_min.
//! 2. The coverage command u_c loses its component toward every obstacle inside d_min.
//! 3. Priority: u = u_r + λ u_c with the largest λ ∈ [0, 1] such that ‖u‖ ≤ max-speed.
//! 4. Barrier on the approach speed: ⟨u, −n_j⟩ ≤ α (d_j − d_min) for every j, with
//!    α = min(max-speed/(D − d_min), 1/(2T)) (inside d_min the right side is negative: the
//!    drone must move away). Enforced by cyclic projection onto these half-spaces; if they
//!    cannot all be met (boxed in), u is scaled down until those of the obstacles outside
//!    d_min are (u = 0 always meets them).
//! 5. ‖u‖ ≤ max-speed (a scaling: keeps 4 for the obstacles outside d_min).
//!
//! No obstacle within D: u = u_c exactly, bit for bit.
//!
//! Why 4 keeps the distance: the distance between two drones holding constant velocities
//! is convex in time, so after one period d(T) ≥ d(0) + T ḋ(0). If both drones obey 4,
//! ḋ ≥ −2α(d − d_min), and 2αT ≤ 1 gives d(T) ≥ d_min; a ghost (not moving) needs αT ≤ 1.
//! This holds for single integrators with exact positions; a vehicle's lag, telemetry
//! delay and the hard limits (`limits.*`, applied after this, take precedence) are outside
//! the argument, which is why α is also bounded by max-speed/(D − d_min) (2 s⁻¹ by
//! default: a gentle ramp against a multicopter's ~0.25 s response).
//!
//! Coincident positions (d_j < [`COINCIDENT`]) have no direction: n_j is then horizontal,
//! east for the agent with the smaller id and west for the larger, so two coincident
//! drones split apart deterministically (horizontal, because a drone pushed straight above
//! another sits in its downwash).

use std::collections::BTreeMap;

use cinedome_coverage::geometry::Vec3;

use crate::config::{AgentConfig, SeparationConfig};
use crate::counters::Counters;
use crate::neighbours::{Heard, NeighbourTable};

/// Longest extrapolation of a neighbour's published state (s): past it the neighbour's
/// velocity says little about where it is.
pub const PREDICTION_CAP: f64 = 0.5;

/// Distances below this (m) count as coincident positions.
pub const COINCIDENT: f64 = 1e-3;

/// Cyclic projection passes in step 4.
const PASSES: usize = 16;

/// Constraint tolerance (m/s).
const TOL: f64 = 1e-9;

/// Another drone to keep away from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Obstacle {
    pub id: u32,
    /// Where it is believed to be now (world ENU, m).
    pub position: Vec3,
    /// The last position of a dropped neighbour, not a live one.
    pub ghost: bool,
}

/// The nearest obstacle within the influence distance.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Nearest {
    pub id: u32,
    pub distance: f64,
    pub ghost: bool,
}

/// What [`avoid`] did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Avoidance {
    /// The command: finite, ‖·‖ ≤ max-speed (the coverage command itself when `near == 0`).
    pub velocity: Vec3,
    /// Obstacles within the influence distance.
    pub near: usize,
    /// Obstacles inside the minimum distance.
    pub inside: usize,
    pub nearest: Option<Nearest>,
}

/// The barrier s(d) of step 1 (m/s).
pub fn barrier(d: f64, cfg: &SeparationConfig, push: f64) -> f64 {
    if d >= cfg.influence_distance {
        0.0
    } else if d <= cfg.min_distance {
        push
    } else {
        let x = (cfg.influence_distance - d) / (cfg.influence_distance - cfg.min_distance);
        push * x * x
    }
}

/// The approach gain α of step 4 (1/s).
pub fn approach_gain(cfg: &SeparationConfig, max_speed: f64, period: f64) -> f64 {
    (max_speed / (cfg.influence_distance - cfg.min_distance)).min(0.5 / period)
}

/// Unit vector from `other` toward us; deterministic when the positions coincide.
fn away(own_id: u32, other_id: u32, r: &Vec3, d: f64) -> Vec3 {
    if d >= COINCIDENT {
        r / d
    } else if own_id < other_id {
        Vec3::x()
    } else {
        -Vec3::x()
    }
}

/// `v` scaled down to norm `max` if longer.
fn cap(v: Vec3, max: f64) -> Vec3 {
    let n = v.norm();
    if n > max { v * (max / n) } else { v }
}

/// Step 3: u_r + λ u_c with the largest λ ∈ [0, 1] such that the norm stays ≤ `max`
/// (‖u_r‖ ≤ max).
fn prioritise(u_r: Vec3, u_c: Vec3, max: f64) -> Vec3 {
    let total = u_r + u_c;
    let a = u_c.norm_squared();
    if total.norm() <= max || a == 0.0 {
        return total;
    }
    // ‖u_r + λ u_c‖² = max²: a λ² + b λ + c = 0 with c ≤ 0, so one root is ≥ 0.
    let b = 2.0 * u_r.dot(&u_c);
    let c = u_r.norm_squared() - max * max;
    let root = (b * b - 4.0 * a * c).max(0.0).sqrt();
    let lambda = if b >= 0.0 {
        let den = -b - root;
        if den < 0.0 { 2.0 * c / den } else { 0.0 }
    } else {
        (-b + root) / (2.0 * a)
    };
    u_r + u_c * lambda.clamp(0.0, 1.0)
}

/// The separation-filtered command for the agent `own_id` at `position` whose coverage
/// law asks for `coverage`. See the module docs for the steps.
pub fn avoid(
    own_id: u32,
    position: &Vec3,
    coverage: Vec3,
    obstacles: &[Obstacle],
    cfg: &SeparationConfig,
    max_speed: f64,
    period: f64,
) -> Avoidance {
    // (n_j, d_j) of the obstacles within the influence distance.
    let mut near: Vec<(Vec3, f64)> = Vec::new();
    let mut nearest: Option<Nearest> = None;
    for o in obstacles {
        let r = position - o.position;
        let d = r.norm();
        if !d.is_finite() || d >= cfg.influence_distance {
            continue;
        }
        near.push((away(own_id, o.id, &r, d), d));
        if nearest.is_none_or(|n| d < n.distance) {
            nearest = Some(Nearest { id: o.id, distance: d, ghost: o.ghost });
        }
    }
    if near.is_empty() {
        return Avoidance { velocity: coverage, near: 0, inside: 0, nearest: None };
    }
    let push = cfg.repulsion_speed.min(max_speed);
    let alpha = approach_gain(cfg, max_speed, period);
    let coverage = if coverage.iter().all(|c| c.is_finite()) {
        cap(coverage, max_speed)
    } else {
        Vec3::zeros()
    };

    // 1. Repulsion.
    let u_r = cap(near.iter().map(|(n, d)| n * barrier(*d, cfg, push)).sum(), push);
    // 2. No coverage toward a drone inside the minimum distance.
    let mut u_c = coverage;
    let mut inside = 0;
    for (n, d) in &near {
        if *d < cfg.min_distance {
            inside += 1;
            let toward = u_c.dot(n);
            if toward < 0.0 {
                u_c -= n * toward;
            }
        }
    }
    // 3. Separation first, then as much coverage as fits.
    let mut u = prioritise(u_r, u_c, max_speed);
    // 4. Approach speed toward each obstacle at most α (d − d_min).
    let allowed = |d: f64| alpha * (d - cfg.min_distance);
    for _ in 0..PASSES {
        let mut worst = 0.0_f64;
        for (n, d) in &near {
            let slack = u.dot(n) + allowed(*d);
            if slack < 0.0 {
                u -= n * slack;
                worst = worst.max(-slack);
            }
        }
        if worst <= TOL {
            break;
        }
    }
    let mut theta = 1.0_f64;
    for (n, d) in &near {
        let a = allowed(*d);
        let along = u.dot(n);
        if a >= 0.0 && along + a < -TOL {
            theta = theta.min(a / -along);
        }
    }
    u *= theta;
    // 5. Within the speed limit.
    let u = cap(u, max_speed);
    let velocity = if u.iter().all(|c| c.is_finite()) { u } else { Vec3::zeros() };
    Avoidance { velocity, near: near.len(), inside, nearest }
}

/// A dropped neighbour's last known position.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ghost {
    pub position: Vec3,
    /// When it was dropped (shared clock, s).
    pub since: f64,
}

/// One agent's separation state: its ghosts, and whether it is avoiding (to log changes
/// only).
#[derive(Debug, Clone)]
pub struct Separation {
    /// The agent's own id.
    agent: u32,
    ghosts: BTreeMap<u32, Ghost>,
    avoiding: bool,
    breached: bool,
}

impl Separation {
    /// The state of agent `agent`: no ghosts.
    pub fn new(agent: u32) -> Self {
        Separation { agent, ghosts: BTreeMap::new(), avoiding: false, breached: false }
    }

    /// Neighbour `heard` was dropped at `now`: avoid its last position as a ghost.
    pub fn dropped(
        &mut self,
        heard: &Heard,
        now: f64,
        cfg: &SeparationConfig,
        counters: &mut Counters,
    ) {
        let position = heard.state.position;
        if !cfg.enabled || cfg.ghost_hold <= 0.0 || !position.iter().all(|c| c.is_finite()) {
            return;
        }
        let (agent, id) = (self.agent, heard.state.id);
        self.ghosts.insert(id, Ghost { position, since: now });
        counters.ghosts_added += 1;
        tracing::info!(
            agent,
            ghost = id,
            ?position,
            hold = cfg.ghost_hold,
            "dropped agent kept as a ghost"
        );
    }

    /// A state from `id` arrived: it is alive, no longer a ghost.
    pub fn heard(&mut self, id: u32) {
        if self.ghosts.remove(&id).is_some() {
            tracing::info!(agent = self.agent, ghost = id, "ghost heard again");
        }
    }

    /// Forget the ghosts dropped more than `ghost-hold` seconds ago.
    pub fn forget(&mut self, now: f64, cfg: &SeparationConfig, counters: &mut Counters) {
        let agent = self.agent;
        self.ghosts.retain(|id, g| {
            let keep = now - g.since <= cfg.ghost_hold;
            if !keep {
                counters.ghosts_forgotten += 1;
                tracing::info!(agent, ghost = *id, "ghost forgotten");
            }
            keep
        });
    }

    /// Ids of the ghosts avoided now, ascending.
    pub fn ghost_ids(&self) -> Vec<u32> {
        self.ghosts.keys().copied().collect()
    }

    /// Every obstacle: heard neighbours (extrapolated) and ghosts.
    pub fn obstacles(&self, neighbours: &NeighbourTable, now: f64) -> Vec<Obstacle> {
        let live = neighbours.iter().map(|h| {
            let age = (now - h.state.stamp).clamp(0.0, PREDICTION_CAP);
            let predicted = h.state.position + h.state.velocity * age;
            let position =
                if predicted.iter().all(|c| c.is_finite()) { predicted } else { h.state.position };
            Obstacle { id: h.state.id, position, ghost: false }
        });
        let ghosts = self.ghosts.iter().map(|(id, g)| Obstacle {
            id: *id,
            position: g.position,
            ghost: true,
        });
        live.chain(ghosts).collect()
    }

    /// The agent is not commanding (not active, or no fresh position).
    pub fn idle(&mut self) {
        self.avoiding = false;
        self.breached = false;
    }

    /// The command for the agent at `position` whose coverage law asks for `coverage`;
    /// counts and logs the interventions.
    pub fn command(
        &mut self,
        position: &Vec3,
        coverage: Vec3,
        neighbours: &NeighbourTable,
        now: f64,
        cfg: &AgentConfig,
        counters: &mut Counters,
    ) -> Vec3 {
        let sep = &cfg.separation;
        if !sep.enabled {
            return coverage;
        }
        let agent = self.agent;
        let obstacles = self.obstacles(neighbours, now);
        let a =
            avoid(agent, position, coverage, &obstacles, sep, cfg.limits.max_speed, cfg.period());
        let avoiding = a.near > 0;
        let breached = a.inside > 0;
        if avoiding {
            counters.separation_interventions += 1;
        }
        if breached {
            counters.separation_breaches += 1;
        }
        if let Some(n) = a.nearest {
            if breached && !self.breached {
                tracing::warn!(
                    agent,
                    other = n.id,
                    ghost = n.ghost,
                    distance = n.distance,
                    "inside the minimum separation: moving away"
                );
            } else if avoiding && !self.avoiding {
                tracing::info!(
                    agent,
                    other = n.id,
                    ghost = n.ghost,
                    distance = n.distance,
                    "separation: avoiding"
                );
            }
        } else if self.avoiding {
            tracing::debug!(agent, "separation: clear");
        }
        self.avoiding = avoiding;
        self.breached = breached;
        a.velocity
    }
}

#[cfg(test)]
#[path = "separation_tests.rs"]
mod tests;
