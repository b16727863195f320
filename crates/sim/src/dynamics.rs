//! Vehicle models that turn velocity commands ẋ_i (eq 17) into motion.
//!
//! * [`DynamicsConfig::SingleIntegrator`]: ẋ_i = u_i, the paper's model for its MATLAB
//!   runs (Sim. #6–#10). With [`Integrator::Euler`] the command is held over each step
//!   (a zero-order hold, as a velocity setpoint is); with [`Integrator::Rk4`] the runner
//!   evaluates the law at the classical Runge–Kutta stages, as an ODE solver does, so the
//!   O(|u_t dt|²/r) outward drift of straight steps on a curved dome disappears.
//! * [`DynamicsConfig::Multicopter`]: a stand-in for PX4 SITL's offboard velocity mode
//!   (Sim. #1–#5): the command reaches the vehicle after a delay, the velocity follows it
//!   as a first-order lag with time constant τ, limited in acceleration and speed, and a
//!   seeded white velocity disturbance plays the wind.

use std::collections::VecDeque;

use cinedome_coverage::geometry::Vec3;
use rand::SeedableRng;
use rand::rngs::StdRng;
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};

use crate::error::{SimError, non_negative, positive};

/// Which vehicle model a run uses.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "model", rename_all = "kebab-case", deny_unknown_fields)]
pub enum DynamicsConfig {
    /// ẋ = u.
    SingleIntegrator {
        #[serde(default)]
        integrator: Integrator,
    },
    /// Velocity tracking with lag, limits, delay and noise.
    Multicopter(MulticopterConfig),
}

impl Default for DynamicsConfig {
    fn default() -> Self {
        DynamicsConfig::SingleIntegrator { integrator: Integrator::Euler }
    }
}

/// Time integration of the single integrator.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Integrator {
    /// x ← x + dt·u(x, t): one evaluation per step, command held over the step.
    #[default]
    Euler,
    /// Classical fourth-order Runge–Kutta: four evaluations per step.
    Rk4,
}

/// Parameters of the multicopter-like model.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields, default)]
pub struct MulticopterConfig {
    /// τ of the velocity loop (s).
    pub time_constant: f64,
    /// Largest acceleration (m/s²).
    pub max_accel: f64,
    /// Largest speed the airframe flies (m/s).
    pub max_speed: f64,
    /// Standard deviation of the white velocity disturbance (m/s); 0 for none.
    pub noise_std: f64,
    /// Command latency (s), rounded to whole time steps.
    pub delay: f64,
}

impl Default for MulticopterConfig {
    /// Roughly a small quadrotor under PX4 offboard velocity control.
    fn default() -> Self {
        MulticopterConfig {
            time_constant: 0.25,
            max_accel: 6.0,
            max_speed: 12.0,
            noise_std: 0.05,
            delay: 0.04,
        }
    }
}

impl DynamicsConfig {
    /// The kebab-case name (`single-integrator`, `multicopter`).
    pub fn name(&self) -> &'static str {
        match self {
            DynamicsConfig::SingleIntegrator { .. } => "single-integrator",
            DynamicsConfig::Multicopter(_) => "multicopter",
        }
    }

    /// Parse a model name from the command line; `multicopter` keeps the scenario's
    /// parameters when it has them.
    pub fn with_model(self, name: &str) -> Result<Self, SimError> {
        match (name, self) {
            ("single-integrator", DynamicsConfig::SingleIntegrator { integrator }) => {
                Ok(DynamicsConfig::SingleIntegrator { integrator })
            }
            ("single-integrator", _) => Ok(DynamicsConfig::default()),
            ("multicopter", DynamicsConfig::Multicopter(m)) => Ok(DynamicsConfig::Multicopter(m)),
            ("multicopter", _) => Ok(DynamicsConfig::Multicopter(MulticopterConfig::default())),
            (other, _) => Err(SimError::Scenario(format!(
                "unknown dynamics `{other}`: expected single-integrator or multicopter"
            ))),
        }
    }

    /// How the runner integrates the model (RK4 only for the single integrator).
    pub fn integrator(&self) -> Integrator {
        match self {
            DynamicsConfig::SingleIntegrator { integrator } => *integrator,
            DynamicsConfig::Multicopter(_) => Integrator::Euler,
        }
    }

    pub(crate) fn validate(&self) -> Result<(), SimError> {
        if let DynamicsConfig::Multicopter(m) = self {
            positive("dynamics.time-constant", m.time_constant)?;
            positive("dynamics.max-accel", m.max_accel)?;
            positive("dynamics.max-speed", m.max_speed)?;
            non_negative("dynamics.noise-std", m.noise_std)?;
            non_negative("dynamics.delay", m.delay)?;
            if m.delay > 5.0 {
                return Err(SimError::field("dynamics.delay", "must be ≤ 5 s"));
            }
        }
        Ok(())
    }
}

/// The state of every vehicle's model.
#[derive(Debug)]
pub enum Vehicles {
    SingleIntegrator { velocities: Vec<Vec3> },
    Multicopter(Box<MulticopterSwarm>),
}

/// State of the multicopter model for the whole swarm.
#[derive(Debug)]
pub struct MulticopterSwarm {
    cfg: MulticopterConfig,
    velocities: Vec<Vec3>,
    /// Commands in flight, oldest first; the front is applied this step.
    pending: VecDeque<Vec<Vec3>>,
    delay_steps: usize,
    rng: StdRng,
    noise: Option<Normal<f64>>,
}

impl Vehicles {
    /// `n` vehicles at rest.
    pub fn new(cfg: &DynamicsConfig, n: usize, dt: f64, seed: u64) -> Self {
        match cfg {
            DynamicsConfig::SingleIntegrator { .. } => {
                Vehicles::SingleIntegrator { velocities: vec![Vec3::zeros(); n] }
            }
            DynamicsConfig::Multicopter(m) => {
                let delay_steps = (m.delay / dt).round() as usize;
                Vehicles::Multicopter(Box::new(MulticopterSwarm {
                    cfg: *m,
                    velocities: vec![Vec3::zeros(); n],
                    pending: (0..delay_steps).map(|_| vec![Vec3::zeros(); n]).collect(),
                    delay_steps,
                    // a stream of its own, so that noise never shifts the initial positions
                    rng: StdRng::seed_from_u64(seed ^ 0x9e37_79b9_7f4a_7c15),
                    noise: (m.noise_std > 0.0)
                        .then(|| Normal::new(0.0, m.noise_std))
                        .and_then(Result::ok),
                }))
            }
        }
    }

    /// The velocities flown during the last step.
    pub fn velocities(&self) -> &[Vec3] {
        match self {
            Vehicles::SingleIntegrator { velocities } => velocities,
            Vehicles::Multicopter(m) => &m.velocities,
        }
    }

    /// Advance every vehicle by `dt` under `commands` (one per vehicle).
    pub fn step(&mut self, positions: &mut [Vec3], commands: &[Vec3], dt: f64) {
        match self {
            Vehicles::SingleIntegrator { velocities } => {
                for ((x, v), u) in positions.iter_mut().zip(velocities.iter_mut()).zip(commands) {
                    *v = *u;
                    *x += dt * u;
                }
            }
            Vehicles::Multicopter(m) => m.step(positions, commands, dt),
        }
    }
}

impl MulticopterSwarm {
    fn step(&mut self, positions: &mut [Vec3], commands: &[Vec3], dt: f64) {
        let applied = if self.delay_steps == 0 {
            commands.to_vec()
        } else {
            self.pending.push_back(commands.to_vec());
            self.pending.pop_front().unwrap_or_else(|| commands.to_vec())
        };
        // exact discretization of the first-order lag v̇ = (u − v)/τ over one step
        let blend = 1.0 - (-dt / self.cfg.time_constant).exp();
        let max_dv = self.cfg.max_accel * dt;
        for ((x, v), u) in positions.iter_mut().zip(self.velocities.iter_mut()).zip(&applied) {
            let dv = clamp_norm((u - *v) * blend, max_dv);
            *v = clamp_norm(*v + dv, self.cfg.max_speed);
            let gust = match &self.noise {
                Some(normal) => Vec3::new(
                    normal.sample(&mut self.rng),
                    normal.sample(&mut self.rng),
                    normal.sample(&mut self.rng),
                ),
                None => Vec3::zeros(),
            };
            *x += dt * (*v + gust);
        }
    }
}

/// `v` scaled down to norm `max` if longer.
pub fn clamp_norm(v: Vec3, max: f64) -> Vec3 {
    let n = v.norm();
    if n > max && n.is_finite() { v * (max / n) } else { v }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn single_integrator_is_exact() {
        let mut veh = Vehicles::new(&DynamicsConfig::default(), 2, 0.1, 0);
        let mut x = vec![Vec3::zeros(), Vec3::new(1.0, 0.0, 0.0)];
        let u = vec![Vec3::new(1.0, 2.0, 3.0), Vec3::new(0.0, 0.0, -1.0)];
        veh.step(&mut x, &u, 0.1);
        assert!((x[0] - Vec3::new(0.1, 0.2, 0.3)).norm() < 1e-15);
        assert!((x[1] - Vec3::new(1.0, 0.0, -0.1)).norm() < 1e-15);
        assert_eq!(veh.velocities(), &u[..]);
    }

    fn quad(noise_std: f64, delay: f64) -> DynamicsConfig {
        DynamicsConfig::Multicopter(MulticopterConfig {
            time_constant: 0.2,
            max_accel: 100.0,
            max_speed: 20.0,
            noise_std,
            delay,
        })
    }

    #[test]
    fn multicopter_lags_by_its_time_constant() {
        let dt = 0.01;
        let mut veh = Vehicles::new(&quad(0.0, 0.0), 1, dt, 0);
        let mut x = vec![Vec3::zeros()];
        let u = vec![Vec3::new(1.0, 0.0, 0.0)];
        for _ in 0..20 {
            veh.step(&mut x, &u, dt);
        }
        // after one τ the velocity reaches 1 − e⁻¹ of the command
        let v = veh.velocities()[0].x;
        assert!((v - (1.0 - (-1.0f64).exp())).abs() < 1e-9, "{v}");
    }

    #[test]
    fn multicopter_respects_acceleration_speed_and_delay() {
        let dt = 0.01;
        let cfg = DynamicsConfig::Multicopter(MulticopterConfig {
            time_constant: 0.05,
            max_accel: 2.0,
            max_speed: 3.0,
            noise_std: 0.0,
            delay: 0.05,
        });
        let mut veh = Vehicles::new(&cfg, 1, dt, 0);
        let mut x = vec![Vec3::zeros()];
        let u = vec![Vec3::new(0.0, 50.0, 0.0)];
        let mut prev = 0.0;
        for k in 0..400 {
            veh.step(&mut x, &u, dt);
            let v = veh.velocities()[0].y;
            if k < 5 {
                assert!(v.abs() < 1e-15, "5 steps of delay");
            }
            assert!(v - prev <= 2.0 * dt + 1e-12, "acceleration limit");
            assert!(v <= 3.0 + 1e-12, "speed limit");
            prev = v;
        }
        assert!((prev - 3.0).abs() < 1e-9);
    }

    #[test]
    fn noise_is_seeded() {
        let run = |seed| {
            let mut veh = Vehicles::new(&quad(0.3, 0.02), 3, 0.01, seed);
            let mut x = vec![Vec3::zeros(); 3];
            for _ in 0..50 {
                veh.step(&mut x, &[Vec3::x(); 3], 0.01);
            }
            x
        };
        assert_eq!(run(1), run(1));
        assert_ne!(run(1), run(2));
        let quiet = {
            let mut veh = Vehicles::new(&quad(0.0, 0.02), 3, 0.01, 1);
            let mut x = vec![Vec3::zeros(); 3];
            for _ in 0..50 {
                veh.step(&mut x, &[Vec3::x(); 3], 0.01);
            }
            x
        };
        assert!((run(1)[0] - quiet[0]).norm() > 1e-4, "noise moves the vehicle");
    }

    #[test]
    fn model_names() {
        let d = DynamicsConfig::default();
        let rk4 = DynamicsConfig::SingleIntegrator { integrator: Integrator::Rk4 };
        assert_eq!(rk4.with_model("single-integrator").unwrap(), rk4, "keeps the integrator");
        assert_eq!(rk4.integrator(), Integrator::Rk4);
        assert_eq!(d.with_model("multicopter").unwrap().name(), "multicopter");
        assert!(d.with_model("px4").is_err());
        let custom = quad(0.5, 0.0);
        assert_eq!(custom.with_model("multicopter").unwrap(), custom);
        assert!(quad(-1.0, 0.0).validate().unwrap_err().to_string().contains("noise-std"));
    }
}
