//! `learner experiment`: the paper's Table II and Fig. 3 — every method × world × seed
//! trained in-process with the same budget, evaluated on the same seeded start/goal pairs,
//! then summarised with the statistics the paper lacks.
//!
//! Each run lives in `<runs>/<world>/<method>/seed<k>/`; its `result.json` marks it done,
//! so an interrupted experiment skips finished runs and resumes unfinished ones from their
//! last checkpoint.

pub mod config;
pub mod plots;
pub mod report;
pub mod stats;
pub mod write;

use std::{
    collections::VecDeque,
    path::{Path, PathBuf},
    sync::Mutex,
};

use serde::{Deserialize, Serialize};
use serde_yaml_ng::Value;

pub use config::{ExperimentConfig, Method};

use crate::{
    checkpoint,
    config::TrainConfig,
    eval::{self, EvalSummary, Trial},
    run::barn,
    train::{EpisodeMetrics, Trainer},
};

#[derive(Debug, thiserror::Error)]
pub enum ExperimentError {
    #[error("run {run}: {reason}")]
    Run { run: String, reason: String },
    #[error("{path}: {reason}")]
    Io { path: PathBuf, reason: String },
    #[error("{failed} of {total} runs failed (first: {first})")]
    Failed {
        failed: usize,
        total: usize,
        first: String,
    },
}

/// One training run of the grid.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunId {
    pub world: String,
    pub method: Method,
    pub seed: u64,
    /// The ablation this run belongs to (empty: the main grid).
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub variant: String,
}

impl RunId {
    /// `<method>` or `<method>-<ablation>`.
    pub fn key(&self) -> String {
        if self.variant.is_empty() {
            self.method.key().to_string()
        } else {
            format!("{}-{}", self.method.key(), self.variant)
        }
    }

    pub fn dir(&self, runs: &Path) -> PathBuf {
        runs.join(world_key(&self.world))
            .join(self.key())
            .join(format!("seed{}", self.seed))
    }
}

impl std::fmt::Display for RunId {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{}/{}/seed{}",
            world_key(&self.world),
            self.key(),
            self.seed
        )
    }
}

/// A world's directory name: its file stem (`gen:mix` → `gen_mix`).
pub fn world_key(world: &str) -> String {
    Path::new(world)
        .file_stem()
        .map_or_else(|| world.to_string(), |s| s.to_string_lossy().into_owned())
        .replace(':', "_")
}

/// A run's evaluation on one held-out world.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct HeldOut {
    pub summary: EvalSummary,
    pub time: barn::TimeScore,
    /// Of the summary's collisions, those with a mover.
    #[serde(default)]
    pub mover_collisions: u32,
    /// The condition it was evaluated under (empty: the perfect robot).
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub condition: String,
    /// The first `trajectories` trials with their driven paths (fixed worlds only: a
    /// generated family's trials are each on another world).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub paths: Vec<Trial>,
    /// How each trial ended, in trial order (`None`: not ended; the oracle's verdicts are
    /// set against these).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub outcomes: Vec<Option<crate::env::Outcome>>,
    /// The oracle's verdict on each trial (the oracle's row only).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub oracle: Vec<crate::oracle::OracleTrial>,
}

/// What a finished run leaves behind (`result.json`): everything the report needs.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct RunResult {
    pub id: RunId,
    /// Which policy was evaluated: `best` (highest validation success) or `checkpoint`.
    pub policy: String,
    pub summary: EvalSummary,
    pub trials: Vec<Trial>,
    /// Per training episode, in the order they finished.
    pub returns: Vec<f64>,
    pub successes: Vec<bool>,
    /// Environment steps when each episode finished (Fig. 3's x-axis).
    #[serde(default)]
    pub episode_steps: Vec<u64>,
    /// Validation rows: (episode, env steps, success %, wall seconds).
    pub validation: Vec<(u32, u64, f64, f64)>,
    pub env_steps: u64,
    pub train_seconds: f64,
    /// On each of the experiment's `held_out` worlds (empty: none given).
    #[serde(default)]
    pub held_out: Vec<HeldOut>,
}

/// The grid of runs, world-major, so a partial experiment has whole worlds first.
pub fn plan(config: &ExperimentConfig) -> Vec<RunId> {
    let mut runs = vec![];
    for (w, world) in config.worlds.iter().enumerate() {
        let methods = match &config.other_world_methods {
            Some(m) if w > 0 => m,
            _ => &config.methods,
        };
        for seed in config.first_seed..config.first_seed + u64::from(config.seeds) {
            for &method in methods {
                runs.push(RunId {
                    world: world.clone(),
                    method,
                    seed,
                    variant: String::new(),
                });
            }
        }
    }
    if let Some(world) = config.worlds.first() {
        for a in &config.ablations {
            for seed in config.first_seed..config.first_seed + u64::from(config.seeds) {
                runs.push(RunId {
                    world: world.clone(),
                    method: Method::DdqnPer,
                    seed,
                    variant: a.name.clone(),
                });
            }
        }
    }
    runs
}

/// The training configuration of one run: profile, then the experiment's `train`, then
/// the run's world, method and seed.
///
/// # Errors
/// Parameters the learner refuses, naming the field.
pub fn train_config(config: &ExperimentConfig, id: &RunId) -> Result<TrainConfig, String> {
    let mut train = config.train.clone();
    if !id.variant.is_empty() {
        let ablation = config
            .ablations
            .iter()
            .find(|a| a.name == id.variant)
            .ok_or_else(|| format!("no ablation named {:?}", id.variant))?;
        config::merge(&mut train, &ablation.train);
    }
    let mut params = pernav_node::Parameters::new().over(Value::Mapping(train));
    let set = |p: &mut pernav_node::Parameters, k: &str, v: Value| {
        let text = serde_yaml_ng::to_string(&v).map_err(|e| e.to_string())?;
        p.set_override(k, text.trim()).map_err(|e| e.to_string())
    };
    set(&mut params, "world", Value::String(id.world.clone()))?;
    set(&mut params, "seed", Value::from(id.seed))?;
    let algorithm = serde_yaml_ng::to_value(id.method.algorithm()).map_err(|e| e.to_string())?;
    set(&mut params, "agent.algorithm", algorithm)?;
    let replay = serde_yaml_ng::to_value(id.method.replay()).map_err(|e| e.to_string())?;
    set(&mut params, "replay", replay)?;
    set(&mut params, "transport", Value::String("inproc".into()))?;
    TrainConfig::from_params(config.profile, &params)
}

fn run_err(id: &RunId) -> impl Fn(&dyn std::fmt::Display) -> ExperimentError + '_ {
    move |e| ExperimentError::Run {
        run: id.to_string(),
        reason: e.to_string(),
    }
}

/// The settings a policy is evaluated with on the held-out `world`: the world, and where
/// it has no one file (a generated family, a new world every trial) the route from the map
/// the in-process simulator rasterises, as a robot's would come from its `/map`.
pub(crate) fn held_out_config(trained: &TrainConfig, world: &str) -> TrainConfig {
    let mut eval = trained.clone();
    eval.world = world.to_string();
    if sim_stub::world::WorldSource::is_per_episode(world)
        && eval.route.source == crate::env::RouteSource::World
    {
        eval.route.source = crate::env::RouteSource::Map;
    }
    eval
}

/// The robot every row meets on a held-out world without a condition: the experiment's own
/// `train.imperfect`, not the run's. An ablation that trains on an imperfect robot is still
/// evaluated on the same robot and trials as every other row and as A* + DWA.
pub(crate) fn evaluation_imperfections(
    config: &ExperimentConfig,
    id: &RunId,
) -> Result<sim_stub::imperfect::Imperfections, String> {
    let base = RunId {
        variant: String::new(),
        ..id.clone()
    };
    Ok(train_config(config, &base)?.imperfect)
}

/// The ablation `id` belongs to, if it is a deploy-only one.
fn deploy_only<'a>(config: &'a ExperimentConfig, id: &RunId) -> Option<&'a config::Ablation> {
    config
        .ablations
        .iter()
        .find(|a| a.name == id.variant && a.deploy_only)
}

/// Trains (or resumes) and evaluates one run; returns what `result.json` holds. A
/// deploy-only ablation's run trains nothing: it evaluates the main run's policy of its
/// seed (which must have finished) with the lever laid over.
///
/// # Errors
/// Training, checkpoint or evaluation failures, naming the run.
pub fn run_one(
    config: &ExperimentConfig,
    id: &RunId,
    runs: &Path,
) -> Result<RunResult, ExperimentError> {
    let err = run_err(id);
    let dir = id.dir(runs);
    let done = dir.join("result.json");
    let cached = std::fs::read_to_string(&done)
        .ok()
        .and_then(|text| serde_json::from_str::<RunResult>(&text).ok());
    if let Some(result) = cached {
        if evaluated_as(&result, config) {
            tracing::info!(run = %id, "already finished");
            return Ok(result);
        }
        if deploy_only(config, id).is_none() {
            // Trained, but evaluated on other pairs or worlds than the file now gives:
            // evaluated again, the training kept.
            tracing::info!(run = %id, "evaluating again (the evaluation settings changed)");
            let (agent, trained) =
                checkpoint::load_agent(&dir.join(&result.policy), tch::Device::Cpu)
                    .map_err(|e| err(&e))?;
            let train = train_config(config, id).map_err(|e| err(&e))?;
            if trained != train {
                return Err(err(&trained_otherwise(&dir)));
            }
            let (held_out, summary, trials) =
                evaluate_policy(config, id, &agent, trained, &train).map_err(|e| err(&e))?;
            let result = RunResult {
                summary,
                trials,
                held_out,
                ..result
            };
            save(&done, &result).map_err(|e| err(&e))?;
            return Ok(result);
        }
    }
    if deploy_only(config, id).is_some() {
        return deploy_one(config, id, runs);
    }
    let train = train_config(config, id).map_err(|e| err(&e))?;
    let ckpt = dir.join("checkpoint");
    let mut trainer = if ckpt.join("state.json").exists() {
        let t = Trainer::resume(&ckpt).map_err(|e| err(&e))?;
        if t.config != train {
            return Err(err(&trained_otherwise(&dir)));
        }
        tracing::info!(run = %id, episode = t.episode, "resuming");
        t
    } else {
        Trainer::new(train.clone()).map_err(|e| err(&e))?
    };
    let mut envs = train.inproc_envs().map_err(|e| err(&e))?;
    std::fs::create_dir_all(&dir).map_err(|e| err(&e))?;
    checkpoint::write_atomic(
        &dir.join("config.yaml"),
        serde_yaml_ng::to_string(&train)
            .map_err(|e| err(&e))?
            .as_bytes(),
    )
    .map_err(|e| err(&e))?;
    trainer
        .train(&mut envs, &dir, |_| {})
        .map_err(|e| err(&e))?;
    let train_seconds = trainer.wall_time();
    let env_steps = trainer.env_steps;
    drop(trainer);
    drop(envs);

    let best = dir.join("best");
    let policy = if best.join("state.json").exists() {
        "best"
    } else {
        "checkpoint"
    };
    let (agent, trained) =
        checkpoint::load_agent(&dir.join(policy), tch::Device::Cpu).map_err(|e| err(&e))?;
    let (held_out, summary, trials) =
        evaluate_policy(config, id, &agent, trained, &train).map_err(|e| err(&e))?;
    let (returns, successes, episode_steps) =
        read_metrics(&dir.join("metrics.csv")).map_err(|e| err(&e))?;
    let validation = read_validation(&dir.join("validation.csv")).map_err(|e| err(&e))?;
    let result = RunResult {
        id: id.clone(),
        policy: policy.into(),
        summary,
        trials,
        returns,
        successes,
        episode_steps,
        validation,
        env_steps,
        train_seconds,
        held_out,
    };
    save(&done, &result).map_err(|e| err(&e))?;
    Ok(result)
}

/// `result.json`, written atomically (it marks the run done).
fn save(done: &Path, result: &RunResult) -> Result<(), String> {
    let json = serde_json::to_vec(result).map_err(|e| e.to_string())?;
    checkpoint::write_atomic(done, &json).map_err(|e| e.to_string())
}

/// Why a run directory's training cannot be used for the file as it is now.
fn trained_otherwise(dir: &Path) -> String {
    format!(
        "{} was trained with other settings than the experiment file now gives; delete it or \
         choose another --runs directory",
        dir.display()
    )
}

/// Whether `result` was evaluated on the pairs and held-out cases `config` gives now.
fn evaluated_as(result: &RunResult, config: &ExperimentConfig) -> bool {
    let cases = config.held_out_cases();
    result.summary.seed == config.eval_seed
        && result.summary.trials == config.eval_trials
        && result.held_out.len() == cases.len()
        && result
            .held_out
            .iter()
            .zip(&cases)
            .all(|(h, c)| h.summary.world == c.world && h.condition == c.condition_name())
}

/// A deploy-only ablation's run: the main run's policy of the same seed, evaluated with
/// the lever laid over the settings it trained with; its training record is the main
/// run's (the same training).
fn deploy_one(
    config: &ExperimentConfig,
    id: &RunId,
    runs: &Path,
) -> Result<RunResult, ExperimentError> {
    let err = run_err(id);
    let main = RunId {
        variant: String::new(),
        ..id.clone()
    };
    let main_done = main.dir(runs).join("result.json");
    let main_result: RunResult = std::fs::read_to_string(&main_done)
        .map_err(|e| e.to_string())
        .and_then(|t| serde_json::from_str(&t).map_err(|e| e.to_string()))
        .map_err(|e| {
            err(&format!(
                "a deploy-only ablation evaluates the main run's policy, and {} is not \
                 readable: {e}",
                main_done.display()
            ))
        })?;
    let (agent, trained) =
        checkpoint::load_agent(&main.dir(runs).join(&main_result.policy), tch::Device::Cpu)
            .map_err(|e| err(&e))?;
    // The settings it trained with, then the lever: the ablation's `train` over the main
    // run's settings, which it may change only in what acts at deployment.
    let train = train_config(config, id).map_err(|e| err(&e))?;
    let trained = TrainConfig {
        shield: train.shield.clone(),
        scan_filter: train.scan_filter.clone(),
        tracker: train.tracker.clone(),
        ..trained
    };
    let (held_out, summary, trials) =
        evaluate_policy(config, id, &agent, trained, &train).map_err(|e| err(&e))?;
    let result = RunResult {
        id: id.clone(),
        summary,
        trials,
        held_out,
        ..main_result
    };
    let dir = id.dir(runs);
    std::fs::create_dir_all(&dir).map_err(|e| err(&e))?;
    save(&dir.join("result.json"), &result).map_err(|e| err(&e))?;
    Ok(result)
}

/// A trained policy on every held-out case, then on its training world (`train`'s world
/// and robot): what a run's result reports.
fn evaluate_policy(
    config: &ExperimentConfig,
    id: &RunId,
    agent: &crate::agent::Agent,
    trained: TrainConfig,
    train: &TrainConfig,
) -> Result<(Vec<HeldOut>, EvalSummary, Vec<Trial>), String> {
    let robot = evaluation_imperfections(config, id)?;
    let mut held_out = vec![];
    for case in config.held_out_cases() {
        let world = case.world;
        let mut eval_config = held_out_config(&trained, world);
        eval_config.imperfect = case.imperfect().unwrap_or_else(|| robot.clone());
        let mut envs = eval_config.inproc_envs().map_err(|e| e.to_string())?;
        // Paths for the figures: fixed worlds, as trained.
        let fixed =
            !sim_stub::world::WorldSource::is_per_episode(world) && case.condition.is_none();
        let record = if fixed { config.trajectories } else { 0 };
        let (summary, trials) = eval::evaluate(
            agent,
            &eval_config,
            &mut envs,
            config.eval_trials,
            config.eval_seed,
            record,
            |_| {},
        )
        .map_err(|e| e.to_string())?;
        let routes = shortest_routes(&eval_config, config.eval_trials, config.eval_seed)?;
        let time = barn::time_score(&trials, &routes, eval_config.actions.top_speed());
        let mover_collisions = crate::failures::mover_collisions(
            world,
            &trials,
            eval_config.reward.collision_distance,
        )?;
        tracing::info!(run = %id, world, success = summary.success_rate, time = summary.mean_time, "held out");
        let paths = trials
            .iter()
            .filter(|t| !t.result.path.is_empty())
            .cloned()
            .collect();
        held_out.push(HeldOut {
            summary,
            time,
            mover_collisions,
            condition: case.condition_name().to_string(),
            paths,
            outcomes: trials.iter().map(|t| t.result.outcome).collect(),
            oracle: vec![],
        });
    }
    let mut eval_config = trained;
    eval_config.world = train.world.clone();
    eval_config.imperfect = train.imperfect.clone();
    let mut envs = train.inproc_envs().map_err(|e| e.to_string())?;
    let (summary, trials) = eval::evaluate(
        agent,
        &eval_config,
        &mut envs,
        config.eval_trials,
        config.eval_seed,
        config.trajectories,
        |_| {},
    )
    .map_err(|e| e.to_string())?;
    Ok((held_out, summary, trials))
}

/// [`barn::shortest_routes`], computed once per world and pairs for all runs.
///
/// # Errors
/// The world cannot be loaded.
pub fn shortest_routes(config: &TrainConfig, trials: u32, seed: u64) -> Result<Vec<f64>, String> {
    type Cache = Mutex<std::collections::HashMap<(String, u32, u64), std::sync::Arc<Vec<f64>>>>;
    static CACHE: std::sync::OnceLock<Cache> = std::sync::OnceLock::new();
    let cache = CACHE.get_or_init(Default::default);
    let key = (config.world.clone(), trials, seed);
    if let Some(r) = cache.lock().ok().and_then(|c| c.get(&key).cloned()) {
        return Ok(r.to_vec());
    }
    let routes = barn::shortest_routes(config, trials, seed)?;
    if let Ok(mut c) = cache.lock() {
        c.insert(key, std::sync::Arc::new(routes.clone()));
    }
    Ok(routes)
}

type Curves = (Vec<f64>, Vec<bool>, Vec<u64>);

fn read_metrics(path: &Path) -> Result<Curves, String> {
    let mut reader =
        csv::Reader::from_path(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let (mut returns, mut successes, mut steps) = (vec![], vec![], vec![]);
    for row in reader.deserialize::<EpisodeMetrics>() {
        let m = row.map_err(|e| format!("{}: {e}", path.display()))?;
        returns.push(m.episode_return);
        successes.push(m.outcome == crate::env::Outcome::Goal);
        steps.push(m.env_steps);
    }
    Ok((returns, successes, steps))
}

fn read_validation(path: &Path) -> Result<Vec<(u32, u64, f64, f64)>, String> {
    if !path.exists() {
        return Ok(vec![]);
    }
    let mut reader =
        csv::Reader::from_path(path).map_err(|e| format!("{}: {e}", path.display()))?;
    reader
        .deserialize::<(u32, u64, f64, f64)>()
        .map(|r| r.map_err(|e| format!("{}: {e}", path.display())))
        .collect()
}

/// Runs the whole grid with `config.jobs` workers; finished runs are read back, not rerun.
/// `on_done` sees each run as it finishes (index, total).
///
/// # Errors
/// Any run failed (the others still complete and keep their results).
pub fn run_all(
    config: &ExperimentConfig,
    runs: &Path,
    on_done: impl Fn(&RunId, usize, usize) + Sync,
) -> Result<Vec<RunResult>, ExperimentError> {
    let plan = plan(config);
    let total = plan.len();
    for id in &plan {
        // Refuse a bad grid before any training starts: every run's settings, and every
        // held-out world its policy will be evaluated on (a generated family needs the
        // route from the map, not a world file).
        let train = train_config(config, id).map_err(|e| run_err(id)(&e))?;
        for case in config.held_out_cases() {
            let eval = held_out_config(&train, case.world);
            crate::run::planner::RoutePlanner::new(&eval)
                .map_err(|e| run_err(id)(&format!("held-out world {:?}: {e}", case.world)))?;
        }
    }
    // Deploy-only ablations evaluate the main runs' policies: they go once those are done.
    let (later, first): (Vec<_>, Vec<_>) = plan
        .iter()
        .enumerate()
        .partition(|(_, id)| deploy_only(config, id).is_some());
    let results: Mutex<Vec<(usize, Result<RunResult, ExperimentError>)>> = Mutex::new(vec![]);
    let finished = std::sync::atomic::AtomicUsize::new(0);
    for phase in [first, later] {
        let queue = Mutex::new(phase.into_iter().collect::<VecDeque<_>>());
        std::thread::scope(|scope| {
            for _ in 0..config.jobs.min(total) {
                scope.spawn(|| {
                    loop {
                        let next = queue.lock().map(|mut q| q.pop_front()).unwrap_or(None);
                        let Some((index, id)) = next else { break };
                        let result = run_one(config, id, runs);
                        if let Err(e) = &result {
                            tracing::error!("{e}");
                        }
                        let n = finished.fetch_add(1, std::sync::atomic::Ordering::SeqCst) + 1;
                        on_done(id, n, total);
                        if let Ok(mut r) = results.lock() {
                            r.push((index, result));
                        }
                    }
                });
            }
        });
    }
    let mut results = results.into_inner().unwrap_or_default();
    results.sort_by_key(|(i, _)| *i);
    let failed: Vec<String> = results
        .iter()
        .filter_map(|(_, r)| r.as_ref().err().map(ToString::to_string))
        .collect();
    if let Some(first) = failed.first() {
        return Err(ExperimentError::Failed {
            failed: failed.len(),
            total,
            first: first.clone(),
        });
    }
    Ok(results.into_iter().filter_map(|(_, r)| r.ok()).collect())
}

/// The whole experiment: every run (finished ones read back), then the classical
/// baseline, the tables, figures and the best policy written to `output`; returns the
/// table's markdown. `on_done` sees each run as it finishes (index, total).
///
/// # Errors
/// A run failed, or an output could not be written.
pub fn run(
    config: &ExperimentConfig,
    runs: &Path,
    output: &Path,
    command: String,
    on_done: impl Fn(&RunId, usize, usize) + Sync,
) -> Result<String, ExperimentError> {
    let started = std::time::Instant::now();
    // The code that trains is the code at the start (the tree may move on during a long run).
    let revision = write::git_revision();
    std::fs::create_dir_all(output).map_err(|e| ExperimentError::Io {
        path: output.to_path_buf(),
        reason: e.to_string(),
    })?;
    let results = run_all(config, runs, on_done)?;
    let meta = write::Meta {
        command,
        revision,
        date: chrono::Utc::now().format("%Y-%m-%d %H:%M UTC").to_string(),
        wall_seconds: started.elapsed().as_secs_f64(),
    };
    write::results(config, results, meta, runs, output).map_err(|reason| ExperimentError::Io {
        path: output.to_path_buf(),
        reason,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_generated_held_out_world_takes_its_route_from_the_map() {
        let trained = TrainConfig::profile(crate::config::Profile::Tuned);
        assert_eq!(trained.route.source, crate::env::RouteSource::World);
        let on_barn = held_out_config(&trained, "gen:barn");
        assert_eq!(on_barn.world, "gen:barn");
        assert_eq!(on_barn.route.source, crate::env::RouteSource::Map);
        crate::run::planner::RoutePlanner::new(&on_barn).unwrap();
        // A world with one file keeps what the policy trained with.
        let on_paper = held_out_config(&trained, "paper:movers=4");
        assert_eq!(on_paper.route.source, crate::env::RouteSource::World);
        assert_eq!(
            held_out_config(&trained, "gen:barn:7").route.source,
            crate::env::RouteSource::World
        );
    }

    fn experiment_file(text: &str) -> Result<ExperimentConfig, String> {
        let path = std::env::temp_dir().join(format!(
            "pernav-exp-{}-{}.yaml",
            std::process::id(),
            text.len()
        ));
        std::fs::write(&path, text).unwrap();
        let config = ExperimentConfig::from_file(&path);
        let _ = std::fs::remove_file(&path);
        config
    }

    #[test]
    fn a_deploy_only_ablation_evaluates_the_main_policy_and_a_changed_seed_evaluates_again() {
        let text = |seed: u64| {
            format!(
                "name: t\nprofile: tuned\nworlds: [corridor]\nmethods: [ddqn_per]\nseeds: 1\n\
                 eval_trials: 3\neval_seed: {seed}\njobs: 1\ntrajectories: 0\n\
                 held_out: [paper:movers=2]\nbaseline: false\n\
                 train: {{episodes: 2, eval_every: 0}}\n\
                 ablations:\n  - {{name: seeing, description: d, deploy_only: true, \
                 train: {{shield: {{greedy: true, movers: true}}}}}}\n"
            )
        };
        let runs = std::env::temp_dir().join(format!("pernav-deploy-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&runs);
        let config = experiment_file(&text(5)).unwrap();
        let results = run_all(&config, &runs, |_, _, _| {}).unwrap();
        let (main, seeing) = (&results[0], &results[1]);
        assert_eq!(seeing.id.variant, "seeing");
        // No training of its own: the main run's record, and no checkpoint beside it.
        assert!(!seeing.id.dir(&runs).join("checkpoint").exists());
        assert_eq!(seeing.returns, main.returns);
        assert_eq!(seeing.env_steps, main.env_steps);
        assert_eq!(seeing.held_out.len(), 1);
        assert_eq!(seeing.held_out[0].summary.world, "paper:movers=2");
        // Another eval seed: both evaluated again on it, the training kept.
        let config = experiment_file(&text(6)).unwrap();
        let again = run_all(&config, &runs, |_, _, _| {}).unwrap();
        assert_eq!(again[0].summary.seed, 6);
        assert_eq!(again[1].held_out[0].summary.seed, 6);
        assert_eq!(again[0].train_seconds, main.train_seconds);
        assert_eq!(again[0].returns, main.returns);
        let _ = std::fs::remove_dir_all(&runs);
        // A lever that would change what the policy is cannot be deploy-only.
        let bad = text(5).replace(
            "shield: {greedy: true, movers: true}",
            "observation: {history: 8}",
        );
        let e = experiment_file(&bad).unwrap_err();
        assert!(
            e.contains("ablations.train") && e.contains("observation"),
            "{e}"
        );
    }

    #[test]
    fn an_ablation_trained_on_a_late_robot_is_evaluated_on_the_experiments_robot() {
        let path = std::env::temp_dir().join(format!("pernav-late-{}.yaml", std::process::id()));
        std::fs::write(
            &path,
            "name: t\nprofile: tuned\nworlds: [corridor]\nmethods: [ddqn_per]\nseeds: 1\n\
             eval_trials: 4\neval_seed: 1\njobs: 1\ntrajectories: 0\nheld_out: [empty]\n\
             train: {episodes: 2, imperfect: {lidar_bias: 0.01}}\n\
             ablations:\n  - {name: late, description: d, train: {imperfect: {command_latency: 2}}}\n",
        )
        .unwrap();
        let config = ExperimentConfig::from_file(&path);
        let _ = std::fs::remove_file(&path);
        let config = config.unwrap();
        let late = RunId {
            world: "corridor".into(),
            method: Method::DdqnPer,
            seed: 0,
            variant: "late".into(),
        };
        // Trained late and biased (the ablation's map is laid over the experiment's) ...
        let trained = train_config(&config, &late).unwrap().imperfect;
        assert_eq!((trained.command_latency, trained.lidar_bias), (2, 0.01));
        // ... and evaluated, like every row, on the experiment's robot: biased, on time.
        let robot = evaluation_imperfections(&config, &late).unwrap();
        assert_eq!((robot.command_latency, robot.lidar_bias), (0, 0.01));
    }
}
