//! Unicycle / differential-drive kinematics: body and wheel speed limits, acceleration
//! limits, then the exact arc for constant (v, ω) over one physics step.

use serde::{Deserialize, Serialize};

/// Speed and acceleration limits (defaults: TurtleBot3 burger).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DriveLimits {
    /// Distance between the wheels, metres.
    pub wheel_separation: f64,
    /// |v| limit, m/s.
    pub max_linear: f64,
    /// |ω| limit, rad/s.
    pub max_angular: f64,
    /// |dv/dt| limit, m/s².
    pub max_linear_accel: f64,
    /// |dω/dt| limit, rad/s².
    pub max_angular_accel: f64,
    /// Each wheel's rim speed limit, m/s. A turn at full forward speed needs the outer
    /// wheel faster than the body limit; a differential drive cannot give it.
    pub max_wheel_speed: f64,
    /// How a command that needs a wheel past `max_wheel_speed` is reduced.
    pub wheel_saturation: WheelSaturation,
}

/// How a differential drive reduces a command one of its wheels cannot follow.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum WheelSaturation {
    /// Each wheel clipped on its own, as a TurtleBot3's firmware does: the turn widens
    /// (a commanded (0.22, 1.5) drives (0.16, 0.75)).
    #[default]
    Clip,
    /// Both wheels scaled by one factor, as many base controllers do: the arc keeps its
    /// curvature and is driven slower (a commanded (0.22, 1.5) drives (0.14, 0.97)).
    KeepCurvature,
}

impl Default for DriveLimits {
    fn default() -> Self {
        Self {
            wheel_separation: 0.160,
            max_linear: 0.22,
            max_angular: 2.84,
            max_linear_accel: 2.5,
            max_angular_accel: 20.0,
            // TurtleBot3 burger: its XL430 wheel motors top out at the 0.22 m/s it is sold
            // for (straight on, both wheels at full speed).
            max_wheel_speed: 0.22,
            wheel_saturation: WheelSaturation::Clip,
        }
    }
}

impl DriveLimits {
    /// # Errors
    /// `(field, reason)` for a non-positive or non-finite limit.
    pub fn validate(&self) -> Result<(), (&'static str, String)> {
        for (name, value) in [
            ("wheel_separation", self.wheel_separation),
            ("max_linear", self.max_linear),
            ("max_angular", self.max_angular),
            ("max_linear_accel", self.max_linear_accel),
            ("max_angular_accel", self.max_angular_accel),
            ("max_wheel_speed", self.max_wheel_speed),
        ] {
            if !(value.is_finite() && value > 0.0) {
                return Err((name, format!("must be positive and finite, got {value}")));
            }
        }
        Ok(())
    }

    /// The velocity the drive gives for `command`: v and ω clamped to the body limits, then
    /// reduced as `wheel_saturation` says until both wheels are within `max_wheel_speed`.
    /// Everything that predicts the robot's motion (the shield, the classical planner)
    /// predicts this, not the command.
    pub fn feasible(&self, command: Velocity) -> Velocity {
        let body = Velocity {
            linear: command.linear.clamp(-self.max_linear, self.max_linear),
            angular: command.angular.clamp(-self.max_angular, self.max_angular),
        };
        let (left, right) = self.wheel_speeds(body);
        let top = self.max_wheel_speed;
        let fastest = left.abs().max(right.abs());
        if fastest <= top {
            return body;
        }
        let (left, right) = match self.wheel_saturation {
            WheelSaturation::Clip => (left.clamp(-top, top), right.clamp(-top, top)),
            WheelSaturation::KeepCurvature => {
                let scale = top / fastest;
                (left * scale, right * scale)
            }
        };
        self.body_velocity(left, right)
    }

    /// One step from `current` toward the (clamped) `target`, at most the acceleration
    /// limits times `dt`.
    pub fn accelerate(&self, current: Velocity, target: Velocity, dt: f64) -> Velocity {
        let target = self.feasible(target);
        let toward =
            |from: f64, to: f64, max_step: f64| from + (to - from).clamp(-max_step, max_step);
        Velocity {
            linear: toward(current.linear, target.linear, self.max_linear_accel * dt),
            angular: toward(current.angular, target.angular, self.max_angular_accel * dt),
        }
    }

    /// Left and right wheel rim speeds for a body velocity, m/s.
    pub fn wheel_speeds(&self, velocity: Velocity) -> (f64, f64) {
        let half = 0.5 * self.wheel_separation * velocity.angular;
        (velocity.linear - half, velocity.linear + half)
    }

    /// The body velocity of left and right wheel rim speeds (the inverse of
    /// [`DriveLimits::wheel_speeds`]).
    pub fn body_velocity(&self, left: f64, right: f64) -> Velocity {
        Velocity {
            linear: 0.5 * (left + right),
            angular: (right - left) / self.wheel_separation,
        }
    }
}

/// Body velocity: forward speed (m/s) and yaw rate (rad/s).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Velocity {
    pub linear: f64,
    pub angular: f64,
}

impl Velocity {
    pub fn is_finite(&self) -> bool {
        self.linear.is_finite() && self.angular.is_finite()
    }
}

/// Planar pose in the world (`odom`) frame.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Pose2 {
    pub x: f64,
    pub y: f64,
    /// Heading, rad, kept in (-π, π].
    pub yaw: f64,
}

/// Wraps an angle to (-π, π].
pub fn wrap_angle(a: f64) -> f64 {
    let w = (a + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI;
    if w <= -std::f64::consts::PI {
        w + std::f64::consts::TAU
    } else {
        w
    }
}

/// The pose after driving at constant `velocity` for `dt`: the exact circular arc
/// (a straight line when ω ≈ 0).
pub fn integrate(pose: Pose2, velocity: Velocity, dt: f64) -> Pose2 {
    let (v, w) = (velocity.linear, velocity.angular);
    let yaw_end = pose.yaw + w * dt;
    let (dx, dy) = if w.abs() < 1e-9 {
        (v * dt * pose.yaw.cos(), v * dt * pose.yaw.sin())
    } else {
        let r = v / w;
        (
            r * (yaw_end.sin() - pose.yaw.sin()),
            -r * (yaw_end.cos() - pose.yaw.cos()),
        )
    };
    Pose2 {
        x: pose.x + dx,
        y: pose.y + dy,
        yaw: wrap_angle(yaw_end),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    #[test]
    fn a_full_turn_at_constant_rates_is_a_closed_circle() {
        // v = 0.2, ω = 1: radius 0.2, centre 0.2 to the left of the start.
        let mut pose = Pose2::default();
        let velocity = Velocity {
            linear: 0.2,
            angular: 1.0,
        };
        let steps = 1000;
        let dt = 2.0 * PI / steps as f64;
        for k in 1..=steps {
            pose = integrate(pose, velocity, dt);
            let t = k as f64 * dt;
            // Closed form: x = r sin t, y = r (1 - cos t).
            assert!((pose.x - 0.2 * t.sin()).abs() < 1e-9);
            assert!((pose.y - 0.2 * (1.0 - t.cos())).abs() < 1e-9);
            assert!((wrap_angle(pose.yaw - t)).abs() < 1e-9);
        }
        assert!(pose.x.abs() < 1e-9 && pose.y.abs() < 1e-9);
    }

    #[test]
    fn one_coarse_step_equals_many_fine_ones() {
        let v = Velocity {
            linear: 0.22,
            angular: -2.0,
        };
        let start = Pose2 {
            x: 1.0,
            y: -2.0,
            yaw: 3.0,
        };
        let coarse = integrate(start, v, 0.5);
        let fine = (0..500).fold(start, |p, _| integrate(p, v, 0.001));
        assert!((coarse.x - fine.x).abs() < 1e-9 && (coarse.y - fine.y).abs() < 1e-9);
        assert!(wrap_angle(coarse.yaw - fine.yaw).abs() < 1e-9);
    }

    #[test]
    fn limits_clamp_speed_and_acceleration() {
        let limits = DriveLimits {
            max_wheel_speed: 1.0,
            ..DriveLimits::default()
        };
        let target = Velocity {
            linear: 5.0,
            angular: -50.0,
        };
        assert_eq!(
            limits.feasible(target),
            Velocity {
                linear: 0.22,
                angular: -2.84
            }
        );
        let after = limits.accelerate(Velocity::default(), target, 0.02);
        assert!((after.linear - 0.05).abs() < 1e-12);
        assert!((after.angular + 0.4).abs() < 1e-12);
        let (l, r) = limits.wheel_speeds(Velocity {
            linear: 0.1,
            angular: 1.0,
        });
        assert!((l - 0.02).abs() < 1e-12 && (r - 0.18).abs() < 1e-12);
    }

    #[test]
    fn issue_40_a_turn_at_full_speed_is_reduced_to_what_the_wheels_can_drive() {
        let close = |a: Velocity, v: f64, w: f64| {
            assert!(
                (a.linear - v).abs() < 1e-9 && (a.angular - w).abs() < 1e-9,
                "{a:?} is not ({v}, {w})"
            );
        };
        let command = |linear, angular| Velocity { linear, angular };
        let clip = DriveLimits::default();
        // (0.22, -0.75): wheels 0.28 and 0.16; the left one clipped to 0.22.
        close(clip.feasible(command(0.22, -0.75)), 0.19, -0.375);
        close(clip.feasible(command(0.22, 1.5)), 0.16, 0.75);
        // Within the wheels' reach nothing changes, turning in place included.
        close(clip.feasible(command(0.11, 0.75)), 0.11, 0.75);
        close(clip.feasible(command(0.0, 2.75)), 0.0, 2.75);
        let keep = DriveLimits {
            wheel_saturation: WheelSaturation::KeepCurvature,
            ..DriveLimits::default()
        };
        let driven = keep.feasible(command(0.22, 1.5));
        assert!((driven.angular / driven.linear - 1.5 / 0.22).abs() < 1e-9);
        let (l, r) = keep.wheel_speeds(driven);
        assert!((l.abs().max(r.abs()) - 0.22).abs() < 1e-12);
        // Every reduction keeps both wheels within their limit, backwards too.
        for v in [-0.22, -0.1, 0.0, 0.05, 0.22] {
            for w in [-2.84, -1.5, 0.0, 0.4, 2.84] {
                for limits in [&clip, &keep] {
                    let (l, r) = limits.wheel_speeds(limits.feasible(command(v, w)));
                    assert!(l.abs() <= 0.22 + 1e-12 && r.abs() <= 0.22 + 1e-12);
                }
            }
        }
    }

    #[test]
    fn wrap_angle_stays_in_half_open_interval() {
        for a in [-10.0, -PI, -3.0, 0.0, PI, 7.0, 100.0] {
            let w = wrap_angle(a);
            assert!(w > -PI && w <= PI, "{a} -> {w}");
            assert!(
                ((a - w) / (2.0 * PI)).fract().abs() < 1e-9
                    || ((a - w) / (2.0 * PI)).fract().abs() > 1.0 - 1e-9
            );
        }
    }
}
