//! Counts of refused and ignored inputs, by channel and reason, and of the core's
//! interventions (separation, ghosts).

use std::collections::BTreeMap;
use std::fmt;

/// Where an input came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Channel {
    State,
    Target,
    Density,
    Command,
    Position,
}

impl fmt::Display for Channel {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Channel::State => "state",
            Channel::Target => "target",
            Channel::Density => "density",
            Channel::Command => "command",
            Channel::Position => "position",
        })
    }
}

/// Refusals by (channel, reason label), plus ignored (outdated) inputs.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Counters {
    rejected: BTreeMap<(Channel, &'static str), u64>,
    /// States or targets older than what we had (reordering, duplicates): not errors.
    pub outdated: u64,
    /// Agents that joined / left (timeout or liveliness).
    pub joins: u64,
    pub leaves: u64,
    /// Ticks whose own cell could not be computed (held with zero tangential command).
    pub control_failures: u64,
    /// Ticks whose command the separation term changed: another drone (heard or a ghost)
    /// within `separation.influence-distance`.
    pub separation_interventions: u64,
    /// Ticks with another drone (heard or a ghost) inside `separation.min-distance`.
    pub separation_breaches: u64,
    /// Dropped neighbours kept as ghosts, and ghosts forgotten after `separation.ghost-hold`.
    pub ghosts_added: u64,
    pub ghosts_forgotten: u64,
}

impl Counters {
    pub fn reject(&mut self, channel: Channel, reason: &'static str) {
        *self.rejected.entry((channel, reason)).or_default() += 1;
    }

    /// Total refusals.
    pub fn rejected_total(&self) -> u64 {
        self.rejected.values().sum()
    }

    /// Refusals on one channel.
    pub fn rejected_on(&self, channel: Channel) -> u64 {
        self.rejected.iter().filter(|((c, _), _)| *c == channel).map(|(_, n)| n).sum()
    }

    /// Every (channel, reason, count).
    pub fn rejections(&self) -> impl Iterator<Item = (Channel, &'static str, u64)> + '_ {
        self.rejected.iter().map(|((c, r), n)| (*c, *r, *n))
    }
}
