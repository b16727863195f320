//! One agent's control law from its own cell (eq 17): u = u_t + u_n + u_o, saturated.
//!
//! u_t comes from the cell integrals (Lloyd, TVD-D0, TVD-D1 eq 27, TVD-D1-tangent) and, for
//! TVD-D1, the neighbours' published tracking terms w_j; u_n is eq 18; u_o is the
//! subject's velocity (feed-forward).

use cinedome_coverage::CoverageError;
use cinedome_coverage::cell::GeodesicCell;
use cinedome_coverage::density::DensityField;
use cinedome_coverage::geometry::{Hemisphere, Vec3};
use cinedome_coverage::integrals::{CellIntegrals, integrate_cell};
use cinedome_coverage::laws::{Law, agent_tangential, compose, normal_term, tracking_term};
use cinedome_coverage::quadrature::QuadratureConfig;

use crate::config::AgentLaw;

/// Smallest height of a direction above the equator used for a cell (unit sphere): an
/// agent or neighbour slightly below the equator (taking off) is treated as on it.
const EQUATOR_CLAMP: f64 = 1e-6;

/// The coverage law's name in `cinedome_coverage`.
pub fn coverage_law(law: AgentLaw) -> Law {
    match law {
        AgentLaw::Lloyd => Law::Lloyd,
        AgentLaw::TvdD0 => Law::TvdD0,
        AgentLaw::TvdD1 => Law::TvdD1,
        AgentLaw::TvdD1Tangent => Law::TvdD1Tangent,
    }
}

/// Everything the law needs at one instant.
pub struct SteeringInput<'a> {
    pub dome: &'a Hemisphere,
    pub id: u32,
    /// x_i.
    pub position: Vec3,
    /// (id, x_j) of every agent heard.
    pub candidates: &'a [(u32, Vec3)],
    /// w_j published by neighbour j (TVD-D1).
    pub neighbour_tracking: &'a dyn Fn(u32) -> Option<Vec3>,
    pub density: &'a DensityField,
    /// Seconds since the density's epoch.
    pub t: f64,
    pub law: AgentLaw,
    pub kappa: f64,
    pub kappa_n: f64,
    /// r_i.
    pub radius: f64,
    /// u_o.
    pub feed_forward: Vec3,
    pub max_speed: f64,
    pub quadrature: &'a QuadratureConfig,
}

impl std::fmt::Debug for SteeringInput<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SteeringInput")
            .field("id", &self.id)
            .field("position", &self.position)
            .field("candidates", &self.candidates.len())
            .field("law", &self.law)
            .finish_non_exhaustive()
    }
}

/// What the law produced, and what the agent publishes about its cell.
#[derive(Debug, Clone, PartialEq)]
pub struct Steering {
    /// Eq 17, saturated at max speed.
    pub velocity: Vec3,
    pub projection: Vec3,
    pub centroid: Vec3,
    pub dc_dt: Vec3,
    /// w_i = κ(c_i − p_i) + ∂c_i/∂t.
    pub tracking: Vec3,
    pub mass: f64,
    pub degenerate: bool,
    pub neighbours: Vec<u32>,
    /// R_i: largest angle from the site to a cell vertex.
    pub security_angle: f64,
}

/// `x` moved up onto the equator plane if it is below it (same distance from o).
fn above_equator(dome: &Hemisphere, x: &Vec3) -> Vec3 {
    let d = x - dome.center;
    let n = d.norm();
    if !(n.is_finite() && n > 0.0) || d.z >= EQUATOR_CLAMP * n {
        return *x;
    }
    let horizontal = d.xy().norm();
    if horizontal == 0.0 {
        return *x; // straight below the centre: left to the cell's error
    }
    let z = EQUATOR_CLAMP * n;
    let scale = (n * n - z * z).max(0.0).sqrt() / horizontal;
    dome.center + Vec3::new(d.x * scale, d.y * scale, z)
}

/// Build the own cell, dropping candidates that coincide with us (twice at most).
fn own_cell(input: &SteeringInput<'_>, x_cell: &Vec3) -> Result<GeodesicCell, CoverageError> {
    let mut candidates: Vec<(u32, Vec3)> = input
        .candidates
        .iter()
        .filter(|(id, x)| *id != input.id && x.iter().all(|c| c.is_finite()))
        .map(|(id, x)| (*id, above_equator(input.dome, x)))
        .filter(|(_, x)| input.dome.direction(x).is_some())
        .collect();
    for _ in 0..3 {
        match GeodesicCell::build(input.dome, input.id, x_cell, &candidates) {
            Err(CoverageError::Coincident { a, b }) => {
                let other = if a == input.id { b } else { a };
                tracing::warn!(
                    agent = input.id,
                    other,
                    "agent projects onto our point: ignored this tick"
                );
                candidates.retain(|(id, _)| *id != other);
            }
            result => return result,
        }
    }
    GeodesicCell::build(input.dome, input.id, x_cell, &candidates)
}

/// Eq 17 for one agent.
pub fn steer(input: &SteeringInput<'_>) -> Result<Steering, CoverageError> {
    let x_cell = above_equator(input.dome, &input.position);
    let cell = own_cell(input, &x_cell)?;
    let law = coverage_law(input.law);
    let integrals: CellIntegrals =
        integrate_cell(input.dome, &cell, input.density, input.t, law.needs(), input.quadrature);
    // The law's angular rate on the agent's own radius r_i, as `swarm::velocities` does.
    let u_t = agent_tangential(law, &integrals, input.kappa, input.neighbour_tracking)?
        * (input.radius / input.dome.radius);
    let u_n = normal_term(input.dome, &input.position, input.radius, input.kappa_n);
    let velocity = compose(u_t, u_n, input.feed_forward, input.max_speed);
    let tracking = tracking_term(&integrals, input.kappa);
    let finite = |v: Vec3| if v.iter().all(|c| c.is_finite()) { v } else { Vec3::zeros() };
    let projection = input.dome.point(cell.site());
    let centroid = if integrals.centroid.iter().all(|c| c.is_finite()) {
        integrals.centroid
    } else {
        projection + finite(integrals.centroid_offset())
    };
    Ok(Steering {
        velocity: finite(velocity),
        projection,
        centroid,
        dc_dt: finite(integrals.dc_dt),
        tracking: finite(tracking),
        mass: if integrals.mass.is_finite() { integrals.mass } else { 0.0 },
        degenerate: integrals.degenerate,
        neighbours: cell.neighbour_ids(),
        security_angle: cell.security_angle(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn positions_below_the_equator_are_lifted_onto_it() {
        let dome = Hemisphere::new(Vec3::new(0.0, 0.0, 1.0), 8.0).unwrap();
        let x = Vec3::new(3.0, 4.0, 0.0);
        let y = above_equator(&dome, &x);
        assert!(y.z > dome.center.z);
        assert!(((y - dome.center).norm() - (x - dome.center).norm()).abs() < 1e-9);
        let above = Vec3::new(3.0, 4.0, 5.0);
        assert_eq!(above_equator(&dome, &above), above);
    }
}
