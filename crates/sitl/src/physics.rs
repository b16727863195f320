//! Multicopter point-mass dynamics: a pure, deterministic step function.
//!
//! Velocity follows the demanded velocity as a first-order lag (time constant `tau`),
//! with the acceleration and the speed clamped to the vehicle's limits; yaw turns toward
//! its target at a limited rate; the ground stops descent. Attitude is derived from the
//! acceleration (tilt = atan(a / g)), enough for telemetry to look right.

use crate::config::SimConfig;
use cinedome_mav::frames::{Ned, wrap_pi};

const G: f64 = 9.81;

/// Kinematic state in the vehicle's local NED frame (origin at its spawn point).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Body {
    /// Position, m (z down: altitude is −z).
    pub position_ned: Ned,
    /// Velocity, m/s.
    pub velocity_ned: Ned,
    /// Last acceleration, m/s².
    pub accel_ned: Ned,
    /// Heading, NED convention (from north, clockwise), rad.
    pub yaw_ned_rad: f64,
    /// Yaw rate, rad/s.
    pub yaw_rate: f64,
}

impl Body {
    /// Height above the spawn point, m.
    pub fn altitude(&self) -> f64 {
        -self.position_ned[2]
    }

    /// On (or in contact with) the ground.
    pub fn on_ground(&self) -> bool {
        self.altitude() <= 0.02
    }

    /// Roll and pitch from the current acceleration, rad.
    pub fn roll_pitch(&self) -> (f64, f64) {
        let (s, c) = self.yaw_ned_rad.sin_cos();
        let a = self.accel_ned;
        let forward = a[0] * c + a[1] * s;
        let right = -a[0] * s + a[1] * c;
        ((right / G).atan(), -(forward / G).atan())
    }

    /// Advance by `dt` seconds toward `velocity_target_ned` and `yaw_target_ned_rad`.
    /// `dt` ≤ 0 or non-finite inputs leave the state unchanged (never NaN).
    pub fn step(
        &mut self,
        cfg: &SimConfig,
        dt: f64,
        velocity_target_ned: Ned,
        yaw_target_ned_rad: f64,
    ) {
        if !(dt.is_finite() && dt > 0.0) || velocity_target_ned.iter().any(|v| !v.is_finite()) {
            return;
        }
        let v = self.velocity_ned;
        let mut a = [
            (velocity_target_ned[0] - v[0]) / cfg.tau,
            (velocity_target_ned[1] - v[1]) / cfg.tau,
            (velocity_target_ned[2] - v[2]) / cfg.tau,
        ];
        // Do not overshoot the target within one step.
        let max_frac = 1.0 / dt;
        for (k, ak) in a.iter_mut().enumerate() {
            let limit = (velocity_target_ned[k] - v[k]).abs() * max_frac;
            *ak = ak.clamp(-limit, limit);
        }
        let ah = a[0].hypot(a[1]);
        if ah > cfg.max_accel_horizontal {
            let s = cfg.max_accel_horizontal / ah;
            a[0] *= s;
            a[1] *= s;
        }
        a[2] = a[2].clamp(-cfg.max_accel_vertical, cfg.max_accel_vertical);
        let mut v = [v[0] + a[0] * dt, v[1] + a[1] * dt, v[2] + a[2] * dt];
        let vh = v[0].hypot(v[1]);
        if vh > cfg.max_speed_horizontal {
            let s = cfg.max_speed_horizontal / vh;
            v[0] *= s;
            v[1] *= s;
        }
        v[2] = v[2].clamp(-cfg.max_speed_up, cfg.max_speed_down);
        let mut p = self.position_ned;
        for k in 0..3 {
            p[k] += v[k] * dt;
        }
        if p[2] >= 0.0 {
            // The ground: no descent, and friction stops sliding.
            p[2] = 0.0;
            v[2] = v[2].min(0.0);
            if v[2] == 0.0 {
                v[0] = 0.0;
                v[1] = 0.0;
            }
        }
        self.accel_ned = a;
        self.velocity_ned = v;
        self.position_ned = p;
        if yaw_target_ned_rad.is_finite() {
            let err = wrap_pi(yaw_target_ned_rad - self.yaw_ned_rad);
            let max = cfg.max_yaw_rate * dt;
            let turn = err.clamp(-max, max);
            self.yaw_ned_rad = wrap_pi(self.yaw_ned_rad + turn);
            self.yaw_rate = turn / dt;
        } else {
            self.yaw_rate = 0.0;
        }
    }
}

/// Velocity that brings `position` to `target` (proportional, gain 1/s), NED.
pub fn velocity_toward(position: Ned, target: Ned, max_horizontal: f64, max_vertical: f64) -> Ned {
    let mut v = [target[0] - position[0], target[1] - position[1], target[2] - position[2]];
    let vh = v[0].hypot(v[1]);
    if vh > max_horizontal {
        v[0] *= max_horizontal / vh;
        v[1] *= max_horizontal / vh;
    }
    v[2] = v[2].clamp(-max_vertical, max_vertical);
    v
}

#[cfg(test)]
#[allow(clippy::float_cmp)] // exact values by construction
mod tests {
    use super::*;

    #[test]
    fn first_order_response_reaches_target_with_limits() {
        let cfg = SimConfig::default();
        let mut b = Body { position_ned: [0.0, 0.0, -10.0], ..Body::default() };
        // After one time constant (unlimited case) ~63 %; here the accel limit (3 m/s²)
        // binds first: after 0.3 s at most 0.9 m/s.
        for _ in 0..30 {
            b.step(&cfg, 0.01, [2.0, 0.0, 0.0], 0.0);
        }
        assert!(b.velocity_ned[0] <= 0.9 + 1e-9 && b.velocity_ned[0] > 0.5, "{:?}", b.velocity_ned);
        for _ in 0..500 {
            b.step(&cfg, 0.01, [2.0, 0.0, 0.0], 0.0);
        }
        assert!((b.velocity_ned[0] - 2.0).abs() < 1e-3);
        // Speed limit.
        for _ in 0..2000 {
            b.step(&cfg, 0.01, [100.0, 0.0, 0.0], 0.0);
        }
        assert!((b.velocity_ned[0] - cfg.max_speed_horizontal).abs() < 1e-9);
    }

    #[test]
    fn ground_stops_descent_and_is_deterministic() {
        let cfg = SimConfig::default();
        let run = || {
            let mut b = Body { position_ned: [0.0, 0.0, -1.0], ..Body::default() };
            for _ in 0..500 {
                b.step(&cfg, 0.01, [1.0, 0.0, 1.0], 1.0);
            }
            b
        };
        let b = run();
        assert_eq!(b.position_ned[2], 0.0);
        assert!(b.on_ground());
        assert_eq!(b.velocity_ned, [0.0, 0.0, 0.0]);
        assert_eq!(run(), b, "same inputs, same trajectory");
        // Yaw turned at its limited rate and arrived.
        assert!((b.yaw_ned_rad - 1.0).abs() < 1e-9);
    }

    #[test]
    fn bad_inputs_do_nothing() {
        let cfg = SimConfig::default();
        let mut b = Body::default();
        let before = b;
        b.step(&cfg, f64::NAN, [1.0, 0.0, 0.0], 0.0);
        b.step(&cfg, 0.01, [f64::NAN, 0.0, 0.0], 0.0);
        assert_eq!(b, before);
    }
}
