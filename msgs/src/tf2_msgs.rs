//! `tf2_msgs`: what `/tf` and `/tf_static` carry.

use serde::{Deserialize, Serialize};

use crate::{geometry_msgs::TransformStamped, ros_message};

/// `tf2_msgs/msg/TFMessage`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TFMessage {
    pub transforms: Vec<TransformStamped>,
}
ros_message!(TFMessage, "tf2_msgs/msg/TFMessage");
