//! Evaluation: N seeded random start/goal trials with the greedy policy; success rate,
//! mean time to goal (sim seconds), mean path length, collision and timeout counts.

use serde::{Deserialize, Serialize};

use crate::{
    agent::Agent,
    config::TrainConfig,
    env::{Outcome, StepJudge},
    rollout::{EpisodeResult, EpisodeSpec, RolloutError, Running},
    transport::{Transport, episode_seed},
};

/// Evaluation seeds live in their own stream, apart from training episodes.
const EVAL_STREAM: u64 = 0xe7a1_0000_0000_0000;

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct EvalSummary {
    pub trials: u32,
    pub successes: u32,
    pub collisions: u32,
    pub timeouts: u32,
    /// Percent.
    pub success_rate: f64,
    /// Mean sim seconds to the goal over successful trials (NaN, JSON null: none).
    #[serde(deserialize_with = "null_as_nan")]
    pub mean_time: f64,
    /// Mean metres driven over successful trials.
    #[serde(deserialize_with = "null_as_nan")]
    pub mean_path_length: f64,
    pub seed: u64,
    pub world: String,
}

/// JSON has no NaN: serde_json writes it as null, and this reads null back as NaN.
pub fn null_as_nan<'de, D: serde::Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
}

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Trial {
    pub index: u32,
    pub seed: u64,
    #[serde(flatten)]
    pub result: EpisodeResult,
}

/// The episode seed of evaluation trial `index` for `seed`.
pub fn trial_seed(seed: u64, index: u32) -> u64 {
    episode_seed(seed ^ EVAL_STREAM, u64::from(index))
}

/// Runs `trials` greedy episodes spread over `envs` (one batched forward pass a step),
/// keeping the driven path of the first `record_paths`. Trial i is the episode of
/// [`trial_seed`]`(seed, i)` whichever environment runs it, so the results do not depend on
/// how many there are.
///
/// # Errors
/// The transport failed.
pub fn evaluate<T: Transport>(
    agent: &Agent,
    config: &TrainConfig,
    envs: &mut [T],
    trials: u32,
    seed: u64,
    record_paths: u32,
    mut on_trial: impl FnMut(&Trial),
) -> Result<(EvalSummary, Vec<Trial>), RolloutError> {
    let judge = StepJudge {
        config: config.reward.clone(),
    };
    let planner = crate::run::planner::RoutePlanner::new(config).map_err(RolloutError::Map)?;
    let spec = |index: u32| EpisodeSpec {
        observation: &config.observation,
        actions: &config.actions,
        judge: &judge,
        record_path: index < record_paths,
        n_step: 1,
        gamma: config.agent.gamma,
        planner: &planner,
    };
    let mut all = Vec::with_capacity(trials as usize);
    let mut slots: Vec<Option<Running>> = envs.iter().map(|_| None).collect();
    let mut next = 0;
    let mut features = Vec::new();
    let mut ignore =
        |_: crate::replay::Transition| -> Result<(), crate::optim::OptimError> { Ok(()) };
    loop {
        for (slot, env) in slots.iter_mut().zip(envs.iter_mut()) {
            if slot.is_none() && next < trials {
                let s = trial_seed(seed, next);
                *slot = Some(Running::start(env, &spec(next), next, s, None)?);
                next += 1;
            }
        }
        if slots.iter().all(Option::is_none) {
            break;
        }
        features.clear();
        for running in slots.iter().flatten() {
            features.extend_from_slice(running.features());
        }
        let allowed = config.shield_masks(false, slots.iter().flatten().map(|r| &r.sensed().scan));
        let mut actions = agent
            .greedy_batch_within(&features, allowed.as_deref())
            .into_iter();
        // Every command on its way first, then every answer (overlapping round trips).
        for (slot, env) in slots.iter_mut().zip(envs.iter_mut()) {
            if let Some(running) = slot.as_mut() {
                let action = actions.next().unwrap_or(0);
                running.send(env, &spec(running.index), action)?;
            }
        }
        for (slot, env) in slots.iter_mut().zip(envs.iter_mut()) {
            let Some(running) = slot.as_mut() else {
                continue;
            };
            if let Some(result) = running.finish(env, &spec(running.index), &mut ignore)? {
                let trial = Trial {
                    index: running.index,
                    seed: running.seed,
                    result,
                };
                on_trial(&trial);
                all.push(trial);
                *slot = None;
            }
        }
    }
    all.sort_by_key(|t| t.index);
    Ok((summarize(&all, seed, &config.world), all))
}

pub fn summarize(trials: &[Trial], seed: u64, world: &str) -> EvalSummary {
    let count = |o| {
        trials
            .iter()
            .filter(|t| t.result.outcome == Some(o))
            .count() as u32
    };
    let ok: Vec<_> = trials
        .iter()
        .filter(|t| t.result.outcome == Some(Outcome::Goal))
        .collect();
    let mean = |f: &dyn Fn(&Trial) -> f64| {
        if ok.is_empty() {
            f64::NAN
        } else {
            ok.iter().map(|t| f(t)).sum::<f64>() / ok.len() as f64
        }
    };
    let n = trials.len() as u32;
    EvalSummary {
        trials: n,
        successes: count(Outcome::Goal),
        collisions: count(Outcome::Collision),
        timeouts: count(Outcome::Timeout),
        success_rate: if n == 0 {
            0.0
        } else {
            100.0 * f64::from(count(Outcome::Goal)) / f64::from(n)
        },
        mean_time: mean(&|t| t.result.time),
        mean_path_length: mean(&|t| t.result.path_length),
        seed,
        world: world.into(),
    }
}

impl EvalSummary {
    /// A readable table.
    pub fn table(&self) -> String {
        format!(
            "| world | trials | success % | mean time (s) | mean path (m) | collisions | timeouts |\n\
             |---|---|---|---|---|---|---|\n\
             | {} | {} | {:.1} | {:.2} | {:.2} | {} | {} |\n",
            self.world,
            self.trials,
            self.success_rate,
            self.mean_time,
            self.mean_path_length,
            self.collisions,
            self.timeouts
        )
    }
}
