//! The one place where ENU and NED meet, and where geodetic positions become world ENU.
//!
//! Conventions:
//! - World frame: ENU (x east, y north, z up), metres, shared by the whole swarm.
//! - Autopilot local frame: NED (x north, y east, z down), metres, origin where the
//!   autopilot's EKF started (each vehicle has its own).
//! - Yaw in ENU: angle from +x (east) counter-clockwise toward +y (north).
//!   Yaw in NED (MAVLink): angle from north clockwise toward east. So
//!   `yaw_ned = π/2 − yaw_enu`, both wrapped to (−π, π].
//!
//! Every identifier carries its frame (`velocity_enu`, `position_ned`) so that a mix-up
//! shows in review. Nothing outside this module swaps axes.

use serde::{Deserialize, Serialize};
use std::f64::consts::{PI, TAU};

/// A vector in the world ENU frame (metres or metres per second).
pub type Enu = [f64; 3];
/// A vector in an autopilot's local NED frame.
pub type Ned = [f64; 3];

/// ENU → NED for positions and velocities.
pub fn ned_from_enu(v_enu: Enu) -> Ned {
    [v_enu[1], v_enu[0], -v_enu[2]]
}

/// NED → ENU for positions and velocities.
pub fn enu_from_ned(v_ned: Ned) -> Enu {
    [v_ned[1], v_ned[0], -v_ned[2]]
}

/// Wrap an angle to (−π, π].
pub fn wrap_pi(angle: f64) -> f64 {
    let mut a = (angle + PI).rem_euclid(TAU) - PI;
    if a <= -PI {
        a += TAU;
    }
    a
}

/// ENU yaw (from east, counter-clockwise) → NED yaw (from north, clockwise), radians.
pub fn yaw_ned_from_enu(yaw_enu_rad: f64) -> f64 {
    wrap_pi(PI / 2.0 - yaw_enu_rad)
}

/// NED yaw → ENU yaw, radians (the map is its own inverse).
pub fn yaw_enu_from_ned(yaw_ned_rad: f64) -> f64 {
    wrap_pi(PI / 2.0 - yaw_ned_rad)
}

/// A WGS84 position: degrees, degrees, metres above mean sea level.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields)]
pub struct Geodetic {
    /// Latitude, degrees north.
    pub lat_deg: f64,
    /// Longitude, degrees east.
    pub lon_deg: f64,
    /// Altitude, metres (AMSL, as GLOBAL_POSITION_INT.alt; the ellipsoid/geoid difference
    /// cancels out because origin and vehicle use the same reference).
    pub alt_m: f64,
}

impl Geodetic {
    /// Position of `self` in the ENU frame whose origin is `origin` (WGS84, via `map_3d`).
    pub fn enu_relative_to(&self, origin: &Geodetic) -> Enu {
        let (e, n, u) = map_3d::geodetic2enu(
            self.lat_deg.to_radians(),
            self.lon_deg.to_radians(),
            self.alt_m,
            origin.lat_deg.to_radians(),
            origin.lon_deg.to_radians(),
            origin.alt_m,
            map_3d::Ellipsoid::WGS84,
        );
        [e, n, u]
    }

    /// The geodetic position at `p_enu` in the ENU frame rooted at `self`.
    pub fn offset_by_enu(&self, p_enu: Enu) -> Geodetic {
        let (lat, lon, alt) = map_3d::enu2geodetic(
            p_enu[0],
            p_enu[1],
            p_enu[2],
            self.lat_deg.to_radians(),
            self.lon_deg.to_radians(),
            self.alt_m,
            map_3d::Ellipsoid::WGS84,
        );
        Geodetic { lat_deg: lat.to_degrees(), lon_deg: lon.to_degrees(), alt_m: alt }
    }

    /// From GLOBAL_POSITION_INT's integer fields (degE7, degE7, mm).
    pub fn from_mavlink(lat_e7: i32, lon_e7: i32, alt_mm: i32) -> Geodetic {
        Geodetic {
            lat_deg: f64::from(lat_e7) * 1e-7,
            lon_deg: f64::from(lon_e7) * 1e-7,
            alt_m: f64::from(alt_mm) * 1e-3,
        }
    }
}

/// How one vehicle's positions are brought into the shared world ENU frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum WorldAnchor {
    /// World origin is a geodetic point: world ENU comes from GLOBAL_POSITION_INT.
    Geodetic(Geodetic),
    /// World ENU = this offset + the autopilot's LOCAL_POSITION_NED (turned into ENU).
    /// For SITL fleets whose vehicles all start their local frames at their own spawn point.
    LocalOffset(Enu),
}

impl WorldAnchor {
    /// World position from a local NED position (only meaningful for `LocalOffset`).
    pub fn world_from_local(&self, position_ned: Ned) -> Option<Enu> {
        match self {
            WorldAnchor::LocalOffset(offset_enu) => {
                let p = enu_from_ned(position_ned);
                Some([p[0] + offset_enu[0], p[1] + offset_enu[1], p[2] + offset_enu[2]])
            }
            WorldAnchor::Geodetic(_) => None,
        }
    }

    /// World position from a geodetic fix (only meaningful for `Geodetic`).
    pub fn world_from_geodetic(&self, fix: &Geodetic) -> Option<Enu> {
        match self {
            WorldAnchor::Geodetic(origin) => Some(fix.enu_relative_to(origin)),
            WorldAnchor::LocalOffset(_) => None,
        }
    }
}

#[cfg(test)]
#[allow(clippy::float_cmp)] // exact values by construction
mod tests {
    use super::*;

    fn close(a: f64, b: f64, tol: f64) -> bool {
        (a - b).abs() <= tol
    }

    #[test]
    fn enu_ned_round_trip_and_axes() {
        let v_enu = [1.0, 2.0, 3.0];
        let v_ned = ned_from_enu(v_enu);
        assert_eq!(v_ned, [2.0, 1.0, -3.0]);
        assert_eq!(enu_from_ned(v_ned), v_enu);
    }

    #[test]
    fn yaw_conversions() {
        // Facing east: ENU 0, NED π/2. Facing north: ENU π/2, NED 0.
        assert!(close(yaw_ned_from_enu(0.0), PI / 2.0, 1e-12));
        assert!(close(yaw_ned_from_enu(PI / 2.0), 0.0, 1e-12));
        // Facing west: ENU π, NED −π/2.
        assert!(close(yaw_ned_from_enu(PI), -PI / 2.0, 1e-12));
        // Facing south: ENU −π/2, NED π.
        assert!(close(yaw_ned_from_enu(-PI / 2.0), PI, 1e-12));
        for k in -20..20 {
            let y = f64::from(k) * 0.37;
            assert!(close(wrap_pi(yaw_enu_from_ned(yaw_ned_from_enu(y)) - y), 0.0, 1e-9));
        }
    }

    #[test]
    fn geodetic_enu_round_trip_and_scale() {
        let origin = Geodetic { lat_deg: 47.397742, lon_deg: 8.545594, alt_m: 488.0 };
        // 0.001° of latitude is ~111 m north.
        let north = Geodetic { lat_deg: origin.lat_deg + 0.001, ..origin };
        let p = north.enu_relative_to(&origin);
        assert!(close(p[0], 0.0, 0.01), "{p:?}");
        assert!(close(p[1], 111.2, 0.5), "{p:?}");
        let back = origin.offset_by_enu([10.0, -20.0, 5.0]).enu_relative_to(&origin);
        assert!(
            close(back[0], 10.0, 1e-3) && close(back[1], -20.0, 1e-3) && close(back[2], 5.0, 1e-3)
        );
    }

    #[test]
    fn local_offset_anchor() {
        let a = WorldAnchor::LocalOffset([5.0, 0.0, 0.0]);
        // 2 m north, 1 m east, 3 m up in NED.
        assert_eq!(a.world_from_local([2.0, 1.0, -3.0]), Some([6.0, 2.0, 3.0]));
        assert_eq!(
            a.world_from_geodetic(&Geodetic { lat_deg: 0.0, lon_deg: 0.0, alt_m: 0.0 }),
            None
        );
    }
}
