//! Evaluation: N seeded random start/goal trials with the greedy policy; success rate,
//! mean time to goal (sim seconds), mean path length, collision and timeout counts.

use serde::{Deserialize, Serialize};

use crate::env::shield::Surroundings;

use crate::{
    Policy,
    config::TrainConfig,
    env::{Outcome, StepJudge},
    optim::OptimError,
    replay::Transition,
    rollout::{EpisodeResult, EpisodeSpec, RolloutError, Running},
    run::lockstep::{Lockstep, Steps},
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
    /// Among movers (in-process): the mean over trials of each trial's smallest gap to a
    /// mover, metres, and of its share of steps within 0.2 m of one (discomfort).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mean_min_mover_gap: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mean_discomfort: Option<f64>,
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
    agent: &dyn Policy,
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
    let movers_map = config.movers_map(envs);
    let spec = EpisodeSpec {
        observation: &config.observation,
        actions: &config.actions,
        judge: &judge,
        record_path: false,
        n_step: 1,
        gamma: config.agent.gamma,
        planner: &planner,
        memory: agent.memory_width(),
        sequences: None,
        tracker: config.tracks_movers().then_some(&config.tracker),
        static_world: movers_map.as_ref(),
    };
    let mut greedy = Greedy {
        agent,
        config,
        trials,
        seed,
        record_paths,
        next: 0,
    };
    let mut lockstep = Lockstep::new(envs.len());
    let mut all = Vec::with_capacity(trials as usize);
    loop {
        let ended = lockstep.step(&mut greedy, envs, &spec)?;
        // Idle with nothing ended: every trial started and finished.
        if ended.is_empty() && lockstep.is_idle() {
            break;
        }
        for ended in ended {
            let trial = Trial {
                index: ended.index,
                seed: ended.seed,
                result: ended.result,
            };
            on_trial(&trial);
            all.push(trial);
        }
    }
    all.sort_by_key(|t| t.index);
    Ok((summarize(&all, seed, &config.world), all))
}

/// Evaluation's turns of the loop: trials in index order, the greedy action under the
/// shield, transitions dropped, any failure final.
struct Greedy<'a> {
    agent: &'a dyn Policy,
    config: &'a TrainConfig,
    trials: u32,
    seed: u64,
    record_paths: u32,
    next: u32,
}

impl<T: Transport> Steps<T> for Greedy<'_> {
    type Tag = ();
    type Error = RolloutError;

    fn start(
        &mut self,
        env: &mut T,
        spec: &EpisodeSpec,
    ) -> Result<Option<(Running, ())>, RolloutError> {
        if self.next >= self.trials {
            return Ok(None);
        }
        let index = self.next;
        self.next += 1;
        let spec = EpisodeSpec {
            record_path: index < self.record_paths,
            ..*spec
        };
        let running = Running::start(env, &spec, index, trial_seed(self.seed, index), None)?;
        Ok(Some((running, ())))
    }

    fn act(&mut self, features: &[f32], memory: &mut [f32], around: &[Surroundings]) -> Vec<i64> {
        let allowed = self.config.shield_masks(false, around.iter().copied());
        self.agent
            .greedy_batch_within(features, memory, allowed.as_deref())
    }

    fn transition(&mut self, _: Transition) -> Result<(), OptimError> {
        Ok(())
    }

    fn failed(
        &mut self,
        _: &mut T,
        _: &EpisodeSpec,
        _: Running,
        _: (),
        error: RolloutError,
    ) -> Result<Option<(Running, ())>, RolloutError> {
        Err(error)
    }
}

/// `eval.json`: the summary and every trial, written atomically.
///
/// # Errors
/// The file cannot be written.
pub fn write_results(
    path: &std::path::Path,
    summary: &EvalSummary,
    trials: &[Trial],
) -> std::io::Result<()> {
    let json = serde_json::json!({ "summary": summary, "trials": trials });
    let text = serde_json::to_string_pretty(&json).unwrap_or_default();
    crate::checkpoint::write_atomic(path, text.as_bytes())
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
    let over_trials = |f: fn(&EpisodeResult) -> Option<f64>| {
        let values: Vec<f64> = trials.iter().filter_map(|t| f(&t.result)).collect();
        (!values.is_empty()).then(|| values.iter().sum::<f64>() / values.len() as f64)
    };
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
        mean_min_mover_gap: over_trials(|r| r.min_mover_gap),
        mean_discomfort: over_trials(|r| r.discomfort),
    }
}

impl EvalSummary {
    /// A readable table.
    pub fn table(&self) -> String {
        let mut out = format!(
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
        );
        if let (Some(gap), Some(discomfort)) = (self.mean_min_mover_gap, self.mean_discomfort) {
            out += &format!(
                "\nAmong movers: smallest gap to one {gap:.3} m (mean over trials), discomfort \
                 {:.1} % of steps within 0.2 m of one.\n",
                100.0 * discomfort
            );
        }
        out
    }
}
