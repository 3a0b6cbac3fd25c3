//! The training loop (CleanRL's dqn.py, top to bottom): ε-greedy acting, replay, one
//! gradient step every `train_frequency` environment steps, per-episode metrics,
//! checkpoints with full resume.

use std::path::{Path, PathBuf};

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::{
    agent::Agent,
    checkpoint::{self, Checkpoint, CheckpointError},
    config::{ReplayKind, TrainConfig},
    env::{Outcome, StepJudge},
    replay::{Prioritized, ReplayBuffer, Transition, Uniform},
    rollout::{Driver, EpisodeSpec, RolloutError, run_episode},
    transport::{Transport, TransportError, episode_seed},
};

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
    #[error("metrics file {path}: {reason}")]
    Metrics { path: PathBuf, reason: String },
}

/// The learning state the loop owns; all of it goes into a checkpoint.
pub struct Trainer {
    pub config: TrainConfig,
    pub agent: Agent,
    pub replay: Box<dyn ReplayBuffer>,
    pub rng: ChaCha8Rng,
    /// Next episode to run.
    pub episode: u32,
    pub env_steps: u64,
    /// Best validation success rate so far (percent; −1 before the first).
    pub best_success: f64,
    /// Wall-clock training seconds of earlier processes (a resumed run).
    pub wall_time_before: f64,
    clock: std::time::Instant,
    // Per-episode accumulators.
    losses: Vec<f64>,
    qs: Vec<f64>,
}

impl Trainer {
    /// A fresh run.
    ///
    /// # Errors
    /// libtorch refuses the network or optimizer.
    pub fn new(config: TrainConfig) -> Result<Self, TrainError> {
        tch::set_num_threads(config.threads);
        let obs_dim = config.observation.dim();
        let agent = Agent::new(
            config.agent.clone(),
            obs_dim,
            config.actions.len(),
            crate::q_network::default_device(),
            config.seed,
        )?;
        let replay: Box<dyn ReplayBuffer> = match config.replay {
            ReplayKind::Uniform => Box::new(Uniform::new(config.buffer_size, obs_dim)),
            ReplayKind::Per => Box::new(Prioritized::new(
                config.buffer_size,
                obs_dim,
                config.per.clone(),
            )),
        };
        let rng = ChaCha8Rng::seed_from_u64(config.seed);
        Ok(Self {
            config,
            agent,
            replay,
            rng,
            episode: 0,
            env_steps: 0,
            best_success: -1.0,
            wall_time_before: 0.0,
            clock: std::time::Instant::now(),
            losses: vec![],
            qs: vec![],
        })
    }

    /// Wall-clock seconds spent training this run, across resumes.
    pub fn wall_time(&self) -> f64 {
        self.wall_time_before + self.clock.elapsed().as_secs_f64()
    }

    /// PER state for checkpoints.
    pub fn replay_priorities(&self) -> Option<(Vec<f64>, f64)> {
        self.replay.priorities()
    }

    /// Training progress in [0, 1] (drives β annealing).
    pub fn progress(&self) -> f64 {
        f64::from(self.episode) / f64::from(self.config.episodes)
    }

    pub fn beta(&self) -> f64 {
        match self.config.replay {
            ReplayKind::Per => {
                self.config.per.beta_start + (1.0 - self.config.per.beta_start) * self.progress()
            }
            ReplayKind::Uniform => 0.0,
        }
    }

    /// Runs one training episode and returns its metrics.
    ///
    /// # Errors
    /// The transport failed.
    pub fn run_one(&mut self, transport: &mut dyn Transport) -> Result<EpisodeMetrics, TrainError> {
        let judge = StepJudge {
            config: self.config.reward.clone(),
        };
        let observation = self.config.observation.clone();
        let actions = self.config.actions.clone();
        let spec = EpisodeSpec {
            observation: &observation,
            actions: &actions,
            judge: &judge,
            record_path: false,
        };
        let seed = episode_seed(self.config.seed, u64::from(self.episode));
        let epsilon_at_start = self.config.epsilon(self.env_steps);
        self.losses.clear();
        self.qs.clear();
        // A restarted simulator ends the episode; its transitions so far were real, the
        // rest never happened, so the same episode starts over. An episode started by
        // another node replaces this one: the learner follows it from its first state.
        let mut start = None;
        let result = loop {
            match run_episode(transport, &spec, seed, start.take(), self) {
                Err(RolloutError::Transport(TransportError::Restarted)) => tracing::warn!(
                    episode = self.episode,
                    "simulator restarted; running the episode again"
                ),
                Err(RolloutError::Transport(TransportError::Interrupted(why))) => {
                    tracing::warn!(episode = self.episode, "{why}; running the episode again")
                }
                Err(RolloutError::Transport(TransportError::EpisodeChanged(changed))) => {
                    let goal = changed.1;
                    tracing::warn!(
                        episode = self.episode,
                        goal_x = goal.x,
                        goal_y = goal.y,
                        "another node started a new episode; following it"
                    );
                    start = Some(*changed);
                }
                other => break other?,
            }
        };
        let mean = |v: &[f64]| {
            if v.is_empty() {
                f64::NAN
            } else {
                v.iter().sum::<f64>() / v.len() as f64
            }
        };
        let metrics = EpisodeMetrics {
            episode: self.episode,
            episode_return: result.episode_return,
            steps: result.steps,
            outcome: result.outcome.unwrap_or(Outcome::Timeout),
            epsilon: epsilon_at_start,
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
        self.episode += 1;
        Ok(metrics)
    }

    /// Trains until `config.episodes`, appending to `dir/metrics.csv` and checkpointing to
    /// `dir/checkpoint` every `checkpoint_every` episodes and at the end.
    ///
    /// # Errors
    /// Transport, checkpoint or metrics-file failures.
    pub fn train(
        &mut self,
        transport: &mut dyn Transport,
        dir: &Path,
        on_episode: impl FnMut(&EpisodeMetrics),
    ) -> Result<(), TrainError> {
        self.train_until(transport, dir, self.config.episodes, on_episode)
    }

    /// As [`Trainer::train`], stopping after episode `stop` (as an interrupted run would).
    ///
    /// # Errors
    /// As [`Trainer::train`].
    pub fn train_until(
        &mut self,
        transport: &mut dyn Transport,
        dir: &Path,
        stop: u32,
        mut on_episode: impl FnMut(&EpisodeMetrics),
    ) -> Result<(), TrainError> {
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
        let mut writer = csv::WriterBuilder::new()
            .has_headers(fresh)
            .from_writer(file);
        while self.episode < self.config.episodes.min(stop) {
            let m = self.run_one(transport)?;
            writer.serialize(&m).map_err(|e| metrics_err(&e))?;
            writer.flush().map_err(|e| metrics_err(&e))?;
            on_episode(&m);
            let every = self.config.checkpoint_every;
            if (every > 0 && self.episode.is_multiple_of(every))
                || self.episode == self.config.episodes
            {
                checkpoint::save(&dir.join("checkpoint"), &Checkpoint::capture(self)?)?;
            }
            let every = self.config.eval_every;
            if every > 0
                && (self.episode.is_multiple_of(every) || self.episode == self.config.episodes)
            {
                self.validate(transport, dir)?;
            }
        }
        Ok(())
    }
}

impl Trainer {
    /// Greedy validation; saves `dir/best` when the success rate is at least the best so far
    /// (later policies win ties: they have trained longer).
    fn validate(&mut self, transport: &mut dyn Transport, dir: &Path) -> Result<(), TrainError> {
        let seed = self.config.seed ^ VALIDATION_STREAM;
        let (summary, _) = crate::eval::evaluate(
            &self.agent,
            &self.config,
            transport,
            self.config.eval_trials,
            seed,
            |_| {},
        )?;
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
            checkpoint::save(&dir.join("best"), &Checkpoint::capture(self)?)?;
        }
        Ok(())
    }
}

/// Validation start/goal pairs: a stream apart from training and evaluation.
const VALIDATION_STREAM: u64 = 0x7a11_da7e_0000_0000;

/// Keeps the header and the rows of episodes before `episode` (a resumed run rewrites the rest).
fn truncate_metrics(path: &Path, episode: u32) -> std::io::Result<()> {
    let text = std::fs::read_to_string(path)?;
    let kept: Vec<&str> = text.lines().take(episode as usize + 1).collect();
    checkpoint::write_atomic(path, (kept.join("\n") + "\n").as_bytes())
}

impl Driver for Trainer {
    fn act(&mut self, features: &[f32]) -> i64 {
        let epsilon = self.config.epsilon(self.env_steps);
        self.agent.act(features, epsilon, &mut self.rng)
    }

    fn observe(&mut self, transition: Transition) -> Result<(), crate::optim::OptimError> {
        self.replay.push(transition);
        self.env_steps += 1;
        let c = &self.config;
        if self.env_steps >= c.learning_starts
            && self.env_steps.is_multiple_of(c.train_frequency)
            && self.replay.len() >= c.batch_size
        {
            let progress = self.progress();
            let batch = self.replay.sample(c.batch_size, progress, &mut self.rng);
            let stats = self.agent.train(&batch)?;
            self.replay
                .update_priorities(&batch.indices, &stats.td_errors);
            self.losses.push(stats.loss);
            self.qs.push(stats.mean_q);
        }
        Ok(())
    }
}
