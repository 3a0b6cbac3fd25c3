//! How a configuration is made: a profile (`paper`: Table I as printed; `tuned`: what
//! learns well here), parameter files and `-p` over it, and a checkpoint's configuration
//! under the user's parameters for `eval` and `drive`.

use super::{Profile, ReplayKind, TeacherConfig, TrainConfig, TransportKind};
use crate::{
    env::{
        ActionTable, ObservationConfig, ProgressMetric, RewardConfig, RouteConfig, ShieldConfig,
    },
    replay::PrioritizedConfig,
    rl::agent_config::{AgentConfig, DEPTH, HIDDEN, Loss},
};

/// What a trained policy sees and does: fixed by its checkpoint.
pub const POLICY_FIELDS: [&str; 9] = [
    "observation",
    "actions",
    "control_period",
    "agent.dueling",
    "agent.algorithm",
    "agent.recurrent",
    "agent.recurrent_hidden",
    "agent.hidden",
    "agent.depth",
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
                // Three hidden layers of 64, not the paper's two of 512: the smallest network
                // that lost nothing in the sweep (issue 43; docs/src/exp-network.md), on
                // `paper` and on the generalist's held-out worlds, at a thirteenth of the update.
                hidden: 64,
                depth: 3,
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
            parallel_updates: false,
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
                    // "two FC layers of size 512"
                    hidden: HIDDEN,
                    depth: DEPTH,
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
}
