//! REP-2016 type hashes (`RIHS01_…`) of the types pernav's topics and services carry, as
//! rosidl writes them for ROS 2 Jazzy into `share/<pkg>/msg|srv|action/<Type>.json` (an
//! action's services and feedback message are in its action's file). rmw_zenoh
//! puts the hash into every key expression, so an rmw_zenoh peer matches a publisher,
//! client or server of ours only when it names the same one. The rclpy suite checks each
//! against the ROS packages' own files (tests/rclpy/test_type_hashes.py).

/// `(ROS type, hash)`; a type missing here is sent with ros2-client's placeholder hash.
pub const JAZZY: &[(&str, &str)] = &[
    (
        "sensor_msgs/msg/LaserScan",
        "RIHS01_64c191398013af96509d518dac71d5164f9382553fce5c1f8cca5be7924bd828",
    ),
    (
        "nav_msgs/msg/Odometry",
        "RIHS01_3cc97dc7fb7502f8714462c526d369e35b603cfc34d946e3f2eda2766dfec6e0",
    ),
    (
        "geometry_msgs/msg/Twist",
        "RIHS01_9c45bf16fe0983d80e3cfe750d6835843d265a9a6c46bd2e609fcddde6fb8d2a",
    ),
    (
        "geometry_msgs/msg/PoseStamped",
        "RIHS01_10f3786d7d40fd2b54367835614bff85d4ad3b5dab62bf8bca0cc232d73b4cd8",
    ),
    (
        "nav_msgs/msg/OccupancyGrid",
        "RIHS01_8d348150c12913a31ee0ec170fbf25089e4745d17035792a1ba94d6f0bc0cfc7",
    ),
    (
        "nav_msgs/msg/Path",
        "RIHS01_1957a5bb3cee5da65c4e52e52b65a93df227efce4c20f8458b36e73066ca334b",
    ),
    (
        "tf2_msgs/msg/TFMessage",
        "RIHS01_e369d0f05a23ae52508854b66f6aa0437f3449d652e8cbf22d5abe85d020f087",
    ),
    (
        "rosgraph_msgs/msg/Clock",
        "RIHS01_692f7a66e93a3c83e71765d033b60349ba68023a8c689a79e48078bcb5c58564",
    ),
    (
        "std_srvs/srv/Empty",
        "RIHS01_5888399dedec5ccc85ea6451949fd2c9f97bfdf963f9a588821639fcd31b5d19",
    ),
    (
        "pernav_msgs/srv/ResetEpisode",
        "RIHS01_c9465784cdcacabac608da803b767dc6db5adbca5abb606de2c62f3e4dda8b61",
    ),
    (
        "pernav_msgs/msg/TransitionBatch",
        "RIHS01_d9ee257acadba7b7117f357155ba9fa5a0a5efdd063eb0376b431708645cdbce",
    ),
    (
        "pernav_msgs/msg/Weights",
        "RIHS01_cbbf59d1ecc970a84463a534f3d71d540895c0069f3445293fecff5ddc76989a",
    ),
    (
        "lifecycle_msgs/msg/State",
        "RIHS01_dd2d02b82f3ebc858e53c431b1e6e91f3ffc71436fc81d0715214ac6ee2107a0",
    ),
    (
        "lifecycle_msgs/msg/Transition",
        "RIHS01_c65d7b31ea134cba4f54fc867b817979be799f7452035cd35fac9b7421fb3424",
    ),
    (
        "lifecycle_msgs/msg/TransitionDescription",
        "RIHS01_c5f1cd4bb1ad2ba0e3329d4ac7015c52a674a72c1faf7974c37a33f4f6048b28",
    ),
    (
        "lifecycle_msgs/msg/TransitionEvent",
        "RIHS01_d5f8873a2f0146498f812d7885c7327ce27e463d36811d8792f35ee38c0d6c38",
    ),
    (
        "lifecycle_msgs/srv/ChangeState",
        "RIHS01_356fe34f0475a43acf54542013af4167b0e729f77ea22ffb045c6ad8e20668e5",
    ),
    (
        "lifecycle_msgs/srv/GetState",
        "RIHS01_800a0a5aae599782b02932de0caf563f6dc4e7e94b794eadde075ba2cbef9795",
    ),
    (
        "lifecycle_msgs/srv/GetAvailableStates",
        "RIHS01_00a07d79d2207d71e81a8cbc1880e5d924cc16d4688ea8e8e06e443dc8f8aa1d",
    ),
    (
        "lifecycle_msgs/srv/GetAvailableTransitions",
        "RIHS01_59b7ecefce0982a8a844b9f2c4f14764c1c4543cc55e72924e2aa4adad83e9bc",
    ),
    (
        "nav2_msgs/action/NavigateToPose_SendGoal",
        "RIHS01_a4fcb3bee1bf32e21a0e541a943b221aa0826996e2c98f079b47022b256f48b5",
    ),
    (
        "nav2_msgs/action/NavigateToPose_GetResult",
        "RIHS01_c407920357d566771e8882b4ef4d1f1a84ee922d609920ccd57faa6d6e391dc5",
    ),
    (
        "nav2_msgs/action/NavigateToPose_FeedbackMessage",
        "RIHS01_9d1f6fa2eb975ce733b419ac2e97b134d8ff92b6478b6559feed9a50bdfd82b3",
    ),
    (
        "nav2_msgs/action/FollowPath_SendGoal",
        "RIHS01_5b662aee1159e1d7e7b5f8fef21f556b8bc67c818c730a68e18bb29b85f66946",
    ),
    (
        "nav2_msgs/action/FollowPath_GetResult",
        "RIHS01_8ab4c588c878f0e997316ec559f172bb56fc210b484c2f6b280d391d3bd6890f",
    ),
    (
        "nav2_msgs/action/FollowPath_FeedbackMessage",
        "RIHS01_3f4008700ba56ac4c82b01ef2b7fdd3fc18dc194399c48e5c43ebf8008b891d5",
    ),
    (
        "nav2_msgs/msg/SpeedLimit",
        "RIHS01_83d8e4e842559f4d9a988b19d31b162216ec738536389f98438d1a166f91845a",
    ),
    (
        "action_msgs/srv/CancelGoal",
        "RIHS01_573d8b0a534451d7bc2ac8c5ffde8ac14b8593b7001175d0cd6516dcbeb8689a",
    ),
    (
        "action_msgs/msg/GoalStatusArray",
        "RIHS01_6c1684b00f177d37438febe6e709fc4e2b0d4248dca4854946f9ed8b30cda83e",
    ),
];

/// The DDS form of a ROS type name, as rmw_zenoh's key expressions spell it:
/// `sensor_msgs/msg/LaserScan` → `sensor_msgs::msg::dds_::LaserScan_`.
pub fn dds_type_name(ros_type: &str) -> String {
    match ros_type.rsplit_once('/') {
        Some((prefix, name)) => format!("{}::dds_::{name}_", prefix.replace('/', "::")),
        None => ros_type.to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_take_the_dds_form_and_hashes_are_well_formed() {
        assert_eq!(
            dds_type_name("sensor_msgs/msg/LaserScan"),
            "sensor_msgs::msg::dds_::LaserScan_"
        );
        assert_eq!(
            dds_type_name("std_srvs/srv/Empty"),
            "std_srvs::srv::dds_::Empty_"
        );
        for (ros, hash) in JAZZY {
            let digits = hash.strip_prefix("RIHS01_").unwrap();
            assert!(
                digits.len() == 64 && digits.bytes().all(|b| b.is_ascii_hexdigit()),
                "{ros}"
            );
        }
    }
}
