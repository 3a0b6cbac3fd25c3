//! `learner train`: a run from the parameters (or resumed from its checkpoint), with a
//! progress bar over the budget that binds.

use anyhow::{Context, Result};
use learner::{checkpoint, config::TrainConfig, config::TransportKind, train::Trainer};
use pernav_node::NodeSetup;

use super::{connect, deploy::finish_tap, erased, progress_bar, set_if_given};
use crate::TrainArgs;

pub(crate) fn run(setup: &NodeSetup, args: TrainArgs) -> Result<()> {
    let mut trainer = if args.resume {
        let dir = args.output.join("checkpoint");
        let t =
            Trainer::resume(&dir).with_context(|| format!("resuming from {}", dir.display()))?;
        tracing::info!(episode = t.episode, env_steps = t.env_steps, "resumed");
        t
    } else {
        let mut params = setup.params.clone();
        let mut set = |name: &str, value: Option<String>| set_if_given(&mut params, name, value);
        let yaml = |v: &dyn erased::Yaml| v.yaml();
        set("transport", args.transport.map(|v| yaml(&v)))?;
        set(
            "world",
            args.world
                .map(|v| serde_yaml_ng::to_string(&v).unwrap_or_default()),
        )?;
        set("agent.algorithm", args.algorithm.map(|v| yaml(&v)))?;
        set("replay", args.replay.map(|v| yaml(&v)))?;
        set("episodes", args.episodes.map(|v| v.to_string()))?;
        set("steps", args.steps.map(|v| v.to_string()))?;
        set("envs", args.envs.map(|v| v.to_string()))?;
        set("ros2.robots", args.robots.map(|v| v.to_string()))?;
        set("seed", args.seed.map(|v| v.to_string()))?;
        let config = TrainConfig::from_params(args.profile, &params).map_err(anyhow::Error::msg)?;
        if args.print_config {
            print!("{}", serde_yaml_ng::to_string(&config)?);
            return Ok(());
        }
        Trainer::new(config)?
    };
    let config = trainer.config.clone();
    std::fs::create_dir_all(&args.output)
        .with_context(|| format!("creating {}", args.output.display()))?;
    checkpoint::write_atomic(
        &args.output.join("config.yaml"),
        serde_yaml_ng::to_string(&config)?.as_bytes(),
    )?;
    tracing::info!("configuration:\n{}", serde_yaml_ng::to_string(&config)?);
    // Ape-X: the actors bring the transitions; the learner validates in-process.
    let tap = args.tap.open()?;
    let (mut envs, link) = if config.transport == TransportKind::Actors {
        let envs = connect(setup, &config, TransportKind::Inproc, &tap)?;
        let link =
            learner::transport::apex::LearnerLink::new(setup.domain_id, &setup.names, &config.apex)
                .context("listening for actors over ROS 2")?;
        (envs, Some(link))
    } else {
        (connect(setup, &config, config.transport, &tap)?, None)
    };
    // The bar runs over the budget that binds: environment steps if set, else episodes.
    let by_steps = config.steps > 0;
    let bar = progress_bar(
        if by_steps {
            config.steps
        } else {
            u64::from(config.episodes)
        },
        "train",
    );
    bar.set_position(if by_steps {
        trainer.env_steps
    } else {
        u64::from(trainer.episode)
    });
    let started = std::time::Instant::now();
    let mut recent = learner::train::SuccessWindow::new(50);
    let mut finished = trainer.episode;
    let on_episode = |m: &learner::train::EpisodeMetrics| {
        let rate = recent.push(m.outcome == learner::env::Outcome::Goal);
        finished += 1;
        bar.set_position(if by_steps {
            m.env_steps
        } else {
            u64::from(finished)
        });
        bar.set_message(format!(
            "episode {finished}  success(50) {rate:.0}%  ε {:.2}",
            m.epsilon
        ));
        if bar.is_hidden() && (finished % 25 == 0 || finished == config.episodes) {
            tracing::info!(episode = m.episode, outcome = ?m.outcome, ret = format!("{:.1}", m.episode_return), success_last_50 = format!("{rate:.0}%"), epsilon = format!("{:.2}", m.epsilon), steps = m.env_steps, "train");
        }
    };
    match link {
        Some(link) => trainer.train_from_actors(&link, &mut envs, &args.output, on_episode)?,
        None => trainer.train(&mut envs, &args.output, on_episode)?,
    }
    bar.finish_and_clear();
    tracing::info!(
        seconds = started.elapsed().as_secs_f64(),
        env_steps = trainer.env_steps,
        updates = trainer.agent.updates,
        "training done"
    );
    println!("checkpoint: {}", args.output.join("checkpoint").display());
    drop(envs);
    finish_tap(tap)
}
