//! DDS entities as pernav uses them: the context on the right domain, the node, and the
//! QoS profiles of DESIGN.md (REP 2003: sensor publishers reliable, subscribers may be
//! best effort).

use ros2_client::{
    Context, ContextOptions, Node, NodeName, NodeOptions, QosProfile, ServiceMapping,
    qos::{Durability, History, WhenFull},
};

use pernav_msgs::RosMessage;

use crate::{NameResolver, names::to_ros2_name};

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
}

/// A DDS participant on `domain` (ros2-client's `Context::new` ignores ROS_DOMAIN_ID).
///
/// # Errors
/// The participant cannot be created (e.g. no free ports).
pub fn context(domain: u16) -> Result<Context, RosError> {
    let error = |reason: String| RosError::Context { domain, reason };
    #[cfg_attr(not(feature = "security"), allow(unused_mut))]
    let mut options = ContextOptions::new().domain_id(domain);
    #[cfg_attr(not(feature = "security"), allow(unused_variables))]
    if let Some(enclave) = crate::security::from_env().map_err(|e| error(e.to_string()))? {
        // SROS2 keys are not encrypted: the password is not used.
        #[cfg(feature = "security")]
        {
            options = options.enable_security(enclave, String::new());
        }
    }
    Context::with_options(options).map_err(|e| error(format!("{e:?}")))
}

/// The node named by `names`, visible in `ros2 node list`.
///
/// # Errors
/// ros2-client refuses the name or cannot create its entities.
pub fn node(context: &Context, names: &NameResolver) -> Result<Node, RosError> {
    let err = |reason: String| RosError::Node {
        node: names.node_fqn(),
        reason,
    };
    let name =
        NodeName::new(names.namespace(), names.node_name()).map_err(|e| err(format!("{e:?}")))?;
    context
        .new_node(name, NodeOptions::new().enable_rosout(false))
        .map_err(|e| err(format!("{e:?}")))
}

/// The topic `name` (resolved with the node's namespace and remaps) for message type `M`.
fn topic<M: RosMessage>(
    node: &mut Node,
    names: &NameResolver,
    name: &str,
    qos: &QosProfile,
) -> Result<rustdds::Topic, RosError> {
    let err = |name: &str, reason: String| RosError::Entity {
        name: name.into(),
        reason,
    };
    let resolved = names.resolve(name).map_err(|e| err(name, e.to_string()))?;
    let ros_name = to_ros2_name(&resolved).map_err(|e| err(&resolved, e.to_string()))?;
    node.create_topic(&ros_name, M::type_name(), qos)
        .map_err(|e| err(&resolved, format!("creating topic: {e:?}")))
}

/// A subscription to `name` (resolved), topic and reader both with `qos`.
///
/// # Errors
/// A bad name, or DDS refusing the entity.
pub fn subscription<M: RosMessage>(
    node: &mut Node,
    names: &NameResolver,
    name: &str,
    qos: QosProfile,
) -> Result<ros2_client::Subscription<M>, RosError> {
    let topic = topic::<M>(node, names, name, &qos)?;
    node.create_subscription(&topic, Some(qos))
        .map_err(|e| RosError::Entity {
            name: name.into(),
            reason: format!("creating subscription: {e:?}"),
        })
}

/// A publisher on `name` (resolved), topic and writer both with `qos`.
///
/// # Errors
/// A bad name, or DDS refusing the entity.
pub fn publisher<M: RosMessage>(
    node: &mut Node,
    names: &NameResolver,
    name: &str,
    qos: QosProfile,
) -> Result<ros2_client::Publisher<M>, RosError> {
    let topic = topic::<M>(node, names, name, &qos)?;
    node.create_publisher(&topic, Some(qos))
        .map_err(|e| RosError::Entity {
            name: name.into(),
            reason: format!("creating publisher: {e:?}"),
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
