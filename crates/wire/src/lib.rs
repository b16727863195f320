//! The messages cinedome agents, operators and tools exchange over Zenoh.
//!
//! JSON (samples tagged `application/json`), one schema version for all messages
//! ([`SCHEMA_VERSION`], field `schema`), strict decoding: a payload that is not JSON,
//! truncated, of another version, with unknown or missing fields, or with NaN/∞ values
//! decodes to a [`WireError`], never a panic. The README documents every field for
//! non-Rust clients.
//!
//! # Layout
//! * [`messages`]: [`AgentState`], [`Target`], [`DensityUpdate`], [`SwarmCommand`], [`CommandAck`].
//! * [`codec`]: [`encode`] and [`decode`].
//! * [`keys`]: the key expressions under `cinedome/<swarm>/`.
//! * [`bins`]: the spatial bins of the dome that agent states are published under.
//!
//! # Example
//! ```
//! use cinedome_wire::{decode, encode, CommandKind, SwarmCommand, SCHEMA_VERSION};
//! let cmd = SwarmCommand { schema: SCHEMA_VERSION, seq: 1, command: CommandKind::Start, target: None, stamp: 0.0 };
//! let bytes = encode(&cmd);
//! assert_eq!(decode::<SwarmCommand>(&bytes)?, cmd);
//! assert!(decode::<SwarmCommand>(&bytes[..bytes.len() - 1]).is_err());
//! # Ok::<(), cinedome_wire::WireError>(())
//! ```

pub mod bins;
pub mod codec;
pub mod error;
pub mod keys;
pub mod messages;
mod validate;

pub use bins::{Bin, BinSelector, bin_of, cap_selectors};
pub use codec::{ENCODING, decode, encode};
pub use error::WireError;
pub use keys::Keys;
pub use messages::{
    AgentState, CommandAck, CommandKind, DensityUpdate, Health, InputHealth, Mode, SwarmCommand,
    Target, TargetSample, WireMessage,
};

/// The schema version this build writes and the only one it reads.
pub const SCHEMA_VERSION: u32 = 1;

/// Largest payload accepted (bytes).
pub const MAX_PAYLOAD_BYTES: usize = 64 * 1024;

#[cfg(test)]
mod tests;
