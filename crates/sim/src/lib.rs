//! cinedome-sim: the swarm simulator that reproduces section IV of the paper.
//!
//! # Layout
//! * [`scenario`]: the TOML scenario files, validated field by field.
//! * [`law`]: the control laws by name (`lloyd`, `tvd-d0`, `tvd-d1`, `tvd-dn`, `tvd-c`,
//!   `tvd-d1-tangent`).
//! * [`subject`]: the subject's motion o(t) and its feed-forward u_o (eq 17).
//! * [`init`]: initial positions.
//! * [`dynamics`]: the single integrator and a multicopter-like vehicle.
//! * [`controller`]: the step interface between the runner and a law.
//! * [`coverage_law`]: the laws of `cinedome-coverage` behind that interface.
//! * [`saturation`]: uniform or priority saturation of eq 17 at the speed limit.
//! * [`runner`]: fixed-step time stepping and the metrics E_S, E_CVT, H, separation.
//! * [`separation`]: smallest distance between drones.
//! * [`plot`]: Fig. 3 and Fig. 4 as SVG and PNG.
//! * [`output`]: metrics.csv, summary.json and the figures of a run.
//! * [`compare`]: command-line overrides, single runs and `--compare` runs.

pub mod compare;
pub mod controller;
pub mod coverage_law;
pub mod dynamics;
pub mod error;
pub mod init;
pub mod law;
pub mod output;
pub mod plot;
pub mod runner;
pub mod saturation;
pub mod scenario;
pub mod separation;
pub mod subject;

#[cfg(test)]
mod test_support;

pub use error::SimError;
