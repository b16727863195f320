//! Scenario files (`configs/scenarios/*.toml`): the dome, the subject's motion, the
//! density of hot spots (eqs 28–29), the swarm's initial state, the law and its gains,
//! the vehicle dynamics and the run's length.
//!
//! Keys are kebab-case and unknown keys are errors; [`Scenario::validate`] checks every
//! value and its message names the field, e.g.
//! `scenario.density.hotspots[0].sigma must be > 0 and finite, got 0`.
//!
//! ```
//! use cinedome_sim::scenario::Scenario;
//! let s = Scenario::from_toml(r#"
//!     name = "doc"
//!     duration = 2.0
//!     dt = 0.01
//!     [dome]
//!     radius = 8.0
//!     [subject]
//!     motion = "circle"              # or "static" (position), "line" (start, velocity)
//!     center = [0.0, 0.0, 0.0]
//!     radius = 10.0
//!     frequency = 0.033              # Hz
//!     [density]                      # eq 28: floor + sum of Gaussian hot spots
//!     [[density.hotspots]]
//!     polar = 0.785                  # rad from +z
//!     azimuth = -0.785               # rad from +x toward +y
//!     azimuth-rate = -0.314          # rad/s
//!     sigma = 2.2                    # m of geodesic distance
//!     amplitude = 10.0               # or a > 0, f > 0 for A(t) = (a+1) + a sin(2πft)
//!     [swarm]
//!     n = 30
//!     seed = 30
//!     init = { kind = "random-cap", polar-max = 1.3 }   # or "spiral", "positions"
//!     [control]
//!     law = "tvd-d1"                 # lloyd, tvd-d0, tvd-d1, tvd-dn:N, tvd-c, tvd-d1-tangent
//!     kappa = 25.0
//!     kappa-n = 50.0
//!     max-speed = 8.0
//!     saturation = "priority"        # or "uniform"
//!     [dynamics]
//!     model = "single-integrator"    # integrator = "rk4"; or model = "multicopter"
//! "#)?;
//! assert_eq!(s.steps(), 200);
//! # Ok::<(), cinedome_sim::SimError>(())
//! ```

use std::path::Path;

use cinedome_coverage::density::{DensityField, Hotspot};
use cinedome_coverage::quadrature::QuadratureConfig;
use serde::{Deserialize, Serialize};

use crate::dynamics::DynamicsConfig;
use crate::error::{SimError, finite, non_negative, positive};
use crate::init::InitialState;
use crate::law::LawChoice;
use crate::saturation::Saturation;
use crate::subject::SubjectMotion;

/// The fastest command a scenario may allow (m/s): the issue's bound for every law.
pub const SPEED_LIMIT: f64 = 8.0;

/// A whole simulation case.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields)]
pub struct Scenario {
    /// Short name (used in file names and tables).
    pub name: String,
    /// What the case reproduces or shows.
    #[serde(default)]
    pub description: String,
    /// Simulated time (s).
    pub duration: f64,
    /// Fixed time step (s).
    pub dt: f64,
    /// Write one row of metrics.csv every this many steps (metrics are computed every step).
    #[serde(default = "one_usize")]
    pub record_every: usize,
    pub dome: DomeConfig,
    pub subject: SubjectMotion,
    pub density: DensityConfig,
    pub swarm: SwarmConfig,
    pub control: ControlConfig,
    #[serde(default)]
    pub dynamics: DynamicsConfig,
    /// Accuracy of the cell integrals (the coverage crate's defaults when absent).
    #[serde(default)]
    pub quadrature: QuadratureConfig,
    #[serde(default)]
    pub output: OutputConfig,
}

fn one_usize() -> usize {
    1
}

/// The virtual hemisphere; its centre is the subject (see [`SubjectMotion`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields)]
pub struct DomeConfig {
    /// r (m).
    pub radius: f64,
}

/// φ = floor + Σ_k A_k(t) exp(−g(q, p_c,k(t))²/σ_k²) (eq 28).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields)]
pub struct DensityConfig {
    /// Constant floor ≥ 0 (the paper's experiments use 0).
    #[serde(default)]
    pub floor: f64,
    #[serde(default)]
    pub hotspots: Vec<HotspotConfig>,
}

/// One hot spot: angles in radians ([polar from +z, azimuth from +x]), rates in rad/s.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields)]
pub struct HotspotConfig {
    pub polar: f64,
    pub azimuth: f64,
    #[serde(default)]
    pub polar_rate: f64,
    #[serde(default)]
    pub azimuth_rate: f64,
    /// σ_g (m of geodesic distance).
    pub sigma: f64,
    /// Constant A when a = 0.
    #[serde(default = "one_f64")]
    pub amplitude: f64,
    /// Pulsing depth of A(t) = (a+1) + a sin(2πft).
    #[serde(default)]
    pub a: f64,
    /// Pulsing frequency (Hz).
    #[serde(default)]
    pub f: f64,
}

fn one_f64() -> f64 {
    1.0
}

/// The swarm: size, seed and initial state.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields)]
pub struct SwarmConfig {
    pub n: usize,
    /// Seed of every random choice of the run (initial positions, vehicle noise).
    #[serde(default)]
    pub seed: u64,
    pub init: InitialState,
}

/// The law and its gains (eqs 17–20, 27).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields)]
pub struct ControlConfig {
    pub law: LawChoice,
    /// κ of the tracking term κ(c_i − p_i).
    pub kappa: f64,
    /// κ_n of the normal term (eq 18).
    pub kappa_n: f64,
    /// Saturation of every command (m/s), at most [`SPEED_LIMIT`].
    pub max_speed: f64,
    /// How a command above `max-speed` is brought back (`uniform` or `priority`).
    #[serde(default)]
    pub saturation: Saturation,
}

/// What the figures show.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields, default)]
pub struct OutputConfig {
    /// How many agents' trajectories Fig. 4 draws (the paper draws two).
    pub trajectories: usize,
    /// How many positions per trajectory are kept.
    pub frames: usize,
}

impl Default for OutputConfig {
    fn default() -> Self {
        OutputConfig { trajectories: 4, frames: 400 }
    }
}

impl Scenario {
    /// Read, parse and validate a scenario file.
    pub fn load(path: &Path) -> Result<Self, SimError> {
        let text = std::fs::read_to_string(path).map_err(|e| SimError::io(path, e))?;
        let scenario: Scenario = toml::from_str(&text)
            .map_err(|e| SimError::Parse { path: path.to_owned(), message: e.to_string() })?;
        scenario.validate()?;
        Ok(scenario)
    }

    /// Parse and validate TOML text.
    pub fn from_toml(text: &str) -> Result<Self, SimError> {
        let scenario: Scenario = toml::from_str(text)
            .map_err(|e| SimError::Parse { path: "<toml>".into(), message: e.to_string() })?;
        scenario.validate()?;
        Ok(scenario)
    }

    /// Number of steps of the run: ⌈duration/dt⌉.
    pub fn steps(&self) -> usize {
        (self.duration / self.dt - 1e-9).ceil().max(1.0) as usize
    }

    /// Check every value; the error names the field.
    pub fn validate(&self) -> Result<(), SimError> {
        if self.name.trim().is_empty() {
            return Err(SimError::field("name", "must not be empty"));
        }
        positive("duration", self.duration)?;
        positive("dt", self.dt)?;
        if self.dt > self.duration {
            return Err(SimError::field("dt", "must not exceed scenario.duration"));
        }
        if self.duration / self.dt > 1e8 {
            return Err(SimError::field("dt", "gives more than 1e8 steps"));
        }
        if self.record_every == 0 {
            return Err(SimError::field("record-every", "must be ≥ 1"));
        }
        positive("dome.radius", self.dome.radius)?;
        self.subject.validate()?;
        self.density.validate()?;
        if self.swarm.n == 0 {
            return Err(SimError::field("swarm.n", "must be ≥ 1"));
        }
        if self.swarm.n > 1_000_000 {
            return Err(SimError::field("swarm.n", "must be ≤ 1000000"));
        }
        self.swarm.init.validate(self.swarm.n, self.dome.radius)?;
        self.control.validate()?;
        self.dynamics.validate()?;
        self.quadrature.validate().map_err(|e| SimError::Scenario(format!("scenario.{e}")))?;
        if self.quadrature.rel_tol >= 1.0 {
            return Err(SimError::field("quadrature.rel-tol", "must be < 1"));
        }
        if self.output.frames < 2 {
            return Err(SimError::field("output.frames", "must be ≥ 2"));
        }
        Ok(())
    }
}

impl ControlConfig {
    fn validate(&self) -> Result<(), SimError> {
        positive("control.kappa", self.kappa)?;
        positive("control.kappa-n", self.kappa_n)?;
        positive("control.max-speed", self.max_speed)?;
        if self.max_speed > SPEED_LIMIT {
            return Err(SimError::field(
                "control.max-speed",
                format!("must be ≤ {SPEED_LIMIT} m/s, got {}", self.max_speed),
            ));
        }
        Ok(())
    }
}

impl DensityConfig {
    fn validate(&self) -> Result<(), SimError> {
        non_negative("density.floor", self.floor)?;
        for (i, h) in self.hotspots.iter().enumerate() {
            let at = |f: &str| format!("density.hotspots[{i}].{f}");
            finite(&at("polar"), h.polar)?;
            finite(&at("azimuth"), h.azimuth)?;
            finite(&at("polar-rate"), h.polar_rate)?;
            finite(&at("azimuth-rate"), h.azimuth_rate)?;
            positive(&at("sigma"), h.sigma)?;
            non_negative(&at("a"), h.a)?;
            non_negative(&at("f"), h.f)?;
            if h.a == 0.0 {
                positive(&at("amplitude"), h.amplitude)?;
            }
        }
        if self.floor == 0.0 && self.hotspots.is_empty() {
            return Err(SimError::field(
                "density",
                "is zero everywhere: give a floor > 0 or at least one hot spot",
            ));
        }
        Ok(())
    }

    /// The coverage crate's density.
    pub fn to_field(&self) -> DensityField {
        DensityField {
            floor: self.floor,
            hotspots: self
                .hotspots
                .iter()
                .map(|h| Hotspot {
                    polar: h.polar,
                    azimuth: h.azimuth,
                    polar_rate: h.polar_rate,
                    azimuth_rate: h.azimuth_rate,
                    sigma: h.sigma,
                    amplitude: h.amplitude,
                    a: h.a,
                    f: h.f,
                })
                .collect(),
        }
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// A small valid scenario (4 agents, 1 s) used by the crate's tests.
    pub(crate) const SMALL: &str = r#"
        name = "small"
        duration = 1.0
        dt = 0.05
        [dome]
        radius = 5.0
        [subject]
        motion = "static"
        position = [0.0, 0.0, 0.0]
        [density]
        floor = 0.01
        [[density.hotspots]]
        polar = 0.785
        azimuth = -0.785
        azimuth-rate = -0.314
        sigma = 2.2
        amplitude = 10.0
        [swarm]
        n = 4
        seed = 3
        init = { kind = "random-cap", polar-max = 1.2 }
        [control]
        law = "tvd-d0"
        kappa = 1.0
        kappa-n = 5.0
        max-speed = 8.0
    "#;

    fn with(edit: impl FnOnce(&mut Scenario)) -> Result<(), SimError> {
        let mut s: Scenario = toml::from_str(SMALL).unwrap();
        edit(&mut s);
        s.validate()
    }

    fn err(edit: impl FnOnce(&mut Scenario)) -> String {
        with(edit).unwrap_err().to_string()
    }

    #[test]
    fn small_scenario_is_valid() {
        let s = Scenario::from_toml(SMALL).unwrap();
        assert_eq!(s.steps(), 20);
        assert_eq!(s.control.law, LawChoice::TvdD0);
        assert_eq!(s.density.to_field().hotspots.len(), 1);
        assert!(s.density.to_field().validate().is_ok());
    }

    #[test]
    fn errors_name_the_field() {
        let e = err(|s| s.density.hotspots[0].sigma = 0.0);
        assert!(e.starts_with("scenario.density.hotspots[0].sigma must be > 0"), "{e}");
        let e = err(|s| s.dome.radius = f64::NAN);
        assert!(e.contains("scenario.dome.radius"), "{e}");
        let e = err(|s| s.control.max_speed = 9.0);
        assert!(e.contains("scenario.control.max-speed") && e.contains("8"), "{e}");
        let e = err(|s| s.swarm.n = 0);
        assert!(e.contains("scenario.swarm.n"), "{e}");
        let e = err(|s| s.dt = 2.0);
        assert!(e.contains("scenario.dt"), "{e}");
        let e = err(|s| s.density.hotspots[0].a = -1.0);
        assert!(e.contains("scenario.density.hotspots[0].a"), "{e}");
        let e = err(|s| {
            s.density.hotspots.clear();
            s.density.floor = 0.0;
        });
        assert!(e.contains("scenario.density"), "{e}");
        let e = err(|s| s.quadrature.rel_tol = 0.0);
        assert!(e.contains("scenario.quadrature.rel-tol"), "{e}");
        let e = err(|s| s.control.kappa = -1.0);
        assert!(e.contains("scenario.control.kappa "), "{e}");
    }

    #[test]
    fn unknown_keys_are_rejected() {
        let bad = SMALL.replace("kappa-n = 5.0", "kappa-n = 5.0\nkapa = 2.0");
        let e = Scenario::from_toml(&bad).unwrap_err().to_string();
        assert!(e.contains("kapa"), "{e}");
        let bad = SMALL.replace("sigma = 2.2", "sigma = 2.2\nsigmaa = 1.0");
        assert!(Scenario::from_toml(&bad).unwrap_err().to_string().contains("sigmaa"));
        let bad = SMALL.replace("motion = \"static\"", "motion = \"spiral\"");
        assert!(Scenario::from_toml(&bad).is_err());
    }
}
