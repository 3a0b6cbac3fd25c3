//! `nav_msgs`: odometry, the occupancy map and planned paths.

use serde::{Deserialize, Serialize};

use crate::{
    builtin_interfaces::Time,
    geometry_msgs::{Pose, PoseStamped, PoseWithCovariance, TwistWithCovariance},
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

/// `nav_msgs/msg/MapMetaData`: the grid's size and where cell (0, 0) lies.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct MapMetaData {
    pub map_load_time: Time,
    /// Metres per cell.
    pub resolution: f32,
    /// Cells along x.
    pub width: u32,
    /// Cells along y.
    pub height: u32,
    /// The corner of cell (0, 0) in `header.frame_id`.
    pub origin: Pose,
}
ros_message!(MapMetaData, "nav_msgs/msg/MapMetaData");

/// `nav_msgs/msg/OccupancyGrid`: row-major from the origin cell, values 0–100 (occupancy
/// probability in percent) or −1 (unknown), as map_server and slam_toolbox publish it.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct OccupancyGrid {
    pub header: Header,
    pub info: MapMetaData,
    pub data: Vec<i8>,
}
ros_message!(OccupancyGrid, "nav_msgs/msg/OccupancyGrid");

/// `nav_msgs/msg/Path`: what Nav2's planner server publishes on `/plan`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Path {
    pub header: Header,
    pub poses: Vec<PoseStamped>,
}
ros_message!(Path, "nav_msgs/msg/Path");
