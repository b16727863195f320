//! cinedome-operator: the operator's console. The operator never flies a drone: they set
//! the subject's motion (a [`trajectory::Trajectory`]) and the hot spots of the density
//! (a [`scene::Scene`], edited directly or from a [`shots::Shot`] preset), and command the
//! swarm as a whole.
//!
//! # Layout
//! - [`parse`]: user values (angles `45` / `0.7rad`, points `X,Y,Z`), validated, errors
//!   naming the value.
//! - [`trajectory`], [`waypoints`]: the subject's motion and its short prediction.
//! - [`scene`]: hot spots (world- or heading-relative) resolved into a world density.
//! - [`shots`]: the presets of `configs/shots/*.toml`.
//! - [`state`]: the state that outlives one-shot commands, and how the latest is kept.
//! - [`status`]: the swarm's status from its messages, and its terminal rendering.
//!
//! The pure layers above read no clock and do no I/O beyond reading the files they are
//! given. The Zenoh drivers: [`net`] (sessions, puts, queries), [`holder`] (`serve`, the
//! state holder), [`runner`] (`target`), [`edit`] (`hotspot`, `shot`), [`command`]
//! (`swarm`), [`live`] (`status`), [`record`] (`record`, `replay`), [`relay`] (`target
//! mavlink`, a MAVLink tracker carried by the subject).

pub mod command;
pub mod edit;
pub mod error;
pub mod holder;
pub mod live;
pub mod net;
pub mod parse;
pub mod record;
pub mod relay;
pub mod runner;
pub mod scene;
pub mod shots;
pub mod state;
pub mod status;
pub mod trajectory;
pub mod waypoints;

pub use error::{OperatorError, Result};
