//! One evaluation of the math as plain data: the contract of `cinedome-sim cells`.
//!
//! Input (JSON): `{"center":[x,y,z], "radius":r, "t":t, "agents":[[x,y,z],...],
//! "density":{"floor":f, "hotspots":[{"polar":rad, "azimuth":rad, "polar_rate":rad/s,
//! "azimuth_rate":rad/s, "sigma":m, "amplitude":A, "a":a, "f":hz}]}}` (amplitude is used
//! when a = 0; rates, a and f default to 0, amplitude to 1). Optional `"quadrature"`
//! (`{"rel-tol":…, "max-depth":…, "max-triangles":…}`).
//!
//! Output: per agent `id`, `p`, `area`, `mass`, `sigma`, `centroid`, `dc_dt`,
//! `neighbours`, `degenerate`; and the totals `cost` (H, eq 1), `e_cvt`, `e_s`.

use serde::{Deserialize, Serialize};

use crate::density::DensityField;
use crate::error::CoverageError;
use crate::geometry::{Hemisphere, Vec3};
use crate::integrals::Derivatives;
use crate::metrics::metrics;
use crate::quadrature::QuadratureConfig;
use crate::swarm::SwarmEvaluator;

/// Input of one evaluation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CellsInput {
    pub center: Vec3,
    pub radius: f64,
    #[serde(default)]
    pub t: f64,
    pub agents: Vec<Vec3>,
    pub density: DensityField,
    #[serde(default)]
    pub quadrature: QuadratureConfig,
}

/// One agent's row of the report.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AgentReport {
    pub id: u32,
    pub p: Vec3,
    pub area: f64,
    pub mass: f64,
    pub sigma: Vec3,
    pub centroid: Vec3,
    pub dc_dt: Vec3,
    pub neighbours: Vec<u32>,
    /// m_i too small for a centroid (see `integrals`); `centroid` is then the steering point.
    pub degenerate: bool,
}

/// The whole evaluation.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CellsReport {
    pub agents: Vec<AgentReport>,
    /// H (eq 1).
    pub cost: f64,
    pub e_cvt: f64,
    pub e_s: f64,
}

/// Validate and evaluate.
pub fn evaluate_cells(input: &CellsInput) -> Result<CellsReport, CoverageError> {
    let dome = Hemisphere::new(input.center, input.radius)?;
    if !input.t.is_finite() {
        return Err(CoverageError::Invalid(format!("t is not finite: {}", input.t)));
    }
    input.density.validate()?;
    input.quadrature.validate()?;
    let mut evaluator = SwarmEvaluator::new(input.quadrature);
    let eval =
        evaluator.evaluate(&dome, &input.agents, &input.density, input.t, Derivatives::Time)?;
    let m = metrics(&dome, &input.agents, &eval);
    let agents = eval
        .integrals
        .iter()
        .zip(&eval.cells)
        .map(|(c, cell)| AgentReport {
            id: c.agent,
            p: c.site,
            area: cell.area(&dome), // exact (a quadrature's is only as good as rel_tol)
            mass: c.mass,
            sigma: c.sigma,
            centroid: c.centroid,
            dc_dt: c.dc_dt,
            neighbours: cell.neighbour_ids(),
            degenerate: c.degenerate,
        })
        .collect();
    Ok(CellsReport { agents, cost: m.cost, e_cvt: m.e_cvt, e_s: m.e_s })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_the_documented_schema_and_reports() {
        let json = r#"{"center":[0,0,0], "radius":5, "t":0.5,
            "agents":[[0,0,5],[3,0,4],[-3,0,4],[0,3,4]],
            "density":{"floor":0.1, "hotspots":[{"polar":0.785, "azimuth":-0.785,
              "polar_rate":0, "azimuth_rate":-0.314, "sigma":2.2, "amplitude":10, "a":0, "f":0}]}}"#;
        let input: CellsInput = serde_json::from_str(json).unwrap();
        let report = evaluate_cells(&input).unwrap();
        assert_eq!(report.agents.len(), 4);
        let total: f64 = report.agents.iter().map(|a| a.area).sum();
        assert!((total - 2.0 * std::f64::consts::PI * 25.0).abs() < 1e-9);
        assert_eq!(report.agents[0].neighbours, vec![1, 2, 3]);
        let out = serde_json::to_value(&report).unwrap();
        for key in ["p", "area", "mass", "sigma", "centroid", "dc_dt", "neighbours"] {
            assert!(out["agents"][0].get(key).is_some(), "missing {key}");
        }
        assert!(out["cost"].as_f64().unwrap() > 0.0);
    }

    #[test]
    fn bad_input_is_an_error() {
        let base = r#"{"center":[0,0,0], "radius":5, "agents":[[0,0,5]], "density":{"floor":1}}"#;
        let ok: CellsInput = serde_json::from_str(base).unwrap();
        assert!(evaluate_cells(&ok).is_ok());
        let mut bad = ok.clone();
        bad.radius = -1.0;
        assert!(evaluate_cells(&bad).unwrap_err().to_string().contains("radius"));
        let mut bad = ok.clone();
        bad.agents.clear();
        assert!(evaluate_cells(&bad).unwrap_err().to_string().contains("empty"));
        assert!(serde_json::from_str::<CellsInput>(r#"{"center":[0,0,0],"radius":5}"#).is_err());
    }
}
