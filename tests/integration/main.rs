//! Workspace integration tests: real Zenoh sessions and MAVLink over UDP on loopback.
mod operator;
mod mav;
