//! The Zenoh session as rmw_zenoh opens one: its settings from `ZENOH_SESSION_CONFIG_URI`
//! (a JSON5 file) or, without it, rmw_zenoh's default session shape (a peer that connects
//! to the router on `tcp/localhost:7447`, listens on a free loopback port and does not
//! scout by multicast), then `ZENOH_CONFIG_OVERRIDE` (`key=value;...`) on top.

use ::zenoh::Config;
use ros2_client::zenoh::{Context, ContextOptions};

use crate::error::RosError;

/// rmw_zenoh's router endpoint, where a peer looks for the router by default.
pub const DEFAULT_ROUTER: &str = "tcp/localhost:7447";

/// The session settings from the environment, as rmw_zenoh reads them.
///
/// # Errors
/// An unreadable or invalid config file, or a malformed override, naming the variable.
pub fn session_config() -> Result<Config, String> {
    let mut config = match std::env::var("ZENOH_SESSION_CONFIG_URI") {
        Ok(path) if !path.trim().is_empty() => Config::from_file(path.trim())
            .map_err(|e| format!("ZENOH_SESSION_CONFIG_URI={path:?}: {e}"))?,
        _ => default_session(),
    };
    if let Ok(overrides) = std::env::var("ZENOH_CONFIG_OVERRIDE") {
        apply_overrides(&mut config, &overrides)?;
    }
    Ok(config)
}

fn default_session() -> Config {
    let mut config = Config::default();
    for (key, value) in [
        ("mode", "\"peer\"".to_string()),
        ("connect/endpoints", format!("[\"{DEFAULT_ROUTER}\"]")),
        ("listen/endpoints", "[\"tcp/localhost:0\"]".to_string()),
        ("scouting/multicast/enabled", "false".to_string()),
    ] {
        config
            .insert_json5(key, &value)
            .unwrap_or_else(|e| unreachable!("zenoh refuses its own key {key}: {e}"));
    }
    config
}

/// Applies `key=value;key=value` (JSON5 values), as rmw_zenoh's `ZENOH_CONFIG_OVERRIDE`.
///
/// # Errors
/// An entry without `=`, or a key or value zenoh refuses.
pub fn apply_overrides(config: &mut Config, overrides: &str) -> Result<(), String> {
    for entry in overrides
        .split(';')
        .map(str::trim)
        .filter(|e| !e.is_empty())
    {
        let (key, value) = entry
            .split_once('=')
            .ok_or_else(|| format!("ZENOH_CONFIG_OVERRIDE: {entry:?} is not key=value"))?;
        config
            .insert_json5(key.trim(), value.trim())
            .map_err(|e| format!("ZENOH_CONFIG_OVERRIDE: {}: {e}", key.trim()))?;
    }
    Ok(())
}

/// A Zenoh context for `domain` (the key expressions' first chunk, as in rmw_zenoh).
///
/// # Errors
/// Bad settings, or the session cannot open.
pub fn context(domain: u16) -> Result<Context, RosError> {
    let error = |reason: String| RosError::Context { domain, reason };
    for (ros_type, hash) in pernav_msgs::type_hash::JAZZY {
        let dds = pernav_msgs::type_hash::dds_type_name(ros_type);
        ros2_client::zenoh::register_type_hash(&dds, hash).map_err(|e| error(e.to_string()))?;
    }
    let config = session_config().map_err(error)?;
    tracing::info!(
        domain,
        connect = config.get_json("connect/endpoints").unwrap_or_default(),
        "on Zenoh (rmw_zenoh's key expressions)"
    );
    Context::with_options(ContextOptions::new().domain_id(domain).zenoh_config(config))
        .map_err(|e| error(format!("opening the Zenoh session: {e:?}")))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn overrides_apply_and_bad_ones_are_named() {
        let mut config = default_session();
        apply_overrides(
            &mut config,
            "mode=\"client\"; connect/endpoints=[\"tcp/127.0.0.1:7999\"]",
        )
        .unwrap();
        assert_eq!(config.get_json("mode").unwrap(), "\"client\"");
        let err = apply_overrides(&mut config, "mode").unwrap_err();
        assert!(
            err.contains("ZENOH_CONFIG_OVERRIDE") && err.contains("mode"),
            "{err}"
        );
        let err = apply_overrides(&mut config, "no/such/key=1").unwrap_err();
        assert!(err.contains("no/such/key"), "{err}");
    }

    #[test]
    fn the_default_session_looks_for_rmw_zenohs_router() {
        let config = default_session();
        assert_eq!(config.get_json("mode").unwrap(), "\"peer\"");
        assert!(
            config
                .get_json("connect/endpoints")
                .unwrap()
                .contains("tcp/localhost:7447")
        );
        assert_eq!(
            config.get_json("scouting/multicast/enabled").unwrap(),
            "false"
        );
    }
}
