//! `pernav_msgs`: our own interfaces. The `.srv` and `.msg` files under `msgs/` are the
//! source of truth; a test checks these structs against them field for field.

use serde::{Deserialize, Serialize};

use crate::{
    RosService,
    geometry_msgs::{Point, Pose},
    ros_message,
    std_msgs::Header,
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
    pub control_period: f64,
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
    pub new_map: bool,
    pub control_period: f64,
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

/// The text of `msg/TransitionBatch.msg`.
pub const TRANSITION_BATCH_MSG: &str = include_str!("../msg/TransitionBatch.msg");
/// The text of `msg/Weights.msg`.
pub const WEIGHTS_MSG: &str = include_str!("../msg/Weights.msg");

/// `pernav_msgs/msg/TransitionBatch`: an Ape-X actor's transitions (see the .msg file).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TransitionBatch {
    pub header: Header,
    pub actor: String,
    pub weights_version: u32,
    pub env_steps: u32,
    pub observation_dim: u32,
    pub observations: Vec<f32>,
    pub actions: Vec<i32>,
    pub rewards: Vec<f32>,
    pub steps: Vec<u8>,
    pub next_observations: Vec<f32>,
    pub terminals: Vec<bool>,
    pub priorities: Vec<f32>,
    pub episode_returns: Vec<f32>,
    pub episode_steps: Vec<u32>,
    pub episode_outcomes: Vec<u8>,
}
ros_message!(TransitionBatch, "pernav_msgs/msg/TransitionBatch");

/// `pernav_msgs/msg/Weights`: the learner's Q-network for the actors (see the .msg file).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Weights {
    pub header: Header,
    pub version: u32,
    pub updates: u64,
    pub backlog: u64,
    pub names: Vec<String>,
    pub ranks: Vec<u8>,
    pub shapes: Vec<i64>,
    pub values: Vec<f32>,
}
ros_message!(Weights, "pernav_msgs/msg/Weights");
