//! The recorder: the operator-side view of the run. It subscribes (on the operator's
//! session) to every agent state, the target and the density, and samples the swarm at a
//! fixed period: E_S and E_CVT of the whole swarm recomputed from the agents' reported
//! positions with `cinedome_coverage` (exact geodesic Voronoi cells of the active agents,
//! the density the operator published, the dome where the subject is), separation from
//! the vehicles' telemetry, and the trajectories and dome snapshots for the figures.

use std::collections::HashMap;
use std::sync::{Arc, Mutex};
use std::time::Instant;

use cinedome_agent::driver::shared_clock_now;
use cinedome_coverage::density::DensityField;
use cinedome_coverage::geometry::{Hemisphere, Vec3};
use cinedome_coverage::integrals::Derivatives;
use cinedome_coverage::metrics::metrics;
use cinedome_coverage::quadrature::QuadratureConfig;
use cinedome_coverage::swarm::{SwarmEvaluation, SwarmEvaluator};
use cinedome_sim::controller::Snapshot;
use cinedome_sim::runner::Trajectories;
use cinedome_sim::separation::min_separation;
use cinedome_wire::{AgentState, DensityUpdate, Keys, Mode, Target, decode};
use serde::Serialize;
use zenoh::Session;
use zenoh::pubsub::Subscriber;

use crate::output::SnapshotAt;
use crate::{DemoError, Result};

/// A state older than this (s) does not count as present.
pub const FRESH: f64 = 1.0;
/// Vehicles above this height (m) count as airborne.
pub const AIRBORNE: f64 = 0.5;

/// One sample of the run.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct DemoSample {
    /// Seconds since `swarm start`.
    pub t: f64,
    /// Active agents with a fresh state (the ones the metrics cover).
    pub n_active: usize,
    /// E_S = Σ |‖x_i − o‖ − r| over the active agents (m).
    pub e_s: f64,
    /// E_CVT = Σ ‖p_i − c_i‖ recomputed from the positions (m).
    pub e_cvt: f64,
    /// Σ ‖p_i − c_i‖ as the agents report it from their own cells (m).
    pub e_cvt_reported: f64,
    /// H (eq 1).
    pub h: f64,
    /// Smallest distance between two airborne vehicles (m, ∞ with fewer than two).
    pub min_separation: f64,
    /// Fastest command among the active agents (m/s).
    pub max_speed_commanded: f64,
    /// Active agents below the equator, evaluated on it.
    pub clamped: usize,
}

#[derive(Debug, Default)]
struct Shared {
    states: HashMap<u32, (AgentState, f64)>,
    target: Option<Target>,
    density: Option<DensityUpdate>,
    states_received: u64,
    undecodable: u64,
}

/// See the module docs.
#[derive(Debug)]
pub struct Recorder {
    shared: Arc<Mutex<Shared>>,
    _subs: Vec<Subscriber<()>>,
    evaluator: SwarmEvaluator,
    radius: f64,
    /// Last evaluation: (t, dome, density and its time, evaluation).
    last: Option<(f64, Hemisphere, DensityField, f64, SwarmEvaluation)>,
    pub samples: Vec<DemoSample>,
    pub trajectories: Trajectories,
    pub started: Instant,
}

fn lock(m: &Mutex<Shared>) -> std::sync::MutexGuard<'_, Shared> {
    m.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
}

impl Recorder {
    /// Subscribe on `session`; `n` vehicles are tracked for the trajectories.
    pub async fn new(session: &Session, keys: &Keys, n: usize, radius: f64) -> Result<Recorder> {
        let shared = Arc::new(Mutex::new(Shared::default()));
        let zerr = |e: zenoh::Error| DemoError::Zenoh(e.to_string());
        let s = shared.clone();
        let states = session
            .declare_subscriber(keys.all_agent_states())
            .callback(move |sample| {
                let mut sh = lock(&s);
                match decode::<AgentState>(&sample.payload().to_bytes()) {
                    Ok(state) => {
                        sh.states_received += 1;
                        sh.states.insert(state.id, (state, shared_clock_now()));
                    }
                    Err(_) => sh.undecodable += 1,
                }
            })
            .await
            .map_err(zerr)?;
        let s = shared.clone();
        let target = session
            .declare_subscriber(keys.target())
            .callback(move |sample| {
                if let Ok(t) = decode::<Target>(&sample.payload().to_bytes()) {
                    lock(&s).target = Some(t);
                }
            })
            .await
            .map_err(zerr)?;
        let s = shared.clone();
        let density = session
            .declare_subscriber(keys.density())
            .callback(move |sample| {
                if let Ok(d) = decode::<DensityUpdate>(&sample.payload().to_bytes()) {
                    let mut sh = lock(&s);
                    if sh.density.as_ref().is_none_or(|old| d.version > old.version) {
                        sh.density = Some(d);
                    }
                }
            })
            .await
            .map_err(zerr)?;
        let quadrature = QuadratureConfig { rel_tol: 1e-6, max_depth: 6, ..Default::default() };
        Ok(Recorder {
            shared,
            _subs: vec![states, target, density],
            evaluator: SwarmEvaluator::new(quadrature),
            radius,
            last: None,
            samples: Vec::new(),
            trajectories: Trajectories {
                agents: (0..n).collect(),
                t: Vec::new(),
                subject: Vec::new(),
                positions: Vec::new(),
            },
            started: Instant::now(),
        })
    }

    /// The latest state of `id` if it is fresh.
    pub fn fresh_state(&self, id: u32) -> Option<AgentState> {
        let now = shared_clock_now();
        let sh = lock(&self.shared);
        sh.states.get(&id).filter(|(_, at)| now - at <= FRESH).map(|(s, _)| s.clone())
    }

    /// Ids with a fresh state.
    pub fn fresh_ids(&self) -> Vec<u32> {
        let now = shared_clock_now();
        let sh = lock(&self.shared);
        let mut ids: Vec<u32> =
            sh.states.iter().filter(|(_, (_, at))| now - at <= FRESH).map(|(id, _)| *id).collect();
        ids.sort_unstable();
        ids
    }

    /// Whether some other agent with a fresh state lists `id` as a neighbour.
    pub fn listed_by_others(&self, id: u32) -> bool {
        let now = shared_clock_now();
        let sh = lock(&self.shared);
        sh.states
            .values()
            .any(|(s, at)| s.id != id && now - at <= FRESH && s.neighbours.contains(&id))
    }

    /// The density in use (latest version), if any.
    pub fn density(&self) -> Option<DensityUpdate> {
        lock(&self.shared).density.clone()
    }

    /// Σ of the latest `health.rejected` of every agent seen, and undecodable states.
    pub fn rejected(&self) -> (u64, u64) {
        let sh = lock(&self.shared);
        (sh.states.values().map(|(s, _)| s.health.rejected).sum(), sh.undecodable)
    }

    /// States received so far.
    pub fn states_received(&self) -> u64 {
        lock(&self.shared).states_received
    }

    /// The dome now: centre where the subject is (its latest track extrapolated).
    pub fn dome(&self, now: f64) -> Option<Hemisphere> {
        let sh = lock(&self.shared);
        let t = sh.target.as_ref()?;
        let dt = (now - t.stamp).clamp(0.0, 1.0);
        let center = t.position + t.velocity * dt;
        Some(Hemisphere { center, radius: t.radius.unwrap_or(self.radius) })
    }

    /// Distance of `x` from the dome now (m), if the subject is known.
    pub fn off_surface(&self, x: &Vec3) -> Option<f64> {
        self.dome(shared_clock_now()).map(|d| d.off_surface(x))
    }

    /// Take one sample at `t` seconds after start; `vehicles` are the links' positions.
    pub fn sample(&mut self, t: f64, vehicles: &[Option<Vec3>]) -> Option<DemoSample> {
        let now = shared_clock_now();
        let dome = self.dome(now)?;
        let (active, reported): (Vec<Vec3>, f64) = {
            let sh = lock(&self.shared);
            let mut ids: Vec<&(AgentState, f64)> = sh
                .states
                .values()
                .filter(|(s, at)| now - at <= FRESH && s.mode == Mode::Active)
                .collect();
            ids.sort_by_key(|(s, _)| s.id);
            let reported = ids.iter().map(|(s, _)| (s.projection - s.centroid).norm()).sum();
            (ids.iter().map(|(s, _)| s.position).collect(), reported)
        };
        let field = self.density().map_or_else(DensityField::uniform, |d| d.field);
        let epoch = self.density().map_or(0.0, |d| d.epoch);
        let mut clamped = 0;
        let evaluated: Vec<Vec3> = active
            .iter()
            .map(|x| {
                if x.z < dome.center.z + 1e-6 {
                    clamped += 1;
                    Vec3::new(x.x, x.y, dome.center.z + 1e-6)
                } else {
                    *x
                }
            })
            .collect();
        let (e_s, e_cvt, h) = if evaluated.is_empty() {
            (0.0, 0.0, 0.0)
        } else {
            match self.evaluator.evaluate(&dome, &evaluated, &field, now - epoch, Derivatives::None)
            {
                Ok(eval) => {
                    let m = metrics(&dome, &active, &eval);
                    self.last = Some((t, dome, field.clone(), now - epoch, eval));
                    (m.e_s, m.e_cvt, m.cost)
                }
                Err(e) => {
                    tracing::debug!(error = %e, "swarm not evaluable this sample");
                    let e_s = active.iter().map(|x| dome.off_surface(x)).sum();
                    (e_s, f64::NAN, f64::NAN)
                }
            }
        };
        let airborne: Vec<Vec3> =
            vehicles.iter().flatten().filter(|x| x.z > AIRBORNE).copied().collect();
        let max_speed_commanded = {
            let sh = lock(&self.shared);
            sh.states
                .values()
                .filter(|(s, at)| now - at <= FRESH && s.mode == Mode::Active)
                .map(|(s, _)| s.velocity.norm())
                .fold(0.0, f64::max)
        };
        if e_cvt.is_nan() {
            return None;
        }
        let sample = DemoSample {
            t,
            n_active: active.len(),
            e_s,
            e_cvt,
            e_cvt_reported: reported,
            h,
            min_separation: min_separation(&airborne),
            max_speed_commanded,
            clamped,
        };
        self.samples.push(sample);
        let tr = &mut self.trajectories;
        let previous = tr.positions.last().cloned();
        let row: Vec<Vec3> = vehicles
            .iter()
            .enumerate()
            .map(|(i, p)| p.or_else(|| previous.as_ref().map(|r| r[i])).unwrap_or(dome.center))
            .collect();
        tr.t.push(t);
        tr.subject.push(dome.center);
        tr.positions.push(row);
        Some(sample)
    }

    /// The tessellation of the last evaluation and its density (hot spots frozen where
    /// they were), for the dome snapshot.
    pub fn snapshot(&self) -> Option<SnapshotAt> {
        let (t, dome, field, td, eval) = self.last.as_ref()?;
        let mut frozen = field.clone();
        for h in &mut frozen.hotspots {
            let c = h.center_at(*td);
            (h.polar, h.azimuth, h.polar_rate, h.azimuth_rate) = (c.polar, c.azimuth, 0.0, 0.0);
        }
        Some(SnapshotAt {
            snapshot: Snapshot {
                t: *t,
                dome: *dome,
                sites: eval.cells.iter().map(|c| *c.site()).collect(),
                cells: eval.cells.iter().map(|c| c.vertices().to_vec()).collect(),
                centroids: eval.integrals.iter().map(|i| i.centroid).collect(),
            },
            density: frozen,
        })
    }
}
