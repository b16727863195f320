//! Initial positions of the swarm, relative to the subject at t = 0.

use std::f64::consts::PI;

use cinedome_coverage::geometry::{Spherical, Vec3};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use serde::{Deserialize, Serialize};

use crate::error::{SimError, finite, non_negative};

/// How the agents start. Angles are radians ([polar from +z, azimuth from +x]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum InitialState {
    /// Uniformly at random (by area) in the band polar ∈ [polar-min, polar-max],
    /// azimuth ∈ [azimuth-min, azimuth-max], at radius r + U(−jitter, jitter).
    #[serde(rename_all = "kebab-case")]
    RandomCap {
        #[serde(default)]
        polar_min: f64,
        polar_max: f64,
        #[serde(default = "minus_pi")]
        azimuth_min: f64,
        #[serde(default = "plus_pi")]
        azimuth_max: f64,
        #[serde(default)]
        radius_jitter: f64,
    },
    /// A Fibonacci (golden-angle) spiral over the cap polar ≤ polar-max: nearly uniform
    /// by area, deterministic, good for large swarms.
    #[serde(rename_all = "kebab-case")]
    Spiral { polar_max: f64 },
    /// Explicit positions relative to the subject (m); as many as `swarm.n`.
    Positions { positions: Vec<[f64; 3]> },
}

fn minus_pi() -> f64 {
    -PI
}
fn plus_pi() -> f64 {
    PI
}

impl InitialState {
    pub(crate) fn validate(&self, n: usize, radius: f64) -> Result<(), SimError> {
        let polar_range = |field: &str, v: f64| -> Result<(), SimError> {
            finite(field, v)?;
            if !(0.0..=PI / 2.0).contains(&v) {
                return Err(SimError::field(field, format!("must be in [0, π/2], got {v}")));
            }
            Ok(())
        };
        match self {
            InitialState::RandomCap {
                polar_min,
                polar_max,
                azimuth_min,
                azimuth_max,
                radius_jitter,
            } => {
                polar_range("swarm.init.polar-min", *polar_min)?;
                polar_range("swarm.init.polar-max", *polar_max)?;
                if polar_max <= polar_min {
                    return Err(SimError::field(
                        "swarm.init.polar-max",
                        "must be > swarm.init.polar-min",
                    ));
                }
                finite("swarm.init.azimuth-min", *azimuth_min)?;
                finite("swarm.init.azimuth-max", *azimuth_max)?;
                if azimuth_max <= azimuth_min {
                    return Err(SimError::field(
                        "swarm.init.azimuth-max",
                        "must be > swarm.init.azimuth-min",
                    ));
                }
                non_negative("swarm.init.radius-jitter", *radius_jitter)?;
                if *radius_jitter >= 0.5 * radius {
                    return Err(SimError::field(
                        "swarm.init.radius-jitter",
                        "must be < half the dome radius",
                    ));
                }
            }
            InitialState::Spiral { polar_max } => {
                polar_range("swarm.init.polar-max", *polar_max)?;
                if *polar_max == 0.0 {
                    return Err(SimError::field("swarm.init.polar-max", "must be > 0"));
                }
            }
            InitialState::Positions { positions } => {
                if positions.len() != n {
                    return Err(SimError::field(
                        "swarm.init.positions",
                        format!("has {} entries but swarm.n = {n}", positions.len()),
                    ));
                }
                for (i, p) in positions.iter().enumerate() {
                    for (k, v) in p.iter().enumerate() {
                        finite(&format!("swarm.init.positions[{i}][{k}]"), *v)?;
                    }
                    if p[2] < 0.0 || Vec3::from(*p).norm() < 1e-6 * radius {
                        return Err(SimError::field(
                            format!("swarm.init.positions[{i}]"),
                            "must be above the subject's horizontal plane and away from it",
                        ));
                    }
                }
            }
        }
        Ok(())
    }

    /// World positions of `n` agents around `center` on a dome of radius `radius`.
    pub fn positions(&self, n: usize, center: Vec3, radius: f64, seed: u64) -> Vec<Vec3> {
        match self {
            InitialState::RandomCap {
                polar_min,
                polar_max,
                azimuth_min,
                azimuth_max,
                radius_jitter,
            } => {
                let mut rng = StdRng::seed_from_u64(seed);
                let (c_hi, c_lo) = (polar_min.cos(), polar_max.cos());
                (0..n)
                    .map(|_| {
                        let cos_polar = rng.random_range(c_lo..=c_hi);
                        let azimuth = rng.random_range(*azimuth_min..*azimuth_max);
                        let jitter = if *radius_jitter > 0.0 {
                            rng.random_range(-radius_jitter..*radius_jitter)
                        } else {
                            0.0
                        };
                        let u = Spherical { polar: cos_polar.acos(), azimuth }.unit();
                        center + (radius + jitter) * u
                    })
                    .collect()
            }
            InitialState::Spiral { polar_max } => {
                let golden = PI * (3.0 - 5f64.sqrt());
                let c_lo = polar_max.cos();
                (0..n)
                    .map(|k| {
                        let cos_polar = 1.0 - (1.0 - c_lo) * (k as f64 + 0.5) / n as f64;
                        let azimuth = golden * k as f64;
                        center + radius * Spherical { polar: cos_polar.acos(), azimuth }.unit()
                    })
                    .collect()
            }
            InitialState::Positions { positions } => {
                positions.iter().map(|p| center + Vec3::from(*p)).collect()
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn random_cap_is_seeded_and_inside_the_band() {
        let init = InitialState::RandomCap {
            polar_min: 0.2,
            polar_max: 1.0,
            azimuth_min: -1.0,
            azimuth_max: 2.0,
            radius_jitter: 0.1,
        };
        let c = Vec3::new(1.0, 2.0, 0.0);
        let a = init.positions(50, c, 5.0, 9);
        assert_eq!(a, init.positions(50, c, 5.0, 9));
        assert_ne!(a, init.positions(50, c, 5.0, 10));
        for p in &a {
            let s = Spherical::of(&(p - c));
            assert!((0.2 - 1e-12..=1.0 + 1e-12).contains(&s.polar), "{s:?}");
            assert!((-1.0..=2.0).contains(&s.azimuth), "{s:?}");
            assert!(((p - c).norm() - 5.0).abs() <= 0.1);
        }
    }

    #[test]
    fn spiral_covers_the_cap_without_duplicates() {
        let init = InitialState::Spiral { polar_max: PI / 2.0 };
        let ps = init.positions(500, Vec3::zeros(), 8.0, 0);
        let mut min_d = f64::INFINITY;
        for i in 0..ps.len() {
            assert!(ps[i].z > 0.0 && (ps[i].norm() - 8.0).abs() < 1e-12);
            for j in 0..i {
                min_d = min_d.min((ps[i] - ps[j]).norm());
            }
        }
        // 500 points on 2π·64 m² are ≈ 0.9 m apart; a spiral keeps them well separated
        assert!(min_d > 0.4, "{min_d}");
    }

    #[test]
    fn validation() {
        let bad = InitialState::RandomCap {
            polar_min: 0.5,
            polar_max: 0.4,
            azimuth_min: -1.0,
            azimuth_max: 1.0,
            radius_jitter: 0.0,
        };
        assert!(bad.validate(3, 5.0).unwrap_err().to_string().contains("swarm.init.polar-max"));
        let bad = InitialState::Positions { positions: vec![[1.0, 0.0, 1.0]] };
        assert!(bad.validate(2, 5.0).unwrap_err().to_string().contains("has 1 entries"));
        let bad = InitialState::Positions { positions: vec![[1.0, 0.0, -1.0]] };
        assert!(bad.validate(1, 5.0).unwrap_err().to_string().contains("positions[0]"));
        assert!(InitialState::Spiral { polar_max: 2.0 }.validate(3, 5.0).is_err());
    }
}
