//! What every pernav ROS 2 node shares: the `--ros-args` tail and parameter files that
//! ros2-client leaves to us, name resolution with remapping and namespaces, the DDS
//! domain, and logging.

pub mod dds;
pub mod drops;
pub mod error;
pub mod live;
pub mod middleware;
pub mod names;
pub mod params;
pub mod playback;
pub mod record;
pub mod ros;
pub mod ros_args;
pub mod security;
pub mod setup;
pub mod tap;
#[cfg(feature = "zenoh")]
pub mod zenoh_session;

pub use drops::Drops;
pub use names::NameResolver;
pub use params::{ParamError, Parameters};
pub use ros_args::{RosArgs, RosArgsError};
pub use setup::{CommonArgs, NodeSetup, SetupError, split_args};
pub use tap::Tap;

/// Highest domain id whose RTPS ports (7400 + 250·d + offsets) fit below 65536.
pub const MAX_DOMAIN_ID: u16 = 232;

/// Why a node could not find its DDS domain.
#[derive(Debug, thiserror::Error)]
pub enum DomainError {
    #[error("ROS_DOMAIN_ID={0:?} is not an integer in 0..={MAX_DOMAIN_ID}")]
    BadEnv(String),
    #[error("--domain-id {0} is not in 0..={MAX_DOMAIN_ID}")]
    OutOfRange(u32),
}

/// The domain id: `--domain-id` if given, else `ROS_DOMAIN_ID`, else 0 (as rcl does).
///
/// # Errors
/// A value outside 0..=232 or an unparsable `ROS_DOMAIN_ID`.
pub fn domain_id(cli: Option<u32>) -> Result<u16, DomainError> {
    if let Some(d) = cli {
        return u16::try_from(d)
            .ok()
            .filter(|d| *d <= MAX_DOMAIN_ID)
            .ok_or(DomainError::OutOfRange(d));
    }
    match std::env::var("ROS_DOMAIN_ID") {
        Ok(s) if s.trim().is_empty() => Ok(0),
        Ok(s) => s
            .trim()
            .parse::<u16>()
            .ok()
            .filter(|d| *d <= MAX_DOMAIN_ID)
            .ok_or(DomainError::BadEnv(s)),
        Err(_) => Ok(0),
    }
}

/// Logging through `tracing`, filtered by `RUST_LOG` (default `info`), or by the
/// `--log-level` of `--ros-args` when given.
pub fn init_logging(ros_log_level: Option<&str>) {
    use tracing_subscriber::EnvFilter;
    let filter = match ros_log_level {
        Some(level) => EnvFilter::new(level.to_ascii_lowercase()),
        // rustdds logs discovery details at info: keep them out unless asked for.
        None => EnvFilter::try_from_default_env()
            .unwrap_or_else(|_| EnvFilter::new("info,rustdds=warn,ros2_client=warn")),
    };
    use std::io::IsTerminal;
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        // Colour codes only on a terminal: log files and CI output stay plain text.
        .with_ansi(std::io::stderr().is_terminal())
        .with_writer(std::io::stderr)
        .try_init();
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cli_domain_is_range_checked() {
        assert_eq!(domain_id(Some(37)).unwrap(), 37);
        assert!(matches!(
            domain_id(Some(233)),
            Err(DomainError::OutOfRange(233))
        ));
    }
}
