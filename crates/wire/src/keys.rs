//! Key expressions of one swarm, all under `cinedome/<swarm>/`.
//!
//! | key | payload | who publishes |
//! | --- | --- | --- |
//! | `cinedome/<swarm>/bin/<ring>/<sector>/agent/<id>/state` | [`AgentState`](crate::AgentState) | agent `id`, every control period, in the bin of its direction |
//! | `cinedome/<swarm>/target` | [`Target`](crate::Target) | operator |
//! | `cinedome/<swarm>/density` | [`DensityUpdate`](crate::DensityUpdate) | operator |
//! | `cinedome/<swarm>/cmd` | [`SwarmCommand`](crate::SwarmCommand) | operator |
//! | `cinedome/<swarm>/ack/<id>` | [`CommandAck`](crate::CommandAck) | agent `id` |
//! | `cinedome/<swarm>/alive/<id>` | liveliness token (no payload) | agent `id` |

use std::fmt;

use crate::bins::{Bin, BinSelector};
use crate::error::WireError;

/// First chunk of every key.
pub const ROOT: &str = "cinedome";

/// The keys of one swarm. The swarm name is one key chunk of `[A-Za-z0-9_-]`.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct Keys {
    prefix: String,
}

/// A swarm name that cannot be a key chunk.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BadSwarmName(pub String);

impl fmt::Display for BadSwarmName {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "swarm name {:?} must be 1-64 characters of A-Z a-z 0-9 _ -", self.0)
    }
}

impl std::error::Error for BadSwarmName {}

impl Keys {
    /// Keys for swarm `swarm`.
    pub fn new(swarm: &str) -> Result<Self, BadSwarmName> {
        let ok = !swarm.is_empty()
            && swarm.len() <= 64
            && swarm.chars().all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-');
        if ok {
            Ok(Keys { prefix: format!("{ROOT}/{swarm}") })
        } else {
            Err(BadSwarmName(swarm.into()))
        }
    }

    /// `cinedome/<swarm>`.
    pub fn prefix(&self) -> &str {
        &self.prefix
    }

    /// Where agent `id` publishes its state while its direction is in `bin`.
    pub fn agent_state(&self, bin: Bin, id: u32) -> String {
        format!("{}/bin/{}/{}/agent/{id}/state", self.prefix, bin.ring, bin.sector)
    }

    /// Subscription key for the states of every agent in the bins of `selector`.
    pub fn agent_states_in(&self, selector: BinSelector) -> String {
        match selector {
            BinSelector::All => format!("{}/bin/*/*/agent/*/state", self.prefix),
            BinSelector::Ring(r) => format!("{}/bin/{r}/*/agent/*/state", self.prefix),
            BinSelector::Bin(b) => {
                format!("{}/bin/{}/{}/agent/*/state", self.prefix, b.ring, b.sector)
            }
        }
    }

    /// Subscription key for every state of the swarm (status consoles, recorders).
    pub fn all_agent_states(&self) -> String {
        self.agent_states_in(BinSelector::All)
    }

    /// Subscription key for one agent's state wherever it is.
    pub fn one_agent_state(&self, id: u32) -> String {
        format!("{}/bin/*/*/agent/{id}/state", self.prefix)
    }

    /// The subject's track.
    pub fn target(&self) -> String {
        format!("{}/target", self.prefix)
    }

    /// The density.
    pub fn density(&self) -> String {
        format!("{}/density", self.prefix)
    }

    /// Swarm commands.
    pub fn command(&self) -> String {
        format!("{}/cmd", self.prefix)
    }

    /// Agent `id`'s command acks.
    pub fn ack(&self, id: u32) -> String {
        format!("{}/ack/{id}", self.prefix)
    }

    /// Every agent's acks.
    pub fn all_acks(&self) -> String {
        format!("{}/ack/*", self.prefix)
    }

    /// Agent `id`'s liveliness token.
    pub fn alive(&self, id: u32) -> String {
        format!("{}/alive/{id}", self.prefix)
    }

    /// Every agent's liveliness token.
    pub fn all_alive(&self) -> String {
        format!("{}/alive/*", self.prefix)
    }

    /// The agent id in a state key (`…/bin/<r>/<s>/agent/<id>/state`).
    pub fn parse_agent_state(&self, key: &str) -> Result<(Bin, u32), WireError> {
        let bad = |reason: &str| WireError::KeyMismatch { key: key.into(), reason: reason.into() };
        let rest = key
            .strip_prefix(self.prefix.as_str())
            .and_then(|r| r.strip_prefix("/bin/"))
            .ok_or_else(|| bad("not a state key of this swarm"))?;
        let parts: Vec<&str> = rest.split('/').collect();
        match parts.as_slice() {
            [ring, sector, "agent", id, "state"] => {
                let num = |s: &str| s.parse::<u32>().map_err(|_| bad("non-numeric chunk"));
                Ok((Bin { ring: num(ring)?, sector: num(sector)? }, num(id)?))
            }
            _ => Err(bad("expected bin/<ring>/<sector>/agent/<id>/state")),
        }
    }

    /// The agent id in a liveliness or ack key (`…/alive/<id>`, `…/ack/<id>`).
    pub fn parse_agent_id(&self, key: &str, kind: &str) -> Option<u32> {
        key.strip_prefix(self.prefix.as_str())?
            .strip_prefix('/')?
            .strip_prefix(kind)?
            .strip_prefix('/')?
            .parse()
            .ok()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_round_trip() {
        let k = Keys::new("film-1").unwrap();
        let key = k.agent_state(Bin { ring: 3, sector: 17 }, 42);
        assert_eq!(key, "cinedome/film-1/bin/3/17/agent/42/state");
        assert_eq!(k.parse_agent_state(&key).unwrap(), (Bin { ring: 3, sector: 17 }, 42));
        assert!(k.parse_agent_state("cinedome/film-1/bin/3/x/agent/42/state").is_err());
        assert!(k.parse_agent_state("cinedome/other/bin/3/1/agent/42/state").is_err());
        assert_eq!(k.parse_agent_id("cinedome/film-1/alive/7", "alive"), Some(7));
        assert_eq!(k.parse_agent_id("cinedome/film-1/alive/x", "alive"), None);
        assert_eq!(k.target(), "cinedome/film-1/target");
        assert_eq!(
            k.agent_states_in(BinSelector::Ring(2)),
            "cinedome/film-1/bin/2/*/agent/*/state"
        );
    }

    #[test]
    fn swarm_names_are_single_chunks() {
        for bad in ["", "a/b", "a*", "a b", "$x", &"x".repeat(65)] {
            assert!(Keys::new(bad).is_err(), "{bad:?}");
        }
    }
}
