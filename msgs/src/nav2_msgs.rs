//! `nav2_msgs`: the two actions a Nav2 user sends a controller (`NavigateToPose` from RViz or
//! nav2_simple_commander, `FollowPath` from bt_navigator) and the speed limit the costmap
//! filters publish. Fields as Nav2 1.3 (Jazzy) and 1.4 (Kilted) define them; the type
//! hashes are the same in both (constants are not hashed).

use serde::{Deserialize, Serialize};

use crate::{
    RosAction,
    builtin_interfaces::Duration,
    geometry_msgs::PoseStamped,
    nav_msgs::Path,
    ros_message,
    std_msgs::{Empty, Header},
};

/// `nav2_msgs/action/NavigateToPose` goal. `behavior_tree` names a tree bt_navigator would
/// run; a learned policy has none, so it is ignored.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct NavigateToPoseGoal {
    pub pose: PoseStamped,
    pub behavior_tree: String,
}
ros_message!(NavigateToPoseGoal, "nav2_msgs/action/NavigateToPose_Goal");

/// `nav2_msgs/action/NavigateToPose` result.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct NavigateToPoseResult {
    pub error_code: u16,
    pub error_msg: String,
}
ros_message!(
    NavigateToPoseResult,
    "nav2_msgs/action/NavigateToPose_Result"
);

impl NavigateToPoseResult {
    pub const NONE: u16 = 0;
    pub const UNKNOWN: u16 = 9000;
    pub const FAILED_TO_LOAD_BEHAVIOR_TREE: u16 = 9001;
    pub const TF_ERROR: u16 = 9002;
    pub const TIMEOUT: u16 = 9003;
}

/// `nav2_msgs/action/NavigateToPose` feedback.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct NavigateToPoseFeedback {
    pub current_pose: PoseStamped,
    pub navigation_time: Duration,
    pub estimated_time_remaining: Duration,
    pub number_of_recoveries: i16,
    pub distance_remaining: f32,
}
ros_message!(
    NavigateToPoseFeedback,
    "nav2_msgs/action/NavigateToPose_Feedback"
);

/// `nav2_msgs/action/NavigateToPose`.
pub struct NavigateToPose;

impl RosAction for NavigateToPose {
    type Goal = NavigateToPoseGoal;
    type Result = NavigateToPoseResult;
    type Feedback = NavigateToPoseFeedback;
    const ROS_TYPE: &'static str = "nav2_msgs/action/NavigateToPose";
}

/// `nav2_msgs/action/FollowPath` goal: the path a planner made, and the plugin names
/// controller_server would pick by (one policy here: ids other than empty are refused).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct FollowPathGoal {
    pub path: Path,
    pub controller_id: String,
    pub goal_checker_id: String,
    pub progress_checker_id: String,
}
ros_message!(FollowPathGoal, "nav2_msgs/action/FollowPath_Goal");

/// `nav2_msgs/action/FollowPath` result.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct FollowPathResult {
    pub result: Empty,
    pub error_code: u16,
    pub error_msg: String,
}
ros_message!(FollowPathResult, "nav2_msgs/action/FollowPath_Result");

impl FollowPathResult {
    pub const NONE: u16 = 0;
    pub const UNKNOWN: u16 = 100;
    pub const INVALID_CONTROLLER: u16 = 101;
    pub const TF_ERROR: u16 = 102;
    pub const INVALID_PATH: u16 = 103;
    pub const PATIENCE_EXCEEDED: u16 = 104;
    pub const FAILED_TO_MAKE_PROGRESS: u16 = 105;
    pub const NO_VALID_CONTROL: u16 = 106;
    pub const CONTROLLER_TIMED_OUT: u16 = 107;
}

/// `nav2_msgs/action/FollowPath` feedback.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct FollowPathFeedback {
    pub distance_to_goal: f32,
    pub speed: f32,
}
ros_message!(FollowPathFeedback, "nav2_msgs/action/FollowPath_Feedback");

/// `nav2_msgs/action/FollowPath`.
pub struct FollowPath;

impl RosAction for FollowPath {
    type Goal = FollowPathGoal;
    type Result = FollowPathResult;
    type Feedback = FollowPathFeedback;
    const ROS_TYPE: &'static str = "nav2_msgs/action/FollowPath";
}

/// `nav2_msgs/msg/SpeedLimit`: `percentage` true, `speed_limit` is percent of the top speed;
/// false, m/s. 0 lifts the limit.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SpeedLimit {
    pub header: Header,
    pub percentage: bool,
    pub speed_limit: f64,
}
ros_message!(SpeedLimit, "nav2_msgs/msg/SpeedLimit");

impl SpeedLimit {
    /// What Nav2 sends to lift the limit.
    pub const NO_SPEED_LIMIT: f64 = 0.0;
}
