//! Issue 40: a policy on a robot sim_stub did not assume. A TurtleBot3's lidar sits 3.2 cm
//! behind the base's centre; once every beam is placed in the base frame, the committed
//! policy drives the episodes it drove with the lidar on the centre, and nothing behind the
//! robot reads as a collision.

use std::path::{Path, PathBuf};

use learner::{
    checkpoint,
    config::{Profile, TrainConfig},
    env::{Frame, ScanFilter, scan_frame::to_base_frame},
    eval,
};
use pernav_msgs::sensor_msgs::LaserScan;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use sim_stub::{
    Lidar, LidarSpec, Pose2, World,
    imperfect::{Imperfections, LidarProfile},
    movers::Movers,
    world::spec::LDS01_MOUNT,
};

fn committed(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../results")
        .join(name)
}

const MOUNT: Frame = Frame {
    x: LDS01_MOUNT[0],
    y: LDS01_MOUNT[1],
    yaw: LDS01_MOUNT[3],
};

/// The scan a robot at `pose` takes with its lidar at `mount` (exact ranges).
fn scan_at(world: &World, pose: Pose2, mount: [f64; 4]) -> LaserScan {
    let spec = LidarSpec {
        mount,
        ..world.spec.lidar.clone()
    };
    let lidar = Lidar::new(spec.clone());
    let mut ranges = vec![];
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    lidar.scan_into(world, &Movers::new(world), pose, &mut rng, &mut ranges);
    message(&spec, ranges)
}

/// `ranges` as the LaserScan a lidar of `spec` publishes.
fn message(spec: &LidarSpec, ranges: Vec<f32>) -> LaserScan {
    LaserScan {
        angle_min: spec.angle_min as f32,
        angle_increment: spec.angle_increment() as f32,
        range_min: spec.range_min as f32,
        range_max: spec.range_max as f32,
        ranges,
        ..LaserScan::default()
    }
}

/// Each of 15 sectors' nearest range, as the policies' observation takes it.
fn sectors(scan: &LaserScan) -> Vec<f32> {
    scan.ranges
        .chunks(scan.ranges.len() / 15)
        .map(|c| c.iter().copied().fold(f32::INFINITY, f32::min))
        .collect()
}

#[test]
fn issue_40_a_lidar_behind_the_centre_is_seen_from_the_centre() {
    // Solid obstacles: a zero-thickness wall's tip, seen end on, is hit or missed by where
    // the rays happen to pass (from the centre as from the mount), whatever frame they are in.
    let world = World::load("gen:clutter:3").unwrap();
    let (mut poses, mut sectors_compared, mut off) = (0, 0, 0);
    let mut nearest_worst = 0.0f32;
    let nearest = |s: &LaserScan| s.ranges.iter().copied().fold(f32::INFINITY, f32::min);
    for i in 0..40 {
        for j in 0..40 {
            let pose = Pose2 {
                x: -2.4 + 0.12 * f64::from(i),
                y: -2.4 + 0.12 * f64::from(j),
                yaw: 0.37 * f64::from(i * 40 + j),
            };
            // Nearer than 0.152 m behind, the lidar is within its range_min of the wall and
            // reads -inf (too close), which stays -inf: the collision rule's, as on the centre.
            if world.distance_to_obstacles([pose.x, pose.y]) < 0.16 {
                continue;
            }
            let centre = scan_at(&world, pose, [0.0; 4]);
            let mut mounted = scan_at(&world, pose, LDS01_MOUNT);
            to_base_frame(&mut mounted, &MOUNT, "base_footprint");
            poses += 1;
            nearest_worst = nearest_worst.max((nearest(&centre) - nearest(&mounted)).abs());
            for (a, b) in sectors(&centre).iter().zip(sectors(&mounted)) {
                if a.is_finite() && *a < 1.0 {
                    sectors_compared += 1;
                    off += usize::from((a - b).abs() > 0.01);
                }
            }
        }
    }
    assert!(poses > 500);
    // The nearest return, what the collision rule and the shield's margin act on: within a
    // centimetre (the mount's rays sample a 0.1 m disc at other points than the centre's).
    // A sector's nearest range too, but where an obstacle's silhouette falls on a sector's
    // edge one bin decides which sector has it: 2.0 % of sectors under 1 m here, against
    // most of them off by the mount's 3.2 cm with the scan taken as centred.
    assert!(
        nearest_worst < 0.015,
        "nearest return off by {nearest_worst} m"
    );
    let share = off as f64 / sectors_compared as f64;
    assert!(
        share < 0.03,
        "{off} of {sectors_compared} sectors off by more than 1 cm"
    );

    // A wall 0.16 m behind the centre: 0.128 m from the lidar, inside the 0.13 m collision
    // rule when taken as the centre's range; 0.16 m once placed in the base frame.
    let room = World::load("empty").unwrap();
    let behind = Pose2 {
        x: -1.84,
        y: 0.0,
        yaw: 0.0,
    };
    let mut mounted = scan_at(&room, behind, LDS01_MOUNT);
    assert!(
        (nearest(&mounted) - 0.128).abs() < 1e-3,
        "{}",
        nearest(&mounted)
    );
    to_base_frame(&mut mounted, &MOUNT, "base_footprint");
    assert!(
        (nearest(&mounted) - 0.16).abs() < 1e-3,
        "{}",
        nearest(&mounted)
    );
}

#[test]
fn issue_40_a_lidar_behind_the_centre_drives_the_same_episodes_in_process() {
    let (agent, trained) =
        checkpoint::load_agent(&committed("table2/ddqn_per_paper"), tch::Device::Cpu).unwrap();
    let run = |mount: Option<[f64; 4]>| {
        let mut config = trained.clone();
        config.lidar_mount = mount;
        config.threads = 1;
        let mut envs = vec![config.inproc().unwrap()];
        eval::evaluate(&agent, &config, &mut envs, 20, 4040, 0, |_| {})
            .unwrap()
            .1
    };
    let centred = run(None);
    let mounted = run(Some(LDS01_MOUNT));
    let outcomes =
        |trials: &[eval::Trial]| -> Vec<_> { trials.iter().map(|t| t.result.outcome).collect() };
    assert_eq!(outcomes(&mounted), outcomes(&centred));
    // Not the same decisions to the bit: a sector's nearest range moves by millimetres, and
    // where two actions' values all but tie that turns the choice; the trips stay the same.
    let total =
        |trials: &[eval::Trial]| -> f64 { trials.iter().map(|t| t.result.path_length).sum() };
    let ratio = total(&mounted) / total(&centred);
    assert!((ratio - 1.0).abs() < 0.03, "path length ratio {ratio}");
}

/// The share of `scans` LDS-01 scans, from a TurtleBot3 at `pose`, whose nearest return in
/// the base frame (after `filter`) is under the tuned profile's collision rule.
fn false_alarms(world: &World, pose: Pose2, filter: &ScanFilter, scans: u32) -> f64 {
    let imperfect = Imperfections {
        lidar_profile: LidarProfile::Lds01,
        ..Imperfections::default()
    };
    let lidar = Lidar::with(world.spec.lidar.clone(), &imperfect);
    let collision = TrainConfig::profile(Profile::Tuned)
        .reward
        .collision_distance as f32;
    let mut rng = ChaCha8Rng::seed_from_u64(40);
    let mut under = 0;
    for _ in 0..scans {
        let mut ranges = vec![];
        lidar.scan_into(world, &Movers::new(world), pose, &mut rng, &mut ranges);
        let mut scan = message(&lidar.spec, ranges);
        filter.apply(&mut scan);
        to_base_frame(&mut scan, &MOUNT, "base_footprint");
        // The collision rule's reading: -inf (too close to measure) counts as 0.
        let nearest = scan.ranges.iter().copied().fold(f32::INFINITY, f32::min);
        under += u32::from(nearest < collision);
    }
    f64::from(under) / f64::from(scans)
}

#[test]
fn issue_40_the_lds01_noise_trips_the_collision_rule_only_through_a_filter_less_scan() {
    // A wall 0.16 m ahead of the centre, 3 cm outside the collision rule; then 0.12 m, inside.
    let room = World::load("empty").unwrap();
    let at = |clearance: f64| Pose2 {
        x: 2.0 - clearance,
        y: 0.0,
        yaw: 0.0,
    };
    let raw = ScanFilter { median: 1 };
    let median = ScanFilter { median: 5 };
    let unfiltered = false_alarms(&room, at(0.16), &raw, 400);
    assert!(unfiltered > 0.2, "{unfiltered}");
    let filtered = false_alarms(&room, at(0.16), &median, 400);
    assert!(filtered < 0.01, "{filtered}");
    // What is inside the rule stays inside it.
    let inside = false_alarms(&room, at(0.12), &median, 400);
    assert!(inside > 0.99, "{inside}");
}
