//! Moving obstacles: each goes back and forth along its polyline at its speed, with an
//! optional per-step jitter on that speed, and a random phase (where on the path, which way)
//! drawn per episode. They are dynamic state of the [`crate::Simulator`], never part of the
//! [`World`]'s static geometry: the lidar and the collision test see them, `/map` and the
//! route do not.

use parry2d::{
    math::{Pose, Vector},
    query::{self, Ray, ShapeCastOptions},
    shape::{Ball, SharedShape},
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

use crate::world::{Point2, World, spec::MoverSpec, v};

/// Gap kept between a mover and a wall or the robot when it turns back, metres.
const GAP: f64 = 1e-3;
/// Phase draws tried per mover to start it clear of the robot.
const PHASE_TRIES: usize = 32;

/// One mover: its shape, its path as cumulative lengths, and where it is now.
#[derive(Clone, Debug)]
pub struct Mover {
    pub spec: MoverSpec,
    shape: SharedShape,
    /// Arc length at each path vertex (0 first, the path's length last).
    cumulative: Vec<f64>,
    /// Arc length along the path now, and +1 forward (toward the last point) or −1 back.
    s: f64,
    direction: f64,
    position: Point2,
}

impl Mover {
    fn new(spec: MoverSpec) -> Self {
        let shape = match (spec.circle, spec.rectangle) {
            (Some(c), _) => SharedShape::ball(c.radius as f32),
            (None, Some(b)) => SharedShape::cuboid(0.5 * b.size[0] as f32, 0.5 * b.size[1] as f32),
            (None, None) => unreachable!("World::new requires a shape"),
        };
        let mut cumulative = vec![0.0];
        for pair in spec.path.windows(2) {
            let last = cumulative[cumulative.len() - 1];
            cumulative.push(last + (pair[1][0] - pair[0][0]).hypot(pair[1][1] - pair[0][1]));
        }
        let position = spec.path[0];
        Self {
            spec,
            shape,
            cumulative,
            s: 0.0,
            direction: 1.0,
            position,
        }
    }

    pub fn length(&self) -> f64 {
        self.cumulative[self.cumulative.len() - 1]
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

    fn pose_at(p: Point2) -> Pose {
        Pose::translation(p[0] as f32, p[1] as f32)
    }

    /// Distance from `p` to its surface (0 inside).
    pub fn distance_to(&self, p: Point2) -> f64 {
        f64::from(
            self.shape
                .distance_to_point(&Self::pose_at(self.position), v(p), true),
        )
    }

    /// Gap between it at `at` and a disc of `radius` at `centre` (negative: overlap).
    fn gap_to_disc(&self, at: Point2, centre: Point2, radius: f64) -> f64 {
        f64::from(
            self.shape
                .distance_to_point(&Self::pose_at(at), v(centre), true),
        ) - radius
    }

    /// Gap between it at `at` and the world's static geometry.
    fn gap_to_world(&self, at: Point2, world: &World) -> f64 {
        query::distance(
            &Self::pose_at(at),
            &*self.shape,
            &Pose::IDENTITY,
            world.compound(),
        )
        .map_or(f64::INFINITY, |d| f64::from(d.distance))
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

    /// Every mover at a phase drawn from `seed`: a point on its path and a direction, away
    /// from `robot` (a disc `(centre, radius)`) and from the robot's disc at `goal` by
    /// `clearance` where a draw allows (else as far as the draws found).
    pub fn reset(&mut self, seed: u64, robot: (Point2, f64), goal: Point2, clearance: f64) {
        self.rng = ChaCha8Rng::seed_from_u64(seed ^ 0x6d6f_7665_7273);
        for m in &mut self.movers {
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

    /// Moves every mover by `dt`. One that would enter a wall or the robot (a disc
    /// `(centre, radius)`) stays where it is and turns back; at a path's end it turns too.
    pub fn step(&mut self, dt: f64, world: &World, robot: (Point2, f64)) -> MoverStep {
        let mut out = MoverStep::default();
        for m in &mut self.movers {
            let mut speed = m.spec.speed;
            if m.spec.jitter > 0.0 {
                let noise = Normal::new(0.0, m.spec.jitter).expect("validated jitter");
                speed = (speed + noise.sample(&mut self.rng)).max(0.0);
            }
            if speed == 0.0 {
                continue;
            }
            let length = m.length();
            let mut s = m.s + m.direction * speed * dt;
            let mut direction = m.direction;
            // Reflect off either end of the path.
            if s > length {
                s = (2.0 * length - s).max(0.0);
                direction = -1.0;
            } else if s < 0.0 {
                s = (-s).min(length);
                direction = 1.0;
            }
            let next = m.point_at(s);
            if m.gap_to_disc(next, robot.0, robot.1) < GAP {
                out.hit_robot = true;
                m.direction = -m.direction;
                continue;
            }
            if m.gap_to_world(next, world) < GAP {
                m.direction = -m.direction;
                continue;
            }
            let travel = (next[0] - m.position[0]).hypot(next[1] - m.position[1]);
            out.max_travel = out.max_travel.max(travel);
            (m.s, m.direction, m.position) = (s, direction, next);
        }
        out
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
                m.shape
                    .cast_ray(&Mover::pose_at(m.position), &ray, max, true)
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
                    &Mover::pose_at(from),
                    v(travel),
                    robot,
                    &Mover::pose_at(m.position),
                    Vector::ZERO,
                    &*m.shape,
                    options,
                )
                .ok()
                .flatten()
            })
            .map(|hit| f64::from(hit.time_of_impact).clamp(0.0, 1.0))
            .min_by(f64::total_cmp)
    }
}
