//! DDS entities as pernav uses them: the context on the right domain, the node, and the
//! QoS profiles of DESIGN.md (REP 2003: sensor publishers reliable, subscribers may be
//! best effort).

use ros2_client::{
    NodeName, NodeOptions, QosProfile,
    dds::{Context, ServiceMapping},
    qos::{Durability, History, WhenFull},
};

use pernav_msgs::RosMessage;

use crate::{
    NameResolver,
    middleware::{self, Node, Publisher, Subscription},
    names::to_ros2_name,
};

/// `/scan` and `/odom` publishers: reliable, keep last 5.
pub const SENSOR_PUBLISHER: QosProfile = QosProfile::publisher_default()
    .reliability_reliable(WhenFull::DEFAULT)
    .history(History::KeepLast { depth: 5 });
/// SensorDataQoS subscriber: best effort, keep last 5.
pub const SENSOR_SUBSCRIBER: QosProfile =
    QosProfile::subscription_default().history(History::KeepLast { depth: 5 });
/// Reliable keep-last-5 subscriber (lockstep: one lost scan would stall the loop).
pub const RELIABLE_SUBSCRIBER: QosProfile = QosProfile::subscription_default()
    .reliability_reliable(WhenFull::DEFAULT)
    .history(History::KeepLast { depth: 5 });
/// `/cmd_vel`: reliable, keep last 1.
pub const COMMAND: QosProfile = QosProfile::publisher_default()
    .reliability_reliable(WhenFull::DEFAULT)
    .history(History::KeepLast { depth: 1 });
/// `/goal_pose`: reliable, transient local, depth 1 (late joiners get the current goal).
pub const LATCHED: QosProfile = QosProfile::publisher_default()
    .reliability_reliable(WhenFull::DEFAULT)
    .durability(Durability::TransientLocal)
    .history(History::KeepLast { depth: 1 });
/// `/tf`: reliable, volatile, keep last 100 (tf2_ros's DynamicBroadcasterQoS and
/// DynamicListenerQoS).
pub const TF: QosProfile = QosProfile::publisher_default()
    .reliability_reliable(WhenFull::DEFAULT)
    .history(History::KeepLast { depth: 100 });
/// `/map` and `/tf_static`: map_server's and tf2_ros's static QoS, the same as [`LATCHED`]
/// (reliable, transient local, keep last 1).
pub const MAP: QosProfile = LATCHED;
/// `/clock`: best effort, keep last 1.
pub const CLOCK: QosProfile = QosProfile::subscription_default();
/// Services: reliable, volatile, keep last 10 (rmw's services default).
pub const SERVICE: QosProfile = QosProfile::publisher_default()
    .reliability_reliable(WhenFull::DEFAULT)
    .history(History::KeepLast { depth: 10 });

/// Why DDS entities could not be created.
#[derive(Debug, thiserror::Error)]
pub enum RosError {
    #[error("cannot create the DDS participant on domain {domain}: {reason}")]
    Context { domain: u16, reason: String },
    #[error("cannot create node {node}: {reason}")]
    Node { node: String, reason: String },
    #[error("{name}: {reason}")]
    Entity { name: String, reason: String },
    #[error(
        "unknown service_mapping {0:?}: expected `enhanced` (rmw_fastrtps), `cyclone` (rmw_cyclonedds) or `basic`"
    )]
    ServiceMapping(String),
    #[error(
        "RMW_IMPLEMENTATION={0:?} is not a middleware this build has: expected rmw_fastrtps_cpp, rmw_cyclonedds_cpp (DDS, the default){zenoh}",
        zenoh = if cfg!(feature = "zenoh") { " or rmw_zenoh_cpp" } else { "; rmw_zenoh_cpp needs a build with the `zenoh` feature" }
    )]
    Middleware(String),
}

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

/// The node named by `names`, visible in `ros2 node list`.
///
/// # Errors
/// ros2-client refuses the name or cannot create its entities.
pub fn node(context: &middleware::Context, names: &NameResolver) -> Result<Node, RosError> {
    node_with(context, names, NodeOptions::new())
}

/// [`node`] with `options` (declared parameters and their validator), rosout off as there.
///
/// # Errors
/// As [`node`].
pub fn node_with(
    context: &middleware::Context,
    names: &NameResolver,
    options: NodeOptions,
) -> Result<Node, RosError> {
    let err = |reason: String| RosError::Node {
        node: names.node_fqn(),
        reason,
    };
    let name =
        NodeName::new(names.namespace(), names.node_name()).map_err(|e| err(format!("{e:?}")))?;
    context
        .new_node(name, options.enable_rosout(false))
        .map_err(err)
}

/// The ROS 2 name of `name` resolved with the node's namespace and remaps.
fn resolve(names: &NameResolver, name: &str) -> Result<(String, ros2_client::Name), RosError> {
    let err = |name: &str, reason: String| RosError::Entity {
        name: name.into(),
        reason,
    };
    let resolved = names.resolve(name).map_err(|e| err(name, e.to_string()))?;
    let ros_name = to_ros2_name(&resolved).map_err(|e| err(&resolved, e.to_string()))?;
    Ok((resolved, ros_name))
}

/// A subscription to `name` (resolved), topic and reader both with `qos`.
///
/// # Errors
/// A bad name, or the middleware refusing the entity.
pub fn subscription<M: RosMessage>(
    node: &mut Node,
    names: &NameResolver,
    name: &str,
    qos: QosProfile,
) -> Result<Subscription<M>, RosError> {
    let (resolved, ros_name) = resolve(names, name)?;
    node.create_subscription(&ros_name, qos)
        .map_err(|reason| RosError::Entity {
            name: resolved,
            reason: format!("creating subscription: {reason}"),
        })
}

/// A publisher on `name` (resolved), topic and writer both with `qos`.
///
/// # Errors
/// A bad name, or the middleware refusing the entity.
pub fn publisher<M: RosMessage>(
    node: &mut Node,
    names: &NameResolver,
    name: &str,
    qos: QosProfile,
) -> Result<Publisher<M>, RosError> {
    let (resolved, ros_name) = resolve(names, name)?;
    node.create_publisher(&ros_name, qos)
        .map_err(|reason| RosError::Entity {
            name: resolved,
            reason: format!("creating publisher: {reason}"),
        })
}

/// Parses the `service_mapping` parameter.
///
/// # Errors
/// Anything but `enhanced`, `cyclone` or `basic`.
pub fn service_mapping(text: &str) -> Result<ServiceMapping, RosError> {
    match text.to_ascii_lowercase().as_str() {
        "enhanced" | "fastrtps" => Ok(ServiceMapping::Enhanced),
        "cyclone" | "cyclonedds" => Ok(ServiceMapping::Cyclone),
        "basic" => Ok(ServiceMapping::Basic),
        _ => Err(RosError::ServiceMapping(text.into())),
    }
}

/// Resolves once SIGINT or SIGTERM arrives.
pub async fn shutdown_signal() {
    use tokio::signal::unix::{SignalKind, signal};
    match (
        signal(SignalKind::interrupt()),
        signal(SignalKind::terminate()),
    ) {
        (Ok(mut int), Ok(mut term)) => {
            tokio::select! {
                _ = int.recv() => {}
                _ = term.recv() => {}
            }
        }
        _ => {
            let _ = tokio::signal::ctrl_c().await;
        }
    }
}

#[cfg(test)]
mod static_peer_tests {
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
