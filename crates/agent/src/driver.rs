//! The async driver: moves bytes between Zenoh and the core, and time into it.
//!
//! One Zenoh session per agent; callback subscribers push raw payloads into one channel
//! that the control loop drains; the loop ticks the core at its deadline (or at once when
//! a new density or command arrives), sends the command to the vehicle, publishes the
//! state on its bin key and follows the core's bin interest by declaring/undeclaring
//! state subscribers.

use std::collections::BTreeMap;
use std::time::{Duration, SystemTime, UNIX_EPOCH};

use cinedome_wire::{
    AgentState, BinSelector, DensityUpdate, Keys, SwarmCommand, Target, WireError, decode, encode,
};
use tokio::sync::mpsc;
use tokio_util::sync::CancellationToken;
use zenoh::Session;
use zenoh::bytes::Encoding;
use zenoh::pubsub::Subscriber;
use zenoh::sample::{Locality, Sample, SampleKind};

use crate::config::AgentConfig;
use crate::core::Agent;
use crate::counters::{Channel, Counters};
use crate::session::{SessionConfigError, zenoh_config};
use crate::vehicle::{Vehicle, VelocityCommand};

/// Inbound payloads waiting for the control loop (more are dropped and counted).
const INBOX: usize = 4096;
/// How long to wait for the holder of the current target/density to answer at start.
const INITIAL_QUERY: Duration = Duration::from_millis(500);

/// Why the driver stopped with an error.
#[derive(Debug, thiserror::Error)]
pub enum DriverError {
    #[error(transparent)]
    Config(#[from] crate::config::ConfigError),
    #[error(transparent)]
    SessionConfig(#[from] SessionConfigError),
    #[error("zenoh: {0}")]
    Zenoh(String),
}

fn zerr(e: impl std::fmt::Display) -> DriverError {
    DriverError::Zenoh(e.to_string())
}

/// What a finished run did.
#[derive(Debug, Clone)]
pub struct DriverReport {
    pub ticks: u64,
    pub counters: Counters,
    /// Inbound payloads dropped because the loop fell behind.
    pub inbox_overflow: u64,
}

/// Seconds on the shared clock: UNIX time from the system clock (keep it synced).
pub fn shared_clock_now() -> f64 {
    SystemTime::now().duration_since(UNIX_EPOCH).map_or(0.0, |d| d.as_secs_f64())
}

#[derive(Debug)]
enum Inbound {
    State { key: String, payload: Vec<u8> },
    Target(Vec<u8>),
    Density(Vec<u8>),
    Command(Vec<u8>),
    Left(String),
}

#[derive(Clone)]
struct Inbox {
    tx: mpsc::Sender<Inbound>,
    overflow: std::sync::Arc<std::sync::atomic::AtomicU64>,
}

impl Inbox {
    fn push(&self, msg: Inbound) {
        if self.tx.try_send(msg).is_err() {
            self.overflow.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        }
    }
}

fn payload(sample: &Sample) -> Vec<u8> {
    sample.payload().to_bytes().into_owned()
}

/// Run one agent until `shutdown` is cancelled.
pub async fn run(
    id: u32,
    config: AgentConfig,
    mut vehicle: Box<dyn Vehicle>,
    shutdown: CancellationToken,
) -> Result<DriverReport, DriverError> {
    let keys = Keys::new(&config.swarm).map_err(|e| crate::config::ConfigError::Invalid {
        field: "swarm",
        reason: e.to_string(),
    })?;
    let mut agent = Agent::new(id, config.clone())?;
    let session = zenoh::open(zenoh_config(&config.zenoh)?).await.map_err(zerr)?;
    tracing::info!(agent = id, zid = %session.zid(), law = %config.law, "agent session open");
    let (tx, mut rx) = mpsc::channel(INBOX);
    let inbox = Inbox { tx, overflow: Default::default() };

    let fixed = declare_fixed(&session, &keys, &inbox).await?;
    let _token = session.liveliness().declare_token(keys.alive(id)).await.map_err(zerr)?;
    let mut states = StateSubscriptions::default();
    states.follow(&session, &keys, &inbox, agent.interest()).await?;
    query_current(&session, &keys, &inbox);

    let mut ticks = 0u64;
    let mut yaw = 0.0;
    loop {
        let wait = (agent.poll_timeout() - shared_clock_now()).clamp(0.0, 1.0);
        let tick_now = tokio::select! {
            () = shutdown.cancelled() => break,
            msg = rx.recv() => {
                let Some(msg) = msg else { break };
                handle(&mut agent, &keys, &session, msg).await
            }
            () = tokio::time::sleep(Duration::from_secs_f64(wait)) => true,
        };
        if !tick_now {
            continue;
        }
        ticks += 1;
        let now = shared_clock_now();
        if let Some(x) = vehicle.position() {
            let _ = agent.on_own_position(x, now);
        }
        agent.on_vehicle_health(vehicle.health());
        let tick = agent.tick(now);
        if let Some(action) = tick.action
            && let Err(e) = vehicle.perform(action)
        {
            tracing::warn!(agent = id, ?action, error = %e, "vehicle refused the action");
        }
        yaw = tick.command.yaw;
        if let Err(e) = vehicle.send_velocity(&tick.command) {
            tracing::warn!(agent = id, error = %e, "vehicle refused the setpoint");
        }
        let key = keys.agent_state(tick.state_bin, id);
        if let Err(e) =
            session.put(&key, encode(&tick.state)).encoding(Encoding::APPLICATION_JSON).await
        {
            tracing::warn!(agent = id, error = %e, "state not published");
        }
        if tick.interest_changed {
            tracing::debug!(agent = id, bins = agent.interest().len(), "resubscribing");
            states.follow(&session, &keys, &inbox, agent.interest()).await?;
        }
    }
    // Leave the vehicle stopped, still facing the subject.
    let _ = vehicle.send_velocity(&VelocityCommand::hold(yaw));
    drop(states);
    drop(fixed);
    session.close().await.map_err(zerr)?;
    let overflow = inbox.overflow.load(std::sync::atomic::Ordering::Relaxed);
    tracing::info!(
        agent = id,
        ticks,
        rejected = agent.counters().rejected_total(),
        "agent stopped"
    );
    Ok(DriverReport { ticks, counters: agent.counters().clone(), inbox_overflow: overflow })
}

/// Handle one inbound payload; returns whether to tick right away.
async fn handle(agent: &mut Agent, keys: &Keys, session: &Session, msg: Inbound) -> bool {
    let now = shared_clock_now();
    match msg {
        Inbound::State { key, payload } => {
            match decode::<AgentState>(&payload).and_then(|s| check_state_key(keys, &key, s)) {
                Ok(state) => {
                    let _ = agent.on_neighbour_state(state, now);
                }
                Err(e) => {
                    agent.on_undecodable(Channel::State, &e);
                }
            }
            false
        }
        Inbound::Target(payload) => match decode::<Target>(&payload) {
            Ok(t) => {
                let _ = agent.on_target(t, now);
                false
            }
            Err(e) => {
                agent.on_undecodable(Channel::Target, &e);
                false
            }
        },
        Inbound::Density(payload) => match decode::<DensityUpdate>(&payload) {
            Ok(d) => agent.on_density(d, now).unwrap_or(false),
            Err(e) => {
                agent.on_undecodable(Channel::Density, &e);
                false
            }
        },
        Inbound::Command(payload) => match decode::<SwarmCommand>(&payload) {
            Ok(cmd) => match agent.on_swarm_command(cmd, now) {
                Some(ack) => {
                    if let Err(e) = session
                        .put(keys.ack(agent.id()), encode(&ack))
                        .encoding(Encoding::APPLICATION_JSON)
                        .await
                    {
                        tracing::warn!(agent = agent.id(), error = %e, "ack not published");
                    }
                    true
                }
                None => false,
            },
            Err(e) => {
                agent.on_undecodable(Channel::Command, &e);
                false
            }
        },
        Inbound::Left(key) => {
            if let Some(id) = keys.parse_agent_id(&key, "alive") {
                agent.on_neighbour_left(id, now);
            }
            false
        }
    }
}

fn check_state_key(keys: &Keys, key: &str, state: AgentState) -> Result<AgentState, WireError> {
    let (_, id) = keys.parse_agent_state(key)?;
    if id == state.id {
        Ok(state)
    } else {
        Err(WireError::KeyMismatch { key: key.into(), reason: format!("payload id {}", state.id) })
    }
}

/// Subscribers that live as long as the agent.
struct FixedSubscriptions {
    _target: Subscriber<()>,
    _density: Subscriber<()>,
    _command: Subscriber<()>,
    _alive: Subscriber<()>,
}

async fn declare_fixed(
    session: &Session,
    keys: &Keys,
    inbox: &Inbox,
) -> Result<FixedSubscriptions, DriverError> {
    let i = inbox.clone();
    let target = session
        .declare_subscriber(keys.target())
        .callback(move |s| i.push(Inbound::Target(payload(&s))))
        .await
        .map_err(zerr)?;
    let i = inbox.clone();
    let density = session
        .declare_subscriber(keys.density())
        .callback(move |s| i.push(Inbound::Density(payload(&s))))
        .await
        .map_err(zerr)?;
    let i = inbox.clone();
    let command = session
        .declare_subscriber(keys.command())
        .callback(move |s| i.push(Inbound::Command(payload(&s))))
        .await
        .map_err(zerr)?;
    let i = inbox.clone();
    let alive = session
        .liveliness()
        .declare_subscriber(keys.all_alive())
        .callback(move |s| {
            if s.kind() == SampleKind::Delete {
                i.push(Inbound::Left(s.key_expr().as_str().to_owned()));
            }
        })
        .await
        .map_err(zerr)?;
    Ok(FixedSubscriptions { _target: target, _density: density, _command: command, _alive: alive })
}

/// Ask whoever holds the current target and density (the operator's queryable or a
/// storage) so that an agent joining late does not wait for the next publication.
fn query_current(session: &Session, keys: &Keys, inbox: &Inbox) {
    for (key, is_density) in [(keys.target(), false), (keys.density(), true)] {
        let session = session.clone();
        let inbox = inbox.clone();
        tokio::spawn(async move {
            let Ok(replies) = session.get(&key).timeout(INITIAL_QUERY).await else { return };
            while let Ok(reply) = replies.recv_async().await {
                if let Ok(sample) = reply.result() {
                    let p = payload(sample);
                    inbox.push(if is_density { Inbound::Density(p) } else { Inbound::Target(p) });
                }
            }
        });
    }
}

/// The state subscribers for the core's current bin interest.
#[derive(Default)]
struct StateSubscriptions {
    by_selector: BTreeMap<BinSelector, Subscriber<()>>,
}

impl StateSubscriptions {
    async fn follow(
        &mut self,
        session: &Session,
        keys: &Keys,
        inbox: &Inbox,
        wanted: &[BinSelector],
    ) -> Result<(), DriverError> {
        self.by_selector.retain(|sel, _| wanted.contains(sel));
        for sel in wanted {
            if self.by_selector.contains_key(sel) {
                continue;
            }
            let i = inbox.clone();
            let sub = session
                .declare_subscriber(keys.agent_states_in(*sel))
                // Our own states come back through local subscribers otherwise.
                .allowed_origin(Locality::Remote)
                .callback(move |s| {
                    i.push(Inbound::State {
                        key: s.key_expr().as_str().to_owned(),
                        payload: payload(&s),
                    })
                })
                .await
                .map_err(zerr)?;
            self.by_selector.insert(*sel, sub);
        }
        Ok(())
    }
}
