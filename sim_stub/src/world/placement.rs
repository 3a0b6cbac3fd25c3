//! Where a mover's shape fits in the static world: what validating a world file's movers
//! ([`World::new`]) and drawing an agent's start and goals ([`crate::movers`]) both ask.

use parry2d::{math::Pose, query, shape::SharedShape};

use super::{
    Point2, Region, World,
    spec::{AgentSpec, MoverSpec},
};

/// Free space an agent's start or goal keeps from walls and the bounds, metres (the walls'
/// push holds an agent about half a metre off them).
pub const POINT_CLEARANCE: f64 = 0.25;

/// A mover's shape, and how far from its centre any part of it reaches.
#[derive(Clone, Debug)]
pub struct Footprint {
    pub shape: SharedShape,
    reach: f64,
}

/// The pose of a shape centred at `p` (movers do not turn).
pub fn pose_at(p: Point2) -> Pose {
    Pose::translation(p[0] as f32, p[1] as f32)
}

impl Footprint {
    /// The shape of a validated mover (which has a circle or a rectangle).
    pub fn new(spec: &MoverSpec) -> Self {
        let shape = match (spec.circle, spec.rectangle) {
            (Some(c), _) => SharedShape::ball(c.radius as f32),
            (None, Some(b)) => SharedShape::cuboid(0.5 * b.size[0] as f32, 0.5 * b.size[1] as f32),
            (None, None) => unreachable!("World::new requires a shape"),
        };
        let [hx, hy] = spec.half_extents();
        let reach = if spec.circle.is_some() {
            hx
        } else {
            hx.hypot(hy)
        };
        Self { shape, reach }
    }

    /// Its disc's radius, or the half-diagonal of its box: no part of it is farther.
    pub fn reach(&self) -> f64 {
        self.reach
    }

    /// Gap between it at `at` and the world's static geometry.
    pub fn gap_to_world(&self, at: Point2, world: &World) -> f64 {
        query::distance(
            &pose_at(at),
            &*self.shape,
            &Pose::IDENTITY,
            world.compound(),
        )
        .map_or(f64::INFINITY, |d| f64::from(d.distance))
    }

    /// Whether it fits at `p`: inside the bounds and clear of the static world by `margin`.
    pub fn fits(&self, p: Point2, world: &World, margin: f64) -> bool {
        let b = world.spec.bounds;
        let r = self.reach + margin;
        p[0] - b.min[0] >= r
            && b.max[0] - p[0] >= r
            && p[1] - b.min[1] >= r
            && b.max[1] - p[1] >= r
            && self.gap_to_world(p, world) > margin
    }

    /// The first point of `region` on a 5 cm grid where it fits: a draw's last resort, and
    /// the validation's test that a region has room at all.
    pub fn first_fit(&self, region: &Region, world: &World) -> Option<Point2> {
        let step = 0.05;
        let nx = ((region.max[0] - region.min[0]) / step).floor() as usize;
        let ny = ((region.max[1] - region.min[1]) / step).floor() as usize;
        (0..=ny)
            .flat_map(|j| (0..=nx).map(move |i| (i, j)))
            .map(|(i, j)| {
                [
                    region.min[0] + i as f64 * step,
                    region.min[1] + j as f64 * step,
                ]
            })
            .find(|&p| self.fits(p, world, POINT_CLEARANCE))
    }
}

/// Where `agent` draws its start and goals.
pub fn region_of(agent: &AgentSpec, world: &World) -> Region {
    agent.region.unwrap_or(world.spec.bounds)
}

/// Why `spec` (a validated mover of `world`) cannot move there: a path point or start in a
/// wall or obstacle, or an agent's region with no free point. `(field, reason)`.
pub fn check_placement(spec: &MoverSpec, world: &World) -> Result<(), (String, String)> {
    let m = Footprint::new(spec);
    for (k, p) in spec.path.iter().enumerate() {
        if m.gap_to_world(*p, world) <= 0.0 {
            return Err((
                format!("path[{k}]"),
                format!("{p:?} puts the mover inside a wall or obstacle"),
            ));
        }
    }
    if let Some(agent) = &spec.agent {
        if let Some(p) = agent.start
            && !m.fits(p, world, 0.0)
        {
            return Err((
                "agent.start".into(),
                format!("{p:?} puts the agent inside a wall, an obstacle or out of bounds"),
            ));
        }
        let region = region_of(agent, world);
        if m.first_fit(&region, world).is_none() {
            return Err((
                "agent.region".into(),
                format!(
                    "{region:?} has no free point for the agent (radius {} m, {POINT_CLEARANCE} m from walls and the bounds)",
                    m.reach()
                ),
            ));
        }
    }
    Ok(())
}
