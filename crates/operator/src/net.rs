//! Zenoh plumbing shared by the commands: opening a session on explicit endpoints,
//! the shared clock, JSON puts, and "latest value" queries.

use std::time::{Duration, SystemTime, UNIX_EPOCH};

use cinedome_wire::{WireMessage, decode, encode};
pub use zenoh::Session;
use zenoh::bytes::Encoding;
use zenoh::query::{ConsolidationMode, QueryTarget};

use crate::error::{OperatorError, Result};

/// Where the session connects and listens.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct NetOptions {
    /// Endpoints to connect to, e.g. `tcp/127.0.0.1:7447`.
    pub connect: Vec<String>,
    /// Endpoints to listen on.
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
    if !opts.listen.is_empty() {
        set(&mut config, "listen/endpoints", list(&opts.listen))?;
    } else {
        // a pure client of the swarm needs no listener
        set(&mut config, "listen/endpoints", "[]".into())?;
    }
    zenoh::open(config).await.map_err(OperatorError::zenoh)
}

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
    let replies = session
        .get(key)
        .target(QueryTarget::All)
        .consolidation(ConsolidationMode::None)
        .timeout(timeout)
        .await
        .map_err(OperatorError::zenoh)?;
    let mut out = Vec::new();
    while let Ok(reply) = replies.recv_async().await {
        match reply.result() {
            Ok(sample) => match decode_fn(&sample.payload().to_bytes()) {
                Ok(v) => out.push(v),
                Err(e) => tracing::warn!(%key, error = %e, "ignoring a reply that does not decode"),
            },
            Err(e) => tracing::debug!(%key, error = ?e, "error reply"),
        }
    }
    Ok(out)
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
