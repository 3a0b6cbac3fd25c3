//! Procedural worlds: `gen:<family>:<seed>` names a world drawn from a family by a seed,
//! the same world for the same seed on every machine (ChaCha8), validated like a file.
//!
//! - `barn`: a cylinder field grown by a cellular automaton, as the BARN benchmark's
//!   worlds are (Perille et al. 2020), on 0.25 m cells scaled to a 0.21 m robot.
//! - `rooms`: a grid of rooms whose walls have doors, every room reachable.
//! - `clutter`: convex polygons, boxes and cylinders scattered at random.
//! - `mix`: each seed's world from one of the three, chosen by the seed (a generalist's
//!   training distribution).

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::spec::{
    AgentSpec, EpisodeSpec, MoverBox, MoverCircle, MoverSpec, Obstacle, Point2, Region, Wall,
    WorldError, WorldSpec,
};

/// The prefix of a generated world's name.
pub const PREFIX: &str = "gen:";

/// A family of procedural worlds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Family {
    Barn,
    Rooms,
    Clutter,
    /// One of the three others, chosen by the seed.
    Mix,
}

impl Family {
    /// The families that draw worlds of their own (`mix` draws theirs).
    pub const ALL: [Family; 3] = [Family::Barn, Family::Rooms, Family::Clutter];

    pub fn name(self) -> &'static str {
        match self {
            Family::Barn => "barn",
            Family::Rooms => "rooms",
            Family::Clutter => "clutter",
            Family::Mix => "mix",
        }
    }

    fn parse(text: &str) -> Option<Self> {
        Self::ALL
            .into_iter()
            .chain([Family::Mix])
            .find(|f| f.name() == text)
    }
}

/// How a generated world is made: its family, how many path movers walk in it and how many
/// agents (movers that walk to goals of their own and react).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Recipe {
    pub family: Family,
    pub movers: u32,
    pub agents: u32,
    /// The agents do not see the robot (CrowdNav's invisible robot): `:invisible`.
    pub invisible: bool,
}

impl Recipe {
    pub fn of(family: Family) -> Self {
        Self {
            family,
            movers: 0,
            agents: 0,
            invisible: false,
        }
    }

    /// Whether anything moves in its worlds.
    pub fn moves(&self) -> bool {
        self.movers + self.agents > 0
    }

    /// The options as a name writes them (`:movers=4:agents=2`, or nothing).
    fn options(&self) -> String {
        let mut out = String::new();
        if self.movers > 0 {
            out += &format!(":movers={}", self.movers);
        }
        if self.agents > 0 {
            out += &format!(":agents={}", self.agents);
            if self.invisible {
                out += ":invisible";
            }
        }
        out
    }

    /// As the name writes it after `gen:` (`barn`, `barn:movers=4`), without the seed.
    pub fn label(&self) -> String {
        format!("{}{}", self.family.name(), self.options())
    }
}

/// The most movers a generated world takes (each is a lidar and collision query), and the
/// most agents.
pub const MAX_MOVERS: u32 = 64;

/// What a `gen:` name asks for: a recipe, and a seed (`None`: a new world per episode).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Generated {
    pub recipe: Recipe,
    pub seed: Option<u64>,
}

impl Generated {
    /// `None` for a name that is not a `gen:` name:
    /// `gen:<family>[:<seed>][:movers=<n>][:agents=<n>[:invisible]]`.
    ///
    /// # Errors
    /// A `gen:` name with an unknown family, a seed that is not a number, or a bad option.
    pub fn parse(name: &str) -> Option<Result<Self, WorldError>> {
        let rest = name.strip_prefix(PREFIX)?;
        let bad = |reason: String| WorldError::Invalid {
            world: name.into(),
            field: "world".into(),
            reason,
        };
        let mut parts = rest.split(':');
        let family = parts.next().unwrap_or_default();
        let Some(family) = Family::parse(family) else {
            return Some(Err(bad(format!(
                "unknown family {family:?} (families: barn, rooms, clutter, mix; e.g. gen:barn:7)"
            ))));
        };
        let (mut seed, mut movers, mut agents) = (None, None, None);
        let mut invisible = false;
        for part in parts {
            if part == "invisible" {
                if agents.is_none() || invisible {
                    return Some(Err(bad(format!(
                        "`invisible` in {name:?} follows `agents=<n>`, once"
                    ))));
                }
                invisible = true;
                continue;
            }
            let option = [("movers=", &mut movers), ("agents=", &mut agents)]
                .into_iter()
                .find_map(|(key, slot)| part.strip_prefix(key).map(|n| (key, n, slot)));
            if let Some((key, n, slot)) = option {
                match n.parse::<u32>() {
                    Ok(n) if n <= MAX_MOVERS && slot.is_none() => *slot = Some(n),
                    _ => {
                        return Some(Err(bad(format!(
                            "`{key}` in {name:?} takes one whole number from 0 to {MAX_MOVERS}"
                        ))));
                    }
                }
            } else if seed.is_none() && movers.is_none() && agents.is_none() {
                match part.parse::<u64>() {
                    Ok(s) => seed = Some(s),
                    Err(_) => {
                        return Some(Err(bad(format!(
                            "the seed in {name:?} is not a whole number from 0 to 2^64 - 1"
                        ))));
                    }
                }
            } else {
                return Some(Err(bad(format!(
                    "{part:?} in {name:?}: a generated world is gen:<family>[:<seed>][:movers=<n>][:agents=<n>[:invisible]]"
                ))));
            }
        }
        Some(Ok(Self {
            recipe: Recipe {
                family,
                movers: movers.unwrap_or(0),
                agents: agents.unwrap_or(0),
                invisible,
            },
            seed,
        }))
    }

    /// The name of the world of `seed` made by `recipe`.
    pub fn name_of(recipe: Recipe, seed: u64) -> String {
        format!(
            "{PREFIX}{}:{seed}{}",
            recipe.family.name(),
            recipe.options()
        )
    }
}

/// The world of `seed` in `family`, validated. A draw [`super::World::new`] refuses (start
/// and goal regions cut apart, say) is drawn again from the seed's next sub-stream, so
/// every seed names a valid world, the same on every machine.
///
/// # Errors
/// No valid draw in 64 attempts (not seen for any family).
///
/// Movers are drawn from a stream of their own, after the static world: a world with
/// movers has the same walls and obstacles (and `/map`) as the same seed without.
pub fn world(recipe: Recipe, seed: u64) -> Result<super::World, WorldError> {
    let draw: fn(&mut ChaCha8Rng) -> WorldSpec = match recipe.family {
        Family::Barn => barn,
        Family::Rooms => rooms,
        Family::Clutter => clutter,
        // The seed's own family: its world is that family's world of the same seed.
        Family::Mix => {
            let family = Family::ALL[(world_seed(seed) % 3) as usize];
            return world(Recipe { family, ..recipe }, seed);
        }
    };
    let mut last = None;
    for attempt in 0..64u64 {
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x7765_6e65_7261_7465);
        rng.set_stream(attempt);
        let mut spec = draw(&mut rng);
        spec.name = Generated::name_of(recipe, seed);
        match super::World::new(spec) {
            Ok(world) if !recipe.moves() => return Ok(world),
            Ok(world) => {
                let mut movers = draw_movers(&world, recipe.movers, (seed, attempt));
                movers.extend(draw_agents(
                    recipe.agents,
                    !recipe.invisible,
                    (seed, attempt),
                ));
                return world.with_movers(movers);
            }
            Err(e) => last = Some(e),
        }
    }
    Err(last.expect("64 attempts were made"))
}

/// `n` movers in `world`'s free space, from the stream `(seed, stream)` (a draw that finds
/// no room gives one fewer).
pub fn draw_movers(world: &super::World, n: u32, (seed, stream): (u64, u64)) -> Vec<MoverSpec> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x6d6f_7665_7273);
    rng.set_stream(stream);
    (0..n).filter_map(|_| mover(world, &mut rng)).collect()
}

/// `n` agents for `world`, from the stream `(seed, stream)`: person-sized discs (radius
/// 0.1–0.18 m) at a preferred 0.1–0.3 m/s (a little jitter, as the path movers), that see
/// the robot (unless not `sees_robot`) and draw their starts and goals over the whole world
/// per episode.
pub fn draw_agents(n: u32, sees_robot: bool, (seed, stream): (u64, u64)) -> Vec<MoverSpec> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x6167_656e_7473);
    rng.set_stream(stream);
    (0..n)
        .map(|_| MoverSpec {
            circle: Some(MoverCircle {
                radius: rng.random_range(0.1..0.18),
            }),
            rectangle: None,
            path: vec![],
            agent: Some(AgentSpec {
                start: None,
                region: None,
                sees_robot,
            }),
            speed: rng.random_range(0.1..0.3),
            jitter: 0.03,
        })
        .collect()
}

/// A mover in `world`'s free space: a person-sized disc (or, one in five, a box the size of
/// a small robot) pacing a straight line of 0.6–3 m that no wall cuts, at 0.1–0.3 m/s
/// (the robot's top speed is 0.22 m/s) with a little jitter. `None` if 100 draws found no
/// such line.
fn mover(world: &super::World, rng: &mut ChaCha8Rng) -> Option<MoverSpec> {
    let b = world.spec.bounds;
    for _ in 0..100 {
        let (circle, rectangle, reach) = if rng.random_bool(0.2) {
            let size = [rng.random_range(0.2..0.4), rng.random_range(0.2..0.4)];
            (None, Some(MoverBox { size }), 0.5 * size[0].hypot(size[1]))
        } else {
            let radius = rng.random_range(0.1..0.18);
            (Some(MoverCircle { radius }), None, radius)
        };
        let clear = |p: Point2| {
            b.contains(p)
                && world.distance_to_obstacles(p) > reach + 0.05
                && (p[0] - b.min[0])
                    .min(b.max[0] - p[0])
                    .min(p[1] - b.min[1])
                    .min(b.max[1] - p[1])
                    > reach + 0.05
        };
        let a = [
            rng.random_range(b.min[0]..b.max[0]),
            rng.random_range(b.min[1]..b.max[1]),
        ];
        let heading: f64 = rng.random_range(0.0..std::f64::consts::TAU);
        let length = rng.random_range(1.0..3.0);
        if !clear(a) {
            continue;
        }
        // Walk out from `a` while the shape stays clear: the path never meets a wall.
        let mut end = a;
        let mut walked = 0.0;
        while walked + 0.05 <= length {
            let next = [
                a[0] + (walked + 0.05) * heading.cos(),
                a[1] + (walked + 0.05) * heading.sin(),
            ];
            if !clear(next) {
                break;
            }
            end = next;
            walked += 0.05;
        }
        if walked < 0.6 {
            continue;
        }
        return Some(MoverSpec {
            circle,
            rectangle,
            path: vec![a, end],
            agent: None,
            speed: rng.random_range(0.1..0.3),
            jitter: 0.03,
        });
    }
    None
}

/// The world seed of the episode of `episode_seed` in a world-per-episode run: mixed
/// (SplitMix64), so episode seeds that differ by one give unrelated worlds.
pub fn world_seed(episode_seed: u64) -> u64 {
    let mut z = episode_seed ^ 0x5eed_0fa0_ee00_0001;
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// A square arena of `size` metres with its outer wall.
fn arena(size: f64) -> WorldSpec {
    let h = 0.5 * size;
    WorldSpec {
        name: String::new(),
        bounds: Region {
            min: [-h, -h],
            max: [h, h],
        },
        walls: vec![Wall::Polyline(vec![
            [-h, -h],
            [h, -h],
            [h, h],
            [-h, h],
            [-h, -h],
        ])],
        obstacles: vec![],
        movers: vec![],
        robot: Default::default(),
        lidar: Default::default(),
        start_region: None,
        goal_region: None,
        episode: EpisodeSpec {
            min_separation: 2.5,
            clearance: 0.1,
            ..EpisodeSpec::default()
        },
    }
}

/// BARN's generator: random fill, then smoothing steps where a cell becomes occupied with
/// 5 or more occupied neighbours and free with 2 or fewer; each occupied cell a cylinder.
fn barn(rng: &mut ChaCha8Rng) -> WorldSpec {
    const CELLS: usize = 20;
    const CELL: f64 = 0.25;
    let mut spec = arena(CELLS as f64 * CELL);
    let fill = rng.random_range(0.15..0.3);
    let steps = rng.random_range(1..=3);
    let mut grid: Vec<bool> = (0..CELLS * CELLS).map(|_| rng.random_bool(fill)).collect();
    for _ in 0..steps {
        let at = |g: &[bool], i: i64, j: i64| {
            (0..CELLS as i64).contains(&i)
                && (0..CELLS as i64).contains(&j)
                && g[j as usize * CELLS + i as usize]
        };
        let next: Vec<bool> = (0..CELLS * CELLS)
            .map(|c| {
                let (i, j) = ((c % CELLS) as i64, (c / CELLS) as i64);
                let around = (-1..=1)
                    .flat_map(|dj| (-1..=1).map(move |di| (di, dj)))
                    .filter(|&(di, dj)| (di, dj) != (0, 0) && at(&grid, i + di, j + dj))
                    .count();
                match around {
                    5.. => true,
                    0..=2 => false,
                    _ => grid[c],
                }
            })
            .collect();
        grid = next;
    }
    let origin = spec.bounds.min;
    for (c, _) in grid.iter().enumerate().filter(|(_, occupied)| **occupied) {
        let (i, j) = (c % CELLS, c / CELLS);
        spec.obstacles.push(Obstacle::Circle {
            center: [
                origin[0] + (i as f64 + 0.5) * CELL,
                origin[1] + (j as f64 + 0.5) * CELL,
            ],
            radius: 0.1,
        });
    }
    spec
}

/// A grid of rooms: every wall between two rooms has a door where a random spanning tree
/// crosses it (so every room is reachable), and more at random; a few boxes inside.
fn rooms(rng: &mut ChaCha8Rng) -> WorldSpec {
    const SIZE: f64 = 6.0;
    let mut spec = arena(SIZE);
    let (nx, ny) = (rng.random_range(2..=3usize), rng.random_range(2..=3usize));
    let (w, h) = (SIZE / nx as f64, SIZE / ny as f64);
    let min = spec.bounds.min;
    // Walls between rooms: (room a, room b, the shared segment).
    let mut between: Vec<(usize, usize, [Point2; 2])> = vec![];
    for j in 0..ny {
        for i in 0..nx {
            let room = j * nx + i;
            let (x0, y0) = (min[0] + i as f64 * w, min[1] + j as f64 * h);
            if i + 1 < nx {
                between.push((room, room + 1, [[x0 + w, y0], [x0 + w, y0 + h]]));
            }
            if j + 1 < ny {
                between.push((room, room + nx, [[x0, y0 + h], [x0 + w, y0 + h]]));
            }
        }
    }
    // A random spanning tree (Kruskal on shuffled walls) chooses the doors every room needs.
    let mut order: Vec<usize> = (0..between.len()).collect();
    for k in (1..order.len()).rev() {
        order.swap(k, rng.random_range(0..=k));
    }
    let mut parent: Vec<usize> = (0..nx * ny).collect();
    fn root(parent: &mut [usize], mut r: usize) -> usize {
        while parent[r] != r {
            parent[r] = parent[parent[r]];
            r = parent[r];
        }
        r
    }
    let mut door = vec![false; between.len()];
    for k in order {
        let (a, b, _) = between[k];
        let (ra, rb) = (root(&mut parent, a), root(&mut parent, b));
        if ra != rb {
            parent[ra] = rb;
            door[k] = true;
        } else {
            door[k] = rng.random_bool(0.3);
        }
    }
    for (k, &(_, _, [p, q])) in between.iter().enumerate() {
        if !door[k] {
            spec.walls.push(Wall::Segment([p, q]));
            continue;
        }
        // A door of 0.6–0.8 m somewhere along the wall, clear of its ends.
        let length = (q[0] - p[0]).hypot(q[1] - p[1]);
        let width = rng.random_range(0.6..0.8);
        let at = rng.random_range(0.3..(length - width - 0.3));
        let point = |t: f64| {
            [
                p[0] + (q[0] - p[0]) * t / length,
                p[1] + (q[1] - p[1]) * t / length,
            ]
        };
        spec.walls.push(Wall::Segment([p, point(at)]));
        spec.walls.push(Wall::Segment([point(at + width), q]));
    }
    // Furniture: a box or two in some rooms, away from the walls.
    for j in 0..ny {
        for i in 0..nx {
            for _ in 0..rng.random_range(0..=2) {
                let (x0, y0) = (min[0] + i as f64 * w, min[1] + j as f64 * h);
                let size = [rng.random_range(0.2..0.6), rng.random_range(0.2..0.6)];
                spec.obstacles.push(Obstacle::Box {
                    center: [
                        rng.random_range(x0 + 0.6..x0 + w - 0.6),
                        rng.random_range(y0 + 0.6..y0 + h - 0.6),
                    ],
                    size,
                    yaw: rng.random_range(-1.5..1.5),
                });
            }
        }
    }
    spec
}

/// Random convex clutter: polygons of 3–6 vertices, boxes and cylinders.
fn clutter(rng: &mut ChaCha8Rng) -> WorldSpec {
    const SIZE: f64 = 6.0;
    let mut spec = arena(SIZE);
    let h = 0.5 * SIZE - 0.4;
    for _ in 0..rng.random_range(8..=16) {
        let center = [rng.random_range(-h..h), rng.random_range(-h..h)];
        let obstacle = match rng.random_range(0..3) {
            0 => Obstacle::Circle {
                center,
                radius: rng.random_range(0.1..0.35),
            },
            1 => Obstacle::Box {
                center,
                size: [rng.random_range(0.2..0.8), rng.random_range(0.2..0.8)],
                yaw: rng.random_range(-1.5..1.5),
            },
            _ => {
                // Vertices at increasing angles round the centre: convex when every turn
                // is under π, which angles spread over the circle with radii in [r, 1.3 r]
                // keep (validated anyway, and redrawn as a circle if not).
                let n = rng.random_range(3..=6);
                let r = rng.random_range(0.15..0.45);
                let mut angles: Vec<f64> = (0..n)
                    .map(|k| {
                        (k as f64 + rng.random_range(0.0..0.6)) * std::f64::consts::TAU / n as f64
                    })
                    .collect();
                angles.sort_by(f64::total_cmp);
                let points: Vec<Point2> = angles
                    .iter()
                    .map(|a| [center[0] + r * a.cos(), center[1] + r * a.sin()])
                    .collect();
                if is_convex(&points) {
                    Obstacle::Polygon { points }
                } else {
                    Obstacle::Circle { center, radius: r }
                }
            }
        };
        spec.obstacles.push(obstacle);
    }
    spec
}

fn is_convex(points: &[Point2]) -> bool {
    let n = points.len();
    (0..n).all(|k| {
        let (a, b, c) = (points[k], points[(k + 1) % n], points[(k + 2) % n]);
        (b[0] - a[0]) * (c[1] - b[1]) - (b[1] - a[1]) * (c[0] - b[0]) > 1e-9
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::World;

    #[test]
    fn names_parse_and_bad_ones_are_named() {
        assert_eq!(
            Generated::parse("gen:barn:7").unwrap().unwrap(),
            Generated {
                recipe: Recipe::of(Family::Barn),
                seed: Some(7)
            }
        );
        let g = Generated::parse("gen:rooms:3:movers=4").unwrap().unwrap();
        assert_eq!(
            (g.recipe.family, g.recipe.movers, g.seed),
            (Family::Rooms, 4, Some(3))
        );
        let g = Generated::parse("gen:mix:movers=2").unwrap().unwrap();
        assert_eq!((g.recipe.movers, g.seed), (2, None));
        for bad in [
            "gen:barn:movers=x",
            "gen:barn:movers=65",
            "gen:barn:1:2",
            "gen:barn:movers=1:3",
        ] {
            let e = Generated::parse(bad).unwrap().unwrap_err().to_string();
            assert!(e.contains(bad), "{e}");
        }
        assert_eq!(
            Generated::parse("gen:rooms").unwrap().unwrap().seed,
            None,
            "no seed: a new world per episode"
        );
        assert!(Generated::parse("paper").is_none());
        let e = Generated::parse("gen:forest:1")
            .unwrap()
            .unwrap_err()
            .to_string();
        assert!(e.contains("forest") && e.contains("barn"), "{e}");
        let e = Generated::parse("gen:barn:x")
            .unwrap()
            .unwrap_err()
            .to_string();
        assert!(e.contains("seed"), "{e}");
    }

    #[test]
    fn every_family_gives_valid_distinct_reproducible_worlds() {
        for family in Family::ALL {
            let mut seen = vec![];
            for seed in 0..25 {
                let name = Generated::name_of(Recipe::of(family), seed);
                let world = World::load(&name).unwrap_or_else(|e| panic!("{name}: {e}"));
                assert_eq!(
                    world.spec,
                    World::load(&name).unwrap().spec,
                    "{name} reproducible"
                );
                assert!(
                    !seen.contains(&world.spec.obstacles),
                    "{name} differs from earlier seeds"
                );
                seen.push(world.spec.obstacles.clone());
            }
        }
    }

    #[test]
    fn mix_draws_every_family_and_their_worlds() {
        let mut names = std::collections::BTreeSet::new();
        for seed in 0..30 {
            let world = World::load(&format!("gen:mix:{seed}")).unwrap();
            let family = world.spec.name.split(':').nth(1).unwrap().to_owned();
            let same = World::load(&format!("gen:{family}:{seed}")).unwrap();
            assert_eq!(world.spec, same.spec);
            names.insert(family);
        }
        assert_eq!(names.len(), 3, "{names:?}");
    }

    #[test]
    fn movers_walk_in_the_same_static_world_clear_of_its_walls() {
        for family in Family::ALL {
            for seed in 0..10 {
                let plain = World::load(&Generated::name_of(Recipe::of(family), seed)).unwrap();
                let recipe = Recipe {
                    family,
                    movers: 6,
                    agents: 0,
                    invisible: false,
                };
                let name = Generated::name_of(recipe, seed);
                let moving = World::load(&name).unwrap();
                assert_eq!(moving.spec.name, name);
                assert_eq!(
                    moving.spec.obstacles, plain.spec.obstacles,
                    "{name}: same map"
                );
                assert_eq!(moving.spec.walls, plain.spec.walls, "{name}: same map");
                assert_eq!(
                    moving.spec,
                    World::load(&name).unwrap().spec,
                    "{name} reproducible"
                );
                assert!(
                    moving.spec.movers.len() >= 5,
                    "{name}: {} movers",
                    moving.spec.movers.len()
                );
                for m in &moving.spec.movers {
                    let [hx, hy] = m.half_extents();
                    let reach = if m.circle.is_some() { hx } else { hx.hypot(hy) };
                    for k in 0..=20 {
                        let t = f64::from(k) / 20.0;
                        let p = [
                            m.path[0][0] + t * (m.path[1][0] - m.path[0][0]),
                            m.path[0][1] + t * (m.path[1][1] - m.path[0][1]),
                        ];
                        assert!(
                            moving.distance_to_obstacles(p) > reach,
                            "{name}: {m:?} meets a wall"
                        );
                    }
                    assert!((0.1..0.3).contains(&m.speed));
                }
            }
        }
    }

    #[test]
    fn a_dumped_world_loads_back_as_the_same_world() {
        for family in Family::ALL {
            let world = World::load(&Generated::name_of(
                Recipe {
                    family,
                    movers: 3,
                    agents: 0,
                    invisible: false,
                },
                3,
            ))
            .unwrap();
            assert_eq!(world.spec.movers.len(), 3);
            let text = serde_yaml_ng::to_string(&world.spec).unwrap();
            let back = WorldSpec::from_yaml(&text, "dumped.yaml").unwrap();
            assert_eq!(back, world.spec);
        }
    }
}
