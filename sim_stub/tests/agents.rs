//! Agents: movers that walk to goals of their own by the social force model, keep clear of
//! walls, of each other and (unless told not to see it) of the robot, and replay exactly
//! from the episode's seed.

use sim_stub::{Pose2, Simulator, World, WorldSpec};

/// A 4 m × 3 m room with `movers` (YAML flow mappings) and a box in the middle.
fn room(movers: &[&str]) -> World {
    let list: String = movers.iter().map(|m| format!("  - {m}\n")).collect();
    let text = format!(
        "name: agents\nbounds: {{min: [0, 0], max: [4, 3]}}\nwalls:\n  - polyline: [[0, 0], [4, 0], [4, 3], [0, 3], [0, 0]]\n\
         obstacles:\n  - box: {{center: [2, 1.5], size: [0.4, 0.4]}}\n\
         start_region: {{min: [0.3, 0.3], max: [0.6, 0.6]}}\ngoal_region: {{min: [3.4, 2.4], max: [3.7, 2.7]}}\n\
         episode: {{min_separation: 1.0, clearance: 0.1}}\nmovers:\n{list}"
    );
    World::new(WorldSpec::from_yaml(&text, "agents.yaml").unwrap()).unwrap()
}

fn error(mover: &str) -> String {
    let text = format!(
        "name: m\nbounds: {{min: [0, 0], max: [4, 3]}}\nwalls:\n  - polyline: [[0, 0], [4, 0], [4, 3], [0, 3], [0, 0]]\n\
         obstacles:\n  - box: {{center: [2, 1.5], size: [0.4, 0.4]}}\nmovers:\n  - {mover}\n"
    );
    match WorldSpec::from_yaml(&text, "m.yaml") {
        Err(e) => e.to_string(),
        Ok(spec) => World::new(spec)
            .err()
            .map_or("accepted".into(), |e| e.to_string()),
    }
}

fn sim_at(world: World, x: f64, y: f64) -> Simulator {
    let mut sim = Simulator::new(world, 1, 50.0).unwrap();
    sim.reset_episode_given(Pose2 { x, y, yaw: 0.0 }, [3.5, 2.5])
        .unwrap();
    sim
}

/// Smallest gap between any two movers' surfaces (discs), and from any to a wall.
fn gaps(sim: &Simulator, world: &World) -> (f64, f64) {
    let movers: Vec<_> = sim.movers().iter().collect();
    let mut between = f64::INFINITY;
    let mut to_wall = f64::INFINITY;
    for (i, a) in movers.iter().enumerate() {
        let (p, r) = (a.position(), a.reach());
        to_wall = to_wall.min(world.distance_to_obstacles(p) - r);
        for b in &movers[i + 1..] {
            between = between.min(b.distance_to(p) - r);
        }
    }
    (between, to_wall)
}

#[test]
fn an_agent_walks_to_goals_of_its_own_around_walls_and_obstacles() {
    let world = room(&["{circle: {radius: 0.15}, speed: 0.3, agent: {}}"]);
    let mut sim = sim_at(world.clone(), 0.4, 0.4);
    let mut goals = vec![sim.movers().iter().next().unwrap().goal().unwrap()];
    let mut walked = 0.0;
    let mut last = sim.movers().iter().next().unwrap().position();
    for _ in 0..600 {
        sim.step(0.1);
        let m = sim.movers().iter().next().unwrap();
        let (p, goal) = (m.position(), m.goal().unwrap());
        walked += (p[0] - last[0]).hypot(p[1] - last[1]);
        last = p;
        if goals.last() != Some(&goal) {
            goals.push(goal);
        }
        let (_, to_wall) = gaps(&sim, &world);
        assert!(to_wall > 0.0, "the agent entered a wall at {p:?}");
        // Never faster than its speed cap (1.3 × 0.3 m/s).
        let v = m.velocity();
        assert!(v[0].hypot(v[1]) <= 0.39 + 1e-9, "{v:?}");
    }
    // 60 s at up to 0.3 m/s, goals ≥ 1 m apart: several reached.
    assert!(goals.len() >= 4, "goals {goals:?}");
    assert!(walked > 8.0, "walked {walked} m");
}

#[test]
fn agents_keep_clear_of_each_other_and_of_a_robot_they_see() {
    let agents: Vec<String> = (0..6)
        .map(|i| {
            format!(
                "{{circle: {{radius: 0.{}}}, speed: 0.25, agent: {{}}}}",
                10 + i
            )
        })
        .collect();
    let agents: Vec<&str> = agents.iter().map(String::as_str).collect();
    let world = room(&agents);
    let mut sim = sim_at(world.clone(), 1.0, 1.0);
    let mut closest = f64::INFINITY;
    for _ in 0..1200 {
        let report = sim.step(0.05);
        let (between, to_wall) = gaps(&sim, &world);
        closest = closest.min(between);
        assert!(between > 0.0 && to_wall > 0.0, "{between} {to_wall}");
        // The robot stands still: an agent that sees it never walks into it.
        assert!(!report.contact, "an agent walked into a robot it sees");
    }
    // They do meet (six in a small room), and push each other off before they touch.
    assert!(closest < 0.3, "closest {closest}");
}

#[test]
fn an_agent_that_does_not_see_the_robot_walks_into_it() {
    // Start and goals on one line through the standing robot.
    let agent = |sees: bool| {
        format!(
            "{{circle: {{radius: 0.15}}, speed: 0.3, agent: {{start: [0.5, 2.5], region: {{min: [3.3, 2.45], max: [3.7, 2.55]}}, sees_robot: {sees}}}}}"
        )
    };
    for sees in [true, false] {
        let world = room(&[&agent(sees)]);
        let mut sim = Simulator::new(world, 1, 50.0).unwrap();
        sim.reset_episode_given(
            Pose2 {
                x: 2.0,
                y: 2.47,
                yaw: 0.0,
            },
            [3.5, 0.5],
        )
        .unwrap();
        let contact = (0..300).any(|_| sim.step(0.05).contact);
        assert_eq!(contact, !sees, "sees_robot: {sees}");
    }
}

#[test]
fn agents_follow_the_episode_seed() {
    let world = room(&[
        "{circle: {radius: 0.12}, speed: 0.3, agent: {}, jitter: 0.05}",
        "{circle: {radius: 0.15}, speed: 0.2, agent: {}}",
    ]);
    let run = |seed: u64| {
        let mut sim = Simulator::new(world.clone(), 0, 50.0).unwrap();
        sim.reset_episode_random(Some(seed)).unwrap();
        (0..100)
            .map(|_| {
                sim.step(0.25);
                sim.movers()
                    .iter()
                    .map(|m| m.position())
                    .collect::<Vec<_>>()
            })
            .collect::<Vec<_>>()
    };
    assert_eq!(run(7), run(7));
    assert_ne!(run(7), run(8));
}

#[test]
fn bad_agents_are_named() {
    for (mover, field) in [
        (
            "{box: {size: [0.2, 0.2]}, speed: 0.2, agent: {}}",
            "movers[0].agent",
        ),
        (
            "{circle: {radius: 0.1}, path: [[1, 1], [2, 1]], speed: 0.2, agent: {}}",
            "movers[0].path",
        ),
        (
            "{circle: {radius: 0.1}, speed: 0.2, agent: {start: [2, 1.5]}}",
            "movers[0].agent.start",
        ),
        (
            "{circle: {radius: 0.1}, speed: 0.2, agent: {start: [9, 1]}}",
            "movers[0].agent.start",
        ),
        (
            "{circle: {radius: 0.1}, speed: 0.2, agent: {region: {min: [1.85, 1.35], max: [2.15, 1.65]}}}",
            "movers[0].agent.region",
        ),
        (
            "{circle: {radius: 0.1}, speed: 0.2, agent: {region: {min: [1, 1], max: [9, 2]}}}",
            "movers[0].agent.region",
        ),
        (
            "{circle: {radius: 0.1}, speed: -0.2, agent: {}}",
            "movers[0].speed",
        ),
        (
            "{circle: {radius: 0.1}, speed: 0.2, agent: {sees: yes}}",
            "sees",
        ),
        ("{circle: {radius: 0.1}, speed: 0.2}", "movers[0].path"),
        (
            "{circle: {radius: 0.1}, path: [[2, 1.5], [3, 1.5]], speed: 0.2}",
            "movers[0].path[0]",
        ),
    ] {
        let e = error(mover);
        assert!(e.contains(field), "{mover}: {e}");
    }
}

#[test]
fn generated_and_shipped_worlds_take_an_agent_count() {
    let w = World::load("gen:barn:3:agents=4").unwrap();
    assert_eq!(w.spec.name, "gen:barn:3:agents=4");
    assert_eq!(
        w.spec.movers.iter().filter(|m| m.agent.is_some()).count(),
        4
    );
    let both = World::load("gen:rooms:5:movers=2:agents=3").unwrap();
    assert_eq!(both.spec.movers.len(), 5);
    assert_eq!(
        both.spec.obstacles,
        World::load("gen:rooms:5").unwrap().spec.obstacles
    );
    let paper = World::load("paper:movers=2:agents=3").unwrap();
    assert_eq!(
        paper
            .spec
            .movers
            .iter()
            .filter(|m| m.agent.is_some())
            .count(),
        3
    );
    for bad in [
        "paper:agents=x",
        "paper:agents=65",
        "gen:barn:agents=1:agents=2",
    ] {
        let e = World::load(bad).unwrap_err().to_string();
        assert!(e.contains("agents="), "{bad}: {e}");
    }
    // CrowdNav's invisible robot: the same agents, blind to the robot.
    for (seeing, blind) in [
        ("gen:barn:3:agents=4", "gen:barn:3:agents=4:invisible"),
        ("paper:agents=3", "paper:agents=3:invisible"),
    ] {
        let (a, b) = (World::load(seeing).unwrap(), World::load(blind).unwrap());
        assert_eq!(b.spec.name, blind);
        assert!(
            a.spec
                .movers
                .iter()
                .all(|m| m.agent.as_ref().unwrap().sees_robot)
        );
        assert!(
            b.spec
                .movers
                .iter()
                .all(|m| !m.agent.as_ref().unwrap().sees_robot)
        );
        let radii = |w: &World| w.spec.movers.iter().map(|m| m.circle).collect::<Vec<_>>();
        assert_eq!(radii(&a), radii(&b));
    }
    for bad in [
        "paper:invisible",
        "gen:barn:invisible",
        "gen:barn:agents=2:invisible:invisible",
    ] {
        let e = World::load(bad).unwrap_err().to_string();
        assert!(e.contains("invisible"), "{bad}: {e}");
    }
    // Every agent of a generated world starts clear, episode after episode.
    let mut sim = Simulator::new(World::load("gen:barn:3:agents=8").unwrap(), 0, 50.0).unwrap();
    for seed in 0..20 {
        sim.reset_episode_random(Some(seed)).unwrap();
        for m in sim.movers().iter() {
            let p = m.position();
            assert!(
                sim.world().distance_to_obstacles(p) > m.reach(),
                "seed {seed}: {p:?}"
            );
        }
    }
}
