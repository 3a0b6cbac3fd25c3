//! The DDS participant: on the right domain, with `ROS_STATIC_PEERS` and (with the
//! `security` feature) an SROS2 enclave.

use ros2_client::dds::Context;

use crate::error::RosError;

/// A DDS participant on `domain` (ros2-client's `Context::new` ignores ROS_DOMAIN_ID),
/// announced by multicast and, when `ROS_STATIC_PEERS` lists hosts, by unicast to them.
///
/// # Errors
/// The participant cannot be created (e.g. no free ports), or `ROS_STATIC_PEERS` names
/// a host that does not resolve.
pub fn context(domain: u16) -> Result<Context, RosError> {
    let error = |reason: String| RosError::Context { domain, reason };
    let peers = static_peers(std::env::var("ROS_STATIC_PEERS").ok().as_deref()).map_err(&error)?;
    #[cfg_attr(not(feature = "security"), allow(unused_mut))]
    let mut builder = rustdds::DomainParticipantBuilder::new(domain).static_peers(peers);
    #[cfg_attr(not(feature = "security"), allow(unused_variables))]
    if let Some(enclave) = crate::security::from_env().map_err(|e| error(e.to_string()))? {
        // SROS2 keys are not encrypted: the password is not used.
        #[cfg(feature = "security")]
        {
            builder = builder.builtin_security(
                rustdds::DomainParticipantSecurityConfigFiles::with_ros_default_names(
                    enclave,
                    String::new(),
                ),
            );
        }
    }
    let participant = builder.build().map_err(|e| error(format!("{e:?}")))?;
    Context::from_domain_participant(participant).map_err(|e| error(format!("{e:?}")))
}

/// `ROS_STATIC_PEERS` as ROS 2 (Iron and later) reads it: hosts or IP addresses separated
/// by `;`, blanks ignored.
///
/// # Errors
/// A host that does not resolve, named.
pub fn static_peers(value: Option<&str>) -> Result<Vec<std::net::IpAddr>, String> {
    use std::net::ToSocketAddrs;
    let mut peers = vec![];
    for host in value
        .unwrap_or("")
        .split(';')
        .map(str::trim)
        .filter(|h| !h.is_empty())
    {
        if let Ok(ip) = host.parse::<std::net::IpAddr>() {
            peers.push(ip);
            continue;
        }
        let resolved = (host, 0)
            .to_socket_addrs()
            .map_err(|e| format!("ROS_STATIC_PEERS: cannot resolve {host:?}: {e}"))?;
        peers.extend(resolved.map(|a| a.ip()).filter(std::net::IpAddr::is_ipv4));
    }
    Ok(peers)
}

#[cfg(test)]
mod tests {
    use super::static_peers;

    #[test]
    fn static_peers_are_read_as_ros_2_reads_them() {
        assert!(static_peers(None).unwrap().is_empty());
        assert!(static_peers(Some(" ; ")).unwrap().is_empty());
        let peers = static_peers(Some("10.0.0.2; 192.168.1.7;localhost")).unwrap();
        assert_eq!(peers[0].to_string(), "10.0.0.2");
        assert_eq!(peers[1].to_string(), "192.168.1.7");
        assert!(peers[2].is_loopback(), "{peers:?}");
        let err = static_peers(Some("10.0.0.2;no-such-host.invalid")).unwrap_err();
        assert!(err.contains("no-such-host.invalid"), "{err}");
    }
}
