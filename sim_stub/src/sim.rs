//! The simulator: a [`World`], the robot on it, sim time and the current episode.
//! `step(command, duration)` advances physics in fixed substeps, sweeping the robot disc
//! along each substep so it stops at first contact and never passes through anything.

use parry2d::{
    math::{Pose, Vector},
    query::{ShapeCastOptions, cast_shapes},
    shape::Ball,
};
use rand::{RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;

use std::collections::VecDeque;

use rand::Rng;
use rand_distr::StandardNormal;

use crate::{
    episode::{self, Episode, EpisodeError},
    imperfect::Imperfections,
    kinematics::{Pose2, Velocity, integrate},
    lidar::Lidar,
    movers::{Movers, RobotDisc},
    world::{Point2, World},
};

/// Distance kept between the robot disc and an obstacle when a sweep stops it.
const CONTACT_GAP: f32 = 1e-3;
/// Largest heading change per sub-substep, so each chord stays within micrometres of its arc.
const MAX_TURN_PER_SWEEP: f64 = 0.05;

/// A command the simulator refused.
#[derive(Debug, PartialEq, thiserror::Error)]
#[error("non-finite velocity command (linear {linear}, angular {angular}): robot stopped")]
pub struct NonFiniteCommand {
    pub linear: f64,
    pub angular: f64,
}

/// What happened during one `step`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StepReport {
    /// The robot touched an obstacle during the step and was stopped there.
    pub contact: bool,
    /// Physics substeps taken.
    pub substeps: u32,
}

pub struct Simulator {
    world: World,
    lidar: Lidar,
    robot: Ball,
    pose: Pose2,
    velocity: Velocity,
    command: Velocity,
    /// Sim time in whole nanoseconds: a float sum of substeps drifts, so the same step would
    /// get a stamp 1 ns apart depending on how long the simulator had run.
    time_ns: i64,
    physics_dt: f64,
    episode: Episode,
    episode_rng: ChaCha8Rng,
    /// The seed the scan's random draws (range noise, dropped beams) are keyed on, with
    /// the episode and the sim time: a scan taken twice at one instant is the same scan,
    /// so a node that publishes extra scans (sim_stub at a reset) and the in-process
    /// simulator that does not see the same noise at the same step.
    scan_seed: u64,
    /// Distance driven this episode, metres.
    path_length: f64,
    /// A lower bound on the robot's clearance (0: unknown, query before moving).
    free_radius: f64,
    /// A family drawing a new world at each random episode (None: the world is fixed).
    family: Option<crate::world::Recipe>,
    /// Lidar noise and the lidar mount that override every world's, generated ones included.
    lidar_noise: Option<f64>,
    lidar_mount: Option<[f64; 4]>,
    /// The world's moving obstacles, and the seed of this episode's phases (a reset of the
    /// world puts them back where the episode began, as Gazebo's does).
    movers: Movers,
    mover_seed: u64,
    /// Sensor and actuation imperfections (all off by default), the control period the
    /// command latency counts in, and one stream each for drift and actuation (drawn once
    /// per physics substep, the same count everywhere).
    imperfect: Imperfections,
    latency_ns: i64,
    drift_rng: ChaCha8Rng,
    actuation_rng: ChaCha8Rng,
    /// Commands waiting out the latency: (sim time it takes effect, command).
    pending: VecDeque<(i64, Velocity)>,
    /// Where odometry believes the robot is (the true pose unless it drifts).
    odom_pose: Pose2,
}

impl Simulator {
    /// A simulator at the first episode drawn from `seed`, physics at `physics_rate` Hz.
    ///
    /// # Errors
    /// A world with no valid episode.
    pub fn new(world: World, seed: u64, physics_rate: f64) -> Result<Self, EpisodeError> {
        let mut episode_rng = ChaCha8Rng::seed_from_u64(seed);
        let (start, goal) = episode::sample(&world, &mut episode_rng)?;
        let lidar = Lidar::new(world.spec.lidar.clone());
        let robot = Ball::new(world.spec.robot.radius as f32);
        let movers = Movers::new(&world);
        let mut sim = Self {
            world,
            lidar,
            robot,
            pose: start,
            velocity: Velocity::default(),
            command: Velocity::default(),
            time_ns: 0,
            physics_dt: 1.0 / physics_rate.max(1e-3),
            episode: Episode {
                index: 1,
                start,
                goal,
            },
            episode_rng,
            scan_seed: seed,
            path_length: 0.0,
            free_radius: 0.0,
            family: None,
            lidar_noise: None,
            lidar_mount: None,
            movers,
            mover_seed: 0,
            imperfect: Imperfections::default(),
            latency_ns: 0,
            drift_rng: ChaCha8Rng::seed_from_u64(seed ^ 0x0064_7269_6674),
            actuation_rng: ChaCha8Rng::seed_from_u64(seed ^ 0x6163_7475_6174),
            pending: VecDeque::new(),
            odom_pose: start,
        };
        if !sim.movers.is_empty() {
            sim.mover_seed = sim.episode_rng.next_u64();
            sim.place_movers();
        }
        Ok(sim)
    }

    /// A simulator on `source`: a fixed world, or a new world of the family at every random
    /// episode, drawn from the episode's seed (or from the episode stream) through
    /// [`crate::world::generate::world_seed`].
    ///
    /// # Errors
    /// A world with no valid episode.
    pub fn from_source(
        source: crate::world::WorldSource,
        seed: u64,
        physics_rate: f64,
    ) -> Result<Self, EpisodeError> {
        match source {
            crate::world::WorldSource::Fixed(world) => Self::new(*world, seed, physics_rate),
            crate::world::WorldSource::PerEpisode(family) => {
                let world = generated(family, crate::world::generate::world_seed(seed))?;
                let mut sim = Self::new(world, seed, physics_rate)?;
                sim.family = Some(family);
                Ok(sim)
            }
        }
    }

    /// Overrides the lidar's range noise, here and in every world generated later.
    pub fn set_lidar_noise(&mut self, stddev: f64) {
        self.lidar_noise = Some(stddev);
        self.world.spec.lidar.noise_stddev = stddev;
        self.rebuild_lidar();
    }

    /// Makes the robot imperfect as `imperfect` says (validated by the caller), command
    /// latency counted in periods of `control_period` seconds.
    pub fn set_imperfections(&mut self, imperfect: Imperfections, control_period: f64) {
        self.latency_ns =
            (f64::from(imperfect.command_latency) * control_period * 1e9).round() as i64;
        self.imperfect = imperfect;
        self.pending.clear();
        self.rebuild_lidar();
    }

    pub fn imperfections(&self) -> &Imperfections {
        &self.imperfect
    }

    /// Puts the lidar at `mount` (`[x, y, z, yaw]` in the base frame, validated by the
    /// caller), here and in every world generated later, whatever the world or the lidar
    /// profile says.
    pub fn set_lidar_mount(&mut self, mount: [f64; 4]) {
        self.lidar_mount = Some(mount);
        self.rebuild_lidar();
    }

    fn rebuild_lidar(&mut self) {
        self.lidar = Lidar::with(self.world.spec.lidar.clone(), &self.imperfect);
        if let Some(mount) = self.lidar_mount {
            self.lidar.spec.mount = mount;
        }
    }

    pub fn world(&self) -> &World {
        &self.world
    }
    pub fn lidar(&self) -> &Lidar {
        &self.lidar
    }
    /// The true pose.
    pub fn pose(&self) -> Pose2 {
        self.pose
    }
    /// The pose odometry reports: the true one, or with `odom_drift` its own integral.
    pub fn odom_pose(&self) -> Pose2 {
        self.odom_pose
    }
    pub fn velocity(&self) -> Velocity {
        self.velocity
    }
    /// Sim time, seconds since start (or since the last `reset_simulation`).
    pub fn time(&self) -> f64 {
        self.time_ns as f64 * 1e-9
    }

    /// Sim time, nanoseconds since start (what message stamps carry).
    pub fn time_ns(&self) -> i64 {
        self.time_ns
    }
    pub fn episode(&self) -> Episode {
        self.episode
    }
    pub fn physics_dt(&self) -> f64 {
        self.physics_dt
    }
    pub fn path_length(&self) -> f64 {
        self.path_length
    }
    /// The moving obstacles where they are now.
    pub fn movers(&self) -> &Movers {
        &self.movers
    }

    /// Sets the velocity the robot drives toward.
    ///
    /// # Errors
    /// A non-finite command: the robot is stopped instead.
    /// With actuation noise the command is executed scaled by (1 + e) per component; with
    /// latency it takes effect that many control periods later. A non-finite command stops
    /// the robot at once, whatever the latency.
    pub fn set_command(&mut self, command: Velocity) -> Result<(), NonFiniteCommand> {
        if command.is_finite() {
            let mut executed = command;
            let sigma = self.imperfect.actuation_noise;
            if sigma > 0.0 {
                let mut e = || 1.0 + sigma * self.actuation_rng.sample::<f64, _>(StandardNormal);
                executed.linear *= e();
                executed.angular *= e();
            }
            if self.latency_ns > 0 {
                self.pending
                    .push_back((self.time_ns + self.latency_ns, executed));
            } else {
                self.command = executed;
            }
            Ok(())
        } else {
            self.pending.clear();
            self.command = Velocity::default();
            self.velocity = Velocity::default();
            Err(NonFiniteCommand {
                linear: command.linear,
                angular: command.angular,
            })
        }
    }

    /// Advances sim time by `duration` in physics substeps (the last one shortened).
    pub fn step(&mut self, duration: f64) -> StepReport {
        let mut report = StepReport::default();
        let mut left = duration;
        while left > 1e-12 {
            let dt = left.min(self.physics_dt);
            report.contact |= self.substep(dt);
            report.substeps += 1;
            left -= dt;
        }
        report
    }

    /// One physics substep; true on contact.
    fn substep(&mut self, dt: f64) -> bool {
        while let Some(&(at, command)) = self.pending.front()
            && at <= self.time_ns
        {
            self.command = command;
            self.pending.pop_front();
        }
        if self.imperfect.odom_drift == 0.0 {
            let contact = self.move_robot(dt);
            self.odom_pose = self.pose;
            return contact;
        }
        let before = self.pose;
        let contact = self.move_robot(dt);
        // Odometry integrates the step's travel and turn, each off by (1 + e).
        let sigma = self.imperfect.odom_drift;
        let mut e = || 1.0 + sigma * self.drift_rng.sample::<f64, _>(StandardNormal);
        let (dx, dy) = (self.pose.x - before.x, self.pose.y - before.y);
        let forward = dx * before.yaw.cos() + dy * before.yaw.sin();
        let turn = (self.pose.yaw - before.yaw + std::f64::consts::PI)
            .rem_euclid(std::f64::consts::TAU)
            - std::f64::consts::PI;
        let (forward, turn) = (forward * e(), turn * e());
        let o = &mut self.odom_pose;
        let mid = o.yaw + 0.5 * turn;
        o.x += forward * mid.cos();
        o.y += forward * mid.sin();
        o.yaw = (o.yaw + turn + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU)
            - std::f64::consts::PI;
        contact
    }

    /// The robot's part of a substep (after the movers'); true on contact.
    fn move_robot(&mut self, dt: f64) -> bool {
        if !self.movers.is_empty() {
            // Movers first: one that reaches the robot is the robot's collision (keeping
            // out of the way is the robot's job), and the robot stops there.
            let (c, s) = (self.pose.yaw.cos(), self.pose.yaw.sin());
            let robot = RobotDisc {
                centre: [self.pose.x, self.pose.y],
                radius: self.world.spec.robot.radius,
                velocity: [self.velocity.linear * c, self.velocity.linear * s],
            };
            let moved = self.movers.step(dt, &self.world, robot);
            self.free_radius -= moved.max_travel;
            if moved.hit_robot {
                self.time_ns += (dt * 1e9).round() as i64;
                self.velocity = Velocity::default();
                return true;
            }
        }
        let limits = &self.world.spec.robot.limits;
        self.velocity = limits.accelerate(self.velocity, self.command, dt);
        self.time_ns += (dt * 1e9).round() as i64;
        let pieces = ((self.velocity.angular * dt).abs() / MAX_TURN_PER_SWEEP)
            .ceil()
            .max(1.0) as u32;
        let piece_dt = dt / f64::from(pieces);
        for _ in 0..pieces {
            let target = integrate(self.pose, self.velocity, piece_dt);
            let travel = [target.x - self.pose.x, target.y - self.pose.y];
            let length = travel[0].hypot(travel[1]);
            // Free space known around the robot covers this piece: no query needed (the
            // clearance shrinks by at most the distance moved).
            if self.free_radius <= length + 2.0 * f64::from(CONTACT_GAP) {
                self.free_radius = self.clearance_at([0.0, 0.0]);
            }
            if self.free_radius > length + 2.0 * f64::from(CONTACT_GAP) {
                self.free_radius -= length;
                self.path_length += length;
                self.pose = target;
                continue;
            }
            // Close to something: the swept test decides, and the next piece re-queries.
            self.free_radius = 0.0;
            let swept = self.sweep(travel).unwrap_or(1.0);
            // The shape cast's own tolerance can overshoot on grazing motion: confirm the end
            // point with an exact distance query and back off (bisection) if it is too close.
            let fraction = self.confirm_clearance(travel, swept);
            let contact = fraction < 1.0;
            self.path_length += fraction * travel[0].hypot(travel[1]);
            let reached = integrate(self.pose, self.velocity, piece_dt * fraction);
            self.pose = Pose2 {
                x: self.pose.x + fraction * travel[0],
                y: self.pose.y + fraction * travel[1],
                yaw: reached.yaw,
            };
            if contact {
                // Stop at first contact: where the disc touches (less a gap), with the
                // heading reached by then.
                self.velocity = Velocity::default();
                return true;
            }
        }
        false
    }

    /// Clearance (gap between disc and nearest surface) with the robot moved by `travel`.
    fn clearance_at(&self, travel: [f64; 2]) -> f64 {
        let p = [self.pose.x + travel[0], self.pose.y + travel[1]];
        self.world
            .distance_to_obstacles(p)
            .min(self.movers.distance_to(p))
            - self.world.spec.robot.radius
    }

    /// The largest fraction ≤ `fraction` of `travel` that keeps at least half the contact gap,
    /// or that does not reduce the clearance when the robot already starts closer than that.
    fn confirm_clearance(&self, travel: [f64; 2], fraction: f64) -> f64 {
        let min_gap = 0.5 * f64::from(CONTACT_GAP);
        let at = |f: f64| self.clearance_at([f * travel[0], f * travel[1]]);
        let end = at(fraction);
        if end >= min_gap {
            return fraction;
        }
        let start = at(0.0);
        if start < min_gap {
            // Already touching: only moves that do not go deeper are allowed.
            return if end >= start { fraction } else { 0.0 };
        }
        let (mut lo, mut hi) = (0.0, fraction);
        for _ in 0..20 {
            let mid = 0.5 * (lo + hi);
            if at(mid) >= min_gap {
                lo = mid
            } else {
                hi = mid
            }
        }
        lo.min(fraction * 0.999_999)
    }

    /// Sweeps the robot disc along `travel`; the fraction of it that is free when it hits.
    fn sweep(&self, travel: [f64; 2]) -> Option<f64> {
        let length = travel[0].hypot(travel[1]);
        if length == 0.0 {
            return None;
        }
        let from = Pose::translation(self.pose.x as f32, self.pose.y as f32);
        let velocity = Vector::new(travel[0] as f32, travel[1] as f32);
        let options = ShapeCastOptions {
            max_time_of_impact: 1.0,
            target_distance: CONTACT_GAP,
            ..Default::default()
        };
        let hit = cast_shapes(
            &from,
            velocity,
            &self.robot,
            &Pose::IDENTITY,
            Vector::ZERO,
            self.world.compound(),
            options,
        )
        .ok()
        .flatten()
        .map(|hit| f64::from(hit.time_of_impact).clamp(0.0, 1.0));
        let mover = self
            .movers
            .sweep(&self.robot, [self.pose.x, self.pose.y], travel, CONTACT_GAP);
        match (hit, mover) {
            (Some(a), Some(b)) => Some(a.min(b)),
            (a, b) => a.or(b),
        }
    }

    /// The current scan into `ranges` (REP 117 values).
    pub fn scan_into(&mut self, ranges: &mut Vec<f32>) {
        let key = self.scan_key();
        let mut noise = ChaCha8Rng::seed_from_u64(key ^ 0x006e_6f69_7365);
        self.lidar
            .scan_into(&self.world, &self.movers, self.pose, &mut noise, ranges);
        let mut dropout = ChaCha8Rng::seed_from_u64(key ^ 0x6472_6f70);
        self.lidar.drop_beams(ranges, &mut dropout);
    }

    /// The scan's draws' key: the seed, this episode (its start and goal) and the sim time.
    fn scan_key(&self) -> u64 {
        let e = &self.episode;
        [
            e.start.x.to_bits(),
            e.start.y.to_bits(),
            e.start.yaw.to_bits(),
            e.goal[0].to_bits(),
            e.goal[1].to_bits(),
            self.time_ns as u64,
        ]
        .into_iter()
        .fold(self.scan_seed, |h, v| splitmix(h ^ v))
    }

    pub fn scan(&mut self) -> Vec<f32> {
        let mut ranges = Vec::with_capacity(self.lidar.spec.beams as usize);
        self.scan_into(&mut ranges);
        ranges
    }

    fn place(&mut self, episode: Episode) {
        self.episode = episode;
        self.pose = episode.start;
        self.velocity = Velocity::default();
        self.command = Velocity::default();
        self.path_length = 0.0;
        self.free_radius = 0.0;
        self.pending.clear();
        self.odom_pose = episode.start;
        self.place_movers();
    }

    /// Movers at this episode's phases, clear of the robot's start where a draw allows.
    fn place_movers(&mut self) {
        let clearance = self.world.spec.episode.clearance + 0.3;
        let start = [self.episode.start.x, self.episode.start.y];
        self.movers.reset(
            self.mover_seed,
            &self.world,
            (start, self.world.spec.robot.radius),
            self.episode.goal,
            clearance,
        );
    }

    /// The phase seed of the next episode: the episode's own seed where it has one, so a
    /// trial replays exactly; else the episode stream's next draw.
    fn next_mover_seed(&mut self, seed: Option<u64>) {
        if !self.movers.is_empty() {
            self.mover_seed = seed.unwrap_or_else(|| self.episode_rng.next_u64());
        }
    }

    /// A new random episode from the simulator's stream, or from `seed` alone.
    ///
    /// # Errors
    /// A world with no valid episode (the current one is kept).
    pub fn reset_episode_random(&mut self, seed: Option<u64>) -> Result<Episode, EpisodeError> {
        if let Some(family) = self.family {
            let world_seed = crate::world::generate::world_seed(match seed {
                Some(seed) => seed,
                None => self.episode_rng.next_u64(),
            });
            self.world = generated(family, world_seed)?;
            if let Some(stddev) = self.lidar_noise {
                self.world.spec.lidar.noise_stddev = stddev;
            }
            self.rebuild_lidar();
            self.movers = Movers::new(&self.world);
        }
        let (start, goal) = match seed {
            Some(seed) => episode::sample_seeded(&self.world, seed)?,
            None => episode::sample(&self.world, &mut self.episode_rng)?,
        };
        self.next_mover_seed(seed);
        self.place(Episode {
            index: self.episode.index + 1,
            start,
            goal,
        });
        Ok(self.episode)
    }

    /// A new episode with the given start and goal.
    ///
    /// # Errors
    /// An invalid start or goal; the world is left unchanged.
    pub fn reset_episode_given(
        &mut self,
        start: Pose2,
        goal: Point2,
    ) -> Result<Episode, EpisodeError> {
        episode::validate(&self.world, start, goal)?;
        self.next_mover_seed(None);
        self.place(Episode {
            index: self.episode.index + 1,
            start,
            goal,
        });
        Ok(self.episode)
    }

    /// `reset_world`: the robot back at this episode's start, at rest.
    pub fn reset_world(&mut self) {
        self.place(self.episode);
    }

    /// `reset_simulation`: as `reset_world`, and sim time back to 0.
    pub fn reset_simulation(&mut self) {
        self.reset_world();
        self.time_ns = 0;
    }
}

/// The world of `world_seed` in `family` (every seed names a valid world; a failure would
/// mean no episode can be drawn).
fn generated(family: crate::world::Recipe, world_seed: u64) -> Result<World, EpisodeError> {
    crate::world::generate::world(family, world_seed).map_err(|_| EpisodeError::Exhausted(0))
}

/// One step of splitmix64 (Steele et al. 2014): a cheap, well-mixed hash of a u64.
fn splitmix(x: u64) -> u64 {
    let mut z = x.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}
