//! Everything `learner experiment` leaves in its output directory once the runs are done:
//! the classical baseline's rows, `results.json`, `table2.md`, Fig. 3 and trajectory PNGs
//! per world, and a copy of the best DDQN+PER policy for `learner drive`.

use std::path::Path;

use super::{ExperimentConfig, Method, RunId, RunResult, plots, report, train_config, world_key};
use crate::{baseline::Knowledge, checkpoint, eval::EvalSummary};

/// Where and how the results were made (for the table's header).
pub struct Meta {
    pub command: String,
    pub revision: String,
    pub date: String,
    pub wall_seconds: f64,
}

/// `git rev-parse HEAD`, marked `-dirty` when tracked files differ from it.
pub fn git_revision() -> String {
    let git = |args: &[&str]| {
        std::process::Command::new("git")
            .args(args)
            .output()
            .ok()
            .filter(|o| o.status.success())
            .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
    };
    match git(&["rev-parse", "HEAD"]) {
        Some(rev) => {
            let dirty = git(&["status", "--porcelain", "--untracked-files=no"])
                .is_some_and(|s| !s.is_empty());
            if dirty { format!("{rev}-dirty") } else { rev }
        }
        None => "unknown (not a git checkout)".into(),
    }
}

/// A row that is not learned: A* + DWA (on the map or on the scan), A* + DWA tracked, or
/// the oracle (with its node budget).
#[derive(Clone, Copy, Debug)]
pub enum Rival {
    Classical(Knowledge),
    Tracked,
    Oracle(usize),
}

/// `rival` on `world`'s evaluation pairs, with the experiment's reward rules and action
/// table; also the settings it ran with, and the oracle's verdicts (empty for the others).
fn classical(
    config: &ExperimentConfig,
    world: &str,
    imperfect: Option<sim_stub::imperfect::Imperfections>,
    rival: Rival,
) -> Result<
    (
        crate::config::TrainConfig,
        EvalSummary,
        Vec<crate::eval::Trial>,
        Vec<crate::oracle::OracleTrial>,
    ),
    String,
> {
    // The first training world's settings, laid onto `world` as a held-out policy's are.
    let id = RunId {
        world: config
            .worlds
            .first()
            .map_or_else(|| world.to_string(), Clone::clone),
        method: Method::DdqnPer,
        seed: config.first_seed,
        variant: String::new(),
    };
    let mut train = super::held_out_config(&train_config(config, &id)?, world);
    if let Some(imperfect) = imperfect {
        train.imperfect = imperfect;
    }
    let mut env = train.inproc().map_err(|e| e.to_string())?;
    fn world_of(env: &crate::transport::InProc) -> &sim_stub::World {
        env.simulator().world()
    }
    let (trials, seed) = (config.eval_trials, config.eval_seed);
    let (summary, trials, verdicts) = match rival {
        Rival::Classical(knowledge) => {
            let (s, t) =
                crate::baseline::evaluate(world_of, &train, &mut env, trials, seed, 0, knowledge)
                    .map_err(|e| e.to_string())?;
            (s, t, vec![])
        }
        Rival::Tracked => {
            let (s, t) = crate::baseline::evaluate_tracked(
                world_of,
                &train,
                &mut env,
                trials,
                seed,
                0,
                Knowledge::Map,
                true,
            )
            .map_err(|e| e.to_string())?;
            (s, t, vec![])
        }
        Rival::Oracle(budget) => crate::oracle::evaluate(&train, &mut env, trials, seed, 0, budget)
            .map_err(|e| e.to_string())?,
    };
    Ok((train, summary, trials, verdicts))
}

/// The classical baseline on every world's evaluation pairs.
///
/// # Errors
/// A world or its settings cannot be used.
pub fn baselines(
    config: &ExperimentConfig,
    knowledge: Knowledge,
) -> Result<Vec<EvalSummary>, String> {
    let mut out = vec![];
    for world in &config.worlds {
        let (_, summary, _, _) = classical(config, world, None, Rival::Classical(knowledge))?;
        tracing::info!(
            world,
            success = summary.success_rate,
            ?knowledge,
            "classical baseline"
        );
        out.push(summary);
    }
    Ok(out)
}

/// Each of `rivals` on every held-out world's trials (a list of rows per rival), the
/// (rival, world) pairs spread over `config.jobs` threads: they are independent, and the
/// oracle's take minutes each.
///
/// # Errors
/// A world or its settings cannot be used.
pub fn held_out_rivals(
    config: &ExperimentConfig,
    rivals: &[Rival],
) -> Result<Vec<Vec<super::HeldOut>>, String> {
    let cases = config.held_out_cases();
    let work: Vec<(usize, usize)> = (0..rivals.len())
        .flat_map(|r| (0..cases.len()).map(move |c| (r, c)))
        .collect();
    let one = |(r, c): (usize, usize)| -> Result<super::HeldOut, String> {
        let (case, rival) = (&cases[c], rivals[r]);
        let world = case.world;
        let (train, summary, trials, oracle) = classical(config, world, case.imperfect(), rival)?;
        let routes = super::shortest_routes(&train, config.eval_trials, config.eval_seed)?;
        let time = crate::run::barn::time_score(&trials, &routes, train.actions.top_speed());
        let mover_collisions =
            crate::failures::mover_collisions(world, &trials, train.reward.collision_distance)?;
        tracing::info!(
            world,
            success = summary.success_rate,
            ?rival,
            "not learned, held out"
        );
        Ok(super::HeldOut {
            summary,
            time,
            mover_collisions,
            condition: case.condition_name().to_string(),
            paths: vec![],
            outcomes: trials.iter().map(|t| t.result.outcome).collect(),
            oracle,
        })
    };
    let queue = std::sync::Mutex::new(work.iter().copied().enumerate());
    let done = std::sync::Mutex::new(Vec::with_capacity(work.len()));
    std::thread::scope(|scope| {
        for _ in 0..config.jobs.clamp(1, work.len().max(1)) {
            scope.spawn(|| {
                loop {
                    let next = queue.lock().ok().and_then(|mut q| q.next());
                    let Some((i, pair)) = next else { break };
                    let row = one(pair);
                    if let Ok(mut d) = done.lock() {
                        d.push((i, row));
                    }
                }
            });
        }
    });
    let mut done = done.into_inner().unwrap_or_default();
    done.sort_by_key(|(i, _)| *i);
    let mut out: Vec<Vec<super::HeldOut>> = rivals.iter().map(|_| vec![]).collect();
    for ((r, _), (_, row)) in work.iter().zip(done) {
        out[*r].push(row?);
    }
    Ok(out)
}

/// Which run's policy is copied out: the best evaluation on the training world, or with
/// held-out worlds the best mean success over them, ties to the higher BARN score.
fn merit(r: &RunResult) -> f64 {
    if r.held_out.is_empty() {
        return r.summary.success_rate;
    }
    let n = r.held_out.len() as f64;
    let success = r
        .held_out
        .iter()
        .map(|h| h.summary.success_rate)
        .sum::<f64>()
        / n;
    let barn = r.held_out.iter().map(|h| h.time.barn_score).sum::<f64>() / n;
    success + barn
}

/// The top speed of the experiment's action table (the first run's).
fn top_speed(config: &ExperimentConfig) -> f64 {
    super::plan(config)
        .first()
        .and_then(|id| train_config(config, id).ok())
        .map_or(f64::NAN, |t| t.actions.top_speed())
}

/// Writes every output file; returns `table2.md`'s text.
///
/// # Errors
/// A file cannot be written, a figure drawn, or the best policy copied.
pub fn results(
    config: &ExperimentConfig,
    runs: Vec<RunResult>,
    meta: Meta,
    runs_dir: &Path,
    output: &Path,
) -> Result<String, String> {
    let io = |what: &Path, e: &dyn std::fmt::Display| format!("{}: {e}", what.display());
    let baselines = if config.baseline {
        baselines(config, Knowledge::Map)?
    } else {
        vec![]
    };
    // Every held-out rival at once, spread over the experiment's jobs.
    let mut wanted = vec![];
    if config.baseline {
        wanted.push(Rival::Classical(Knowledge::Map));
    }
    if config.baseline_mapless {
        wanted.push(Rival::Classical(Knowledge::Scan));
    }
    if config.baseline_tracked {
        wanted.push(Rival::Tracked);
    }
    if config.baseline_oracle {
        wanted.push(Rival::Oracle(config.oracle_budget));
    }
    let mut rows = held_out_rivals(config, &wanted)?.into_iter();
    let mut take = |on: bool| {
        if on {
            rows.next().unwrap_or_default()
        } else {
            vec![]
        }
    };
    let held_out_baselines = take(config.baseline);
    let held_out_mapless = take(config.baseline_mapless);
    let held_out_tracked = take(config.baseline_tracked);
    let held_out_oracle = take(config.baseline_oracle);
    let mapless_baselines = if config.baseline_mapless {
        self::baselines(config, Knowledge::Scan)?
    } else {
        vec![]
    };
    let report = report::summarize(
        config,
        runs,
        meta.command,
        meta.revision,
        meta.date,
        meta.wall_seconds,
        report::Classical {
            baselines,
            held_out_baselines,
            mapless_baselines,
            held_out_mapless,
            held_out_tracked,
            held_out_oracle,
            top_speed: top_speed(config),
        },
    );
    let json = output.join("results.json");
    let text = serde_json::to_string(&report).map_err(|e| io(&json, &e))?;
    checkpoint::write_atomic(&json, text.as_bytes()).map_err(|e| io(&json, &e))?;
    let mut markdown = report.markdown();
    for (i, world) in config.worlds.iter().enumerate() {
        let key = world_key(world);
        let fig = if i == 0 {
            "fig3.png".to_string()
        } else {
            format!("fig3_{key}.png")
        };
        plots::learning_curves(&output.join(&fig), world, &config.methods, &report.runs)?;
        // Trajectories of the last method listed (DDQN+PER in the shipped file), first seed.
        let method = *config.methods.last().unwrap_or(&Method::DdqnPer);
        let run = report
            .runs
            .iter()
            .find(|r| r.id.world == *world && r.id.method == method && r.id.variant.is_empty());
        if sim_stub::world::WorldSource::is_per_episode(world) {
            // No one map to draw on: the held-out worlds' trajectories instead.
            markdown += &format!("\n![Fig. 3 on {key}]({fig})\n");
            for h in run.iter().flat_map(|r| &r.held_out) {
                if h.paths.is_empty() {
                    continue;
                }
                let held = &h.summary.world;
                let traj = format!("trajectories_{}.png", world_key(held));
                let caption = format!(
                    "{} trained on `{key}`, seed {}, on `{held}` (never trained on): first {} trials",
                    method.label(),
                    run.map_or(0, |r| r.id.seed),
                    h.paths.len()
                );
                crate::run::figures::trials_on_map(&output.join(&traj), held, &caption, &h.paths)?;
                markdown += &format!("\n![trajectories on {held}]({traj})\n");
            }
            continue;
        }
        if let Some(run) = report
            .runs
            .iter()
            .find(|r| r.id.world == *world && r.id.method == method && r.id.variant.is_empty())
        {
            let traj = format!("trajectories_{key}.png");
            plots::trajectories(&output.join(&traj), run)?;
            markdown +=
                &format!("\n![Fig. 3 on {key}]({fig})\n\n![trajectories on {key}]({traj})\n");
        }
    }
    // The DDQN+PER policy with the best evaluation on the first world, for `learner drive`.
    if let Some(best) = report
        .runs
        .iter()
        .filter(|r| {
            r.id.method == Method::DdqnPer
                && r.id.variant.is_empty()
                && Some(&r.id.world) == config.worlds.first()
        })
        .max_by(|a, b| merit(a).total_cmp(&merit(b)))
    {
        let from = best.id.dir(runs_dir).join(&best.policy);
        let name = config
            .policy
            .clone()
            .unwrap_or_else(|| format!("ddqn_per_{}", world_key(&best.id.world)));
        let to = output.join(name);
        let tmp = output.join(".partial-checkpoint");
        let _ = std::fs::remove_dir_all(&tmp);
        std::fs::create_dir_all(&tmp).map_err(|e| io(&tmp, &e))?;
        for file in ["online.safetensors", "target.safetensors", "state.json"] {
            std::fs::copy(from.join(file), tmp.join(file)).map_err(|e| io(&from.join(file), &e))?;
        }
        let _ = std::fs::remove_dir_all(&to);
        std::fs::rename(&tmp, &to).map_err(|e| io(&to, &e))?;
        markdown += &format!(
            "\nThe DDQN+PER policy of seed {} ({:.0} % here) is in `{}/`: `learner drive --checkpoint {}`.\n",
            best.id.seed,
            best.summary.success_rate,
            to.file_name()
                .map_or_else(String::new, |n| n.to_string_lossy().into_owned()),
            to.display()
        );
    }
    if !report.failed_trials.is_empty() {
        let failed = output.join("failed_trials.md");
        checkpoint::write_atomic(&failed, report.failed_trials_markdown().as_bytes())
            .map_err(|e| io(&failed, &e))?;
    }
    let table = output.join("table2.md");
    checkpoint::write_atomic(&table, markdown.as_bytes()).map_err(|e| io(&table, &e))?;
    Ok(markdown)
}
