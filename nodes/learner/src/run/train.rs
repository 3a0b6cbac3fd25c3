//! The training loop (CleanRL's dqn.py, top to bottom): N environments stepped together
//! with ε-greedy actions from one forward pass, one- or n-step transitions into one replay
//! buffer, `replay_ratio` gradient steps per environment step, per-episode metrics,
//! checkpoints with full resume.

use std::path::{Path, PathBuf};

use pernav_msgs::geometry_msgs::Point;

use crate::env::shield::Surroundings;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::{
    agent::Agent,
    checkpoint::{self, Checkpoint, CheckpointError, Progress, ReplayState},
    config::{ReplayKind, TrainConfig},
    env::{Outcome, StepJudge},
    optim::OptimError,
    replay::{Prioritized, ReplayBuffer, Sequence, SequenceReplay, Transition, Uniform},
    rollout::{EpisodeResult, EpisodeSpec, RolloutError, Running, SequenceShape},
    run::lockstep::{Lockstep, Steps},
    transport::{
        Sensed, Transport, TransportError,
        apex::{self, LearnerLink},
        episode_seed,
    },
};

/// The replay buffer a checkpoint saved, checked against its config before anything is
/// trained on it.
///
/// # Errors
/// Storage that does not fit (see [`crate::replay::Storage::validate`]), or PER without one
/// positive, finite priority per stored transition.
pub fn restore_replay(
    mut state: ReplayState,
    config: &TrainConfig,
) -> Result<Box<dyn ReplayBuffer>, String> {
    state.storage.validate(
        config.buffer_size,
        config.observation.dim(),
        config.actions.len(),
    )?;
    Ok(match (config.replay, state.priorities) {
        (ReplayKind::Uniform, _) => Box::new(Uniform::from_storage(state.storage)),
        (ReplayKind::Per, Some((p, max))) if p.len() == state.storage.len() => {
            let positive = |x: f64| x.is_finite() && x > 0.0;
            if !(p.iter().all(|x| positive(*x)) && positive(max)) {
                return Err("PER priorities must be positive and finite".into());
            }
            Box::new(Prioritized::restore(
                state.storage,
                config.per.clone(),
                &p,
                max,
            ))
        }
        (ReplayKind::Per, _) => {
            return Err("PER checkpoint without one priority per stored transition".into());
        }
    })
}

/// One row of `metrics.csv`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EpisodeMetrics {
    pub episode: u32,
    #[serde(rename = "return")]
    pub episode_return: f64,
    pub steps: u32,
    pub outcome: Outcome,
    pub epsilon: f64,
    pub beta: f64,
    /// Mean loss over the episode's gradient steps (NaN before learning starts).
    pub loss: f64,
    pub mean_q: f64,
    pub env_steps: u64,
    pub updates: u64,
    pub sim_time: f64,
    pub path_length: f64,
    /// The episode's goal in the odom frame.
    pub goal_x: f64,
    pub goal_y: f64,
}

#[derive(Debug, thiserror::Error)]
pub enum TrainError {
    #[error(transparent)]
    Transport(#[from] TransportError),
    #[error(transparent)]
    Checkpoint(#[from] CheckpointError),
    #[error("libtorch: {0}")]
    Torch(#[from] tch::TchError),
    #[error(transparent)]
    Rollout(#[from] RolloutError),
    /// Geodesic progress needs the world's map.
    #[error("{0}")]
    Map(String),
    /// Settings this way of training cannot run.
    #[error("{0}")]
    Config(String),
    #[error("metrics file {path}: {reason}")]
    Metrics { path: PathBuf, reason: String },
}

/// Training's turns of the loop: episodes in index order, ε-greedy actions under the
/// shield, transitions into the replay buffer, gradient steps owed per environment step.
struct Learning<'a> {
    trainer: &'a mut Trainer,
    next_episode: &'a mut u32,
}

impl<T: Transport> Steps<T> for Learning<'_> {
    /// ε at the episode's start (its metrics row).
    type Tag = f64;
    type Error = TrainError;

    fn start(
        &mut self,
        env: &mut T,
        spec: &EpisodeSpec,
    ) -> Result<Option<(Running, f64)>, TrainError> {
        let index = *self.next_episode;
        *self.next_episode += 1;
        let t = &mut *self.trainer;
        let running = t.start_episode(env, spec, index, None)?;
        Ok(Some((running, t.config.epsilon(t.env_steps))))
    }

    fn act(&mut self, features: &[f32], memory: &mut [f32], around: &[Surroundings]) -> Vec<i64> {
        let t = &mut *self.trainer;
        let epsilon = t.config.epsilon(t.env_steps);
        let allowed = t.config.shield_masks(true, around.iter().copied());
        t.agent
            .act_batch_within(features, memory, epsilon, &mut t.rng, allowed.as_deref())
    }

    fn guide(&mut self, running: &Running) -> Option<i64> {
        let teacher = self.trainer.teachers.get_mut(&running.index)?;
        Some(teacher.act(running.sensed()))
    }

    fn sequence(&mut self, sequence: Sequence) {
        let t = &mut *self.trainer;
        if let Some(sequences) = &mut t.sequences
            && !sequences.push(sequence)
        {
            t.drops.note("sequence: non-finite value");
        }
    }

    fn transition(&mut self, t: Transition) -> Result<(), OptimError> {
        // Observations are built from checked messages; this is the last line.
        if t.is_finite() {
            self.trainer.store(t, None);
        } else {
            self.trainer.drops.note("transition: non-finite value");
        }
        Ok(())
    }

    fn stepped(&mut self) {
        let t = &mut *self.trainer;
        t.env_steps += 1;
        if t.env_steps >= t.config.learning_starts {
            t.update_credit += t.config.replay_ratio;
        }
    }

    fn failed(
        &mut self,
        env: &mut T,
        spec: &EpisodeSpec,
        running: Running,
        epsilon: f64,
        error: RolloutError,
    ) -> Result<Option<(Running, f64)>, TrainError> {
        let t = &mut *self.trainer;
        match error {
            RolloutError::Transport(
                e @ (TransportError::Restarted | TransportError::Interrupted(_)),
            ) => {
                // Its transitions so far were real; the rest never happened, so the same
                // episode starts over.
                tracing::warn!(episode = running.index, "{e}; running the episode again");
                let again = t.start_episode(env, spec, running.index, None)?;
                Ok(Some((again, epsilon)))
            }
            RolloutError::Transport(TransportError::EpisodeChanged(changed)) => {
                // Another node started a new episode: follow it from its first state.
                let goal = changed.1;
                tracing::warn!(
                    episode = running.index,
                    goal_x = goal.x,
                    goal_y = goal.y,
                    "another node started a new episode; following it"
                );
                let again = t.start_episode(env, spec, running.index, Some(*changed))?;
                Ok(Some((again, t.config.epsilon(t.env_steps))))
            }
            e => Err(e.into()),
        }
    }
}

/// Success over the last `n` finished episodes, for progress lines.
pub struct SuccessWindow {
    recent: std::collections::VecDeque<bool>,
    n: usize,
}

impl SuccessWindow {
    pub fn new(n: usize) -> Self {
        Self {
            recent: std::collections::VecDeque::with_capacity(n),
            n: n.max(1),
        }
    }

    /// Adds an episode's outcome; returns the success rate over the window, percent.
    pub fn push(&mut self, success: bool) -> f64 {
        self.recent.push_back(success);
        if self.recent.len() > self.n {
            self.recent.pop_front();
        }
        100.0 * self.recent.iter().filter(|x| **x).count() as f64 / self.recent.len() as f64
    }
}

/// `metrics.csv` open for appending: one row per finished episode, flushed at once.
struct MetricsLog {
    writer: csv::Writer<std::fs::File>,
    path: PathBuf,
}

impl MetricsLog {
    fn write(&mut self, m: &EpisodeMetrics) -> Result<(), TrainError> {
        let err = |e: &dyn std::fmt::Display| TrainError::Metrics {
            path: self.path.clone(),
            reason: e.to_string(),
        };
        self.writer.serialize(m).map_err(|e| err(&e))?;
        self.writer.flush().map_err(|e| err(&e))
    }
}

/// The learning state the loop owns; all of it goes into a checkpoint.
pub struct Trainer {
    pub config: TrainConfig,
    pub agent: Agent,
    pub replay: Box<dyn ReplayBuffer>,
    /// A recurrent agent's replay: sequences, not transitions (`replay` stays empty).
    pub sequences: Option<SequenceReplay>,
    pub rng: ChaCha8Rng,
    /// Next episode to run.
    pub episode: u32,
    pub env_steps: u64,
    /// Best validation success rate so far (percent; −1 before the first).
    pub best_success: f64,
    /// Wall-clock training seconds of earlier processes (a resumed run).
    pub wall_time_before: f64,
    /// Gradient steps owed (`replay_ratio` accrues per environment step).
    pub update_credit: f64,
    clock: std::time::Instant,
    /// Seconds this process spent validating: not training time, so `wall_time` leaves
    /// them out (Python libraries' timings leave out their evaluation callbacks too).
    validating: f64,
    // Per-episode accumulators.
    losses: Vec<f64>,
    qs: Vec<f64>,
    /// Transitions refused by the replay guard (non-finite values).
    pub drops: pernav_node::Drops,
    /// The mirror each transition is also stored under (`agent.mirror_replay`).
    mirror: Option<crate::rl::Symmetry>,
    /// The teacher of each episode in flight it drives (`teacher.fraction`), by index.
    teachers: std::collections::HashMap<u32, crate::baseline::Teacher>,
}

impl Trainer {
    /// A fresh run.
    ///
    /// # Errors
    /// libtorch refuses the network or optimizer.
    pub fn new(config: TrainConfig) -> Result<Self, TrainError> {
        tch::set_num_threads(config.threads);
        let obs_dim = config.observation.dim();
        let mut agent = Agent::new(
            config.agent.clone(),
            obs_dim,
            config.actions.len(),
            crate::q_network::default_device(),
            config.seed,
        )?;
        config.set_acting(&mut agent).map_err(TrainError::Config)?;
        let mirror = if config.agent.mirror_replay {
            crate::env::mirror::mirror(&config.observation, &config.actions)
                .map(Some)
                .map_err(|e| TrainError::Config(format!("parameter `agent.mirror_replay`: {e}")))?
        } else {
            None
        };
        let replay: Box<dyn ReplayBuffer> = match config.replay {
            ReplayKind::Uniform => Box::new(Uniform::new(config.buffer_size, obs_dim)),
            ReplayKind::Per => Box::new(Prioritized::new(
                config.buffer_size,
                obs_dim,
                config.per.clone(),
            )),
        };
        let sequences = config.agent.recurrent.then(|| {
            // `buffer_size` counts steps; a sequence holds `unroll` new ones.
            let unroll = config.agent.unroll.max(1) as usize;
            SequenceReplay::new(
                config.buffer_size.div_ceil(unroll),
                obs_dim,
                agent.memory_width(),
                (config.replay == ReplayKind::Per).then(|| config.per.clone()),
            )
        });
        let rng = ChaCha8Rng::seed_from_u64(config.seed);
        Ok(Self {
            config,
            agent,
            replay,
            sequences,
            rng,
            episode: 0,
            env_steps: 0,
            best_success: -1.0,
            wall_time_before: 0.0,
            update_credit: 0.0,
            clock: std::time::Instant::now(),
            validating: 0.0,
            losses: vec![],
            qs: vec![],
            drops: pernav_node::Drops::new("learner replay"),
            mirror,
            teachers: std::collections::HashMap::new(),
        })
    }

    /// Stores `t` (with priority `p`, else the buffer's maximum), and its mirror image
    /// when `agent.mirror_replay` asks for it.
    fn store(&mut self, t: Transition, p: Option<f32>) {
        let mirrored = self.mirror.as_ref().map(|m| Transition {
            observation: m.observations(&t.observation),
            action: m.action(t.action),
            next_observation: m.observations(&t.next_observation),
            ..t.clone()
        });
        for t in std::iter::once(t).chain(mirrored) {
            match p {
                Some(p) => self.replay.push_prioritized(t, p),
                None => self.replay.push(t),
            }
        }
    }

    /// A trainer that continues exactly where the checkpoint left off.
    ///
    /// # Errors
    /// As [`checkpoint::load_state`] and [`checkpoint::load_weights`], and a replay state that does not fit the config.
    pub fn resume(dir: &Path) -> Result<Self, CheckpointError> {
        let ckpt = checkpoint::load_state(dir)?;
        let mut trainer = Self::new(ckpt.config.clone()).map_err(|e| checkpoint::io(dir, e))?;
        checkpoint::load_weights(dir, &mut trainer.agent)?;
        checkpoint::load_optimizer(dir, &mut trainer.agent)?;
        trainer.agent.updates = ckpt.updates;
        trainer.episode = ckpt.episode;
        trainer.env_steps = ckpt.env_steps;
        trainer.rng = ckpt.rng;
        trainer.best_success = ckpt.best_success;
        trainer.wall_time_before = ckpt.wall_time;
        trainer.update_credit = ckpt.update_credit;
        if let Some(state) = ckpt.replay {
            trainer.replay =
                restore_replay(state, &ckpt.config).map_err(|reason| CheckpointError::Invalid {
                    path: dir.join("state.json"),
                    field: "replay".into(),
                    reason,
                })?;
        }
        Ok(trainer)
    }

    /// A snapshot of everything a resume needs.
    ///
    /// # Errors
    /// libtorch refuses to hand over the optimizer's state (never seen).
    pub fn checkpoint(&self) -> Result<Checkpoint, CheckpointError> {
        let replay = self.config.checkpoint_replay.then(|| ReplayState {
            storage: self.replay.storage().clone(),
            priorities: self.replay_priorities(),
        });
        let progress = Progress {
            episode: self.episode,
            env_steps: self.env_steps,
            rng: self.rng.clone(),
            best_success: self.best_success,
            wall_time: self.wall_time(),
            update_credit: self.update_credit,
        };
        Checkpoint::capture(&self.config, progress, &self.agent, replay)
    }

    /// Wall-clock seconds spent training this run, across resumes, validation left out.
    pub fn wall_time(&self) -> f64 {
        self.wall_time_before + self.clock.elapsed().as_secs_f64() - self.validating
    }

    /// PER state for checkpoints.
    pub fn replay_priorities(&self) -> Option<(Vec<f64>, f64)> {
        self.replay.priorities()
    }

    /// Training progress in [0, 1] (drives β annealing and the learning-rate schedule):
    /// the further along of the episode and the environment-step budgets.
    pub fn progress(&self) -> f64 {
        let c = &self.config;
        let by_episodes = if c.episodes > 0 {
            f64::from(self.episode) / f64::from(c.episodes)
        } else {
            0.0
        };
        let by_steps = if c.steps > 0 {
            self.env_steps as f64 / c.steps as f64
        } else {
            0.0
        };
        by_episodes.max(by_steps).min(1.0)
    }

    pub fn beta(&self) -> f64 {
        match self.config.replay {
            ReplayKind::Per => self.config.per.beta(self.progress()),
            ReplayKind::Uniform => 0.0,
        }
    }

    /// Whether the budget (episodes or environment steps, whichever comes first) is spent.
    pub fn finished(&self) -> bool {
        let c = &self.config;
        (c.episodes > 0 && self.episode >= c.episodes) || (c.steps > 0 && self.env_steps >= c.steps)
    }

    /// Trains until the budget is spent, appending to `dir/metrics.csv` and checkpointing to
    /// `dir/checkpoint` every `checkpoint_every` episodes and at the end. `envs` are stepped
    /// together: one batched forward pass picks all their actions.
    ///
    /// # Errors
    /// Transport, checkpoint or metrics-file failures.
    pub fn train<T: Transport>(
        &mut self,
        envs: &mut [T],
        dir: &Path,
        on_episode: impl FnMut(&EpisodeMetrics),
    ) -> Result<(), TrainError> {
        self.train_until(envs, dir, u32::MAX, on_episode)
    }

    /// As [`Trainer::train`], stopping after `stop` finished episodes (as an interrupted run
    /// would).
    ///
    /// # Errors
    /// As [`Trainer::train`].
    pub fn train_until<T: Transport>(
        &mut self,
        envs: &mut [T],
        dir: &Path,
        stop: u32,
        mut on_episode: impl FnMut(&EpisodeMetrics),
    ) -> Result<(), TrainError> {
        let mut metrics = self.open_metrics(dir)?;

        let judge = StepJudge {
            config: self.config.reward.clone(),
        };
        let observation = self.config.observation.clone();
        let tracker = self
            .config
            .tracks_movers()
            .then(|| self.config.tracker.clone());
        let actions = self.config.actions.clone();
        let planner =
            crate::run::planner::RoutePlanner::new(&self.config).map_err(TrainError::Map)?;
        let movers_map = self.config.movers_map(envs);
        let spec = EpisodeSpec {
            observation: &observation,
            actions: &actions,
            judge: &judge,
            record_path: false,
            n_step: self.config.agent.n_step,
            gamma: self.config.agent.gamma,
            planner: &planner,
            memory: self.agent.memory_width(),
            sequences: self.config.agent.recurrent.then(|| SequenceShape {
                burn_in: self.config.agent.burn_in as usize,
                unroll: self.config.agent.unroll.max(1) as usize,
            }),
            tracker: tracker.as_ref(),
            static_world: movers_map.as_ref(),
        };
        // Episodes in flight, one slot per environment, with ε at their start; episode
        // indices (and so seeds) are handed out in slot order.
        let mut lockstep = Lockstep::new(envs.len());
        let mut next_episode = self.episode;
        // Whether the budget's end has had its validation and checkpoint.
        let mut closed = self.finished();
        while !self.finished() && self.episode < stop {
            let mut learning = Learning {
                trainer: self,
                next_episode: &mut next_episode,
            };
            let ended: Vec<_> = lockstep
                .step(&mut learning, envs, &spec)?
                .into_iter()
                .map(|e| (e.index, e.tag, e.result))
                .collect();
            self.learn()?;
            for (index, epsilon, result) in ended {
                self.teachers.remove(&index);
                let m = self.metrics(index, epsilon, &result);
                metrics.write(&m)?;
                on_episode(&m);
                self.episode += 1;
                let every = self.config.eval_every;
                if every > 0 && (self.episode.is_multiple_of(every) || self.finished()) {
                    self.validate(envs, dir)?;
                    // Validation ran its trials on these simulators: the other
                    // environments' episodes in flight are gone, so each starts over from
                    // its own seed (its transitions so far were real and stay).
                    lockstep.restart(envs, |env, running, epsilon| {
                        Ok::<_, TrainError>((
                            self.start_episode(env, &spec, running.index, None)?,
                            epsilon,
                        ))
                    })?;
                }
                let every = self.config.checkpoint_every;
                if (every > 0 && self.episode.is_multiple_of(every)) || self.finished() {
                    checkpoint::save(&dir.join("checkpoint"), &self.checkpoint()?)?;
                }
                closed = self.finished();
                if self.finished() || self.episode >= stop {
                    break;
                }
            }
        }
        // A step budget can run out between episode ends (the episodes in flight are
        // dropped): the last policy still gets its validation and checkpoint.
        if self.finished() && !closed {
            if self.config.eval_every > 0 {
                self.validate(envs, dir)?;
            }
            checkpoint::save(&dir.join("checkpoint"), &self.checkpoint()?)?;
        }
        // Counts noted since the last log line are said once more at the end.
        self.drops.flush();
        Ok(())
    }

    /// Ape-X's learner (Horgan et al. 2018): transitions come from `learner actor`
    /// processes over `link`, with the priorities they computed; `replay_ratio` gradient
    /// steps per environment step they report; the weights go out every
    /// `apex.weights_every` updates. Episodes are the actors'; validation and checkpoints
    /// run as in [`Trainer::train`], validation on `envs` (in-process).
    ///
    /// # Errors
    /// Checkpoint, metrics-file or validation failures.
    pub fn train_from_actors<T: Transport>(
        &mut self,
        link: &LearnerLink,
        envs: &mut [T],
        dir: &Path,
        mut on_episode: impl FnMut(&EpisodeMetrics),
    ) -> Result<(), TrainError> {
        if self.config.agent.recurrent {
            return Err(TrainError::Config(
                "parameter `agent.recurrent`: Ape-X actors send transitions, not sequences; \
                 train a recurrent agent with `learner train`"
                    .into(),
            ));
        }
        let mut metrics = self.open_metrics(dir)?;
        let (obs_dim, n_actions) = (self.config.observation.dim(), self.config.actions.len());
        let every = self.config.apex.weights_every.max(1);
        // Versions go on from a resumed run's updates, so actors see them increase.
        let mut version = (self.agent.updates / every) as u32 + 1;
        let mut published = self.agent.updates;
        let publish = |agent: &Agent, version: u32, owed: f64| {
            let mut w = apex::weights_message(agent.parameters(), version, agent.updates);
            w.header.stamp = apex::wall_now();
            w.backlog = owed.max(0.0) as u64;
            if let Err(e) = link.publish_weights(w) {
                tracing::warn!("{e}");
            }
        };
        publish(&self.agent, version, self.update_credit);
        let mut ages = hdrhistogram::Histogram::<u64>::new(3).expect("valid histogram");
        let mut all_ages = ages.clone();
        let mut last_report = std::time::Instant::now();
        let was_finished = self.finished();
        // Until the budget is in and every gradient step it buys is taken; at most
        // `weights_every` steps between two looks at the actors, so they get fresh
        // weights while the learner catches up.
        while !self.finished()
            || (self.update_credit >= 1.0 && self.replay.len() >= self.config.batch_size)
        {
            let wait = if self.update_credit >= 1.0 { 0 } else { 50 };
            let batches = if self.finished() {
                vec![]
            } else {
                link.poll(std::time::Duration::from_millis(wait))
            };
            for b in batches {
                if self.finished() {
                    break;
                }
                let pairs = match apex::unpack(&b, obs_dim, n_actions) {
                    Ok(pairs) => pairs,
                    Err(e) => {
                        tracing::debug!(actor = %b.actor, "{e}");
                        self.drops.note("TransitionBatch refused");
                        continue;
                    }
                };
                for (t, p) in pairs {
                    self.store(t, Some(p));
                }
                // Credit only for steps past `learning_starts`, as in `train`.
                let before = self.env_steps;
                self.env_steps += u64::from(b.env_steps);
                let counted =
                    self.env_steps - before.max(self.config.learning_starts).min(self.env_steps);
                self.update_credit += self.config.replay_ratio * counted as f64;
                // Stale weights are still used (Ape-X); their age is logged.
                let age = u64::from(version.saturating_sub(b.weights_version));
                ages.saturating_record(age);
                all_ages.saturating_record(age);
                let epsilon = b
                    .actor
                    .strip_prefix("actor_")
                    .and_then(|i| i.parse().ok())
                    .map_or(f64::NAN, |i| self.config.apex.epsilon(i));
                for ((ret, steps), outcome) in b
                    .episode_returns
                    .iter()
                    .zip(&b.episode_steps)
                    .zip(&b.episode_outcomes)
                {
                    let result = EpisodeResult {
                        outcome: Some(match outcome {
                            0 => Outcome::Goal,
                            1 => Outcome::Collision,
                            _ => Outcome::Timeout,
                        }),
                        steps: *steps,
                        episode_return: f64::from(*ret),
                        ..EpisodeResult::default()
                    };
                    let m = self.metrics(self.episode, epsilon, &result);
                    metrics.write(&m)?;
                    on_episode(&m);
                    self.episode += 1;
                    let every = self.config.eval_every;
                    if every > 0 && self.episode.is_multiple_of(every) {
                        self.validate(envs, dir)?;
                    }
                    let every = self.config.checkpoint_every;
                    if every > 0 && self.episode.is_multiple_of(every) {
                        checkpoint::save(&dir.join("checkpoint"), &self.checkpoint()?)?;
                    }
                }
            }
            self.learn_at_most(every)?;
            if self.agent.updates >= published + every {
                version += 1;
                published = self.agent.updates;
                publish(&self.agent, version, self.update_credit);
            }
            if last_report.elapsed() > std::time::Duration::from_secs(10) {
                last_report = std::time::Instant::now();
                tracing::info!(
                    actors = link.actors_present(),
                    env_steps = self.env_steps,
                    updates = self.agent.updates,
                    weights_version = version,
                    stale_p50 = ages.value_at_quantile(0.5),
                    stale_max = ages.max(),
                    "learner: transitions' weights age in versions"
                );
                ages.reset();
            }
        }
        if !was_finished {
            if self.config.eval_every > 0 {
                self.validate(envs, dir)?;
            }
            checkpoint::save(&dir.join("checkpoint"), &self.checkpoint()?)?;
        }
        publish(&self.agent, version + 1, 0.0);
        tracing::info!(
            env_steps = self.env_steps,
            updates = self.agent.updates,
            weights_version = version + 1,
            stale_p50 = all_ages.value_at_quantile(0.5),
            stale_p99 = all_ages.value_at_quantile(0.99),
            stale_max = all_ages.max(),
            "learner done: transitions' weights age in versions over the run"
        );
        self.drops.flush();
        Ok(())
    }

    /// `dir/metrics.csv`, continued after a resume (rows past the checkpoint dropped).
    fn open_metrics(&self, dir: &Path) -> Result<MetricsLog, TrainError> {
        std::fs::create_dir_all(dir).map_err(|e| TrainError::Metrics {
            path: dir.into(),
            reason: e.to_string(),
        })?;
        let path = dir.join("metrics.csv");
        let metrics_err = |e: &dyn std::fmt::Display| TrainError::Metrics {
            path: path.clone(),
            reason: e.to_string(),
        };
        let fresh = self.episode == 0 || !path.exists();
        if self.episode > 0 && path.exists() {
            truncate_metrics(&path, self.episode).map_err(|e| metrics_err(&e))?;
        }
        let file = std::fs::OpenOptions::new()
            .create(true)
            .append(!fresh)
            .write(true)
            .truncate(fresh)
            .open(&path)
            .map_err(|e| metrics_err(&e))?;
        let writer = csv::WriterBuilder::new()
            .has_headers(fresh)
            .from_writer(file);
        Ok(MetricsLog { writer, path })
    }

    /// Starts episode `index` in one environment, retrying while the simulator restarts
    /// or another node changes the episode under it.
    fn start_episode<T: Transport>(
        &mut self,
        env: &mut T,
        spec: &EpisodeSpec,
        index: u32,
        mut start: Option<(Sensed, Point)>,
    ) -> Result<Running, TrainError> {
        let seed = episode_seed(self.config.seed, u64::from(index));
        let running = loop {
            match Running::start(env, spec, index, seed, start.take()) {
                Err(e @ (TransportError::Restarted | TransportError::Interrupted(_))) => {
                    tracing::warn!(episode = index, "{e}; starting the episode again")
                }
                Err(TransportError::EpisodeChanged(changed)) => start = Some(*changed),
                other => break other?,
            }
        };
        // A teacher's episode starts it afresh, knowing nothing of the world.
        self.teachers.remove(&index);
        if self.config.teacher.drives(index, self.progress()) {
            // The robot's size from the simulator, grown so that the controller's safety
            // gap keeps it outside training's collision distance too.
            let collision = self.config.reward.collision_distance;
            let radius = env
                .simulator()
                .map_or(collision, |s| s.world().spec.robot.radius)
                .max(collision - crate::baseline::SAFETY + 0.005);
            let teacher = crate::baseline::Teacher::new(
                &self.config,
                radius,
                running.sensed(),
                running.goal(),
            );
            self.teachers.insert(index, teacher);
        }
        Ok(running)
    }

    /// The gradient steps owed: `replay_ratio` per environment step after `learning_starts`.
    fn learn(&mut self) -> Result<(), TrainError> {
        self.learn_at_most(u64::MAX)
    }

    /// As [`Trainer::learn`], at most `max` gradient steps (the rest stays owed).
    fn learn_at_most(&mut self, max: u64) -> Result<(), TrainError> {
        if self.sequences.is_some() {
            return self.learn_sequences(max);
        }
        let c = &self.config;
        if self.replay.len() < c.batch_size {
            return Ok(());
        }
        let progress = self.progress();
        self.agent.set_progress(progress);
        let mut taken = 0;
        while self.update_credit >= 1.0 && taken < max {
            taken += 1;
            self.update_credit -= 1.0;
            let batch = self.replay.sample(c.batch_size, progress, &mut self.rng);
            let stats = self.agent.train(&batch).map_err(RolloutError::from)?;
            // PER: the sampled slots' priorities become their new |δ| (n-step δ with n-step returns).
            self.replay
                .update_priorities(&batch.indices, &stats.td_errors);
            self.losses.push(stats.loss);
            self.qs.push(stats.mean_q);
        }
        Ok(())
    }

    /// [`Trainer::learn_at_most`] for a recurrent agent: each batch holds
    /// ⌈`batch_size` / `unroll`⌉ sequences, so as many steps are trained on as a batch of
    /// transitions would.
    fn learn_sequences(&mut self, max: u64) -> Result<(), TrainError> {
        let progress = self.progress();
        let c = &self.config;
        let count = c.batch_size.div_ceil(c.agent.unroll.max(1) as usize).max(1);
        let Some(sequences) = &mut self.sequences else {
            return Ok(());
        };
        if sequences.len() < count {
            return Ok(());
        }
        self.agent.set_progress(progress);
        let mut taken = 0;
        while self.update_credit >= 1.0 && taken < max {
            taken += 1;
            self.update_credit -= 1.0;
            let batch = sequences.sample(count, progress, &mut self.rng);
            let stats = self
                .agent
                .train_sequences(&batch)
                .map_err(RolloutError::from)?;
            // PER on sequences: each sampled one's priority becomes its η-mixed |δ|.
            sequences.update_priorities(&batch.indices, &stats.td_errors);
            self.losses.push(stats.loss);
            self.qs.push(stats.mean_q);
        }
        Ok(())
    }

    fn metrics(&mut self, index: u32, epsilon: f64, result: &EpisodeResult) -> EpisodeMetrics {
        // Losses and Q since the last finished episode.
        let mean = |v: &[f64]| {
            if v.is_empty() {
                f64::NAN
            } else {
                v.iter().sum::<f64>() / v.len() as f64
            }
        };
        let m = EpisodeMetrics {
            episode: index,
            episode_return: result.episode_return,
            steps: result.steps,
            outcome: result.outcome.unwrap_or(Outcome::Timeout),
            epsilon,
            beta: self.beta(),
            loss: mean(&self.losses),
            mean_q: mean(&self.qs),
            env_steps: self.env_steps,
            updates: self.agent.updates,
            sim_time: result.time,
            path_length: result.path_length,
            goal_x: result.goal.map_or(f64::NAN, |g| g[0]),
            goal_y: result.goal.map_or(f64::NAN, |g| g[1]),
        };
        self.losses.clear();
        self.qs.clear();
        m
    }
}

impl Trainer {
    /// Greedy validation; saves `dir/best` when the success rate is at least the best so far
    /// (later policies win ties: they have trained longer).
    fn validate<T: Transport>(&mut self, envs: &mut [T], dir: &Path) -> Result<(), TrainError> {
        let seed = validation_seed(self.config.seed);
        let started = std::time::Instant::now();
        let (summary, _) = crate::eval::evaluate(
            &self.agent,
            &self.config,
            envs,
            self.config.eval_trials,
            seed,
            0,
            |_| {},
        )?;
        self.validating += started.elapsed().as_secs_f64();
        tracing::debug!(
            episode = self.episode,
            success = summary.success_rate,
            "validation"
        );
        let path = dir.join("validation.csv");
        let line = format!(
            "{},{},{},{:.2}\n",
            self.episode,
            self.env_steps,
            summary.success_rate,
            self.wall_time()
        );
        let header = if path.exists() {
            ""
        } else {
            "episode,env_steps,success_rate,wall_time\n"
        };
        use std::io::Write;
        std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(&path)
            .and_then(|mut f| f.write_all(format!("{header}{line}").as_bytes()))
            .map_err(|e| TrainError::Metrics {
                path: path.clone(),
                reason: e.to_string(),
            })?;
        if summary.success_rate >= self.best_success {
            self.best_success = summary.success_rate;
            checkpoint::save(&dir.join("best"), &self.checkpoint()?)?;
        }
        Ok(())
    }
}

/// Validation start/goal pairs: a stream apart from training and evaluation.
const VALIDATION_STREAM: u64 = 0x7a11_da7e_0000_0000;

/// The `learner eval --seed` whose pairs are the ones a run trained with `seed` validates
/// on, so a Python trainer can validate on the same pairs (`pernav_gym.validation_seed`).
pub fn validation_seed(seed: u64) -> u64 {
    seed ^ VALIDATION_STREAM
}

/// Keeps the header and the rows of episodes before `episode` (a resumed run rewrites the rest).
fn truncate_metrics(path: &Path, episode: u32) -> std::io::Result<()> {
    let text = std::fs::read_to_string(path)?;
    let kept: Vec<&str> = text.lines().take(episode as usize + 1).collect();
    checkpoint::write_atomic(path, (kept.join("\n") + "\n").as_bytes())
}
