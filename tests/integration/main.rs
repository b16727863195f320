//! Workspace integration tests: real Zenoh sessions and MAVLink over UDP on loopback.
mod agents;
mod mav;
mod operator;
