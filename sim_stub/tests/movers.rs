//! Moving obstacles: they walk their paths back and forth, turn at walls and at the robot,
//! are seen by the lidar and felt by the collision test, never appear in the map, and
//! differ by episode seed only.

use sim_stub::{
    Pose2, Simulator, Velocity, World, WorldSpec,
    world::{OccupancyMap, map::Cell},
};

/// A 4 m × 3 m room with one mover of `mover` (YAML flow mapping) and nothing else.
fn room(mover: &str) -> World {
    let text = format!(
        "name: movers\nbounds: {{min: [0, 0], max: [4, 3]}}\nwalls:\n  - polyline: [[0, 0], [4, 0], [4, 3], [0, 3], [0, 0]]\n\
         start_region: {{min: [0.3, 0.3], max: [0.6, 0.6]}}\ngoal_region: {{min: [3.4, 2.4], max: [3.7, 2.7]}}\n\
         episode: {{min_separation: 1.0, clearance: 0.1}}\nmovers:\n  - {mover}\n"
    );
    World::new(WorldSpec::from_yaml(&text, "movers.yaml").unwrap()).unwrap()
}

fn error(mover: &str) -> String {
    let text = format!(
        "name: m\nbounds: {{min: [0, 0], max: [4, 3]}}\nwalls:\n  - polyline: [[0, 0], [4, 0], [4, 3], [0, 3], [0, 0]]\nmovers:\n  - {mover}\n"
    );
    match WorldSpec::from_yaml(&text, "m.yaml") {
        Err(e) => e.to_string(),
        Ok(spec) => World::new(spec).unwrap_err().to_string(),
    }
}

fn sim_at(world: World, x: f64, y: f64, yaw: f64) -> Simulator {
    let mut sim = Simulator::new(world, 1, 50.0).unwrap();
    sim.reset_episode_given(Pose2 { x, y, yaw }, [3.5, 2.5])
        .unwrap();
    sim
}

fn mover_x(sim: &Simulator) -> f64 {
    sim.movers().iter().next().unwrap().position()[0]
}

#[test]
fn a_mover_walks_its_path_back_and_forth_at_its_speed() {
    // 2 m at 0.5 m/s: 4 s out, 4 s back. The robot sits in a corner, out of the way.
    let world = room("{circle: {radius: 0.1}, path: [[1, 2], [3, 2]], speed: 0.5}");
    let mut sim = sim_at(world, 0.4, 0.4, 0.0);
    let start = mover_x(&sim);
    let mut xs = vec![start];
    for _ in 0..80 {
        sim.step(0.1);
        xs.push(mover_x(&sim));
    }
    for pair in xs.windows(2) {
        let moved = (pair[1] - pair[0]).abs();
        // 0.05 m a step, less where it turned at an end within the step.
        assert!(moved <= 0.05 + 1e-9, "{pair:?}");
    }
    assert!(xs.iter().all(|x| (1.0 - 1e-9..=3.0 + 1e-9).contains(x)));
    // In 8 s it covers the whole path both ways: both ends reached.
    let (lo, hi) = xs
        .iter()
        .fold((f64::MAX, f64::MIN), |(a, b), &x| (a.min(x), b.max(x)));
    assert!(lo < 1.05 && hi > 2.95, "{lo} {hi}");
    // And a full period later it is back where it began.
    assert!((xs[80] - start).abs() < 1e-6, "{} vs {start}", xs[80]);
}

#[test]
fn a_mover_turns_back_at_a_wall_across_its_path() {
    let text = "name: wall\nbounds: {min: [0, 0], max: [4, 3]}\nwalls:\n  - polyline: [[0, 0], [4, 0], [4, 3], [0, 3], [0, 0]]\n  - segment: [[2, 1.5], [2, 3]]\n\
                start_region: {min: [0.3, 0.3], max: [0.6, 0.6]}\nmovers:\n  - {circle: {radius: 0.1}, path: [[1, 2], [3, 2]], speed: 0.5}\n";
    let world = World::new(WorldSpec::from_yaml(text, "wall.yaml").unwrap()).unwrap();
    let mut sim = sim_at(world, 0.4, 0.4, 0.0);
    for _ in 0..200 {
        sim.step(0.05);
        let x = mover_x(&sim);
        // Never through the wall at x = 2 (the disc's edge stays on its side).
        assert!(!(1.9..=2.1).contains(&x), "x = {x}");
    }
}

#[test]
fn the_lidar_sees_a_mover_and_the_map_does_not() {
    // A still mover 1 m ahead of the robot, between it and the far wall 3 m away.
    let world = room("{box: {size: [0.2, 0.6]}, path: [[2, 1.5], [2, 1.6]], speed: 0.0}");
    let map = OccupancyMap::of_world(&world, 0.05);
    let (i, j) = map.cell_of([2.0, 1.5]);
    assert_eq!(map.cell(i, j), Cell::Free, "a mover is never in /map");
    let mut sim = sim_at(world, 0.8, 1.5, 0.0);
    let ranges = sim.scan();
    // Beam 0 points along +x: the box's near face at x = 1.9.
    let at = sim.movers().iter().next().unwrap().position();
    let expected = at[0] - 0.1 - 0.8;
    assert!(
        (f64::from(ranges[0]) - expected).abs() < 1e-4,
        "{} vs {expected}",
        ranges[0]
    );
    // Beam 180 (backwards) still sees the wall at x = 0.
    assert!(
        (f64::from(ranges[180]) - 0.8).abs() < 1e-4,
        "{}",
        ranges[180]
    );
}

#[test]
fn the_robot_stops_at_a_mover_it_drives_into() {
    let world = room("{circle: {radius: 0.2}, path: [[2, 1.5], [2, 1.6]], speed: 0.0}");
    let mut sim = sim_at(world, 1.0, 1.5, 0.0);
    sim.set_command(Velocity {
        linear: 0.22,
        angular: 0.0,
    })
    .unwrap();
    let mut contact = false;
    for _ in 0..40 {
        contact |= sim.step(0.25).contact;
    }
    assert!(contact);
    let m = sim.movers().iter().next().unwrap().position();
    let gap = (m[0] - sim.pose().x).hypot(m[1] - sim.pose().y) - 0.2 - 0.105;
    assert!((0.0..0.01).contains(&gap), "gap {gap}");
}

#[test]
fn a_mover_that_reaches_a_standing_robot_is_a_contact() {
    let world = room("{circle: {radius: 0.15}, path: [[3.5, 1.5], [0.5, 1.5]], speed: 0.3}");
    let mut sim = sim_at(world, 1.5, 1.5, 0.0);
    let mut contact = false;
    for _ in 0..200 {
        contact |= sim.step(0.1).contact;
        let m = sim.movers().iter().next().unwrap().position();
        let gap = (m[0] - sim.pose().x).hypot(m[1] - sim.pose().y) - 0.15 - 0.105;
        assert!(gap > -1e-6, "the mover went into the robot: {gap}");
    }
    assert!(contact, "a mover on the robot's line never reached it");
}

#[test]
fn phases_and_jitter_follow_the_episode_seed() {
    let world =
        room("{circle: {radius: 0.1}, path: [[1, 2], [3, 2], [3, 1]], speed: 0.3, jitter: 0.05}");
    let run = |seed: u64| {
        let mut sim = Simulator::new(world.clone(), 0, 50.0).unwrap();
        sim.reset_episode_random(Some(seed)).unwrap();
        (0..50)
            .map(|_| {
                sim.step(0.25);
                sim.movers().iter().next().unwrap().position()
            })
            .collect::<Vec<_>>()
    };
    assert_eq!(run(7), run(7));
    assert_ne!(run(7), run(8));
    // A world reset puts the movers back where the episode began.
    let mut sim = Simulator::new(world, 0, 50.0).unwrap();
    sim.reset_episode_random(Some(7)).unwrap();
    let begin = mover_x(&sim);
    sim.step(2.0);
    assert_ne!(mover_x(&sim), begin);
    sim.reset_world();
    assert_eq!(mover_x(&sim), begin);
}

#[test]
fn a_mover_starts_clear_of_the_robot() {
    // The path runs through the start region: the drawn phase keeps away from the robot.
    let world = room("{circle: {radius: 0.1}, path: [[0.2, 0.45], [3.8, 0.45]], speed: 0.2}");
    for seed in 0..50 {
        let mut sim = Simulator::new(world.clone(), 0, 50.0).unwrap();
        sim.reset_episode_random(Some(seed)).unwrap();
        let m = sim.movers().iter().next().unwrap().position();
        let p = sim.pose();
        assert!(
            (m[0] - p.x).hypot(m[1] - p.y) > 0.105 + 0.1 + 0.3,
            "seed {seed}"
        );
    }
}

#[test]
fn a_mover_starts_clear_of_the_goal() {
    // The path runs through the goal region (and far from the start): the drawn phase keeps
    // it off the goal, so no trial begins with its goal under a mover.
    let world = room("{circle: {radius: 0.1}, path: [[2.0, 2.55], [3.8, 2.55]], speed: 0.2}");
    for seed in 0..50 {
        let mut sim = Simulator::new(world.clone(), 0, 50.0).unwrap();
        let episode = sim.reset_episode_random(Some(seed)).unwrap();
        let m = sim.movers().iter().next().unwrap().position();
        let g = episode.goal;
        assert!(
            (m[0] - g[0]).hypot(m[1] - g[1]) > 0.105 + 0.1 + 0.3,
            "seed {seed}: mover at {m:?}, goal at {g:?}"
        );
    }
}

#[test]
fn bad_movers_are_named() {
    for (mover, field) in [
        ("{path: [[1, 1], [2, 1]], speed: 0.2}", "movers[0].circle"),
        (
            "{circle: {radius: 0.1}, box: {size: [1, 1]}, path: [[1, 1], [2, 1]], speed: 0.2}",
            "movers[0].circle",
        ),
        (
            "{circle: {radius: -0.1}, path: [[1, 1], [2, 1]], speed: 0.2}",
            "movers[0].circle.radius",
        ),
        (
            "{box: {size: [0, 1]}, path: [[1, 1], [2, 1]], speed: 0.2}",
            "movers[0].box.size",
        ),
        (
            "{circle: {radius: 0.1}, path: [[1, 1]], speed: 0.2}",
            "movers[0].path",
        ),
        (
            "{circle: {radius: 0.1}, path: [[1, 1], [9, 1]], speed: 0.2}",
            "movers[0].path",
        ),
        (
            "{circle: {radius: 0.1}, path: [[1, 1], [1, 1]], speed: 0.2}",
            "movers[0].path",
        ),
        (
            "{circle: {radius: 0.1}, path: [[1, 1], [2, 1]], speed: -1}",
            "movers[0].speed",
        ),
        (
            "{circle: {radius: 0.1}, path: [[1, 1], [2, 1]], speed: .nan}",
            "movers[0].speed",
        ),
        (
            "{circle: {radius: 0.1}, path: [[1, 1], [2, 1]], speed: 0.2, jitter: -1}",
            "movers[0].jitter",
        ),
        (
            "{circle: {radius: 0.1}, path: [[1, 1], [2, 1]], speed: 0.2, colour: red}",
            "colour",
        ),
    ] {
        let e = error(mover);
        assert!(e.contains(field), "{mover}: {e}");
    }
}

#[test]
fn any_world_takes_a_mover_count() {
    let plain = World::load("paper").unwrap();
    let moving = World::load("paper:movers=3").unwrap();
    assert_eq!(moving.spec.name, "paper:movers=3");
    assert_eq!(moving.spec.movers.len(), 3);
    assert_eq!(moving.spec.obstacles, plain.spec.obstacles);
    assert_eq!(
        moving.spec.movers,
        World::load("paper:movers=3").unwrap().spec.movers
    );
    for bad in ["paper:movers=x", "paper:movers=65", "paper:movers=-1"] {
        let e = World::load(bad).unwrap_err().to_string();
        assert!(e.contains("movers="), "{bad}: {e}");
    }
}
