//! Fixed-step time stepping of one scenario under one law (section IV).
//!
//! Per step k (t = k·dt): the dome sits on the subject o(t); the controller evaluates the
//! cells and returns the commands of eq 17 and the metrics E_S, E_CVT and H; the runner
//! adds the smallest separation between drones and the fastest command, then the vehicle
//! model moves the swarm to t + dt. The last evaluation, at t = steps·dt, only measures.
//! Everything random is seeded by the scenario, so a run is deterministic.

use std::time::Instant;

use cinedome_coverage::geometry::{Hemisphere, Vec3};
use serde::Serialize;

use crate::controller::{Controller, Snapshot};
use crate::dynamics::{Integrator, Vehicles};
use crate::error::SimError;
use crate::init::InitialState;
use crate::scenario::Scenario;
use crate::separation::min_separation;

/// The metrics at one instant.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Sample {
    pub t: f64,
    /// E_S (m), summed over agents.
    pub e_s: f64,
    /// E_CVT (m), summed over agents.
    pub e_cvt: f64,
    /// H (eq 1).
    pub h: f64,
    /// Smallest distance between two drones (m).
    pub min_separation: f64,
    /// Fastest command of the step (m/s).
    pub max_speed_commanded: f64,
    /// Agents evaluated on the equator because they were below it.
    pub clamped: usize,
}

/// Positions of a few agents over time, for Fig. 4.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Trajectories {
    /// Which agents (indices).
    pub agents: Vec<usize>,
    /// Sample times (s).
    pub t: Vec<f64>,
    /// The subject o(t) at those times.
    pub subject: Vec<Vec3>,
    /// `positions[k][a]`: agent `agents[a]` at `t[k]`.
    pub positions: Vec<Vec<Vec3>>,
}

/// Everything one run produced.
#[derive(Debug, Clone)]
pub struct RunResult {
    pub law: String,
    pub n: usize,
    pub steps: usize,
    pub dt: f64,
    /// Wall time of the stepping (control + dynamics + metrics), seconds.
    pub wall_s: f64,
    /// Where the wall time went: `control` (the law and its metrics, with the
    /// controller's own sub-phases as `control/...`), `separation`, `dynamics`.
    pub phases: Vec<(String, f64)>,
    /// One sample per evaluation: steps + 1 of them.
    pub samples: Vec<Sample>,
    pub trajectories: Trajectories,
    /// Tessellation after the first and the last evaluation.
    pub first: Option<Snapshot>,
    pub last: Option<Snapshot>,
    /// Every agent's final position.
    pub final_positions: Vec<Vec3>,
}

/// Called after every step with (steps done, total steps).
pub type Progress<'a> = &'a mut dyn FnMut(usize, usize);

/// Run `scenario` with `controller` (built for the scenario's law and gains).
pub fn run(
    scenario: &Scenario,
    controller: &mut dyn Controller,
    progress: Progress<'_>,
) -> Result<RunResult, SimError> {
    scenario.validate()?;
    let steps = scenario.steps();
    let dt = scenario.dt;
    let n = scenario.swarm.n;
    let r = scenario.dome.radius;
    let subject = &scenario.subject;
    let mut positions =
        initial_positions(&scenario.swarm.init, n, subject.position(0.0), r, scenario.swarm.seed);
    let mut vehicles = Vehicles::new(&scenario.dynamics, n, dt, scenario.swarm.seed);

    let tracked = tracked_agents(n, scenario.output.trajectories);
    let frame_every = steps.div_ceil(scenario.output.frames.max(2) - 1).max(1);
    let mut traj = Trajectories { agents: tracked.clone(), ..Default::default() };
    let mut samples = Vec::with_capacity(steps + 1);
    let mut first = None;
    let integrator = scenario.dynamics.integrator();
    let mut stage = Vec::with_capacity(n);

    let (mut t_control, mut t_separation, mut t_dynamics) = (0.0, 0.0, 0.0);
    let started = Instant::now();
    for k in 0..=steps {
        let t = k as f64 * dt;
        let dome = Hemisphere::new(subject.position(t), r)
            .map_err(|source| SimError::Coverage { t, source })?;
        let u_o = match integrator {
            Integrator::Euler => subject.feedforward(t, dt),
            Integrator::Rk4 => subject.velocity(t),
        };
        let clock = Instant::now();
        let out = controller.step(&dome, &positions, t, u_o)?;
        t_control += clock.elapsed().as_secs_f64();
        if out.commands.len() != n {
            return Err(SimError::Scenario(format!(
                "controller returned {} commands for {n} agents",
                out.commands.len()
            )));
        }
        let max_cmd = out.commands.iter().map(|u| u.norm()).fold(0.0, f64::max);
        check_finite(&out.commands, t)?;
        let clock = Instant::now();
        let separation = min_separation(&positions);
        t_separation += clock.elapsed().as_secs_f64();
        samples.push(Sample {
            t,
            e_s: out.e_s,
            e_cvt: out.e_cvt,
            h: out.cost,
            min_separation: separation,
            max_speed_commanded: max_cmd,
            clamped: out.clamped,
        });
        if k % frame_every == 0 || k == steps {
            traj.t.push(t);
            traj.subject.push(dome.center);
            traj.positions.push(tracked.iter().map(|&i| positions[i]).collect());
        }
        if k == 0 {
            first = controller.snapshot();
        }
        if k == steps {
            break;
        }
        let clock = Instant::now();
        match integrator {
            Integrator::Euler => vehicles.step(&mut positions, &out.commands, dt),
            Integrator::Rk4 => {
                rk4_step(scenario, controller, &mut positions, out.commands, t, &mut stage)?
            }
        }
        t_dynamics += clock.elapsed().as_secs_f64();
        if let Some(bad) = positions.iter().position(|x| !x.iter().all(|c| c.is_finite())) {
            return Err(SimError::Diverged { agent: bad, t: t + dt });
        }
        progress(k + 1, steps);
    }
    let wall_s = started.elapsed().as_secs_f64();
    tracing::debug!(steps, wall_s, "run finished");
    // RK4's stage evaluations are counted under `dynamics`
    let mut phases = vec![
        ("control".to_owned(), t_control),
        ("separation".to_owned(), t_separation),
        ("dynamics".to_owned(), t_dynamics),
    ];
    phases.extend(controller.phases().into_iter().map(|(k, v)| (format!("control/{k}"), v)));
    Ok(RunResult {
        law: scenario.control.law.to_string(),
        n,
        steps,
        dt,
        wall_s,
        phases,
        samples,
        trajectories: traj,
        first,
        last: controller.snapshot(),
        final_positions: positions,
    })
}

fn check_finite(commands: &[Vec3], t: f64) -> Result<(), SimError> {
    match commands.iter().position(|u| !u.iter().all(|c| c.is_finite())) {
        Some(agent) => Err(SimError::Diverged { agent, t }),
        None => Ok(()),
    }
}

/// One classical Runge–Kutta step of ẋ = u(x, t) from `x` at `t`, given k₁ = u(x, t):
/// the law is evaluated at t + dt/2 (twice) and t + dt on the moving dome, with the
/// subject's velocity as u_o, and x ← x + dt/6 (k₁ + 2k₂ + 2k₃ + k₄).
fn rk4_step(
    scenario: &Scenario,
    controller: &mut dyn Controller,
    x: &mut [Vec3],
    k1: Vec<Vec3>,
    t: f64,
    stage: &mut Vec<Vec3>,
) -> Result<(), SimError> {
    let dt = scenario.dt;
    let subject = &scenario.subject;
    let mut eval = |stage: &[Vec3], ts: f64| -> Result<Vec<Vec3>, SimError> {
        let dome = Hemisphere::new(subject.position(ts), scenario.dome.radius)
            .map_err(|source| SimError::Coverage { t: ts, source })?;
        let u = controller.step(&dome, stage, ts, subject.velocity(ts))?.commands;
        check_finite(&u, ts)?;
        Ok(u)
    };
    let fill = |from: &[Vec3], h: f64, stage: &mut Vec<Vec3>| {
        stage.clear();
        stage.extend(x.iter().zip(from).map(|(p, k)| p + h * k));
    };
    fill(&k1, dt / 2.0, stage);
    let k2 = eval(stage, t + dt / 2.0)?;
    fill(&k2, dt / 2.0, stage);
    let k3 = eval(stage, t + dt / 2.0)?;
    fill(&k3, dt, stage);
    let k4 = eval(stage, t + dt)?;
    for (i, p) in x.iter_mut().enumerate() {
        *p += dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
    }
    Ok(())
}

fn initial_positions(
    init: &InitialState,
    n: usize,
    center: Vec3,
    radius: f64,
    seed: u64,
) -> Vec<Vec3> {
    init.positions(n, center, radius, seed)
}

/// Up to `count` agent indices spread evenly over 0..n.
fn tracked_agents(n: usize, count: usize) -> Vec<usize> {
    let count = count.min(n);
    (0..count).map(|k| k * n / count).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::controller::ControlStep;
    use crate::scenario::tests::SMALL;
    use crate::test_support::NormalOnly;

    fn moving_small() -> Scenario {
        let text = SMALL
            .replace(
                "motion = \"static\"",
                "motion = \"circle\"\ncenter = [0.0, 0.0, 0.0]\nradius = 10.0\nfrequency = 0.1",
            )
            .replace("position = [0.0, 0.0, 0.0]\n", "")
            .replace("polar-max = 1.2", "polar-max = 1.2, radius-jitter = 1.0");
        Scenario::from_toml(&text).unwrap()
    }

    #[test]
    fn normal_term_and_feedforward_bring_agents_onto_the_moving_dome() {
        let s = moving_small();
        let mut calls = 0;
        let res = run(&s, &mut NormalOnly::new(5.0), &mut |k, total| {
            calls += 1;
            assert!(k <= total);
        })
        .unwrap();
        assert_eq!(calls, s.steps());
        assert_eq!(res.samples.len(), s.steps() + 1);
        let (e0, e1) = (res.samples[0].e_s, res.samples.last().unwrap().e_s);
        assert!(e0 > 0.1, "jittered start is off the surface: {e0}");
        // (1 − κ_n dt)^20 = 0.75^20 ≈ 3e-3 of the start, despite the subject's motion
        assert!(e1 < 5e-3 * e0, "{e0} → {e1}");
        assert!(res.samples.iter().all(|s| s.min_separation > 0.0));
        assert_eq!(res.trajectories.t.len(), res.trajectories.positions.len());
        let phase_sum: f64 = res.phases.iter().take(3).map(|p| p.1).sum();
        assert!(phase_sum <= res.wall_s && phase_sum > 0.0, "{:?} vs {}", res.phases, res.wall_s);
        assert!((res.trajectories.t.last().unwrap() - s.steps() as f64 * s.dt).abs() < 1e-12);
    }

    #[test]
    fn runs_are_deterministic_for_a_seed() {
        let s = moving_small();
        let a = run(&s, &mut NormalOnly::new(2.0), &mut |_, _| {}).unwrap();
        let b = run(&s, &mut NormalOnly::new(2.0), &mut |_, _| {}).unwrap();
        assert_eq!(a.final_positions, b.final_positions);
        let mut s2 = s.clone();
        s2.swarm.seed += 1;
        let c = run(&s2, &mut NormalOnly::new(2.0), &mut |_, _| {}).unwrap();
        assert_ne!(a.final_positions, c.final_positions);
    }

    #[test]
    fn a_diverging_law_is_an_error_not_a_nan() {
        struct Nan;
        impl Controller for Nan {
            fn step(
                &mut self,
                _: &Hemisphere,
                p: &[Vec3],
                _: f64,
                _: Vec3,
            ) -> Result<ControlStep, SimError> {
                let mut commands = vec![Vec3::zeros(); p.len()];
                commands[2].y = f64::NAN;
                Ok(ControlStep { commands, e_s: 0.0, e_cvt: 0.0, cost: 0.0, clamped: 0 })
            }
            fn snapshot(&self) -> Option<Snapshot> {
                None
            }
        }
        let e = run(&moving_small(), &mut Nan, &mut |_, _| {}).unwrap_err();
        assert!(matches!(e, SimError::Diverged { agent: 2, .. }), "{e}");
    }

    /// u = ω ẑ × (x − o) + u_o: a rigid rotation of the swarm about the dome's axis,
    /// tangent to the dome, so the continuous-time radius never changes.
    struct Spin;
    impl Controller for Spin {
        fn step(
            &mut self,
            dome: &Hemisphere,
            p: &[Vec3],
            _: f64,
            u_o: Vec3,
        ) -> Result<ControlStep, SimError> {
            let commands = p.iter().map(|x| 2.0 * Vec3::z().cross(&(x - dome.center)) + u_o);
            let e_s = p.iter().map(|x| dome.off_surface(x)).sum();
            Ok(ControlStep { commands: commands.collect(), e_s, e_cvt: 0.0, cost: 0.0, clamped: 0 })
        }
        fn snapshot(&self) -> Option<Snapshot> {
            None
        }
    }

    #[test]
    fn rk4_removes_the_outward_drift_of_euler_steps_on_a_moving_dome() {
        let mut s = moving_small();
        s.swarm.init = InitialState::Spiral { polar_max: 1.2 };
        s.dt = 0.02;
        let euler = run(&s, &mut Spin, &mut |_, _| {}).unwrap();
        s.dynamics =
            crate::dynamics::DynamicsConfig::SingleIntegrator { integrator: Integrator::Rk4 };
        let rk4 = run(&s, &mut Spin, &mut |_, _| {}).unwrap();
        let worst = |r: &RunResult| r.samples.iter().map(|x| x.e_s).fold(0.0, f64::max);
        // Euler: each step leaves the sphere by |u dt|²/(2r) and the error accumulates
        assert!(worst(&euler) > 1e-3, "{}", worst(&euler));
        assert!(worst(&rk4) < 1e-3 * worst(&euler), "{} vs {}", worst(&rk4), worst(&euler));
    }

    #[test]
    fn tracked_agents_are_spread() {
        assert_eq!(tracked_agents(10, 3), vec![0, 3, 6]);
        assert_eq!(tracked_agents(2, 5), vec![0, 1]);
    }
}
