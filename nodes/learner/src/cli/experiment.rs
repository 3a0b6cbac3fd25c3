//! `learner experiment`: every method × world × seed of an experiment file, in-process.

use std::path::PathBuf;

use anyhow::Result;

use super::progress_bar;
use crate::ExperimentArgs;

pub(crate) fn run(args: ExperimentArgs) -> Result<()> {
    use learner::experiment;
    let mut config =
        experiment::ExperimentConfig::from_file(&args.config).map_err(anyhow::Error::msg)?;
    if args.quick {
        config = config.quick();
    }
    if let Some(jobs) = args.jobs {
        config.jobs = jobs;
    }
    config
        .validate()
        .map_err(|e| anyhow::anyhow!("--jobs: {e}"))?;
    let output = args
        .output
        .unwrap_or_else(|| PathBuf::from("results").join(&config.name));
    let runs_dir = args.runs.unwrap_or_else(|| output.join("runs"));
    let total = experiment::plan(&config).len();
    tracing::info!(runs = total, jobs = config.jobs, output = %output.display(), "experiment");
    let bar = progress_bar(total as u64, "experiment");
    let command = std::env::args().collect::<Vec<_>>().join(" ");
    let markdown = experiment::run(&config, &runs_dir, &output, command, |id, n, total| {
        bar.inc(1);
        if bar.is_hidden() {
            tracing::info!(run = %id, "finished {n}/{total}");
        }
    })?;
    bar.finish_and_clear();
    print!("{markdown}");
    println!("results: {}", output.display());
    Ok(())
}
