//! ROS 2 message and service types for pernav, field for field as in the ROS 2 IDL.
//!
//! Every type implements ros2-client's [`Message`] (serde + rustdds CDR, the path ros2-client
//! sends with) and [`RosMessage`], which names it the way ROS 2 does
//! (`sensor_msgs/msg/LaserScan`, DDS `sensor_msgs::msg::dds_::LaserScan_`).
//! [`cdr::encode`] / [`cdr::decode`] are that same wire path, for tests and tools.

pub mod builtin_interfaces;
pub mod cdr;
pub mod geometry_msgs;
pub mod lifecycle_msgs;
pub mod nav2_msgs;
pub mod nav_msgs;
pub mod pernav_msgs;
pub mod rosgraph_msgs;
pub mod schema;
pub mod sensor_msgs;
pub mod std_msgs;
pub mod std_srvs;
pub mod tf2_msgs;
pub mod type_hash;
pub mod visualization_msgs;

pub use ros2_client::Message;
use ros2_client::{MessageTypeName, ServiceTypeName};

/// A ROS 2 interface type: knows its ROS name, so topics and tools never spell it by hand.
pub trait RosMessage: Message + Clone + PartialEq + std::fmt::Debug + Default + 'static {
    /// Full ROS name, `package/kind/Name`, e.g. `sensor_msgs/msg/LaserScan` or
    /// `std_srvs/srv/Empty_Request`.
    const ROS_TYPE: &'static str;

    /// `(package, kind, name)` split out of [`Self::ROS_TYPE`].
    fn parts() -> (&'static str, &'static str, &'static str) {
        let mut it = Self::ROS_TYPE.splitn(3, '/');
        match (it.next(), it.next(), it.next()) {
            (Some(p), Some(k), Some(n)) => (p, k, n),
            _ => unreachable!("ROS_TYPE constants are package/kind/Name"),
        }
    }

    /// The type name ros2-client wants for a topic (kind `msg`).
    fn type_name() -> MessageTypeName {
        let (package, _, name) = Self::parts();
        MessageTypeName::new(package, name)
    }

    /// The DDS type name rmw uses on the wire: `sensor_msgs::msg::dds_::LaserScan_`.
    fn dds_type_name() -> String {
        let (package, kind, name) = Self::parts();
        format!("{package}::{kind}::dds_::{name}_")
    }
}

/// A ROS 2 service: its request and response types and its ROS name.
pub trait RosService: 'static {
    type Request: RosMessage;
    type Response: RosMessage;
    /// `package/srv/Name`, e.g. `std_srvs/srv/Empty`.
    const ROS_TYPE: &'static str;

    fn type_name() -> ServiceTypeName {
        let mut it = Self::ROS_TYPE.splitn(3, '/');
        let package = it.next().unwrap_or_default();
        let name = it.nth(1).unwrap_or_default();
        ServiceTypeName::new(package, name)
    }
}

/// A ROS 2 action: its goal, result and feedback types and its ROS name. The wrappers the
/// action protocol sends them in (goal ids, statuses) are ros2-client's `action` types.
pub trait RosAction: 'static {
    type Goal: RosMessage;
    type Result: RosMessage;
    type Feedback: RosMessage;
    /// `package/action/Name`, e.g. `nav2_msgs/action/NavigateToPose`.
    const ROS_TYPE: &'static str;

    fn type_name() -> ros2_client::ActionTypeName {
        let mut it = Self::ROS_TYPE.splitn(3, '/');
        let package = it.next().unwrap_or_default();
        let name = it.nth(1).unwrap_or_default();
        ros2_client::ActionTypeName::new(package, name)
    }
}

/// Implements [`Message`] and [`RosMessage`] for a type.
macro_rules! ros_message {
    ($ty:ty, $ros:literal) => {
        impl $crate::Message for $ty {}
        impl $crate::RosMessage for $ty {
            const ROS_TYPE: &'static str = $ros;
        }
    };
}
pub(crate) use ros_message;

/// Calls `$m!(RustType)` for every message type of this crate, so tools and tests that
/// must cover all of them cannot forget one.
#[macro_export]
macro_rules! for_each_message_type {
    ($m:ident) => {
        $m!($crate::builtin_interfaces::Time);
        $m!($crate::builtin_interfaces::Duration);
        $m!($crate::std_msgs::Header);
        $m!($crate::std_msgs::ColorRGBA);
        $m!($crate::geometry_msgs::Vector3);
        $m!($crate::geometry_msgs::Point);
        $m!($crate::geometry_msgs::Quaternion);
        $m!($crate::geometry_msgs::Pose);
        $m!($crate::geometry_msgs::PoseStamped);
        $m!($crate::geometry_msgs::PoseWithCovariance);
        $m!($crate::geometry_msgs::Twist);
        $m!($crate::geometry_msgs::TwistWithCovariance);
        $m!($crate::geometry_msgs::Transform);
        $m!($crate::geometry_msgs::TransformStamped);
        $m!($crate::sensor_msgs::LaserScan);
        $m!($crate::sensor_msgs::CompressedImage);
        $m!($crate::nav_msgs::Odometry);
        $m!($crate::nav_msgs::MapMetaData);
        $m!($crate::nav_msgs::OccupancyGrid);
        $m!($crate::nav_msgs::Path);
        $m!($crate::tf2_msgs::TFMessage);
        $m!($crate::visualization_msgs::UVCoordinate);
        $m!($crate::visualization_msgs::MeshFile);
        $m!($crate::visualization_msgs::Marker);
        $m!($crate::visualization_msgs::MarkerArray);
        $m!($crate::rosgraph_msgs::Clock);
        $m!($crate::std_srvs::EmptyRequest);
        $m!($crate::std_srvs::EmptyResponse);
        $m!($crate::pernav_msgs::ResetEpisodeRequest);
        $m!($crate::pernav_msgs::ResetEpisodeResponse);
        $m!($crate::pernav_msgs::TransitionBatch);
        $m!($crate::pernav_msgs::Weights);
        $m!($crate::lifecycle_msgs::State);
        $m!($crate::lifecycle_msgs::Transition);
        $m!($crate::lifecycle_msgs::TransitionDescription);
        $m!($crate::lifecycle_msgs::TransitionEvent);
        $m!($crate::lifecycle_msgs::ChangeStateRequest);
        $m!($crate::lifecycle_msgs::ChangeStateResponse);
        $m!($crate::lifecycle_msgs::GetStateRequest);
        $m!($crate::lifecycle_msgs::GetStateResponse);
        $m!($crate::lifecycle_msgs::GetAvailableStatesRequest);
        $m!($crate::lifecycle_msgs::GetAvailableStatesResponse);
        $m!($crate::lifecycle_msgs::GetAvailableTransitionsRequest);
        $m!($crate::lifecycle_msgs::GetAvailableTransitionsResponse);
        $m!($crate::std_msgs::Empty);
        $m!($crate::nav2_msgs::NavigateToPoseGoal);
        $m!($crate::nav2_msgs::NavigateToPoseResult);
        $m!($crate::nav2_msgs::NavigateToPoseFeedback);
        $m!($crate::nav2_msgs::FollowPathGoal);
        $m!($crate::nav2_msgs::FollowPathResult);
        $m!($crate::nav2_msgs::FollowPathFeedback);
        $m!($crate::nav2_msgs::SpeedLimit);
    };
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_follow_rmw_conventions() {
        assert_eq!(
            sensor_msgs::LaserScan::dds_type_name(),
            "sensor_msgs::msg::dds_::LaserScan_"
        );
        assert_eq!(
            std_srvs::EmptyRequest::dds_type_name(),
            "std_srvs::srv::dds_::Empty_Request_"
        );
        assert_eq!(
            format!(
                "{:?}",
                <pernav_msgs::ResetEpisode as RosService>::type_name()
            ),
            format!("{:?}", ServiceTypeName::new("pernav_msgs", "ResetEpisode"))
        );
    }
}
