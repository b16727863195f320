//! Saturation of the command of eq 17 at the speed limit.
//!
//! * `priority` is the coverage crate's [`laws::compose`]: the subject feed-forward u_o
//!   first, then the normal term u_n (following the subject and staying on the dome come
//!   first), and the coverage term u_t gets whatever speed is left — the largest
//!   s ∈ [0, 1] with ‖u_o + u_n + s·u_t‖ ≤ v_max. Directions are unchanged below the limit.
//! * `uniform` scales the whole sum u_t + u_n + u_o down to the limit. Far from a CVT the
//!   large coverage term then also shrinks u_o and u_n, so the swarm lags the moving dome
//!   and leaves its surface exactly when it moves fastest (kept for comparison).

use cinedome_coverage::geometry::Vec3;
#[cfg(test)]
use cinedome_coverage::laws;
use serde::{Deserialize, Serialize};

/// How a command above the speed limit is brought back to it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Saturation {
    /// Scale the whole command.
    #[default]
    Uniform,
    /// Keep u_o + u_n, scale only u_t (`laws::compose`).
    Priority,
}

/// The whole sum scaled to `max_speed` if faster.
pub fn uniform(sum: Vec3, max_speed: f64) -> Vec3 {
    crate::dynamics::clamp_norm(sum, max_speed)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn priority(fixed: Vec3, tangential: Vec3, max_speed: f64) -> Vec3 {
        laws::compose(tangential, fixed, Vec3::zeros(), max_speed)
    }

    #[test]
    fn below_the_limit_nothing_changes() {
        let a = Vec3::new(1.0, 0.0, 0.0);
        let b = Vec3::new(0.0, 2.0, 0.0);
        assert_eq!(priority(a, b, 8.0), a + b);
        assert_eq!(uniform(a + b, 8.0), a + b);
    }

    #[test]
    fn the_feedforward_is_kept_and_the_coverage_term_shrinks() {
        let a = Vec3::new(3.0, 0.0, 0.0);
        let b = Vec3::new(0.0, 20.0, 0.0);
        let u = priority(a, b, 5.0);
        assert!((u.norm() - 5.0).abs() < 1e-12);
        assert!((u.x - 3.0).abs() < 1e-12 && (u.y - 4.0).abs() < 1e-12);
        // the fixed part alone over the limit is scaled
        let u = priority(Vec3::new(10.0, 0.0, 0.0), b, 5.0);
        assert!((u - Vec3::new(5.0, 0.0, 0.0)).norm() < 1e-12);
        // uniform scaling shrinks the feed-forward too
        assert!(uniform(a + b, 5.0).x < 1.0);
    }

    proptest! {
        #[test]
        fn never_faster_than_the_limit(
            a in proptest::array::uniform3(-20.0f64..20.0),
            b in proptest::array::uniform3(-50.0f64..50.0),
            v in 0.1f64..10.0,
        ) {
            let (a, b) = (Vec3::from(a), Vec3::from(b));
            let u = priority(a, b, v);
            prop_assert!(u.iter().all(|c| c.is_finite()));
            prop_assert!(u.norm() <= v * (1.0 + 1e-12));
            if a.norm() < v {
                // what is removed is only a part of the tangential term
                let rest = u - a;
                prop_assert!(rest.cross(&b).norm() <= 1e-9 * (1.0 + b.norm() * rest.norm()));
                prop_assert!(rest.dot(&b) >= -1e-12);
            }
        }
    }
}
