//! The last gate before a setpoint leaves: nothing NaN, too fast, too low or outside the
//! fence ever reaches the autopilot.
//!
//! Near a boundary (minimum altitude, geofence faces, ceiling) the velocity component that
//! points out of the allowed region is limited to `k · d`, where `d` is the distance to the
//! boundary (negative outside) and `k = max-speed / fence-margin`: the vehicle slows to a
//! stop at the boundary and is pushed back in if it is outside. Speeds are clamped last.

use crate::config::{Geofence, Limits};
use crate::frames::Enu;

/// What the filter did to one setpoint.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct FilterReport {
    /// A NaN/inf velocity was replaced by zero.
    pub rejected_non_finite: bool,
    /// A NaN/inf yaw was replaced by the fallback.
    pub yaw_replaced: bool,
    /// A speed was clamped.
    pub speed_clamped: bool,
    /// The minimum altitude limited the vertical velocity.
    pub altitude_limited: bool,
    /// The geofence limited the velocity.
    pub fence_limited: bool,
    /// No position was known, so the velocity was zeroed.
    pub no_position: bool,
}

/// A setpoint that passed the filter: finite and within limits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SafeSetpoint {
    /// World ENU velocity, m/s.
    pub velocity_enu: Enu,
    /// Absolute yaw, ENU convention, radians.
    pub yaw_enu_rad: f64,
}

fn dot(a: Enu, b: Enu) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// Limit the component of `v` along the outward unit normal `n` to `k·d` when `d < margin`.
fn limit_outward(v: &mut Enu, n: Enu, d: f64, margin: f64, k: f64) -> bool {
    if d >= margin {
        return false;
    }
    let allowed = k * d;
    let vn = dot(*v, n);
    if vn > allowed {
        for i in 0..3 {
            v[i] -= (vn - allowed) * n[i];
        }
        true
    } else {
        false
    }
}

/// Filter one setpoint against `limits`, given the current world position if known and a
/// yaw to use if the requested one is not finite.
pub fn filter(
    velocity_enu: Enu,
    yaw_enu_rad: f64,
    position_enu: Option<Enu>,
    yaw_fallback_enu_rad: f64,
    limits: &Limits,
) -> (SafeSetpoint, FilterReport) {
    let mut report = FilterReport::default();
    let mut v = velocity_enu;
    if v.iter().any(|c| !c.is_finite()) {
        v = [0.0; 3];
        report.rejected_non_finite = true;
    }
    let yaw = if yaw_enu_rad.is_finite() {
        yaw_enu_rad
    } else {
        report.yaw_replaced = true;
        if yaw_fallback_enu_rad.is_finite() { yaw_fallback_enu_rad } else { 0.0 }
    };
    match position_enu {
        Some(p) if p.iter().all(|c| c.is_finite()) => {
            let margin = limits.fence_margin;
            let k = limits.max_speed.max(limits.max_vertical_speed) / margin;
            // Minimum altitude: the outward normal is straight down.
            if limit_outward(&mut v, [0.0, 0.0, -1.0], p[2] - limits.min_altitude, margin, k) {
                report.altitude_limited = true;
            }
            match limits.geofence {
                Some(Geofence::Box { min_enu, max_enu }) => {
                    for axis in 0..3 {
                        let mut n = [0.0; 3];
                        n[axis] = 1.0;
                        if limit_outward(&mut v, n, max_enu[axis] - p[axis], margin, k) {
                            report.fence_limited = true;
                        }
                        n[axis] = -1.0;
                        if limit_outward(&mut v, n, p[axis] - min_enu[axis], margin, k) {
                            report.fence_limited = true;
                        }
                    }
                }
                Some(Geofence::Cylinder { center_en, radius, max_altitude }) => {
                    let dx = p[0] - center_en[0];
                    let dy = p[1] - center_en[1];
                    let r = dx.hypot(dy);
                    if r > 1e-9
                        && limit_outward(&mut v, [dx / r, dy / r, 0.0], radius - r, margin, k)
                    {
                        report.fence_limited = true;
                    }
                    if limit_outward(&mut v, [0.0, 0.0, 1.0], max_altitude - p[2], margin, k) {
                        report.fence_limited = true;
                    }
                }
                None => {}
            }
        }
        _ => {
            if v.iter().any(|c| c.abs() > 0.0) {
                report.no_position = true;
            }
            v = [0.0; 3];
        }
    }
    let horizontal = v[0].hypot(v[1]);
    if horizontal > limits.max_speed {
        let s = limits.max_speed / horizontal;
        v[0] *= s;
        v[1] *= s;
        report.speed_clamped = true;
    }
    if v[2].abs() > limits.max_vertical_speed {
        v[2] = v[2].signum() * limits.max_vertical_speed;
        report.speed_clamped = true;
    }
    (SafeSetpoint { velocity_enu: v, yaw_enu_rad: yaw }, report)
}

#[cfg(test)]
#[allow(clippy::float_cmp)] // exact values by construction
mod tests {
    use super::*;

    fn limits() -> Limits {
        Limits {
            max_speed: 4.0,
            max_vertical_speed: 2.0,
            min_altitude: 2.0,
            geofence: Some(Geofence::Box {
                min_enu: [-10.0, -10.0, 0.0],
                max_enu: [10.0, 10.0, 20.0],
            }),
            fence_margin: 2.0,
        }
    }

    #[test]
    fn nan_becomes_zero_and_is_reported() {
        let (s, r) =
            filter([f64::NAN, 1.0, 0.0], f64::INFINITY, Some([0.0, 0.0, 5.0]), 0.3, &limits());
        assert_eq!(s.velocity_enu, [0.0; 3]);
        assert!((s.yaw_enu_rad - 0.3).abs() < 1e-12);
        assert!(r.rejected_non_finite && r.yaw_replaced);
    }

    #[test]
    fn speeds_are_clamped() {
        let (s, r) = filter([30.0, 40.0, -9.0], 0.0, Some([0.0, 0.0, 10.0]), 0.0, &limits());
        let h = s.velocity_enu[0].hypot(s.velocity_enu[1]);
        assert!((h - 4.0).abs() < 1e-9);
        assert!((s.velocity_enu[0] / s.velocity_enu[1] - 0.75).abs() < 1e-9, "direction kept");
        assert!((s.velocity_enu[2] + 2.0).abs() < 1e-9);
        assert!(r.speed_clamped);
    }

    #[test]
    fn no_descent_below_min_altitude() {
        let (s, r) = filter([0.0, 0.0, -2.0], 0.0, Some([0.0, 0.0, 2.0]), 0.0, &limits());
        assert!(s.velocity_enu[2] >= 0.0, "{s:?}");
        assert!(r.altitude_limited);
        // Below the floor: pushed up.
        let (s, _) = filter([0.0, 0.0, 0.0], 0.0, Some([0.0, 0.0, 1.0]), 0.0, &limits());
        assert!(s.velocity_enu[2] > 0.0);
        // Far above: untouched.
        let (s, r) = filter([0.0, 0.0, -1.0], 0.0, Some([0.0, 0.0, 10.0]), 0.0, &limits());
        assert_eq!(s.velocity_enu, [0.0, 0.0, -1.0]);
        assert_eq!(r, FilterReport::default());
    }

    #[test]
    fn fence_stops_outward_motion_but_allows_inward() {
        // At the east face, flying east: stopped; flying west: allowed.
        let (s, r) = filter([3.0, 1.0, 0.0], 0.0, Some([10.0, 0.0, 10.0]), 0.0, &limits());
        assert!(s.velocity_enu[0] <= 1e-12 && (s.velocity_enu[1] - 1.0).abs() < 1e-12);
        assert!(r.fence_limited);
        let (s, _) = filter([-3.0, 0.0, 0.0], 0.0, Some([10.0, 0.0, 10.0]), 0.0, &limits());
        assert!((s.velocity_enu[0] + 3.0).abs() < 1e-12);
        // Outside the fence: pushed back in even with a zero command.
        let (s, _) = filter([0.0; 3], 0.0, Some([12.0, 0.0, 10.0]), 0.0, &limits());
        assert!(s.velocity_enu[0] < 0.0);
    }

    #[test]
    fn cylinder_fence() {
        let mut l = limits();
        l.geofence =
            Some(Geofence::Cylinder { center_en: [0.0, 0.0], radius: 10.0, max_altitude: 15.0 });
        let (s, r) = filter([0.0, 4.0, 2.0], 0.0, Some([0.0, 10.0, 15.0]), 0.0, &l);
        assert!(s.velocity_enu[1] <= 1e-12 && s.velocity_enu[2] <= 1e-12, "{s:?}");
        assert!(r.fence_limited);
    }

    #[test]
    fn unknown_position_means_zero_velocity() {
        let (s, r) = filter([1.0, 0.0, 0.0], 0.0, None, 0.0, &limits());
        assert_eq!(s.velocity_enu, [0.0; 3]);
        assert!(r.no_position);
    }
}
