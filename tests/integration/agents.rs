//! Agents over real Zenoh sessions on 127.0.0.1 with kinematic vehicles.
//!
//! Each test opens its own hub (a listening peer on a free port) and one session per
//! agent; multicast scouting is off; every await is under a timeout.

use std::time::{Duration, Instant};

use cinedome_agent::AgentLaw;
use cinedome_agent::config::AgentConfig;
use cinedome_coverage::density::{DensityField, Hotspot};
use cinedome_coverage::geometry::{Hemisphere, Spherical, Vec3};
use cinedome_coverage::laws::{Gains, Law};
use cinedome_coverage::metrics::{Metrics, metrics};
use cinedome_coverage::quadrature::QuadratureConfig;
use cinedome_coverage::swarm::{self, SwarmEvaluator};
use cinedome_tests::zenoh_loopback::{
    StateWatch, agent_zenoh, free_port, one_swarm_at_a_time, open_hub, spawn_agent, within,
};
use cinedome_wire::{Keys, Mode};
use zenoh::bytes::Encoding;

const RADIUS: f64 = 8.0;
const MAX_SPEED: f64 = 3.0;

fn agent_config(port: u16, swarm: &str, law: AgentLaw) -> AgentConfig {
    let mut cfg = AgentConfig {
        swarm: swarm.into(),
        law,
        rate_hz: 10.0,
        auto_start: true,
        zenoh: agent_zenoh(port),
        ..AgentConfig::default()
    };
    cfg.gains.kappa = 2.0;
    cfg.gains.kappa_n = 2.0;
    cfg.dome.radius = RADIUS;
    cfg.limits.max_speed = MAX_SPEED;
    cfg.limits.max_vertical_speed = MAX_SPEED;
    cfg.limits.min_altitude = -100.0;
    cfg.timeouts.neighbour = 1.0;
    cfg
}

/// n start positions in a cluster off the pole.
fn cluster(n: usize) -> Vec<Vec3> {
    (0..n)
        .map(|i| {
            let s = Spherical { polar: 0.3 + 0.06 * (i as f64).sqrt(), azimuth: i as f64 * 2.399 };
            s.unit() * RADIUS
        })
        .collect()
}

fn ids(n: u32) -> Vec<u32> {
    (0..n).collect()
}

fn hot_spot_density_json(version: u64, epoch: f64, polar: f64, azimuth: f64) -> String {
    format!(
        r#"{{"schema": 1, "version": {version}, "epoch": {epoch},
            "field": {{"floor": 0.05, "hotspots": [{{"polar": {polar}, "azimuth": {azimuth}, "sigma": 3.0, "amplitude": 10}}]}}}}"#
    )
}

fn now_unix() -> f64 {
    cinedome_agent::driver::shared_clock_now()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_hot_spot_published_as_raw_json_moves_the_swarm() {
    let _serial = one_swarm_at_a_time().await;
    let port = free_port();
    let hub = open_hub(port).await;
    let keys = Keys::new("hotspot").unwrap();
    let watch = StateWatch::new(&hub, &keys, MAX_SPEED).await;
    let n = 6;
    let agents: Vec<_> = cluster(n as usize)
        .into_iter()
        .enumerate()
        .map(|(i, x)| spawn_agent(i as u32, agent_config(port, "hotspot", AgentLaw::TvdD0), x))
        .collect();
    let spread = watch.wait_for(25.0, |o| o.latest.len() == n as usize).await;
    assert!(spread, "not every agent was heard");
    assert!(watch.wait_for(25.0, |o| o.e_cvt(&ids(n)) < 0.5).await, "no spread");
    let hot = Spherical { polar: 1.1, azimuth: -2.0 }.unit();
    let mean_angle = |w: &StateWatch| {
        let s = w.latest(&ids(n));
        s.iter().map(|s| s.position.normalize().dot(&hot).acos()).sum::<f64>() / s.len() as f64
    };
    let before = mean_angle(&watch);
    // A plain Zenoh publisher, raw JSON bytes, as a Python client would send.
    let published = Instant::now();
    let json = hot_spot_density_json(7, now_unix(), 1.1, -2.0);
    within(
        5.0,
        "density put",
        hub.put(keys.density(), json.into_bytes()).encoding(Encoding::APPLICATION_JSON),
    )
    .await
    .unwrap();
    let all_updated = watch
        .wait_for(5.0, |o| (0..n).all(|i| o.latest.get(&i).is_some_and(|s| s.density_version == 7)))
        .await;
    let latency = published.elapsed();
    assert!(all_updated, "not every agent switched to the new density");
    eprintln!("density publish -> updated state on all {n} agents: {latency:?}");
    tokio::time::sleep(Duration::from_secs(8)).await;
    let after = mean_angle(&watch);
    assert!(after < before - 0.15, "mean angle to the hot spot {before} -> {after}");
    assert_eq!(watch.observed.lock().unwrap().bad_commands, 0);
    for a in agents {
        let report = a.shutdown().await;
        assert!(report.ticks > 100);
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_killed_agent_is_dropped_and_a_new_one_is_absorbed() {
    let _serial = one_swarm_at_a_time().await;
    let port = free_port();
    let hub = open_hub(port).await;
    let keys = Keys::new("churn").unwrap();
    let watch = StateWatch::new(&hub, &keys, MAX_SPEED).await;
    let n = 6u32;
    let cfg = agent_config(port, "churn", AgentLaw::Lloyd);
    let mut agents: Vec<_> = cluster(n as usize)
        .into_iter()
        .enumerate()
        .map(|(i, x)| spawn_agent(i as u32, cfg.clone(), x))
        .collect();
    assert!(watch.wait_for(30.0, |o| o.e_cvt(&ids(n)) < 0.4).await, "no spread");
    // Liveliness: one token per agent.
    let tokens =
        within(5.0, "liveliness get", hub.liveliness().get(keys.all_alive())).await.unwrap();
    let mut alive = 0;
    while let Ok(Ok(_)) = tokio::time::timeout(Duration::from_secs(2), tokens.recv_async()).await {
        alive += 1;
    }
    assert_eq!(alive, n, "liveliness tokens");
    let victim = agents.pop().unwrap();
    let victim_id = victim.id;
    let x_victim = watch.latest(&[victim_id])[0].position;
    victim.kill();
    let killed = Instant::now();
    let rest = ids(n - 1);
    let dropped = watch
        .wait_for(5.0, |o| {
            rest.iter().all(|i| o.latest.get(i).is_some_and(|s| !s.neighbours.contains(&victim_id)))
        })
        .await;
    assert!(dropped, "the others still list the killed agent");
    eprintln!("killed agent dropped by all after {:?}", killed.elapsed());
    assert!(watch.wait_for(30.0, |o| o.e_cvt(&ids(n - 1)) < 0.4).await, "no re-spread");
    // A new agent where the killed one was.
    let newcomer = spawn_agent(10, cfg.clone(), x_victim * 0.98 + Vec3::new(0.2, 0.1, 0.0));
    let absorbed = watch
        .wait_for(30.0, |o| {
            let all: Vec<u32> = rest.iter().copied().chain([10]).collect();
            let listed =
                rest.iter().any(|i| o.latest.get(i).is_some_and(|s| s.neighbours.contains(&10)));
            let states: Vec<_> = all.iter().filter_map(|i| o.latest.get(i)).collect();
            listed
                && states.len() == all.len()
                && states.iter().map(|s| (s.projection - s.centroid).norm()).sum::<f64>() < 0.4
        })
        .await;
    assert!(absorbed, "the new agent was not absorbed");
    assert_eq!(watch.observed.lock().unwrap().bad_commands, 0);
    newcomer.shutdown().await;
    for a in agents {
        a.shutdown().await;
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn garbage_on_every_key_is_counted_and_never_reaches_a_command() {
    let _serial = one_swarm_at_a_time().await;
    let port = free_port();
    let hub = open_hub(port).await;
    let keys = Keys::new("garbage").unwrap();
    let watch = StateWatch::new(&hub, &keys, MAX_SPEED).await;
    let n = 4u32;
    let agents: Vec<_> = cluster(n as usize)
        .into_iter()
        .enumerate()
        .map(|(i, x)| {
            spawn_agent(i as u32, agent_config(port, "garbage", AgentLaw::TvdD1Tangent), x)
        })
        .collect();
    assert!(watch.wait_for(20.0, |o| o.latest.len() == n as usize).await);
    let valid_density = hot_spot_density_json(3, now_unix(), 0.8, 0.5);
    let bad_payloads: Vec<Vec<u8>> = vec![
        b"\x00\xffnot json".to_vec(),
        valid_density.as_bytes()[..valid_density.len() / 2].to_vec(),
        valid_density.replace("\"schema\": 1", "\"schema\": 99").into_bytes(),
        br#"{"schema":1,"stamp":1e999,"position":[0,0,0],"velocity":[0,0,0]}"#.to_vec(),
        br#"{"schema":1,"seq":1,"command":"selfdestruct","stamp":0}"#.to_vec(),
        Vec::new(),
    ];
    let state_keys: Vec<String> = {
        let o = watch.observed.lock().unwrap();
        o.keys
            .values()
            .map(|k| k.replace("/agent/", "/agent/9").replace("/agent/9", "/agent/99"))
            .collect()
    };
    let mut targets = vec![keys.target(), keys.density(), keys.command()];
    targets.extend(state_keys);
    for _round in 0..3 {
        for key in &targets {
            for p in &bad_payloads {
                within(
                    5.0,
                    "garbage put",
                    hub.put(key.as_str(), p.clone()).encoding(Encoding::APPLICATION_JSON),
                )
                .await
                .unwrap();
            }
        }
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    // A state whose payload names another agent than its key.
    let some = watch.latest(&[0])[0].clone();
    let mut forged = some.clone();
    forged.id = 42;
    let key = watch.observed.lock().unwrap().keys[&0].clone();
    hub.put(key, cinedome_wire::encode(&forged)).await.unwrap();
    let counted = watch
        .wait_for(5.0, |o| {
            (0..n).all(|i| o.latest.get(&i).is_some_and(|s| s.health.rejected >= 3 * 3 * 6))
        })
        .await;
    let rejected: Vec<u64> = watch.latest(&ids(n)).iter().map(|s| s.health.rejected).collect();
    assert!(counted, "rejections per agent: {rejected:?}");
    tokio::time::sleep(Duration::from_millis(500)).await;
    for s in watch.latest(&ids(n)) {
        assert_eq!(s.mode, Mode::Active, "agent {} left active mode", s.id);
        assert_eq!(s.density_version, 0, "a broken density was used");
        assert!(!s.neighbours.contains(&42) && !s.neighbours.contains(&99));
    }
    assert_eq!(watch.observed.lock().unwrap().bad_commands, 0);
    for a in agents {
        let report = a.shutdown().await;
        assert!(report.counters.rejected_total() >= 3 * 3 * 6, "{:?}", report.counters);
    }
}

fn dome() -> Hemisphere {
    Hemisphere::new(Vec3::zeros(), RADIUS).unwrap()
}

/// A floor and one hot spot: breaks the dome's rotational symmetry, so the CVT is unique.
fn hot_spot_density() -> DensityField {
    DensityField {
        floor: 0.05,
        hotspots: vec![Hotspot::fixed(Spherical { polar: 0.9, azimuth: 0.4 }, 3.0, 10.0)],
    }
}

/// The simulator's loop: `SwarmEvaluator` + `swarm::velocities`, explicit Euler.
fn centralized(start: &[Vec3], law: Law, kappa: f64, seconds: f64) -> (Vec<Vec3>, Metrics) {
    let dome = dome();
    let density = hot_spot_density();
    let mut eval = SwarmEvaluator::new(QuadratureConfig::default());
    let gains = Gains { kappa, kappa_n: kappa };
    let radii = vec![RADIUS; start.len()];
    let dt = 0.05;
    let mut x = start.to_vec();
    for _ in 0..(seconds / dt) as usize {
        let e = eval.evaluate(&dome, &x, &density, 0.0, law.needs()).unwrap();
        let v =
            swarm::velocities(&dome, &x, &e, law, gains, &radii, Vec3::zeros(), MAX_SPEED).unwrap();
        for (xi, vi) in x.iter_mut().zip(v) {
            *xi += vi * dt;
        }
    }
    let e = eval.evaluate(&dome, &x, &density, 0.0, law.needs()).unwrap();
    let m = metrics(&dome, &x, &e);
    (x, m)
}

/// The smallest, over all pairings, of the largest distance between paired points.
fn best_matching(a: &[Vec3], b: &[Vec3]) -> f64 {
    fn go(a: &[Vec3], b: &[Vec3], used: &mut Vec<bool>, i: usize, worst: f64, best: &mut f64) {
        if worst >= *best {
            return;
        }
        if i == a.len() {
            *best = worst;
            return;
        }
        for j in 0..b.len() {
            if !used[j] {
                used[j] = true;
                go(a, b, used, i + 1, worst.max((a[i] - b[j]).norm()), best);
                used[j] = false;
            }
        }
    }
    let mut best = f64::INFINITY;
    go(a, b, &mut vec![false; b.len()], 0, 0.0, &mut best);
    best
}

/// κ = κ_n of the convergence comparison (1/s).
const KAPPA_CONVERGE: f64 = 4.0;

/// Stated tolerance: the distributed swarm ends within this aggregate E_CVT (m, 6 agents)...
const E_CVT_TOLERANCE: f64 = 0.15;
/// ...and, paired up, every agent within this distance of a centralized position (m).
const POSITION_TOLERANCE: f64 = 0.5;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn six_agents_converge_to_the_centralized_configuration() {
    let _serial = one_swarm_at_a_time().await;
    let port = free_port();
    let hub = open_hub(port).await;
    let keys = Keys::new("converge").unwrap();
    // The hub holds the density and answers the agents' start-up query (late joiners).
    let density_json = format!(
        r#"{{"schema":1,"version":1,"epoch":{},"field":{}}}"#,
        now_unix(),
        serde_json::to_string(&hot_spot_density()).unwrap()
    );
    let _holder = hub
        .declare_queryable(keys.density())
        .callback(move |q| {
            let key = q.key_expr().clone();
            let _ = zenoh::Wait::wait(q.reply(key, density_json.clone()));
        })
        .await
        .unwrap();
    let watch = StateWatch::new(&hub, &keys, MAX_SPEED).await;
    let n = 6u32;
    let start = cluster(n as usize);
    let law = AgentLaw::TvdD0;
    let agents: Vec<_> = start
        .iter()
        .enumerate()
        .map(|(i, x)| {
            // A faster gain so that the slow modes of the CVT settle within the test.
            let mut cfg = agent_config(port, "converge", law);
            cfg.gains.kappa = KAPPA_CONVERGE;
            cfg.gains.kappa_n = KAPPA_CONVERGE;
            spawn_agent(i as u32, cfg, *x)
        })
        .collect();
    let (x_central, m_central) = centralized(&start, Law::TvdD0, KAPPA_CONVERGE, 60.0);
    assert!(m_central.e_cvt < 0.03, "centralized loop did not converge: {m_central:?}");
    // Converged: near-zero E_CVT *and* at the centralized configuration. Near a CVT the
    // swarm can still be drifting along its slow modes (E_CVT already small, positions
    // still moving), so wait for both, within the time bound.
    let converged = watch
        .wait_for(50.0, |o| {
            let s: Vec<_> = (0..n).filter_map(|i| o.latest.get(&i)).collect();
            let positions: Vec<Vec3> = s.iter().map(|s| s.position).collect();
            s.len() == n as usize
                && s.iter().all(|s| s.density_version == 1)
                && s.iter().map(|s| (s.projection - s.centroid).norm()).sum::<f64>() < 0.1
                && best_matching(&positions, &x_central) < POSITION_TOLERANCE
        })
        .await;
    let states = watch.latest(&ids(n));
    let positions: Vec<Vec3> = states.iter().map(|s| s.position).collect();
    assert!(
        converged,
        "distributed E_CVT {}, {} m from the centralized configuration",
        watch.e_cvt(&ids(n)),
        best_matching(&positions, &x_central)
    );
    // Evaluate the distributed configuration with the centralized math.
    let x_distributed: Vec<Vec3> = states.iter().map(|s| s.position).collect();
    let mut eval = SwarmEvaluator::new(QuadratureConfig::default());
    let e = eval
        .evaluate(&dome(), &x_distributed, &hot_spot_density(), 0.0, Law::TvdD0.needs())
        .unwrap();
    let m_distributed = metrics(&dome(), &x_distributed, &e);
    eprintln!("centralized {m_central:?}\ndistributed {m_distributed:?}");
    assert!(m_distributed.e_cvt < E_CVT_TOLERANCE, "{m_distributed:?}");
    assert!(m_distributed.e_s < 0.05 * f64::from(n), "{m_distributed:?}");
    assert!((m_distributed.cost - m_central.cost).abs() < 0.02 * m_central.cost);
    // Agents are interchangeable: the same configuration means the same set of points
    // (asynchronous timing may hand a spot to a different agent than the centralized loop).
    let worst = best_matching(&x_distributed, &x_central);
    assert!(worst < POSITION_TOLERANCE, "configurations differ by {worst} m");
    assert_eq!(watch.observed.lock().unwrap().bad_commands, 0);
    for a in agents {
        a.shutdown().await;
    }
}
