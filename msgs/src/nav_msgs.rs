//! `nav_msgs`: odometry.

use serde::{Deserialize, Serialize};

use crate::{
    geometry_msgs::{PoseWithCovariance, TwistWithCovariance},
    ros_message,
    std_msgs::Header,
};

/// `nav_msgs/msg/Odometry`: pose in `header.frame_id`, twist in `child_frame_id`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Odometry {
    pub header: Header,
    pub child_frame_id: String,
    pub pose: PoseWithCovariance,
    pub twist: TwistWithCovariance,
}
ros_message!(Odometry, "nav_msgs/msg/Odometry");
