//! How fast `drive` may go: the `speed_scale` parameter and Nav2's `SpeedLimit` (what its
//! speed filter publishes from a costmap's keep-slow zones), whichever is slower. Both
//! scale the whole command, linear and angular alike, so the policy's arcs keep their
//! shape and the shield, which predicts them at full speed, stays on the safe side.

use pernav_msgs::{geometry_msgs::Twist, nav2_msgs::SpeedLimit};

/// The fraction of each command that goes out.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SpeedCap {
    /// `speed_scale`, (0, 1].
    pub scale: f64,
    /// The newest `speed_limit`, as a fraction of the top speed (1: no limit).
    pub limit: f64,
}

impl Default for SpeedCap {
    fn default() -> Self {
        Self {
            scale: 1.0,
            limit: 1.0,
        }
    }
}

impl SpeedCap {
    pub fn ratio(&self) -> f64 {
        self.scale.min(self.limit)
    }

    pub fn apply(&self, mut twist: Twist) -> Twist {
        let r = self.ratio();
        twist.linear.x *= r;
        twist.linear.y *= r;
        twist.angular.z *= r;
        twist
    }

    /// Takes a `SpeedLimit` as Nav2's controller server does: a percentage of the top
    /// speed, or m/s against the action table's `top_speed`; 0 lifts the limit, and a
    /// limit above the top speed is none.
    ///
    /// # Errors
    /// A value that is not finite, negative, or a percentage above 100 (naming the field);
    /// the limit in force stays.
    pub fn set_limit(&mut self, msg: &SpeedLimit, top_speed: f64) -> Result<(), String> {
        let v = msg.speed_limit;
        if !v.is_finite() || v < 0.0 {
            return Err(format!(
                "speed_limit field `speed_limit`: {v} is not a finite, non-negative number"
            ));
        }
        if msg.percentage && v > 100.0 {
            return Err(format!(
                "speed_limit field `speed_limit`: {v} % is above 100 (`percentage` is true)"
            ));
        }
        self.limit = if v == SpeedLimit::NO_SPEED_LIMIT {
            1.0
        } else if msg.percentage {
            v / 100.0
        } else if top_speed > 0.0 {
            (v / top_speed).min(1.0)
        } else {
            1.0
        };
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn limit(percentage: bool, speed_limit: f64) -> SpeedLimit {
        SpeedLimit {
            percentage,
            speed_limit,
            ..Default::default()
        }
    }

    #[test]
    fn a_limit_scales_the_whole_command_and_the_slower_cap_wins() {
        let mut cap = SpeedCap::default();
        cap.set_limit(&limit(true, 50.0), 0.22).unwrap();
        let t = cap.apply(Twist::planar(0.22, 1.5));
        assert!((t.linear.x - 0.11).abs() < 1e-12 && (t.angular.z - 0.75).abs() < 1e-12);
        // Absolute: 0.055 m/s of a 0.22 m/s table is a quarter.
        cap.set_limit(&limit(false, 0.055), 0.22).unwrap();
        assert!((cap.ratio() - 0.25).abs() < 1e-12);
        cap.scale = 0.1;
        assert!((cap.ratio() - 0.1).abs() < 1e-12);
        // Above the top speed is no limit; 0 lifts it.
        cap.scale = 1.0;
        cap.set_limit(&limit(false, 5.0), 0.22).unwrap();
        assert_eq!(cap.ratio(), 1.0);
        cap.set_limit(&limit(true, 20.0), 0.22).unwrap();
        cap.set_limit(&limit(true, 0.0), 0.22).unwrap();
        assert_eq!(cap.ratio(), 1.0);
    }

    #[test]
    fn a_bad_limit_is_refused_naming_the_field_and_the_old_one_stays() {
        let mut cap = SpeedCap::default();
        cap.set_limit(&limit(true, 40.0), 0.22).unwrap();
        for bad in [
            limit(true, f64::NAN),
            limit(false, -1.0),
            limit(true, 150.0),
        ] {
            let e = cap.set_limit(&bad, 0.22).unwrap_err();
            assert!(e.contains("speed_limit"), "{e}");
            assert!((cap.ratio() - 0.4).abs() < 1e-12);
        }
    }
}
