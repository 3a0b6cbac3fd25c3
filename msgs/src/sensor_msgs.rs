//! `sensor_msgs`: the lidar scan.

use serde::{Deserialize, Serialize};

use crate::{ros_message, std_msgs::Header};

/// `sensor_msgs/msg/LaserScan`. REP 117: a beam with no return is `+inf`, one closer than
/// `range_min` is `-inf`, an invalid reading is NaN.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct LaserScan {
    pub header: Header,
    pub angle_min: f32,
    pub angle_max: f32,
    pub angle_increment: f32,
    pub time_increment: f32,
    pub scan_time: f32,
    pub range_min: f32,
    pub range_max: f32,
    pub ranges: Vec<f32>,
    pub intensities: Vec<f32>,
}
ros_message!(LaserScan, "sensor_msgs/msg/LaserScan");

/// `sensor_msgs/msg/CompressedImage`: here only as a field of `visualization_msgs/msg/Marker`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct CompressedImage {
    pub header: Header,
    pub format: String,
    pub data: Vec<u8>,
}
ros_message!(CompressedImage, "sensor_msgs/msg/CompressedImage");
