//! The training configuration: one typed struct with a doc line per field, built from a
//! profile (`paper` = Table I as printed, `tuned` = what learns well here) and then
//! overridden by parameter files and `-p`. Printed at start and stored with every run.
//!
//! The sections: the training run's own fields here; how a profile and parameters make
//! one (`profile.rs`); what makes one usable (`validate.rs`); the ROS 2 transport's and
//! Ape-X's sections ([`ros2`], [`apex`]).

pub mod apex;
mod profile;
pub mod ros2;
#[cfg(test)]
mod tests;
mod validate;

use serde::{Deserialize, Serialize};

use crate::{
    env::{ActionTable, ObservationConfig, RewardConfig, RouteConfig, RouteSource, ShieldConfig},
    replay::PrioritizedConfig,
    rl::agent_config::AgentConfig,
};
pub use profile::POLICY_FIELDS;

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
    /// Gradient steps on a thread of their own beside acting (the actor–learner split):
    /// while the environments take step k, the learner takes the steps step k − 1 earned,
    /// and step k acts on the weights from before them. Still `replay_ratio` exactly, and
    /// as reproducible for a fixed seed as the sequential loop, but another run than it
    /// (one step's staleness; replay sampled from a stream of its own). Feed-forward agents.
    /// The two halves share `threads` (each takes half, at least one).
    #[serde(default)]
    pub parallel_updates: bool,
    /// The ROS 2 transport's names and timeouts.
    pub ros2: ros2::Ros2Config,
    /// Ape-X: topics, batch size, weights rate, actors' ε.
    #[serde(default)]
    pub apex: apex::ApexConfig,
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

impl TrainConfig {
    /// The ROS 2 transport's settings, with the run's `use_sim_time`.
    pub fn ros2_config(&self) -> ros2::Ros2Config {
        ros2::Ros2Config {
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
    /// Whether episodes track movers on their scans: for the shield (`shield.movers`) or the
    /// observation (`observation.tracks`).
    pub fn tracks_movers(&self) -> bool {
        self.shield.movers || self.observation.tracks > 0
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
}
