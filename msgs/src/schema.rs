//! Message definitions in the `ros2msg` schema encoding, as rosbag2 writes them into MCAP
//! and Foxglove reads them: the type's fields, then each type it uses after a line of `=`
//! and `MSG: package/Name`. Only the types pernav records; the suite checks each against
//! `rosbags`' own definition for Jazzy.

/// Lists every recorded type once: [`RECORDED_TYPES`] and [`definition`] both come from it.
macro_rules! recorded {
    ($($ty:literal),* $(,)?) => {
        /// Every type [`definition`] knows.
        pub const RECORDED_TYPES: [&str; [$($ty),*].len()] = [$($ty),*];

        /// The `ros2msg` definition of `ros_type` (`sensor_msgs/msg/LaserScan`), if pernav
        /// records that type.
        pub fn definition(ros_type: &str) -> Option<&'static str> {
            match ros_type {
                $($ty => Some(include_str!(concat!("../schemas/", $ty, ".msg"))),)*
                _ => None,
            }
        }
    };
}

recorded!(
    "sensor_msgs/msg/LaserScan",
    "nav_msgs/msg/Odometry",
    "nav_msgs/msg/OccupancyGrid",
    "nav_msgs/msg/Path",
    "geometry_msgs/msg/Twist",
    "geometry_msgs/msg/PoseStamped",
    "rosgraph_msgs/msg/Clock",
    "tf2_msgs/msg/TFMessage",
    "visualization_msgs/msg/MarkerArray",
);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_recorded_type_has_a_definition_of_its_own_fields_first() {
        for t in RECORDED_TYPES {
            let d = definition(t).unwrap_or_else(|| panic!("{t} has no definition"));
            assert!(!d.starts_with("MSG:") && d.ends_with('\n'), "{t}");
        }
        assert_eq!(definition("std_srvs/srv/Empty"), None);
    }
}
