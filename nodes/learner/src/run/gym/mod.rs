//! The simulator and the learner's environment layer as one step-at-a-time environment,
//! for Gymnasium (the `pernav_gym` Python package wraps this, and only this): the same
//! observation, reward, termination and route as `learner train`, with no copy of them.

use crate::{
    config::{Profile, TrainConfig},
    env::{Outcome, StepJudge},
    rollout::{EpisodeSpec, Running},
    run::planner::RoutePlanner,
    transport::InProc,
};

pub mod vector;

/// Why the environment cannot be made or stepped.
#[derive(Debug, thiserror::Error)]
pub enum GymError {
    #[error("{0}")]
    Config(String),
    #[error("step before reset")]
    NotReset,
    #[error("step after the episode ended ({0:?}): reset first")]
    Ended(Outcome),
    #[error("action {action} is not in 0..{actions}")]
    Action { action: i64, actions: usize },
    #[error("{0}")]
    Run(String),
}

/// One step's outcome, as Gymnasium's `step` returns it.
#[derive(Clone, Debug, PartialEq)]
pub struct Step {
    pub observation: Vec<f32>,
    pub reward: f64,
    /// Goal or collision: the MDP ended.
    pub terminated: bool,
    /// The step limit (`reward.max_steps`) cut the episode.
    pub truncated: bool,
    pub outcome: Outcome,
}

/// One-step transitions (the reward of each step), no path kept, no recurrent state.
fn spec<'a>(
    config: &'a TrainConfig,
    judge: &'a StepJudge,
    planner: &'a RoutePlanner,
) -> EpisodeSpec<'a> {
    EpisodeSpec {
        tracker: config.tracks_movers().then_some(&config.tracker),
        ..EpisodeSpec::one_step(config, &config.actions, judge, planner, false)
    }
}

/// One in-process world with the learner's episode rules.
pub struct GymEnv {
    config: TrainConfig,
    env: InProc,
    judge: StepJudge,
    planner: RoutePlanner,
    running: Option<Running>,
    ended: Option<Outcome>,
    episodes: u32,
    /// The robot's poses this episode, for `render`.
    trail: Vec<[f64; 3]>,
    /// The stream [`GymEnv::next_episode_seed`] draws from: its seed and the next index.
    stream: (u64, u64),
}

impl GymEnv {
    /// The environment `learner train --profile <profile>` would train in, with `params`
    /// (`name`, YAML value) set as `-p name:=value` sets them.
    ///
    /// # Errors
    /// A parameter that does not exist or has a bad value (named), or a world that does not
    /// load.
    pub fn new(profile: Profile, params: &[(String, String)]) -> Result<Self, GymError> {
        let mut p = pernav_node::Parameters::new();
        for (name, value) in params {
            p.set_override(name, value)
                .map_err(|e| GymError::Config(e.to_string()))?;
        }
        let mut config = TrainConfig::from_params(profile, &p).map_err(GymError::Config)?;
        config.envs = 1;
        let env = config
            .inproc_envs()
            .map_err(|e| GymError::Config(e.to_string()))?
            .pop()
            .ok_or_else(|| GymError::Config("no environment".into()))?;
        let planner = RoutePlanner::new(&config).map_err(|e| GymError::Config(e.to_string()))?;
        Ok(Self {
            judge: StepJudge {
                config: config.reward.clone(),
            },
            config,
            env,
            planner,
            running: None,
            ended: None,
            episodes: 0,
            trail: Vec::new(),
            stream: (0, 0),
        })
    }

    pub fn config(&self) -> &TrainConfig {
        &self.config
    }

    /// Discrete actions: the profile's action table.
    pub fn actions(&self) -> usize {
        self.config.actions.len()
    }

    /// Length of the observation vector.
    pub fn observation_size(&self) -> usize {
        self.config.observation.dim()
    }

    /// Every feature lies in ±this: ranges, distances, headings and speeds are scaled to
    /// ±1, positions clipped to ±2, and a stacked action is its (v, ω) over the
    /// observation's limits, which an action table may exceed.
    pub fn observation_bound(&self) -> f32 {
        let o = &self.config.observation;
        let mut bound: f32 = if o.pose { 2.0 } else { 1.0 };
        if o.history > 1 {
            for a in 0..self.actions() as i64 {
                let [v, w] = crate::rollout::scaled_action(&self.config.actions, o, a);
                bound = bound.max(v.abs()).max(w.abs());
            }
        }
        bound
    }

    /// Restarts the stream of episode seeds: after `seed(s)`, the k-th call of
    /// [`GymEnv::next_episode_seed`] gives `episode_seed(s, k)`, so a Gymnasium
    /// `reset(seed=s)` fixes every episode that follows, in one world as in a vector of them.
    pub fn seed(&mut self, seed: u64) {
        self.stream = (seed, 0);
    }

    /// The next episode seed of the stream [`GymEnv::seed`] started.
    pub fn next_episode_seed(&mut self) -> u64 {
        let (seed, index) = self.stream;
        self.stream.1 += 1;
        crate::transport::episode_seed(seed, index)
    }

    /// Starts the episode of `seed` (the same start and goal `learner eval --seed` would
    /// draw for that episode seed); returns its first observation.
    ///
    /// # Errors
    /// The world has no valid episode for this seed.
    pub fn reset(&mut self, seed: u64) -> Result<Vec<f32>, GymError> {
        let spec = spec(&self.config, &self.judge, &self.planner);
        let running = Running::start(&mut self.env, &spec, self.episodes, seed, None)
            .map_err(|e| GymError::Run(e.to_string()))?;
        self.episodes += 1;
        let features = running.features().to_vec();
        self.running = Some(running);
        self.ended = None;
        self.trail.clear();
        self.note_pose();
        Ok(features)
    }

    /// Takes `action` for one control period.
    ///
    /// # Errors
    /// No episode, an ended one, or an action outside the table.
    pub fn step(&mut self, action: i64) -> Result<Step, GymError> {
        if let Some(outcome) = self.ended {
            return Err(GymError::Ended(outcome));
        }
        let actions = self.actions();
        if !(0..actions as i64).contains(&action) {
            return Err(GymError::Action { action, actions });
        }
        let spec = spec(&self.config, &self.judge, &self.planner);
        let running = self.running.as_mut().ok_or(GymError::NotReset)?;
        let mut reward = 0.0;
        let mut emit = |t: crate::replay::Transition| {
            reward = f64::from(t.reward);
            Ok(())
        };
        let done = running
            .step(&mut self.env, &spec, action, &mut emit)
            .map_err(|e| GymError::Run(e.to_string()))?;
        let observation = running.features().to_vec();
        self.note_pose();
        let outcome = done.and_then(|r| r.outcome).unwrap_or(Outcome::Running);
        if outcome.is_done() {
            self.ended = Some(outcome);
        }
        Ok(Step {
            observation,
            reward,
            terminated: outcome.is_terminal(),
            truncated: outcome == Outcome::Timeout,
            outcome,
        })
    }

    /// Which actions the scan shield lets the learner's greedy policy take now (all of them
    /// when `shield.greedy` is off): a mask for maskable policies, never applied here.
    pub fn action_mask(&self) -> Vec<bool> {
        let Some(running) = &self.running else {
            return vec![true; self.actions()];
        };
        self.config
            .shield_masks(false, [running.surroundings()])
            .and_then(|mut masks| masks.pop())
            .unwrap_or_else(|| vec![true; self.actions()])
    }

    fn note_pose(&mut self) {
        let p = self.env.simulator().pose();
        self.trail.push([p.x, p.y, p.yaw]);
    }

    /// The world now as RGB bytes (height × width × 3), with width and height.
    ///
    /// # Errors
    /// Drawing failed.
    pub fn render(&self) -> Result<(Vec<u8>, u32, u32), GymError> {
        let scan = self.running.as_ref().map(|r| &r.sensed().scan);
        let title = format!(
            "episode {} · step {}",
            self.episodes,
            self.trail.len().saturating_sub(1)
        );
        crate::run::replay::render_rgb(self.env.simulator(), scan, &self.trail, &title)
            .map_err(GymError::Run)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn corridor() -> GymEnv {
        GymEnv::new(Profile::Tuned, &[("world".into(), "corridor".into())]).unwrap()
    }

    #[test]
    fn an_episode_runs_to_its_end_and_the_same_seed_repeats_it() {
        let run = |seed| {
            let mut env = corridor();
            let mut obs = vec![env.reset(seed).unwrap()];
            let mut rewards = vec![];
            loop {
                let s = env.step(2).unwrap();
                obs.push(s.observation.clone());
                rewards.push(s.reward);
                if s.terminated || s.truncated {
                    assert!(env.step(0).is_err(), "stepping an ended episode is refused");
                    return (obs, rewards, s.outcome);
                }
            }
        };
        let a = run(7);
        assert_eq!(a, run(7));
        assert_ne!(a.0[0], run(8).0[0]);
        assert!(a.0.iter().all(|o| o.len() == corridor().observation_size()));
    }

    #[test]
    fn bad_parameters_and_actions_are_refused_by_name() {
        let e = GymEnv::new(
            Profile::Tuned,
            &[("reward.goal_distanse".into(), "1".into())],
        )
        .err()
        .unwrap()
        .to_string();
        assert!(e.contains("goal_distanse"), "{e}");
        let mut env = corridor();
        assert!(matches!(env.step(0), Err(GymError::NotReset)));
        env.reset(1).unwrap();
        let n = env.actions() as i64;
        assert!(matches!(env.step(n), Err(GymError::Action { .. })));
        assert_eq!(env.action_mask().len(), env.actions());
    }
}
