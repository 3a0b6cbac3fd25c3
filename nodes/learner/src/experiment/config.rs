//! The experiment file (`params/experiments/table2.yaml`): which methods, worlds and seeds,
//! the training settings every run shares, and the `--quick` variant.

use std::path::Path;

use serde::{Deserialize, Serialize};
use serde_yaml_ng::{Mapping, Value};

use crate::{agent::Algorithm, config::Profile, config::ReplayKind};

/// One of the paper's four rows.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Method {
    Dqn,
    Ddqn,
    DqnPer,
    DdqnPer,
}

/// Table II as printed: success %, time to goal (s), path length (m).
pub struct PaperRow {
    pub success: f64,
    pub time: f64,
    pub path: f64,
}

impl Method {
    pub const ALL: [Method; 4] = [Method::Dqn, Method::Ddqn, Method::DqnPer, Method::DdqnPer];

    pub fn algorithm(self) -> Algorithm {
        match self {
            Method::Dqn | Method::DqnPer => Algorithm::Dqn,
            Method::Ddqn | Method::DdqnPer => Algorithm::Ddqn,
        }
    }

    pub fn replay(self) -> ReplayKind {
        match self {
            Method::Dqn | Method::Ddqn => ReplayKind::Uniform,
            Method::DqnPer | Method::DdqnPer => ReplayKind::Per,
        }
    }

    pub fn label(self) -> &'static str {
        match self {
            Method::Dqn => "DQN",
            Method::Ddqn => "DDQN",
            Method::DqnPer => "DQN+PER",
            Method::DdqnPer => "DDQN+PER",
        }
    }

    /// The directory name of its runs.
    pub fn key(self) -> &'static str {
        match self {
            Method::Dqn => "dqn",
            Method::Ddqn => "ddqn",
            Method::DqnPer => "dqn_per",
            Method::DdqnPer => "ddqn_per",
        }
    }

    pub fn paper(self) -> PaperRow {
        let (success, time, path) = match self {
            Method::Dqn => (77.0, 18.1, 16.94),
            Method::Ddqn => (84.0, 16.3, 17.35),
            Method::DqnPer => (97.0, 13.4, 15.87),
            Method::DdqnPer => (99.0, 13.9, 15.31),
        };
        PaperRow {
            success,
            time,
            path,
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExperimentConfig {
    /// Results go to `results/<name>/` unless `--output` says otherwise.
    pub name: String,
    /// Base training settings of every run.
    pub profile: Profile,
    pub worlds: Vec<String>,
    pub methods: Vec<Method>,
    /// The methods run on the worlds after the first (default: all of `methods`).
    #[serde(default)]
    pub other_world_methods: Option<Vec<Method>>,
    /// Runs per method and world, seeded `first_seed`, `first_seed + 1`, ….
    pub seeds: u32,
    #[serde(default)]
    pub first_seed: u64,
    /// Evaluation trials per run: the same seeded start/goal pairs for every method.
    pub eval_trials: u32,
    pub eval_seed: u64,
    /// Runs trained at the same time (each on one libtorch thread).
    pub jobs: usize,
    /// Evaluation trials drawn on the trajectory map.
    pub trajectories: u32,
    /// Training parameters over the profile, named as in the learner's parameter files.
    #[serde(default)]
    pub train: Mapping,
    /// Variants of DDQN+PER on the first world, each with one lever changed (an ablation
    /// row per entry, same seeds and evaluation pairs as the main grid).
    #[serde(default)]
    pub ablations: Vec<Ablation>,
    /// Also evaluate the classical baseline (A* + dynamic-window follower) on every world's
    /// evaluation pairs: the row a Nav2 user compares against.
    #[serde(default = "yes")]
    pub baseline: bool,
    /// Also A* + DWA with no map (`learner baseline --mapless`: A* on the lidar's hits so
    /// far, unknown space free): the classical row beside a lidar-only policy.
    #[serde(default)]
    pub baseline_mapless: bool,
    /// Also `A* + DWA, tracked` (movers tracked from the scan and predicted at constant
    /// velocity) on the held-out trials: the classical planner that predicts.
    #[serde(default)]
    pub baseline_tracked: bool,
    /// Also the oracle (told every mover's future) on the held-out trials: the ceiling, each
    /// method's share of it, and its verdict on every trial.
    #[serde(default)]
    pub baseline_oracle: bool,
    /// The oracle's search budget per plan, nodes expanded.
    #[serde(default = "oracle_budget")]
    pub oracle_budget: usize,
    /// Worlds none of the runs trained on (shipped names, files, or `gen:<family>` for a
    /// new world each trial): when given, every run is evaluated on each of these, with
    /// `eval_trials` pairs of `eval_seed`, instead of on its training world.
    #[serde(default)]
    pub held_out: Vec<String>,
    /// Each held-out world is evaluated as trained, then again under each of these
    /// (imperfect sensors and actuation), by the runs and by A* + DWA: a row per world and
    /// condition.
    #[serde(default)]
    pub conditions: Vec<Condition>,
    /// The directory name of the copied best DDQN+PER policy (default `ddqn_per_<world>`).
    #[serde(default)]
    pub policy: Option<String>,
    /// What `--quick` changes.
    #[serde(default)]
    pub quick: Option<QuickConfig>,
}

fn oracle_budget() -> usize {
    200_000
}

fn yes() -> bool {
    true
}

/// A named set of imperfections the held-out worlds are evaluated under.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Condition {
    /// Its row label (letters, digits, _ - .).
    pub name: String,
    pub imperfect: sim_stub::imperfect::Imperfections,
    /// The held-out worlds it applies to (empty: all of them).
    #[serde(default)]
    pub worlds: Vec<String>,
}

/// One held-out evaluation: a world, under a condition (`None`: as trained).
#[derive(Clone, Copy, Debug)]
pub struct HeldOutCase<'a> {
    pub world: &'a str,
    pub condition: Option<&'a Condition>,
}

impl HeldOutCase<'_> {
    pub fn condition_name(&self) -> &str {
        self.condition.map_or("", |c| c.name.as_str())
    }

    /// The condition's imperfections (`None`: the training settings' own).
    pub fn imperfect(&self) -> Option<sim_stub::imperfect::Imperfections> {
        self.condition.map(|c| c.imperfect.clone())
    }
}

/// One ablation row: DDQN+PER with `train` laid over the experiment's `train`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Ablation {
    /// Its directory and row name (letters, digits, _ - .).
    pub name: String,
    /// What it changes, for the table.
    pub description: String,
    pub train: Mapping,
    /// The lever acts at deployment only (`train` may then set only [`DEPLOY_KEYS`]): no
    /// training of its own, each seed's policy is the main DDQN+PER run's, evaluated with
    /// `train` laid over the settings it trained with.
    #[serde(default)]
    pub deploy_only: bool,
}

/// What a deploy-only ablation may change: what acts on a trained policy's choices or
/// inputs without changing the network (the shield, the scan filter, the mover tracker).
pub const DEPLOY_KEYS: [&str; 3] = ["shield", "scan_filter", "tracker"];

/// `over` laid onto `base`, mappings merged key by key (so `{agent: {n_step: 1}}` keeps the
/// other agent settings).
pub fn merge(base: &mut Mapping, over: &Mapping) {
    for (k, v) in over {
        match (base.get_mut(k), v) {
            (Some(Value::Mapping(b)), Value::Mapping(o)) => merge(b, o),
            _ => {
                base.insert(k.clone(), v.clone());
            }
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct QuickConfig {
    pub seeds: Option<u32>,
    pub eval_trials: Option<u32>,
    pub worlds: Option<Vec<String>>,
    /// Replaces `ablations` (`[]`: none).
    pub ablations: Option<Vec<Ablation>>,
    /// Replaces `held_out`.
    pub held_out: Option<Vec<String>>,
    /// Replaces `conditions` (`[]`: none).
    pub conditions: Option<Vec<Condition>>,
    /// Laid over `train`.
    #[serde(default)]
    pub train: Mapping,
}

impl ExperimentConfig {
    /// # Errors
    /// Unreadable or invalid files, naming the field.
    pub fn from_file(path: &Path) -> Result<Self, String> {
        let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
        let de = serde_yaml_ng::Deserializer::from_str(&text);
        let config: Self = serde_path_to_error::deserialize(de)
            .map_err(|e| format!("{}: `{}`: {}", path.display(), e.path(), e.inner()))?;
        config
            .validate()
            .map_err(|e| format!("{}: {e}", path.display()))?;
        Ok(config)
    }

    /// Every held-out world, first as it is, then under each condition.
    pub fn held_out_cases(&self) -> Vec<HeldOutCase<'_>> {
        self.held_out
            .iter()
            .flat_map(|w| {
                std::iter::once(None)
                    .chain(
                        self.conditions
                            .iter()
                            .filter(move |c| c.worlds.is_empty() || c.worlds.contains(w))
                            .map(Some),
                    )
                    .map(move |condition| HeldOutCase {
                        world: w.as_str(),
                        condition,
                    })
            })
            .collect()
    }

    /// The `--quick` variant (results under `<name>-quick`).
    pub fn quick(mut self) -> Self {
        if let Some(q) = self.quick.take() {
            self.seeds = q.seeds.unwrap_or(self.seeds);
            self.eval_trials = q.eval_trials.unwrap_or(self.eval_trials);
            self.worlds = q.worlds.unwrap_or(self.worlds);
            self.ablations = q.ablations.unwrap_or(self.ablations);
            self.held_out = q.held_out.unwrap_or(self.held_out);
            self.conditions = q.conditions.unwrap_or(self.conditions);
            merge(&mut self.train, &q.train);
        }
        self.name = format!("{}-quick", self.name);
        self
    }

    /// # Errors
    /// The first unusable field, named.
    pub fn validate(&self) -> Result<(), String> {
        let check = |ok: bool, field: &str, why: &str| {
            if ok {
                Ok(())
            } else {
                Err(format!("`{field}`: {why}"))
            }
        };
        let safe = |s: &str| {
            !s.is_empty()
                && s.chars()
                    .all(|c| c.is_ascii_alphanumeric() || matches!(c, '_' | '-' | '.'))
        };
        check(
            safe(&self.name),
            "name",
            "must be a non-empty file name (letters, digits, _ - .)",
        )?;
        check(!self.worlds.is_empty(), "worlds", "must name a world")?;
        // Mover and agent counts (`:movers=<n>`, `:agents=<n>`) may follow any world name.
        let world_name = |w: &str| {
            let mut w = w.strip_suffix(":invisible").unwrap_or(w);
            for key in [":agents=", ":movers="] {
                if let Some((base, n)) = w.rsplit_once(key)
                    && !n.is_empty()
                    && n.bytes().all(|b| b.is_ascii_digit())
                {
                    w = base;
                }
            }
            safe(w) || w.ends_with(".yaml") || w.strip_prefix("gen:").is_some_and(&safe)
        };
        for w in &self.worlds {
            check(
                world_name(w),
                "worlds",
                "entries are shipped world names, gen:<family>[:<seed>] or .yaml paths, each with an optional :movers=<n> and :agents=<n>",
            )?;
        }
        for w in &self.held_out {
            check(
                world_name(w),
                "held_out",
                "entries are shipped world names, gen:<family>[:<seed>] or .yaml paths, each with an optional :movers=<n> and :agents=<n>",
            )?;
        }
        for (i, c) in self.conditions.iter().enumerate() {
            check(
                safe(&c.name),
                &format!("conditions[{i}].name"),
                "must be letters, digits, _ - .",
            )?;
            c.imperfect
                .validate()
                .map_err(|(f, why)| format!("`conditions[{i}].imperfect.{f}`: {why}"))?;
            for w in &c.worlds {
                check(
                    self.held_out.contains(w),
                    &format!("conditions[{i}].worlds"),
                    &format!("{w:?} is not one of the held-out worlds"),
                )?;
            }
        }
        check(
            self.conditions.is_empty() || !self.held_out.is_empty(),
            "conditions",
            "apply to the held-out worlds: give `held_out` too",
        )?;
        if let Some(p) = &self.policy {
            check(
                safe(p),
                "policy",
                "must be a file name (letters, digits, _ - .)",
            )?;
        }
        check(!self.methods.is_empty(), "methods", "must name a method")?;
        check(
            (1..=100).contains(&self.seeds),
            "seeds",
            "must be in 1..=100",
        )?;
        check(
            (1..=100_000).contains(&self.eval_trials),
            "eval_trials",
            "must be in 1..=100000",
        )?;
        check((1..=64).contains(&self.jobs), "jobs", "must be in 1..=64")?;
        check(
            self.trajectories <= self.eval_trials,
            "trajectories",
            "must not exceed eval_trials",
        )?;
        let mut names = std::collections::HashSet::new();
        for a in &self.ablations {
            check(
                safe(&a.name) && names.insert(a.name.clone()),
                "ablations.name",
                "must be distinct file names (letters, digits, _ - .)",
            )?;
            if a.deploy_only {
                let key = a.train.keys().find_map(|k| {
                    let k = k.as_str().unwrap_or_default();
                    (!DEPLOY_KEYS.contains(&k)).then(|| k.to_string())
                });
                check(
                    key.is_none(),
                    "ablations.train",
                    &format!(
                        "of a deploy-only ablation may set only {} (not {:?}: it would \
                         change what the policy was trained as)",
                        DEPLOY_KEYS.join(", "),
                        key.unwrap_or_default()
                    ),
                )?;
            }
        }
        for key in ["world", "seed", "agent.algorithm", "replay", "transport"] {
            let top = key.split('.').next().unwrap_or(key);
            let set = match self.train.get(top) {
                Some(Value::Mapping(m)) if key.contains('.') => {
                    m.contains_key(key.split('.').nth(1).unwrap_or_default())
                }
                Some(_) => !key.contains('.'),
                None => false,
            };
            check(
                !set,
                &format!("train.{key}"),
                "is set per run by the experiment",
            )?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<ExperimentConfig, String> {
        // A file per call: tests run in parallel, and texts of one length are common.
        static CALLS: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
        let n = CALLS.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let path = std::env::temp_dir().join(format!("pernav-exp-{}-{n}.yaml", std::process::id()));
        std::fs::write(&path, text).unwrap();
        let r = ExperimentConfig::from_file(&path);
        let _ = std::fs::remove_file(&path);
        r
    }

    const GOOD: &str = "name: t\nprofile: tuned\nworlds: [corridor]\nmethods: [dqn, ddqn_per]\n\
        seeds: 2\neval_trials: 10\neval_seed: 1\njobs: 1\ntrajectories: 2\n\
        train: {episodes: 20}\nquick: {seeds: 1, train: {episodes: 5}}\n";

    #[test]
    fn the_shipped_file_parses() {
        let path =
            Path::new(env!("CARGO_MANIFEST_DIR")).join("../../params/experiments/table2.yaml");
        let c = ExperimentConfig::from_file(&path).unwrap();
        assert_eq!(c.methods, Method::ALL);
        assert!(c.clone().quick().name.ends_with("-quick"));
    }

    #[test]
    fn every_shipped_experiment_resolves_every_run() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../params/experiments");
        let files = std::fs::read_dir(dir.join("tuning"))
            .unwrap()
            .chain(std::fs::read_dir(dir.join("probes")).unwrap())
            .map(|e| e.unwrap().path())
            .chain([
                dir.join("table2.yaml"),
                dir.join("generalisation.yaml"),
                dir.join("generalisation_400k.yaml"),
                dir.join("movers.yaml"),
                dir.join("mapless.yaml"),
            ]);
        for path in files {
            let c = ExperimentConfig::from_file(&path).unwrap();
            for id in crate::experiment::plan(&c) {
                let t = crate::experiment::train_config(&c, &id)
                    .unwrap_or_else(|e| panic!("{}: {id:?}: {e}", path.display()));
                // The tuning probes ran against the profile before session 8: their base
                // rows say so themselves, so they still mean what they meant.
                if path.parent().is_some_and(|p| p.ends_with("tuning")) && id.variant.is_empty() {
                    assert_eq!(t.actions.len(), 25, "{}", path.display());
                    assert!(!t.shield.greedy && !t.shield.training, "{}", path.display());
                }
            }
        }
    }

    #[test]
    fn a_condition_applies_to_the_worlds_it_names() {
        let text = GOOD.replace(
            "jobs: 1",
            "jobs: 1\nheld_out: [paper, empty]\nconditions:\n  - {name: noisy, imperfect: {lidar_bias: 0.01}, worlds: [empty]}\n  - {name: late, imperfect: {command_latency: 1}}",
        );
        let c = parse(&text).unwrap();
        let cases: Vec<(String, String)> = c
            .held_out_cases()
            .into_iter()
            .map(|k| (k.world.to_string(), k.condition_name().to_string()))
            .collect();
        let cases: Vec<(&str, &str)> = cases
            .iter()
            .map(|(w, k)| (w.as_str(), k.as_str()))
            .collect();
        assert_eq!(
            cases,
            [
                ("paper", ""),
                ("paper", "late"),
                ("empty", ""),
                ("empty", "noisy"),
                ("empty", "late")
            ]
        );
        let e = parse(&text.replace("worlds: [empty]", "worlds: [rooms]")).unwrap_err();
        assert!(e.contains("conditions[0].worlds"), "{e}");
    }

    #[test]
    fn quick_lays_its_values_over() {
        let c = parse(GOOD).unwrap().quick();
        assert_eq!((c.seeds, c.name.as_str()), (1, "t-quick"));
        assert_eq!(c.train.get("episodes"), Some(&Value::from(5)));
    }

    #[test]
    fn bad_fields_are_named() {
        let e = parse(&GOOD.replace("seeds: 2", "seeds: 0")).unwrap_err();
        assert!(e.contains("`seeds`"), "{e}");
        let e =
            parse(&GOOD.replace("methods: [dqn, ddqn_per]", "methods: [dqn, a2c]")).unwrap_err();
        assert!(e.contains("methods"), "{e}");
        let e = parse(&GOOD.replace("jobs: 1", "jobs: 1\ncolour: red")).unwrap_err();
        assert!(e.contains("colour"), "{e}");
        let e = parse(&GOOD.replace("{episodes: 20}", "{episodes: 20, seed: 4}")).unwrap_err();
        assert!(e.contains("train.seed"), "{e}");
        let e = parse(&GOOD.replace("name: t", "name: ../x")).unwrap_err();
        assert!(e.contains("`name`"), "{e}");
    }
}
