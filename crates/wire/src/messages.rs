//! The messages, field by field. Units: metres, seconds, radians, world frame ENU
//! (x east, y north, z up). Times (`stamp`, `epoch`, prediction `t`) are seconds on the
//! fleet's shared clock, UNIX time (what Python's `time.time()` returns).
//!
//! Every message carries `schema` = [`crate::SCHEMA_VERSION`] and is validated by
//! [`WireMessage::validate`] after parsing: non-finite numbers, negative radii and
//! out-of-range lists are refused.

use cinedome_coverage::density::DensityField;
use cinedome_coverage::geometry::Vec3;
use serde::{Deserialize, Serialize};

use crate::error::WireError;
use crate::validate::{check_count, check_finite, check_positive, check_vec};

/// Longest neighbour list an agent state may carry.
pub const MAX_NEIGHBOURS: usize = 256;
/// Most samples in a target prediction.
pub const MAX_PREDICTION: usize = 256;
/// Most hot spots in a density.
pub const MAX_HOTSPOTS: usize = 64;

/// A message type of the protocol.
pub trait WireMessage: Serialize + for<'de> Deserialize<'de> {
    /// Name used in errors and counters.
    const KIND: &'static str;
    /// Domain checks after parsing (finite numbers, positive radii, list lengths).
    fn validate(&self) -> Result<(), WireError>;
}

/// What an agent is doing.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Mode {
    /// Waiting for `start`: commands zero velocity.
    Idle,
    /// Coverage control on the dome.
    Active,
    /// Holding position (operator `hold`, lost target, or lost own position).
    Hold,
    /// Landing (operator `land` or the target-lost action).
    Landing,
    /// Returning to launch (operator `return` or the target-lost action).
    Returning,
}

/// Freshness of one input of the agent.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum InputHealth {
    /// Never received (density: the agent uses the uniform density).
    None,
    /// Received within its timeout.
    Fresh,
    /// Last value older than its timeout.
    Stale,
}

/// The agent's view of its own health.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Health {
    /// Own position from the vehicle.
    pub vehicle: InputHealth,
    /// The target (subject) track.
    pub target: InputHealth,
    /// The density (stays `fresh` once received: the last one is kept).
    pub density: InputHealth,
    /// Payloads refused so far (all keys).
    pub rejected: u64,
}

/// One agent's state, published every control period on its bin key
/// ([`crate::keys::Keys::agent_state`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AgentState {
    pub schema: u32,
    /// Agent id (unique in the swarm).
    pub id: u32,
    /// Increases by one per published state; restarts from 0 when the agent restarts.
    pub seq: u64,
    /// Shared-clock time the state was computed.
    pub stamp: f64,
    pub mode: Mode,
    pub health: Health,
    /// x_i: the vehicle's position (world ENU, m).
    pub position: Vec3,
    /// The velocity commanded this period (world ENU, m/s).
    pub velocity: Vec3,
    /// p_i: projection of x_i on the dome.
    pub projection: Vec3,
    /// c_i: generalized centroid of the agent's cell (eq 15); equals p_i when unknown.
    pub centroid: Vec3,
    /// ∂c_i/∂t (eq 21), m/s; zero for Lloyd.
    pub dc_dt: Vec3,
    /// w_i = κ(c_i − p_i) + ∂c_i/∂t: what TVD-D1 neighbours multiply by ∂c_j/∂p_i (eq 27).
    pub tracking: Vec3,
    /// r_i: the distance from the subject this agent keeps (m).
    pub radius: f64,
    /// m_i: generalized mass of the cell (eq 14); 0 when not computed.
    pub mass: f64,
    /// True when m_i is too small for the centroid to be defined.
    pub degenerate: bool,
    /// Ids of the agents bounding this agent's cell (Delaunay neighbours).
    pub neighbours: Vec<u32>,
    /// Version of the density in use (0 = uniform, before the first density).
    pub density_version: u64,
}

impl WireMessage for AgentState {
    const KIND: &'static str = "agent_state";
    fn validate(&self) -> Result<(), WireError> {
        let k = Self::KIND;
        check_finite(k, "stamp", self.stamp)?;
        for (name, v) in [
            ("position", &self.position),
            ("velocity", &self.velocity),
            ("projection", &self.projection),
            ("centroid", &self.centroid),
            ("dc_dt", &self.dc_dt),
            ("tracking", &self.tracking),
        ] {
            check_vec(k, name, v)?;
        }
        check_positive(k, "radius", self.radius)?;
        check_finite(k, "mass", self.mass)?;
        check_count(k, "neighbours", self.neighbours.len(), MAX_NEIGHBOURS)
    }
}

/// One point of the subject's predicted track.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TargetSample {
    /// Shared-clock time of this point.
    pub t: f64,
    pub position: Vec3,
    pub velocity: Vec3,
}

/// The subject (the dome's centre o) and its short-term prediction, on key
/// [`crate::keys::Keys::target`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Target {
    pub schema: u32,
    /// Shared-clock time of `position` and `velocity`.
    pub stamp: f64,
    /// Subject position (world ENU, m): the dome centre o.
    pub position: Vec3,
    /// Subject velocity (m/s): the feed-forward u_o of eq 17.
    pub velocity: Vec3,
    /// Dome radius r (m). Absent or null: agents keep their configured radius.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub radius: Option<f64>,
    /// Predicted track, strictly increasing `t` (may be empty). Agents interpolate it
    /// at their own clock time to cancel the network latency.
    #[serde(default)]
    pub prediction: Vec<TargetSample>,
}

impl WireMessage for Target {
    const KIND: &'static str = "target";
    fn validate(&self) -> Result<(), WireError> {
        let k = Self::KIND;
        check_finite(k, "stamp", self.stamp)?;
        check_vec(k, "position", &self.position)?;
        check_vec(k, "velocity", &self.velocity)?;
        if let Some(r) = self.radius {
            check_positive(k, "radius", r)?;
        }
        check_count(k, "prediction", self.prediction.len(), MAX_PREDICTION)?;
        let mut last = f64::NEG_INFINITY;
        for (i, s) in self.prediction.iter().enumerate() {
            check_finite(k, &format!("prediction[{i}].t"), s.t)?;
            check_vec(k, &format!("prediction[{i}].position"), &s.position)?;
            check_vec(k, &format!("prediction[{i}].velocity"), &s.velocity)?;
            if s.t <= last {
                return Err(WireError::Invalid {
                    kind: k,
                    field: format!("prediction[{i}].t"),
                    reason: "must increase strictly".into(),
                });
            }
            last = s.t;
        }
        Ok(())
    }
}

/// The density φ(q, t) the operator wants covered, on key [`crate::keys::Keys::density`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DensityUpdate {
    pub schema: u32,
    /// Agents switch to a density only if its version is greater than the one they use
    /// (a publisher without a persistent counter can use its clock in milliseconds).
    pub version: u64,
    /// t₀: shared-clock time from which A(t) and p_c(t) of the hot spots count.
    pub epoch: f64,
    /// Floor and hot spots (angles relative to the world frame, about the dome centre).
    pub field: DensityField,
}

impl WireMessage for DensityUpdate {
    const KIND: &'static str = "density";
    fn validate(&self) -> Result<(), WireError> {
        let k = Self::KIND;
        check_finite(k, "epoch", self.epoch)?;
        check_count(k, "field.hotspots", self.field.hotspots.len(), MAX_HOTSPOTS)?;
        self.field.validate().map_err(|e| WireError::Invalid {
            kind: k,
            field: "field".into(),
            reason: e.to_string(),
        })
    }
}

/// What the operator asks of the swarm.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CommandKind {
    /// Arm, take off and start coverage.
    Start,
    /// Hold position.
    Hold,
    /// Land where you are.
    Land,
    /// Return to launch.
    Return,
}

/// A swarm command on key [`crate::keys::Keys::command`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SwarmCommand {
    pub schema: u32,
    /// Chosen by the sender; echoed in the acks.
    pub seq: u64,
    pub command: CommandKind,
    /// Only this agent obeys; absent or null: every agent.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub target: Option<u32>,
    pub stamp: f64,
}

impl WireMessage for SwarmCommand {
    const KIND: &'static str = "command";
    fn validate(&self) -> Result<(), WireError> {
        check_finite(Self::KIND, "stamp", self.stamp)
    }
}

/// An agent's answer to a [`SwarmCommand`], on key [`crate::keys::Keys::ack`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CommandAck {
    pub schema: u32,
    /// The answering agent.
    pub id: u32,
    /// `seq` of the command answered.
    pub seq: u64,
    pub command: CommandKind,
    pub accepted: bool,
    /// The agent's mode after the command.
    pub mode: Mode,
    /// Why the command was refused (absent when accepted).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reason: Option<String>,
    pub stamp: f64,
}

impl WireMessage for CommandAck {
    const KIND: &'static str = "ack";
    fn validate(&self) -> Result<(), WireError> {
        check_finite(Self::KIND, "stamp", self.stamp)
    }
}
