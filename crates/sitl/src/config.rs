//! Parameters of one simulated vehicle, named after the PX4 parameters they mimic.

use cinedome_mav::frames::{Enu, Geodetic};
use serde::{Deserialize, Serialize};
use thiserror::Error;

/// What PX4 does when the offboard setpoint stream stops (COM_OBL_RC_ACT without RC).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum OffboardLossAction {
    /// AUTO.LOITER.
    Hold,
    /// AUTO.LAND.
    Land,
    /// AUTO.RTL.
    Return,
}

/// One simulated multicopter.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", default, deny_unknown_fields)]
pub struct SimConfig {
    /// MAVLink system id (1..=254).
    pub system_id: u8,
    /// WGS84 position of this vehicle's spawn point (its local NED origin and home).
    pub home: Geodetic,
    /// Velocity response time constant, s.
    pub tau: f64,
    /// Horizontal acceleration limit, m/s² (MPC_ACC_HOR).
    pub max_accel_horizontal: f64,
    /// Vertical acceleration limit, m/s² (MPC_ACC_UP_MAX).
    pub max_accel_vertical: f64,
    /// Horizontal speed limit, m/s (MPC_XY_VEL_MAX).
    pub max_speed_horizontal: f64,
    /// Climb speed limit, m/s (MPC_Z_VEL_MAX_UP).
    pub max_speed_up: f64,
    /// Descent speed limit, m/s (MPC_Z_VEL_MAX_DN).
    pub max_speed_down: f64,
    /// Take-off climb speed, m/s (MPC_TKO_SPEED).
    pub takeoff_speed: f64,
    /// Landing descent speed, m/s (MPC_LAND_SPEED).
    pub land_speed: f64,
    /// Take-off altitude when NAV_TAKEOFF gives none, m (MIS_TAKEOFF_ALT).
    pub default_takeoff_altitude: f64,
    /// RTL return altitude above home, m (RTL_RETURN_ALT).
    pub rtl_altitude: f64,
    /// Offboard-loss timeout, s (COM_OF_LOSS_T).
    pub offboard_loss_timeout: f64,
    /// Offboard-loss action.
    pub offboard_loss_action: OffboardLossAction,
    /// Disarm this long after landing, s (COM_DISARM_LAND).
    pub disarm_after_land: f64,
    /// Disarm if armed on the ground without taking off for this long, s (COM_DISARM_PRFLT).
    pub disarm_preflight: f64,
    /// Yaw rate limit, rad/s (MPC_YAWRAUTO_MAX).
    pub max_yaw_rate: f64,
    /// Telemetry rates, Hz.
    pub rates: Rates,
}

/// Telemetry stream rates, Hz (PX4's "onboard" MAVLink mode rates by default).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", default, deny_unknown_fields)]
pub struct Rates {
    /// HEARTBEAT.
    pub heartbeat: f64,
    /// LOCAL_POSITION_NED.
    pub local_position: f64,
    /// ATTITUDE.
    pub attitude: f64,
    /// GLOBAL_POSITION_INT.
    pub global_position: f64,
    /// SYS_STATUS and BATTERY_STATUS.
    pub battery: f64,
}

impl Default for Rates {
    fn default() -> Self {
        Rates {
            heartbeat: 1.0,
            local_position: 30.0,
            attitude: 50.0,
            global_position: 10.0,
            battery: 2.0,
        }
    }
}

impl Default for SimConfig {
    fn default() -> Self {
        SimConfig {
            system_id: 1,
            // PX4 SITL's default home (Zurich, Irchel park).
            home: Geodetic { lat_deg: 47.397742, lon_deg: 8.545594, alt_m: 488.0 },
            tau: 0.3,
            max_accel_horizontal: 3.0,
            max_accel_vertical: 4.0,
            max_speed_horizontal: 12.0,
            max_speed_up: 3.0,
            max_speed_down: 1.5,
            takeoff_speed: 1.5,
            land_speed: 0.7,
            default_takeoff_altitude: 2.5,
            rtl_altitude: 30.0,
            offboard_loss_timeout: 0.5,
            offboard_loss_action: OffboardLossAction::Hold,
            disarm_after_land: 2.0,
            disarm_preflight: 10.0,
            max_yaw_rate: 2.0,
            rates: Rates::default(),
        }
    }
}

/// A parameter out of range.
#[derive(Debug, Error, PartialEq)]
#[error("sim vehicle config: {field} = {value}: {reason}")]
pub struct SimConfigError {
    /// Kebab-case field name.
    pub field: &'static str,
    /// The value.
    pub value: String,
    /// What is expected.
    pub reason: &'static str,
}

impl SimConfig {
    /// Check every field.
    pub fn validate(&self) -> Result<(), SimConfigError> {
        if self.system_id == 0 || self.system_id == 255 {
            return Err(SimConfigError {
                field: "system-id",
                value: self.system_id.to_string(),
                reason: "must be in 1..=254",
            });
        }
        let positive = [
            ("tau", self.tau),
            ("max-accel-horizontal", self.max_accel_horizontal),
            ("max-accel-vertical", self.max_accel_vertical),
            ("max-speed-horizontal", self.max_speed_horizontal),
            ("max-speed-up", self.max_speed_up),
            ("max-speed-down", self.max_speed_down),
            ("takeoff-speed", self.takeoff_speed),
            ("land-speed", self.land_speed),
            ("default-takeoff-altitude", self.default_takeoff_altitude),
            ("rtl-altitude", self.rtl_altitude),
            ("offboard-loss-timeout", self.offboard_loss_timeout),
            ("disarm-after-land", self.disarm_after_land),
            ("disarm-preflight", self.disarm_preflight),
            ("max-yaw-rate", self.max_yaw_rate),
            ("rates.heartbeat", self.rates.heartbeat),
            ("rates.local-position", self.rates.local_position),
            ("rates.attitude", self.rates.attitude),
            ("rates.global-position", self.rates.global_position),
            ("rates.battery", self.rates.battery),
        ];
        for (field, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(SimConfigError {
                    field,
                    value: v.to_string(),
                    reason: "must be a finite number > 0",
                });
            }
        }
        let h = self.home;
        let valid = h.lat_deg.is_finite()
            && h.lat_deg.abs() <= 90.0
            && h.lon_deg.is_finite()
            && h.lon_deg.abs() <= 180.0
            && h.alt_m.is_finite();
        if !valid {
            return Err(SimConfigError {
                field: "home",
                value: format!("{h:?}"),
                reason: "must be a valid WGS84 position",
            });
        }
        Ok(())
    }

    /// The config of vehicle `index` (0-based) of a fleet laid out along east at
    /// `spacing` metres from `fleet_home`, with system id `index + 1`.
    pub fn fleet_member(
        template: &SimConfig,
        fleet_home: Geodetic,
        index: u8,
        spacing: f64,
    ) -> SimConfig {
        let offset: Enu = [f64::from(index) * spacing, 0.0, 0.0];
        SimConfig {
            system_id: index.saturating_add(1),
            home: fleet_home.offset_by_enu(offset),
            ..template.clone()
        }
    }
}
