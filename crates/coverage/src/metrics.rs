//! Performance metrics of section IV: the aggregate off-surface error
//! E_S = Σ_i |‖x_i − o‖ − r|, the aggregate CVT error E_CVT = Σ_i ‖p_i − c_i‖, and the
//! cost H (eq 1).

use serde::Serialize;

use crate::geometry::{Hemisphere, Vec3};
use crate::swarm::SwarmEvaluation;

#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Metrics {
    pub e_s: f64,
    pub e_cvt: f64,
    pub cost: f64,
}

/// E_S, E_CVT and H of a swarm (positions x_i and their evaluation).
pub fn metrics(dome: &Hemisphere, positions: &[Vec3], eval: &SwarmEvaluation) -> Metrics {
    Metrics {
        e_s: positions.iter().map(|x| dome.off_surface(x)).sum(),
        e_cvt: eval.integrals.iter().map(|c| c.centroid_offset().norm()).sum(),
        cost: eval.integrals.iter().map(|c| c.cost).sum(),
    }
}
