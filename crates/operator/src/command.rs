//! `cinedome-operator swarm start|hold|land|return [--id ID]`: send one command and
//! wait for the agents' acks.

use std::collections::{BTreeMap, BTreeSet};
use std::time::Duration;

use cinedome_wire::{CommandAck, CommandKind, Keys, SCHEMA_VERSION, SwarmCommand, decode};
use serde::Serialize;
use zenoh::Session;

use crate::error::{OperatorError, Result};
use crate::net;

/// Who answered a command.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CommandReport {
    pub seq: u64,
    pub command: CommandKind,
    pub target: Option<u32>,
    /// Agents expected to answer (alive agents, or the one addressed).
    pub expected: Vec<u32>,
    /// Acks by agent id.
    pub acks: BTreeMap<u32, CommandAck>,
    /// Expected agents that did not answer in time.
    pub missing: Vec<u32>,
}

impl CommandReport {
    /// Every expected agent accepted (and at least one answered).
    pub fn all_accepted(&self) -> bool {
        self.missing.is_empty() && !self.acks.is_empty() && self.acks.values().all(|a| a.accepted)
    }

    /// One line per agent.
    pub fn lines(&self) -> Vec<String> {
        let mut out: Vec<String> = self
            .acks
            .values()
            .map(|a| match (&a.accepted, &a.reason) {
                (true, _) => format!("agent {}: accepted, mode {:?}", a.id, a.mode),
                (false, r) => format!(
                    "agent {}: REFUSED ({}), mode {:?}",
                    a.id,
                    r.as_deref().unwrap_or("no reason given"),
                    a.mode
                ),
            })
            .collect();
        out.extend(self.missing.iter().map(|id| format!("agent {id}: no ack")));
        if self.expected.is_empty() && self.acks.is_empty() {
            out.push("no agent answered (none alive?)".into());
        }
        out
    }
}

/// Ids of the agents whose liveliness tokens are present.
pub async fn alive_agents(
    session: &Session,
    keys: &Keys,
    timeout: Duration,
) -> Result<BTreeSet<u32>> {
    let replies = session
        .liveliness()
        .get(keys.all_alive())
        .timeout(timeout)
        .await
        .map_err(OperatorError::zenoh)?;
    let mut ids = BTreeSet::new();
    while let Ok(r) = replies.recv_async().await {
        if let Ok(s) = r.result()
            && let Some(id) = keys.parse_agent_id(s.key_expr().as_str(), "alive")
        {
            ids.insert(id);
        }
    }
    Ok(ids)
}

/// Send `command` (to agent `target`, or all) and collect acks until every expected agent
/// answered or `timeout` passed.
pub async fn send(
    session: &Session,
    keys: &Keys,
    command: CommandKind,
    target: Option<u32>,
    timeout: Duration,
) -> Result<CommandReport> {
    let acks_sub =
        session.declare_subscriber(keys.all_acks()).await.map_err(OperatorError::zenoh)?;
    let expected: BTreeSet<u32> = match target {
        Some(id) => [id].into(),
        None => alive_agents(session, keys, Duration::from_millis(500).min(timeout)).await?,
    };
    let stamp = net::now();
    let seq = (stamp * 1e6) as u64;
    let msg = SwarmCommand { schema: SCHEMA_VERSION, seq, command, target, stamp };
    net::put(session, &keys.command(), &msg).await?;
    tracing::info!(?command, ?target, seq, expected = expected.len(), "command sent");
    let mut acks = BTreeMap::new();
    let deadline = tokio::time::Instant::now() + timeout;
    loop {
        if !expected.is_empty() && expected.iter().all(|id| acks.contains_key(id)) {
            break;
        }
        match tokio::time::timeout_at(deadline, acks_sub.recv_async()).await {
            Err(_) | Ok(Err(_)) => break,
            Ok(Ok(sample)) => match decode::<CommandAck>(&sample.payload().to_bytes()) {
                Ok(ack) if ack.seq == seq && target.is_none_or(|t| t == ack.id) => {
                    acks.insert(ack.id, ack);
                }
                Ok(_) => {}
                Err(e) => tracing::warn!(error = %e, "ignoring an ack that does not decode"),
            },
        }
    }
    let missing = expected.iter().filter(|id| !acks.contains_key(id)).copied().collect();
    Ok(CommandReport {
        seq,
        command,
        target,
        expected: expected.into_iter().collect(),
        acks,
        missing,
    })
}
