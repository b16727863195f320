//! Workspace integration tests: real Zenoh sessions and MAVLink over UDP on loopback.
mod agents;
mod demo;
mod mav;
mod operator;
