//! Limits every command passes through: no NaN, bounded speed, no descent below the
//! minimum altitude, no outward motion beyond the geofence.

use cinedome_coverage::geometry::Vec3;

use crate::config::LimitsConfig;

/// `velocity` made safe for a vehicle at `position`. Always finite, ‖v‖ ≤ max-speed,
/// |v_z| ≤ max-vertical-speed. A non-finite input gives zero.
pub fn limit_velocity(velocity: Vec3, position: &Vec3, limits: &LimitsConfig) -> Vec3 {
    if !velocity.iter().all(|c| c.is_finite()) {
        return Vec3::zeros();
    }
    let mut v = velocity;
    if position.z.is_finite() && position.z <= limits.min_altitude && v.z < 0.0 {
        v.z = 0.0;
    }
    let offset = position.xy() - nalgebra::Vector2::from(limits.geofence_center);
    let dist = offset.norm();
    if dist.is_finite() && dist >= limits.geofence_radius && dist > 0.0 {
        let outward = offset / dist;
        let along = v.xy().dot(&outward);
        if along > 0.0 {
            v.x -= along * outward.x;
            v.y -= along * outward.y;
        }
    }
    v.z = v.z.clamp(-limits.max_vertical_speed, limits.max_vertical_speed);
    let n = v.norm();
    if n > limits.max_speed {
        v *= limits.max_speed / n;
    }
    if v.iter().all(|c| c.is_finite()) { v } else { Vec3::zeros() }
}

/// Yaw (ENU: radians from +x toward +y) that faces `subject` from `position`;
/// `fallback` when they coincide horizontally or the input is not finite.
pub fn yaw_toward(position: &Vec3, subject: &Vec3, fallback: f64) -> f64 {
    let d = subject - position;
    if d.xy().norm() > 1e-6 && d.iter().all(|c| c.is_finite()) {
        d.y.atan2(d.x)
    } else if fallback.is_finite() {
        fallback
    } else {
        0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn saturates_and_never_returns_nan() {
        let l = LimitsConfig::default();
        let p = Vec3::new(0.0, 0.0, 5.0);
        let v = limit_velocity(Vec3::new(100.0, 0.0, -100.0), &p, &l);
        assert!(v.norm() <= l.max_speed + 1e-12 && v.z.abs() <= l.max_vertical_speed + 1e-12);
        assert_eq!(limit_velocity(Vec3::new(f64::NAN, 0.0, 0.0), &p, &l), Vec3::zeros());
        assert_eq!(limit_velocity(Vec3::new(f64::INFINITY, 0.0, 0.0), &p, &l), Vec3::zeros());
        let low = Vec3::new(0.0, 0.0, 0.5);
        assert!(limit_velocity(Vec3::new(0.0, 0.0, -1.0), &low, &l).z >= 0.0);
        let outside = Vec3::new(l.geofence_radius + 1.0, 0.0, 5.0);
        assert!(limit_velocity(Vec3::new(1.0, 1.0, 0.0), &outside, &l).x <= 0.0);
        assert!(limit_velocity(Vec3::new(-1.0, 0.0, 0.0), &outside, &l).x < 0.0, "may come back");
    }

    #[test]
    fn yaw_faces_the_subject() {
        let y = yaw_toward(&Vec3::new(0.0, -5.0, 3.0), &Vec3::zeros(), 0.0);
        assert!((y - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
        assert!((yaw_toward(&Vec3::zeros(), &Vec3::new(0.0, 0.0, 1.0), 0.7) - 0.7).abs() < 1e-12);
    }
}
