//! Where the robot has been toward its goal, from odometry alone: a lidar-only policy's
//! memory of the rooms it has already tried. It is not a map: no obstacle is in it, only
//! the robot's own positions, as Bug-style planners remember their hit points.

use pernav_msgs::nav_msgs::Odometry;

use super::ObservationConfig;

/// The positions of the last few steps are left out: the path just driven is always right
/// behind the robot, and would only say so.
pub const RECENT: usize = 8;
/// Positions kept; past this the oldest go (about four minutes at 0.25 s a step).
pub const MAX_POINTS: usize = 1024;
/// A sector's weighted count that maps to 1 − 1/e: about 10 positions at half the radius,
/// one pass at top speed across it.
const SCALE: f64 = 5.0;

/// One episode's (or one goal's) positions in the odom frame, oldest first.
#[derive(Clone, Debug, Default)]
pub struct Trail {
    points: std::collections::VecDeque<[f64; 2]>,
}

impl Trail {
    /// The robot was at `(x, y)` (odom frame).
    pub fn push(&mut self, x: f64, y: f64) {
        if self.points.len() == MAX_POINTS {
            self.points.pop_front();
        }
        self.points.push_back([x, y]);
    }

    /// Adds the robot's position from `odom` and returns the trail sectors
    /// `config` asks for around its pose: the observation frame's last features.
    pub fn observe(&mut self, odom: &Odometry, config: &ObservationConfig) -> Vec<f32> {
        let pose = &odom.pose.pose;
        let (x, y) = (pose.position.x, pose.position.y);
        self.push(x, y);
        let yaw = pose.orientation.yaw();
        self.features(x, y, yaw, config.trail, config.trail_radius)
    }

    /// For each of `sectors` equal sectors around the robot at `(x, y, yaw)` (the first from
    /// −π, behind it, counter-clockwise, as a 360° scan's), how much of the trail lies
    /// there within `radius`: each earlier position weighs 1 − d / radius, and the sum w
    /// becomes 1 − exp(−w / 5), 0 where the robot has not been.
    pub fn features(&self, x: f64, y: f64, yaw: f64, sectors: usize, radius: f64) -> Vec<f32> {
        if sectors == 0 {
            return vec![];
        }
        let mut weight = vec![0.0f64; sectors];
        for (bearing, w) in self.near(x, y, radius) {
            let bearing = sim_stub::kinematics::wrap_angle(bearing - yaw);
            let at = (bearing + std::f64::consts::PI) / std::f64::consts::TAU * sectors as f64;
            weight[(at as usize).min(sectors - 1)] += w;
        }
        weight
            .into_iter()
            .map(|w| (1.0 - (-w / SCALE).exp()) as f32)
            .collect()
    }

    /// How densely the trail covers the robot's last position, in [0, 1): the features'
    /// measure over one sector of 360° (the `reward.revisit` term's count).
    pub fn revisited(&self, radius: f64) -> f64 {
        let Some(&[x, y]) = self.points.back() else {
            return 0.0;
        };
        let w: f64 = self.near(x, y, radius).map(|(_, w)| w).sum();
        1.0 - (-w / SCALE).exp()
    }

    /// The earlier positions (all but the last [`RECENT`]) within `radius` of `(x, y)`:
    /// each one's bearing (odom frame) and weight 1 − d / radius.
    fn near(&self, x: f64, y: f64, radius: f64) -> impl Iterator<Item = (f64, f64)> + '_ {
        let older = self.points.len().saturating_sub(RECENT);
        self.points.iter().take(older).filter_map(move |p| {
            let (dx, dy) = (p[0] - x, p[1] - y);
            let d = dx.hypot(dy);
            (d < radius).then(|| (dy.atan2(dx), 1.0 - d / radius))
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn driven(points: &[[f64; 2]]) -> Trail {
        let mut t = Trail::default();
        for p in points {
            t.push(p[0], p[1]);
        }
        t
    }

    #[test]
    fn a_fresh_trail_and_the_last_steps_weigh_nothing() {
        assert_eq!(
            Trail::default().features(0.0, 0.0, 0.0, 4, 1.5),
            vec![0.0; 4]
        );
        let recent: Vec<[f64; 2]> = (0..RECENT).map(|k| [-0.05 * k as f64, 0.0]).collect();
        assert_eq!(
            driven(&recent).features(0.0, 0.0, 0.0, 4, 1.5),
            vec![0.0; 4]
        );
    }

    #[test]
    fn earlier_positions_show_in_the_sector_they_lie_in_robot_frame() {
        // Twenty positions 0.5 m to the north-east, then RECENT more where the robot stands.
        let (d, ne) = (0.5, std::f64::consts::FRAC_PI_4);
        let mut points = vec![[d * ne.cos(), d * ne.sin()]; 20];
        points.extend(vec![[0.0, 0.0]; RECENT]);
        let t = driven(&points);
        let w = 20.0 * (1.0 - d / 1.5);
        let seen = (1.0 - (-w / 5.0f64).exp()) as f32;
        // Sectors of 4: [−π, −π/2), [−π/2, 0), [0, π/2), [π/2, π) in the robot frame.
        // Facing east the trail is ahead and to the left; facing north, ahead and to the
        // right; facing west, behind and to the right.
        assert_eq!(t.features(0.0, 0.0, 0.0, 4, 1.5), vec![0.0, 0.0, seen, 0.0]);
        assert_eq!(
            t.features(0.0, 0.0, 2.0 * ne, 4, 1.5),
            vec![0.0, seen, 0.0, 0.0]
        );
        assert_eq!(
            t.features(0.0, 0.0, 4.0 * ne, 4, 1.5),
            vec![seen, 0.0, 0.0, 0.0]
        );
        // Out of the radius, nothing.
        assert_eq!(t.features(0.0, 0.0, 0.0, 4, 0.5), vec![0.0; 4]);
        // Farther away it weighs less.
        assert!(t.features(-0.5, 0.0, 0.0, 4, 1.5)[2] < seen);
    }

    #[test]
    fn revisited_counts_the_earlier_positions_around_the_last_one() {
        let mut t = Trail::default();
        assert_eq!(t.revisited(1.5), 0.0);
        // A straight run: every earlier position is behind by more than the radius or
        // among the last RECENT.
        for k in 0..40 {
            t.push(0.2 * f64::from(k), 0.0);
        }
        assert_eq!(t.revisited(1.5), 0.0);
        // Back to where it started: the first positions count, nearer ones more.
        t.push(0.0, 0.0);
        let w: f64 = (0..8).map(|k| 1.0 - 0.2 * f64::from(k) / 1.5).sum();
        let expected = 1.0 - (-w / 5.0f64).exp();
        assert!((t.revisited(1.5) - expected).abs() < 1e-12);
        // It is what the features sum in one sector.
        let one = f64::from(t.features(0.0, 0.0, 0.0, 1, 1.5)[0]);
        assert!((t.revisited(1.5) - one).abs() < 1e-6);
    }

    #[test]
    fn the_oldest_positions_go_past_the_limit() {
        let mut t = driven(&vec![[0.0, 0.5]; MAX_POINTS]);
        for _ in 0..MAX_POINTS {
            t.push(5.0, 5.0);
        }
        assert_eq!(t.features(0.0, 0.0, 0.0, 4, 1.5), vec![0.0; 4]);
    }
}
