//! `pernav_msgs`: our own interfaces. The `.srv` files under `msgs/srv/` are the source of
//! truth; a test checks these structs against them field for field.

use serde::{Deserialize, Serialize};

use crate::{
    RosService,
    geometry_msgs::{Point, Pose},
    ros_message,
};

/// The text of `srv/ResetEpisode.srv`, as a ROS 2 tool would read it.
pub const RESET_EPISODE_SRV: &str = include_str!("../srv/ResetEpisode.srv");

/// `pernav_msgs/srv/ResetEpisode` request: see `srv/ResetEpisode.srv`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ResetEpisodeRequest {
    pub random: bool,
    pub use_seed: bool,
    pub seed: u64,
    pub start: Pose,
    pub goal: Point,
}
ros_message!(ResetEpisodeRequest, "pernav_msgs/srv/ResetEpisode_Request");

/// `pernav_msgs/srv/ResetEpisode` response.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ResetEpisodeResponse {
    pub success: bool,
    pub message: String,
    pub episode: u32,
    pub start: Pose,
    pub goal: Point,
}
ros_message!(
    ResetEpisodeResponse,
    "pernav_msgs/srv/ResetEpisode_Response"
);

/// `pernav_msgs/srv/ResetEpisode`.
pub struct ResetEpisode;

impl RosService for ResetEpisode {
    type Request = ResetEpisodeRequest;
    type Response = ResetEpisodeResponse;
    const ROS_TYPE: &'static str = "pernav_msgs/srv/ResetEpisode";
}
