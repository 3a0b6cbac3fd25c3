//! The paper's state (Sec. II-A): the scan split into 15 equal sectors, the minimum range of
//! each normalised by range_max, then goal distance and heading in the robot frame.

use pernav_msgs::{geometry_msgs::Point, nav_msgs::Odometry, sensor_msgs::LaserScan};
use serde::{Deserialize, Serialize};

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
}

impl Default for ObservationConfig {
    fn default() -> Self {
        Self {
            sectors: 15,
            goal_distance_scale: 5.0,
            range_scale: 0.0,
        }
    }
}

impl ObservationConfig {
    /// sectors + goal distance + goal heading.
    pub fn dim(&self) -> usize {
        self.sectors + 2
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
        let mut features = Vec::with_capacity(config.dim());
        let mut min_range = range_max;
        for s in 0..config.sectors {
            let (lo, hi) = (s * n / config.sectors, (s + 1) * n / config.sectors);
            let sector_min = scan.ranges[lo..hi]
                .iter()
                .filter_map(|&r| clean(r))
                .fold(range_max, f64::min);
            min_range = min_range.min(sector_min);
            features.push((sector_min / scale).min(1.0) as f32);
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
        Ok(Self {
            features,
            min_range,
            goal_distance,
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
