//! Evaluation: N seeded random start/goal trials with the greedy policy; success rate,
//! mean time to goal (sim seconds), mean path length, collision and timeout counts.

use serde::{Deserialize, Serialize};

use crate::{
    agent::Agent,
    config::TrainConfig,
    env::{Outcome, StepJudge},
    optim::OptimError,
    replay::Transition,
    rollout::{Driver, EpisodeResult, EpisodeSpec, RolloutError, run_episode},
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
fn null_as_nan<'de, D: serde::Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
}

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Trial {
    pub index: u32,
    pub seed: u64,
    #[serde(flatten)]
    pub result: EpisodeResult,
}

struct Greedy<'a>(&'a Agent);

impl Driver for Greedy<'_> {
    fn act(&mut self, features: &[f32]) -> i64 {
        self.0.greedy(features)
    }
    fn observe(&mut self, _: Transition) -> Result<(), OptimError> {
        Ok(())
    }
}

/// The episode seed of evaluation trial `index` for `seed`.
pub fn trial_seed(seed: u64, index: u32) -> u64 {
    episode_seed(seed ^ EVAL_STREAM, u64::from(index))
}

/// Runs `trials` greedy episodes.
///
/// # Errors
/// The transport failed.
pub fn evaluate(
    agent: &Agent,
    config: &TrainConfig,
    transport: &mut dyn Transport,
    trials: u32,
    seed: u64,
    on_trial: impl FnMut(&Trial),
) -> Result<(EvalSummary, Vec<Trial>), RolloutError> {
    evaluate_recording(agent, config, transport, trials, seed, 0, on_trial)
}

/// As [`evaluate`], keeping the driven path of the first `record_paths` trials.
///
/// # Errors
/// The transport failed.
pub fn evaluate_recording(
    agent: &Agent,
    config: &TrainConfig,
    transport: &mut dyn Transport,
    trials: u32,
    seed: u64,
    record_paths: u32,
    mut on_trial: impl FnMut(&Trial),
) -> Result<(EvalSummary, Vec<Trial>), RolloutError> {
    let judge = StepJudge {
        config: config.reward.clone(),
    };
    let mut all = Vec::with_capacity(trials as usize);
    for index in 0..trials {
        let spec = EpisodeSpec {
            observation: &config.observation,
            actions: &config.actions,
            judge: &judge,
            record_path: index < record_paths,
        };
        let s = trial_seed(seed, index);
        let result = run_episode(transport, &spec, s, None, &mut Greedy(agent))?;
        let trial = Trial {
            index,
            seed: s,
            result,
        };
        on_trial(&trial);
        all.push(trial);
    }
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
