//! Vehicle link configuration: serde + TOML, validated with errors that name the field.
//!
//! The `[vehicle]` section of the agent's config deserializes into [`VehicleConfig`];
//! `configs/vehicle.toml` documents every field with its default.

use crate::address::{Address, AddressError};
use crate::frames::{Enu, Geodetic, WorldAnchor};
use serde::{Deserialize, Serialize};
use std::time::Duration;
use thiserror::Error;

/// What the link does on its own when the caller's commands go stale.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum FailsafeAction {
    /// Switch to the autopilot's hold/loiter mode.
    Hold,
    /// Land where it is.
    Land,
    /// Return to launch.
    Return,
}

/// How this vehicle's positions map into the shared world frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields)]
pub enum WorldConfig {
    /// World ENU origin at this WGS84 point; positions from GLOBAL_POSITION_INT.
    Origin(Geodetic),
    /// World ENU = offset + LOCAL_POSITION_NED (SITL fleets: the vehicle's spawn point).
    OffsetEnu(Enu),
}

impl Default for WorldConfig {
    fn default() -> Self {
        WorldConfig::OffsetEnu([0.0, 0.0, 0.0])
    }
}

impl WorldConfig {
    /// The frame helper for this configuration.
    pub fn anchor(&self) -> WorldAnchor {
        match *self {
            WorldConfig::Origin(g) => WorldAnchor::Geodetic(g),
            WorldConfig::OffsetEnu(o) => WorldAnchor::LocalOffset(o),
        }
    }
}

/// A geofence in world ENU.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(
    rename_all = "kebab-case",
    rename_all_fields = "kebab-case",
    deny_unknown_fields,
    tag = "shape"
)]
pub enum Geofence {
    /// Axis-aligned box.
    Box {
        /// Lower corner, world ENU metres.
        min_enu: Enu,
        /// Upper corner, world ENU metres.
        max_enu: Enu,
    },
    /// Vertical cylinder from the ground to `max-altitude`.
    Cylinder {
        /// Centre (east, north), world metres.
        center_en: [f64; 2],
        /// Radius, metres.
        radius: f64,
        /// Ceiling, world z metres.
        max_altitude: f64,
    },
}

/// Limits that every outgoing setpoint obeys.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", default, deny_unknown_fields)]
pub struct Limits {
    /// Horizontal speed cap, m/s.
    pub max_speed: f64,
    /// Vertical speed cap (up and down), m/s.
    pub max_vertical_speed: f64,
    /// No descent below this world z, metres (while we command velocity).
    pub min_altitude: f64,
    /// Optional geofence; outward velocity is removed near and beyond its boundary.
    pub geofence: Option<Geofence>,
    /// Distance from the fence at which outward velocity starts being removed, metres.
    pub fence_margin: f64,
}

impl Default for Limits {
    fn default() -> Self {
        Limits {
            max_speed: 5.0,
            max_vertical_speed: 2.0,
            min_altitude: 2.0,
            geofence: None,
            fence_margin: 2.0,
        }
    }
}

/// Watchdog on the caller's command stream.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", default, deny_unknown_fields)]
pub struct WatchdogConfig {
    /// No `set_velocity` for this long (s): stream zero velocity.
    pub stale_after: f64,
    /// No `set_velocity` for this long (s): perform `action`.
    pub action_after: f64,
    /// What to do then.
    pub action: FailsafeAction,
}

impl Default for WatchdogConfig {
    fn default() -> Self {
        WatchdogConfig { stale_after: 0.5, action_after: 3.0, action: FailsafeAction::Hold }
    }
}

/// One vehicle link.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", default, deny_unknown_fields)]
pub struct VehicleConfig {
    /// Connection string, e.g. `udpin:0.0.0.0:14540` (see [`crate::address`]).
    pub connection: String,
    /// The vehicle's system id; `None`: lock on to the first autopilot heard.
    pub system_id: Option<u8>,
    /// Our system id.
    pub own_system_id: u8,
    /// Our component id (191 = MAV_COMP_ID_ONBOARD_COMPUTER).
    pub own_component_id: u8,
    /// Our HEARTBEAT period, s.
    pub heartbeat_interval: f64,
    /// Vehicle considered lost after this long without its HEARTBEAT, s.
    pub heartbeat_timeout: f64,
    /// Wait this long for a COMMAND_ACK before resending, s.
    pub command_timeout: f64,
    /// Resends of a COMMAND_LONG before giving up.
    pub command_retries: u8,
    /// Setpoint stream rate, Hz (PX4 needs > 2 Hz).
    pub setpoint_rate_hz: f64,
    /// Stream setpoints this long before asking PX4 for OFFBOARD, s.
    pub offboard_warmup: f64,
    /// Take-off counts as done at this fraction of the target altitude.
    pub takeoff_done_fraction: f64,
    /// Give up a take-off (climb) that has not finished after this long, s.
    pub takeoff_timeout: f64,
    /// World frame anchor.
    pub world: WorldConfig,
    /// Setpoint limits.
    pub limits: Limits,
    /// Command-stream watchdog.
    pub watchdog: WatchdogConfig,
}

impl Default for VehicleConfig {
    fn default() -> Self {
        VehicleConfig {
            connection: "udpin:0.0.0.0:14540".to_owned(),
            system_id: None,
            own_system_id: 245,
            own_component_id: 191,
            heartbeat_interval: 1.0,
            heartbeat_timeout: 3.0,
            command_timeout: 1.0,
            command_retries: 3,
            setpoint_rate_hz: 20.0,
            offboard_warmup: 1.0,
            takeoff_done_fraction: 0.9,
            takeoff_timeout: 30.0,
            world: WorldConfig::default(),
            limits: Limits::default(),
            watchdog: WatchdogConfig::default(),
        }
    }
}

/// A configuration error, naming the field.
#[derive(Debug, Error, PartialEq)]
pub enum ConfigError {
    /// A field's value is out of range.
    #[error("vehicle config: {field} = {value}: {reason}")]
    Invalid {
        /// Dotted kebab-case field path.
        field: &'static str,
        /// The value as written.
        value: String,
        /// What is expected.
        reason: &'static str,
    },
    /// The connection string is wrong.
    #[error("vehicle config: connection: {0}")]
    Connection(#[from] AddressError),
    /// TOML did not parse.
    #[error("vehicle config: {0}")]
    Toml(String),
}

fn positive(field: &'static str, v: f64) -> Result<(), ConfigError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(ConfigError::Invalid {
            field,
            value: v.to_string(),
            reason: "must be a finite number > 0",
        })
    }
}

fn finite(field: &'static str, v: f64) -> Result<(), ConfigError> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(ConfigError::Invalid { field, value: v.to_string(), reason: "must be finite" })
    }
}

impl VehicleConfig {
    /// Parse from TOML text (the body of a `[vehicle]` table) and validate.
    pub fn from_toml(text: &str) -> Result<VehicleConfig, ConfigError> {
        let cfg: VehicleConfig =
            toml::from_str(text).map_err(|e| ConfigError::Toml(e.to_string()))?;
        cfg.validate()?;
        Ok(cfg)
    }

    /// Check every field; the first error names it.
    pub fn validate(&self) -> Result<Address, ConfigError> {
        let address = Address::parse(&self.connection)?;
        positive("heartbeat-interval", self.heartbeat_interval)?;
        positive("heartbeat-timeout", self.heartbeat_timeout)?;
        if self.heartbeat_timeout <= self.heartbeat_interval {
            return Err(ConfigError::Invalid {
                field: "heartbeat-timeout",
                value: self.heartbeat_timeout.to_string(),
                reason: "must be longer than heartbeat-interval",
            });
        }
        positive("command-timeout", self.command_timeout)?;
        positive("setpoint-rate-hz", self.setpoint_rate_hz)?;
        if self.setpoint_rate_hz <= 2.0 || self.setpoint_rate_hz > 200.0 {
            return Err(ConfigError::Invalid {
                field: "setpoint-rate-hz",
                value: self.setpoint_rate_hz.to_string(),
                reason: "must be in (2, 200]: PX4 leaves OFFBOARD below 2 Hz",
            });
        }
        positive("offboard-warmup", self.offboard_warmup)?;
        if !(self.takeoff_done_fraction > 0.0 && self.takeoff_done_fraction <= 1.0) {
            return Err(ConfigError::Invalid {
                field: "takeoff-done-fraction",
                value: self.takeoff_done_fraction.to_string(),
                reason: "must be in (0, 1]",
            });
        }
        positive("takeoff-timeout", self.takeoff_timeout)?;
        match self.world {
            WorldConfig::Origin(g) => {
                if !(g.lat_deg.is_finite() && g.lat_deg.abs() <= 90.0) {
                    return Err(ConfigError::Invalid {
                        field: "world.origin.lat-deg",
                        value: g.lat_deg.to_string(),
                        reason: "must be in [-90, 90]",
                    });
                }
                if !(g.lon_deg.is_finite() && g.lon_deg.abs() <= 180.0) {
                    return Err(ConfigError::Invalid {
                        field: "world.origin.lon-deg",
                        value: g.lon_deg.to_string(),
                        reason: "must be in [-180, 180]",
                    });
                }
                finite("world.origin.alt-m", g.alt_m)?;
            }
            WorldConfig::OffsetEnu(o) => {
                for v in o {
                    finite("world.offset-enu", v)?;
                }
            }
        }
        let l = &self.limits;
        positive("limits.max-speed", l.max_speed)?;
        positive("limits.max-vertical-speed", l.max_vertical_speed)?;
        finite("limits.min-altitude", l.min_altitude)?;
        positive("limits.fence-margin", l.fence_margin)?;
        match l.geofence {
            Some(Geofence::Box { min_enu, max_enu }) => {
                for k in 0..3 {
                    finite("limits.geofence.min-enu", min_enu[k])?;
                    finite("limits.geofence.max-enu", max_enu[k])?;
                    if min_enu[k] >= max_enu[k] {
                        return Err(ConfigError::Invalid {
                            field: "limits.geofence.max-enu",
                            value: format!("{max_enu:?}"),
                            reason: "must be above min-enu on every axis",
                        });
                    }
                }
                if l.min_altitude >= max_enu[2] {
                    return Err(ConfigError::Invalid {
                        field: "limits.min-altitude",
                        value: l.min_altitude.to_string(),
                        reason: "must be below the geofence ceiling",
                    });
                }
            }
            Some(Geofence::Cylinder { center_en, radius, max_altitude }) => {
                finite("limits.geofence.center-en", center_en[0])?;
                finite("limits.geofence.center-en", center_en[1])?;
                positive("limits.geofence.radius", radius)?;
                finite("limits.geofence.max-altitude", max_altitude)?;
                if l.min_altitude >= max_altitude {
                    return Err(ConfigError::Invalid {
                        field: "limits.min-altitude",
                        value: l.min_altitude.to_string(),
                        reason: "must be below the geofence ceiling",
                    });
                }
            }
            None => {}
        }
        let w = &self.watchdog;
        positive("watchdog.stale-after", w.stale_after)?;
        positive("watchdog.action-after", w.action_after)?;
        if w.action_after < w.stale_after {
            return Err(ConfigError::Invalid {
                field: "watchdog.action-after",
                value: w.action_after.to_string(),
                reason: "must not be shorter than watchdog.stale-after",
            });
        }
        Ok(address)
    }

    /// Seconds as a Duration (fields are validated finite and positive).
    pub(crate) fn secs(v: f64) -> Duration {
        Duration::from_secs_f64(v.max(0.0))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid() {
        assert!(VehicleConfig::default().validate().is_ok());
    }

    #[test]
    fn parses_kebab_case_and_names_bad_fields() {
        let cfg = VehicleConfig::from_toml(
            r#"
            connection = "udpin:127.0.0.1:14541"
            system-id = 2
            [world]
            offset-enu = [5.0, 0.0, 0.0]
            [limits]
            max-speed = 3.0
            geofence = { shape = "cylinder", center-en = [0.0, 0.0], radius = 50.0, max-altitude = 40.0 }
            [watchdog]
            action = "land"
            "#,
        );
        let cfg = cfg.expect("valid config");
        assert_eq!(cfg.system_id, Some(2));
        assert_eq!(cfg.watchdog.action, FailsafeAction::Land);
        assert_eq!(cfg.world, WorldConfig::OffsetEnu([5.0, 0.0, 0.0]));

        let err =
            VehicleConfig::from_toml("[limits]\nmax-speed = -1.0\n").expect_err("negative speed");
        assert!(err.to_string().contains("limits.max-speed"), "{err}");
        let err = VehicleConfig::from_toml("conection = \"udpin:0.0.0.0:1\"\n").expect_err("typo");
        assert!(err.to_string().contains("conection"), "{err}");
        let err =
            VehicleConfig::from_toml("connection = \"udp:nowhere\"\n").expect_err("bad address");
        assert!(err.to_string().contains("connection"), "{err}");
        let err = VehicleConfig::from_toml("setpoint-rate-hz = 1.0\n").expect_err("too slow");
        assert!(err.to_string().contains("setpoint-rate-hz"), "{err}");
    }
}
