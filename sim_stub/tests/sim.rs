//! The simulator library without DDS: shipped worlds, lidar against brute force, no
//! tunnelling, episode validity and determinism.

use proptest::prelude::*;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use sim_stub::{
    Pose2, Simulator, Velocity, World, WorldSpec, episode,
    world::{Obstacle, Region, Wall},
};

fn shipped(name: &str) -> World {
    World::load(name).unwrap_or_else(|e| panic!("{name}: {e}"))
}

#[test]
fn shipped_worlds_are_valid_and_as_described() {
    for name in ["empty", "corridor", "paper", "deadzones"] {
        let w = shipped(name);
        assert_eq!(w.spec.name, name);
    }
    assert!(shipped("paper").spec.obstacles.len() >= 10);
    assert!(shipped("empty").spec.obstacles.is_empty());
}

fn room_with(obstacles: Vec<Obstacle>) -> WorldSpec {
    WorldSpec {
        name: "random".into(),
        bounds: Region {
            min: [-3.0, -3.0],
            max: [3.0, 3.0],
        },
        walls: vec![Wall::Polyline(vec![
            [-3.0, -3.0],
            [3.0, -3.0],
            [3.0, 3.0],
            [-3.0, 3.0],
            [-3.0, -3.0],
        ])],
        obstacles,
        movers: vec![],
        robot: Default::default(),
        lidar: Default::default(),
        start_region: None,
        goal_region: None,
        episode: Default::default(),
    }
}

fn obstacle() -> impl Strategy<Value = Obstacle> {
    let center = (-2.5..2.5f64, -2.5..2.5f64).prop_map(|(x, y)| [x, y]);
    prop_oneof![
        (center.clone(), 0.05..0.8f64, 0.05..0.8f64, -3.0..3.0f64).prop_map(
            |(center, w, h, yaw)| Obstacle::Box {
                center,
                size: [w, h],
                yaw
            }
        ),
        (center.clone(), 0.05..0.5f64)
            .prop_map(|(center, radius)| Obstacle::Circle { center, radius }),
        (center, 0.1..0.4f64).prop_map(|(c, r)| Obstacle::Polygon {
            points: (0..5)
                .map(|k| {
                    let a = k as f64 * std::f64::consts::TAU / 5.0;
                    [c[0] + r * a.cos(), c[1] + r * a.sin()]
                })
                .collect()
        }),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    #[test]
    fn lidar_matches_brute_force_on_random_worlds(obstacles in prop::collection::vec(obstacle(), 1..15), seed in any::<u64>()) {
        let Ok(world) = World::new(room_with(obstacles)) else { return Ok(()) }; // e.g. fully blocked
        let mut sim = Simulator::new(world, seed, 50.0).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        for _ in 0..4 {
            let pose = sim.pose();
            let fast = sim.scan();
            let slow = sim.lidar().scan_brute_force(sim.world(), pose, &mut rng);
            prop_assert_eq!(fast.len(), 360);
            for (i, (a, b)) in fast.iter().zip(&slow).enumerate() {
                prop_assert!(a == b || (a - b).abs() < 1e-4, "beam {}: bvh {} vs brute force {}", i, a, b);
            }
            sim.reset_episode_random(None).unwrap();
        }
    }

    #[test]
    fn random_driving_never_enters_an_obstacle(seed in any::<u64>(), commands in prop::collection::vec((-0.5..0.5f64, -4.0..4.0f64, 0.05..1.0f64), 1..60)) {
        let world = World::load("paper").unwrap();
        let radius = world.spec.robot.radius;
        // 5 Hz physics: 4.4 cm per step at top speed, coarse against 0.3 m obstacles.
        let mut sim = Simulator::new(world, seed, 5.0).unwrap();
        for (v, w, duration) in commands {
            sim.set_command(Velocity { linear: v, angular: w }).unwrap();
            sim.step(duration);
            let p = sim.pose();
            prop_assert!(sim.world().distance_to_obstacles([p.x, p.y]) >= radius - 1e-4, "penetrated at {:?}", p);
        }
    }
}

#[test]
fn top_speed_coarse_step_stops_at_a_thin_wall() {
    // A zero-thickness wall 0.5 m ahead; one 10 s physics step at top speed would carry the
    // robot 2.2 m, far past it.
    let mut spec = room_with(vec![]);
    spec.walls.push(Wall::Segment([[0.5, -1.0], [0.5, 1.0]]));
    let world = World::new(spec).unwrap();
    let radius = world.spec.robot.radius;
    let mut sim = Simulator::new(world, 1, 0.1).unwrap();
    sim.reset_episode_given(
        Pose2 {
            x: 0.0,
            y: 0.0,
            yaw: 0.0,
        },
        [-2.0, 0.0],
    )
    .unwrap();
    sim.set_command(Velocity {
        linear: 0.22,
        angular: 0.0,
    })
    .unwrap();
    // Reach top speed first (acceleration limit), then the long step.
    let report = sim.step(10.0);
    assert!(report.contact);
    let x = sim.pose().x;
    assert!(
        x < 0.5 - radius + 1e-3 && x > 0.5 - radius - 0.01,
        "stopped at {x}"
    );
    assert_eq!(sim.velocity(), Velocity::default());
    // Pushing on does not pass through; backing away works.
    sim.set_command(Velocity {
        linear: 0.22,
        angular: 0.0,
    })
    .unwrap();
    assert!(sim.step(5.0).contact);
    assert!(sim.pose().x < 0.5 - radius + 1e-3);
    sim.set_command(Velocity {
        linear: -0.2,
        angular: 0.0,
    })
    .unwrap();
    assert!(!sim.step(1.0).contact);
    assert!(sim.pose().x < 0.3);
}

#[test]
fn odometry_follows_the_closed_form_arc() {
    let world = shipped("empty");
    let mut sim = Simulator::new(world, 3, 50.0).unwrap();
    sim.reset_episode_given(
        Pose2 {
            x: 0.0,
            y: -0.5,
            yaw: 0.0,
        },
        [1.0, 1.0],
    )
    .unwrap();
    // Within the wheels' reach (0.15 ± 0.04 m/s), so the arc is the one commanded.
    let (v, w) = (0.15, 0.5);
    sim.set_command(Velocity {
        linear: v,
        angular: w,
    })
    .unwrap();
    sim.step(1.0); // spin up (acceleration limits), then measure from here
    let p0 = sim.pose();
    sim.step(2.0);
    let p = sim.pose();
    let r = v / w;
    let expect_x = p0.x + r * ((p0.yaw + w * 2.0).sin() - p0.yaw.sin());
    let expect_y = p0.y - r * ((p0.yaw + w * 2.0).cos() - p0.yaw.cos());
    assert!(
        (p.x - expect_x).abs() < 1e-9 && (p.y - expect_y).abs() < 1e-9,
        "{p:?} vs ({expect_x}, {expect_y})"
    );
    assert!((sim.time() - 3.0).abs() < 1e-9);
}

#[test]
fn non_finite_commands_stop_the_robot() {
    let mut sim = Simulator::new(shipped("empty"), 3, 50.0).unwrap();
    sim.set_command(Velocity {
        linear: 0.2,
        angular: 0.0,
    })
    .unwrap();
    sim.step(0.5);
    assert!(sim.velocity().linear > 0.0);
    assert!(
        sim.set_command(Velocity {
            linear: f64::NAN,
            angular: 0.0
        })
        .is_err()
    );
    assert_eq!(sim.velocity(), Velocity::default());
    let before = sim.pose();
    sim.step(0.5);
    assert_eq!(sim.pose(), before);
}

#[test]
fn episodes_are_valid_and_seeded() {
    for name in ["empty", "corridor", "paper", "deadzones"] {
        let world = shipped(name);
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        for _ in 0..200 {
            let (start, goal) = episode::sample(&world, &mut rng).unwrap();
            episode::validate(&world, start, goal).unwrap();
            assert!(
                (start.x - goal[0]).hypot(start.y - goal[1]) >= world.spec.episode.min_separation
            );
            assert!(
                world.distance_to_obstacles([start.x, start.y])
                    >= world.spec.robot.radius + world.spec.episode.clearance
            );
        }
        let a: Vec<_> = {
            let mut s = Simulator::new(world.clone(), 5, 50.0).unwrap();
            (0..20)
                .map(|_| s.reset_episode_random(None).unwrap())
                .collect()
        };
        let b: Vec<_> = {
            let mut s = Simulator::new(world.clone(), 5, 50.0).unwrap();
            (0..20)
                .map(|_| s.reset_episode_random(None).unwrap())
                .collect()
        };
        assert_eq!(a, b, "{name}: same seed, same episodes");
        assert_eq!(
            episode::sample_seeded(&world, 9).unwrap(),
            episode::sample_seeded(&world, 9).unwrap()
        );
    }
}

#[test]
fn invalid_given_episode_leaves_the_world_unchanged() {
    let mut sim = Simulator::new(shipped("paper"), 3, 50.0).unwrap();
    let before = (sim.episode(), sim.pose());
    // Inside the circle obstacle at (0.6, -0.6).
    assert!(
        sim.reset_episode_given(
            Pose2 {
                x: 0.6,
                y: -0.6,
                yaw: 0.0
            },
            [2.5, 2.5]
        )
        .is_err()
    );
    assert!(
        sim.reset_episode_given(
            Pose2 {
                x: 10.0,
                y: 0.0,
                yaw: 0.0
            },
            [2.5, 2.5]
        )
        .is_err()
    );
    assert!(
        sim.reset_episode_given(
            Pose2 {
                x: -2.5,
                y: 2.5,
                yaw: f64::NAN
            },
            [2.5, 2.5]
        )
        .is_err()
    );
    assert_eq!((sim.episode(), sim.pose()), before);
}

/// A simulator on `empty` with the robot at the room's centre facing +x (walls 2 m away).
fn in_the_middle_of_empty(seed: u64) -> Simulator {
    let mut sim = Simulator::new(shipped("empty"), seed, 50.0).unwrap();
    let centre = Pose2 {
        x: 0.0,
        y: 0.0,
        yaw: 0.0,
    };
    sim.reset_episode_given(centre, [1.0, 1.0]).unwrap();
    sim
}

#[test]
fn scan_ranges_follow_rep_117() {
    let mut sim = in_the_middle_of_empty(3);
    let scan = sim.scan();
    // 2 m to every wall: all within 3.5 m; beam 0 points +x.
    assert!((scan[0] - 2.0).abs() < 1e-5 && (scan[90] - 2.0).abs() < 1e-5);
    // From a corner area the far diagonal is beyond range_max: +inf, never a clamp.
    sim.reset_episode_given(
        Pose2 {
            x: -1.7,
            y: -1.7,
            yaw: 0.0,
        },
        [1.0, 1.0],
    )
    .unwrap();
    let scan = sim.scan();
    assert!(scan[45].is_infinite() && scan[45] > 0.0, "{}", scan[45]);
    assert!(
        scan.iter()
            .all(|r| r.is_infinite() || (0.12..=3.5).contains(r))
    );
}

#[test]
fn sim_time_is_whole_steps_however_long_the_simulator_has_run() {
    // 0.25 s steps at 50 Hz physics: 12 substeps of 20 ms and one of 10 ms. A float sum
    // drifts by a nanosecond now and then; the stamps must not, or the same episode's
    // duration differs between a run and its resumed copy.
    let mut sim = Simulator::new(shipped("empty"), 3, 50.0).unwrap();
    for n in 1..=20_000_i64 {
        sim.step(0.25);
        assert_eq!(sim.time_ns(), n * 250_000_000, "after {n} steps");
    }
    sim.reset_simulation();
    assert_eq!(sim.time_ns(), 0);
}

/// Issue 40: a TurtleBot3's lidar sits 3.2 cm behind the centre; its rays start there, and
/// `/tf_static` says so.
#[test]
fn issue_40_the_lidar_casts_from_its_mount_and_tf_static_says_where() {
    // Facing +x: the wall behind is 2 m from the centre.
    let mut sim = in_the_middle_of_empty(0);
    let spec = sim.lidar().spec.clone();
    let beam = |angle: f64| {
        (((angle - spec.angle_min) / spec.angle_increment()).round() as usize) % spec.beams as usize
    };
    let (ahead, behind) = (beam(0.0), beam(std::f64::consts::PI));
    let centred = sim.scan();
    sim.set_lidar_mount(sim_stub::world::spec::LDS01_MOUNT);
    let mounted = sim.scan();
    let wall = |ranges: &[f32], k: usize| f64::from(ranges[k]);
    assert!((wall(&centred, behind) - wall(&centred, ahead)).abs() < 1e-4);
    assert!((wall(&mounted, behind) - (wall(&centred, behind) - 0.032)).abs() < 1e-4);
    assert!((wall(&mounted, ahead) - (wall(&centred, ahead) + 0.032)).abs() < 1e-4);
    let frames = sim_stub::messages::tf_static(&sim, &sim_stub::messages::Frames::default());
    let mount = frames
        .transforms
        .iter()
        .find(|t| t.child_frame_id == "base_scan")
        .expect("base_footprint -> base_scan on /tf_static");
    assert_eq!(mount.header.frame_id, "base_footprint");
    let t = mount.transform.translation;
    assert_eq!([t.x, t.y, t.z], [-0.032, 0.0, 0.172]);
    // The lds01 profile carries it too, and a world file can say it.
    let mut lds01 = Simulator::new(shipped("empty"), 0, 50.0).unwrap();
    lds01.set_imperfections(
        sim_stub::imperfect::Imperfections {
            lidar_profile: sim_stub::imperfect::LidarProfile::Lds01,
            ..Default::default()
        },
        0.25,
    );
    assert_eq!(lds01.lidar().spec.mount, sim_stub::world::spec::LDS01_MOUNT);
    let mut spec = shipped("empty").spec;
    spec.lidar.mount = [0.0, 0.0, 0.0, f64::NAN];
    let e = World::new(spec).unwrap_err().to_string();
    assert!(e.contains("mount"), "{e}");
}
