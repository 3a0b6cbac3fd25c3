//! From finished runs to `table2.md` and `results.json`: Table II rows with 95 % bootstrap
//! intervals over seeds beside the paper's numbers, rliable-style effect sizes (PER against
//! uniform, DDQN against DQN), and the wall time DDQN+PER needs to reach 95 % success.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use super::{
    ExperimentConfig, Method, RunResult,
    stats::{self, Estimate},
    world_key,
};

/// One row of Table II.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct MethodSummary {
    pub world: String,
    pub method: Method,
    /// The ablation (empty: the main grid) and what it changes.
    #[serde(default)]
    pub variant: String,
    #[serde(default)]
    pub description: String,
    pub seeds: Vec<u64>,
    /// Success % of each seed's run.
    pub success: Vec<f64>,
    /// Mean over seeds with a 95 % bootstrap interval.
    pub success_mean: Estimate,
    pub success_iqm: f64,
    /// Means over seeds of each run's mean over its successful trials (NaN: none).
    pub time_to_goal: f64,
    pub path_length: f64,
    /// Per run, mean over seeds.
    pub collisions: f64,
    pub timeouts: f64,
    pub env_steps: f64,
    pub train_seconds: f64,
    /// Runs whose validation reached 95 %, and the median wall minutes and environment
    /// steps to it over those runs.
    #[serde(default)]
    pub reached_95: usize,
    #[serde(default)]
    pub median_minutes_to_95: f64,
    #[serde(default)]
    pub median_steps_to_95: f64,
}

/// A method's runs on one held-out world: success, time, and time against the optimum.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct HeldOutRow {
    pub world: String,
    /// The condition of [`super::config::Condition`] (empty: as trained).
    #[serde(default)]
    pub condition: String,
    pub method: Method,
    /// The ablation (empty: the main grid).
    #[serde(default)]
    pub variant: String,
    pub seeds: Vec<u64>,
    /// Success % of each seed's run.
    pub success: Vec<f64>,
    pub success_mean: Estimate,
    /// Means over seeds of each run's mean over its successful trials.
    pub time_to_goal: f64,
    pub path_length: f64,
    /// Per run, mean over seeds.
    pub collisions: f64,
    /// Of them, with movers (per run, mean over seeds).
    #[serde(default)]
    pub mover_collisions: f64,
    pub timeouts: f64,
    /// Mean over seeds of each run's mean T / OT over its successes.
    pub time_over_optimal: f64,
    /// Mean over seeds of each run's mean BARN score, with a 95 % bootstrap interval.
    pub barn_score: Estimate,
    /// Time over A* + DWA's on the trials both reached, seeds pooled, with a bootstrap
    /// interval over seeds and trials (none: no baseline, or runs without trial times).
    #[serde(default)]
    pub paired_time: Option<Estimate>,
    /// Among movers: the mean over seeds of each run's mean smallest gap to any mover,
    /// metres, and of its share of steps within 0.2 m of one (NaN: no movers).
    #[serde(default = "nan")]
    pub min_mover_gap: f64,
    #[serde(default = "nan")]
    pub discomfort: f64,
}

fn nan() -> f64 {
    f64::NAN
}

/// A method against the ceiling on one held-out world: its success as a share of the
/// oracle's, and where its failures fall by the oracle's verdict on the same trial.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct CeilingRow {
    pub world: String,
    #[serde(default)]
    pub condition: String,
    pub label: String,
    /// Success %, mean over seeds (one run for the rows that are not learned).
    pub success: f64,
    /// Success over the oracle's, %: per seed, mean with a 95 % bootstrap interval.
    pub share: Estimate,
    /// Collisions, % of trials (mean over seeds).
    pub collision_rate: f64,
    /// Failed trials per run where the oracle reached the goal (avoidable), where it showed
    /// none can (unavoidable), and where its search ran out of budget (unknown).
    pub avoidable: f64,
    pub unavoidable: f64,
    pub unknown: f64,
}

/// One trial the main learned row failed in some seed, with the oracle's verdict on it.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct FailedTrial {
    pub world: String,
    pub index: u32,
    /// Seeds whose run failed it, of `seeds`; of them, by collision.
    pub failed: u32,
    pub seeds: u32,
    pub collisions: u32,
    pub oracle: crate::oracle::Verdict,
    /// How `A* + DWA, tracked` ended it (where that row ran).
    pub tracked: Option<crate::env::Outcome>,
}

/// A difference between two groups of runs.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Comparison {
    pub world: String,
    pub name: String,
    /// IQM success % of `a`'s runs minus `b`'s, stratified bootstrap 95 % interval.
    pub iqm_difference: Estimate,
    /// P(a run of `a` beats a run of `b`).
    pub probability_of_improvement: f64,
    pub runs: (usize, usize),
}

/// Wall time of one run to its first validation at or above the target success.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct TimeToTarget {
    pub world: String,
    pub method: Method,
    pub seed: u64,
    pub target: f64,
    /// (episode, env steps, wall seconds), or None if never reached.
    pub reached: Option<(u32, u64, f64)>,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Report {
    pub name: String,
    pub command: String,
    pub revision: String,
    pub date: String,
    pub config: ExperimentConfig,
    /// Wall seconds of this invocation (runs skipped as finished count nothing).
    pub wall_seconds: f64,
    pub methods: Vec<MethodSummary>,
    pub comparisons: Vec<Comparison>,
    pub time_to_95: Vec<TimeToTarget>,
    /// Ablation rows (DDQN+PER, first world, one lever changed) and their IQM difference
    /// from the main DDQN+PER row.
    #[serde(default)]
    pub ablations: Vec<MethodSummary>,
    #[serde(default)]
    pub ablation_effects: Vec<Comparison>,
    /// The classical baseline on each world's evaluation pairs.
    #[serde(default)]
    pub baselines: Vec<crate::eval::EvalSummary>,
    /// Each method on each held-out world (none trained on), and the classical baseline on
    /// the same trials.
    #[serde(default)]
    pub held_out: Vec<HeldOutRow>,
    /// Every row against the oracle's (with `baseline_oracle`), and the main learned row's
    /// failed trials with the oracle's verdicts.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub ceiling: Vec<CeilingRow>,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub failed_trials: Vec<FailedTrial>,
    #[serde(default)]
    pub held_out_baselines: Vec<super::HeldOut>,
    /// A* + DWA with no map (`baseline_mapless`): on each world's pairs, and on the
    /// held-out trials.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub mapless_baselines: Vec<crate::eval::EvalSummary>,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub held_out_mapless: Vec<super::HeldOut>,
    /// `A* + DWA, tracked` (`baseline_tracked`) and the oracle (`baseline_oracle`) on the
    /// held-out trials.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub held_out_tracked: Vec<super::HeldOut>,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub held_out_oracle: Vec<super::HeldOut>,
    /// The action table's top speed, m/s (what OT is driven at).
    #[serde(default)]
    pub top_speed: f64,
    /// Every run's raw numbers.
    pub runs: Vec<RunResult>,
}

fn mean_finite(x: impl Iterator<Item = f64>) -> f64 {
    let v: Vec<f64> = x.filter(|v| v.is_finite()).collect();
    stats::mean(&v)
}

fn group<'a>(runs: &'a [RunResult], world: &str, methods: &[Method]) -> Vec<&'a RunResult> {
    runs.iter()
        .filter(|r| {
            r.id.world == world && methods.contains(&r.id.method) && r.id.variant.is_empty()
        })
        .collect()
}

fn first_at_or_above(r: &RunResult, target: f64) -> Option<(u32, u64, f64)> {
    r.validation
        .iter()
        .find(|v| v.2 >= target)
        .map(|v| (v.0, v.1, v.3))
}

fn median(mut v: Vec<f64>) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// One row over the runs `g` (all of one world, method and variant).
fn row(g: &[&RunResult], description: &str, seed: u64) -> Option<MethodSummary> {
    let first = g.first()?;
    let s = success(g);
    let per_run = |f: fn(&RunResult) -> f64| mean_finite(g.iter().map(|r| f(r)));
    let reached: Vec<(u32, u64, f64)> = g
        .iter()
        .filter_map(|r| first_at_or_above(r, 95.0))
        .collect();
    Some(MethodSummary {
        world: first.id.world.clone(),
        method: first.id.method,
        variant: first.id.variant.clone(),
        description: description.into(),
        seeds: g.iter().map(|r| r.id.seed).collect(),
        success_mean: stats::bootstrap(&s, stats::mean, seed),
        success_iqm: stats::iqm(&s),
        success: s,
        time_to_goal: per_run(|r| r.summary.mean_time),
        path_length: per_run(|r| r.summary.mean_path_length),
        collisions: per_run(|r| f64::from(r.summary.collisions)),
        timeouts: per_run(|r| f64::from(r.summary.timeouts)),
        env_steps: per_run(|r| r.env_steps as f64),
        train_seconds: per_run(|r| r.train_seconds),
        reached_95: reached.len(),
        median_minutes_to_95: median(reached.iter().map(|r| r.2 / 60.0).collect()),
        median_steps_to_95: median(reached.iter().map(|r| r.1 as f64).collect()),
    })
}

fn success(runs: &[&RunResult]) -> Vec<f64> {
    runs.iter().map(|r| r.summary.success_rate).collect()
}

/// The classical baseline's rows, and the top speed its time scores and the learned
/// rows' use.
pub struct Classical {
    /// On each training world's evaluation pairs.
    pub baselines: Vec<crate::eval::EvalSummary>,
    /// On each held-out world's.
    pub held_out_baselines: Vec<super::HeldOut>,
    /// The same two with no map (empty unless `baseline_mapless`).
    pub mapless_baselines: Vec<crate::eval::EvalSummary>,
    pub held_out_mapless: Vec<super::HeldOut>,
    /// `A* + DWA, tracked` and the oracle on each held-out world's trials (empty unless
    /// `baseline_tracked`, `baseline_oracle`).
    pub held_out_tracked: Vec<super::HeldOut>,
    pub held_out_oracle: Vec<super::HeldOut>,
    pub top_speed: f64,
}

pub fn summarize(
    config: &ExperimentConfig,
    runs: Vec<RunResult>,
    command: String,
    revision: String,
    date: String,
    wall_seconds: f64,
    classical: Classical,
) -> Report {
    let Classical {
        baselines,
        held_out_baselines,
        mapless_baselines,
        held_out_mapless,
        held_out_tracked,
        held_out_oracle,
        top_speed,
    } = classical;
    let mut methods = vec![];
    let mut comparisons = vec![];
    let mut time_to_95 = vec![];
    for (w, world) in config.worlds.iter().enumerate() {
        for (m, &method) in config.methods.iter().enumerate() {
            let g = group(&runs, world, &[method]);
            let Some(summary) = row(&g, "", (w * 16 + m) as u64) else {
                continue;
            };
            methods.push(summary);
            for r in &g {
                time_to_95.push(TimeToTarget {
                    world: world.clone(),
                    method,
                    seed: r.id.seed,
                    target: 95.0,
                    reached: first_at_or_above(r, 95.0),
                });
            }
        }
        use Method::*;
        let pairs: [(&str, &[Method], &[Method]); 6] = [
            (
                "PER − uniform (both algorithms)",
                &[DqnPer, DdqnPer],
                &[Dqn, Ddqn],
            ),
            ("DQN+PER − DQN", &[DqnPer], &[Dqn]),
            ("DDQN+PER − DDQN", &[DdqnPer], &[Ddqn]),
            (
                "DDQN − DQN (both replays)",
                &[Ddqn, DdqnPer],
                &[Dqn, DqnPer],
            ),
            ("DDQN − DQN", &[Ddqn], &[Dqn]),
            ("DDQN+PER − DQN+PER", &[DdqnPer], &[DqnPer]),
        ];
        for (i, (name, a, b)) in pairs.into_iter().enumerate() {
            let (a, b) = (
                success(&group(&runs, world, a)),
                success(&group(&runs, world, b)),
            );
            if a.is_empty() || b.is_empty() {
                continue;
            }
            comparisons.push(Comparison {
                world: world.clone(),
                name: name.into(),
                iqm_difference: stats::bootstrap_difference(
                    &a,
                    &b,
                    stats::iqm,
                    1000 + (w * 16 + i) as u64,
                ),
                probability_of_improvement: stats::probability_of_improvement(&a, &b),
                runs: (a.len(), b.len()),
            });
        }
    }
    let mut ablations = vec![];
    let mut ablation_effects = vec![];
    if let Some(world) = config.worlds.first() {
        let main = success(&group(&runs, world, &[Method::DdqnPer]));
        for (i, a) in config.ablations.iter().enumerate() {
            let g: Vec<&RunResult> = runs
                .iter()
                .filter(|r| r.id.world == *world && r.id.variant == a.name)
                .collect();
            let Some(summary) = row(&g, &a.description, 500 + i as u64) else {
                continue;
            };
            if !main.is_empty() {
                ablation_effects.push(Comparison {
                    world: world.clone(),
                    name: format!("{} − DDQN+PER", a.name),
                    iqm_difference: stats::bootstrap_difference(
                        &summary.success,
                        &main,
                        stats::iqm,
                        2000 + i as u64,
                    ),
                    probability_of_improvement: stats::probability_of_improvement(
                        &summary.success,
                        &main,
                    ),
                    runs: (summary.success.len(), main.len()),
                });
            }
            ablations.push(summary);
        }
    }
    let mut held_out = vec![];
    if let Some(world) = config.worlds.first() {
        // The main rows, then each ablation's: what a lever changes off the training world.
        let groups = config.methods.iter().map(|&m| (m, String::new())).chain(
            config
                .ablations
                .iter()
                .map(|a| (Method::DdqnPer, a.name.clone())),
        );
        for (method, variant) in groups {
            for (h, case) in config.held_out_cases().into_iter().enumerate() {
                let (held, condition) = (case.world, case.condition_name());
                let on = seeds_on(&runs, (world, method, &variant), (held, condition));
                if on.is_empty() {
                    continue;
                }
                let per =
                    |f: &dyn Fn(&super::HeldOut) -> f64| mean_finite(on.iter().map(|(_, o)| f(o)));
                let success: Vec<f64> = on.iter().map(|(_, o)| o.summary.success_rate).collect();
                let barn: Vec<f64> = on.iter().map(|(_, o)| o.time.barn_score).collect();
                let paired_time = held_out_baselines
                    .iter()
                    .find(|b| {
                        b.summary.world == held
                            && b.condition == condition
                            && !b.time.times.is_empty()
                    })
                    .map(|b| {
                        let rows: Vec<Vec<Option<f64>>> =
                            on.iter().map(|(_, o)| o.time.times.clone()).collect();
                        stats::paired_time_ratio(&rows, &b.time.times, 5000 + h as u64)
                    })
                    .filter(|e| e.value.is_finite());
                held_out.push(HeldOutRow {
                    world: held.to_string(),
                    condition: condition.to_string(),
                    method,
                    variant: variant.clone(),
                    seeds: on.iter().map(|(s, _)| *s).collect(),
                    success_mean: stats::bootstrap(&success, stats::mean, 3000 + h as u64),
                    success,
                    time_to_goal: per(&|o| o.summary.mean_time),
                    path_length: per(&|o| o.summary.mean_path_length),
                    collisions: per(&|o| f64::from(o.summary.collisions)),
                    mover_collisions: per(&|o| f64::from(o.mover_collisions)),
                    timeouts: per(&|o| f64::from(o.summary.timeouts)),
                    time_over_optimal: per(&|o| o.time.time_over_optimal),
                    barn_score: stats::bootstrap(&barn, stats::mean, 4000 + h as u64),
                    paired_time,
                    min_mover_gap: per(&|o| o.summary.mean_min_mover_gap.unwrap_or(f64::NAN)),
                    discomfort: per(&|o| o.summary.mean_discomfort.unwrap_or(f64::NAN)),
                });
            }
        }
    }
    let (ceiling, failed_trials) = ceiling(
        &runs_held_out(&runs, config),
        [
            ("A* + DWA (classical)", &held_out_baselines),
            (TRACKED, &held_out_tracked),
        ],
        &held_out_oracle,
    );
    Report {
        ceiling,
        failed_trials,
        held_out,
        held_out_baselines,
        held_out_tracked,
        held_out_oracle,
        mapless_baselines,
        held_out_mapless,
        top_speed,
        ablations,
        ablation_effects,
        baselines,
        name: config.name.clone(),
        command,
        revision,
        date,
        config: config.clone(),
        wall_seconds,
        methods,
        comparisons,
        time_to_95,
        runs,
    }
}

/// The label of A* + DWA with no map's rows.
const MAPLESS: &str = "A* + DWA, no map (classical: lidar hits so far)";

/// Each seed's result of `method` (`variant`) trained on `world` on one held-out case.
fn seeds_on<'a>(
    runs: impl IntoIterator<Item = &'a RunResult>,
    (world, method, variant): (&str, Method, &str),
    (held, condition): (&str, &str),
) -> Vec<(u64, &'a super::HeldOut)> {
    runs.into_iter()
        .filter(|r| r.id.world == world && r.id.method == method && r.id.variant == variant)
        .filter_map(|r| {
            let o = r
                .held_out
                .iter()
                .find(|o| o.summary.world == held && o.condition == condition)?;
            Some((r.id.seed, o))
        })
        .collect()
}

/// The main learned row's method: DDQN+PER where the experiment has it, else its first.
fn main_method(config: &ExperimentConfig) -> Option<Method> {
    let mut methods = config.methods.clone();
    methods.sort_by_key(|m| *m != Method::DdqnPer);
    methods.first().copied()
}

/// Each learned row's runs on each held-out case: (label, [(seed, held-out result)]), the
/// main row first.
type Learned<'a> = Vec<(String, Vec<(u64, &'a super::HeldOut)>)>;

fn runs_held_out<'a>(
    runs: &'a [RunResult],
    config: &ExperimentConfig,
) -> Vec<(String, String, Learned<'a>)> {
    let mut out = vec![];
    let Some(world) = config.worlds.first() else {
        return out;
    };
    // The main row first.
    let main = main_method(config);
    let mut groups: Vec<(Method, String)> = main
        .into_iter()
        .chain(config.methods.iter().copied().filter(|m| Some(*m) != main))
        .map(|m| (m, String::new()))
        .collect();
    groups.extend(
        config
            .ablations
            .iter()
            .map(|a| (Method::DdqnPer, a.name.clone())),
    );
    for case in config.held_out_cases() {
        let (held, condition) = (case.world, case.condition_name());
        let mut learned = vec![];
        for (method, variant) in &groups {
            let on = seeds_on(runs, (world, *method, variant), (held, condition));
            if !on.is_empty() {
                let label = if variant.is_empty() {
                    method.label().to_string()
                } else {
                    format!("{} `{variant}`", method.label())
                };
                learned.push((label, on));
            }
        }
        out.push((held.to_string(), condition.to_string(), learned));
    }
    out
}

/// Failed trials of `outcomes` by the oracle's verdict on each: (avoidable, unavoidable,
/// unknown).
fn by_verdict(
    outcomes: &[Option<crate::env::Outcome>],
    verdicts: &[crate::oracle::OracleTrial],
) -> (f64, f64, f64) {
    use crate::oracle::Verdict;
    let mut split = (0.0, 0.0, 0.0);
    for (i, o) in outcomes.iter().enumerate() {
        if *o == Some(crate::env::Outcome::Goal) {
            continue;
        }
        match verdicts
            .iter()
            .find(|v| v.index as usize == i)
            .map(|v| &v.verdict)
        {
            Some(Verdict::Solved { .. }) => split.0 += 1.0,
            Some(Verdict::Unsolvable) => split.1 += 1.0,
            _ => split.2 += 1.0,
        }
    }
    split
}

/// Every row's share of the oracle's success on each held-out case, and the main learned
/// row's failed trials with the oracle's verdicts (nothing without the oracle's row).
fn ceiling(
    learned: &[(String, String, Learned<'_>)],
    classical: [(&str, &Vec<super::HeldOut>); 2],
    oracle: &[super::HeldOut],
) -> (Vec<CeilingRow>, Vec<FailedTrial>) {
    let (mut rows, mut failed) = (vec![], vec![]);
    for (h, (world, condition, learned)) in learned.iter().enumerate() {
        let Some(o) = oracle
            .iter()
            .find(|o| o.summary.world == *world && o.condition == *condition)
        else {
            continue;
        };
        let ceiling = o.summary.success_rate;
        let share = |x: f64| {
            if ceiling > 0.0 {
                100.0 * x / ceiling
            } else {
                f64::NAN
            }
        };
        let rate = |s: &crate::eval::EvalSummary| {
            100.0 * f64::from(s.collisions) / f64::from(s.trials.max(1))
        };
        let mut push = |label: &str, runs: &[&super::HeldOut], seed: u64| {
            let n = runs.len() as f64;
            let success: Vec<f64> = runs.iter().map(|r| r.summary.success_rate).collect();
            let shares: Vec<f64> = success.iter().map(|&x| share(x)).collect();
            let splits: Vec<(f64, f64, f64)> = runs
                .iter()
                .map(|r| by_verdict(&r.outcomes, &o.oracle))
                .collect();
            rows.push(CeilingRow {
                world: world.clone(),
                condition: condition.clone(),
                label: label.into(),
                success: stats::mean(&success),
                share: if runs.len() > 1 {
                    stats::bootstrap(&shares, stats::mean, seed)
                } else {
                    Estimate {
                        value: shares[0],
                        low: f64::NAN,
                        high: f64::NAN,
                    }
                },
                collision_rate: runs.iter().map(|r| rate(&r.summary)).sum::<f64>() / n,
                avoidable: splits.iter().map(|s| s.0).sum::<f64>() / n,
                unavoidable: splits.iter().map(|s| s.1).sum::<f64>() / n,
                unknown: splits.iter().map(|s| s.2).sum::<f64>() / n,
            });
        };
        push(ORACLE, &[o], 0);
        for (label, base) in classical {
            if let Some(b) = base
                .iter()
                .find(|b| b.summary.world == *world && b.condition == *condition)
            {
                push(label, &[b], 0);
            }
        }
        for (k, (label, on)) in learned.iter().enumerate() {
            let runs: Vec<&super::HeldOut> = on.iter().map(|(_, r)| *r).collect();
            push(label, &runs, 8000 + 10 * h as u64 + k as u64);
        }
        // The main row's failed trials, one line each.
        let tracked = classical[1]
            .1
            .iter()
            .find(|b| b.summary.world == *world && b.condition == *condition);
        if let Some((_, on)) = learned.first() {
            for v in &o.oracle {
                let i = v.index as usize;
                let ends: Vec<crate::env::Outcome> = on
                    .iter()
                    .filter_map(|(_, r)| r.outcomes.get(i).copied().flatten())
                    .collect();
                let lost = ends
                    .iter()
                    .filter(|e| **e != crate::env::Outcome::Goal)
                    .count() as u32;
                if lost == 0 {
                    continue;
                }
                failed.push(FailedTrial {
                    world: world.clone(),
                    index: v.index,
                    failed: lost,
                    seeds: on.len() as u32,
                    collisions: ends
                        .iter()
                        .filter(|e| **e == crate::env::Outcome::Collision)
                        .count() as u32,
                    oracle: v.verdict.clone(),
                    tracked: tracked.and_then(|t| t.outcomes.get(i).copied().flatten()),
                });
            }
        }
    }
    (rows, failed)
}

/// A classical planner's row of the held-out table, `vs` its time against the map's.
fn classical_held_out_row(held: &str, label: &str, b: &super::HeldOut, vs: &str) -> String {
    format!(
        "| {held} | {label} | {:.1} (one run) | {} | {vs} | {} | {} ({}) | {} | {} | {} | {} | {} |\n",
        b.summary.success_rate,
        num(b.summary.mean_time, 2),
        num(b.summary.mean_path_length, 2),
        b.summary.collisions,
        b.mover_collisions,
        b.summary.timeouts,
        num(b.summary.mean_min_mover_gap.unwrap_or(f64::NAN), 3),
        percent(b.summary.mean_discomfort.unwrap_or(f64::NAN)),
        num(b.time.time_over_optimal, 2),
        num(b.time.barn_score, 3),
    )
}

/// A share as a percentage with one decimal ("–" where there is none).
fn percent(x: f64) -> String {
    num(100.0 * x, 1)
}

const TRACKED: &str = "A* + DWA, tracked (classical, predicts movers)";
const ORACLE: &str = "oracle (told every mover's future; not deployable)";

fn num(x: f64, digits: usize) -> String {
    if x.is_finite() {
        format!("{x:.digits$}")
    } else {
        "–".into()
    }
}

impl Report {
    /// The held-out table: each method beside A* + DWA on the same trials of every world
    /// none of the runs trained on.
    fn held_out_markdown(&self) -> String {
        let c = &self.config;
        if self.held_out.is_empty() {
            return String::new();
        }
        let mut out = format!(
            "\n## Held-out worlds (trained on `{}`, evaluated on worlds none of the runs saw)\n\n\
             {} trials a world (eval seed {}); `gen:<family>`: a new generated world every trial, \
             from world seeds training never draws. Time and path are over successful trials; \
             T / OT is the time over the shortest route at top speed ({} m/s), 1 at best; the BARN \
             score is success × OT / clip(T, 2·OT, 8·OT), 0–0.5, over all trials. Learned rows: \
             mean over {} seeds with a 95 % bootstrap interval. Time vs A* + DWA is paired: \
             the learned runs' mean time over A* + DWA's on the trials both reached, with a \
             95 % bootstrap interval over seeds and trials (below 1: faster on the same trials).\n\n\
             Among movers, the smallest gap between the robot's disc and any mover over a trial \
             (mean over trials), and discomfort: the share of steps that ended within 0.2 m of one \
             (CrowdNav's), both from the simulator's truth.\n\n\
             | world | method | success % (95 % CI) | time to goal (s) | time vs A* + DWA (95 % CI) | path (m) | collisions (with movers) | timeouts | min gap to a mover (m) | discomfort % | T / OT | BARN score (95 % CI) |\n\
             |---|---|---|---|---|---|---|---|---|---|---|---|\n",
            c.worlds.first().map_or("", String::as_str),
            c.eval_trials,
            c.eval_seed,
            num(self.top_speed, 2),
            c.seeds,
        );
        for case in c.held_out_cases() {
            let (world, condition) = (case.world, case.condition_name());
            let held = if condition.is_empty() {
                format!("`{world}`")
            } else {
                format!("`{world}` ({condition})")
            };
            let base = self
                .held_out_baselines
                .iter()
                .find(|b| b.summary.world == world && b.condition == condition);
            if let Some(b) = base {
                out += &classical_held_out_row(&held, "A* + DWA (classical)", b, "1.00");
            }
            // The other rows that are not learned, paired with the map's A* + DWA on the
            // trials both reached.
            for (label, rows, seed) in [
                (MAPLESS, &self.held_out_mapless, 6000),
                (TRACKED, &self.held_out_tracked, 6100),
                (ORACLE, &self.held_out_oracle, 6100),
            ] {
                if let Some(m) = rows
                    .iter()
                    .find(|m| m.summary.world == world && m.condition == condition)
                {
                    let vs = base
                        .filter(|b| !b.time.times.is_empty() && !m.time.times.is_empty())
                        .map(|b| {
                            stats::paired_time_ratio(
                                std::slice::from_ref(&m.time.times),
                                &b.time.times,
                                seed,
                            )
                            .show(3)
                        })
                        .unwrap_or_else(|| "–".into());
                    out += &classical_held_out_row(&held, label, m, &vs);
                }
            }
            for r in self
                .held_out
                .iter()
                .filter(|r| r.world == world && r.condition == condition)
            {
                // Paired where both have trial times; else the ratio of the two means.
                let vs = r.paired_time.map_or_else(
                    || {
                        num(
                            base.map_or(f64::NAN, |b| r.time_to_goal / b.summary.mean_time),
                            2,
                        )
                    },
                    |e| e.show(3),
                );
                let label = if r.variant.is_empty() {
                    r.method.label().to_string()
                } else {
                    format!("{} `{}`", r.method.label(), r.variant)
                };
                out += &format!(
                    "| {held} | {} | {} | {} | {} | {} | {} ({}) | {} | {} | {} | {} | {} |\n",
                    label,
                    r.success_mean.show(1),
                    num(r.time_to_goal, 2),
                    vs,
                    num(r.path_length, 2),
                    num(r.collisions, 1),
                    num(r.mover_collisions, 1),
                    num(r.timeouts, 1),
                    num(r.min_mover_gap, 3),
                    percent(r.discomfort),
                    num(r.time_over_optimal, 2),
                    r.barn_score.show(3),
                );
            }
        }
        out
    }

    /// Each row against the oracle's, and whether the main learned rows (the main method's
    /// and its ablations') meet issue 41's goals (≥ 95 % of the oracle, ≥ 10 points above
    /// the tracked rival, at most half its collisions).
    fn ceiling_markdown(&self) -> String {
        if self.ceiling.is_empty() {
            return String::new();
        }
        let mut out = String::from(
            "\n## Against the ceiling: each method's share of the oracle's success\n\n\
             The oracle is told every mover's future (agents that see the robot: rolled out beside \
             its own plan) and searches the action sequence in space and time with the \
             simulator's drive; it is the ceiling of any policy on these trials. A learned row's \
             share is per seed, mean with a 95 % bootstrap interval. Failures per run, by the \
             oracle's verdict on the same trial: avoidable (the oracle reached the goal), \
             unavoidable (its search showed nothing can; path movers only: an agent's reaction \
             to other plans is not searched), unknown (its search ran out of budget). \
             The goal for each row of the main learned method and its ablations: at least 95 % \
             of the oracle's success, 10 points \
             above `A* + DWA, tracked`, and at most half its collision rate.\n\n\
             | world | method | success % | share of the oracle's % (95 % CI) | collisions % of trials | failures: avoidable / unavoidable / unknown | goal |\n\
             |---|---|---|---|---|---|---|\n",
        );
        let learned_main = main_method(&self.config).map(|m| m.label().to_string());
        for r in &self.ceiling {
            let held = if r.condition.is_empty() {
                format!("`{}`", r.world)
            } else {
                format!("`{}` ({})", r.world, r.condition)
            };
            let learned = learned_main
                .as_ref()
                .is_some_and(|m| r.label.starts_with(m.as_str()));
            let goal = if learned {
                let tracked = self.ceiling.iter().find(|t| {
                    t.world == r.world && t.condition == r.condition && t.label == TRACKED
                });
                match tracked {
                    Some(t) => {
                        let met = [
                            r.share.value >= 95.0,
                            r.success >= t.success + 10.0,
                            r.collision_rate <= 0.5 * t.collision_rate,
                        ];
                        let marks: Vec<&str> =
                            met.iter().map(|m| if *m { "yes" } else { "no" }).collect();
                        format!(
                            "≥ 95 %: {}; +10 over tracked: {}; ≤ ½ its collisions: {}",
                            marks[0], marks[1], marks[2]
                        )
                    }
                    None => "–".into(),
                }
            } else {
                String::new()
            };
            out += &format!(
                "| {held} | {} | {} | {} | {} | {} / {} / {} | {goal} |\n",
                r.label,
                num(r.success, 1),
                if r.share.low.is_nan() {
                    format!("{} (one run)", num(r.share.value, 1))
                } else {
                    r.share.show(1)
                },
                num(r.collision_rate, 1),
                num(r.avoidable, 1),
                num(r.unavoidable, 1),
                num(r.unknown, 1),
            );
        }
        out
    }

    /// `failed_trials.md`: every trial the main learned row failed in some seed, with the
    /// oracle's verdict and how the tracked rival ended it.
    pub fn failed_trials_markdown(&self) -> String {
        let mut out = format!(
            "# Failed trials of `{}` against the oracle's verdicts\n\n\
             Each trial the main learned row failed in at least one seed (eval seed {}): how many \
             seeds failed it (of them, by collision), the oracle's verdict on it (solved in N \
             control periods, unsolvable: nothing reaches the goal, out of budget: unknown) and \
             how `A* + DWA, tracked` ended it.\n\n\
             | world | trial | seeds failed (collisions) | oracle | A* + DWA, tracked |\n|---|---|---|---|---|\n",
            self.name, self.config.eval_seed
        );
        for f in &self.failed_trials {
            let oracle = match &f.oracle {
                crate::oracle::Verdict::Solved { steps } => format!("solved in {steps}"),
                crate::oracle::Verdict::Unsolvable => "unsolvable (unavoidable)".into(),
                crate::oracle::Verdict::OutOfBudget => "out of budget".into(),
            };
            out += &format!(
                "| `{}` | {} | {} of {} ({}) | {oracle} | {} |\n",
                f.world,
                f.index,
                f.failed,
                f.seeds,
                f.collisions,
                f.tracked
                    .map_or("–".to_string(), |o| format!("{o:?}").to_lowercase()),
            );
        }
        out
    }

    /// The robustness table: each policy's success on each held-out world as trained and
    /// under each condition, and what each condition costs it (per seed, against its own
    /// clean run; mean with a 95 % bootstrap interval, in points).
    fn robustness_markdown(&self) -> String {
        let c = &self.config;
        if c.conditions.is_empty() {
            return String::new();
        }
        let mut out = String::from(
            "\n## Robustness: success % as trained and under each perturbation\n\n\
             Each cell: success % (mean over seeds), then its change from the same policy's \
             clean score on the same pairs, in points (per seed, mean with a 95 % bootstrap \
             interval). A* + DWA: one run.\n",
        );
        for world in &c.held_out {
            let conditions: Vec<&super::config::Condition> = c
                .conditions
                .iter()
                .filter(|k| k.worlds.is_empty() || k.worlds.contains(world))
                .collect();
            if conditions.is_empty() {
                continue;
            }
            out += &format!("\n### `{world}`\n\n| policy | clean |");
            for k in &conditions {
                out += &format!(" {} |", k.name);
            }
            out += "\n|---|---|";
            out += &"---|".repeat(conditions.len());
            out += "\n";
            let base = |name: &str| {
                self.held_out_baselines
                    .iter()
                    .find(|b| b.summary.world == *world && b.condition == name)
                    .map(|b| b.summary.success_rate)
            };
            if let Some(clean) = base("") {
                out += &format!("| A* + DWA (classical) | {clean:.1} |");
                for k in &conditions {
                    out += &base(&k.name).map_or_else(
                        || " – |".to_string(),
                        |x| format!(" {x:.1} ({:+.1}) |", x - clean),
                    );
                }
                out += "\n";
            }
            let mut groups: Vec<(Method, &str)> = vec![];
            for r in self.held_out.iter().filter(|r| r.world == *world) {
                if !groups.contains(&(r.method, r.variant.as_str())) {
                    groups.push((r.method, r.variant.as_str()));
                }
            }
            for (h, (method, variant)) in groups.into_iter().enumerate() {
                let row = |condition: &str| {
                    self.held_out.iter().find(|r| {
                        r.world == *world
                            && r.method == method
                            && r.variant == variant
                            && r.condition == condition
                    })
                };
                let Some(clean) = row("") else { continue };
                let label = if variant.is_empty() {
                    method.label().to_string()
                } else {
                    format!("{} `{variant}`", method.label())
                };
                out += &format!("| {label} | {} |", num(clean.success_mean.value, 1));
                for (j, k) in conditions.iter().enumerate() {
                    out += &row(&k.name).map_or_else(
                        || " – |".to_string(),
                        |r| {
                            // Paired by seed: the same policy, clean and perturbed.
                            let change: Vec<f64> = r
                                .seeds
                                .iter()
                                .zip(&r.success)
                                .filter_map(|(seed, x)| {
                                    let i = clean.seeds.iter().position(|s| s == seed)?;
                                    Some(x - clean.success[i])
                                })
                                .collect();
                            let change = stats::bootstrap(
                                &change,
                                stats::mean,
                                7000 + 100 * h as u64 + j as u64,
                            );
                            format!(" {} ({}) |", num(r.success_mean.value, 1), change.show(1))
                        },
                    );
                }
                out += "\n";
            }
        }
        out
    }

    /// Effect sizes between the paper's methods.
    fn effects_markdown(&self) -> String {
        let mut out = String::from(
            "\n## Effect sizes\n\nDifference of the interquartile mean (IQM) of per-run success %, \
                with a stratified bootstrap 95 % interval, and the probability that a run of the first \
                group beats a run of the second (rliable's statistics; the paper reports single runs).\n\n\
                | world | comparison | IQM difference (pp) | P(improvement) | runs |\n|---|---|---|---|---|\n",
        );
        for x in &self.comparisons {
            out += &format!(
                "| {} | {} | {} | {} | {} vs {} |\n",
                world_key(&x.world),
                x.name,
                x.iqm_difference.show(1),
                num(x.probability_of_improvement, 2),
                x.runs.0,
                x.runs.1
            );
        }
        out
    }

    /// `table2.md`.
    pub fn markdown(&self) -> String {
        let c = &self.config;
        let mut out = format!(
            "# {}: `{}`\n\n\
             Produced by `{}` at revision `{}` on {} ({:.0} min of wall time in this invocation).\n\n\
             Every row: {} seeds ({}–{}) × the same budget, each run evaluated greedily on the same \
             {} seeded start/goal pairs (eval seed {}) with the policy its own validation picked \
             (`best/`). Success % is the mean over seeds with a 95 % percentile-bootstrap interval; \
             time and path are over successful trials; collisions and timeouts are per run of {} trials.\n",
            if c.held_out.is_empty() {
                "Table II, reproduced"
            } else {
                "Generalisation"
            },
            self.name,
            self.command,
            self.revision,
            self.date,
            self.wall_seconds / 60.0,
            c.seeds,
            c.first_seed,
            c.first_seed + u64::from(c.seeds) - 1,
            c.eval_trials,
            c.eval_seed,
            c.eval_trials,
        );
        out += &self.held_out_markdown();
        out += &self.ceiling_markdown();
        out += &self.robustness_markdown();
        let mut by_world: BTreeMap<usize, Vec<&MethodSummary>> = BTreeMap::new();
        for m in &self.methods {
            let w = c.worlds.iter().position(|w| *w == m.world).unwrap_or(0);
            by_world.entry(w).or_default().push(m);
        }
        for (w, rows) in by_world {
            let world = &c.worlds[w];
            out += &format!(
                "\n## `{}`\n\n| method | success % (95 % CI) | IQM success % | time to goal (s) | path (m) | collisions | timeouts | env steps / run | train min / run | reached 95 % (median min) | paper: success % | time (s) | path (m) |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|\n",
                world_key(world)
            );
            for (label, baselines) in [
                ("A* + DWA (classical, not learned)", &self.baselines),
                (MAPLESS, &self.mapless_baselines),
            ] {
                if let Some(b) = baselines.iter().find(|b| b.world == *world) {
                    out += &format!(
                        "| {label} | {:.1} (one run) | – | {} | {} | {} | {} | – | – | – | – | – | – |\n",
                        b.success_rate,
                        num(b.mean_time, 1),
                        num(b.mean_path_length, 2),
                        b.collisions,
                        b.timeouts
                    );
                }
            }
            for m in rows {
                let p = m.method.paper();
                out += &format!(
                    "| {} | {} | {} | {} | {} | {} | {} | {:.0} | {:.1} | {}/{} ({}) | {} | {} | {} |\n",
                    m.method.label(),
                    m.success_mean.show(1),
                    num(m.success_iqm, 1),
                    num(m.time_to_goal, 1),
                    num(m.path_length, 2),
                    num(m.collisions, 1),
                    num(m.timeouts, 1),
                    m.env_steps,
                    m.train_seconds / 60.0,
                    m.reached_95,
                    m.seeds.len(),
                    num(m.median_minutes_to_95, 1),
                    p.success,
                    p.time,
                    p.path,
                );
            }
        }
        if !self.ablations.is_empty() {
            out += &format!(
                "\n## Ablations: DDQN+PER on `{}`, one lever changed\n\nSame seeds, budget and evaluation pairs as the main row; the effect is the IQM difference from it with a stratified bootstrap 95 % interval.\n\n| ablation | what it changes | success % (95 % CI) | IQM | collisions | timeouts | reached 95 % (median min) | IQM difference (pp) | P(better) |\n|---|---|---|---|---|---|---|---|---|\n",
                c.worlds.first().map_or_else(String::new, |w| world_key(w))
            );
            for (a, e) in self.ablations.iter().zip(&self.ablation_effects) {
                out += &format!(
                    "| {} | {} | {} | {} | {} | {} | {}/{} ({}) | {} | {} |\n",
                    a.variant,
                    a.description,
                    a.success_mean.show(1),
                    num(a.success_iqm, 1),
                    num(a.collisions, 1),
                    num(a.timeouts, 1),
                    a.reached_95,
                    a.seeds.len(),
                    num(a.median_minutes_to_95, 1),
                    e.iqm_difference.show(1),
                    num(e.probability_of_improvement, 2)
                );
            }
        }
        if !self.comparisons.is_empty() {
            out += &self.effects_markdown();
        }
        out += "\n## Wall time to 95 % validation success\n\nFirst validation (the run's own held-out \
                pairs) at or above 95 %, with the training wall time so far (one libtorch thread per run, \
                runs sharing the machine's cores).\n\n| world | method | seed | reached at |\n|---|---|---|---|\n";
        for t in self
            .time_to_95
            .iter()
            .filter(|t| t.method == Method::DdqnPer)
        {
            let at = t.reached.map_or_else(
                || "not reached".to_string(),
                |(ep, steps, secs)| {
                    format!("{:.1} min (episode {ep}, {steps} env steps)", secs / 60.0)
                },
            );
            out += &format!(
                "| {} | {} | {} | {} |\n",
                world_key(&t.world),
                t.method.label(),
                t.seed,
                at
            );
        }
        out
    }
}
