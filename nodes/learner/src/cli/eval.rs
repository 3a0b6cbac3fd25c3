//! `learner eval`: a checkpoint on N seeded trials, with its failure report.

use anyhow::{Context, Result, bail};
use learner::{checkpoint, eval};
use pernav_node::NodeSetup;

use super::{connect, deploy::finish_tap, progress_bar};
use crate::EvalArgs;

pub(crate) fn run(setup: &NodeSetup, args: EvalArgs) -> Result<()> {
    let (mut agent, trained) =
        checkpoint::load_agent(&args.checkpoint, learner::q_network::default_device())
            .with_context(|| format!("reading {}", args.checkpoint.display()))?;
    let mut config = trained
        .for_evaluation(&setup.params)
        .map_err(anyhow::Error::msg)
        .context("--params / -p over the checkpoint's configuration")?;
    if let Some(w) = args.world {
        // As `learner experiment` meets a held-out family: a world that changes every trial
        // has no one file to plan on, so the route comes from each trial's map, unless
        // `-p route.source` says otherwise.
        if sim_stub::world::WorldSource::is_per_episode(&w)
            && config.route.source == learner::env::RouteSource::World
            && setup.params.get("route.source").is_none()
        {
            config.route.source = learner::env::RouteSource::Map;
        }
        config.world = w;
        config
            .validate()
            .map_err(anyhow::Error::msg)
            .context("--world over the checkpoint's configuration")?;
    }
    config.set_acting(&mut agent).map_err(anyhow::Error::msg)?;
    tch::set_num_threads(config.threads);
    let tap = args.tap.open()?;
    let mut envs = connect(setup, &config, args.transport, &tap)?;
    let bar = progress_bar(u64::from(args.trials), "eval");
    let (summary, trials) = eval::evaluate(
        &agent,
        &config,
        &mut envs,
        args.trials,
        args.seed,
        if args.report.is_some() {
            args.trials
        } else {
            args.record_paths
        },
        |_| bar.inc(1),
    )?;
    bar.finish_and_clear();
    if let Some(dir) = &args.report {
        let title = format!("{} on `{}`", args.checkpoint.display(), config.world);
        let verdicts = args
            .oracle_verdicts
            .as_deref()
            .map(|path| oracle_verdicts(path, &summary))
            .transpose()?;
        let report = learner::failures::FailureReport::write_with_trajectories(
            dir,
            &title,
            &config,
            &trials,
            verdicts.as_deref(),
        )
        .map_err(anyhow::Error::msg)?;
        println!("trajectories: {}", dir.join("trajectories.png").display());
        println!("failure report: {}", report.headline(dir));
    }
    let out = args
        .output
        .unwrap_or_else(|| args.checkpoint.with_file_name("eval.json"));
    eval::write_results(&out, &summary, &trials)?;
    print!("{}", summary.table());
    println!("results: {}", out.display());
    drop(envs);
    finish_tap(tap)
}

/// The oracle's verdicts in `path` (`learner baseline --oracle`'s results), checked to be
/// for the trials `summary` evaluated: the same world and seed, at least as many trials.
fn oracle_verdicts(
    path: &std::path::Path,
    summary: &learner::eval::EvalSummary,
) -> Result<Vec<learner::oracle::OracleTrial>> {
    #[derive(serde::Deserialize)]
    struct OracleResults {
        summary: learner::eval::EvalSummary,
        oracle: Vec<learner::oracle::OracleTrial>,
    }
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("--oracle-verdicts {}", path.display()))?;
    let results: OracleResults = serde_json::from_str(&text).with_context(|| {
        format!(
            "--oracle-verdicts {}: not the results of `learner baseline --oracle` (needs `summary` and `oracle`)",
            path.display()
        )
    })?;
    let theirs = &results.summary;
    if theirs.world != summary.world || theirs.seed != summary.seed {
        bail!(
            "--oracle-verdicts {}: summary.world {:?} and summary.seed {} are not this evaluation's ({:?}, {})",
            path.display(),
            theirs.world,
            theirs.seed,
            summary.world,
            summary.seed
        );
    }
    if results.oracle.len() < summary.trials as usize {
        bail!(
            "--oracle-verdicts {}: oracle has {} trials, this evaluation {}",
            path.display(),
            results.oracle.len(),
            summary.trials
        );
    }
    Ok(results.oracle)
}
