//! What the learner takes from `/scan` and `/odom`, and what it refuses. Another node can
//! publish anything on those topics (a broken driver, a misconfigured bridge, a fuzzer);
//! a refused message is dropped and counted ([`Drops`]), never turned into an observation,
//! so nothing non-finite reaches a transition.
//!
//! Rules (docs/src/hostile-input.md):
//! - LaserScan, dropped: fewer beams than the observation has sectors (none included);
//!   `angle_increment` zero or non-finite; `range_min` negative or non-finite, `range_max`
//!   non-finite or not above `range_min`; a stamp with `nanosec` ≥ 10⁹.
//! - LaserScan, repaired beam by beam (REP 117): a finite range below `range_min` (zero
//!   and negative ones included) is no reading (NaN), one above `range_max` is +inf
//!   (nothing within range); ±inf and NaN pass as REP 117 defines them. A beam count that
//!   changes between messages is taken scan by scan (the sectors split each scan's own
//!   beams), so a second lidar or a restarted driver cannot lock the first one out.
//! - Odometry, dropped: a non-finite position, orientation or twist; an orientation whose
//!   norm is not 1 (±10⁻³); a malformed stamp.
//! - Stamps that go backwards or jump are the transport's to judge: lockstep takes only
//!   odometry stamped after its command, and a stamp a second or more before it as a
//!   restarted simulator (the episode runs again); realtime needs each step's data newer
//!   than the last step's and scan and odometry within `max_skew` of each other.

use pernav_msgs::{builtin_interfaces::Time, nav_msgs::Odometry, sensor_msgs::LaserScan};
use pernav_node::Drops;

/// Filters and repairs incoming sensor messages, counting what it drops.
#[derive(Debug)]
pub struct InputGuard {
    /// The fewest beams a usable scan has: one per observation sector.
    min_beams: usize,
    pub drops: Drops,
}

impl InputGuard {
    pub fn new(min_beams: usize) -> Self {
        Self {
            min_beams: min_beams.max(1),
            drops: Drops::new("learner input"),
        }
    }
}

fn stamp_ok(t: Time) -> bool {
    t.nanosec < 1_000_000_000
}

impl InputGuard {
    /// The scan as the learner may use it, or `None` (counted) when it is refused.
    pub fn scan(&mut self, mut s: LaserScan) -> Option<LaserScan> {
        let reason = if s.ranges.len() < self.min_beams {
            Some("scan: fewer beams than sectors")
        } else if !(s.angle_increment.is_finite() && s.angle_increment != 0.0) {
            Some("scan: angle_increment zero or non-finite")
        } else if !(s.range_min.is_finite()
            && s.range_min >= 0.0
            && s.range_max.is_finite()
            && s.range_max > s.range_min)
        {
            Some("scan: range_min/range_max invalid")
        } else if !stamp_ok(s.header.stamp) {
            Some("scan: malformed stamp")
        } else {
            None
        };
        if let Some(reason) = reason {
            self.drops.note(reason);
            return None;
        }
        let (lo, hi) = (s.range_min, s.range_max);
        for r in &mut s.ranges {
            if r.is_finite() {
                if *r < lo {
                    *r = f32::NAN;
                } else if *r > hi {
                    *r = f32::INFINITY;
                }
            }
        }
        Some(s)
    }

    /// The odometry as the learner may use it, or `None` (counted) when it is refused.
    pub fn odom(&mut self, o: Odometry) -> Option<Odometry> {
        let p = &o.pose.pose;
        let q = p.orientation;
        let t = &o.twist.twist;
        let finite = [
            p.position.x,
            p.position.y,
            p.position.z,
            q.x,
            q.y,
            q.z,
            q.w,
            t.linear.x,
            t.linear.y,
            t.linear.z,
            t.angular.x,
            t.angular.y,
            t.angular.z,
        ]
        .iter()
        .all(|v| v.is_finite());
        let norm = (q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w).sqrt();
        let reason = if !finite {
            Some("odom: non-finite")
        } else if (norm - 1.0).abs() > 1e-3 {
            Some("odom: orientation not a unit quaternion")
        } else if !stamp_ok(o.header.stamp) {
            Some("odom: malformed stamp")
        } else {
            None
        };
        match reason {
            Some(reason) => {
                self.drops.note(reason);
                None
            }
            None => Some(o),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use pernav_msgs::geometry_msgs::Quaternion;

    fn scan(n: usize) -> LaserScan {
        LaserScan {
            angle_increment: std::f32::consts::TAU / n as f32,
            range_min: 0.12,
            range_max: 3.5,
            ranges: vec![1.0; n],
            ..Default::default()
        }
    }

    fn odom() -> Odometry {
        let mut o = Odometry::default();
        o.pose.pose.orientation = Quaternion::from_yaw(0.3);
        o
    }

    #[test]
    fn hostile_scans_are_dropped_by_rule_and_counted() {
        let mut g = InputGuard::new(15);
        let bad = [
            ("scan: fewer beams than sectors", LaserScan::default()),
            ("scan: fewer beams than sectors", scan(10)),
            (
                "scan: angle_increment zero or non-finite",
                LaserScan {
                    angle_increment: 0.0,
                    ..scan(360)
                },
            ),
            (
                "scan: angle_increment zero or non-finite",
                LaserScan {
                    angle_increment: f32::NAN,
                    ..scan(360)
                },
            ),
            (
                "scan: range_min/range_max invalid",
                LaserScan {
                    range_max: 0.1,
                    ..scan(360)
                },
            ),
            (
                "scan: range_min/range_max invalid",
                LaserScan {
                    range_min: -1.0,
                    ..scan(360)
                },
            ),
            (
                "scan: range_min/range_max invalid",
                LaserScan {
                    range_max: f32::INFINITY,
                    ..scan(360)
                },
            ),
        ];
        for (reason, s) in bad.clone() {
            assert!(g.scan(s).is_none(), "{reason}");
        }
        assert_eq!(g.drops.total(), bad.len() as u64);
        assert_eq!(g.drops.count("scan: range_min/range_max invalid"), 3);
        // Beam counts may change between messages.
        assert!(g.scan(scan(360)).is_some() && g.scan(scan(180)).is_some());
        let mut s = scan(360);
        s.header.stamp.nanosec = 2_000_000_000;
        assert!(g.scan(s).is_none());
    }

    #[test]
    fn out_of_range_beams_become_rep117_values() {
        let mut g = InputGuard::new(6);
        let mut s = scan(6);
        s.ranges = vec![-1.0, 0.0, 0.05, 2.0, 9.0, f32::NEG_INFINITY];
        let r = g.scan(s).unwrap().ranges;
        assert!(r[0].is_nan() && r[1].is_nan() && r[2].is_nan(), "{r:?}");
        assert_eq!(&r[3..], &[2.0, f32::INFINITY, f32::NEG_INFINITY]);
        assert_eq!(g.drops.total(), 0);
    }

    #[test]
    fn hostile_odometry_is_dropped() {
        let mut g = InputGuard::new(15);
        assert!(g.odom(odom()).is_some());
        let mut o = odom();
        o.pose.pose.position.x = f64::NAN;
        assert!(g.odom(o).is_none());
        let mut o = odom();
        o.twist.twist.angular.z = f64::INFINITY;
        assert!(g.odom(o).is_none());
        let mut o = odom();
        o.pose.pose.orientation.w = 2.0;
        assert!(g.odom(o).is_none());
        assert_eq!(g.drops.count("odom: non-finite"), 2);
        assert_eq!(g.drops.count("odom: orientation not a unit quaternion"), 1);
    }
}
