//! The interface between the time-stepping runner and the control law: one call per step
//! turns the swarm's positions into velocity commands (eq 17) and the section IV metrics.

use cinedome_coverage::geometry::{Hemisphere, Vec3};

use crate::error::SimError;

/// What one control step produces.
#[derive(Debug, Clone, PartialEq)]
pub struct ControlStep {
    /// ẋ_i = u_{i,t} + u_{i,n} + u_o for every agent (m/s), already saturated.
    pub commands: Vec<Vec3>,
    /// E_S = Σ_i |‖x_i − o‖ − r| (m).
    pub e_s: f64,
    /// E_CVT = Σ_i ‖p_i − c_i‖ (m).
    pub e_cvt: f64,
    /// The coverage functional H (eq 1).
    pub cost: f64,
    /// Agents whose position was below the dome's equator and was evaluated on it.
    pub clamped: usize,
}

/// The tessellation at one instant, for the dome snapshot figure.
#[derive(Debug, Clone, PartialEq)]
pub struct Snapshot {
    /// Time of the evaluation (s).
    pub t: f64,
    pub dome: Hemisphere,
    /// Unit directions u_i of the sites p_i.
    pub sites: Vec<Vec3>,
    /// Each cell's vertices (unit vectors, counter-clockwise seen from outside).
    pub cells: Vec<Vec<Vec3>>,
    /// Each agent's generalized centroid c_i (world, on the tangent plane at p_i).
    pub centroids: Vec<Vec3>,
}

/// A control law for the whole swarm.
pub trait Controller {
    /// Commands and metrics for the swarm at `positions` (world) at time `t`, with the
    /// dome at its current place and `target_velocity` the subject's feed-forward u_o.
    fn step(
        &mut self,
        dome: &Hemisphere,
        positions: &[Vec3],
        t: f64,
        target_velocity: Vec3,
    ) -> Result<ControlStep, SimError>;

    /// The tessellation of the last [`Controller::step`], if any.
    fn snapshot(&self) -> Option<Snapshot>;

    /// Seconds spent so far in each internal phase (for the run's time profile).
    fn phases(&self) -> Vec<(&'static str, f64)> {
        Vec::new()
    }
}

/// Positions for the coverage math: an agent below the dome's equator (the math rejects
/// it) is evaluated at its horizontal direction, on the equator. The count is returned.
/// The control still sees the true position through the normal term (eq 18).
pub fn clamp_to_dome(dome: &Hemisphere, positions: &[Vec3], out: &mut Vec<Vec3>) -> usize {
    out.clear();
    let mut clamped = 0;
    for x in positions {
        let d = x - dome.center;
        if d.z < 0.0 {
            clamped += 1;
            let horizontal = Vec3::new(d.x, d.y, 0.0);
            let n = horizontal.norm();
            let dir = if n > 0.0 { horizontal / n } else { Vec3::x() };
            out.push(dome.center + d.norm().max(dome.radius * 1e-3) * dir);
        } else {
            out.push(*x);
        }
    }
    clamped
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn agents_below_the_equator_are_lifted_onto_it() {
        let dome = Hemisphere::new(Vec3::new(0.0, 0.0, 1.0), 5.0).unwrap();
        let xs = [Vec3::new(3.0, 4.0, 0.0), Vec3::new(0.0, 0.0, 6.0), Vec3::new(0.0, 0.0, -2.0)];
        let mut out = Vec::new();
        assert_eq!(clamp_to_dome(&dome, &xs, &mut out), 2);
        assert!((out[0].z - 1.0).abs() < 1e-15 && (out[0] - xs[0]).xy().norm() > 0.0);
        assert!(((out[0] - dome.center).norm() - (xs[0] - dome.center).norm()).abs() < 1e-12);
        assert_eq!(out[1], xs[1]);
        assert!(dome.agent_direction(2, &out[2]).is_ok());
    }
}
