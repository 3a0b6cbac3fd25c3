//! Moving obstacles. A path mover goes back and forth along its polyline at its speed, with
//! an optional per-step jitter on that speed, and a random phase (where on the path, which
//! way) drawn per episode. An agent walks to goals of its own, drawn from its region's free
//! space (a new one as it arrives), steering by the social force model
//! ([`crate::social_force`]); its start and goals are drawn per episode. Both are dynamic
//! state of the [`crate::Simulator`], never part of the [`World`]'s static geometry: the
//! lidar and the collision test see them, `/map` and the route do not. Everything random
//! comes from the episode's seed, so a trial replays exactly.

use parry2d::{
    math::{Pose, Vector},
    query::{self, PointQuery, Ray, ShapeCastOptions},
    shape::Ball,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

use crate::social_force::{self, Neighbour};
use crate::world::{
    Point2, World,
    placement::{Footprint, POINT_CLEARANCE, pose_at, region_of},
    spec::{AgentSpec, MoverSpec},
    v,
};

/// Gap kept between a mover and a wall or the robot when it turns back, metres.
const GAP: f64 = 1e-3;
/// Phase draws tried per mover to start it clear of the robot.
const PHASE_TRIES: usize = 32;
/// Draws tried for an agent's start or goal before the region is searched on a grid.
const POINT_TRIES: usize = 64;
/// An agent's goal is at least this far from where it is drawn (where one is), metres.
const MIN_GOAL_DISTANCE: f64 = 1.0;
/// An agent arrives with its centre within this of its goal, metres.
const ARRIVAL: f64 = 0.3;
/// An agent that came no nearer its goal for this long draws another, s.
const PATIENCE: f64 = 8.0;

/// The robot as movers see it: a disc, moving (world frame, m/s).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RobotDisc {
    pub centre: Point2,
    pub radius: f64,
    pub velocity: Point2,
}

/// What one mover's step did.
enum Move {
    To(Point2),
    /// It stayed where it was: the robot (or else a wall or another mover) was in the way.
    Blocked {
        by_robot: bool,
    },
}

/// An agent's state beyond its position.
#[derive(Clone, Debug, PartialEq)]
struct Walk {
    goal: Point2,
    /// The nearest it has come to `goal`, and for how long it has not come nearer.
    best: f64,
    stalled: f64,
}

/// One mover: its shape, its path as cumulative lengths, and where it is now.
#[derive(Clone, Debug)]
pub struct Mover {
    pub spec: MoverSpec,
    footprint: Footprint,
    /// Arc length at each path vertex (0 first, the path's length last).
    cumulative: Vec<f64>,
    /// Arc length along the path now, and +1 forward (toward the last point) or −1 back.
    s: f64,
    direction: f64,
    position: Point2,
    /// Its velocity over its last step (world frame, m/s).
    velocity: Point2,
    walk: Option<Walk>,
}

impl Walk {
    fn to(goal: Point2, from: Point2) -> Self {
        Self {
            goal,
            best: (goal[0] - from[0]).hypot(goal[1] - from[1]),
            stalled: 0.0,
        }
    }
}

impl Mover {
    fn new(spec: MoverSpec) -> Self {
        let footprint = Footprint::new(&spec);
        let mut cumulative = vec![0.0];
        for pair in spec.path.windows(2) {
            let last = cumulative[cumulative.len() - 1];
            cumulative.push(last + (pair[1][0] - pair[0][0]).hypot(pair[1][1] - pair[0][1]));
        }
        let position = spec
            .path
            .first()
            .copied()
            .or(spec.agent.as_ref().and_then(|a| a.start))
            .unwrap_or_default();
        let walk = spec.agent.as_ref().map(|_| Walk {
            goal: position,
            best: 0.0,
            stalled: 0.0,
        });
        Self {
            spec,
            footprint,
            cumulative,
            s: 0.0,
            direction: 1.0,
            position,
            velocity: [0.0; 2],
            walk,
        }
    }

    /// Its path's length (0 for an agent).
    pub fn length(&self) -> f64 {
        self.cumulative[self.cumulative.len() - 1]
    }

    /// Its velocity over its last step (world frame, m/s).
    pub fn velocity(&self) -> Point2 {
        self.velocity
    }

    /// Whether it is an agent (walks to goals of its own) rather than a path mover.
    pub fn is_agent(&self) -> bool {
        self.walk.is_some()
    }

    /// An agent's goal now (`None` for a path mover).
    pub fn goal(&self) -> Option<Point2> {
        self.walk.as_ref().map(|w| w.goal)
    }

    /// Its disc's radius, or the half-diagonal of its box: no part of it is farther.
    pub fn reach(&self) -> f64 {
        self.footprint.reach()
    }

    /// Where its centre is.
    pub fn position(&self) -> Point2 {
        self.position
    }

    /// Where along its path it is (arc length, metres) and which way it goes (+1 toward
    /// the path's last point, −1 back): what another simulator needs to start it the same.
    pub fn phase(&self) -> (f64, f64) {
        (self.s, self.direction)
    }

    /// A point of `agent`'s region where it fits, from `rng`: with `from`, a goal it can
    /// walk to in a straight line at least [`MIN_GOAL_DISTANCE`] away where a draw finds one
    /// (else any free point); `None` if no draw fits.
    fn free_point(
        &self,
        agent: &AgentSpec,
        world: &World,
        rng: &mut ChaCha8Rng,
        from: Option<Point2>,
    ) -> Option<Point2> {
        let region = region_of(agent, world);
        let mut fallback = None;
        for _ in 0..POINT_TRIES {
            let p = [
                rng.random_range(region.min[0]..=region.max[0]),
                rng.random_range(region.min[1]..=region.max[1]),
            ];
            if !self.fits(p, world, POINT_CLEARANCE) {
                continue;
            }
            let Some(from) = from else {
                return Some(p);
            };
            fallback = fallback.or(Some(p));
            if (p[0] - from[0]).hypot(p[1] - from[1]) >= MIN_GOAL_DISTANCE
                && self.clear_line(from, p, world)
            {
                return Some(p);
            }
        }
        fallback.or_else(|| self.footprint.first_fit(&region, world))
    }

    /// Whether its shape can go straight from `from` to `to` without meeting a wall.
    fn clear_line(&self, from: Point2, to: Point2, world: &World) -> bool {
        let options = ShapeCastOptions {
            max_time_of_impact: 1.0,
            target_distance: GAP as f32,
            ..Default::default()
        };
        query::cast_shapes(
            &pose_at(from),
            v([to[0] - from[0], to[1] - from[1]]),
            &*self.footprint.shape,
            &Pose::IDENTITY,
            Vector::ZERO,
            world.compound(),
            options,
        )
        .ok()
        .flatten()
        .is_none()
    }

    /// A path mover's step at `speed`: where it goes, or blocked where it turns back at a
    /// wall or the robot (it turns at either end of its path too, within the step).
    fn pace(&mut self, speed: f64, dt: f64, world: &World, robot: RobotDisc) -> Move {
        if speed == 0.0 {
            return Move::To(self.position);
        }
        let length = self.length();
        let mut s = self.s + self.direction * speed * dt;
        let mut direction = self.direction;
        // Reflect off either end of the path.
        if s > length {
            s = (2.0 * length - s).max(0.0);
            direction = -1.0;
        } else if s < 0.0 {
            s = (-s).min(length);
            direction = 1.0;
        }
        let next = self.point_at(s);
        let by_robot = self.gap_to_disc(next, robot.centre, robot.radius) < GAP;
        if by_robot || self.gap_to_world(next, world) < GAP {
            self.direction = -self.direction;
            return Move::Blocked { by_robot };
        }
        (self.s, self.direction) = (s, direction);
        Move::To(next)
    }

    fn segment(&self, s: f64) -> usize {
        let last = self.cumulative.len() - 2;
        (0..=last)
            .find(|&i| s <= self.cumulative[i + 1])
            .unwrap_or(last)
    }

    fn point_at(&self, s: f64) -> Point2 {
        let i = self.segment(s);
        let (a, b) = (self.spec.path[i], self.spec.path[i + 1]);
        let span = self.cumulative[i + 1] - self.cumulative[i];
        let t = if span > 0.0 {
            ((s - self.cumulative[i]) / span).clamp(0.0, 1.0)
        } else {
            0.0
        };
        [a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])]
    }

    /// Distance from `p` to its surface (0 inside).
    pub fn distance_to(&self, p: Point2) -> f64 {
        f64::from(
            self.footprint
                .shape
                .distance_to_point(&pose_at(self.position), v(p), true),
        )
    }

    /// Gap between it at `at` and a disc of `radius` at `centre` (negative: overlap).
    fn gap_to_disc(&self, at: Point2, centre: Point2, radius: f64) -> f64 {
        f64::from(
            self.footprint
                .shape
                .distance_to_point(&pose_at(at), v(centre), true),
        ) - radius
    }

    fn fits(&self, p: Point2, world: &World, margin: f64) -> bool {
        self.footprint.fits(p, world, margin)
    }

    fn gap_to_world(&self, at: Point2, world: &World) -> f64 {
        self.footprint.gap_to_world(at, world)
    }
}

/// The movers of a world, their random phases and their jitter.
#[derive(Clone, Debug)]
pub struct Movers {
    movers: Vec<Mover>,
    rng: ChaCha8Rng,
}

/// What one step of the movers did.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct MoverStep {
    /// A mover reached the robot (it stopped there and turned back).
    pub hit_robot: bool,
    /// The furthest any mover went, metres.
    pub max_travel: f64,
}

impl Movers {
    pub fn new(world: &World) -> Self {
        Self {
            movers: world.spec.movers.iter().cloned().map(Mover::new).collect(),
            rng: ChaCha8Rng::seed_from_u64(0),
        }
    }

    pub fn is_empty(&self) -> bool {
        self.movers.is_empty()
    }

    pub fn iter(&self) -> impl Iterator<Item = &Mover> {
        self.movers.iter()
    }

    /// Every mover at a phase drawn from `seed`: a path mover at a point on its path and a
    /// direction, an agent at its start (or a free point of its region) with a goal; each
    /// away from `robot` (a disc `(centre, radius)`), from the robot's disc at `goal` and
    /// (agents) from the agents placed before it by `clearance` where a draw allows (else
    /// as far as the draws found).
    pub fn reset(
        &mut self,
        seed: u64,
        world: &World,
        robot: (Point2, f64),
        goal: Point2,
        clearance: f64,
    ) {
        self.rng = ChaCha8Rng::seed_from_u64(seed ^ 0x6d6f_7665_7273);
        for i in 0..self.movers.len() {
            let (placed, rest) = self.movers.split_at_mut(i);
            let m = &mut rest[0];
            m.velocity = [0.0; 2];
            let gap_at = |m: &Mover, p: Point2, others: &[Mover]| {
                others
                    .iter()
                    .filter(|o| o.is_agent())
                    .map(|o| o.distance_to(p) - m.reach())
                    .fold(
                        m.gap_to_disc(p, robot.0, robot.1)
                            .min(m.gap_to_disc(p, goal, robot.1)),
                        f64::min,
                    )
            };
            if let Some(agent) = m.spec.agent.clone() {
                let start = match agent.start {
                    Some(p) => p,
                    None => {
                        let mut best = (f64::NEG_INFINITY, m.position);
                        for _ in 0..PHASE_TRIES {
                            let Some(p) = m.free_point(&agent, world, &mut self.rng, None) else {
                                break;
                            };
                            let gap = gap_at(m, p, placed);
                            if gap > best.0 {
                                best = (gap, p);
                            }
                            if gap >= clearance {
                                break;
                            }
                        }
                        best.1
                    }
                };
                let goal = m
                    .free_point(&agent, world, &mut self.rng, Some(start))
                    .unwrap_or(start);
                m.position = start;
                m.walk = Some(Walk::to(goal, start));
                continue;
            }
            let mut best = (f64::NEG_INFINITY, 0.0, 1.0);
            for _ in 0..PHASE_TRIES {
                let s = self.rng.random_range(0.0..=m.length());
                let direction = if self.rng.random_bool(0.5) { 1.0 } else { -1.0 };
                let at = m.point_at(s);
                let gap = m
                    .gap_to_disc(at, robot.0, robot.1)
                    .min(m.gap_to_disc(at, goal, robot.1));
                if gap > best.0 {
                    best = (gap, s, direction);
                }
                if gap >= clearance {
                    break;
                }
            }
            (m.s, m.direction) = (best.1, best.2);
            m.position = m.point_at(m.s);
        }
    }

    /// Moves every mover by `dt`. A path mover that would enter a wall or the robot stays
    /// where it is and turns back; at a path's end it turns too. An agent steers (all from
    /// where every mover stood before the step), and one that would enter a wall, the robot
    /// or another mover stays where it is, stopped.
    pub fn step(&mut self, dt: f64, world: &World, robot: RobotDisc) -> MoverStep {
        let mut out = MoverStep::default();
        let before: Vec<(Point2, Point2)> = self
            .movers
            .iter()
            .map(|m| (m.position, m.velocity))
            .collect();
        for i in 0..self.movers.len() {
            let mut speed = self.movers[i].spec.speed;
            if self.movers[i].spec.jitter > 0.0 {
                let noise = Normal::new(0.0, self.movers[i].spec.jitter).expect("validated jitter");
                speed = (speed + noise.sample(&mut self.rng)).max(0.0);
            }
            let moved = if self.movers[i].is_agent() {
                self.walk(i, speed, dt, world, robot, &before)
            } else {
                self.movers[i].pace(speed, dt, world, robot)
            };
            let m = &mut self.movers[i];
            match moved {
                Move::To(next) => {
                    let travel = [next[0] - m.position[0], next[1] - m.position[1]];
                    out.max_travel = out.max_travel.max(travel[0].hypot(travel[1]));
                    m.velocity = [travel[0] / dt, travel[1] / dt];
                    m.position = next;
                }
                Move::Blocked { by_robot } => {
                    m.velocity = [0.0; 2];
                    out.hit_robot |= by_robot;
                }
            }
        }
        out
    }

    /// An agent's step: the social force from where everything stood `before`, then the
    /// position it would reach, or blocked where that enters a wall, the bounds, the robot
    /// or another mover. Draws a new goal on arrival or when it has stalled.
    fn walk(
        &mut self,
        i: usize,
        speed: f64,
        dt: f64,
        world: &World,
        robot: RobotDisc,
        before: &[(Point2, Point2)],
    ) -> Move {
        let m = &self.movers[i];
        let agent = m.spec.agent.clone().expect("an agent");
        let walk = m.walk.clone().expect("an agent");
        let (p, radius) = (m.position, m.reach());
        let to_surface = |centre: Point2, surface_gap: f64| -> Point2 {
            let (dx, dy) = (p[0] - centre[0], p[1] - centre[1]);
            let d = dx.hypot(dy).max(1e-9);
            [dx / d * surface_gap, dy / d * surface_gap]
        };
        let mut neighbours = Vec::new();
        for (j, o) in self.movers.iter().enumerate() {
            if j == i {
                continue;
            }
            let gap = f64::from(o.footprint.shape.distance_to_point(
                &pose_at(before[j].0),
                v(p),
                true,
            )) - radius;
            if gap < social_force::MOVER_RANGE {
                neighbours.push(Neighbour {
                    offset: to_surface(before[j].0, gap),
                    velocity: before[j].1,
                });
            }
        }
        let robot_gap =
            (p[0] - robot.centre[0]).hypot(p[1] - robot.centre[1]) - robot.radius - radius;
        if agent.sees_robot && robot_gap < social_force::MOVER_RANGE {
            neighbours.push(Neighbour {
                offset: to_surface(robot.centre, robot_gap),
                velocity: robot.velocity,
            });
        }
        // The nearest wall or obstacle, from the agent's centre; the bounds hold it by the
        // step's rule alone (a world's outer walls usually lie on them).
        let mut walls = Vec::new();
        let nearest = world.compound().project_point(&Pose::IDENTITY, v(p), true);
        let wall = [f64::from(nearest.point.x), f64::from(nearest.point.y)];
        if !nearest.is_inside && (p[0] - wall[0]).hypot(p[1] - wall[1]) < social_force::WALL_RANGE {
            walls.push([p[0] - wall[0], p[1] - wall[1]]);
        }
        let to_goal = [walk.goal[0] - p[0], walk.goal[1] - p[1]];
        let velocity =
            social_force::step_velocity(m.velocity, to_goal, speed, &neighbours, &walls, dt);
        let next = [p[0] + velocity[0] * dt, p[1] + velocity[1] * dt];
        let by_robot = m.gap_to_disc(next, robot.centre, robot.radius) < GAP;
        let blocked = by_robot
            || !m.fits(next, world, GAP)
            || self.movers.iter().enumerate().any(|(j, o)| {
                j != i && {
                    let gap = |at: Point2| {
                        f64::from(o.footprint.shape.distance_to_point(
                            &pose_at(o.position),
                            v(at),
                            true,
                        )) - radius
                    };
                    gap(next) < GAP && gap(next) < gap(p)
                }
            });
        // The goal: a new one on arrival, or after PATIENCE without coming nearer.
        let at = if blocked { p } else { next };
        let distance = (walk.goal[0] - at[0]).hypot(walk.goal[1] - at[1]);
        let mut walk = walk;
        if distance < walk.best - 0.05 {
            (walk.best, walk.stalled) = (distance, 0.0);
        } else {
            walk.stalled += dt;
        }
        if distance < ARRIVAL || walk.stalled > PATIENCE {
            let goal = self.movers[i]
                .free_point(&agent, world, &mut self.rng, Some(at))
                .unwrap_or(walk.goal);
            walk = Walk::to(goal, at);
        }
        let m = &mut self.movers[i];
        m.walk = Some(walk);
        if blocked {
            Move::Blocked { by_robot }
        } else {
            Move::To(next)
        }
    }

    /// Distance from `p` to the nearest mover's surface (infinite: none).
    pub fn distance_to(&self, p: Point2) -> f64 {
        self.movers
            .iter()
            .map(|m| m.distance_to(p))
            .fold(f64::INFINITY, f64::min)
    }

    /// The first mover along a ray within `max`, as [`World::cast_ray`].
    pub fn cast_ray(&self, origin: Point2, dir: [f32; 2], max: f32) -> Option<f32> {
        let ray = Ray::new(v(origin), Vector::new(dir[0], dir[1]));
        self.movers
            .iter()
            .filter_map(|m| {
                m.footprint
                    .shape
                    .cast_ray(&pose_at(m.position), &ray, max, true)
            })
            .min_by(f32::total_cmp)
    }

    /// The fraction of `travel` a disc `robot` at `from` can sweep before it is within
    /// `gap` of a mover (movers held still for the sweep: a substep is short).
    pub fn sweep(&self, robot: &Ball, from: Point2, travel: [f64; 2], gap: f32) -> Option<f64> {
        let options = ShapeCastOptions {
            max_time_of_impact: 1.0,
            target_distance: gap,
            ..Default::default()
        };
        self.movers
            .iter()
            .filter_map(|m| {
                query::cast_shapes(
                    &pose_at(from),
                    v(travel),
                    robot,
                    &pose_at(m.position),
                    Vector::ZERO,
                    &*m.footprint.shape,
                    options,
                )
                .ok()
                .flatten()
            })
            .map(|hit| f64::from(hit.time_of_impact).clamp(0.0, 1.0))
            .min_by(f64::total_cmp)
    }
}
