//! COMMAND_LONG with COMMAND_ACK: one command in flight, resent on timeout, sans-I/O.
//!
//! MAVLink's command protocol: send COMMAND_LONG, wait for COMMAND_ACK with the same
//! command id; resend with `confirmation` incremented if none arrives; IN_PROGRESS extends
//! the wait. We keep a single command in flight because autopilots answer in order and
//! the link's operations are sequential anyway (arm, then take off, then set mode).

use mavlink::dialects::ardupilotmega::{MavCmd, MavResult};
use std::collections::VecDeque;
use std::time::{Duration, Instant};

/// A command to send.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CommandSpec {
    /// Command id.
    pub command: MavCmd,
    /// param1..param7.
    pub params: [f32; 7],
}

/// How a command ended.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum CommandOutcome {
    /// MAV_RESULT_ACCEPTED.
    Accepted,
    /// Any other final result.
    Rejected(MavResult),
    /// No ACK after all retries.
    TimedOut,
}

#[derive(Debug)]
struct InFlight<T> {
    tag: T,
    spec: CommandSpec,
    /// Times sent so far.
    sends: u8,
    /// Resend (or give up) at this time; `None`: not sent yet.
    deadline: Option<Instant>,
}

/// Tracks queued and in-flight commands. `T` tags each command for its submitter.
#[derive(Debug)]
pub struct CommandTracker<T> {
    timeout: Duration,
    retries: u8,
    in_flight: Option<InFlight<T>>,
    queue: VecDeque<(T, CommandSpec)>,
    /// Resends so far (for counters).
    pub resends: u64,
}

impl<T: Copy> CommandTracker<T> {
    /// `retries` resends after the first send, each after `timeout` without an ACK.
    pub fn new(timeout: Duration, retries: u8) -> Self {
        Self { timeout, retries, in_flight: None, queue: VecDeque::new(), resends: 0 }
    }

    /// Queue a command.
    pub fn submit(&mut self, tag: T, spec: CommandSpec) {
        self.queue.push_back((tag, spec));
    }

    /// Drop everything (link lost, operation superseded); returns the dropped tags.
    pub fn clear(&mut self) -> Vec<T> {
        let mut tags: Vec<T> = self.in_flight.take().map(|f| f.tag).into_iter().collect();
        tags.extend(self.queue.drain(..).map(|(t, _)| t));
        tags
    }

    /// Whether nothing is queued or in flight.
    pub fn is_idle(&self) -> bool {
        self.in_flight.is_none() && self.queue.is_empty()
    }

    /// The next COMMAND_LONG to put on the wire now, with its `confirmation` count.
    pub fn poll_transmit(&mut self, now: Instant) -> Option<(CommandSpec, u8)> {
        if self.in_flight.is_none() {
            let (tag, spec) = self.queue.pop_front()?;
            self.in_flight = Some(InFlight { tag, spec, sends: 0, deadline: None });
        }
        let f = self.in_flight.as_mut()?;
        let due = match f.deadline {
            None => true,
            Some(d) => now >= d && f.sends <= self.retries,
        };
        if !due {
            return None;
        }
        if f.sends > 0 {
            self.resends += 1;
        }
        let confirmation = f.sends;
        f.sends = f.sends.saturating_add(1);
        f.deadline = Some(now + self.timeout);
        Some((f.spec, confirmation))
    }

    /// A command that ran out of retries, if its last wait is over.
    pub fn poll_expired(&mut self, now: Instant) -> Option<(T, CommandSpec, CommandOutcome)> {
        let f = self.in_flight.as_ref()?;
        match f.deadline {
            Some(d) if now >= d && f.sends > self.retries => {
                let f = self.in_flight.take()?;
                Some((f.tag, f.spec, CommandOutcome::TimedOut))
            }
            _ => None,
        }
    }

    /// An ACK arrived: returns the finished command, if it was ours and final.
    pub fn on_ack(
        &mut self,
        now: Instant,
        command: MavCmd,
        result: MavResult,
    ) -> Option<(T, CommandSpec, CommandOutcome)> {
        let f = self.in_flight.as_mut()?;
        if f.spec.command != command || f.deadline.is_none() {
            return None;
        }
        match result {
            MavResult::MAV_RESULT_IN_PROGRESS => {
                // Still working: wait again without resending.
                f.deadline = Some(now + self.timeout);
                f.sends = f.sends.min(self.retries);
                None
            }
            MavResult::MAV_RESULT_ACCEPTED => {
                let f = self.in_flight.take()?;
                Some((f.tag, f.spec, CommandOutcome::Accepted))
            }
            other => {
                let f = self.in_flight.take()?;
                Some((f.tag, f.spec, CommandOutcome::Rejected(other)))
            }
        }
    }

    /// When the tracker next needs `poll_transmit`/`poll_expired`.
    pub fn poll_timeout(&self) -> Option<Instant> {
        self.in_flight.as_ref().and_then(|f| f.deadline)
    }

    /// Whether a command is waiting to be sent right away.
    pub fn has_unsent(&self) -> bool {
        match &self.in_flight {
            Some(f) => f.deadline.is_none(),
            None => !self.queue.is_empty(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec() -> CommandSpec {
        CommandSpec {
            command: MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
            params: [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        }
    }

    #[test]
    fn resends_then_times_out() {
        let t0 = Instant::now();
        let s = Duration::from_secs(1);
        let mut c = CommandTracker::new(s, 2);
        c.submit(7u32, spec());
        assert_eq!(c.poll_transmit(t0).map(|(_, n)| n), Some(0));
        assert!(c.poll_transmit(t0).is_none(), "not again before the timeout");
        assert_eq!(c.poll_transmit(t0 + s).map(|(_, n)| n), Some(1));
        assert_eq!(c.poll_transmit(t0 + 2 * s).map(|(_, n)| n), Some(2));
        assert!(c.poll_transmit(t0 + 3 * s).is_none());
        let expired = c.poll_expired(t0 + 3 * s);
        assert_eq!(expired.map(|(t, _, o)| (t, o)), Some((7, CommandOutcome::TimedOut)));
        assert_eq!(c.resends, 2);
        assert!(c.is_idle());
    }

    #[test]
    fn ack_matching_and_results() {
        let t0 = Instant::now();
        let mut c = CommandTracker::new(Duration::from_secs(1), 3);
        c.submit(1u32, spec());
        c.submit(2u32, CommandSpec { command: MavCmd::MAV_CMD_DO_SET_MODE, params: [0.0; 7] });
        assert!(c.poll_transmit(t0).is_some());
        // An ACK for another command is not ours.
        assert!(c.on_ack(t0, MavCmd::MAV_CMD_NAV_LAND, MavResult::MAV_RESULT_ACCEPTED).is_none());
        // In progress extends the wait.
        assert!(
            c.on_ack(t0, MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, MavResult::MAV_RESULT_IN_PROGRESS)
                .is_none()
        );
        let done =
            c.on_ack(t0, MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, MavResult::MAV_RESULT_ACCEPTED);
        assert_eq!(done.map(|(t, _, o)| (t, o)), Some((1, CommandOutcome::Accepted)));
        assert!(c.poll_transmit(t0).is_some(), "the queued one goes next");
        let done = c.on_ack(t0, MavCmd::MAV_CMD_DO_SET_MODE, MavResult::MAV_RESULT_DENIED);
        assert_eq!(
            done.map(|(t, _, o)| (t, o)),
            Some((2, CommandOutcome::Rejected(MavResult::MAV_RESULT_DENIED)))
        );
    }
}
