//! A safety shield over the policy's choice, as Nav2's collision monitor sits under its
//! controller: every action's arc is predicted for a short horizon against the current scan,
//! and the policy's best action among those that keep clear is taken. It uses the scan
//! alone (no map), so it runs on a real robot as it does here. With `movers` it also keeps
//! each arc clear of the movers the tracker follows, at their constant-velocity prediction
//! (the tracker tells movers from walls by the static map).

use pernav_msgs::sensor_msgs::LaserScan;
use serde::{Deserialize, Serialize};
use sim_stub::kinematics::{DriveLimits, Pose2, Velocity, integrate};

use super::{ActionTable, tracker::RelativeTrack};

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ShieldConfig {
    /// Mask the greedy choice (validation, evaluation, `drive`).
    pub greedy: bool,
    /// Mask training's actions too (the learner's and actors' environments: the greedy
    /// choice and the ε draws alike, which come from the safe actions only).
    pub training: bool,
    /// How long each action's arc is predicted, seconds (the command held constant, as a
    /// dynamic-window controller predicts it; the robot's acceleration limits reach any
    /// table speed within a tenth of that).
    pub horizon: f64,
    /// An action is unsafe when its predicted centre comes within the collision rule's
    /// distance plus this margin of a scan point, metres.
    pub margin: f64,
    /// Control periods a command may take to act (a robot's known actuation delay). Each
    /// action's arc is then checked twice: starting now, and after the last command has
    /// run this long; it is safe only if both keep clear. 0 checks the first only.
    pub latency: u32,
    /// Also keep every arc clear of each tracked mover's constant-velocity prediction over
    /// `mover_horizon` (movers tracked from the scan, told from walls by the world's map).
    /// Among the actions clear of the scan, those clear of the movers too; if none is, the
    /// ones that come closest to clear.
    pub movers: bool,
    /// How far ahead movers are predicted, seconds.
    pub mover_horizon: f64,
    /// An arc keeps clear of a mover when its centre stays the collision rule's distance
    /// plus this margin from the mover's disc, metres. Wider than the scan's: a track's
    /// prediction is uncertain, and a mover that does not yield closes any gap (0.25 m
    /// did best on validation trials among path movers, against 0.07, 0.15 and 0.4).
    pub mover_margin: f64,
}

/// What the shield judges one robot's actions against.
#[derive(Clone, Copy, Debug)]
pub struct Surroundings<'a> {
    /// The latest scan, placed in the base frame.
    pub scan: &'a LaserScan,
    /// The command the robot may still be executing (the last one sent; `None`: at rest).
    pub last: Option<i64>,
    /// The tracked movers, in the base frame of the scan's moment (empty: none tracked).
    pub tracks: &'a [RelativeTrack],
}

impl Default for ShieldConfig {
    fn default() -> Self {
        Self {
            greedy: false,
            training: false,
            horizon: 0.5,
            margin: 0.07,
            latency: 0,
            movers: false,
            mover_horizon: 1.5,
            mover_margin: 0.25,
        }
    }
}

/// Predicted positions per second of horizon: a 0.22 m/s arc is sampled every 2.2 cm.
const SAMPLES_PER_SECOND: f64 = 10.0;

impl ShieldConfig {
    /// Whether the shield masks this kind of stepping.
    pub fn active(&self, training: bool) -> bool {
        if training { self.training } else { self.greedy }
    }

    /// # Errors
    /// A horizon outside (0, 10] s, a margin outside [0, 5] m or a latency over the most a
    /// robot is modelled with, naming the field.
    pub fn validate(&self) -> Result<(), String> {
        for (name, v) in [
            ("horizon", self.horizon),
            ("mover_horizon", self.mover_horizon),
        ] {
            if !(v.is_finite() && v > 0.0 && v <= 10.0) {
                return Err(format!("`shield.{name}` must be in (0, 10] s, got {v}"));
            }
        }
        for (name, v) in [("margin", self.margin), ("mover_margin", self.mover_margin)] {
            if !(v.is_finite() && (0.0..=5.0).contains(&v)) {
                return Err(format!("`shield.{name}` must be in [0, 5] m, got {v}"));
            }
        }
        if self.latency > sim_stub::imperfect::MAX_LATENCY {
            return Err(format!(
                "`shield.latency` must be at most {} control periods, got {}",
                sim_stub::imperfect::MAX_LATENCY,
                self.latency
            ));
        }
        Ok(())
    }

    /// Per action: does its arc keep every predicted centre `collision_distance + margin`
    /// away from the scan? `late` is the command the robot may still be executing (the
    /// last one sent; `None`: at rest) and how long a control period is, seconds. Each arc
    /// is the one `drive` gives for the action, not the command as written.
    pub fn safe(
        &self,
        actions: &ActionTable,
        drive: &DriveLimits,
        scan: &LaserScan,
        collision_distance: f64,
        late: (Option<i64>, f64),
        tracks: &[RelativeTrack],
    ) -> Vec<bool> {
        let clearance = collision_distance + self.margin;
        let mut gaps = self.gaps(actions, drive, scan, clearance, None);
        if self.latency > 0 {
            let (last, control_period) = late;
            let last = last.map_or((0.0, 0.0), |a| {
                let t = actions.twist(a);
                let v = drive.feasible(Velocity {
                    linear: t.linear.x,
                    angular: t.angular.z,
                });
                (v.linear, v.angular)
            });
            let delay = (last, f64::from(self.latency) * control_period);
            let delayed = self.gaps(actions, drive, scan, clearance, Some(delay));
            for (g, d) in gaps.iter_mut().zip(delayed) {
                *g = g.min(d);
            }
        }
        if gaps.iter().all(|&g| g < clearance) {
            // Nothing keeps clear: allow only the action that stays farthest from the scan.
            let best = gaps.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            return gaps.iter().map(|&g| g >= best).collect();
        }
        let clear: Vec<bool> = gaps.iter().map(|&g| g >= clearance).collect();
        if !self.movers || tracks.is_empty() {
            return clear;
        }
        let to_movers: Vec<f64> = actions
            .driven(drive)
            .map(|command| gap_to_movers(Pose2::default(), command, tracks, self.mover_horizon))
            .collect();
        // Among the arcs clear of the scan: those clear of every predicted mover, or if
        // none is, those that come closest to clear (within a centimetre of the best).
        let best = clear
            .iter()
            .zip(&to_movers)
            .filter(|(c, _)| **c)
            .map(|(_, g)| *g)
            .fold(f64::NEG_INFINITY, f64::max);
        let apart = collision_distance + self.mover_margin;
        let enough = if best >= apart { apart } else { best - 0.01 };
        clear
            .iter()
            .zip(&to_movers)
            .map(|(&c, &g)| c && g >= enough)
            .collect()
    }

    /// Per action, the smallest distance from a predicted centre to a scan point (robot
    /// frame: the scan is placed in the base frame before it gets here, facing +x). Non-finite ranges carry no point:
    /// +inf is nothing in range, and −inf (below range_min) is inside the collision rule's
    /// distance already, which ends the episode.
    ///
    /// `delay`: a command `(v, ω)` run for a time first; the arc starts where it ends (the
    /// way there is the same for every action, so it tells them nothing apart).
    fn gaps(
        &self,
        actions: &ActionTable,
        drive: &DriveLimits,
        scan: &LaserScan,
        clearance: f64,
        delay: Option<((f64, f64), f64)>,
    ) -> Vec<f64> {
        let top_speed = actions.linear.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
        let delay_time = delay.map_or(0.0, |(_, t)| t);
        let reach = top_speed * (self.horizon + delay_time) + clearance;
        let points: Vec<[f64; 2]> = scan
            .ranges
            .iter()
            .enumerate()
            .filter(|(_, r)| r.is_finite() && f64::from(**r) <= reach)
            .map(|(k, &r)| {
                let angle = f64::from(scan.angle_min) + k as f64 * f64::from(scan.angle_increment);
                [f64::from(r) * angle.cos(), f64::from(r) * angle.sin()]
            })
            .collect();
        let samples = |t: f64| (t * SAMPLES_PER_SECOND).ceil().max(1.0) as u32;
        let start = match delay {
            Some((command, t)) if t > 0.0 => {
                predict_arc(Pose2::default(), command, t, samples(t), &points).1
            }
            _ => Pose2::default(),
        };
        actions
            .driven(drive)
            .map(|command| {
                predict_arc(start, command, self.horizon, samples(self.horizon), &points).0
            })
            .collect()
    }
}

/// How often a mover's prediction is compared with the arc, per second of horizon.
const MOVER_SAMPLES_PER_SECOND: f64 = 20.0 / 3.0;

/// The closest the robot's centre comes to any track's disc (centre distance less its
/// radius) with `(v, ω)` held from `start` for `horizon` seconds, each track at its
/// constant-velocity prediction at the same moment (infinite: no track). `start` and the
/// tracks in one frame: the shield's base frame, or the tracked planner's odom frame.
pub fn gap_to_movers(
    start: Pose2,
    (linear, angular): (f64, f64),
    tracks: &[RelativeTrack],
    horizon: f64,
) -> f64 {
    let mut gap = f64::INFINITY;
    if tracks.is_empty() {
        return gap;
    }
    let samples = (horizon * MOVER_SAMPLES_PER_SECOND).ceil().max(1.0) as u32;
    let dt = horizon / f64::from(samples);
    let velocity = Velocity { linear, angular };
    let mut pose = start;
    for k in 1..=samples {
        pose = integrate(pose, velocity, dt);
        let t = f64::from(k) * dt;
        for track in tracks {
            let [x, y] = track.predict(t);
            gap = gap.min((x - pose.x).hypot(y - pose.y) - track.radius);
        }
    }
    gap
}

/// The command `(v, ω)` held for `horizon` seconds from `start`, sampled `samples` times
/// along the way: the closest any sampled centre comes to `points`, and where it ends.
/// The prediction a dynamic-window controller makes, shared by the shield and the
/// classical baseline.
pub fn predict_arc(
    start: Pose2,
    (linear, angular): (f64, f64),
    horizon: f64,
    samples: u32,
    points: &[[f64; 2]],
) -> (f64, Pose2) {
    let velocity = Velocity { linear, angular };
    let dt = horizon / f64::from(samples);
    let mut pose = start;
    let mut closest = f64::INFINITY;
    for _ in 0..samples {
        pose = integrate(pose, velocity, dt);
        for p in points {
            closest = closest.min((p[0] - pose.x).hypot(p[1] - pose.y));
        }
    }
    (closest, pose)
}

#[cfg(test)]
mod tests {
    use super::*;
    use pernav_msgs::geometry_msgs::Twist;

    /// A drive whose wheels reach every command in the table: the arcs as written.
    const DRIVE: DriveLimits = DriveLimits {
        wheel_separation: 0.160,
        max_linear: 0.22,
        max_angular: 2.84,
        max_linear_accel: 2.5,
        max_angular_accel: 20.0,
        max_wheel_speed: 1.0,
        wheel_saturation: sim_stub::kinematics::WheelSaturation::Clip,
    };

    /// 360 rays, all at `far` but a wall `ahead` metres in front (±20°).
    fn scan(ahead: f32, far: f32) -> LaserScan {
        let n = 360;
        let increment = std::f32::consts::TAU / n as f32;
        LaserScan {
            angle_min: -std::f32::consts::PI,
            angle_increment: increment,
            range_max: 3.5,
            ranges: (0..n)
                .map(|k| {
                    let angle = -std::f32::consts::PI + k as f32 * increment;
                    if angle.abs() < 20f32.to_radians() {
                        ahead / angle.cos()
                    } else {
                        far
                    }
                })
                .collect(),
            ..LaserScan::default()
        }
    }

    #[test]
    fn an_arc_the_shield_passes_keeps_its_clearance_under_any_speed_limit() {
        // drive's `speed_limit` and `speed_scale` scale v and ω alike: the same circle,
        // driven less far, so what the shield passed at full speed stays clear.
        let shield = ShieldConfig {
            greedy: true,
            ..ShieldConfig::default()
        };
        let actions = ActionTable::default();
        for ahead in [0.25_f32, 0.35, 0.5] {
            let wall = scan(ahead, 3.0);
            let points: Vec<[f64; 2]> = wall
                .ranges
                .iter()
                .enumerate()
                .map(|(k, &r)| {
                    let a = f64::from(wall.angle_min) + k as f64 * f64::from(wall.angle_increment);
                    [f64::from(r) * a.cos(), f64::from(r) * a.sin()]
                })
                .collect();
            let safe = shield.safe(&actions, &DRIVE, &wall, 0.13, (None, 0.1), &[]);
            let samples = 60;
            for ((v, w), passed) in actions.driven(&DRIVE).zip(safe) {
                if !passed {
                    continue;
                }
                let full =
                    predict_arc(Pose2::default(), (v, w), shield.horizon, samples, &points).0;
                for ratio in [0.1, 0.25, 0.5, 0.9] {
                    let slow = predict_arc(
                        Pose2::default(),
                        (v * ratio, w * ratio),
                        shield.horizon,
                        samples,
                        &points,
                    )
                    .0;
                    // Within the spacing of the samples along the full arc.
                    let spacing = v.abs() * shield.horizon / f64::from(samples);
                    assert!(
                        slow >= full - spacing,
                        "ahead {ahead}: ({v}, {w}) at {ratio}: {slow} < {full}"
                    );
                    assert!(slow >= 0.13 + shield.margin - spacing);
                }
            }
        }
    }

    #[test]
    fn a_wall_ahead_masks_driving_into_it_and_keeps_turning() {
        let shield = ShieldConfig {
            greedy: true,
            ..ShieldConfig::default()
        };
        let actions = ActionTable::default();
        // 0.2 m ahead: full speed straight on comes within 0.09 m of it in 0.5 s.
        let safe = shield.safe(&actions, &DRIVE, &scan(0.2, 3.0), 0.13, (None, 0.1), &[]);
        let straight_fast = 4 * 5 + 2;
        assert!(!safe[straight_fast]);
        assert!(safe[2], "standing still is safe");
        assert!(safe[0] && safe[4], "turning in place is safe");
        // Open space: everything is safe.
        assert!(
            shield
                .safe(&actions, &DRIVE, &scan(3.0, 3.0), 0.13, (None, 0.1), &[])
                .iter()
                .all(|&s| s)
        );
    }

    #[test]
    fn a_late_robot_is_checked_where_its_last_command_leaves_it() {
        let actions = ActionTable::default();
        let straight_fast = 4 * 5 + 2_usize;
        let still = 2;
        // 0.35 m ahead: full speed for the 0.5 s horizon ends 0.24 m off, clear of 0.20.
        let wall = scan(0.35, 3.0);
        let on_time = ShieldConfig::default();
        let late = ShieldConfig {
            latency: 1,
            ..ShieldConfig::default()
        };
        let moving = (Some(straight_fast as i64), 0.25);
        assert!(on_time.safe(&actions, &DRIVE, &wall, 0.13, moving, &[])[straight_fast]);
        // One period (0.25 s) more of full speed first: it would end 0.185 m off.
        let safe = late.safe(&actions, &DRIVE, &wall, 0.13, moving, &[]);
        assert!(!safe[straight_fast]);
        assert!(
            safe[still],
            "stopping where the last command leaves it is clear"
        );
        // Sent from rest, the late robot stays where it is: as on time.
        assert_eq!(
            late.safe(&actions, &DRIVE, &wall, 0.13, (None, 0.25), &[]),
            on_time.safe(&actions, &DRIVE, &wall, 0.13, (None, 0.25), &[])
        );
        assert!(
            ShieldConfig {
                latency: 1000,
                ..ShieldConfig::default()
            }
            .validate()
            .unwrap_err()
            .contains("shield.latency")
        );
    }

    #[test]
    fn issue_40_the_shield_predicts_the_arc_the_wheels_drive() {
        // One scan point beside the way a clipped full-speed turn (0.16 m/s, 0.75 rad/s)
        // goes, and 0.16 m off the tighter arc the command (0.22, 1.5) would drive.
        let n = 360;
        let increment = std::f32::consts::TAU / n as f32;
        let (x, y) = (0.30f32, 0.20f32);
        let k = ((y.atan2(x) + std::f32::consts::PI) / increment).round() as usize;
        let mut ranges = vec![f32::INFINITY; n];
        ranges[k] = x.hypot(y);
        let scan = LaserScan {
            angle_min: -std::f32::consts::PI,
            angle_increment: increment,
            range_max: 3.5,
            ranges,
            ..LaserScan::default()
        };
        let shield = ShieldConfig {
            horizon: 2.0,
            margin: 0.0,
            ..ShieldConfig::default()
        };
        let actions = ActionTable::default();
        let fast_left = 4 * 5 + 4;
        assert_eq!(actions.twist(fast_left as i64), Twist::planar(0.22, 1.5));
        assert!(shield.safe(&actions, &DRIVE, &scan, 0.12, (None, 0.1), &[])[fast_left]);
        let turtlebot3 = DriveLimits::default();
        assert!(!shield.safe(&actions, &turtlebot3, &scan, 0.12, (None, 0.1), &[])[fast_left]);
    }

    #[test]
    fn with_nothing_safe_only_the_farthest_arc_is_allowed() {
        let shield = ShieldConfig::default();
        let actions = ActionTable::default();
        let safe = shield.safe(&actions, &DRIVE, &scan(0.1, 0.1), 0.13, (None, 0.1), &[]);
        assert!(safe.iter().filter(|&&s| s).count() >= 1);
        assert!(!safe[4 * 5 + 2]);
    }

    #[test]
    fn bad_settings_are_refused_by_name() {
        let bad = ShieldConfig {
            horizon: -1.0,
            ..ShieldConfig::default()
        };
        assert!(bad.validate().unwrap_err().contains("shield.horizon"));
        let bad = ShieldConfig {
            margin: f64::NAN,
            ..ShieldConfig::default()
        };
        assert!(bad.validate().unwrap_err().contains("shield.margin"));
        let bad = ShieldConfig {
            mover_horizon: 0.0,
            ..ShieldConfig::default()
        };
        assert!(bad.validate().unwrap_err().contains("shield.mover_horizon"));
    }

    #[test]
    fn a_tracked_mover_crossing_ahead_masks_driving_into_its_way() {
        let actions = ActionTable::default();
        let (straight_fast, still) = (4 * 5 + 2, 2);
        // A 0.1 m mover 0.5 m ahead and 0.6 m to the right, walking left at 0.5 m/s: in
        // 1.2 s it crosses the robot's heading where full speed straight on would be.
        let crossing = [RelativeTrack {
            position: [0.5, -0.6],
            velocity: [0.0, 0.5],
            radius: 0.1,
        }];
        let open = scan(3.0, 3.0);
        let blind = ShieldConfig::default();
        let seeing = ShieldConfig {
            movers: true,
            ..ShieldConfig::default()
        };
        assert!(blind.safe(&actions, &DRIVE, &open, 0.13, (None, 0.1), &crossing)[straight_fast]);
        let safe = seeing.safe(&actions, &DRIVE, &open, 0.13, (None, 0.1), &crossing);
        assert!(!safe[straight_fast], "into the mover's way");
        assert!(safe[still], "waiting lets it pass 0.4 m ahead");
        // A mover walking away masks nothing.
        let leaving = [RelativeTrack {
            velocity: [0.0, -0.5],
            ..crossing[0]
        }];
        let safe = seeing.safe(&actions, &DRIVE, &open, 0.13, (None, 0.1), &leaving);
        assert!(safe.iter().all(|&s| s));
        // Boxed in by movers, the arcs that keep furthest from them stay allowed, and the
        // scan still has the last word.
        let around: Vec<RelativeTrack> = (0..12)
            .map(|k| {
                let a = f64::from(k) * std::f64::consts::TAU / 12.0;
                RelativeTrack {
                    position: [0.3 * a.cos(), 0.3 * a.sin()],
                    velocity: [-0.1 * a.cos(), -0.1 * a.sin()],
                    radius: 0.1,
                }
            })
            .collect();
        let wall = scan(0.2, 3.0);
        let safe = seeing.safe(&actions, &DRIVE, &wall, 0.13, (None, 0.1), &around);
        assert!(safe.iter().any(|&s| s));
        let clear_of_wall = blind.safe(&actions, &DRIVE, &wall, 0.13, (None, 0.1), &[]);
        assert!(safe.iter().zip(&clear_of_wall).all(|(s, c)| !s || *c));
    }
}
