//! Shared harness for the workspace integration tests.

/// Agents over real Zenoh sessions on 127.0.0.1: a hub peer listening on a free port,
/// one session per agent connecting to it, multicast scouting off everywhere.
pub mod zenoh_loopback {
    use std::collections::HashMap;
    use std::future::IntoFuture;
    use std::sync::{Arc, Mutex};
    use std::time::Duration;

    use cinedome_agent::config::{AgentConfig, ZenohConfig};
    use cinedome_agent::driver::{self, DriverError, DriverReport};
    use cinedome_agent::{KinematicVehicle, Vehicle};
    use cinedome_coverage::geometry::Vec3;
    use cinedome_wire::{AgentState, Keys, decode};
    use tokio::task::JoinHandle;
    use tokio_util::sync::CancellationToken;
    use zenoh::Session;
    use zenoh::pubsub::Subscriber;

    /// Agent swarms share two cores with everything else: one swarm test at a time keeps
    /// their timing meaningful. Hold the guard for the whole test.
    pub async fn one_swarm_at_a_time() -> tokio::sync::MutexGuard<'static, ()> {
        static SWARMS: tokio::sync::Mutex<()> = tokio::sync::Mutex::const_new(());
        SWARMS.lock().await
    }

    /// A TCP port on 127.0.0.1 that was free a moment ago.
    pub fn free_port() -> u16 {
        std::net::TcpListener::bind("127.0.0.1:0")
            .and_then(|l| l.local_addr())
            .map(|a| a.port())
            .expect("no free loopback port")
    }

    /// `fut` or a panic naming `what` after `secs`.
    pub async fn within<T>(secs: f64, what: &str, fut: impl IntoFuture<Output = T>) -> T {
        match tokio::time::timeout(Duration::from_secs_f64(secs), fut.into_future()).await {
            Ok(v) => v,
            Err(_) => panic!("timed out after {secs} s: {what}"),
        }
    }

    /// The hub: a peer listening on `tcp/127.0.0.1:<port>`.
    pub async fn open_hub(port: u16) -> Session {
        let mut c = zenoh::Config::default();
        for (k, v) in [
            ("mode", "\"peer\"".to_owned()),
            ("listen/endpoints", format!("[\"tcp/127.0.0.1:{port}\"]")),
            ("connect/endpoints", "[]".to_owned()),
            ("scouting/multicast/enabled", "false".to_owned()),
            ("transport/link/tx/lease", "1000".to_owned()),
        ] {
            c.insert_json5(k, &v).expect("hub config");
        }
        within(10.0, "open hub", zenoh::open(c)).await.expect("hub session")
    }

    /// An agent's `[zenoh]` section: a peer on loopback connecting to the hub.
    pub fn agent_zenoh(port: u16) -> ZenohConfig {
        ZenohConfig {
            mode: "peer".into(),
            listen: vec!["tcp/127.0.0.1:0".into()],
            connect: vec![format!("tcp/127.0.0.1:{port}")],
            multicast_scouting: false,
            lease_ms: 1000,
        }
    }

    /// One running agent.
    #[derive(Debug)]
    pub struct RunningAgent {
        pub id: u32,
        pub stop: CancellationToken,
        pub task: JoinHandle<Result<DriverReport, DriverError>>,
    }

    impl RunningAgent {
        /// Clean shutdown; returns the driver's report.
        pub async fn shutdown(self) -> DriverReport {
            self.stop.cancel();
            within(10.0, "agent shutdown", self.task)
                .await
                .expect("agent task panicked")
                .expect("agent failed")
        }

        /// Kill without any goodbye (the task is aborted, the session dropped).
        pub fn kill(self) {
            self.task.abort();
        }
    }

    /// Start agent `id` with a kinematic vehicle at `start`.
    pub fn spawn_agent(id: u32, config: AgentConfig, start: Vec3) -> RunningAgent {
        let stop = CancellationToken::new();
        let vehicle: Box<dyn Vehicle> = Box::new(KinematicVehicle::new(start));
        let task = tokio::spawn(driver::run(id, config, vehicle, stop.clone()));
        RunningAgent { id, stop, task }
    }

    /// Everything the hub has seen of the agents' states.
    #[derive(Debug, Default)]
    pub struct Observed {
        pub latest: HashMap<u32, AgentState>,
        pub states: u64,
        /// States whose commanded velocity was not finite or above `max_speed`.
        pub bad_commands: u64,
        pub undecodable: u64,
        /// Last state key of each agent.
        pub keys: HashMap<u32, String>,
    }

    impl Observed {
        /// Σ ‖p_i − c_i‖ over the latest states of `ids` (∞ until all are seen).
        pub fn e_cvt(&self, ids: &[u32]) -> f64 {
            let states: Vec<&AgentState> = ids.iter().filter_map(|i| self.latest.get(i)).collect();
            if states.len() < ids.len() {
                return f64::INFINITY;
            }
            states.iter().map(|s| (s.projection - s.centroid).norm()).sum()
        }
    }

    /// The hub's subscription to every agent state of a swarm.
    #[derive(Debug)]
    pub struct StateWatch {
        pub observed: Arc<Mutex<Observed>>,
        _sub: Subscriber<()>,
    }

    impl StateWatch {
        pub async fn new(hub: &Session, keys: &Keys, max_speed: f64) -> StateWatch {
            let observed = Arc::new(Mutex::new(Observed::default()));
            let o = observed.clone();
            let sub = hub
                .declare_subscriber(keys.all_agent_states())
                .callback(move |s| {
                    let mut o = o.lock().expect("observer lock");
                    match decode::<AgentState>(&s.payload().to_bytes()) {
                        Ok(state) => {
                            o.states += 1;
                            let v = state.velocity;
                            if !v.iter().all(|c| c.is_finite()) || v.norm() > max_speed + 1e-9 {
                                o.bad_commands += 1;
                            }
                            o.keys.insert(state.id, s.key_expr().as_str().to_owned());
                            o.latest.insert(state.id, state);
                        }
                        Err(_) => o.undecodable += 1,
                    }
                })
                .await
                .expect("state subscriber");
            StateWatch { observed, _sub: sub }
        }

        /// Latest states of the given ids (those seen).
        pub fn latest(&self, ids: &[u32]) -> Vec<AgentState> {
            let o = self.observed.lock().expect("observer lock");
            ids.iter().filter_map(|id| o.latest.get(id).cloned()).collect()
        }

        /// Σ ‖p_i − c_i‖ over the latest states of `ids` (∞ until all are seen).
        pub fn e_cvt(&self, ids: &[u32]) -> f64 {
            self.observed.lock().expect("observer lock").e_cvt(ids)
        }

        /// Poll until `cond` holds on the observations or `secs` pass; returns whether it
        /// held. `cond` runs under the observer's lock: use its argument, not `self`.
        pub async fn wait_for(&self, secs: f64, mut cond: impl FnMut(&Observed) -> bool) -> bool {
            let deadline = tokio::time::Instant::now() + Duration::from_secs_f64(secs);
            loop {
                if cond(&self.observed.lock().expect("observer lock")) {
                    return true;
                }
                if tokio::time::Instant::now() >= deadline {
                    return false;
                }
                tokio::time::sleep(Duration::from_millis(50)).await;
            }
        }
    }
}
