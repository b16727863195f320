//! The swarm's status as the operator sees it, built from the messages on the swarm's
//! keys (live by `status`, or from a recording by `replay`), and its terminal rendering.
//! Pure: times are passed in (shared-clock seconds).

use std::collections::{BTreeMap, BTreeSet};
use std::fmt::Write as _;

use cinedome_coverage::geometry::{Spherical, Vec3};
use cinedome_wire::{AgentState, DensityUpdate, Health, InputHealth, Mode, Target};
use serde::{Deserialize, Serialize};

/// An agent state older than this (seconds) is reported stale.
pub const DEFAULT_STALE_AFTER: f64 = 2.0;

/// One agent as shown by `status`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AgentView {
    pub id: u32,
    pub mode: Mode,
    pub health: Health,
    /// x_i, world ENU (m).
    pub position: Vec3,
    /// Position of p_i on the dome, degrees (polar from overhead, azimuth from east),
    /// about the current target; absent before the first target.
    pub polar_deg: Option<f64>,
    pub azimuth_deg: Option<f64>,
    /// |‖x_i − o‖ − r_i| (m): distance from the agent's dome; absent before the first target.
    pub e_s: Option<f64>,
    /// ‖p_i − c_i‖ (m): this agent's share of E_CVT.
    pub e_cvt: f64,
    pub neighbours: Vec<u32>,
    pub density_version: u64,
    pub seq: u64,
    /// Seconds since the last state was received.
    pub age: f64,
    /// Liveliness token present (`None`: liveliness not observed).
    pub alive: Option<bool>,
    pub stale: bool,
}

/// The subject as shown by `status`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TargetView {
    pub position: Vec3,
    pub velocity: Vec3,
    pub age: f64,
}

/// One snapshot of the swarm (`status --json --once` prints this).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StatusSnapshot {
    pub swarm: String,
    /// Shared-clock time of the snapshot.
    pub stamp: f64,
    pub target: Option<TargetView>,
    pub density_version: Option<u64>,
    pub agents: Vec<AgentView>,
    /// Σ_i ‖p_i − c_i‖ over the agents shown.
    pub e_cvt: f64,
    /// Payloads on the swarm's keys that failed to decode.
    pub rejected: u64,
    pub warnings: Vec<String>,
}

/// Accumulates the swarm's messages; [`SwarmTracker::snapshot`] renders them.
#[derive(Debug, Clone, Default)]
pub struct SwarmTracker {
    states: BTreeMap<u32, (AgentState, f64)>,
    alive: BTreeSet<u32>,
    liveliness_seen: bool,
    target: Option<(Target, f64)>,
    density: Option<DensityUpdate>,
    rejected: u64,
}

impl SwarmTracker {
    pub fn on_state(&mut self, state: AgentState, received: f64) {
        match self.states.get(&state.id) {
            // an older state arriving late is ignored (a restart resets seq, so keep
            // a lower seq when it is newer by its stamp)
            Some((old, _)) if old.seq >= state.seq && old.stamp >= state.stamp => {}
            _ => {
                self.states.insert(state.id, (state, received));
            }
        }
    }

    pub fn on_target(&mut self, target: Target, received: f64) {
        self.target = Some((target, received));
    }

    pub fn on_density(&mut self, density: DensityUpdate) {
        if self.density.as_ref().is_none_or(|d| density.version >= d.version) {
            self.density = Some(density);
        }
    }

    /// A liveliness token appeared (`true`) or vanished.
    pub fn on_alive(&mut self, id: u32, alive: bool) {
        self.liveliness_seen = true;
        if alive {
            self.alive.insert(id);
        } else {
            self.alive.remove(&id);
        }
    }

    pub fn on_rejected(&mut self) {
        self.rejected += 1;
    }

    /// Ids of agents seen so far.
    pub fn agent_ids(&self) -> Vec<u32> {
        self.states.keys().copied().collect()
    }

    /// The latest state of agent `id`.
    pub fn state(&self, id: u32) -> Option<&AgentState> {
        self.states.get(&id).map(|(s, _)| s)
    }

    /// The snapshot at time `now`.
    pub fn snapshot(&self, swarm: &str, now: f64, stale_after: f64) -> StatusSnapshot {
        let center = self.target.as_ref().map(|(t, _)| t.position);
        let mut warnings = Vec::new();
        let mut agents = Vec::with_capacity(self.states.len());
        for (id, (s, received)) in &self.states {
            let age = (now - received).max(0.0);
            let stale = age > stale_after;
            let alive = self.liveliness_seen.then(|| self.alive.contains(id));
            let (polar_deg, azimuth_deg, e_s) = match center {
                Some(o) => dome_position(&o, s),
                None => (None, None, None),
            };
            if stale {
                warnings.push(format!("agent {id}: no state for {age:.1} s"));
            }
            if alive == Some(false) {
                warnings.push(format!("agent {id}: liveliness lost"));
            }
            for (name, h) in [
                ("vehicle", s.health.vehicle),
                ("target", s.health.target),
                ("density", s.health.density),
            ] {
                if h == InputHealth::Stale {
                    warnings.push(format!("agent {id}: {name} input stale"));
                }
            }
            if s.degenerate {
                warnings.push(format!("agent {id}: degenerate cell (m_i ≈ 0)"));
            }
            agents.push(AgentView {
                id: *id,
                mode: s.mode,
                health: s.health,
                position: s.position,
                polar_deg,
                azimuth_deg,
                e_s,
                e_cvt: (s.projection - s.centroid).norm(),
                neighbours: s.neighbours.clone(),
                density_version: s.density_version,
                seq: s.seq,
                age,
                alive,
                stale,
            });
        }
        for id in &self.alive {
            if !self.states.contains_key(id) {
                warnings.push(format!("agent {id}: alive but no state received"));
            }
        }
        let target = self.target.as_ref().map(|(t, received)| TargetView {
            position: t.position,
            velocity: t.velocity,
            age: (now - received).max(0.0),
        });
        match &target {
            None => warnings.push("no target received".into()),
            Some(t) if t.age > stale_after => {
                warnings.push(format!("target: none for {:.1} s", t.age));
            }
            Some(_) => {}
        }
        let density_version = self.density.as_ref().map(|d| d.version);
        if let Some(v) = density_version {
            for a in &agents {
                if a.density_version < v && !a.stale {
                    warnings.push(format!(
                        "agent {}: uses density version {} (current {v})",
                        a.id, a.density_version
                    ));
                }
            }
        }
        StatusSnapshot {
            swarm: swarm.to_string(),
            stamp: now,
            target,
            density_version,
            e_cvt: agents.iter().map(|a| a.e_cvt).sum(),
            agents,
            rejected: self.rejected,
            warnings,
        }
    }
}

fn dome_position(o: &Vec3, s: &AgentState) -> (Option<f64>, Option<f64>, Option<f64>) {
    let d = s.projection - o;
    let e_s = ((s.position - o).norm() - s.radius).abs();
    if d.norm() == 0.0 || !d.norm().is_finite() {
        return (None, None, Some(e_s));
    }
    let sp = Spherical::of(&(d / d.norm()));
    (Some(sp.polar.to_degrees()), Some(sp.azimuth.to_degrees()), Some(e_s))
}

fn mode_name(m: Mode) -> &'static str {
    match m {
        Mode::Idle => "idle",
        Mode::Active => "active",
        Mode::Hold => "hold",
        Mode::Landing => "landing",
        Mode::Returning => "return",
    }
}

fn health_letter(h: InputHealth) -> char {
    match h {
        InputHealth::None => '-',
        InputHealth::Fresh => '+',
        InputHealth::Stale => '!',
    }
}

fn opt(v: Option<f64>, width: usize) -> String {
    v.map_or_else(|| format!("{:>width$}", "?"), |x| format!("{x:>width$.1}"))
}

/// The terminal view: one line per agent, then the warnings.
pub fn render(s: &StatusSnapshot) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "swarm {}  agents {}  density v{}  E_CVT {:.3} m  rejected {}",
        s.swarm,
        s.agents.len(),
        s.density_version.map_or_else(|| "?".to_string(), |v| v.to_string()),
        s.e_cvt,
        s.rejected
    );
    match &s.target {
        Some(t) => {
            let _ = writeln!(
                out,
                "target ({:.1}, {:.1}, {:.1}) m  speed {:.2} m/s  age {:.1} s",
                t.position.x,
                t.position.y,
                t.position.z,
                t.velocity.norm(),
                t.age
            );
        }
        None => out.push_str("target ?\n"),
    }
    let _ = writeln!(
        out,
        "{:>4} {:<8} {:>6} {:>7} {:>6} {:>7} {:>4} {:>5} {:<4} neighbours",
        "id", "mode", "polar", "azimuth", "E_S", "E_CVT", "link", "age", "live"
    );
    for a in &s.agents {
        let link: String = [a.health.vehicle, a.health.target, a.health.density]
            .into_iter()
            .map(health_letter)
            .collect();
        let live = match a.alive {
            Some(true) => "yes",
            Some(false) => "NO",
            None => "?",
        };
        let neighbours: Vec<String> = a.neighbours.iter().map(u32::to_string).collect();
        let _ = writeln!(
            out,
            "{:>4} {:<8} {} {} {} {:>7.3} {:>4} {:>5.1} {:<4} {}{}",
            a.id,
            mode_name(a.mode),
            opt(a.polar_deg, 6),
            opt(a.azimuth_deg, 7),
            opt(a.e_s, 6),
            a.e_cvt,
            link,
            a.age,
            live,
            neighbours.join(","),
            if a.stale { "  STALE" } else { "" }
        );
    }
    for w in &s.warnings {
        let _ = writeln!(out, "warning: {w}");
    }
    out
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use cinedome_wire::SCHEMA_VERSION;

    pub(crate) fn state(id: u32, position: Vec3, centroid: Vec3) -> AgentState {
        AgentState {
            schema: SCHEMA_VERSION,
            id,
            seq: 1,
            stamp: 100.0,
            mode: Mode::Active,
            health: Health {
                vehicle: InputHealth::Fresh,
                target: InputHealth::Fresh,
                density: InputHealth::Fresh,
                rejected: 0,
            },
            position,
            velocity: Vec3::zeros(),
            projection: position,
            centroid,
            dc_dt: Vec3::zeros(),
            tracking: Vec3::zeros(),
            radius: 8.0,
            mass: 1.0,
            degenerate: false,
            neighbours: vec![2, 3],
            density_version: 1,
        }
    }

    fn target() -> Target {
        Target {
            schema: SCHEMA_VERSION,
            stamp: 100.0,
            position: Vec3::zeros(),
            velocity: Vec3::new(1.0, 0.0, 0.0),
            radius: None,
            prediction: vec![],
        }
    }

    #[test]
    fn snapshot_places_agents_on_the_dome_and_flags_stale_ones() {
        let mut t = SwarmTracker::default();
        t.on_target(target(), 100.0);
        t.on_state(state(1, Vec3::new(0.0, 8.0, 0.0), Vec3::new(0.0, 7.0, 0.0)), 100.0);
        t.on_state(state(2, Vec3::new(0.0, 0.0, 8.0), Vec3::new(0.0, 0.0, 8.0)), 95.0);
        t.on_alive(1, true);
        let s = t.snapshot("test", 100.5, 2.0);
        assert_eq!(s.agents.len(), 2);
        let a1 = &s.agents[0];
        assert!((a1.polar_deg.unwrap() - 90.0).abs() < 1e-9);
        assert!((a1.azimuth_deg.unwrap() - 90.0).abs() < 1e-9);
        assert!((a1.e_cvt - 1.0).abs() < 1e-12);
        assert!(a1.e_s.unwrap().abs() < 1e-12);
        assert!(!a1.stale && a1.alive == Some(true));
        let a2 = &s.agents[1];
        assert!(a2.stale && a2.alive == Some(false));
        assert!((a2.polar_deg.unwrap()).abs() < 1e-9);
        assert!(s.warnings.iter().any(|w| w.contains("agent 2") && w.contains("no state")));
        assert!(s.warnings.iter().any(|w| w.contains("agent 2") && w.contains("liveliness")));
        assert!((s.e_cvt - 1.0).abs() < 1e-12);
        let text = render(&s);
        assert!(
            text.contains("STALE") && text.contains("active") && text.contains("2,3"),
            "{text}"
        );
        let json = serde_json::to_string(&s).unwrap();
        let back: StatusSnapshot = serde_json::from_str(&json).unwrap();
        assert_eq!(back, s);
    }

    #[test]
    fn without_target_positions_are_unknown_and_warned() {
        let mut t = SwarmTracker::default();
        t.on_state(state(4, Vec3::new(1.0, 2.0, 3.0), Vec3::new(1.0, 2.0, 3.0)), 10.0);
        let s = t.snapshot("x", 10.0, 2.0);
        assert_eq!(s.agents[0].polar_deg, None);
        assert!(s.warnings.iter().any(|w| w.contains("no target")));
        assert!(render(&s).contains('?'));
    }

    #[test]
    fn older_states_do_not_replace_newer_ones() {
        let mut t = SwarmTracker::default();
        let mut new = state(1, Vec3::new(0.0, 8.0, 0.0), Vec3::zeros());
        new.seq = 5;
        new.stamp = 105.0;
        let mut old = new.clone();
        old.seq = 4;
        old.stamp = 104.0;
        old.mode = Mode::Hold;
        t.on_state(new, 105.0);
        t.on_state(old, 105.1);
        assert_eq!(t.state(1).unwrap().mode, Mode::Active);
    }
}
