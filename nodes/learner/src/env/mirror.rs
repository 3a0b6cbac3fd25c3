//! The navigation task's left-right mirror ([`crate::rl::Symmetry`]) on our observation
//! layout: reflect the world about the robot's heading and every bearing and yaw rate
//! changes sign, the lidar sectors swap sides and each (v, ω) action becomes (v, −ω).
//!
//! The trail's sectors (from −π, even in number or not) mirror exactly. The lidar's
//! sectors split the beams by index from the scan's `angle_min`; with 360 beams from 0
//! (sim_stub, the LDS-01) sector s and sector S − 1 − s cover mirror images to one beam.

use super::{ActionTable, ObservationConfig};
use crate::rl::Symmetry;

/// The mirror of `observation`'s layout and `actions`' table.
///
/// # Errors
/// What has no mirror: the odom-frame pose (`observation.pose`, not relative to the robot),
/// or a (v, ω) action without its (v, −ω).
pub fn mirror(observation: &ObservationConfig, actions: &ActionTable) -> Result<Symmetry, String> {
    if observation.pose {
        return Err(
            "observation.pose is in the odom frame, which has no mirror about the robot".into(),
        );
    }
    let mut frame = Layout::default();
    frame.reversed(observation.sectors, observation.range_encoding.per_sector());
    frame.kept(1); // goal distance
    frame.negated(1); // goal bearing
    if observation.velocity {
        frame.kept(1);
        frame.negated(1); // ω
    }
    if observation.waypoint {
        frame.negated(1); // its bearing
        frame.kept(1);
    }
    frame.reversed(observation.trail, 1);
    // The scan memory's rows run from behind to ahead, each from right to left.
    for _ in 0..observation.scan_memory {
        frame.reversed(observation.scan_memory, 1);
    }
    // Each track: present, x, y, vx, vy (nearest first, which the mirror keeps).
    for _ in 0..observation.tracks {
        frame.kept(2);
        frame.negated(1);
        frame.kept(1);
        frame.negated(1);
    }
    // The stack: K frames, then K − 1 scaled actions (v, ω).
    let k = observation.history.max(1);
    let mut all = Layout::default();
    for _ in 0..k {
        all.append(&frame);
    }
    for _ in 1..k {
        all.kept(1);
        all.negated(1);
    }
    let commands: Vec<(f64, f64)> = actions.commands().collect();
    let swapped = commands
        .iter()
        .map(|&(v, w)| {
            commands
                .iter()
                .position(|&(v2, w2)| v2 == v && w2 == -w)
                .map(|i| i as i64)
                .ok_or_else(|| format!("actions: ({v}, {w}) has no mirror ({v}, {})", -w))
        })
        .collect::<Result<Vec<_>, _>>()?;
    Symmetry::new(all.source, all.sign, swapped).map_err(|e| e.to_string())
}

/// The observation map built field by field.
#[derive(Default)]
struct Layout {
    source: Vec<usize>,
    sign: Vec<f32>,
}

impl Layout {
    fn kept(&mut self, n: usize) {
        let at = self.source.len();
        self.source.extend(at..at + n);
        self.sign.extend(std::iter::repeat_n(1.0, n));
    }

    fn negated(&mut self, n: usize) {
        let at = self.source.len();
        self.source.extend(at..at + n);
        self.sign.extend(std::iter::repeat_n(-1.0, n));
    }

    /// `n` groups of `width` features, in the opposite order (each group's inside kept).
    fn reversed(&mut self, n: usize, width: usize) {
        let at = self.source.len();
        for g in 0..n {
            let from = at + (n - 1 - g) * width;
            self.source.extend(from..from + width);
        }
        self.sign.extend(std::iter::repeat_n(1.0, n * width));
    }

    fn append(&mut self, other: &Layout) {
        let at = self.source.len();
        self.source.extend(other.source.iter().map(|&j| at + j));
        self.sign.extend_from_slice(&other.sign);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use pernav_msgs::{
        geometry_msgs::{Point, Pose},
        nav_msgs::Odometry,
        sensor_msgs::LaserScan,
    };

    use crate::env::Observation;
    use crate::env::observation::RangeEncoding;

    #[test]
    fn the_mirror_of_an_observation_is_the_observation_of_the_mirrored_world() {
        for range_encoding in [
            RangeEncoding::Linear,
            RangeEncoding::Dual,
            RangeEncoding::MinMax,
        ] {
            let config = ObservationConfig {
                velocity: true,
                range_scale: 1.0,
                range_encoding,
                ..ObservationConfig::default()
            };
            // 360 beams from 0, walls 1.2 m around: one obstacle 0.6 m off at 50° left, a
            // doorway at 60–65° left, the goal ahead-left, turning left; and the same world
            // mirrored about the robot's heading.
            let world = |side: f64| {
                let mut ranges = vec![1.2_f32; 360];
                let beam = |b: usize| if side > 0.0 { b } else { 360 - b };
                ranges[beam(50)] = 0.6;
                for b in 60..66 {
                    ranges[beam(b)] = 3.0;
                }
                let scan = LaserScan {
                    ranges,
                    range_max: 3.5,
                    range_min: 0.12,
                    angle_increment: std::f32::consts::TAU / 360.0,
                    ..Default::default()
                };
                let mut odom = Odometry::default();
                odom.pose.pose = Pose::planar(0.0, 0.0, 0.0);
                odom.twist.twist.linear.x = 0.2;
                odom.twist.twist.angular.z = side * 0.7;
                let goal = Point {
                    x: 1.0,
                    y: side * 0.4,
                    z: 0.0,
                };
                Observation::new(&scan, &odom, goal, &config)
                    .unwrap()
                    .features
            };
            let m = mirror(&config, &ActionTable::default()).unwrap();
            assert_ne!(world(1.0), world(-1.0), "{range_encoding:?}");
            assert_eq!(
                m.observations(&world(1.0)),
                world(-1.0),
                "{range_encoding:?}"
            );
            assert_eq!(
                m.observations(&world(-1.0)),
                world(1.0),
                "{range_encoding:?}"
            );
        }
    }

    #[test]
    fn the_scan_memory_of_the_mirrored_world_is_the_mirror_of_the_scan_memory() {
        let config = ObservationConfig {
            scan_memory: 5,
            scan_memory_cell: 0.5,
            ..ObservationConfig::default()
        };
        // The robot at (1, 2) facing 30°: walls hit 1.2 m ahead-left at 40° and 0.8 m
        // behind-right at −150°, remembered from an earlier pose, then seen from here; and
        // the same mirrored about its heading.
        let world = |side: f64| {
            let yaw = 30f64.to_radians();
            let mut memory = crate::env::ScanMemory::default();
            for (r, bearing) in [(1.2, 40f64), (0.8, -150.0)] {
                let a = yaw + side * bearing.to_radians();
                memory.push(1.0 + r * a.cos(), 2.0 + r * a.sin());
            }
            let mut features = vec![0.5; 17];
            features.extend(memory.features(1.0, 2.0, yaw, 5, 0.5));
            features
        };
        let m = mirror(&config, &ActionTable::default()).unwrap();
        let (left, right) = (world(1.0), world(-1.0));
        assert!(left[17..].iter().filter(|&&x| x > 0.0).count() == 2);
        assert_ne!(left[17..], right[17..]);
        assert_eq!(m.observations(&left)[17..], right[17..]);
        assert_eq!(m.observations(&right)[17..], left[17..]);
    }

    #[test]
    fn the_tracks_of_the_mirrored_world_are_the_mirror_of_the_tracks() {
        use crate::env::tracker::RelativeTrack;
        let config = ObservationConfig {
            tracks: 3,
            ..ObservationConfig::default()
        };
        // Two movers, one ahead-left walking right, one behind-right walking ahead; the
        // third slot empty; and the same world mirrored about the robot's heading.
        let world = |side: f64| {
            let tracks = [
                RelativeTrack {
                    position: [1.0, side * 0.5],
                    velocity: [0.1, -side * 0.2],
                    radius: 0.1,
                },
                RelativeTrack {
                    position: [-0.4, -side * 1.2],
                    velocity: [0.3, 0.0],
                    radius: 0.15,
                },
            ];
            let mut features = vec![0.5; 17];
            features.extend(config.track_features(&tracks));
            features
        };
        let m = mirror(&config, &ActionTable::default()).unwrap();
        let (left, right) = (world(1.0), world(-1.0));
        assert_eq!(left.len(), config.dim());
        assert_eq!(left[17], 1.0, "the nearest first");
        assert_eq!(left[27..], [0.0; 5], "an absent track is all zero");
        assert_ne!(left[17..], right[17..]);
        assert_eq!(m.observations(&left)[17..], right[17..]);
        assert_eq!(m.observations(&right)[17..], left[17..]);
    }

    #[test]
    fn every_part_of_a_stacked_frame_mirrors_and_the_actions_swap_turns() {
        let config = ObservationConfig {
            velocity: true,
            waypoint: true,
            trail: 4,
            history: 2,
            sectors: 3,
            range_encoding: RangeEncoding::Dual,
            ..ObservationConfig::default()
        };
        let m = mirror(&config, &ActionTable::default()).unwrap();
        // Frame: 3 dual sectors (6), goal d, goal h, v, ω, waypoint h, d, trail 4 = 16.
        let frame: Vec<f32> = (1..=16).map(|i| i as f32).collect();
        let expect_frame = vec![
            5.0, 6.0, 3.0, 4.0, 1.0, 2.0, 7.0, -8.0, 9.0, -10.0, -11.0, 12.0, 16.0, 15.0, 14.0,
            13.0,
        ];
        let mut input = frame.clone();
        input.extend(frame.iter().map(|x| x + 100.0));
        input.extend([0.5, 0.25]);
        assert_eq!(input.len(), config.dim());
        let out = m.observations(&input);
        assert_eq!(out[..16], expect_frame[..]);
        let second: Vec<f32> = expect_frame
            .iter()
            .map(|x| x.signum() * (x.abs() + 100.0))
            .collect();
        assert_eq!(out[16..32], second[..]);
        assert_eq!(out[32..], [0.5, -0.25]);
        // (v, ω) ↔ (v, −ω); straight and stop are their own mirrors.
        let table = ActionTable::default();
        let commands: Vec<(f64, f64)> = table.commands().collect();
        for (a, &(v, w)) in commands.iter().enumerate() {
            assert_eq!(commands[m.action(a as i64) as usize], (v, -w));
        }
    }

    #[test]
    fn what_has_no_mirror_is_named() {
        let pose = ObservationConfig {
            pose: true,
            ..ObservationConfig::default()
        };
        let e = mirror(&pose, &ActionTable::default()).unwrap_err();
        assert!(e.contains("observation.pose"), "{e}");
        let lopsided = ActionTable {
            angular: vec![0.0, 1.0],
            ..ActionTable::default()
        };
        let e = mirror(&ObservationConfig::default(), &lopsided).unwrap_err();
        assert!(e.contains("actions"), "{e}");
    }
}
