//! `learner baseline`: A* + DWA (map, scan or tracked) or the oracle, on `eval`'s trials.

use anyhow::{Context, Result, bail};
use learner::{config::TrainConfig, config::TransportKind, eval};
use pernav_node::NodeSetup;

use super::connect;
use crate::BaselineArgs;

pub(crate) fn run(setup: &NodeSetup, args: BaselineArgs) -> Result<()> {
    let mut params = setup.params.clone();
    if let Some(w) = &args.world {
        params.set_override("world", &serde_yaml_ng::to_string(w)?)?;
        // A* plans on each trial's own world, whatever the learner's route source: a world
        // that changes every trial needs no `route.source` from the user.
        if sim_stub::world::WorldSource::is_per_episode(w) && params.get("route.source").is_none() {
            params.set_override("route.source", "map")?;
        }
    }
    let config = TrainConfig::from_params(args.profile, &params).map_err(anyhow::Error::msg)?;
    let knowledge = if args.mapless {
        learner::baseline::Knowledge::Scan
    } else {
        learner::baseline::Knowledge::Map
    };
    if args.oracle {
        if args.transport != TransportKind::Inproc {
            bail!("--oracle reads the simulator's movers: it runs with --transport inproc only");
        }
        let mut env = config.inproc()?;
        let (summary, trials, verdicts) = learner::oracle::evaluate(
            &config,
            &mut env,
            args.trials,
            args.seed,
            args.record_paths,
            args.oracle_budget as usize,
        )?;
        if let Some(dir) = args.output.parent() {
            std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        }
        let json = serde_json::json!({ "summary": summary, "trials": trials, "oracle": verdicts });
        learner::checkpoint::write_atomic(
            &args.output,
            serde_json::to_string_pretty(&json)?.as_bytes(),
        )
        .with_context(|| format!("writing {}", args.output.display()))?;
        print!("{}", summary.table());
        let count = |f: fn(&learner::oracle::Verdict) -> bool| {
            verdicts.iter().filter(|t| f(&t.verdict)).count()
        };
        println!(
            "oracle: {} solved, {} unsolvable, {} out of budget",
            count(|v| matches!(v, learner::oracle::Verdict::Solved { .. })),
            count(|v| *v == learner::oracle::Verdict::Unsolvable),
            count(|v| *v == learner::oracle::Verdict::OutOfBudget),
        );
        println!("results: {}", args.output.display());
        return Ok(());
    }
    let (summary, trials) = match args.transport {
        TransportKind::Inproc => {
            let mut env = config.inproc()?;
            learner::baseline::evaluate_tracked(
                |env: &learner::transport::InProc| env.simulator().world(),
                &config,
                &mut env,
                args.trials,
                args.seed,
                args.record_paths,
                knowledge,
                args.tracked,
            )?
        }
        TransportKind::Ros2 => {
            // The map A* plans on is the world file's, as map_server would serve it.
            let world = sim_stub::World::load(&config.world).with_context(|| {
                format!(
                    "--world {:?}: over ROS 2 the planner needs the world's file (a fixed world)",
                    config.world
                )
            })?;
            let tap = pernav_node::Tap::new(None, None)?;
            let mut envs = connect(setup, &config, TransportKind::Ros2, &tap)?;
            let mut env = envs.remove(0);
            learner::baseline::evaluate_tracked(
                |_| &world,
                &config,
                &mut env,
                args.trials,
                args.seed,
                args.record_paths,
                knowledge,
                args.tracked,
            )?
        }
        TransportKind::Actors => bail!("--transport actors is for `learner train`"),
    };
    if let Some(dir) = args.output.parent() {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    eval::write_results(&args.output, &summary, &trials)?;
    print!("{}", summary.table());
    println!("results: {}", args.output.display());
    Ok(())
}
