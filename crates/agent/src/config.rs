//! The agent's TOML configuration (`configs/agent.toml`), validated on load.
//!
//! Every field has a default; unknown fields are refused; [`AgentConfig::validate`] names
//! the offending field (`limits.max-speed must be positive and finite, got -1`).

use std::path::Path;

use serde::{Deserialize, Serialize};
use thiserror::Error;

/// Why a configuration was refused.
#[derive(Debug, Error)]
pub enum ConfigError {
    #[error("cannot read {path}: {source}")]
    Read { path: String, source: std::io::Error },
    #[error("{path}: {message}")]
    Parse { path: String, message: String },
    #[error("{field} {reason}")]
    Invalid { field: &'static str, reason: String },
}

/// Everything an agent needs besides its id.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", default, deny_unknown_fields)]
pub struct AgentConfig {
    /// Swarm name: the `<swarm>` chunk of every key.
    pub swarm: String,
    /// Control law: lloyd, tvd-d0, tvd-d1, tvd-d1-tangent.
    pub law: AgentLaw,
    /// Control rate (Hz): ticks and state publications per second.
    pub rate_hz: f64,
    /// Start coverage without waiting for the operator's `start` (SITL, demo, tests).
    pub auto_start: bool,
    pub gains: GainsConfig,
    pub dome: DomeConfig,
    pub limits: LimitsConfig,
    pub timeouts: TimeoutsConfig,
    pub exchange: ExchangeConfig,
    pub separation: SeparationConfig,
    pub quadrature: QuadratureSettings,
    pub zenoh: ZenohConfig,
}

/// The laws one agent can run with 1-hop information (TVD-Dn, n ≥ 2, and TVD-C need more).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum AgentLaw {
    /// Continuous Lloyd: u = κ(c − p).
    Lloyd,
    /// TVD-D0: κ(c − p) + ∂c/∂t.
    TvdD0,
    /// TVD-D1 as printed (eq 27): may push agents off the dome far from a CVT.
    TvdD1,
    /// TVD-D1 with the Jacobian correction projected on the tangent plane.
    TvdD1Tangent,
}

impl AgentLaw {
    /// The name used in configs and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            AgentLaw::Lloyd => "lloyd",
            AgentLaw::TvdD0 => "tvd-d0",
            AgentLaw::TvdD1 => "tvd-d1",
            AgentLaw::TvdD1Tangent => "tvd-d1-tangent",
        }
    }
}

impl std::fmt::Display for AgentLaw {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for AgentLaw {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        [AgentLaw::Lloyd, AgentLaw::TvdD0, AgentLaw::TvdD1, AgentLaw::TvdD1Tangent]
            .into_iter()
            .find(|l| l.name() == s)
            .ok_or_else(|| {
                format!("unknown law {s:?}: expected lloyd, tvd-d0, tvd-d1 or tvd-d1-tangent")
            })
    }
}

/// Quadrature over the own cell (see `cinedome_coverage::quadrature`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", default, deny_unknown_fields)]
pub struct QuadratureSettings {
    /// Relative tolerance of the adaptive quadrature.
    pub rel_tol: f64,
    /// Maximum refinement depth (≤ 20).
    pub max_depth: u32,
}

impl Default for QuadratureSettings {
    fn default() -> Self {
        QuadratureSettings { rel_tol: 1e-6, max_depth: 6 }
    }
}

/// κ and κ_n.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", default, deny_unknown_fields)]
pub struct GainsConfig {
    /// κ: tangential tracking gain (1/s).
    pub kappa: f64,
    /// κ_n: normal gain of eq 18 (1/s).
    pub kappa_n: f64,
}

/// The dome used until the first target message, and the agent's own radius.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", default, deny_unknown_fields)]
pub struct DomeConfig {
    /// Dome centre (world ENU, m) before any target is received.
    pub center: [f64; 3],
    /// Dome radius r (m) unless the target message carries one.
    pub radius: f64,
    /// r_i = r + radius-offset: this agent's distance from the subject (m).
    pub radius_offset: f64,
}

/// Limits applied to every command, whatever the law says.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", default, deny_unknown_fields)]
pub struct LimitsConfig {
    /// Norm of the commanded velocity (m/s).
    pub max_speed: f64,
    /// |v_z| (m/s).
    pub max_vertical_speed: f64,
    /// No descending command below this altitude (world z, m).
    pub min_altitude: f64,
    /// Horizontal geofence: no outward command beyond this distance from its centre (m).
    pub geofence_radius: f64,
    /// Geofence centre (world x, y).
    pub geofence_center: [f64; 2],
}

/// What to do once the target has been lost for `target-hold` seconds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum LostTargetAction {
    Hold,
    Land,
    Return,
}

/// Timeouts (seconds on the shared clock).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", default, deny_unknown_fields)]
pub struct TimeoutsConfig {
    /// A neighbour silent for longer is dropped from the cell.
    pub neighbour: f64,
    /// A target older than this is lost: the agent holds.
    pub target: f64,
    /// Holding time after the target is lost before `target-lost-action`.
    pub target_hold: f64,
    pub target_lost_action: LostTargetAction,
    /// Hold until a first target arrives (instead of using `dome.center`).
    pub require_target: bool,
    /// Own position older than this: hold (zero velocity).
    pub position: f64,
}

/// Neighbour exchange over the dome bins.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", default, deny_unknown_fields)]
pub struct ExchangeConfig {
    /// Extra angle (rad) added to the subscription cap beyond twice the cell's security angle.
    pub cap_margin: f64,
    /// The cap is re-planned when the needed cap exceeds the subscribed one, or is smaller
    /// than subscribed / `shrink-ratio` (hysteresis against resubscribing every tick).
    pub shrink_ratio: f64,
}

/// Minimum separation between drones (`crate::separation`): a repulsion from every other
/// drone within `influence-distance`, and no approach inside `min-distance`. Applies to the
/// agent's own commands (mode `active`); the hard limits (`limits.*`) still come last.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", default, deny_unknown_fields)]
pub struct SeparationConfig {
    /// Off: the coverage command goes to the limits unchanged (for paper reproductions).
    pub enabled: bool,
    /// Hard radius (m): never close in on another drone nearer than this; move away from it.
    pub min_distance: f64,
    /// Repulsion starts at this distance (m); must exceed `min-distance`.
    pub influence_distance: f64,
    /// Speed (m/s) of the repulsive push at `min-distance` (never above `limits.max-speed`).
    pub repulsion_speed: f64,
    /// Seconds a dropped neighbour's last known position is still avoided (0: not at all).
    pub ghost_hold: f64,
}

/// Zenoh session settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", default, deny_unknown_fields)]
pub struct ZenohConfig {
    /// `peer` (default), `client` or `router`.
    pub mode: String,
    /// Endpoints to listen on, e.g. `tcp/127.0.0.1:7447`.
    pub listen: Vec<String>,
    /// Endpoints to connect to.
    pub connect: Vec<String>,
    /// Multicast scouting: off in every local config; fleets on their own radio net may enable it.
    pub multicast_scouting: bool,
    /// Transport lease (ms): how fast a dead peer (and its liveliness token) is noticed.
    pub lease_ms: u64,
}

impl Default for AgentConfig {
    fn default() -> Self {
        AgentConfig {
            swarm: "default".into(),
            law: AgentLaw::TvdD1Tangent,
            rate_hz: 20.0,
            auto_start: false,
            gains: GainsConfig::default(),
            dome: DomeConfig::default(),
            limits: LimitsConfig::default(),
            timeouts: TimeoutsConfig::default(),
            exchange: ExchangeConfig::default(),
            separation: SeparationConfig::default(),
            quadrature: QuadratureSettings::default(),
            zenoh: ZenohConfig::default(),
        }
    }
}

impl Default for GainsConfig {
    fn default() -> Self {
        GainsConfig { kappa: 1.0, kappa_n: 1.0 }
    }
}

impl Default for DomeConfig {
    fn default() -> Self {
        DomeConfig { center: [0.0; 3], radius: 8.0, radius_offset: 0.0 }
    }
}

impl Default for LimitsConfig {
    fn default() -> Self {
        LimitsConfig {
            max_speed: 3.0,
            max_vertical_speed: 2.0,
            min_altitude: 1.0,
            geofence_radius: 200.0,
            geofence_center: [0.0; 2],
        }
    }
}

impl Default for TimeoutsConfig {
    fn default() -> Self {
        TimeoutsConfig {
            neighbour: 1.0,
            target: 2.0,
            target_hold: 5.0,
            target_lost_action: LostTargetAction::Land,
            require_target: false,
            position: 0.5,
        }
    }
}

impl Default for ExchangeConfig {
    fn default() -> Self {
        ExchangeConfig { cap_margin: 0.05, shrink_ratio: 1.3 }
    }
}

impl Default for SeparationConfig {
    fn default() -> Self {
        SeparationConfig {
            enabled: true,
            min_distance: 1.5,
            influence_distance: 3.0,
            repulsion_speed: 2.0,
            ghost_hold: 10.0,
        }
    }
}

impl Default for ZenohConfig {
    fn default() -> Self {
        ZenohConfig {
            mode: "peer".into(),
            listen: vec!["tcp/127.0.0.1:0".into()],
            connect: Vec::new(),
            multicast_scouting: false,
            lease_ms: 2000,
        }
    }
}

fn positive(field: &'static str, v: f64) -> Result<(), ConfigError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(ConfigError::Invalid { field, reason: format!("must be positive and finite, got {v}") })
    }
}

fn finite(field: &'static str, v: &[f64]) -> Result<(), ConfigError> {
    if v.iter().all(|c| c.is_finite()) {
        Ok(())
    } else {
        Err(ConfigError::Invalid { field, reason: format!("must be finite, got {v:?}") })
    }
}

impl AgentConfig {
    /// Parse TOML text and validate; `origin` names the source in errors.
    pub fn from_toml(text: &str, origin: &str) -> Result<Self, ConfigError> {
        let cfg: AgentConfig = toml::from_str(text)
            .map_err(|e| ConfigError::Parse { path: origin.into(), message: e.to_string() })?;
        cfg.validate()?;
        Ok(cfg)
    }

    /// Read, parse and validate a TOML file.
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        let shown = path.display().to_string();
        let text = std::fs::read_to_string(path)
            .map_err(|source| ConfigError::Read { path: shown.clone(), source })?;
        Self::from_toml(&text, &shown)
    }

    /// Check every field; the error names it.
    pub fn validate(&self) -> Result<(), ConfigError> {
        cinedome_wire::Keys::new(&self.swarm)
            .map_err(|e| ConfigError::Invalid { field: "swarm", reason: e.to_string() })?;
        positive("rate-hz", self.rate_hz)?;
        if self.rate_hz > 1000.0 {
            return Err(ConfigError::Invalid {
                field: "rate-hz", reason: "must be ≤ 1000".into()
            });
        }
        positive("gains.kappa", self.gains.kappa)?;
        positive("gains.kappa-n", self.gains.kappa_n)?;
        finite("dome.center", &self.dome.center)?;
        positive("dome.radius", self.dome.radius)?;
        finite("dome.radius-offset", &[self.dome.radius_offset])?;
        if self.dome.radius + self.dome.radius_offset <= 0.0 {
            return Err(ConfigError::Invalid {
                field: "dome.radius-offset",
                reason: "makes the agent's radius r + offset ≤ 0".into(),
            });
        }
        positive("limits.max-speed", self.limits.max_speed)?;
        positive("limits.max-vertical-speed", self.limits.max_vertical_speed)?;
        finite("limits.min-altitude", &[self.limits.min_altitude])?;
        positive("limits.geofence-radius", self.limits.geofence_radius)?;
        finite("limits.geofence-center", &self.limits.geofence_center)?;
        positive("timeouts.neighbour", self.timeouts.neighbour)?;
        positive("timeouts.target", self.timeouts.target)?;
        finite("timeouts.target-hold", &[self.timeouts.target_hold])?;
        if self.timeouts.target_hold < 0.0 {
            return Err(ConfigError::Invalid {
                field: "timeouts.target-hold",
                reason: "must be ≥ 0".into(),
            });
        }
        positive("timeouts.position", self.timeouts.position)?;
        finite("exchange.cap-margin", &[self.exchange.cap_margin])?;
        if self.exchange.cap_margin < 0.0 {
            return Err(ConfigError::Invalid {
                field: "exchange.cap-margin",
                reason: "must be ≥ 0".into(),
            });
        }
        if !(self.exchange.shrink_ratio.is_finite() && self.exchange.shrink_ratio >= 1.0) {
            return Err(ConfigError::Invalid {
                field: "exchange.shrink-ratio",
                reason: format!("must be ≥ 1, got {}", self.exchange.shrink_ratio),
            });
        }
        self.separation.validate()?;
        positive("quadrature.rel-tol", self.quadrature.rel_tol)?;
        if self.quadrature.max_depth > 20 {
            return Err(ConfigError::Invalid {
                field: "quadrature.max-depth",
                reason: format!("must be ≤ 20, got {}", self.quadrature.max_depth),
            });
        }
        self.zenoh.validate()
    }

    /// Control period (s).
    pub fn period(&self) -> f64 {
        1.0 / self.rate_hz
    }
}

impl SeparationConfig {
    fn validate(&self) -> Result<(), ConfigError> {
        positive("separation.min-distance", self.min_distance)?;
        if !(self.influence_distance.is_finite() && self.influence_distance > self.min_distance) {
            return Err(ConfigError::Invalid {
                field: "separation.influence-distance",
                reason: format!(
                    "must be finite and greater than separation.min-distance ({}), got {}",
                    self.min_distance, self.influence_distance
                ),
            });
        }
        positive("separation.repulsion-speed", self.repulsion_speed)?;
        if !(self.ghost_hold.is_finite() && self.ghost_hold >= 0.0) {
            return Err(ConfigError::Invalid {
                field: "separation.ghost-hold",
                reason: format!("must be finite and ≥ 0, got {}", self.ghost_hold),
            });
        }
        Ok(())
    }
}

impl ZenohConfig {
    fn validate(&self) -> Result<(), ConfigError> {
        if !matches!(self.mode.as_str(), "peer" | "client" | "router") {
            return Err(ConfigError::Invalid {
                field: "zenoh.mode",
                reason: format!("must be peer, client or router, got {:?}", self.mode),
            });
        }
        for (field, list) in [("zenoh.listen", &self.listen), ("zenoh.connect", &self.connect)] {
            for e in list {
                let ok = e.split_once('/').is_some_and(|(proto, addr)| {
                    matches!(proto, "tcp" | "udp") && addr.rsplit_once(':').is_some()
                });
                if !ok {
                    return Err(ConfigError::Invalid {
                        field,
                        reason: format!("{e:?} is not an endpoint like tcp/127.0.0.1:7447"),
                    });
                }
            }
        }
        if self.mode == "client" && self.connect.is_empty() {
            return Err(ConfigError::Invalid {
                field: "zenoh.connect",
                reason: "a client must connect to at least one router or peer".into(),
            });
        }
        if !(100..=600_000).contains(&self.lease_ms) {
            return Err(ConfigError::Invalid {
                field: "zenoh.lease-ms",
                reason: format!("must be in 100..=600000, got {}", self.lease_ms),
            });
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shipped_config_parses_and_validates() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/agent.toml");
        let cfg = AgentConfig::load(&path).unwrap();
        assert_eq!(cfg.separation, SeparationConfig::default(), "agent.toml shows the defaults");
        assert!(!cfg.zenoh.multicast_scouting, "local configs keep multicast scouting off");
        for e in cfg.zenoh.listen.iter().chain(&cfg.zenoh.connect) {
            assert!(e.contains("127.0.0.1"), "shipped endpoint {e} is not loopback");
        }
    }

    #[test]
    fn errors_name_the_field() {
        let cases = [
            ("rate-hz = -5.0", "rate-hz"),
            ("[gains]\nkappa-n = 0.0", "gains.kappa-n"),
            ("[limits]\nmax-speed = nan", "limits.max-speed"),
            ("[dome]\nradius = 0.0", "dome.radius"),
            ("[timeouts]\nneighbour = -1.0", "timeouts.neighbour"),
            ("[zenoh]\nmode = \"mesh\"", "zenoh.mode"),
            ("[zenoh]\nlisten = [\"127.0.0.1\"]", "zenoh.listen"),
            ("swarm = \"a/b\"", "swarm"),
            ("law = \"tvd-c\"", "tvd-c"),
            ("[quadrature]\nrel-tol = 0.0", "quadrature.rel-tol"),
            ("[separation]\nmin-distance = 0.0", "separation.min-distance"),
            ("[separation]\nmin-distance = -1.5", "separation.min-distance"),
            ("[separation]\ninfluence-distance = 1.0", "separation.influence-distance"),
            ("[separation]\ninfluence-distance = inf", "separation.influence-distance"),
            ("[separation]\nrepulsion-speed = 0.0", "separation.repulsion-speed"),
            ("[separation]\nghost-hold = -1.0", "separation.ghost-hold"),
            ("[separation]\nghost-hold = nan", "separation.ghost-hold"),
        ];
        for (text, field) in cases {
            let e = AgentConfig::from_toml(text, "test").unwrap_err().to_string();
            assert!(e.contains(field), "{text:?} gave {e:?}");
        }
        let e = AgentConfig::from_toml("colour = 1", "x.toml").unwrap_err().to_string();
        assert!(e.contains("colour") && e.contains("x.toml"), "{e}");
        let e = AgentConfig::from_toml("[separation]\nmin-dist = 1.0", "x.toml").unwrap_err();
        assert!(e.to_string().contains("min-dist"), "{e}");
        let e = AgentConfig::from_toml("law = \"fastest\"", "x.toml").unwrap_err().to_string();
        assert!(e.contains("law") || e.contains("fastest"), "{e}");
    }

    #[test]
    fn defaults_are_valid() {
        AgentConfig::default().validate().unwrap();
        assert_eq!(AgentConfig::from_toml("", "empty").unwrap(), AgentConfig::default());
    }
}
