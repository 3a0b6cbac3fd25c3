//! The simulator's state as ROS 2 messages. Shared by the node and by the learner's
//! in-process transport, so both see byte-identical scans and odometry.

use pernav_msgs::{
    builtin_interfaces::Time,
    geometry_msgs::{Point, Pose, PoseStamped, PoseWithCovariance, Twist, TwistWithCovariance},
    nav_msgs::Odometry,
    sensor_msgs::LaserScan,
    std_msgs::Header,
};

use crate::{Simulator, kinematics::Pose2};

/// Frame ids of the published messages.
#[derive(Clone, Debug)]
pub struct Frames {
    pub odom: String,
    pub base: String,
    pub scan: String,
}

impl Default for Frames {
    fn default() -> Self {
        Self {
            odom: "odom".into(),
            base: "base_footprint".into(),
            scan: "base_scan".into(),
        }
    }
}

pub fn stamp(sim: &Simulator) -> Time {
    Time::from_nanos(sim.time_ns())
}

/// A LaserScan of the current pose; `ranges` is scratch reused between calls.
pub fn scan(sim: &mut Simulator, frames: &Frames, scan_time: f32) -> LaserScan {
    let spec = sim.lidar().spec.clone();
    let mut ranges = Vec::with_capacity(spec.beams as usize);
    sim.scan_into(&mut ranges);
    LaserScan {
        header: Header::new(stamp(sim), frames.scan.clone()),
        angle_min: spec.angle_min as f32,
        angle_max: spec.angle_max() as f32,
        angle_increment: spec.angle_increment() as f32,
        time_increment: 0.0,
        scan_time,
        range_min: spec.range_min as f32,
        range_max: spec.range_max as f32,
        ranges,
        intensities: Vec::new(),
    }
}

pub fn pose(p: Pose2) -> Pose {
    Pose::planar(p.x, p.y, p.yaw)
}

/// Odometry: pose in `odom`, twist in `base_footprint` (ground truth, zero covariance).
pub fn odometry(sim: &Simulator, frames: &Frames) -> Odometry {
    let v = sim.velocity();
    Odometry {
        header: Header::new(stamp(sim), frames.odom.clone()),
        child_frame_id: frames.base.clone(),
        pose: PoseWithCovariance {
            pose: pose(sim.pose()),
            covariance: [0.0; 36],
        },
        twist: TwistWithCovariance {
            twist: Twist::planar(v.linear, v.angular),
            covariance: [0.0; 36],
        },
    }
}

/// The current episode's goal, as RViz's "2D Goal Pose" would publish it.
pub fn goal(sim: &Simulator, frames: &Frames) -> PoseStamped {
    let g = sim.episode().goal;
    PoseStamped {
        header: Header::new(stamp(sim), frames.odom.clone()),
        pose: Pose {
            position: Point {
                x: g[0],
                y: g[1],
                z: 0.0,
            },
            ..Pose::default()
        },
    }
}
