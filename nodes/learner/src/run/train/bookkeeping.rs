//! The trainer's bookkeeping: where it stands (progress, β, the budget), what it writes
//! (`metrics.csv`, `validation.csv`, checkpoints) and how it resumes.

use std::path::{Path, PathBuf};

use super::{EpisodeMetrics, TrainError, Trainer};
use crate::{
    checkpoint::{self, Checkpoint, CheckpointError, Progress, ReplayState},
    config::{ReplayKind, TrainConfig},
    env::Outcome,
    replay::{Prioritized, ReplayBuffer, Uniform},
    rollout::EpisodeResult,
    transport::Transport,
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
pub(super) struct MetricsLog {
    writer: csv::Writer<std::fs::File>,
    path: PathBuf,
}

impl MetricsLog {
    pub(super) fn write(&mut self, m: &EpisodeMetrics) -> Result<(), TrainError> {
        let err = |e: &dyn std::fmt::Display| TrainError::Metrics {
            path: self.path.clone(),
            reason: e.to_string(),
        };
        self.writer.serialize(m).map_err(|e| err(&e))?;
        self.writer.flush().map_err(|e| err(&e))
    }
}
impl Trainer {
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

    /// `dir/metrics.csv`, continued after a resume (rows past the checkpoint dropped).
    pub(super) fn open_metrics(&self, dir: &Path) -> Result<MetricsLog, TrainError> {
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

    pub(super) fn metrics(
        &mut self,
        index: u32,
        epsilon: f64,
        result: &EpisodeResult,
    ) -> EpisodeMetrics {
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

    /// Greedy validation; saves `dir/best` when the success rate is at least the best so far
    /// (later policies win ties: they have trained longer).
    pub(super) fn validate<T: Transport>(
        &mut self,
        envs: &mut [T],
        dir: &Path,
    ) -> Result<(), TrainError> {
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
