//! A validated world: the file's spec ([`spec`]) checked against its geometry and built
//! into one parry2d compound (whose BVH serves every distance and sweep query, and, in
//! [`raycast`], every lidar ray), with the connectivity grid ([`occupancy`]).

use std::path::Path;

use parry2d::{
    math::{Pose, Vector},
    query::PointQuery,
    shape::{Compound, SharedShape},
};

pub mod generate;
pub mod map;
pub mod occupancy;
pub mod placement;
mod raycast;
pub mod spec;

pub use generate::{Family, Recipe};
pub use map::{MapError, OccupancyMap};
pub use occupancy::Occupancy;
pub use spec::{
    EpisodeSpec, LidarSpec, Obstacle, Point2, Region, RobotSpec, Wall, WorldError, WorldSpec,
};

pub(crate) fn v(p: Point2) -> Vector {
    Vector::new(p[0] as f32, p[1] as f32)
}

/// A validated world: its spec, the compound of every wall and obstacle, and a
/// connectivity grid of where the robot centre can go.
#[derive(Clone)]
pub struct World {
    pub spec: WorldSpec,
    compound: Compound,
    /// The same geometry for the lidar, with convex polygons as their boundary segments:
    /// a ray from outside first meets a polygon on its boundary, and parry casts rays on
    /// segments far faster than on a general convex shape (GJK).
    ray_compound: Compound,
    occupancy: Occupancy,
}

/// What a world argument names: one world, or a family drawing a new world each episode
/// (`gen:<family>` without a seed).
#[derive(Clone, Debug)]
pub enum WorldSource {
    Fixed(Box<World>),
    PerEpisode(generate::Recipe),
}

impl WorldSource {
    /// # Errors
    /// As [`World::load`].
    pub fn load(name_or_path: &str) -> Result<Self, WorldError> {
        match generate::Generated::parse(name_or_path) {
            Some(Ok(generate::Generated { recipe, seed: None })) => Ok(Self::PerEpisode(recipe)),
            _ => World::load(name_or_path).map(|w| Self::Fixed(Box::new(w))),
        }
    }

    /// Whether `name_or_path` draws a new world each episode.
    pub fn is_per_episode(name_or_path: &str) -> bool {
        matches!(
            generate::Generated::parse(name_or_path),
            Some(Ok(generate::Generated { seed: None, .. }))
        )
    }
}

impl std::fmt::Debug for World {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("World")
            .field("name", &self.spec.name)
            .finish_non_exhaustive()
    }
}

/// The largest world, in m²: 100 m × 100 m is 4 M cells of the 5 cm occupancy grid that
/// sim_stub and the learner each build; a hostile file must not make them allocate without
/// end.
pub const MAX_AREA: f64 = 10_000.0;

impl World {
    /// Validates `spec` and builds its geometry.
    ///
    /// # Errors
    /// Non-finite numbers, non-positive sizes, shapes or regions outside the bounds, a
    /// degenerate or non-convex polygon, start or goal regions with no free point, or no
    /// goal reachable from any start.
    pub fn new(spec: WorldSpec) -> Result<Self, WorldError> {
        let invalid = |field: String, reason: String| WorldError::Invalid {
            world: spec.name.clone(),
            field,
            reason,
        };
        let b = spec.bounds;
        let finite = |p: Point2| p.iter().all(|x| x.is_finite());
        if !finite(b.min) || !finite(b.max) || b.max[0] <= b.min[0] || b.max[1] <= b.min[1] {
            return Err(invalid(
                "bounds".into(),
                "min must be finite and below max in x and y".into(),
            ));
        }
        let area = (b.max[0] - b.min[0]) * (b.max[1] - b.min[1]);
        if area > MAX_AREA {
            return Err(invalid(
                "bounds".into(),
                format!(
                    "cover {area:.0} m², more than {MAX_AREA} m² (the occupancy grids are \
                     built at 5 cm)"
                ),
            ));
        }
        let inside = |p: Point2| finite(p) && b.contains(p);
        let r = spec.robot.radius;
        if !(r.is_finite() && r > 0.0) {
            return Err(invalid(
                "robot.radius".into(),
                format!("must be positive, got {r}"),
            ));
        }
        spec.robot
            .limits
            .validate()
            .map_err(|(f, why)| invalid(format!("robot.{f}"), why))?;
        spec.lidar
            .validate()
            .map_err(|(f, why)| invalid(format!("lidar.{f}"), why))?;
        for (name, value) in [
            ("episode.min_separation", spec.episode.min_separation),
            ("episode.clearance", spec.episode.clearance),
        ] {
            if !(value.is_finite() && value >= 0.0) {
                return Err(invalid(
                    name.into(),
                    format!("must be zero or positive, got {value}"),
                ));
            }
        }

        let [yaw_min, yaw_max] = spec.episode.start_yaw;
        if !(yaw_min.is_finite() && yaw_max.is_finite() && yaw_min <= yaw_max) {
            return Err(invalid(
                "episode.start_yaw".into(),
                format!(
                    "must be finite [min, max] with min <= max, got {:?}",
                    spec.episode.start_yaw
                ),
            ));
        }
        let mut shapes: Vec<(Pose, SharedShape)> = Vec::new();
        for (i, wall) in spec.walls.iter().enumerate() {
            let field = format!("walls[{i}]");
            let points: &[Point2] = match wall {
                Wall::Segment(p) => p,
                Wall::Polyline(p) => p,
            };
            if points.len() < 2 {
                return Err(invalid(field, "needs at least two points".into()));
            }
            if let Some(p) = points.iter().find(|p| !inside(**p)) {
                return Err(invalid(field, format!("point {p:?} is outside the bounds")));
            }
            for pair in points.windows(2) {
                if pair[0] == pair[1] {
                    return Err(invalid(field, "two consecutive points coincide".into()));
                }
                shapes.push((Pose::IDENTITY, SharedShape::segment(v(pair[0]), v(pair[1]))));
            }
        }
        for (i, obstacle) in spec.obstacles.iter().enumerate() {
            let field = format!("obstacles[{i}]");
            let shape = match obstacle {
                Obstacle::Box { center, size, yaw } => {
                    if !(size[0] > 0.0
                        && size[1] > 0.0
                        && size.iter().all(|s| s.is_finite())
                        && yaw.is_finite())
                    {
                        return Err(invalid(
                            format!("{field}.size"),
                            format!("must be positive and finite, got {size:?}"),
                        ));
                    }
                    if !inside(*center) {
                        return Err(invalid(
                            format!("{field}.center"),
                            format!("{center:?} is outside the bounds"),
                        ));
                    }
                    let pose = Pose::new(v(*center), *yaw as f32);
                    (
                        pose,
                        SharedShape::cuboid(0.5 * size[0] as f32, 0.5 * size[1] as f32),
                    )
                }
                Obstacle::Circle { center, radius } => {
                    if !(radius.is_finite() && *radius > 0.0) {
                        return Err(invalid(
                            format!("{field}.radius"),
                            format!("must be positive, got {radius}"),
                        ));
                    }
                    if !inside(*center) {
                        return Err(invalid(
                            format!("{field}.center"),
                            format!("{center:?} is outside the bounds"),
                        ));
                    }
                    (
                        Pose::new(v(*center), 0.0),
                        SharedShape::ball(*radius as f32),
                    )
                }
                Obstacle::Polygon { points } => {
                    if let Some(p) = points.iter().find(|p| !inside(**p)) {
                        return Err(invalid(
                            format!("{field}.points"),
                            format!("{p:?} is outside the bounds"),
                        ));
                    }
                    let pts: Vec<Vector> = points.iter().map(|p| v(*p)).collect();
                    let hull = SharedShape::convex_hull(&pts).ok_or_else(|| {
                        invalid(format!("{field}.points"), "degenerate polygon".into())
                    })?;
                    let n_hull = hull.as_convex_polygon().map_or(0, |c| c.points().len());
                    if points.len() < 3 || n_hull != points.len() {
                        return Err(invalid(
                            format!("{field}.points"),
                            format!(
                                "must be a convex polygon of 3+ distinct vertices ({} given, hull has {n_hull})",
                                points.len()
                            ),
                        ));
                    }
                    (Pose::IDENTITY, hull)
                }
            };
            shapes.push(shape);
        }
        for (i, mover) in spec.movers.iter().enumerate() {
            validate_mover(mover, &inside)
                .map_err(|(f, why)| invalid(format!("movers[{i}].{f}"), why))?;
        }
        if shapes.is_empty() {
            return Err(invalid(
                "walls".into(),
                "a world needs at least one wall or obstacle".into(),
            ));
        }
        for (name, region) in [
            ("start_region", spec.start_region),
            ("goal_region", spec.goal_region),
        ] {
            if let Some(region) = region
                && !(inside(region.min)
                    && inside(region.max)
                    && region.min[0] <= region.max[0]
                    && region.min[1] <= region.max[1])
            {
                return Err(invalid(
                    name.into(),
                    "must lie within the bounds with min <= max".into(),
                ));
            }
        }

        let ray_shapes = shapes
            .iter()
            .flat_map(|(pose, shape)| match shape.as_convex_polygon() {
                Some(polygon) => {
                    let p = polygon.points();
                    (0..p.len())
                        .map(|i| (*pose, SharedShape::segment(p[i], p[(i + 1) % p.len()])))
                        .collect::<Vec<_>>()
                }
                None => vec![(*pose, shape.clone())],
            })
            .collect();
        let ray_compound = Compound::new(ray_shapes);
        let compound = Compound::new(shapes);
        let occupancy = Occupancy::new(&compound, &spec);
        let start_region = spec.start_region.unwrap_or(b);
        let goal_region = spec.goal_region.unwrap_or(b);
        let starts = occupancy.free_cells_in(&start_region);
        if starts.is_empty() {
            return Err(invalid(
                "start_region".into(),
                "no point in it is clear of obstacles for the robot".into(),
            ));
        }
        if occupancy.free_cells_in(&goal_region).is_empty() {
            return Err(invalid(
                "goal_region".into(),
                "no point in it is clear of obstacles for the robot".into(),
            ));
        }
        if !occupancy.any_reachable(&start_region, &goal_region) {
            return Err(invalid(
                "goal_region".into(),
                "nothing in it is reachable from the start region".into(),
            ));
        }
        let world = Self {
            spec,
            compound,
            ray_compound,
            occupancy,
        };
        world.check_movers(&world.spec.movers)?;
        Ok(world)
    }

    /// Each of `movers` can move here: no path point or start in a wall, a region with room.
    fn check_movers(&self, movers: &[spec::MoverSpec]) -> Result<(), WorldError> {
        for (i, mover) in movers.iter().enumerate() {
            placement::check_placement(mover, self).map_err(|(f, why)| WorldError::Invalid {
                world: self.spec.name.clone(),
                field: format!("movers[{i}].{f}"),
                reason: why,
            })?;
        }
        Ok(())
    }

    /// This world with `movers` walking in it (validated as a file's would be).
    ///
    /// # Errors
    /// A mover [`World::new`] would refuse, naming it.
    pub fn with_movers(mut self, movers: Vec<spec::MoverSpec>) -> Result<Self, WorldError> {
        let b = self.spec.bounds;
        let inside = |p: Point2| p.iter().all(|x| x.is_finite()) && b.contains(p);
        for (i, mover) in movers.iter().enumerate() {
            validate_mover(mover, &inside).map_err(|(f, why)| WorldError::Invalid {
                world: self.spec.name.clone(),
                field: format!("movers[{i}].{f}"),
                reason: why,
            })?;
        }
        self.check_movers(&movers)?;
        self.spec.movers = movers;
        Ok(self)
    }

    /// Reads, parses and validates a world file.
    ///
    /// # Errors
    /// See [`WorldSpec::from_file`] and [`World::new`].
    pub fn from_file(path: &Path) -> Result<Self, WorldError> {
        Self::new(WorldSpec::from_file(path)?)
    }

    /// A world argument as users give it: the name of a shipped world (`paper`), else a
    /// path to a YAML file.
    ///
    /// `<world>:movers=<n>` (a shipped world or a file) adds n movers drawn as a generated
    /// world's are, from a fixed stream: the same paths every time, phases per episode;
    /// `:agents=<n>` adds n agents (either or both, in that order), `:agents=<n>:invisible`
    /// agents that do not see the robot.
    pub fn load(name_or_path: &str) -> Result<Self, WorldError> {
        if !name_or_path.starts_with(generate::PREFIX) {
            let count = |text: &str, key: &str| {
                text.parse::<u32>()
                    .ok()
                    .filter(|n| *n <= generate::MAX_MOVERS)
                    .ok_or_else(|| WorldError::Invalid {
                        world: name_or_path.into(),
                        field: "world".into(),
                        reason: format!(
                            "`{key}=` takes one whole number from 0 to {}",
                            generate::MAX_MOVERS
                        ),
                    })
            };
            let (name, invisible) = match name_or_path.strip_suffix(":invisible") {
                Some(base) => (base, true),
                None => (name_or_path, false),
            };
            let (rest, agents) = match name.rsplit_once(":agents=") {
                Some((base, n)) => (base, Some(count(n, "agents")?)),
                None => (name, None),
            };
            if invisible && agents.is_none() {
                return Err(WorldError::Invalid {
                    world: name_or_path.into(),
                    field: "world".into(),
                    reason: "`:invisible` follows `:agents=<n>`".into(),
                });
            }
            let (base, movers) = match rest.rsplit_once(":movers=") {
                Some((base, n)) => (base, Some(count(n, "movers")?)),
                None => (rest, None),
            };
            if movers.is_some() || agents.is_some() {
                let mut world = Self::new(WorldSpec::load(base)?)?;
                world.spec.name = name_or_path.into();
                let mut all = world.spec.movers.clone();
                all.extend(generate::draw_movers(&world, movers.unwrap_or(0), (0, 0)));
                all.extend(generate::draw_agents(
                    agents.unwrap_or(0),
                    !invisible,
                    (0, 0),
                ));
                return world.with_movers(all);
            }
        }
        Self::new(WorldSpec::load(name_or_path)?)
    }

    /// All static geometry as one shape (BVH inside).
    pub fn compound(&self) -> &Compound {
        &self.compound
    }

    pub fn occupancy(&self) -> &Occupancy {
        &self.occupancy
    }

    /// Distance from `p` to the nearest wall or obstacle surface (0 inside a solid).
    pub fn distance_to_obstacles(&self, p: Point2) -> f64 {
        f64::from(self.compound.distance_to_point(&Pose::IDENTITY, v(p), true))
    }
}

/// A mover's fields, `(field, reason)` on the first that is unusable.
fn validate_mover(
    m: &spec::MoverSpec,
    inside: &dyn Fn(Point2) -> bool,
) -> Result<(), (&'static str, String)> {
    let positive = |x: f64| x.is_finite() && x > 0.0;
    match (m.circle, m.rectangle) {
        (Some(c), None) if positive(c.radius) => {}
        (Some(c), None) => {
            return Err((
                "circle.radius",
                format!("must be positive, got {}", c.radius),
            ));
        }
        (None, Some(b)) if b.size.iter().all(|&s| positive(s)) => {}
        (None, Some(b)) => {
            return Err((
                "box.size",
                format!("must be positive and finite, got {:?}", b.size),
            ));
        }
        _ => {
            return Err((
                "circle",
                "give exactly one shape: `circle: {radius}` or `box: {size}`".into(),
            ));
        }
    }
    if let Some(agent) = &m.agent {
        if m.circle.is_none() {
            return Err((
                "agent",
                "an agent is a disc: give `circle: {radius}`".into(),
            ));
        }
        if !m.path.is_empty() {
            return Err((
                "path",
                "an agent walks to goals of its own: give `path` or `agent`, not both".into(),
            ));
        }
        if let Some(p) = agent.start
            && !inside(p)
        {
            return Err(("agent.start", format!("{p:?} is outside the bounds")));
        }
        if let Some(r) = agent.region
            && !(inside(r.min) && inside(r.max) && r.min[0] <= r.max[0] && r.min[1] <= r.max[1])
        {
            return Err((
                "agent.region",
                format!("{r:?} must lie within the bounds, min below max"),
            ));
        }
    } else if m.path.len() < 2 {
        return Err((
            "path",
            format!("needs at least two points, got {}", m.path.len()),
        ));
    }
    if let Some(p) = m.path.iter().find(|p| !inside(**p)) {
        return Err(("path", format!("point {p:?} is outside the bounds")));
    }
    if m.path.windows(2).any(|w| w[0] == w[1]) {
        return Err(("path", "two consecutive points coincide".into()));
    }
    if !(m.speed.is_finite() && m.speed >= 0.0) {
        return Err((
            "speed",
            format!("must be zero or positive (m/s), got {}", m.speed),
        ));
    }
    if !(m.jitter.is_finite() && m.jitter >= 0.0) {
        return Err((
            "jitter",
            format!("must be zero or positive (m/s), got {}", m.jitter),
        ));
    }
    Ok(())
}

/// The world source's name resolved: loading by name is the world module's, which knows
/// the shipped worlds, the generated families and files alike.
impl spec::WorldSpec {
    /// Reads and parses a world file (no validation: see [`World::new`]).
    ///
    /// # Errors
    /// Unreadable file, bad YAML, unknown keys or wrong types, naming the field.
    /// A shipped world by name (compiled in), a generated one (`gen:<family>:<seed>`), else
    /// the YAML file at `name_or_path`.
    pub fn load(name_or_path: &str) -> Result<Self, WorldError> {
        if let Some(generated) = generate::Generated::parse(name_or_path) {
            let generated = generated?;
            let Some(seed) = generated.seed else {
                return Err(WorldError::Invalid {
                    world: name_or_path.into(),
                    field: "world".into(),
                    reason: format!("a generated world needs a seed: {name_or_path}:<seed>"),
                });
            };
            return Ok(generate::world(generated.recipe, seed)?.spec);
        }
        let path = Path::new(name_or_path);
        match crate::shipped_world(name_or_path) {
            Some(text) => Self::from_yaml(text, name_or_path),
            None if path.extension().is_none() && !path.exists() => Err(WorldError::Unknown {
                name: name_or_path.into(),
                shipped: crate::SHIPPED_WORLDS.map(|(n, _)| n).join(", "),
            }),
            None => Self::from_file(path),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec(extra: &str) -> Result<World, WorldError> {
        let text = format!(
            "name: t\nbounds: {{min: [0, 0], max: [4, 3]}}\nwalls:\n  - polyline: [[0, 0], [4, 0], [4, 3], [0, 3], [0, 0]]\n{extra}"
        );
        World::new(WorldSpec::from_yaml(&text, "t.yaml")?)
    }

    #[test]
    fn a_plain_room_is_valid() {
        let w = spec("obstacles:\n  - circle: {center: [2, 1.5], radius: 0.3}\n").unwrap();
        assert!((w.distance_to_obstacles([1.0, 1.5]) - 0.7).abs() < 1e-5);
        assert!((w.cast_ray([1.0, 1.5], [1.0, 0.0], 10.0).unwrap() - 0.7).abs() < 1e-5);
    }

    fn error(extra: &str) -> String {
        spec(extra).unwrap_err().to_string()
    }

    #[test]
    fn unknown_keys_are_named() {
        let e = error("obstacles:\n  - circle: {center: [2, 1], radius: 0.3, colour: red}\n");
        assert!(e.contains("obstacles[0]") && e.contains("colour"), "{e}");
        let e = error("lidar: {beems: 10}\n");
        assert!(e.contains("beems"), "{e}");
    }

    #[test]
    fn negative_sizes_are_named() {
        let e = error("obstacles:\n  - box: {center: [2, 1], size: [1, -1]}\n");
        assert!(
            e.contains("obstacles[0].size") && e.contains("positive"),
            "{e}"
        );
        let e = error("obstacles:\n  - circle: {center: [2, 1], radius: -0.2}\n");
        assert!(e.contains("obstacles[0].radius"), "{e}");
        let e = error("robot: {radius: 0}\n");
        assert!(e.contains("robot.radius"), "{e}");
    }

    #[test]
    fn a_world_too_large_to_grid_is_refused() {
        let text = "name: t\nbounds: {min: [-1e9, -1e9], max: [1e9, 1e9]}\n";
        let e = World::new(WorldSpec::from_yaml(text, "t.yaml").unwrap())
            .unwrap_err()
            .to_string();
        assert!(e.contains("bounds") && e.contains("10000 m²"), "{e}");
    }

    #[test]
    fn start_region_inside_an_obstacle_is_refused() {
        let e = error(
            "obstacles:\n  - box: {center: [1, 1.5], size: [1.5, 2.5]}\nstart_region: {min: [0.6, 1], max: [1.4, 2]}\n",
        );
        assert!(e.contains("start_region") && e.contains("clear"), "{e}");
    }

    #[test]
    fn unreachable_goal_region_is_refused() {
        let text = "name: t\nbounds: {min: [0, 0], max: [4, 3]}\nwalls:\n  - polyline: [[0, 0], [4, 0], [4, 3], [0, 3], [0, 0]]\n  - segment: [[2, 0], [2, 3]]\nstart_region: {min: [0.2, 0.2], max: [1.8, 2.8]}\ngoal_region: {min: [2.2, 0.2], max: [3.8, 2.8]}\n";
        let e = World::new(WorldSpec::from_yaml(text, "t.yaml").unwrap())
            .unwrap_err()
            .to_string();
        assert!(e.contains("goal_region") && e.contains("reachable"), "{e}");
    }

    #[test]
    fn non_convex_polygon_is_refused() {
        let e = error(
            "obstacles:\n  - polygon: {points: [[1, 1], [2, 1], [1.5, 1.2], [2, 2], [1, 2]]}\n",
        );
        assert!(
            e.contains("obstacles[0].points") && e.contains("convex"),
            "{e}"
        );
    }
}
