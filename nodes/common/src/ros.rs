//! DDS entities as pernav uses them: the context on the right domain, the node, and the
//! QoS profiles of DESIGN.md (REP 2003: sensor publishers reliable, subscribers may be
//! best effort).

use ros2_client::{
    NodeName, NodeOptions, QosProfile,
    dds::ServiceMapping,
    qos::{Durability, History, WhenFull},
};

use pernav_msgs::RosMessage;

use crate::{
    NameResolver,
    middleware::{self, Node, Publisher, Subscription},
    names::to_ros2_name,
};
pub use crate::{
    dds::{context, static_peers},
    error::RosError,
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
