//! The control laws of `cinedome-coverage` as a [`Controller`]: per step, one whole-swarm
//! evaluation of the cells and their integrals (eqs 13–15, 21–26), the commands of eq 17
//! for the chosen law (eqs 19, 20, 27 and the tangent variant), and the metrics.
//!
//! With `saturation = "priority"` the commands are the coverage crate's
//! `swarm::velocities` (eq 17 composed by `laws::compose`, feed-forward and normal term
//! first); with `"uniform"` the same u_t (`SwarmEvaluation::tangential_velocities`), u_n
//! (eq 18, `laws::normal_term`) and u_o are summed and the sum is scaled to the limit
//! ([`crate::saturation::uniform`]).

use std::time::Instant;

use cinedome_coverage::density::DensityField;
use cinedome_coverage::geometry::{Hemisphere, Vec3};
use cinedome_coverage::laws::{Gains, Law, normal_term};
use cinedome_coverage::metrics::metrics;
use cinedome_coverage::swarm::{self, SwarmEvaluation, SwarmEvaluator};

use crate::controller::{ControlStep, Controller, Snapshot, clamp_to_dome};
use crate::error::SimError;
use crate::law::LawChoice;
use crate::saturation::{Saturation, uniform};
use crate::scenario::Scenario;

/// The coverage crate's law for a name.
pub fn to_law(choice: LawChoice) -> Law {
    match choice {
        LawChoice::Lloyd => Law::Lloyd,
        LawChoice::TvdD0 => Law::TvdD0,
        LawChoice::TvdD1 => Law::TvdD1,
        LawChoice::TvdDn { hops } => Law::TvdDn { hops },
        LawChoice::TvdC => Law::TvdC,
        LawChoice::TvdD1Tangent => Law::TvdD1Tangent,
    }
}

/// A whole-swarm coverage controller for one scenario.
#[derive(Debug)]
pub struct CoverageController {
    law: Law,
    gains: Gains,
    max_speed: f64,
    saturation: Saturation,
    density: DensityField,
    evaluator: SwarmEvaluator,
    radii: Vec<f64>,
    eval_positions: Vec<Vec3>,
    /// The last step's dome, time and evaluation (for [`Controller::snapshot`]), whose
    /// storage the next step evaluates into.
    last: Option<(Hemisphere, f64, SwarmEvaluation)>,
    /// Seconds in evaluate / commands / metrics.
    times: [f64; 3],
}

impl CoverageController {
    /// The controller of the scenario's law, gains, density and quadrature accuracy.
    pub fn new(scenario: &Scenario) -> Result<Self, SimError> {
        let c = &scenario.control;
        let gains = Gains { kappa: c.kappa, kappa_n: c.kappa_n };
        let density = scenario.density.to_field();
        let cfg = scenario.quadrature;
        let invalid = |e| SimError::Coverage { t: 0.0, source: e };
        density.validate().map_err(invalid)?;
        cfg.validate().map_err(invalid)?;
        gains.validate().map_err(invalid)?;
        Ok(CoverageController {
            law: to_law(c.law),
            gains,
            max_speed: c.max_speed,
            saturation: c.saturation,
            density,
            evaluator: SwarmEvaluator::new(cfg),
            radii: vec![scenario.dome.radius; scenario.swarm.n],
            eval_positions: Vec::with_capacity(scenario.swarm.n),
            last: None,
            times: [0.0; 3],
        })
    }

    /// Boxed, for [`crate::compare::ControllerFactory`].
    pub fn boxed(scenario: &Scenario) -> Result<Box<dyn Controller>, SimError> {
        Ok(Box::new(CoverageController::new(scenario)?))
    }
}

impl Controller for CoverageController {
    fn step(
        &mut self,
        dome: &Hemisphere,
        positions: &[Vec3],
        t: f64,
        target_velocity: Vec3,
    ) -> Result<ControlStep, SimError> {
        let clamped = clamp_to_dome(dome, positions, &mut self.eval_positions);
        let clock = Instant::now();
        let mut eval = self.last.take().map(|(_, _, eval)| eval).unwrap_or_default();
        self.evaluator
            .evaluate_into(
                dome,
                &self.eval_positions,
                &self.density,
                t,
                self.law.needs(),
                &mut eval,
            )
            .map_err(|source| SimError::Coverage { t, source })?;
        self.times[0] += clock.elapsed().as_secs_f64();
        let clock = Instant::now();
        let commands = match self.saturation {
            Saturation::Priority => swarm::velocities(
                dome,
                positions,
                &eval,
                self.law,
                self.gains,
                &self.radii,
                target_velocity,
                self.max_speed,
            )
            .map_err(|source| SimError::Coverage { t, source })?,
            Saturation::Uniform => {
                let tangential = eval
                    .tangential_velocities(self.law, self.gains.kappa)
                    .map_err(|source| SimError::Coverage { t, source })?;
                positions
                    .iter()
                    .zip(&tangential)
                    .zip(&self.radii)
                    .map(|((x, u_t), &r_i)| {
                        // as `swarm::velocities`: the same angular rate on a dome of radius r_i
                        let u_t = u_t * (r_i / dome.radius);
                        let u_n = normal_term(dome, x, r_i, self.gains.kappa_n);
                        uniform(u_t + u_n + target_velocity, self.max_speed)
                    })
                    .collect()
            }
        };
        self.times[1] += clock.elapsed().as_secs_f64();
        let clock = Instant::now();
        let m = metrics(dome, positions, &eval);
        self.times[2] += clock.elapsed().as_secs_f64();
        self.last = Some((*dome, t, eval));
        Ok(ControlStep { commands, e_s: m.e_s, e_cvt: m.e_cvt, cost: m.cost, clamped })
    }

    fn phases(&self) -> Vec<(&'static str, f64)> {
        vec![("evaluate", self.times[0]), ("commands", self.times[1]), ("metrics", self.times[2])]
    }

    fn snapshot(&self) -> Option<Snapshot> {
        let (dome, t, eval) = self.last.as_ref()?;
        Some(Snapshot {
            t: *t,
            dome: *dome,
            sites: eval.cells.iter().map(|c| *c.site()).collect(),
            cells: eval.cells.iter().map(|c| c.vertices().to_vec()).collect(),
            centroids: eval.integrals.iter().map(|i| i.centroid).collect(),
        })
    }
}
