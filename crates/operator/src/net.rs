//! Zenoh plumbing shared by the commands: opening a session on explicit endpoints,
//! the shared clock, JSON puts, and "latest value" queries.

use std::time::{Duration, SystemTime, UNIX_EPOCH};

use cinedome_wire::{WireMessage, decode, encode};
pub use zenoh::Session;
use zenoh::bytes::Encoding;
use zenoh::query::{ConsolidationMode, QueryTarget};

use crate::error::{OperatorError, Result};

/// The listener used when none is given: a free port on loopback.
pub const DEFAULT_LISTEN: &str = "tcp/127.0.0.1:0";

/// Where the session connects and listens.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct NetOptions {
    /// Endpoints to connect to, e.g. `tcp/127.0.0.1:7447`.
    pub connect: Vec<String>,
    /// Endpoints to listen on (default [`DEFAULT_LISTEN`]).
    pub listen: Vec<String>,
    /// Keep multicast scouting on (real fleets); off by default (local runs).
    pub multicast_scouting: bool,
}

/// Open a peer session with multicast scouting off (unless asked) and the given endpoints.
pub async fn open(opts: &NetOptions) -> Result<Session> {
    let mut config = zenoh::Config::default();
    let set = |config: &mut zenoh::Config, key: &str, value: String| {
        config.insert_json5(key, &value).map_err(|e| OperatorError::invalid(key, e.to_string()))
    };
    set(&mut config, "mode", "\"peer\"".into())?;
    set(&mut config, "scouting/multicast/enabled", opts.multicast_scouting.to_string())?;
    let list = |v: &[String]| serde_json::to_string(v).unwrap_or_else(|_| "[]".into());
    if !opts.connect.is_empty() {
        set(&mut config, "connect/endpoints", list(&opts.connect))?;
    }
    // Without a listener of its own, a peer that learns the other peers by gossip cannot
    // be connected back to and its queries may miss holders; default to a loopback one.
    let listen =
        if opts.listen.is_empty() { vec![DEFAULT_LISTEN.to_string()] } else { opts.listen.clone() };
    set(&mut config, "listen/endpoints", list(&listen))?;
    let session = zenoh::open(config).await.map_err(OperatorError::zenoh)?;
    if !opts.connect.is_empty() {
        settle(&session).await;
    }
    Ok(session)
}

/// Wait (up to [`SETTLE_MAX`]) until a peer is connected, then [`SETTLE`] more for the
/// routes and declarations through it: a one-shot command that publishes or queries at
/// once would otherwise miss peers reached through a hub.
async fn settle(session: &Session) {
    let deadline = tokio::time::Instant::now() + SETTLE_MAX;
    while session.info().peers_zid().await.next().is_none() {
        if tokio::time::Instant::now() >= deadline {
            tracing::warn!("no peer connected yet; publishing anyway");
            return;
        }
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    tokio::time::sleep(SETTLE).await;
}

/// Extra time for routes after the first peer connects.
pub const SETTLE: Duration = Duration::from_millis(250);
/// Longest wait for a first peer.
pub const SETTLE_MAX: Duration = Duration::from_secs(3);

/// Shared-clock time: UNIX seconds.
pub fn now() -> f64 {
    SystemTime::now().duration_since(UNIX_EPOCH).map_or(0.0, |d| d.as_secs_f64())
}

/// Put a wire message as JSON (tagged `application/json`).
pub async fn put<M: WireMessage>(session: &Session, key: &str, msg: &M) -> Result<()> {
    put_bytes(session, key, encode(msg)).await
}

/// Put raw JSON bytes (tagged `application/json`).
pub async fn put_bytes(session: &Session, key: &str, bytes: Vec<u8>) -> Result<()> {
    session.put(key, bytes).encoding(Encoding::APPLICATION_JSON).await.map_err(OperatorError::zenoh)
}

/// Ask every queryable on `key` and decode each reply with `decode_fn`; replies that
/// fail to decode are logged and skipped.
pub async fn query_all<T>(
    session: &Session,
    key: &str,
    timeout: Duration,
    decode_fn: impl Fn(&[u8]) -> Result<T>,
) -> Result<Vec<T>> {
    Ok(query_counted(session, key, timeout, decode_fn).await?.0)
}

/// Like [`query_all`], also counting the queryables that answered at all (a holder that
/// holds nothing yet answers with an error reply).
pub async fn query_counted<T>(
    session: &Session,
    key: &str,
    timeout: Duration,
    decode_fn: impl Fn(&[u8]) -> Result<T>,
) -> Result<(Vec<T>, usize)> {
    let replies = session
        .get(key)
        .target(QueryTarget::All)
        .consolidation(ConsolidationMode::None)
        .timeout(timeout)
        .await
        .map_err(OperatorError::zenoh)?;
    let mut out = Vec::new();
    let mut answered = 0;
    while let Ok(reply) = replies.recv_async().await {
        answered += 1;
        match reply.result() {
            Ok(sample) => match decode_fn(&sample.payload().to_bytes()) {
                Ok(v) => out.push(v),
                Err(e) => tracing::warn!(%key, error = %e, "ignoring a reply that does not decode"),
            },
            Err(e) => tracing::debug!(%key, error = ?e, "error reply (holder without a value)"),
        }
    }
    Ok((out, answered))
}

/// Query a wire message type on `key` from every holder.
pub async fn query_messages<M: WireMessage>(
    session: &Session,
    key: &str,
    timeout: Duration,
) -> Result<Vec<M>> {
    query_all(session, key, timeout, |b| {
        decode::<M>(b).map_err(|e| OperatorError::Encoding(e.to_string()))
    })
    .await
}

/// A subscriber with zenoh's default FIFO channel.
pub type SampleSubscriber =
    zenoh::pubsub::Subscriber<zenoh::handlers::FifoChannelHandler<zenoh::sample::Sample>>;

/// Everything one swarm publishes: its data keys and its agents' liveliness tokens.
pub type SwarmSubscribers = (SampleSubscriber, SampleSubscriber);

/// Subscribe to every key under the swarm's prefix and to its liveliness tokens (with
/// history, so agents already alive are seen): what `status --watch`, the dashboard and
/// `record` all listen to.
pub async fn subscribe_swarm(
    session: &Session,
    keys: &cinedome_wire::Keys,
) -> Result<SwarmSubscribers> {
    let data = session
        .declare_subscriber(format!("{}/**", keys.prefix()))
        .await
        .map_err(OperatorError::zenoh)?;
    let alive = session
        .liveliness()
        .declare_subscriber(keys.all_alive())
        .history(true)
        .await
        .map_err(OperatorError::zenoh)?;
    Ok((data, alive))
}
