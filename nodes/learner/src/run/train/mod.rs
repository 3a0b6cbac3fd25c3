//! The training loop (CleanRL's dqn.py, top to bottom): N environments stepped together
//! with ε-greedy actions from one forward pass, one- or n-step transitions into one replay
//! buffer, `replay_ratio` gradient steps per environment step, per-episode metrics,
//! checkpoints with full resume.
//!
//! Here the loop and the learning step; its bookkeeping (progress, metrics rows, validation,
//! checkpoints) is in `bookkeeping.rs`, Ape-X's learner in `apex.rs`.

mod apex;
mod beside;
mod bookkeeping;

use std::path::{Path, PathBuf};

use pernav_msgs::geometry_msgs::Point;

use crate::env::shield::Surroundings;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::{
    agent::Agent,
    checkpoint::{self, CheckpointError},
    config::{ReplayKind, TrainConfig},
    env::{Outcome, StepJudge},
    optim::OptimError,
    replay::{Prioritized, ReplayBuffer, Sequence, SequenceReplay, Transition, Uniform},
    rollout::{EpisodeSpec, RolloutError, Running, SequenceShape},
    run::lockstep::{Lockstep, Steps},
    transport::{Sensed, Transport, TransportError, episode_seed},
};
use beside::Beside;
pub use bookkeeping::{SuccessWindow, restore_replay, validation_seed};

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
    /// With `parallel_updates`, the transitions of the step in flight: they join the replay
    /// buffer when the learner is between its steps.
    pending: Option<Vec<Transition>>,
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
            pending: None,
        })
    }

    /// Stores `t` (with priority `p`, else the buffer's maximum), and its mirror image
    /// when `agent.mirror_replay` asks for it.
    fn store(&mut self, t: Transition, p: Option<f32>) {
        if let Some(pending) = &mut self.pending {
            pending.push(t);
            return;
        }
        store(&mut *self.replay, self.mirror.as_ref(), t, p);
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
        // `parallel_updates`: the learning half, apart from the trainer while the loop runs.
        let mut beside = if self.config.parallel_updates {
            Some(Beside::new(self)?)
        } else {
            None
        };
        while !self.finished() && self.episode < stop {
            let ended = match &mut beside {
                None => {
                    let mut learning = Learning {
                        trainer: self,
                        next_episode: &mut next_episode,
                    };
                    let ended = lockstep.step(&mut learning, envs, &spec)?;
                    self.learn()?;
                    ended
                }
                Some(beside) => beside.step(self, &mut lockstep, envs, &spec, &mut next_episode)?,
            };
            let ended: Vec<_> = ended
                .into_iter()
                .map(|e| (e.index, e.tag, e.result))
                .collect();
            if let Some(beside) = &mut beside
                && self.closes(ended.len())
            {
                // The steps owed taken before the rows are written: what a checkpoint saves
                // is then what a resumed run goes on from, rows included.
                beside.settle(self)?;
            }
            for (index, epsilon, result) in ended {
                self.teachers.remove(&index);
                let m = self.metrics(index, epsilon, &result);
                metrics.write(&m)?;
                on_episode(&m);
                self.episode += 1;
                let every = self.config.eval_every;
                if every > 0 && (self.episode.is_multiple_of(every) || self.finished()) {
                    Beside::within(&mut beside, self, |t| t.validate(envs, dir))?;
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
                    Beside::within(&mut beside, self, |t| {
                        Ok(checkpoint::save(&dir.join("checkpoint"), &t.checkpoint()?)?)
                    })?;
                }
                closed = self.finished();
                if self.finished() || self.episode >= stop {
                    break;
                }
            }
        }
        if let Some(beside) = beside {
            beside.finish(self)?;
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
        let owed = take_owed(&mut self.update_credit, max);
        let batch_size = c.batch_size;
        let shown = learn_batches(
            &mut self.agent,
            &mut *self.replay,
            &mut self.rng,
            batch_size,
            progress,
            owed,
        )?;
        self.show(shown);
        Ok(())
    }

    /// Whether `ended` more finished episodes bring a validation, a checkpoint or the end
    /// of the budget.
    fn closes(&self, ended: usize) -> bool {
        let c = &self.config;
        let due = |every: u32, n: u32| every > 0 && n.is_multiple_of(every);
        (c.steps > 0 && self.env_steps >= c.steps)
            || (1..=ended as u32).any(|i| {
                let n = self.episode + i;
                due(c.eval_every, n)
                    || due(c.checkpoint_every, n)
                    || (c.episodes > 0 && n >= c.episodes)
            })
    }

    /// Each gradient step's loss and mean Q, for the episode's metrics row.
    fn show(&mut self, shown: Vec<(f64, f64)>) {
        for (loss, q) in shown {
            self.losses.push(loss);
            self.qs.push(q);
        }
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
}

/// Takes the whole gradient steps owed, at most `max`, out of `credit`.
fn take_owed(credit: &mut f64, max: u64) -> u64 {
    let mut owed = 0;
    while *credit >= 1.0 && owed < max {
        owed += 1;
        *credit -= 1.0;
    }
    owed
}

/// `owed` gradient steps on batches of `batch_size` from `replay` at training `progress`
/// (β, the learning rate): each one's loss and mean Q.
fn learn_batches(
    agent: &mut Agent,
    replay: &mut dyn ReplayBuffer,
    rng: &mut ChaCha8Rng,
    batch_size: usize,
    progress: f64,
    owed: u64,
) -> Result<Vec<(f64, f64)>, TrainError> {
    agent.set_progress(progress);
    let mut shown = Vec::with_capacity(owed as usize);
    for _ in 0..owed {
        let batch = replay.sample(batch_size, progress, rng);
        let stats = agent.train(&batch).map_err(RolloutError::from)?;
        // PER: the sampled slots' priorities become their new |δ| (n-step δ with n-step returns).
        replay.update_priorities(&batch.indices, &stats.td_errors);
        shown.push((stats.loss, stats.mean_q));
    }
    Ok(shown)
}

/// Stores `t` in `replay` (with priority `p`, else the buffer's maximum), and its mirror
/// image when there is a `mirror` (`agent.mirror_replay`).
fn store(
    replay: &mut dyn ReplayBuffer,
    mirror: Option<&crate::rl::Symmetry>,
    t: Transition,
    p: Option<f32>,
) {
    let mirrored = mirror.map(|m| Transition {
        observation: m.observations(&t.observation),
        action: m.action(t.action),
        next_observation: m.observations(&t.next_observation),
        ..t.clone()
    });
    for t in std::iter::once(t).chain(mirrored) {
        match p {
            Some(p) => replay.push_prioritized(t, p),
            None => replay.push(t),
        }
    }
}
