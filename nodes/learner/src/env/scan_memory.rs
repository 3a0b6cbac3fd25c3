//! What the lidar has hit toward the current goal, kept in the odom frame and seen as a
//! coarse grid around the robot: a lidar-only policy's memory of the walls it has passed,
//! as a rolling local costmap is Nav2's. It is built from the robot's own scans and
//! odometry alone; no map is handed to it.

use std::collections::{HashSet, VecDeque};

use pernav_msgs::{nav_msgs::Odometry, sensor_msgs::LaserScan};

use super::ObservationConfig;

/// Hits are kept once per square of this edge, metres (the planners' grid).
const DEDUP: f64 = 0.05;
/// Hits kept; past this the oldest go (about 200 m of wall at one per 5 cm).
pub const MAX_HITS: usize = 4096;
/// A cell's hit count that maps to 1 − 1/e: a wall across a 0.5 m cell leaves about ten.
const SCALE: f64 = 3.0;

/// Where each real return of `scan` lies, seen from `(x, y, yaw)` (the lidar at the
/// robot's centre), in that pose's frame: beams with no return (±inf, NaN) or outside
/// `[range_min, range_max)` hit nothing.
pub fn returns(scan: &LaserScan, x: f64, y: f64, yaw: f64) -> impl Iterator<Item = [f64; 2]> + '_ {
    scan.ranges
        .iter()
        .enumerate()
        .filter(|(_, r)| r.is_finite() && **r >= scan.range_min && **r < scan.range_max)
        .map(move |(k, &r)| {
            let angle =
                yaw + f64::from(scan.angle_min) + k as f64 * f64::from(scan.angle_increment);
            [
                x + f64::from(r) * angle.cos(),
                y + f64::from(r) * angle.sin(),
            ]
        })
}

/// One goal's lidar hits in the odom frame, oldest first.
#[derive(Clone, Debug, Default)]
pub struct ScanMemory {
    hits: VecDeque<[f64; 2]>,
    seen: HashSet<(i64, i64)>,
}

impl ScanMemory {
    /// Keeps the obstacle at `(x, y)` (odom frame) unless one in the same square is kept.
    pub fn push(&mut self, x: f64, y: f64) {
        let key = ((x / DEDUP).floor() as i64, (y / DEDUP).floor() as i64);
        if !self.seen.insert(key) {
            return;
        }
        if self.hits.len() == MAX_HITS
            && let Some(old) = self.hits.pop_front()
        {
            self.seen.remove(&(
                (old[0] / DEDUP).floor() as i64,
                (old[1] / DEDUP).floor() as i64,
            ));
        }
        self.hits.push_back([x, y]);
    }

    /// Adds the returns of `scan` seen from `odom`'s pose (the lidar at the robot's centre)
    /// and returns the grid `config` asks for around the robot.
    pub fn observe(
        &mut self,
        scan: &LaserScan,
        odom: &Odometry,
        config: &ObservationConfig,
    ) -> Vec<f32> {
        let pose = &odom.pose.pose;
        let (x, y, yaw) = (pose.position.x, pose.position.y, pose.orientation.yaw());
        for [hx, hy] in returns(scan, x, y, yaw) {
            self.push(hx, hy);
        }
        self.features(x, y, yaw, config.scan_memory, config.scan_memory_cell)
    }

    /// `cells` × `cells` squares of edge `cell` centred on the robot at `(x, y, yaw)` and
    /// turned with it: row by row from behind it to ahead, each row from its right to its
    /// left. Each square's hit count n becomes 1 − exp(−n / 3), 0 where nothing was hit.
    pub fn features(&self, x: f64, y: f64, yaw: f64, cells: usize, cell: f64) -> Vec<f32> {
        let mut count = vec![0.0f64; cells * cells];
        let half = cells as f64 * cell / 2.0;
        let (s, c) = yaw.sin_cos();
        for p in &self.hits {
            let (dx, dy) = (p[0] - x, p[1] - y);
            // Into the robot frame: ahead, left.
            let (ahead, left) = (c * dx + s * dy, -s * dx + c * dy);
            let (i, j) = ((ahead + half) / cell, (left + half) / cell);
            if i >= 0.0 && j >= 0.0 && (i as usize) < cells && (j as usize) < cells {
                count[i as usize * cells + j as usize] += 1.0;
            }
        }
        count
            .into_iter()
            .map(|n| (1.0 - (-n / SCALE).exp()) as f32)
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_hit_shows_in_the_square_it_lies_in_robot_frame() {
        let mut m = ScanMemory::default();
        assert_eq!(m.features(0.0, 0.0, 0.0, 3, 1.0), vec![0.0; 9]);
        // One hit 1 m to the north of the robot at the origin.
        m.push(0.0, 1.0);
        let one = (1.0 - (-1.0f64 / 3.0).exp()) as f32;
        let at = |k: usize| {
            let mut v = vec![0.0; 9];
            v[k] = one;
            v
        };
        // Rows behind / level / ahead, each right to left. Facing east it is level, on
        // the left; facing north, ahead in the middle; facing west, level on the right;
        // facing south, behind.
        assert_eq!(m.features(0.0, 0.0, 0.0, 3, 1.0), at(5));
        assert_eq!(
            m.features(0.0, 0.0, std::f64::consts::FRAC_PI_2, 3, 1.0),
            at(7)
        );
        assert_eq!(m.features(0.0, 0.0, std::f64::consts::PI, 3, 1.0), at(3));
        assert_eq!(
            m.features(0.0, 0.0, -std::f64::consts::FRAC_PI_2, 3, 1.0),
            at(1)
        );
        // Out of the window, nothing.
        assert_eq!(m.features(0.0, -1.0, 0.0, 3, 1.0), vec![0.0; 9]);
    }

    #[test]
    fn a_square_counts_each_hit_once_and_the_oldest_go() {
        let mut m = ScanMemory::default();
        for _ in 0..5 {
            m.push(0.01, 1.01);
        }
        assert_eq!(m.hits.len(), 1);
        m.push(0.06, 1.01);
        assert_eq!(m.hits.len(), 2);
        for k in 0..MAX_HITS {
            m.push(100.0 + 0.1 * k as f64, 0.0);
        }
        assert_eq!(m.hits.len(), MAX_HITS);
        assert_eq!(m.features(0.0, 0.0, 0.0, 3, 1.0), vec![0.0; 9]);
        // The forgotten square can be hit again.
        m.push(0.01, 1.01);
        assert_eq!(m.features(0.0, 0.0, 0.0, 3, 1.0)[5], {
            (1.0 - (-1.0f64 / 3.0).exp()) as f32
        });
    }

    #[test]
    fn a_scan_leaves_its_returns_and_nothing_else() {
        // Four beams from the origin facing north: east 1 m, north no return, west
        // closer than range_min, south NaN.
        let scan = LaserScan {
            angle_min: -std::f32::consts::FRAC_PI_2,
            angle_increment: std::f32::consts::FRAC_PI_2,
            range_min: 0.12,
            range_max: 3.5,
            ranges: vec![1.0, f32::INFINITY, 0.05, f32::NAN],
            ..Default::default()
        };
        let mut odom = Odometry::default();
        odom.pose.pose.orientation.z = std::f64::consts::FRAC_PI_4.sin();
        odom.pose.pose.orientation.w = std::f64::consts::FRAC_PI_4.cos();
        let config = ObservationConfig {
            scan_memory: 3,
            scan_memory_cell: 1.0,
            ..ObservationConfig::default()
        };
        let mut m = ScanMemory::default();
        let grid = m.observe(&scan, &odom, &config);
        assert_eq!(m.hits.len(), 1);
        assert!((m.hits[0][0] - 1.0).abs() < 1e-6 && m.hits[0][1].abs() < 1e-6);
        // East of a robot facing north: level, on its right.
        let one = (1.0 - (-1.0f64 / 3.0).exp()) as f32;
        assert_eq!(grid, vec![0.0, 0.0, 0.0, one, 0.0, 0.0, 0.0, 0.0, 0.0]);
    }
}
