//! The classical baseline a Nav2 user compares against: A* on the world's grid, inflated by
//! a clearance cost, followed by a dynamic-window controller that picks, among the learner's
//! own actions, the one whose predicted arc stays clear of the current scan and ends
//! nearest a carrot on the path. Same pairs, same collision and goal rules, same summary as
//! the learned policies, so it tells which pairs are solvable at all.
//!
//! Beside a lidar-only policy it also plans with no map ([`Knowledge::Scan`]): A* on what the
//! lidar has hit so far, unknown space taken as free, replanned as walls come into sight
//! (the free-space assumption of planners in unknown terrain, as Nav2 does with a rolling
//! costmap and no static layer).

use pathfinding::directed::astar::astar;
use pernav_msgs::geometry_msgs::Point;
use sim_stub::{World, kinematics::Pose2};

use crate::{
    config::TrainConfig,
    env::{
        StepJudge,
        grid::{Grid, RESOLUTION},
        shield::{gap_to_movers, predict_arc},
        tracker::{RelativeTrack, Track, Tracker},
    },
    eval::{EvalSummary, Trial, summarize, trial_seed},
    rollout::{EpisodeSpec, RolloutError, Running},
    transport::{Sensed, Transport},
};

/// Clearances (gap between robot disc and obstacle) below this cost extra, metres.
const INFLATION: f64 = 0.25;
/// How much a cell at zero clearance costs over free space.
const INFLATION_WEIGHT: f64 = 6.0;
/// The carrot: this far along the path ahead of the closest path point, metres.
const LOOKAHEAD: f64 = 0.35;
/// The controller's prediction horizon, seconds.
const HORIZON: f64 = 0.75;
/// Extra gap kept between the predicted disc and any scan point, metres.
pub const SAFETY: f64 = 0.03;

/// Beyond the world's bounds, the grid a mapless planner keeps, metres: it knows roughly
/// how far the world reaches, not where its edges are.
const MARGIN: f64 = 1.0;

/// What A* plans on.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Knowledge {
    /// The world's obstacles: a static map, as map_server hands Nav2.
    #[default]
    Map,
    /// Only the lidar's hits so far, unknown space free: no map at all, as a lidar-only
    /// policy drives. Hits are never cleared, so it is for static worlds.
    Scan,
}

/// A* over the free cells of `world`, from `start` to `goal`; `None` when unreachable.
pub struct Planner {
    grid: Grid,
    /// Gap to the nearest obstacle per cell centre (negative: the disc does not fit).
    clearance: Vec<f64>,
    radius: f64,
    /// Cells a lidar hit has marked ([`Knowledge::Scan`]; empty with a map).
    hit: Vec<bool>,
}

impl Planner {
    /// A* on `world`'s map, or on nothing yet ([`Self::mark`] adds what the lidar hits).
    pub fn with(world: &World, knowledge: Knowledge) -> Self {
        match knowledge {
            Knowledge::Map => Self::new(world),
            Knowledge::Scan => Self::unknown(world),
        }
    }

    /// A grid over `world`'s bounds and [`MARGIN`] around them with no obstacle in it.
    pub fn unknown(world: &World) -> Self {
        let b = world.spec.bounds;
        Self::empty(
            sim_stub::world::Region {
                min: [b.min[0] - MARGIN, b.min[1] - MARGIN],
                max: [b.max[0] + MARGIN, b.max[1] + MARGIN],
            },
            world.spec.robot.radius,
        )
    }

    /// A grid `half` metres each way around `centre` with no obstacle in it: for a robot
    /// that does not know its world's bounds either.
    pub fn around(centre: [f64; 2], half: f64, radius: f64) -> Self {
        Self::empty(
            sim_stub::world::Region {
                min: [centre[0] - half, centre[1] - half],
                max: [centre[0] + half, centre[1] + half],
            },
            radius,
        )
    }

    /// A grid over `region` with nothing marked in it yet.
    fn empty(region: sim_stub::world::Region, radius: f64) -> Self {
        let grid = Grid::over(&region);
        Self {
            grid,
            clearance: vec![f64::INFINITY; grid.len()],
            radius,
            hit: vec![false; grid.len()],
        }
    }

    /// Whether the disc fits at `p` (outside the grid: no).
    fn fits(&self, p: [f64; 2]) -> bool {
        self.grid
            .index_of(p)
            .is_some_and(|c| self.clearance[c] > 0.01)
    }

    /// Adds the obstacles `scan` hits, seen from `pose` (the lidar at the robot's centre);
    /// whether any cell was new.
    pub fn mark(&mut self, scan: &pernav_msgs::sensor_msgs::LaserScan, pose: Pose2) -> bool {
        // Cells whose clearance a hit can change: past this the inflation cost is zero.
        let reach = self.radius + INFLATION;
        let span = (reach / self.grid.resolution()).ceil() as i64;
        let mut changed = false;
        for p in crate::env::scan_memory::returns(scan, pose.x, pose.y, pose.yaw) {
            let Some(c) = self.grid.index_of(p) else {
                continue;
            };
            if std::mem::replace(&mut self.hit[c], true) {
                continue;
            }
            changed = true;
            let (i, j) = self.grid.coordinates(c);
            for dj in -span..=span {
                for di in -span..=span {
                    let Some(n) = self.grid.index(i + di, j + dj) else {
                        continue;
                    };
                    let q = self.grid.centre(n);
                    let gap = (q[0] - p[0]).hypot(q[1] - p[1]) - self.radius;
                    if gap < self.clearance[n] {
                        self.clearance[n] = gap;
                    }
                }
            }
        }
        changed
    }

    pub fn new(world: &World) -> Self {
        let b = world.spec.bounds;
        let grid = Grid::over(&b);
        let radius = world.spec.robot.radius;
        let clearance = grid
            .centres()
            .map(|p| {
                let to_bounds = (p[0] - b.min[0])
                    .min(b.max[0] - p[0])
                    .min(p[1] - b.min[1])
                    .min(b.max[1] - p[1]);
                world.distance_to_obstacles(p).min(to_bounds) - radius
            })
            .collect();
        Self {
            grid,
            clearance,
            radius,
            hit: vec![],
        }
    }

    /// Cell centres from start to goal (the goal itself last).
    pub fn plan(&self, start: [f64; 2], goal: [f64; 2]) -> Option<Vec<[f64; 2]>> {
        let grid = &self.grid;
        let (from, to) = (grid.index_of(start)?, grid.index_of(goal)?);
        let free = |c: usize| self.clearance[c] > 0.01;
        // Costs in tenths of millimetres: A* needs an integer (Ord) cost.
        let cost = |c: usize, length: f64| {
            let gap = self.clearance[c];
            let penalty = INFLATION_WEIGHT * ((INFLATION - gap) / INFLATION).clamp(0.0, 1.0);
            (length * (1.0 + penalty) * 1e4) as u64
        };
        let target = grid.coordinates(to);
        let (path, _) = astar(
            &from,
            |&c| {
                grid.moves(c, free)
                    .into_iter()
                    .map(|(n, length)| (n, cost(n, length)))
                    .collect::<Vec<_>>()
            },
            |&c| {
                let (i, j) = grid.coordinates(c);
                let (di, dj) = ((i - target.0) as f64, (j - target.1) as f64);
                (di.hypot(dj) * RESOLUTION * 1e4) as u64
            },
            |&c| c == to,
        )?;
        let mut points: Vec<[f64; 2]> = path.into_iter().map(|c| grid.centre(c)).collect();
        points.push(goal);
        Some(points)
    }
}

/// The dynamic-window follower of a planned path over the learner's action table.
pub struct Follower {
    actions: crate::env::ActionTable,
    /// What the robot drives for each action (its wheels' limits): the arcs it predicts.
    drive: sim_stub::DriveLimits,
    radius: f64,
    path: Vec<[f64; 2]>,
    /// Index of the path point the robot last was closest to (never moves back).
    progress: usize,
}

impl Follower {
    pub fn new(config: &TrainConfig, radius: f64, path: Vec<[f64; 2]>) -> Self {
        Self {
            actions: config.actions.clone(),
            drive: config.drive.clone(),
            radius,
            path,
            progress: 0,
        }
    }

    /// Follows `path` from its start from now on.
    pub fn follow(&mut self, path: Vec<[f64; 2]>) {
        self.path = path;
        self.progress = 0;
    }

    /// The action for the current scan and odometry.
    pub fn act(&mut self, sensed: &Sensed) -> i64 {
        self.act_among(sensed, &[])
    }

    /// As [`Self::act`], each arc also kept clear of every track's position predicted at
    /// constant velocity over [`TRACK_HORIZON`]: the dynamic window of a planner that
    /// predicts movers (the scan still counts where a mover is now).
    pub fn act_among(&mut self, sensed: &Sensed, tracks: &[&Track]) -> i64 {
        let here = pose_of(sensed);
        // The tracks as the odom frame itself sees them (the frame `here` is in).
        let movers = odom_frame(tracks);
        // Closest path point ahead of the last one, then the carrot LOOKAHEAD further on.
        let window = (self.progress + 40).min(self.path.len());
        let distance = |p: &[f64; 2]| (p[0] - here.x).hypot(p[1] - here.y);
        if let Some((k, _)) = self.path[self.progress..window]
            .iter()
            .enumerate()
            .min_by(|a, b| distance(a.1).total_cmp(&distance(b.1)))
        {
            self.progress += k;
        }
        let mut carrot = self.path[self.path.len() - 1];
        let mut along = 0.0;
        for w in self.path[self.progress..].windows(2) {
            along += (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]);
            if along >= LOOKAHEAD {
                carrot = w[1];
                break;
            }
        }
        // Scan points in the odom frame (the scan is in the base frame, centred on the robot).
        let scan = &sensed.scan;
        let points: Vec<[f64; 2]> = scan
            .ranges
            .iter()
            .enumerate()
            .filter(|(_, r)| r.is_finite() && **r < 1.5)
            .map(|(k, &r)| {
                let angle = here.yaw
                    + f64::from(scan.angle_min)
                    + k as f64 * f64::from(scan.angle_increment);
                [
                    here.x + f64::from(r) * angle.cos(),
                    here.y + f64::from(r) * angle.sin(),
                ]
            })
            .collect();
        let actions = &self.actions;
        let mut best = (f64::INFINITY, 0);
        // Among arcs clear of the scan, the one that keeps furthest from the tracks.
        let mut widest = (f64::NEG_INFINITY, -1);
        for (a, command) in actions.driven(&self.drive).enumerate() {
            let (closest, p) = predict_arc(here, command, HORIZON, 6, &points);
            let min_gap = closest - self.radius;
            if min_gap < SAFETY {
                continue;
            }
            let track_gap = gap_to_movers(here, command, &movers, TRACK_HORIZON) - self.radius;
            if track_gap < SAFETY {
                // Clear of the scan, not of a predicted mover: kept as the way out.
                if track_gap > widest.0 {
                    widest = (track_gap, a as i64);
                }
                continue;
            }
            let to_carrot = (carrot[0] - p.x).hypot(carrot[1] - p.y);
            let heading =
                sim_stub::kinematics::wrap_angle((carrot[1] - p.y).atan2(carrot[0] - p.x) - p.yaw);
            let cost = to_carrot + 0.1 * heading.abs() - 0.02 * min_gap.min(0.3);
            if cost < best.0 {
                best = (cost, a as i64);
            }
        }
        if best.0.is_infinite() && widest.1 >= 0 {
            // Every arc clear of the scan meets a predicted mover: the one that meets it least.
            return widest.1;
        }
        if best.0.is_infinite() {
            // Every arc is blocked: turn in place toward the carrot (the slowest, safest move).
            let heading = sim_stub::kinematics::wrap_angle(
                (carrot[1] - here.y).atan2(carrot[0] - here.x) - here.yaw,
            );
            // The slowest forward speed, turning hardest toward the carrot.
            let key = |&(v, w): &(f64, f64)| (-v.abs(), w * heading.signum());
            return actions
                .commands()
                .enumerate()
                .max_by(|(_, a), (_, b)| {
                    key(a)
                        .partial_cmp(&key(b))
                        .unwrap_or(std::cmp::Ordering::Equal)
                })
                .map_or(0, |(a, _)| a as i64);
        }
        best.1
    }
}

/// How far ahead the tracked follower predicts movers, seconds: two DWA horizons, about
/// the time a mover at walking pace needs to cross the robot's path.
const TRACK_HORIZON: f64 = 1.5;

/// Tracks (odom frame) as [`gap_to_movers`] takes them, in that same frame.
fn odom_frame(tracks: &[&Track]) -> Vec<RelativeTrack> {
    tracks
        .iter()
        .map(|t| t.relative_to(Pose2::default()))
        .collect()
}

/// How far a teacher's grid reaches from the episode's start, metres.
const TEACHER_REACH: f64 = 10.0;
/// A teacher replans at least this often while new walls come into sight, control periods.
const TEACHER_REPLAN: u32 = 8;

/// A* + DWA with no map as a teacher in training (`teacher.fraction`): it drives some
/// episodes, and their transitions go into the replay buffer as the policy's own do. It
/// knows only what the lidar has hit since the episode began, as the lidar-only policy
/// could, so what it shows can be learned from that policy's inputs.
pub struct Teacher {
    planner: Planner,
    follower: Follower,
    goal: [f64; 2],
    /// Control periods since the last plan.
    since: u32,
}

impl Teacher {
    /// A teacher for the episode that starts at `sensed` toward `goal`, for a robot of
    /// `radius`.
    pub fn new(config: &TrainConfig, radius: f64, sensed: &Sensed, goal: Point) -> Self {
        let start = pose_of(sensed);
        let mut planner = Planner::around([start.x, start.y], TEACHER_REACH, radius);
        planner.mark(&sensed.scan, start);
        let goal = [goal.x, goal.y];
        let path = planner
            .plan([start.x, start.y], goal)
            .unwrap_or_else(|| vec![goal]);
        Self {
            follower: Follower::new(config, radius, path),
            planner,
            goal,
            since: 0,
        }
    }

    /// The action for the current scan and odometry: replanned when a new wall blocks
    /// the path ahead, or every [`TEACHER_REPLAN`] periods while new walls come into sight.
    pub fn act(&mut self, sensed: &Sensed) -> i64 {
        let here = pose_of(sensed);
        self.since += 1;
        if self.planner.mark(&sensed.scan, here) {
            let ahead = &self.follower.path[self.follower.progress..];
            let blocked = ahead[..ahead.len().saturating_sub(1)]
                .iter()
                .any(|&p| !self.planner.fits(p));
            if blocked || self.since >= TEACHER_REPLAN {
                let path = self
                    .planner
                    .plan([here.x, here.y], self.goal)
                    .unwrap_or_else(|| vec![self.goal]);
                self.follower.follow(path);
                self.since = 0;
            }
        }
        self.follower.act(sensed)
    }
}

/// The robot's pose from odometry.
fn pose_of(sensed: &Sensed) -> Pose2 {
    let pose = &sensed.odom.pose.pose;
    Pose2 {
        x: pose.position.x,
        y: pose.position.y,
        yaw: pose.orientation.yaw(),
    }
}

/// The baseline on `trials` pairs of `seed`, exactly as [`crate::eval::evaluate`] runs the
/// learned policy (trial i is the episode of `trial_seed(seed, i)`). A* plans on the
/// simulator's world of each trial (`world_of`), so a new world each episode (`gen:<family>`)
/// gets a plan of its own. With [`Knowledge::Scan`] each trial starts knowing nothing and
/// replans whenever the scan shows a new obstacle cell.
///
/// # Errors
/// The transport failed.
pub fn evaluate<T: Transport>(
    world_of: impl Fn(&T) -> &World,
    config: &TrainConfig,
    env: &mut T,
    trials: u32,
    seed: u64,
    record_paths: u32,
    knowledge: Knowledge,
) -> Result<(EvalSummary, Vec<Trial>), RolloutError> {
    evaluate_tracked(
        world_of,
        config,
        env,
        trials,
        seed,
        record_paths,
        knowledge,
        false,
    )
}

/// As [`evaluate`]; with `tracked`, `A* + DWA, tracked`: the returns the world's map does
/// not explain are clustered and tracked ([`Tracker`], from the scan alone) and each arc is
/// kept clear of every confirmed track's predicted position.
///
/// # Errors
/// The transport failed.
#[allow(clippy::too_many_arguments)]
pub fn evaluate_tracked<T: Transport>(
    world_of: impl Fn(&T) -> &World,
    config: &TrainConfig,
    env: &mut T,
    trials: u32,
    seed: u64,
    record_paths: u32,
    knowledge: Knowledge,
    tracked: bool,
) -> Result<(EvalSummary, Vec<Trial>), RolloutError> {
    let mut planned_on = world_of(env).spec.name.clone();
    let mut planner = Planner::with(world_of(env), knowledge);
    let judge = StepJudge {
        config: config.reward.clone(),
    };
    let mut ignore =
        |_: crate::replay::Transition| -> Result<(), crate::optim::OptimError> { Ok(()) };
    let route = crate::run::planner::RoutePlanner::new(config).map_err(RolloutError::Map)?;
    let mut all = vec![];
    for index in 0..trials {
        let spec = EpisodeSpec::one_step(
            config,
            &config.actions,
            &judge,
            &route,
            index < record_paths,
        );
        let s = trial_seed(seed, index);
        let mut running = Running::start(env, &spec, index, s, None)?;
        let world = world_of(env);
        if world.spec.name != planned_on || knowledge == Knowledge::Scan {
            planner = Planner::with(world, knowledge);
            planned_on.clone_from(&world.spec.name);
        }
        let radius = world.spec.robot.radius;
        let Point { x: gx, y: gy, .. } = running.goal();
        let route = |planner: &Planner, sensed: &Sensed| {
            let start = sensed.odom.pose.pose.position;
            planner
                .plan([start.x, start.y], [gx, gy])
                .unwrap_or_else(|| vec![[gx, gy]])
        };
        if knowledge == Knowledge::Scan {
            planner.mark(&running.sensed().scan, pose_of(running.sensed()));
        }
        let mut follower = Follower::new(config, radius, route(&planner, running.sensed()));
        let mut tracker = tracked.then(|| Tracker::new(config.tracker.clone()));
        let result = loop {
            if knowledge == Knowledge::Scan
                && planner.mark(&running.sensed().scan, pose_of(running.sensed()))
            {
                follower = Follower::new(config, radius, route(&planner, running.sensed()));
            }
            let action = match &mut tracker {
                None => follower.act(running.sensed()),
                Some(tracker) => {
                    let sensed = running.sensed();
                    let at = pose_of(sensed);
                    tracker.observe(&sensed.scan, at, world_of(env), config.control_period);
                    let tracks: Vec<&Track> = tracker.tracks().collect();
                    follower.act_among(sensed, &tracks)
                }
            };
            if let Some(result) = running.step(env, &spec, action, &mut ignore)? {
                break result;
            }
        };
        all.push(Trial {
            index,
            seed: s,
            result,
        });
    }
    Ok((summarize(&all, seed, &config.world), all))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_star_goes_around_the_wall_and_keeps_off_it() {
        let world = World::load("paper").unwrap();
        let planner = Planner::new(&world);
        // West half to east half: the wall stubs at x = 0 leave the middle open.
        let path = planner.plan([-2.0, 2.5], [2.0, 2.5]).unwrap();
        assert!(
            path.iter()
                .all(|p| world.distance_to_obstacles(*p) > world.spec.robot.radius)
        );
        let crossing = path
            .windows(2)
            .find(|w| w[0][0] < 0.0 && w[1][0] >= 0.0)
            .unwrap();
        assert!(crossing[0][1] < 1.6, "crossed at y = {}", crossing[0][1]);
        // Inside an obstacle: no plan.
        assert!(planner.plan([-1.8, 1.8], [2.0, 2.5]).is_none());
    }

    /// A 360-beam scan from (0, 0) facing east with a wall along x = 1 for |y| < 1: the
    /// beams that meet it return there, the rest nothing (`+inf`), one `-inf` and one NaN.
    fn wall_ahead() -> pernav_msgs::sensor_msgs::LaserScan {
        let increment = std::f64::consts::TAU / 360.0;
        let ranges = (0..360)
            .map(|k| {
                let angle = -std::f64::consts::PI + k as f64 * increment;
                let r = 1.0 / angle.cos();
                match k {
                    0 => f32::NEG_INFINITY,
                    1 => f32::NAN,
                    _ if angle.cos() > 0.0 && (r * angle.sin()).abs() < 1.0 => r as f32,
                    _ => f32::INFINITY,
                }
            })
            .collect();
        pernav_msgs::sensor_msgs::LaserScan {
            angle_min: -std::f32::consts::PI,
            angle_increment: increment as f32,
            range_min: 0.12,
            range_max: 3.5,
            ranges,
            ..Default::default()
        }
    }

    #[test]
    fn with_no_map_a_star_plans_through_the_unknown_and_around_what_the_lidar_hit() {
        let world = World::load("empty").unwrap();
        let mut planner = Planner::unknown(&world);
        let (start, goal) = ([0.0, 0.0], [2.0, 0.0]);
        // Nothing seen yet: the straight line.
        let straight = planner.plan(start, goal).unwrap();
        assert!(straight.iter().all(|p| p[1].abs() < 0.05), "{straight:?}");
        let pose = Pose2 {
            x: 0.0,
            y: 0.0,
            yaw: 0.0,
        };
        assert!(planner.mark(&wall_ahead(), pose));
        // The same scan again adds nothing.
        assert!(!planner.mark(&wall_ahead(), pose));
        let around = planner.plan(start, goal).unwrap();
        let crossing = around
            .windows(2)
            .find(|w| w[0][0] < 1.0 && w[1][0] >= 1.0)
            .unwrap();
        assert!(
            crossing[0][1].abs() > 1.0,
            "crossed the wall at {crossing:?}"
        );
        // Clear of every hit by the robot's radius.
        let radius = world.spec.robot.radius;
        assert!(
            around
                .iter()
                .all(|p| (p[0] - 1.0).abs() > radius || p[1].abs() > 1.0 + radius - 0.05),
            "{around:?}"
        );
    }

    #[test]
    fn the_tracked_window_keeps_off_a_mover_crossing_ahead_that_the_plain_one_drives_into() {
        // Open space, the robot at the origin facing the goal 2 m ahead; a mover 0.56 m to
        // the right of its path at x = 0.55, walking left across it at 0.4 m/s: it crosses
        // in 1.4 s, where the robot at full speed would be.
        let scan = pernav_msgs::sensor_msgs::LaserScan {
            angle_min: -std::f32::consts::PI,
            angle_increment: std::f32::consts::TAU / 360.0,
            range_min: 0.12,
            range_max: 3.5,
            ranges: vec![f32::INFINITY; 360],
            ..Default::default()
        };
        let sensed = Sensed {
            scan,
            odom: Default::default(),
        };
        let config = TrainConfig::profile(crate::config::Profile::Tuned);
        let path = vec![[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]];
        let mut tracker = Tracker::new(crate::env::tracker::TrackerConfig::default());
        for k in 0..10 {
            let t = f64::from(k - 9) * 0.25;
            let seen = [crate::env::tracker::Cluster {
                centre: [0.55, -0.56 + 0.4 * t],
                radius: 0.15,
            }];
            tracker.update(&seen, 0.25);
        }
        let tracks: Vec<&Track> = tracker.tracks().collect();
        assert_eq!(tracks.len(), 1);
        let plain = Follower::new(&config, 0.105, path.clone()).act(&sensed);
        let tracked = Follower::new(&config, 0.105, path).act_among(&sensed, &tracks);
        let commands: Vec<(f64, f64)> = config.actions.driven(&config.drive).collect();
        let here = Pose2 {
            x: 0.0,
            y: 0.0,
            yaw: 0.0,
        };
        let movers = odom_frame(&tracks);
        let gap =
            |a: i64| gap_to_movers(here, commands[a as usize], &movers, TRACK_HORIZON) - 0.105;
        // Full speed ahead meets the mover; the tracked window takes an arc that does not.
        assert!(
            gap(plain) < SAFETY,
            "plain {:?}: {}",
            commands[plain as usize],
            gap(plain)
        );
        assert!(
            gap(tracked) >= SAFETY,
            "tracked {:?}: {}",
            commands[tracked as usize],
            gap(tracked)
        );
    }

    #[test]
    fn with_no_map_the_world_is_never_read() {
        // A wall the scan does not show is not in the plan: A* knows only the hits.
        let world = World::load("paper").unwrap();
        let known = Planner::new(&world).plan([-2.0, 2.5], [2.0, 2.5]).unwrap();
        let unknown = Planner::unknown(&world)
            .plan([-2.0, 2.5], [2.0, 2.5])
            .unwrap();
        assert!(
            unknown.len() < known.len(),
            "{} !< {}",
            unknown.len(),
            known.len()
        );
        assert!(unknown.iter().all(|p| (p[1] - 2.5).abs() < 0.05));
    }
}
