//! The filmed subject, i.e. the dome's centre o(t), and its predicted motion, which the
//! control feeds forward as u_o (eq 17).

use std::f64::consts::TAU;

use cinedome_coverage::geometry::Vec3;
use serde::{Deserialize, Serialize};

use crate::error::{SimError, finite, non_negative, positive};

/// How the subject moves (world ENU, metres, seconds).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "motion", rename_all = "kebab-case", deny_unknown_fields)]
pub enum SubjectMotion {
    /// Standing still at `position`.
    Static { position: [f64; 3] },
    /// A horizontal circle: o(t) = centre + R (cos(2πft + φ), sin(2πft + φ), 0).
    #[serde(rename_all = "kebab-case")]
    Circle {
        center: [f64; 3],
        radius: f64,
        /// Laps per second (Hz); the paper's 30-UAV case uses 0.033.
        frequency: f64,
        #[serde(default)]
        phase: f64,
    },
    /// A straight line at constant velocity: o(t) = start + v t.
    Line { start: [f64; 3], velocity: [f64; 3] },
}

fn v3(a: [f64; 3]) -> Vec3 {
    Vec3::new(a[0], a[1], a[2])
}

impl SubjectMotion {
    /// o(t).
    pub fn position(&self, t: f64) -> Vec3 {
        match *self {
            SubjectMotion::Static { position } => v3(position),
            SubjectMotion::Circle { center, radius, frequency, phase } => {
                let (s, c) = (TAU * frequency * t + phase).sin_cos();
                v3(center) + radius * Vec3::new(c, s, 0.0)
            }
            SubjectMotion::Line { start, velocity } => v3(start) + t * v3(velocity),
        }
    }

    /// ȯ(t).
    pub fn velocity(&self, t: f64) -> Vec3 {
        match *self {
            SubjectMotion::Static { .. } => Vec3::zeros(),
            SubjectMotion::Circle { radius, frequency, phase, .. } => {
                let w = TAU * frequency;
                let (s, c) = (w * t + phase).sin_cos();
                radius * w * Vec3::new(-s, c, 0.0)
            }
            SubjectMotion::Line { velocity, .. } => v3(velocity),
        }
    }

    /// The feed-forward u_o for the control period [t, t + dt]: the subject's predicted
    /// displacement over the period divided by dt. For a straight line this is ȯ; on a
    /// circle it removes the O(dt²) chord error a pure ȯ(t) would leave in E_S.
    pub fn feedforward(&self, t: f64, dt: f64) -> Vec3 {
        (self.position(t + dt) - self.position(t)) / dt
    }

    /// Fastest speed of the subject (m/s).
    pub fn max_speed(&self) -> f64 {
        match *self {
            SubjectMotion::Static { .. } => 0.0,
            SubjectMotion::Circle { radius, frequency, .. } => radius * TAU * frequency,
            SubjectMotion::Line { velocity, .. } => v3(velocity).norm(),
        }
    }

    pub(crate) fn validate(&self) -> Result<(), SimError> {
        let all_finite = |field: &str, a: [f64; 3]| -> Result<(), SimError> {
            for (k, v) in a.iter().enumerate() {
                finite(&format!("{field}[{k}]"), *v)?;
            }
            Ok(())
        };
        match *self {
            SubjectMotion::Static { position } => all_finite("subject.position", position),
            SubjectMotion::Circle { center, radius, frequency, phase } => {
                all_finite("subject.center", center)?;
                positive("subject.radius", radius)?;
                non_negative("subject.frequency", frequency)?;
                finite("subject.phase", phase)?;
                Ok(())
            }
            SubjectMotion::Line { start, velocity } => {
                all_finite("subject.start", start)?;
                all_finite("subject.velocity", velocity)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn velocity_is_the_derivative_of_position() {
        let motions = [
            SubjectMotion::Static { position: [1.0, 2.0, 3.0] },
            SubjectMotion::Circle {
                center: [1.0, 0.0, 0.5],
                radius: 10.0,
                frequency: 0.033,
                phase: 0.3,
            },
            SubjectMotion::Line { start: [0.0, 1.0, 0.0], velocity: [1.0, -2.0, 0.1] },
        ];
        for m in motions {
            for &t in &[0.0, 3.7, 29.0] {
                let h = 1e-5;
                let fd = (m.position(t + h) - m.position(t - h)) / (2.0 * h);
                assert!((fd - m.velocity(t)).norm() < 1e-7, "{m:?} at {t}");
            }
        }
    }

    #[test]
    fn circle_takes_one_over_f_per_lap_and_the_feedforward_lands_on_it() {
        let m =
            SubjectMotion::Circle { center: [0.0; 3], radius: 10.0, frequency: 0.05, phase: 0.0 };
        assert!((m.position(20.0) - m.position(0.0)).norm() < 1e-9);
        assert!((m.position(10.0) - Vec3::new(-10.0, 0.0, 0.0)).norm() < 1e-9);
        let (t, dt) = (1.3, 0.1);
        let landed = m.position(t) + dt * m.feedforward(t, dt);
        assert!((landed - m.position(t + dt)).norm() < 1e-12);
        assert!((m.max_speed() - m.velocity(4.0).norm()).abs() < 1e-12);
    }

    #[test]
    fn validation_names_the_field() {
        let m =
            SubjectMotion::Circle { center: [0.0; 3], radius: -1.0, frequency: 0.1, phase: 0.0 };
        assert!(m.validate().unwrap_err().to_string().contains("scenario.subject.radius"));
        let m = SubjectMotion::Line { start: [0.0; 3], velocity: [0.0, f64::NAN, 0.0] };
        assert!(m.validate().unwrap_err().to_string().contains("scenario.subject.velocity[1]"));
    }
}
