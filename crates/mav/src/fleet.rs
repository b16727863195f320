//! A multi-vehicle layout: one [`VehicleConfig`] per vehicle, as in `configs/sitl/*.toml`
//! (`[[vehicle]]` tables). Validated as a whole: distinct system ids and endpoints.

use crate::config::{ConfigError, VehicleConfig};
use serde::{Deserialize, Serialize};
use std::collections::HashSet;

/// A fleet layout file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields)]
pub struct FleetLayout {
    /// Free text: what this layout is for.
    #[serde(default)]
    pub description: String,
    /// One entry per vehicle, in instance order.
    #[serde(rename = "vehicle")]
    pub vehicles: Vec<VehicleConfig>,
}

impl FleetLayout {
    /// Parse and validate a layout file's text.
    pub fn from_toml(text: &str) -> Result<FleetLayout, ConfigError> {
        let layout: FleetLayout =
            toml::from_str(text).map_err(|e| ConfigError::Toml(e.to_string()))?;
        layout.validate()?;
        Ok(layout)
    }

    /// Every vehicle valid; system ids and connection strings distinct.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let mut ids = HashSet::new();
        let mut endpoints = HashSet::new();
        for v in &self.vehicles {
            v.validate()?;
            if let Some(id) = v.system_id
                && !ids.insert(id)
            {
                return Err(ConfigError::Invalid {
                    field: "vehicle.system-id",
                    value: id.to_string(),
                    reason: "used by two vehicles",
                });
            }
            if !endpoints.insert(v.connection.clone()) {
                return Err(ConfigError::Invalid {
                    field: "vehicle.connection",
                    value: v.connection.clone(),
                    reason: "used by two vehicles",
                });
            }
        }
        if self.vehicles.is_empty() {
            return Err(ConfigError::Invalid {
                field: "vehicle",
                value: "[]".into(),
                reason: "needs at least one vehicle",
            });
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn duplicate_ports_are_refused() {
        let text = "[[vehicle]]\nconnection = \"udpin:127.0.0.1:14540\"\n[[vehicle]]\nconnection = \"udpin:127.0.0.1:14540\"\n";
        let err = FleetLayout::from_toml(text).expect_err("same port twice");
        assert!(err.to_string().contains("vehicle.connection"), "{err}");
    }
}
