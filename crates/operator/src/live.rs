//! Feeding a [`SwarmTracker`] from the live swarm (`status`).

use std::sync::{Arc, Mutex};

use cinedome_wire::{AgentState, DensityUpdate, Keys, Target, decode};
use zenoh::Session;
use zenoh::sample::SampleKind;

use crate::error::Result;
use crate::net;
use crate::status::SwarmTracker;

/// Feed one sample (key, payload) of the swarm's keys into the tracker; `received` is
/// the shared-clock time of reception. Used live and by `replay`.
pub fn feed(tracker: &mut SwarmTracker, keys: &Keys, key: &str, payload: &[u8], received: f64) {
    let prefix = keys.prefix();
    let Some(rest) = key.strip_prefix(prefix).and_then(|r| r.strip_prefix('/')) else {
        return;
    };
    if rest.starts_with("bin/") {
        match decode::<AgentState>(payload) {
            Ok(s) => tracker.on_state(s, received),
            Err(e) => {
                tracing::debug!(%key, error = %e, "state does not decode");
                tracker.on_rejected();
            }
        }
    } else if rest == "target" {
        match decode::<Target>(payload) {
            Ok(t) => tracker.on_target(t, received),
            Err(_) => tracker.on_rejected(),
        }
    } else if rest == "density" {
        match decode::<DensityUpdate>(payload) {
            Ok(d) => tracker.on_density(d),
            Err(_) => tracker.on_rejected(),
        }
    } else if let Some(id) = keys.parse_agent_id(key, "alive") {
        // recorded liveliness changes: `{"alive":true|false}`
        let alive = serde_json::from_slice::<serde_json::Value>(payload)
            .ok()
            .and_then(|v| v.get("alive").and_then(serde_json::Value::as_bool));
        if let Some(a) = alive {
            tracker.on_alive(id, a);
        }
    }
}

/// The payload a recording stores for a liveliness change.
pub fn liveliness_payload(alive: bool) -> Vec<u8> {
    format!("{{\"alive\":{alive}}}").into_bytes()
}

/// Subscribe to the swarm's keys and liveliness and keep `tracker` up to date until the
/// returned tasks are aborted.
pub async fn watch(
    session: &Session,
    keys: &Keys,
    tracker: Arc<Mutex<SwarmTracker>>,
) -> Result<Vec<tokio::task::JoinHandle<()>>> {
    let (sub, live) = crate::net::subscribe_swarm(session, keys).await?;
    // the latest target and density, if a holder has them
    let current = crate::edit::fetch(session, keys, std::time::Duration::from_millis(500)).await?;
    {
        let mut t = tracker.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
        if let Some(target) = current.target {
            t.on_target(target, net::now());
        }
        if let Some(d) = current.density {
            t.on_density(d);
        }
    }
    let (k1, t1) = (keys.clone(), tracker.clone());
    let a = tokio::spawn(async move {
        while let Ok(s) = sub.recv_async().await {
            let mut t = t1.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
            feed(&mut t, &k1, s.key_expr().as_str(), &s.payload().to_bytes(), net::now());
        }
    });
    let (k2, t2) = (keys.clone(), tracker);
    let b = tokio::spawn(async move {
        while let Ok(s) = live.recv_async().await {
            if let Some(id) = k2.parse_agent_id(s.key_expr().as_str(), "alive") {
                let mut t = t2.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
                t.on_alive(id, s.kind() == SampleKind::Put);
            }
        }
    });
    Ok(vec![a, b])
}
