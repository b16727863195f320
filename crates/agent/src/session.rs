//! Zenoh session configuration from the agent's `[zenoh]` section.

use crate::config::ZenohConfig;

/// A session setting zenoh refused.
#[derive(Debug, thiserror::Error)]
#[error("zenoh config `{key}` = {value}: {message}")]
pub struct SessionConfigError {
    pub key: &'static str,
    pub value: String,
    pub message: String,
}

fn json_list(items: &[String]) -> String {
    serde_json::to_string(items).unwrap_or_else(|_| "[]".into())
}

/// The zenoh config: mode, explicit endpoints, multicast scouting as configured (off in
/// every local config), and the transport lease.
pub fn zenoh_config(cfg: &ZenohConfig) -> Result<zenoh::Config, SessionConfigError> {
    let mut config = zenoh::Config::default();
    let settings: [(&'static str, String); 5] = [
        ("mode", format!("\"{}\"", cfg.mode)),
        ("listen/endpoints", json_list(&cfg.listen)),
        ("connect/endpoints", json_list(&cfg.connect)),
        ("scouting/multicast/enabled", cfg.multicast_scouting.to_string()),
        ("transport/link/tx/lease", cfg.lease_ms.to_string()),
    ];
    for (key, value) in settings {
        config.insert_json5(key, &value).map_err(|e| SessionConfigError {
            key,
            value: value.clone(),
            message: e.to_string(),
        })?;
    }
    Ok(config)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_agent_session_is_local_and_quiet() {
        let cfg = ZenohConfig::default();
        let z = zenoh_config(&cfg).unwrap();
        let text = format!("{z:?}");
        assert!(text.contains("127.0.0.1"), "{text}");
        let bad = ZenohConfig { mode: "bogus".into(), ..ZenohConfig::default() };
        assert!(zenoh_config(&bad).is_err());
    }
}
