//! The subject's trajectories: where it is, how fast it moves, and where it will be
//! over a short horizon. Pure functions of time `t` (seconds since the trajectory's
//! start); the driver passes the clock in.
//!
//! Frames: world ENU, metres, m/s. The subject's *heading* is the direction of its
//! horizontal velocity, atan2(v_y, v_x) (radians from +x toward +y, the dome's azimuth
//! convention).

use std::f64::consts::TAU;

use cinedome_coverage::geometry::Vec3;
use serde::{Deserialize, Serialize};

use crate::error::{OperatorError, Result};
use crate::parse::{check_non_negative, check_point, check_positive};
use crate::waypoints::WaypointPath;

/// Below this horizontal speed (m/s) the heading is undefined and the last one is kept.
pub const STILL_SPEED: f64 = 1e-3;

/// One sample of the subject's motion.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TargetSample {
    /// Seconds since the trajectory's start.
    pub t: f64,
    pub position: Vec3,
    pub velocity: Vec3,
}

/// A trajectory of the subject.
#[derive(Debug, Clone, PartialEq)]
pub enum Trajectory {
    /// Standing still.
    Fixed { position: Vec3 },
    /// A horizontal circle, counter-clockwise seen from above unless `clockwise`.
    Circle { center: Vec3, radius: f64, period: f64, clockwise: bool },
    /// From `from` to `to` at `speed`, then holding at `to` (or back and forth if `bounce`).
    Line { from: Vec3, to: Vec3, speed: f64, bounce: bool },
    /// Piecewise linear through timestamped waypoints.
    Waypoints(WaypointPath),
}

impl Trajectory {
    /// Check every parameter; the message names it.
    pub fn validate(&self) -> Result<()> {
        match self {
            Trajectory::Fixed { position } => check_point("position", position),
            Trajectory::Circle { center, radius, period, .. } => {
                check_point("center", center)?;
                check_positive("radius", *radius)?;
                check_positive("period", *period)?;
                Ok(())
            }
            Trajectory::Line { from, to, speed, .. } => {
                check_point("from", from)?;
                check_point("to", to)?;
                check_non_negative("speed", *speed)?;
                if *speed == 0.0 || (to - from).norm() == 0.0 {
                    return Err(OperatorError::invalid(
                        "speed",
                        "a line needs speed > 0 and from ≠ to (use `target fixed` to stand still)",
                    ));
                }
                Ok(())
            }
            Trajectory::Waypoints(path) => path.validate(),
        }
    }

    /// Position and velocity at `t`.
    pub fn sample(&self, t: f64) -> TargetSample {
        let (position, velocity) = match self {
            Trajectory::Fixed { position } => (*position, Vec3::zeros()),
            Trajectory::Circle { center, radius, period, clockwise } => {
                let w = if *clockwise { -TAU / period } else { TAU / period };
                let (s, c) = (w * t).sin_cos();
                (
                    center + Vec3::new(radius * c, radius * s, 0.0),
                    Vec3::new(-radius * w * s, radius * w * c, 0.0),
                )
            }
            Trajectory::Line { from, to, speed, bounce } => line(from, to, *speed, *bounce, t),
            Trajectory::Waypoints(path) => path.at(t),
        };
        TargetSample { t, position, velocity }
    }

    /// The samples at `t + k·step` for k = 1..=n: the short prediction.
    pub fn predict(&self, t: f64, step: f64, n: usize) -> Vec<TargetSample> {
        (1..=n).map(|k| self.sample(t + step * k as f64)).collect()
    }

    /// Heading (radians) at `t`, or `None` when the subject is (almost) still.
    pub fn heading(&self, t: f64) -> Option<f64> {
        heading_of(&self.sample(t).velocity)
    }

    /// Heading rate (rad/s) at `t` by central differences over ±`h` seconds; 0 when
    /// the heading is undefined at either end.
    pub fn heading_rate(&self, t: f64, h: f64) -> f64 {
        match (self.heading(t - h), self.heading(t + h)) {
            (Some(a), Some(b)) => wrap_pi(b - a) / (2.0 * h),
            _ => 0.0,
        }
    }
}

/// atan2(v_y, v_x), or `None` below [`STILL_SPEED`].
pub fn heading_of(velocity: &Vec3) -> Option<f64> {
    let horizontal = velocity.x.hypot(velocity.y);
    (horizontal.is_finite() && horizontal > STILL_SPEED).then(|| velocity.y.atan2(velocity.x))
}

/// An angle wrapped into (−π, π].
pub fn wrap_pi(a: f64) -> f64 {
    let w = a.rem_euclid(TAU);
    if w > TAU / 2.0 { w - TAU } else { w }
}

fn line(from: &Vec3, to: &Vec3, speed: f64, bounce: bool, t: f64) -> (Vec3, Vec3) {
    let d = to - from;
    let length = d.norm();
    let dir = d / length;
    let travel = length / speed;
    let t = t.max(0.0);
    if !bounce {
        if t >= travel {
            return (*to, Vec3::zeros());
        }
        return (from + dir * (speed * t), dir * speed);
    }
    let phase = t.rem_euclid(2.0 * travel);
    if phase < travel {
        (from + dir * (speed * phase), dir * speed)
    } else {
        (to - dir * (speed * (phase - travel)), -dir * speed)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    fn close(a: &Vec3, b: &Vec3, tol: f64) -> bool {
        (a - b).norm() < tol
    }

    #[test]
    fn circle_position_velocity_and_heading() {
        let c = Trajectory::Circle {
            center: Vec3::new(1.0, 2.0, 0.5),
            radius: 3.0,
            period: 20.0,
            clockwise: false,
        };
        c.validate().unwrap();
        let s0 = c.sample(0.0);
        assert!(close(&s0.position, &Vec3::new(4.0, 2.0, 0.5), 1e-12));
        let speed = TAU * 3.0 / 20.0;
        assert!(close(&s0.velocity, &Vec3::new(0.0, speed, 0.0), 1e-12));
        let quarter = c.sample(5.0);
        assert!(close(&quarter.position, &Vec3::new(1.0, 5.0, 0.5), 1e-12));
        assert!((c.heading(0.0).unwrap() - PI / 2.0).abs() < 1e-12);
        assert!((c.heading_rate(3.0, 0.01) - TAU / 20.0).abs() < 1e-9);
        // velocity is the derivative of position
        let h = 1e-5;
        let fd = (c.sample(7.0 + h).position - c.sample(7.0 - h).position) / (2.0 * h);
        assert!(close(&fd, &c.sample(7.0).velocity, 1e-8));
    }

    #[test]
    fn clockwise_circle_turns_right() {
        let c = Trajectory::Circle {
            center: Vec3::zeros(),
            radius: 1.0,
            period: 10.0,
            clockwise: true,
        };
        assert!((c.heading_rate(1.0, 0.01) + TAU / 10.0).abs() < 1e-9);
    }

    #[test]
    fn prediction_is_the_future_of_the_trajectory() {
        let c = Trajectory::Circle {
            center: Vec3::zeros(),
            radius: 2.0,
            period: 8.0,
            clockwise: false,
        };
        let p = c.predict(1.0, 0.25, 4);
        assert_eq!(p.len(), 4);
        assert!((p[3].t - 2.0).abs() < 1e-12);
        assert!(close(&p[3].position, &c.sample(2.0).position, 1e-12));
    }

    #[test]
    fn line_holds_at_the_end_or_bounces() {
        let from = Vec3::zeros();
        let to = Vec3::new(10.0, 0.0, 0.0);
        let l = Trajectory::Line { from, to, speed: 2.0, bounce: false };
        l.validate().unwrap();
        assert!(close(&l.sample(2.5).position, &Vec3::new(5.0, 0.0, 0.0), 1e-12));
        assert!(close(&l.sample(99.0).position, &to, 1e-12));
        assert_eq!(l.sample(99.0).velocity, Vec3::zeros());
        assert_eq!(l.heading(99.0), None);
        let b = Trajectory::Line { from, to, speed: 2.0, bounce: true };
        let back = b.sample(7.0);
        assert!(close(&back.position, &Vec3::new(6.0, 0.0, 0.0), 1e-12));
        assert!(close(&back.velocity, &Vec3::new(-2.0, 0.0, 0.0), 1e-12));
        assert!((b.heading(7.0).unwrap().abs() - PI).abs() < 1e-12);
    }

    #[test]
    fn invalid_parameters_are_named() {
        let bad = [
            (
                Trajectory::Circle {
                    center: Vec3::zeros(),
                    radius: 0.0,
                    period: 1.0,
                    clockwise: false,
                },
                "radius",
            ),
            (
                Trajectory::Circle {
                    center: Vec3::zeros(),
                    radius: 1.0,
                    period: f64::NAN,
                    clockwise: false,
                },
                "period",
            ),
            (Trajectory::Fixed { position: Vec3::new(0.0, f64::INFINITY, 0.0) }, "position"),
            (
                Trajectory::Line {
                    from: Vec3::zeros(),
                    to: Vec3::zeros(),
                    speed: 1.0,
                    bounce: false,
                },
                "speed",
            ),
        ];
        for (t, name) in bad {
            let e = t.validate().unwrap_err().to_string();
            assert!(e.contains(name), "{e}");
        }
    }

    #[test]
    fn wrap_is_in_range() {
        assert!((wrap_pi(3.0 * PI / 2.0) + PI / 2.0).abs() < 1e-12);
        assert!((wrap_pi(-3.0 * PI / 2.0) - PI / 2.0).abs() < 1e-12);
        assert!((wrap_pi(0.3) - 0.3).abs() < 1e-15);
    }
}
