//! The training configuration: one typed struct with a doc line per field, built from a
//! profile (`paper` = Table I as printed, `tuned` = what learns well here) and then
//! overridden by parameter files and `-p`. Printed at start and stored with every run.

use serde::{Deserialize, Serialize};

use sim_stub::world::WorldSource;

use crate::{
    env::{
        ActionTable, ObservationConfig, ProgressMetric, RewardConfig, RouteConfig, RouteSource,
        ShieldConfig,
    },
    replay::PrioritizedConfig,
    rl::agent_config::{AgentConfig, Loss, TargetUpdate},
    transport::{InProc, InProcError},
};

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum ReplayKind {
    Uniform,
    Per,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum TransportKind {
    /// The simulator library linked in: no DDS.
    Inproc,
    /// Over DDS to sim_stub or any ROS 2 simulator or robot.
    Ros2,
    /// Training only: transitions from `learner actor` processes over DDS (Ape-X); the
    /// learner validates in-process.
    Actors,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Profile {
    /// Table I as printed: ε 0.05, γ 0.99, learning rate 0.03, β 0.1, 2500 episodes, buffer 3000.
    Paper,
    /// Settings that learn reliably here (docs/src/learner.md).
    Tuned,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrainConfig {
    /// World: shipped name or YAML path (in-process transport).
    pub world: String,
    pub transport: TransportKind,
    /// Seed of weights, exploration, replay sampling and episodes.
    pub seed: u64,
    /// Training budget in episodes (0: no episode limit) …
    pub episodes: u32,
    /// … and in environment steps (0: no step limit); training stops at whichever comes first.
    pub steps: u64,
    /// In-process environments stepped together (one batched forward pass picks all their
    /// actions; they feed one replay buffer). The ROS 2 transport drives one robot.
    pub envs: u32,
    pub replay: ReplayKind,
    /// Replay capacity, transitions.
    pub buffer_size: usize,
    pub per: PrioritizedConfig,
    pub batch_size: usize,
    /// Environment steps before the first gradient step.
    pub learning_starts: u64,
    /// Gradient steps per environment step (the replay ratio; 0.5 = one every second step).
    pub replay_ratio: f64,
    /// ε at the start …
    pub epsilon_start: f64,
    /// … decaying linearly to this …
    pub epsilon_end: f64,
    /// … over this many environment steps (0: constant `epsilon_end`).
    pub epsilon_decay_steps: u64,
    pub agent: AgentConfig,
    pub reward: RewardConfig,
    pub observation: ObservationConfig,
    pub actions: ActionTable,
    /// The safety shield under the policy (`tuned`: on; `paper`: off).
    #[serde(default)]
    pub shield: ShieldConfig,
    /// The lidar-only mover tracker (`shield.movers`, `observation.tracks`, `A* + DWA,
    /// tracked`, `drive --track-movers`).
    #[serde(default)]
    pub tracker: crate::env::tracker::TrackerConfig,
    /// Where the route of the waypoint and geodesic progress comes from: the world file,
    /// `/map` or `/plan`.
    #[serde(default)]
    pub route: RouteConfig,
    /// The in-process simulator's sensor and actuation imperfections (all off by default;
    /// over ROS 2 they are sim_stub's parameters of the same names).
    #[serde(default)]
    pub imperfect: sim_stub::imperfect::Imperfections,
    /// The robot's drive as the learner predicts it (the shield's arcs, the classical
    /// planner's): speed, acceleration and wheel limits, and how the wheels reduce a turn
    /// they cannot drive. Defaults: a TurtleBot3 burger's, as sim_stub's robot.
    #[serde(default)]
    pub drive: sim_stub::DriveLimits,
    /// In-process: the simulated lidar's mount `[x, y, z, yaw]` in the base frame (unset:
    /// the world's). Over ROS 2 the learner reads it from TF (base frame → scan frame).
    #[serde(default)]
    pub lidar_mount: Option<[f64; 4]>,
    /// The scan's median over neighbouring beams, in the lidar's own frame (its beams as
    /// measured), before the scan is placed in the base frame and anything reads it.
    #[serde(default)]
    pub scan_filter: crate::env::ScanFilter,
    /// ROS 2's `use_sim_time`: over ROS 2 in realtime, and in `drive`, a control period is
    /// one period of `/clock` time, so a simulator at any real-time factor gets decisions
    /// at the trained rate of its own time.
    #[serde(default)]
    pub use_sim_time: bool,
    /// Sim time per action, seconds.
    pub control_period: f64,
    /// Physics rate of the in-process simulator, Hz.
    pub physics_rate: f64,
    /// Write a checkpoint every this many episodes (0: only at the end).
    pub checkpoint_every: u32,
    /// Include the replay buffer in checkpoints (exact resume needs it).
    pub checkpoint_replay: bool,
    /// Greedy validation every this many episodes (0: never); the best policy so far is
    /// kept as `best/` beside `checkpoint/`.
    pub eval_every: u32,
    /// Validation trials (their start/goal pairs come from a stream of their own, apart
    /// from training and from `learner eval`).
    pub eval_trials: u32,
    /// libtorch intra-op threads.
    pub threads: i32,
    /// The ROS 2 transport's names and timeouts.
    pub ros2: crate::transport::ros2::Ros2Config,
    /// Ape-X: topics, batch size, weights rate, actors' ε.
    #[serde(default)]
    pub apex: crate::transport::apex::ApexConfig,
    /// A classical teacher that drives some training episodes (off by default).
    #[serde(default)]
    pub teacher: TeacherConfig,
}

/// A* + DWA with no map driving a share of the training episodes
/// ([`crate::baseline::Teacher`]): demonstrations in the replay buffer, as in DQfD
/// (Hester et al. 2018), of a search that uses only what the lidar has shown.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TeacherConfig {
    /// Share of episodes it drives (0: none).
    pub fraction: f64,
    /// It drives only while training is short of this share of its budget.
    pub until: f64,
}

impl Default for TeacherConfig {
    fn default() -> Self {
        Self {
            fraction: 0.0,
            until: 0.5,
        }
    }
}

impl TeacherConfig {
    /// Whether episode `index` is the teacher's, `progress` (0–1) into the budget: a
    /// fixed draw per index, so a resumed run hands the same episodes over.
    pub fn drives(&self, index: u32, progress: f64) -> bool {
        if self.fraction <= 0.0 || progress >= self.until {
            return false;
        }
        let mut z = u64::from(index).wrapping_add(0x9e37_79b9_7f4a_7c15);
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^= z >> 31;
        ((z >> 11) as f64 / (1u64 << 53) as f64) < self.fraction
    }
}

/// What a trained policy sees and does: fixed by its checkpoint.
pub const POLICY_FIELDS: [&str; 8] = [
    "observation",
    "actions",
    "control_period",
    "agent.dueling",
    "agent.algorithm",
    "agent.recurrent",
    "agent.recurrent_hidden",
    "agent.hidden",
];

fn lookup<'a>(value: &'a serde_yaml_ng::Value, path: &[&str]) -> Option<&'a serde_yaml_ng::Value> {
    path.iter().try_fold(value, |v, key| v.get(*key))
}

/// The dotted path of the first leaf where `a` and `b` differ, with both values.
fn first_difference<'a>(
    a: Option<&'a serde_yaml_ng::Value>,
    b: Option<&'a serde_yaml_ng::Value>,
    at: &str,
) -> Option<(
    String,
    Option<&'a serde_yaml_ng::Value>,
    Option<&'a serde_yaml_ng::Value>,
)> {
    use serde_yaml_ng::Value;
    match (a, b) {
        (Some(Value::Mapping(x)), Some(Value::Mapping(y))) => x
            .iter()
            .map(|(k, v)| (k, Some(v), y.get(k)))
            .chain(
                y.iter()
                    .filter(|(k, _)| !x.contains_key(*k))
                    .map(|(k, v)| (k, None, Some(v))),
            )
            .find_map(|(k, va, vb)| {
                let key = k.as_str().map_or_else(|| format!("{k:?}"), str::to_owned);
                first_difference(va, vb, &format!("{at}.{key}"))
            }),
        _ if a == b => None,
        _ => Some((at.to_owned(), a, b)),
    }
}

fn show(v: Option<&serde_yaml_ng::Value>) -> String {
    v.and_then(|v| serde_yaml_ng::to_string(v).ok())
        .map_or_else(|| "nothing".into(), |s| s.trim().replace('\n', ", "))
}

impl TrainConfig {
    pub fn profile(profile: Profile) -> Self {
        let tuned = Self {
            world: "paper".into(),
            transport: TransportKind::Inproc,
            seed: 0,
            // The budget is in environment steps; 16 simulators share it.
            episodes: 0,
            steps: 100_000,
            envs: 16,
            replay: ReplayKind::Per,
            buffer_size: 100_000,
            per: PrioritizedConfig {
                alpha: 0.6,
                beta_start: 0.4,
                epsilon: 1e-3,
            },
            batch_size: 64,
            learning_starts: 500,
            // One gradient step per 4 environment steps: 16 samples per transition.
            replay_ratio: 0.25,
            epsilon_start: 1.0,
            epsilon_end: 0.05,
            epsilon_decay_steps: 50_000,
            // γ 0.99 with 0.25 s steps: a 25 s horizon, the length of a trip round the room;
            // 3-step returns carry the goal back three times as fast.
            agent: AgentConfig {
                gamma: 0.99,
                n_step: 3,
                target_update_every: 250,
                learning_rate_end: 5e-5,
                ..AgentConfig::default()
            },
            // ±30: a crash must outweigh the progress reward it took to get there (up to
            // 20 per metre of path); collision 2.5 cm from the robot's edge, so 0.45 m
            // doorways leave room to steer; a proximity warning inside 0.35 m.
            reward: RewardConfig {
                goal: 30.0,
                collision: -30.0,
                collision_distance: 0.13,
                max_steps: 300,
                progress_metric: ProgressMetric::Geodesic,
                proximity: -2.0,
                proximity_distance: 0.35,
                // The route through the wide doorway, not a slot the collision rule forbids.
                path_inflation: 0.35,
                path_inflation_weight: 6.0,
                ..RewardConfig::default()
            },
            // Sector ranges over 1 m rather than 3.5 m: resolution where collisions happen;
            // the robot's speed (acceleration limits) and the path's next waypoint.
            observation: ObservationConfig {
                range_scale: 1.0,
                velocity: true,
                waypoint: true,
                ..ObservationConfig::default()
            },
            // Forward speeds only: standing still repeats the observation, so a greedy
            // policy that once prefers it stands until the timeout (the failure reports).
            actions: ActionTable {
                linear: vec![0.055, 0.11, 0.165, 0.22],
                ..ActionTable::default()
            },
            // The scan-based shield under the policy, in training as in evaluation.
            shield: ShieldConfig {
                greedy: true,
                training: true,
                ..ShieldConfig::default()
            },
            tracker: Default::default(),
            route: RouteConfig::default(),
            imperfect: Default::default(),
            drive: Default::default(),
            lidar_mount: None,
            scan_filter: Default::default(),
            use_sim_time: false,
            control_period: 0.25,
            physics_rate: 50.0,
            checkpoint_every: 100,
            checkpoint_replay: false,
            eval_every: 100,
            eval_trials: 50,
            threads: 2,
            ros2: Default::default(),
            apex: Default::default(),
            teacher: TeacherConfig::default(),
        };
        match profile {
            Profile::Tuned => tuned,
            // Everything Table I prints and the paper's 17-value state, one robot, a gradient
            // step per environment step; reward and termination as in `tuned`.
            Profile::Paper => Self {
                episodes: 2500,
                steps: 0,
                envs: 1,
                observation: ObservationConfig {
                    range_scale: 1.0,
                    ..ObservationConfig::default()
                },
                buffer_size: 3000,
                per: PrioritizedConfig {
                    beta_start: 0.1,
                    ..tuned.per
                },
                epsilon_start: 0.05,
                epsilon_end: 0.05,
                epsilon_decay_steps: 0,
                agent: AgentConfig {
                    gamma: 0.99,
                    learning_rate: 0.03,
                    loss: Loss::Mse,
                    n_step: 1,
                    learning_rate_end: 0.0,
                    ..tuned.agent.clone()
                },
                learning_starts: 64,
                replay_ratio: 1.0,
                // The paper's 25 actions, nothing under the policy.
                actions: ActionTable::default(),
                shield: ShieldConfig::default(),
                tracker: Default::default(),
                ..tuned
            },
        }
    }

    /// The profile's settings overridden by `params` (files, `-p`), then validated.
    ///
    /// # Errors
    /// Unknown or mistyped parameters, or values [`TrainConfig::validate`] refuses, naming the field.
    pub fn from_params(profile: Profile, params: &pernav_node::Parameters) -> Result<Self, String> {
        let base = serde_yaml_ng::to_value(Self::profile(profile)).map_err(|e| e.to_string())?;
        let config: Self = params.over(base).deserialize().map_err(|e| e.to_string())?;
        config.validate()?;
        Ok(config)
    }

    /// This (a checkpoint's) configuration with the user's parameters laid over it, for
    /// `eval` and `drive`: the transport, ROS 2 names, modes and resets, the world, threads
    /// and the episode rules are the user's to set (to evaluate against Gazebo or a robot);
    /// what the policy sees and does stays the checkpoint's, and a different value for it is
    /// refused naming the field.
    ///
    /// # Errors
    /// An unknown or invalid parameter, or one of [`POLICY_FIELDS`] changed.
    pub fn for_evaluation(&self, params: &pernav_node::Parameters) -> Result<Self, String> {
        let base = serde_yaml_ng::to_value(self).map_err(|e| e.to_string())?;
        let config: Self = params
            .over(base.clone())
            .deserialize()
            .map_err(|e| e.to_string())?;
        let given = serde_yaml_ng::to_value(&config).map_err(|e| e.to_string())?;
        for field in POLICY_FIELDS {
            let path: Vec<&str> = field.split('.').collect();
            if let Some((at, trained, asked)) =
                first_difference(lookup(&base, &path), lookup(&given, &path), field)
            {
                return Err(format!(
                    "parameter `{at}`: the checkpoint's policy was trained with {}; it cannot be \
                     evaluated with {} (train a new one instead)",
                    show(trained),
                    show(asked)
                ));
            }
        }
        config.validate()?;
        Ok(config)
    }

    /// The ROS 2 transport's settings, with the run's `use_sim_time`.
    pub fn ros2_config(&self) -> crate::transport::ros2::Ros2Config {
        crate::transport::ros2::Ros2Config {
            use_sim_time: self.use_sim_time,
            scan_filter: self.scan_filter.clone(),
            ..self.ros2.clone()
        }
    }

    /// The shield's mask for each robot, if the shield masks this kind of stepping
    /// (`training`: the learner's and actors' steps; else greedy ones).
    pub fn shield_masks<'a>(
        &self,
        training: bool,
        around: impl IntoIterator<Item = crate::env::shield::Surroundings<'a>>,
    ) -> Option<Vec<Vec<bool>>> {
        self.shield.active(training).then(|| {
            around
                .into_iter()
                .map(|s| {
                    (self.shield).safe(
                        &self.actions,
                        &self.drive,
                        s.scan,
                        self.reward.collision_distance,
                        (s.last, self.control_period),
                        s.tracks,
                    )
                })
                .collect()
        })
    }

    /// The world file's static map, for the tracker where `envs` run no simulator of their
    /// own (`None`: nothing tracks movers, every environment is in-process and its
    /// simulator's world serves, or the world is not a loadable file). Read only where it is
    /// needed: in-process, validation starts an evaluation every few episodes.
    pub fn movers_map<T: crate::transport::Transport>(
        &self,
        envs: &[T],
    ) -> Option<sim_stub::World> {
        if !self.tracks_movers() || envs.iter().all(|e| e.simulator().is_some()) {
            return None;
        }
        sim_stub::World::load(&self.world).ok()
    }

    /// Whether episodes track movers on their scans: for the shield (`shield.movers`) or the
    /// observation (`observation.tracks`).
    pub fn tracks_movers(&self) -> bool {
        self.shield.movers || self.observation.tracks > 0
    }

    /// The in-process simulator of the configured world, physics rate and control period.
    ///
    /// # Errors
    /// An unreadable or invalid world file, or a world with no valid episode.
    pub fn inproc(&self) -> Result<InProc, InProcError> {
        let world = WorldSource::load(&self.world).map_err(|source| InProcError::World {
            world: self.world.clone(),
            source,
        })?;
        let mut env = InProc::from_source(world, self.physics_rate, self.control_period).map_err(
            |source| InProcError::Episode {
                world: self.world.clone(),
                source,
            },
        )?;
        if !self.imperfect.is_perfect() {
            env.set_imperfections(self.imperfect.clone());
        }
        if let Some(mount) = self.lidar_mount {
            env.set_lidar_mount(mount);
        }
        env.set_scan_filter(self.scan_filter.clone());
        let simulated = &env.simulator().world().spec.robot.limits;
        if *simulated != self.drive {
            tracing::warn!(
                world = %self.world,
                "the world's robot drives with other limits than the learner predicts \
                 (parameter `drive`): {simulated:?} against {:?}",
                self.drive
            );
        }
        Ok(env)
    }

    /// `envs` in-process simulators (vectorised training).
    ///
    /// # Errors
    /// As [`TrainConfig::inproc`].
    pub fn inproc_envs(&self) -> Result<Vec<InProc>, InProcError> {
        (0..self.envs.max(1)).map(|_| self.inproc()).collect()
    }

    /// Whether the observation or the reward needs a route.
    pub fn needs_route(&self) -> bool {
        self.observation.waypoint
            || self.reward.progress_metric == crate::env::ProgressMetric::Geodesic
    }

    /// The world's free space when geodesic progress or the waypoint feature needs it and
    /// the route is planned on the world file (`route.source: world`).
    ///
    /// # Errors
    /// The world file cannot be read.
    pub fn free_space(&self) -> Result<Option<crate::env::FreeSpace>, String> {
        if !self.needs_route() || self.route.source != RouteSource::World {
            return Ok(None);
        }
        let world = sim_stub::World::load(&self.world).map_err(|e| {
            format!(
                "world {:?} (geodesic progress and the waypoint feature need its map): {e}",
                self.world
            )
        })?;
        Ok(Some(crate::env::FreeSpace::new(
            &world,
            self.path_clearance(),
        )))
    }

    /// The left-right mirror greedy choices average over, when `agent.mirror` asks for it.
    ///
    /// # Errors
    /// The observation or action table has no mirror (as [`TrainConfig::validate`] says).
    pub fn symmetry(&self) -> Result<Option<crate::rl::Symmetry>, String> {
        if !self.agent.mirror {
            return Ok(None);
        }
        crate::env::mirror::mirror(&self.observation, &self.actions)
            .map(Some)
            .map_err(|e| format!("parameter `agent.mirror`: {e}"))
    }

    /// The agent acts as this configuration says: on the mirror's average when asked.
    ///
    /// # Errors
    /// As [`TrainConfig::symmetry`], or a mirror the agent's network cannot take.
    #[cfg(feature = "torch")]
    pub fn set_acting(&self, agent: &mut crate::Agent) -> Result<(), String> {
        agent
            .set_symmetry(self.symmetry()?)
            .map_err(|e| format!("parameter `agent.mirror`: {e}"))?;
        agent.config.mirror = self.agent.mirror;
        Ok(())
    }

    /// How the route of geodesic progress and the waypoint keeps clear of obstacles.
    pub fn path_clearance(&self) -> crate::env::PathClearance {
        crate::env::PathClearance {
            blocked: self.reward.collision_distance,
            inflation: self.reward.path_inflation,
            weight: self.reward.path_inflation_weight,
        }
    }

    /// ε after `steps` environment steps.
    pub fn epsilon(&self, steps: u64) -> f64 {
        if self.epsilon_decay_steps == 0 {
            return self.epsilon_end;
        }
        let f = (steps as f64 / self.epsilon_decay_steps as f64).min(1.0);
        self.epsilon_start + f * (self.epsilon_end - self.epsilon_start)
    }

    /// # Errors
    /// The first unusable field, named.
    pub fn validate(&self) -> Result<(), String> {
        let check = |ok: bool, field: &str, why: &str| {
            if ok {
                Ok(())
            } else {
                Err(format!("parameter `{field}`: {why}"))
            }
        };
        self.imperfect
            .validate()
            .map_err(|(field, why)| format!("parameter `imperfect.{field}`: {why}"))?;
        self.drive
            .validate()
            .map_err(|(field, why)| format!("parameter `drive.{field}`: {why}"))?;
        if let Some(mount) = &self.lidar_mount {
            sim_stub::world::spec::validate_mount(mount)
                .map_err(|why| format!("parameter `lidar_mount`: {why}"))?;
        }
        self.scan_filter
            .validate()
            .map_err(|(field, why)| format!("parameter `scan_filter.{field}`: {why}"))?;
        check(
            self.episodes > 0 || self.steps > 0,
            "episodes",
            "and `steps` cannot both be 0 (no budget)",
        )?;
        check(
            (1..=1024).contains(&self.envs),
            "envs",
            "must be in 1..=1024",
        )?;
        check(
            (1..=256).contains(&self.ros2.robots),
            "ros2.robots",
            "must be in 1..=256",
        )?;
        check(
            self.ros2.first_robot.is_none_or(|f| f < 65_536),
            "ros2.first_robot",
            "must be below 65536",
        )?;
        let teacher = &self.teacher;
        check(
            (0.0..=1.0).contains(&teacher.fraction),
            "teacher.fraction",
            "must be in 0..=1",
        )?;
        check(
            (0.0..=1.0).contains(&teacher.until),
            "teacher.until",
            "must be in 0..=1",
        )?;
        let a = &self.apex;
        check(
            (1..=4096).contains(&a.batch),
            "apex.batch",
            "must be in 1..=4096",
        )?;
        check(
            a.weights_every >= 1,
            "apex.weights_every",
            "must be at least 1",
        )?;
        // Below twice the publication interval an actor could wait for a backlog figure
        // the learner never publishes (it publishes every `weights_every` updates).
        check(
            a.max_backlog == 0 || a.max_backlog >= 2 * a.weights_every,
            "apex.max_backlog",
            "must be 0 (never pause) or at least twice apex.weights_every",
        )?;
        let r = &self.route;
        // A new world each episode has no one file to plan on.
        check(
            !(WorldSource::is_per_episode(&self.world)
                && self.needs_route()
                && r.source == RouteSource::World),
            "route.source",
            "`world` plans on one world file, but `world` draws a new world each episode: use \
             `map` (the map of each episode's world)",
        )?;
        check(
            r.plan_goal_tolerance.is_finite() && r.plan_goal_tolerance > 0.0,
            "route.plan_goal_tolerance",
            "must be finite and positive",
        )?;
        check(
            r.wait_warn_every.is_finite() && (0.01..=3600.0).contains(&r.wait_warn_every),
            "route.wait_warn_every",
            "must be in 0.01..=3600 seconds",
        )?;
        check(
            (1..=1024).contains(&a.actors),
            "apex.actors",
            "must be in 1..=1024",
        )?;
        check(
            a.epsilon_base > 0.0 && a.epsilon_base <= 1.0,
            "apex.epsilon_base",
            "must be in (0, 1]",
        )?;
        check(
            a.epsilon_alpha.is_finite() && a.epsilon_alpha >= 0.0,
            "apex.epsilon_alpha",
            "must be finite and not negative",
        )?;
        for (field, topic) in [
            ("apex.transitions_topic", &a.transitions_topic),
            ("apex.weights_topic", &a.weights_topic),
        ] {
            check(
                pernav_node::NameResolver::new("/", "learner", &[])
                    .and_then(|r| r.resolve(topic))
                    .is_ok(),
                field,
                "must be a valid ROS 2 topic name",
            )?;
        }
        check(
            self.buffer_size >= self.batch_size && self.buffer_size <= 50_000_000,
            "buffer_size",
            "must be at least batch_size and at most 5e7",
        )?;
        check(
            self.batch_size > 0 && self.batch_size <= 65_536,
            "batch_size",
            "must be in 1..=65536",
        )?;
        check(
            self.replay_ratio.is_finite() && self.replay_ratio > 0.0 && self.replay_ratio <= 64.0,
            "replay_ratio",
            "must be in (0, 64] gradient steps per environment step",
        )?;
        check(
            (1..=100).contains(&self.agent.n_step),
            "agent.n_step",
            "must be in 1..=100",
        )?;
        check(
            self.agent.learning_rate_end >= 0.0 && self.agent.learning_rate_end.is_finite(),
            "agent.learning_rate_end",
            "must be zero (constant) or positive",
        )?;
        check(
            self.agent.learning_rate_end == 0.0
                || self.agent.learning_rate_end == self.agent.learning_rate
                || self.agent.optimizer != crate::rl::agent_config::Optimizer::Rmsprop,
            "agent.learning_rate_end",
            "a schedule needs Adam or SGD (libtorch's RMSprop fixes its rate)",
        )?;
        for (name, v) in [
            ("epsilon_start", self.epsilon_start),
            ("epsilon_end", self.epsilon_end),
        ] {
            check((0.0..=1.0).contains(&v), name, "must be in [0, 1]")?;
        }
        check(
            (0.0..=1.0).contains(&self.agent.gamma),
            "agent.gamma",
            "must be in [0, 1]",
        )?;
        check(
            self.agent.learning_rate.is_finite() && self.agent.learning_rate > 0.0,
            "agent.learning_rate",
            "must be positive",
        )?;
        check(
            self.agent.grad_clip_norm.is_finite() && self.agent.grad_clip_norm >= 0.0,
            "agent.grad_clip_norm",
            "must be zero or positive",
        )?;
        check(
            (1..=4096).contains(&self.agent.hidden),
            "agent.hidden",
            "must be in 1..=4096",
        )?;
        if self.agent.recurrent {
            check(
                (1..=4096).contains(&self.agent.recurrent_hidden),
                "agent.recurrent_hidden",
                "must be in 1..=4096",
            )?;
            check(
                (1..=1000).contains(&self.agent.unroll),
                "agent.unroll",
                "must be in 1..=1000 steps",
            )?;
            check(
                self.agent.burn_in <= 1000,
                "agent.burn_in",
                "must be at most 1000 steps",
            )?;
            check(
                (0.0..=1.0).contains(&self.agent.priority_eta),
                "agent.priority_eta",
                "must be in [0, 1]",
            )?;
            check(
                !self.checkpoint_replay,
                "checkpoint_replay",
                "a recurrent agent's sequence replay is not saved in checkpoints (set it false)",
            )?;
        }
        check(
            (0.0..=100.0).contains(&self.agent.margin_loss),
            "agent.margin_loss",
            "must be in [0, 100]",
        )?;
        check(
            self.agent.margin.is_finite() && self.agent.margin > 0.0 && self.agent.margin <= 100.0,
            "agent.margin",
            "must be in (0, 100]",
        )?;
        check(
            self.agent.margin_loss == 0.0 || !self.agent.recurrent,
            "agent.margin_loss",
            "applies to a feed-forward agent's transitions (a recurrent one trains on sequences)",
        )?;
        if self.agent.target_update == TargetUpdate::Polyak {
            check(
                self.agent.tau > 0.0 && self.agent.tau <= 1.0,
                "agent.tau",
                "must be in (0, 1]",
            )?;
        } else {
            check(
                self.agent.target_update_every > 0,
                "agent.target_update_every",
                "must be positive",
            )?;
        }
        check(
            self.per.alpha >= 0.0 && self.per.alpha.is_finite(),
            "per.alpha",
            "must be zero or positive",
        )?;
        check(
            (0.0..=1.0).contains(&self.per.beta_start),
            "per.beta_start",
            "must be in [0, 1]",
        )?;
        check(
            self.per.epsilon > 0.0 && self.per.epsilon.is_finite(),
            "per.epsilon",
            "must be positive",
        )?;
        check(
            self.control_period.is_finite()
                && self.control_period > 0.0
                && self.control_period <= 10.0,
            "control_period",
            "must be in (0, 10] s",
        )?;
        check(
            self.physics_rate.is_finite()
                && self.physics_rate > 0.0
                && self.physics_rate <= 10_000.0,
            "physics_rate",
            "must be in (0, 10000] Hz",
        )?;
        check(
            self.reward.path_inflation.is_finite()
                && (0.0..=5.0).contains(&self.reward.path_inflation),
            "reward.path_inflation",
            "must be in [0, 5] metres",
        )?;
        check(
            self.reward.path_inflation_weight.is_finite()
                && (0.0..=100.0).contains(&self.reward.path_inflation_weight),
            "reward.path_inflation_weight",
            "must be in [0, 100]",
        )?;
        check(
            self.reward.revisit.is_finite() && (-100.0..=0.0).contains(&self.reward.revisit),
            "reward.revisit",
            "must be in [-100, 0] (a cost per step on the robot's own trail)",
        )?;
        check(
            self.reward.turn.is_finite() && (-100.0..=0.0).contains(&self.reward.turn),
            "reward.turn",
            "must be in [-100, 0] (a cost per step on the squared yaw rate)",
        )?;
        check(
            self.reward.max_steps > 0,
            "reward.max_steps",
            "must be positive",
        )?;
        self.observation.validate()?;
        for (asked, name) in [
            (self.agent.mirror, "agent.mirror"),
            (self.agent.mirror_replay, "agent.mirror_replay"),
        ] {
            if asked {
                check(
                    !self.agent.recurrent,
                    name,
                    "a recurrent network's state has no mirrored twin (set agent.recurrent false)",
                )?;
                crate::env::mirror::mirror(&self.observation, &self.actions)
                    .map_err(|e| format!("parameter `{name}`: {e}"))?;
            }
        }
        self.shield.validate()?;
        self.tracker.validate()?;
        let r = &self.ros2;
        for (name, v) in [
            ("ros2.step_timeout", r.step_timeout),
            ("ros2.wait_warn_every", r.wait_warn_every),
        ] {
            check(
                v.is_finite() && v > 0.0 && v <= 3600.0,
                name,
                "must be in (0, 3600] seconds",
            )?;
        }
        for (name, v) in [
            ("ros2.max_skew", r.max_skew),
            ("ros2.reset_settle", r.reset_settle),
            ("ros2.tf_wait", r.tf_wait),
        ] {
            check(
                v.is_finite() && (0.0..=60.0).contains(&v),
                name,
                "must be in [0, 60] seconds",
            )?;
        }
        check(
            r.goals.iter().flatten().all(|v| v.is_finite()),
            "ros2.goals",
            "must be finite [x, y] pairs",
        )?;
        check(
            self.threads > 0 && self.threads <= 256,
            "threads",
            "must be in 1..=256",
        )?;
        self.actions.validate()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_profile_is_table_one_as_printed() {
        let p = TrainConfig::profile(Profile::Paper);
        assert_eq!((p.epsilon(0), p.epsilon(10_000)), (0.05, 0.05));
        assert_eq!(p.agent.gamma, 0.99);
        assert_eq!(p.agent.learning_rate, 0.03);
        assert_eq!(p.per.beta_start, 0.1);
        assert_eq!(p.episodes, 2500);
        assert_eq!(p.buffer_size, 3000);
        // The paper's state: 15 sectors, goal distance and heading.
        assert_eq!(p.observation.dim(), 17);
        p.validate().unwrap();
        TrainConfig::profile(Profile::Tuned).validate().unwrap();
    }

    #[test]
    fn evaluation_takes_the_users_transport_but_not_a_different_policy() {
        let trained = TrainConfig::profile(Profile::Tuned);
        let mut params = pernav_node::Parameters::new();
        for (name, value) in [
            ("ros2.mode", "realtime"),
            ("ros2.reset", "std_srvs"),
            ("ros2.reset_service", "/reset_world"),
            ("ros2.goals", "[[1.2, 0.6]]"),
            // The same value the policy was trained with is no change.
            ("control_period", "0.25"),
        ] {
            params.set_override(name, value).unwrap();
        }
        let c = trained.for_evaluation(&params).unwrap();
        assert_eq!(c.ros2.mode, crate::transport::ros2::StepMode::Realtime);
        assert_eq!(c.ros2.goals, vec![[1.2, 0.6]]);
        assert_eq!(c.ros2.reset_service, "/reset_world");
        assert_eq!(c.observation, trained.observation);
        for (name, value, field) in [
            ("observation.range_scale", "3.5", "observation.range_scale"),
            ("control_period", "0.5", "control_period"),
            ("actions.linear", "[0.1, 0.2]", "actions.linear"),
            ("agent.dueling", "true", "agent.dueling"),
        ] {
            let mut params = pernav_node::Parameters::new();
            params.set_override(name, value).unwrap();
            let e = trained.for_evaluation(&params).unwrap_err();
            assert!(e.contains(&format!("`{field}`")), "{name}: {e}");
        }
        let mut params = pernav_node::Parameters::new();
        params.set_override("ros2.bogus", "1").unwrap();
        assert!(
            trained
                .for_evaluation(&params)
                .unwrap_err()
                .contains("ros2.bogus")
        );
    }

    #[test]
    fn imperfections_reach_the_in_process_simulator_and_bad_ones_are_named() {
        let mut params = pernav_node::Parameters::new();
        params
            .set_override("imperfect.lidar_dropout", "0.5")
            .unwrap();
        params
            .set_override("imperfect.command_latency", "2")
            .unwrap();
        let c = TrainConfig::from_params(Profile::Tuned, &params).unwrap();
        let mut env = c.inproc().unwrap();
        assert_eq!(env.simulator().imperfections().command_latency, 2);
        let (sensed, _) = crate::transport::Transport::reset(&mut env, 7).unwrap();
        let dropped = sensed.scan.ranges.iter().filter(|r| r.is_nan()).count();
        assert!(
            (120..240).contains(&dropped),
            "{dropped} of 360 beams dropped"
        );
        // Evaluation may set them too: they are the robot's, not the policy's.
        let e = c.for_evaluation(&params).unwrap();
        assert_eq!(e.imperfect, c.imperfect);
        let mut params = pernav_node::Parameters::new();
        params.set_override("imperfect.odom_drift", "-1").unwrap();
        let e = TrainConfig::from_params(Profile::Tuned, &params).unwrap_err();
        assert!(e.contains("imperfect.odom_drift"), "{e}");
    }

    #[test]
    fn a_range_encoding_is_a_parameter_and_an_unknown_one_is_named() {
        let mut params = pernav_node::Parameters::new();
        params
            .set_override("observation.range_encoding", "minmax")
            .unwrap();
        let c = TrainConfig::from_params(Profile::Tuned, &params).unwrap();
        assert_eq!(
            c.observation.range_encoding,
            crate::env::observation::RangeEncoding::MinMax
        );
        // Two features a sector: one more a sector than the profile's own.
        let linear = TrainConfig::profile(Profile::Tuned).observation;
        assert_eq!(
            c.observation.frame_dim(),
            linear.frame_dim() + linear.sectors
        );
        let mut params = pernav_node::Parameters::new();
        params
            .set_override("observation.range_encoding", "maxmin")
            .unwrap();
        let e = TrainConfig::from_params(Profile::Tuned, &params).unwrap_err();
        assert!(e.contains("range_encoding"), "{e}");
    }

    #[test]
    fn bad_ros2_settings_are_refused_by_name() {
        let mut c = TrainConfig::profile(Profile::Tuned);
        c.ros2.max_skew = -1.0;
        assert!(c.validate().unwrap_err().contains("ros2.max_skew"));
        c.ros2.max_skew = 0.1;
        c.ros2.goals = vec![[1.0, f64::NAN]];
        assert!(c.validate().unwrap_err().contains("ros2.goals"));
        c.ros2.goals = vec![[1.0, 2.0]];
        c.ros2.step_timeout = 0.0;
        assert!(c.validate().unwrap_err().contains("ros2.step_timeout"));
        c.ros2.step_timeout = 1.0;
        c.ros2.robots = 0;
        assert!(c.validate().unwrap_err().contains("ros2.robots"));
        c.ros2.robots = 1;
        c.apex.batch = 0;
        assert!(c.validate().unwrap_err().contains("apex.batch"));
        c.apex.batch = 64;
        c.apex.weights_topic = "2bad//name".into();
        assert!(c.validate().unwrap_err().contains("apex.weights_topic"));
        c.apex.weights_topic = "pernav/weights".into();
        c.apex.max_backlog = c.apex.weights_every;
        assert!(c.validate().unwrap_err().contains("apex.max_backlog"));
        c.apex.max_backlog = 0;
        c.validate().unwrap();
    }

    #[test]
    fn a_mirror_is_refused_by_name_where_there_is_none() {
        let mut c = TrainConfig::profile(Profile::Tuned);
        c.agent.mirror = true;
        c.validate().unwrap();
        assert!(c.symmetry().unwrap().is_some());
        c.observation.pose = true;
        let e = c.validate().unwrap_err();
        assert!(
            e.contains("agent.mirror") && e.contains("observation.pose"),
            "{e}"
        );
        c.observation.pose = false;
        c.actions.angular = vec![0.0, 0.75, 1.5];
        let e = c.validate().unwrap_err();
        assert!(e.contains("agent.mirror") && e.contains("actions"), "{e}");
        c.actions = TrainConfig::profile(Profile::Tuned).actions;
        c.agent.recurrent = true;
        let e = c.validate().unwrap_err();
        assert!(e.contains("agent.mirror"), "{e}");
        c.agent.mirror = false;
        c.agent.mirror_replay = true;
        let e = c.validate().unwrap_err();
        assert!(e.contains("agent.mirror_replay"), "{e}");
        c.agent.recurrent = false;
        c.validate().unwrap();
    }

    #[test]
    fn the_teacher_drives_its_share_of_episodes_until_its_time_and_is_checked() {
        let teacher = TeacherConfig {
            fraction: 0.25,
            until: 0.5,
        };
        let driven = (0..10_000).filter(|&i| teacher.drives(i, 0.1)).count();
        assert!((2300..2700).contains(&driven), "{driven} of 10000");
        // The same episodes each time; none past `until`, none at 0.
        assert_eq!(
            driven,
            (0..10_000).filter(|&i| teacher.drives(i, 0.49)).count()
        );
        assert!(!(0..1000).any(|i| teacher.drives(i, 0.5)));
        assert!(!(0..1000).any(|i| TeacherConfig::default().drives(i, 0.0)));
        let mut c = TrainConfig::profile(Profile::Tuned);
        for bad in [-0.1, 1.5, f64::NAN] {
            c.teacher.fraction = bad;
            let e = c.validate().unwrap_err();
            assert!(e.contains("teacher.fraction"), "{e}");
        }
        c.teacher.fraction = 0.25;
        c.teacher.until = f64::INFINITY;
        let e = c.validate().unwrap_err();
        assert!(e.contains("teacher.until"), "{e}");
        c.teacher.until = 1.0;
        c.validate().unwrap();
        for bad in [-1.0, 101.0, f64::NAN] {
            c.agent.margin_loss = bad;
            let e = c.validate().unwrap_err();
            assert!(e.contains("agent.margin_loss"), "{e}");
        }
        c.agent.margin_loss = 1.0;
        for bad in [0.0, -0.8, f64::INFINITY] {
            c.agent.margin = bad;
            let e = c.validate().unwrap_err();
            assert!(e.contains("agent.margin"), "{e}");
        }
        c.agent.margin = 0.8;
        c.validate().unwrap();
        c.agent.recurrent = true;
        c.checkpoint_replay = false;
        let e = c.validate().unwrap_err();
        assert!(e.contains("agent.margin_loss"), "{e}");
    }

    #[test]
    fn a_bad_scan_memory_is_refused_by_name() {
        let mut c = TrainConfig::profile(Profile::Tuned);
        c.observation.scan_memory = 17;
        let e = c.validate().unwrap_err();
        assert!(e.contains("observation.scan_memory"), "{e}");
        c.observation.scan_memory = 9;
        for cell in [0.0, -0.5, f64::NAN, f64::INFINITY] {
            c.observation.scan_memory_cell = cell;
            let e = c.validate().unwrap_err();
            assert!(e.contains("observation.scan_memory_cell"), "{e}");
        }
        c.observation.scan_memory_cell = 0.4;
        c.validate().unwrap();
        assert_eq!(
            c.observation.frame_dim(),
            TrainConfig::profile(Profile::Tuned).observation.frame_dim() + 81
        );
    }

    #[test]
    fn a_bad_scan_filter_is_refused_by_name() {
        let mut c = TrainConfig::profile(Profile::Tuned);
        for median in [0, 4, 17] {
            c.scan_filter.median = median;
            let e = c.validate().unwrap_err();
            assert!(e.contains("scan_filter.median"), "{e}");
        }
        c.scan_filter.median = 5;
        c.validate().unwrap();
    }

    #[test]
    fn a_bad_trail_is_refused_by_name() {
        let mut c = TrainConfig::profile(Profile::Tuned);
        c.observation.trail = 65;
        assert!(c.validate().unwrap_err().contains("observation.trail"));
        c.observation.trail = 8;
        for radius in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            c.observation.trail_radius = radius;
            let e = c.validate().unwrap_err();
            assert!(e.contains("observation.trail_radius"), "{e}");
        }
        c.observation.trail_radius = 2.0;
        c.validate().unwrap();
        for revisit in [0.5, -101.0, f64::NAN, f64::NEG_INFINITY] {
            c.reward.revisit = revisit;
            let e = c.validate().unwrap_err();
            assert!(e.contains("reward.revisit"), "{e}");
        }
        c.reward.revisit = -0.5;
        c.validate().unwrap();
        for turn in [0.1, -101.0, f64::NAN] {
            c.reward.turn = turn;
            let e = c.validate().unwrap_err();
            assert!(e.contains("reward.turn"), "{e}");
        }
        c.reward.turn = -1.0;
        c.validate().unwrap();
    }
}
