//! What an agent knows of the others: the latest state of every agent it hears, with the
//! local time it arrived. Entries older than the neighbour timeout are dropped.

use std::collections::BTreeMap;

use cinedome_coverage::geometry::Vec3;
use cinedome_wire::AgentState;

/// One heard agent.
#[derive(Debug, Clone)]
pub struct Heard {
    pub state: AgentState,
    /// Local (shared-clock) time the state arrived.
    pub received_at: f64,
}

/// What [`NeighbourTable::insert`] did with a state.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Insert {
    /// An agent not heard before (or dropped since).
    Joined,
    /// A newer state of a known agent.
    Updated,
    /// Older than or equal to what we have (reordered or duplicated): ignored.
    Outdated,
}

/// Latest states by agent id.
#[derive(Debug, Clone, Default)]
pub struct NeighbourTable {
    heard: BTreeMap<u32, Heard>,
}

impl NeighbourTable {
    /// Record a state. A state is newer if its `seq` is greater, or its stamp is (the
    /// sender restarted and counts from 0 again).
    pub fn insert(&mut self, state: AgentState, now: f64) -> Insert {
        match self.heard.get_mut(&state.id) {
            Some(h) => {
                if state.seq <= h.state.seq && state.stamp <= h.state.stamp {
                    return Insert::Outdated;
                }
                *h = Heard { state, received_at: now };
                Insert::Updated
            }
            None => {
                self.heard.insert(state.id, Heard { state, received_at: now });
                Insert::Joined
            }
        }
    }

    /// Forget an agent (its liveliness token went away). Returns its last entry if it was
    /// known.
    pub fn remove(&mut self, id: u32) -> Option<Heard> {
        self.heard.remove(&id)
    }

    /// Drop every agent silent for longer than `timeout`; returns their last entries,
    /// by ascending id.
    pub fn expire(&mut self, now: f64, timeout: f64) -> Vec<Heard> {
        let gone: Vec<u32> = self
            .heard
            .iter()
            .filter(|(_, h)| now - h.received_at > timeout)
            .map(|(id, _)| *id)
            .collect();
        gone.iter().filter_map(|id| self.heard.remove(id)).collect()
    }

    /// The positions of every heard agent.
    pub fn positions(&self) -> Vec<(u32, Vec3)> {
        self.heard.iter().map(|(id, h)| (*id, h.state.position)).collect()
    }

    /// A heard agent's latest state.
    pub fn get(&self, id: u32) -> Option<&Heard> {
        self.heard.get(&id)
    }

    pub fn len(&self) -> usize {
        self.heard.len()
    }

    pub fn is_empty(&self) -> bool {
        self.heard.is_empty()
    }

    /// Every heard agent, by ascending id.
    pub fn iter(&self) -> impl Iterator<Item = &Heard> + '_ {
        self.heard.values()
    }

    /// Ids of every heard agent, ascending.
    pub fn ids(&self) -> impl Iterator<Item = u32> + '_ {
        self.heard.keys().copied()
    }
}
