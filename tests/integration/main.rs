//! Workspace integration tests: real Zenoh sessions and MAVLink over UDP on loopback.

// Test helpers may unwrap: a panic there is the failure report.
#![allow(clippy::unwrap_used)]

mod agents;
mod demo;
mod mav;
mod operator;
