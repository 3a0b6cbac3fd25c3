//! Ape-X's learner: transitions and their priorities from `learner actor` processes over
//! DDS, the weights sent back every `apex.weights_every` updates.

use std::path::Path;

use super::{EpisodeMetrics, TrainError, Trainer};
use crate::{
    agent::Agent,
    checkpoint,
    env::Outcome,
    rollout::EpisodeResult,
    transport::{
        Transport,
        apex::{self, LearnerLink},
    },
};

impl Trainer {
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
}
