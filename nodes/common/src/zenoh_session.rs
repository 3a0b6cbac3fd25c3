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
    check_tls(&config)?;
    Ok(config)
}

/// TLS files that a config names must be there, and mutual TLS needs this node's own key
/// and certificate: otherwise the node refuses to start, naming the setting, instead of
/// failing to connect later (or, with a peer's listener, running with no identity).
fn check_tls(config: &Config) -> Result<(), String> {
    let get = |key: &str| {
        config
            .get_json(&format!("transport/link/tls/{key}"))
            .ok()
            .and_then(|v| serde_json::from_str::<serde_json::Value>(&v).ok())
    };
    let path = |key: &str| get(key).and_then(|v| v.as_str().map(str::to_owned));
    for key in [
        "root_ca_certificate",
        "connect_private_key",
        "connect_certificate",
        "listen_private_key",
        "listen_certificate",
    ] {
        if let Some(file) = path(key).filter(|f| !f.is_empty())
            && !std::path::Path::new(&file).is_file()
        {
            return Err(format!(
                "transport/link/tls/{key}: {file:?} is not a readable file (a keystore missing this identity?)"
            ));
        }
    }
    let mtls = get("enable_mtls").and_then(|v| v.as_bool()) == Some(true);
    let connects = config
        .get_json("connect/endpoints")
        .is_ok_and(|e| e.contains("tls/"));
    if mtls && connects {
        for key in ["connect_private_key", "connect_certificate"] {
            if path(key).is_none_or(|f| f.is_empty()) {
                return Err(format!(
                    "transport/link/tls/{key}: mutual TLS (enable_mtls) asks for this node's certificate and key"
                ));
            }
        }
    }
    Ok(())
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
    fn a_secure_config_without_its_certificate_is_refused_by_name() {
        let dir = std::env::temp_dir().join(format!("pernav-tls-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let ca = dir.join("ca.pem");
        std::fs::write(&ca, "not read here").unwrap();
        let mut config = default_session();
        let set = |config: &mut Config, key: &str, value: String| {
            config.insert_json5(key, &value).unwrap();
        };
        set(
            &mut config,
            "connect/endpoints",
            "[\"tls/localhost:7447\"]".into(),
        );
        set(
            &mut config,
            "transport/link/tls/root_ca_certificate",
            format!("{ca:?}"),
        );
        set(&mut config, "transport/link/tls/enable_mtls", "true".into());
        let err = check_tls(&config).unwrap_err();
        assert!(
            err.contains("connect_private_key") && err.contains("enable_mtls"),
            "{err}"
        );
        let missing = dir.join("learner.key.pem");
        set(
            &mut config,
            "transport/link/tls/connect_private_key",
            format!("{missing:?}"),
        );
        let err = check_tls(&config).unwrap_err();
        assert!(
            err.contains("connect_private_key") && err.contains("learner.key.pem"),
            "{err}"
        );
        std::fs::write(&missing, "key").unwrap();
        set(
            &mut config,
            "transport/link/tls/connect_certificate",
            format!("{missing:?}"),
        );
        assert_eq!(check_tls(&config), Ok(()));
        std::fs::remove_dir_all(&dir).unwrap();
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
