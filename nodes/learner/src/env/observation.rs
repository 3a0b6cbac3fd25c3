//! The paper's state (Sec. II-A): the scan split into 15 equal sectors, the minimum range of
//! each normalised by range_max, then goal distance and heading in the robot frame; and the
//! optional extras that make it Markov for a fixed map: the robot's velocity (it has
//! acceleration limits) and its pose and goal in the odom frame.

use pernav_msgs::{geometry_msgs::Point, nav_msgs::Odometry, sensor_msgs::LaserScan};
use serde::{Deserialize, Serialize};

/// How a sector's minimum range becomes a feature in [0, 1].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum RangeEncoding {
    /// min(r / range_scale, 1): the paper's, blind past the scale.
    Linear,
    /// 1 / (1 + r / range_scale): fine near the robot, still changing out to range_max.
    Inverse,
    /// Two features a sector: min(r / range_scale, 1) and r / range_max.
    Dual,
    /// Two features a sector: min(r / range_scale, 1), and the sector's longest range over
    /// range_max. A minimum hides a doorway behind the wall beside it; the maximum is the
    /// doorway.
    MinMax,
}

impl RangeEncoding {
    /// Features per sector.
    pub fn per_sector(self) -> usize {
        match self {
            Self::Linear | Self::Inverse => 1,
            Self::Dual | Self::MinMax => 2,
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ObservationConfig {
    /// Number of scan sectors (paper: 15).
    pub sectors: usize,
    /// Goal distances are divided by this and clipped to 1.
    pub goal_distance_scale: f64,
    /// Sector ranges are divided by this and clipped to 1 (0: by the scan's range_max).
    /// A short scale gives the network resolution where collisions are decided.
    #[serde(default)]
    pub range_scale: f64,
    /// Sector range encoding (paper: linear).
    pub range_encoding: RangeEncoding,
    /// Append the current linear and angular velocity from `/odom`'s twist, over
    /// `max_linear` and `max_angular`: the same command from another speed ends elsewhere.
    pub velocity: bool,
    /// |v| and |ω| that scale to 1 (TurtleBot3 burger's limits).
    pub max_linear: f64,
    pub max_angular: f64,
    /// Append the robot's position (over `pose_scale`), cos and sin of its yaw, and the goal's
    /// position in the odom frame: with a fixed map, what the scan cannot show (where the
    /// doorways are) becomes learnable. The paper feeds "the position of the robot".
    pub pose: bool,
    /// Metres that scale odom-frame positions to about ±1.
    pub pose_scale: f64,
    /// Append the heading and distance (robot frame) of a waypoint `waypoint_lookahead`
    /// metres along the shortest path to the goal through the map's free space: what a
    /// global planner hands a local controller. Needs the world file (as geodesic progress).
    pub waypoint: bool,
    pub waypoint_lookahead: f64,
    /// The network sees the last `history` observations and the `history` − 1 actions
    /// between them ([`super::History`]; 1: the current observation only).
    #[serde(default = "one")]
    pub history: usize,
    /// Append, in this many sectors around the robot, how much of its own odometry trail
    /// toward the current goal lies within `trail_radius` ([`super::Trail`]; 0: none). A
    /// memory of where it has been for a policy with no map: no obstacle is in it.
    pub trail: usize,
    pub trail_radius: f64,
    /// Append a `scan_memory` × `scan_memory` grid of `scan_memory_cell` squares around the
    /// robot, turned with it, of what the lidar has hit toward the current goal
    /// ([`super::ScanMemory`]; 0: none): walls out of sight now, remembered from the robot's
    /// own scans. No map is handed to it.
    pub scan_memory: usize,
    pub scan_memory_cell: f64,
    /// Append the nearest `tracks` movers the tracker follows from the scan (0: none), each
    /// as (present, x, y, vx, vy) in the robot's frame: positions over `tracks_range`,
    /// velocities over `max_linear`; absent ones all zero. What a policy needs to predict
    /// movers, not only to see them ([`super::tracker`]; the static map tells movers from
    /// walls, as for the shield's `movers`).
    pub tracks: usize,
    /// Tracks further than this are left out, metres.
    pub tracks_range: f64,
}

/// Features per tracked mover in the observation.
pub const TRACK_FEATURES: usize = 5;

fn one() -> usize {
    1
}

/// The most observations a policy may stack.
pub const MAX_HISTORY: usize = 32;

impl Default for ObservationConfig {
    fn default() -> Self {
        Self {
            sectors: 15,
            goal_distance_scale: 5.0,
            range_scale: 0.0,
            range_encoding: RangeEncoding::Linear,
            velocity: false,
            max_linear: 0.22,
            max_angular: 2.84,
            pose: false,
            pose_scale: 3.0,
            waypoint: false,
            waypoint_lookahead: 0.5,
            history: 1,
            trail: 0,
            trail_radius: 1.5,
            scan_memory: 0,
            scan_memory_cell: 0.5,
            tracks: 0,
            tracks_range: 3.5,
        }
    }
}

impl ObservationConfig {
    /// The network input: [`Self::frame_dim`] per stacked observation, and two (v, ω) per
    /// action between them.
    pub fn dim(&self) -> usize {
        let k = self.history.max(1);
        self.frame_dim() * k + 2 * (k - 1)
    }

    /// One observation: sector features + goal distance + goal heading (+ v, ω) (+ x, y,
    /// cos, sin, goal x, y) (+ waypoint heading, distance) (+ trail sectors) (+ the scan
    /// memory's squares) (+ the tracks).
    pub fn frame_dim(&self) -> usize {
        self.sectors * self.range_encoding.per_sector()
            + 2
            + if self.velocity { 2 } else { 0 }
            + if self.pose { 6 } else { 0 }
            + if self.waypoint { 2 } else { 0 }
            + self.trail
            + self.scan_memory * self.scan_memory
            + self.tracks * TRACK_FEATURES
    }

    /// The tracks' features: the nearest `self.tracks` within `tracks_range`, nearest first.
    pub fn track_features(&self, tracks: &[super::tracker::RelativeTrack]) -> Vec<f32> {
        let mut near: Vec<&super::tracker::RelativeTrack> = tracks
            .iter()
            .filter(|t| t.position[0].hypot(t.position[1]) <= self.tracks_range)
            .collect();
        let distance = |t: &&super::tracker::RelativeTrack| t.position[0].hypot(t.position[1]);
        near.sort_by(|a, b| distance(a).total_cmp(&distance(b)));
        let mut out = vec![0.0; self.tracks * TRACK_FEATURES];
        for (slot, t) in out.chunks_mut(TRACK_FEATURES).zip(near) {
            slot.copy_from_slice(&[
                1.0,
                (t.position[0] / self.tracks_range) as f32,
                (t.position[1] / self.tracks_range) as f32,
                (t.velocity[0] / self.max_linear) as f32,
                (t.velocity[1] / self.max_linear) as f32,
            ]);
        }
        out
    }

    /// # Errors
    /// The first unusable field, named.
    pub fn validate(&self) -> Result<(), String> {
        let positive = |name: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(format!(
                    "parameter `observation.{name}`: must be positive, got {v}"
                ))
            }
        };
        if self.sectors == 0 || self.sectors > 4096 {
            return Err("parameter `observation.sectors`: must be in 1..=4096".into());
        }
        positive("goal_distance_scale", self.goal_distance_scale)?;
        if !(self.range_scale >= 0.0 && self.range_scale.is_finite()) {
            return Err(
                "parameter `observation.range_scale`: must be a finite number, 0 or more".into(),
            );
        }
        positive("max_linear", self.max_linear)?;
        positive("max_angular", self.max_angular)?;
        positive("pose_scale", self.pose_scale)?;
        if !(1..=MAX_HISTORY).contains(&self.history) {
            return Err(format!(
                "parameter `observation.history`: must be in 1..={MAX_HISTORY}, got {}",
                self.history
            ));
        }
        if self.trail > 64 {
            return Err(format!(
                "parameter `observation.trail`: must be in 0..=64, got {}",
                self.trail
            ));
        }
        positive("trail_radius", self.trail_radius)?;
        if self.scan_memory > 16 {
            return Err(format!(
                "parameter `observation.scan_memory`: must be in 0..=16, got {}",
                self.scan_memory
            ));
        }
        positive("scan_memory_cell", self.scan_memory_cell)?;
        if self.tracks > 16 {
            return Err(format!(
                "parameter `observation.tracks`: must be in 0..=16, got {}",
                self.tracks
            ));
        }
        positive("tracks_range", self.tracks_range)?;
        positive("waypoint_lookahead", self.waypoint_lookahead)
    }
}

/// One observation, plus the raw quantities reward and termination need.
#[derive(Clone, Debug, PartialEq)]
pub struct Observation {
    /// The network input, `[sectors + 2]`.
    pub features: Vec<f32>,
    /// Smallest valid range in the scan, metres (`-inf` readings count as 0).
    pub min_range: f64,
    /// Distance from the robot to the goal, metres.
    pub goal_distance: f64,
    /// The distance progress is measured in: `goal_distance`, or the path distance through
    /// free space when the rollout has a map (`reward.progress_metric: geodesic`).
    pub progress_distance: f64,
    /// Goal bearing in the robot frame, rad in (-π, π].
    pub goal_heading: f64,
}

/// Why a scan or odometry message cannot be used.
#[derive(Debug, PartialEq, thiserror::Error)]
pub enum ObservationError {
    #[error("scan has {beams} ranges, fewer than the {sectors} sectors")]
    TooFewBeams { beams: usize, sectors: usize },
    #[error("scan range_max {0} is not a positive finite number")]
    BadRangeMax(f32),
    #[error("odometry pose is not finite")]
    BadPose,
    #[error("odometry twist is not finite")]
    BadTwist,
    #[error("observation.waypoint needs the world's map, and none was loaded")]
    NoMap,
}

impl Observation {
    /// # Errors
    /// A scan with fewer beams than sectors or a bad range_max, or a non-finite pose.
    pub fn new(
        scan: &LaserScan,
        odom: &Odometry,
        goal: Point,
        config: &ObservationConfig,
    ) -> Result<Self, ObservationError> {
        Self::with_map(scan, odom, goal, config, None)
    }

    /// As [`Observation::new`], with the path distances to `goal` the waypoint feature and
    /// geodesic progress need.
    ///
    /// # Errors
    /// As [`Observation::new`], and [`ObservationError::NoMap`] for a waypoint without one.
    pub fn with_map(
        scan: &LaserScan,
        odom: &Odometry,
        goal: Point,
        config: &ObservationConfig,
        route: Option<&super::Route>,
    ) -> Result<Self, ObservationError> {
        let n = scan.ranges.len();
        if n < config.sectors || config.sectors == 0 {
            return Err(ObservationError::TooFewBeams {
                beams: n,
                sectors: config.sectors,
            });
        }
        if !(scan.range_max.is_finite() && scan.range_max > 0.0) {
            return Err(ObservationError::BadRangeMax(scan.range_max));
        }
        let range_max = f64::from(scan.range_max);
        // REP 117: +inf = nothing within range_max, -inf = closer than range_min, NaN = no reading.
        let clean = |r: f32| -> Option<f64> {
            if r.is_nan() {
                None
            } else if r == f32::NEG_INFINITY {
                Some(0.0)
            } else {
                Some(f64::from(r).min(range_max))
            }
        };
        let scale = if config.range_scale > 0.0 {
            config.range_scale
        } else {
            range_max
        };
        let mut features = Vec::with_capacity(config.frame_dim());
        let mut min_range = range_max;
        for s in 0..config.sectors {
            let (lo, hi) = (s * n / config.sectors, (s + 1) * n / config.sectors);
            let readings = || scan.ranges[lo..hi].iter().filter_map(|&r| clean(r));
            let sector_min = readings().fold(range_max, f64::min);
            min_range = min_range.min(sector_min);
            match config.range_encoding {
                RangeEncoding::Linear => features.push((sector_min / scale).min(1.0) as f32),
                RangeEncoding::Inverse => features.push((1.0 / (1.0 + sector_min / scale)) as f32),
                RangeEncoding::Dual => {
                    features.push((sector_min / scale).min(1.0) as f32);
                    features.push((sector_min / range_max).min(1.0) as f32);
                }
                RangeEncoding::MinMax => {
                    // A sector with no reading is open, as for its minimum.
                    let sector_max = readings().reduce(f64::max).unwrap_or(range_max);
                    features.push((sector_min / scale).min(1.0) as f32);
                    features.push((sector_max / range_max).min(1.0) as f32);
                }
            }
        }
        let pose = &odom.pose.pose;
        let (x, y, yaw) = (pose.position.x, pose.position.y, pose.orientation.yaw());
        if !(x.is_finite() && y.is_finite() && yaw.is_finite()) {
            return Err(ObservationError::BadPose);
        }
        // goal_in_robot = robot_from_world * goal_in_world
        let (dx, dy) = (goal.x - x, goal.y - y);
        let goal_distance = dx.hypot(dy);
        let goal_heading = sim_stub::kinematics::wrap_angle(dy.atan2(dx) - yaw);
        features.push((goal_distance / config.goal_distance_scale).min(1.0) as f32);
        features.push((goal_heading / std::f64::consts::PI) as f32);
        if config.velocity {
            let twist = &odom.twist.twist;
            let (v, w) = (twist.linear.x, twist.angular.z);
            if !(v.is_finite() && w.is_finite()) {
                return Err(ObservationError::BadTwist);
            }
            features.push((v / config.max_linear).clamp(-1.0, 1.0) as f32);
            features.push((w / config.max_angular).clamp(-1.0, 1.0) as f32);
        }
        if config.pose {
            if !(goal.x.is_finite() && goal.y.is_finite()) {
                return Err(ObservationError::BadPose);
            }
            let s = config.pose_scale;
            let clip = |v: f64| (v / s).clamp(-2.0, 2.0) as f32;
            features.extend([
                clip(x),
                clip(y),
                yaw.cos() as f32,
                yaw.sin() as f32,
                clip(goal.x),
                clip(goal.y),
            ]);
        }
        let progress_distance = route.map_or(goal_distance, |f| f.at([x, y]));
        if config.waypoint {
            let route = route.ok_or(ObservationError::NoMap)?;
            let w = route.waypoint([x, y], config.waypoint_lookahead);
            let (dx, dy) = (w[0] - x, w[1] - y);
            let heading = sim_stub::kinematics::wrap_angle(dy.atan2(dx) - yaw);
            features.push((heading / std::f64::consts::PI) as f32);
            features.push((dx.hypot(dy) / config.waypoint_lookahead).min(1.0) as f32);
        }
        Ok(Self {
            features,
            min_range,
            goal_distance,
            progress_distance,
            goal_heading,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use pernav_msgs::geometry_msgs::Pose;

    fn scan(ranges: Vec<f32>) -> LaserScan {
        LaserScan {
            ranges,
            range_max: 3.5,
            range_min: 0.12,
            ..Default::default()
        }
    }

    #[test]
    fn sector_minima_and_goal_in_robot_frame() {
        let mut ranges = vec![f32::INFINITY; 30];
        ranges[3] = 1.75; // sector 1 (beams 2..4)
        ranges[29] = f32::NEG_INFINITY; // sector 14: closer than range_min
        ranges[10] = f32::NAN; // ignored
        let mut odom = Odometry::default();
        odom.pose.pose = Pose::planar(1.0, 1.0, std::f64::consts::FRAC_PI_2);
        let o = Observation::new(
            &scan(ranges),
            &odom,
            Point {
                x: 1.0,
                y: 3.0,
                z: 0.0,
            },
            &ObservationConfig::default(),
        )
        .unwrap();
        assert_eq!(o.features.len(), 17);
        assert_eq!(o.features[0], 1.0);
        assert_eq!(o.features[1], 0.5);
        assert_eq!(o.features[5], 1.0);
        assert_eq!(o.features[14], 0.0);
        assert_eq!(o.min_range, 0.0);
        // Goal 2 m straight ahead (robot faces +y).
        assert!((o.goal_distance - 2.0).abs() < 1e-12 && o.goal_heading.abs() < 1e-12);
        assert!((o.features[15] - 0.4).abs() < 1e-6);
    }

    #[test]
    fn velocity_pose_and_range_encodings_extend_the_state() {
        let mut ranges = vec![f32::INFINITY; 30];
        ranges[0] = 0.5;
        let mut odom = Odometry::default();
        odom.pose.pose = Pose::planar(1.5, -3.0, 0.0);
        odom.twist.twist.linear.x = 0.11;
        odom.twist.twist.angular.z = -2.84;
        let goal = Point {
            x: 3.0,
            y: 0.0,
            z: 0.0,
        };
        let c = ObservationConfig {
            range_scale: 1.0,
            range_encoding: RangeEncoding::Dual,
            velocity: true,
            pose: true,
            ..Default::default()
        };
        let o = Observation::new(&scan(ranges.clone()), &odom, goal, &c).unwrap();
        assert_eq!(o.features.len(), c.dim());
        assert_eq!(c.dim(), 30 + 2 + 2 + 6);
        // Sector 0: 0.5 over 1 m, and over range_max 3.5 m.
        assert_eq!(o.features[0], 0.5);
        assert!((o.features[1] - 0.5 / 3.5).abs() < 1e-6);
        assert_eq!(o.features[2..4], [1.0, 1.0]);
        assert_eq!(o.features[32..34], [0.5, -1.0]);
        assert_eq!(o.features[34..], [0.5, -1.0, 1.0, 0.0, 1.0, 0.0]);
        let inverse = ObservationConfig {
            range_encoding: RangeEncoding::Inverse,
            ..c
        };
        let o = Observation::new(&scan(ranges), &odom, goal, &inverse).unwrap();
        assert!((o.features[0] - 1.0 / 1.5).abs() < 1e-6);
        assert!((o.features[1] - 1.0 / 4.5).abs() < 1e-6);
        // A doorway in sector 1's beams: its minimum is the wall, its maximum the opening.
        let mut ranges = vec![1.0_f32; 30];
        ranges[2] = 3.0;
        ranges[3] = f32::NAN;
        ranges[4..6].fill(f32::NAN);
        let minmax = ObservationConfig {
            sectors: 3,
            range_encoding: RangeEncoding::MinMax,
            velocity: false,
            pose: false,
            ..c
        };
        let o = Observation::new(&scan(ranges.clone()), &odom, goal, &minmax).unwrap();
        assert_eq!(minmax.dim(), 3 * 2 + 2);
        assert_eq!(o.features[..2], [1.0, 3.0 / 3.5]);
        assert_eq!(o.features[2..6], [1.0, 1.0 / 3.5, 1.0, 1.0 / 3.5]);
        // A sector of no readings is open, its minimum and its maximum alike.
        ranges[10..20].fill(f32::NAN);
        let o = Observation::new(&scan(ranges), &odom, goal, &minmax).unwrap();
        assert_eq!(o.features[2..4], [1.0, 1.0]);
        let mut bad = odom.clone();
        bad.twist.twist.angular.z = f64::NAN;
        assert_eq!(
            Observation::new(&scan(vec![1.0; 30]), &bad, goal, &inverse),
            Err(ObservationError::BadTwist)
        );
    }

    #[test]
    fn bad_messages_are_errors() {
        let c = ObservationConfig::default();
        assert!(
            Observation::new(
                &scan(vec![1.0; 3]),
                &Odometry::default(),
                Point::default(),
                &c
            )
            .is_err()
        );
        let mut s = scan(vec![1.0; 30]);
        s.range_max = f32::NAN;
        assert!(Observation::new(&s, &Odometry::default(), Point::default(), &c).is_err());
    }
}
