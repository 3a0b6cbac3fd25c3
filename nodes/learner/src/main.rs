//! `learner`: trains, evaluates and deploys a DQN-family agent.

use std::{io::IsTerminal, path::PathBuf};

use anyhow::{Context, Result, bail};
use clap::{Args, Parser, Subcommand};
use learner::{
    agent::Algorithm,
    checkpoint,
    config::{Profile, ReplayKind, TrainConfig, TransportKind},
    eval,
    train::Trainer,
    transport::Transport,
    transport::ros2::Ros2,
};
use pernav_node::{CommonArgs, NodeSetup, Parameters, split_args};

#[path = "cli/deploy.rs"]
mod deploy;
use deploy::{DriveArgs, TapArgs, finish_tap};

/// `drive` on libtorch's agent (recurrent checkpoints included).
fn drive(setup: &NodeSetup, args: DriveArgs) -> Result<()> {
    let checkpoint = args.checkpoint.clone();
    deploy::drive(setup, args, &mut |params| {
        let (mut agent, trained) = checkpoint::load_agent(&checkpoint, tch::Device::Cpu)?;
        let c = deploy::drive_config(&trained, params)?;
        c.set_acting(&mut agent).map_err(anyhow::Error::msg)?;
        Ok((Box::new(agent) as Box<dyn learner::Policy>, c))
    })
}

/// mimalloc rather than glibc's malloc: over DDS, glibc's heap swung between 270 and
/// 660 MB resident with a live heap of about 110 MB (docs/src/faults.md, "Soak"), where mimalloc
/// returns what is freed.
#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

/// DQN / DDQN with uniform or prioritized replay, over ROS 2 or in-process.
#[derive(Debug, Parser)]
#[command(
    version,
    after_help = "ROS arguments: --ros-args [-r from:=to] [-r __ns:=/ns] [-p name:=value] [--params-file FILE]"
)]
struct Cli {
    #[command(flatten)]
    common: CommonArgs,
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Train an agent; writes metrics.csv, config.yaml and checkpoint/ under --output.
    Train(TrainArgs),
    /// Evaluate a checkpoint on N seeded random start/goal trials.
    Eval(EvalArgs),
    /// Print Q(s, ·) of a checkpoint for one observation, as JSON.
    Q(QArgs),
    /// Deploy a checkpoint: drive to goals from `/goal_pose`.
    Drive(DriveArgs),
    /// Reproduce the paper's Table II and Fig. 3: every method × world × seed, in-process.
    Experiment(ExperimentArgs),
    /// The classical baseline (A* + dynamic-window follower) on the same trials as `eval`.
    Baseline(BaselineArgs),
    /// Draw a recorded episode (`--record FILE.mcap`) as a PNG strip and an animated GIF.
    Replay(ReplayArgs),
    /// An Ape-X actor: drive robots over ROS 2 with the learner's newest weights and send
    /// the transitions to `learner train --transport actors`.
    Actor(ActorArgs),
}

#[derive(Debug, Args)]
struct ReplayArgs {
    /// A recording from `sim_stub --record` or `learner train|eval|drive --record`.
    file: PathBuf,
    /// Which of the selected episodes (0: the first).
    #[arg(long, default_value_t = 0)]
    episode: usize,
    /// Only episodes that ended so: goal, collision or timeout (e.g. the first collision:
    /// `--outcome collision`).
    #[arg(long)]
    outcome: Option<String>,
    /// Only this robot's episodes (several robots record under /robot_i).
    #[arg(long)]
    robot: Option<usize>,
    /// Snapshots in the PNG strip.
    #[arg(long, default_value_t = 6)]
    strip: usize,
    /// Where the PNG and GIF go [default: beside the recording, in <FILE>_replay/].
    #[arg(long)]
    output: Option<PathBuf>,
}

fn replay(args: ReplayArgs) -> Result<()> {
    if let Some(o) = &args.outcome
        && !["goal", "collision", "timeout"].contains(&o.as_str())
    {
        bail!("--outcome {o:?}: expected goal, collision or timeout");
    }
    if args.strip == 0 || args.strip > 50 {
        bail!("--strip {}: expected 1 to 50 snapshots", args.strip);
    }
    let output = args.output.clone().unwrap_or_else(|| {
        let stem = args
            .file
            .file_stem()
            .map_or_else(|| "recording".into(), |s| s.to_string_lossy().into_owned());
        args.file.with_file_name(format!("{stem}_replay"))
    });
    let options = learner::run::replay::ReplayOptions {
        index: args.episode,
        outcome: args.outcome,
        robot: args.robot,
        output,
        strip: args.strip,
    };
    let done = learner::run::replay::replay(&args.file, &options)?;
    if let Some(d) = &done.damage {
        tracing::warn!(
            "{} is damaged {d}; the episodes before the damage were read",
            args.file.display()
        );
    }
    println!(
        "episode {} of robot {} ({}, {} frames)",
        done.episode.get("index").map_or("?", String::as_str),
        done.episode.get("robot").map_or("0", String::as_str),
        done.episode
            .get("outcome")
            .map_or("outcome not recorded", String::as_str),
        done.frames
    );
    println!("strip: {}", done.png.display());
    println!("gif: {}", done.gif.display());
    Ok(())
}

/// Where a run's messages go besides the robot: a recording and/or a live view.
#[derive(Debug, Args)]
struct ActorArgs {
    /// Base settings, as for `train` (observation, actions, reward, n-step: the learner's).
    #[arg(long, value_enum, default_value = "tuned")]
    profile: Profile,
    /// This actor's index in 0..apex.actors (its ε and its episode stream).
    #[arg(long, default_value_t = 0)]
    index: u32,
    /// Actors in the run (`apex.actors`; for the ε schedule).
    #[arg(long)]
    actors: Option<u32>,
    /// Robots this actor drives (`ros2.robots`).
    #[arg(long)]
    robots: Option<u32>,
    /// Its first robot's index: robots `/robot_<first>` … (`ros2.first_robot`).
    #[arg(long)]
    first_robot: Option<u32>,
    #[arg(long)]
    world: Option<String>,
    #[arg(long)]
    seed: Option<u64>,
    /// Stop after this many environment steps (0: run until SIGINT/SIGTERM).
    #[arg(long, default_value_t = 0)]
    max_steps: u64,
}

/// A CLI flag, when given, overrides the parameter of that name (flags beat files and `-p`).
fn set_if_given(params: &mut Parameters, name: &str, value: Option<String>) -> Result<()> {
    if let Some(v) = value {
        params.set_override(name, &v)?;
    }
    Ok(())
}

fn actor(setup: &NodeSetup, args: ActorArgs) -> Result<()> {
    let mut params = setup.params.clone();
    let mut set = |name: &str, value: Option<String>| set_if_given(&mut params, name, value);
    set(
        "world",
        args.world
            .map(|v| serde_yaml_ng::to_string(&v).unwrap_or_default()),
    )?;
    set("seed", args.seed.map(|v| v.to_string()))?;
    set("apex.actors", args.actors.map(|v| v.to_string()))?;
    set("ros2.robots", args.robots.map(|v| v.to_string()))?;
    set("ros2.first_robot", args.first_robot.map(|v| v.to_string()))?;
    let config = TrainConfig::from_params(args.profile, &params).map_err(anyhow::Error::msg)?;
    if args.index >= config.apex.actors {
        anyhow::bail!(
            "--index {} must be below apex.actors ({})",
            args.index,
            config.apex.actors
        );
    }
    tch::set_num_threads(config.threads);
    let mut robots = Ros2::fleet(
        setup.domain_id,
        &setup.names,
        config.ros2_config(),
        config.control_period,
        config.observation.sectors,
        config.route.source,
    )
    .context("connecting to the robots over ROS 2")?;
    let link =
        learner::transport::apex::ActorLink::new(setup.domain_id, &setup.names, &config.apex)
            .context("connecting to the learner over ROS 2")?;
    let stop = link.stop_on_signal();
    learner::run::actor::run_actor(
        &config,
        args.index,
        &mut robots,
        &link,
        &stop,
        args.max_steps,
    )?;
    Ok(())
}

#[derive(Debug, Args)]
struct BaselineArgs {
    /// Base settings (reward and termination rules, action table) as for `train`.
    #[arg(long, value_enum, default_value = "tuned")]
    profile: Profile,
    #[arg(long)]
    world: Option<String>,
    #[arg(long, default_value_t = 100)]
    trials: u32,
    /// Seed of the trial start/goal pairs (as `eval --seed`).
    #[arg(long, default_value_t = 12345)]
    seed: u64,
    /// Keep the driven path of the first N trials.
    #[arg(long, default_value_t = 0)]
    record_paths: u32,
    /// Plan with no map: A* on what the lidar has hit so far, unknown space free, replanned
    /// as walls come into sight (the row beside a lidar-only policy; static worlds).
    #[arg(long)]
    mapless: bool,
    /// The oracle instead of A* + DWA: told every mover's future, it searches the action
    /// sequence in space and time (the ceiling of any policy; in-process only). Its verdict
    /// per trial (solved, unsolvable, out of budget) goes into the results as `oracle`.
    #[arg(long, conflicts_with = "mapless")]
    oracle: bool,
    /// `A* + DWA, tracked`: movers clustered from the scan's returns the map does not
    /// explain, tracked with constant-velocity Kalman filters, and each arc kept clear of
    /// their predicted positions (the lidar only, never the simulator's movers).
    #[arg(long, conflicts_with = "oracle")]
    tracked: bool,
    /// The oracle's search budget per plan, nodes expanded.
    #[arg(long, default_value_t = 200_000, value_parser = clap::value_parser!(u64).range(1..=100_000_000))]
    oracle_budget: u64,
    /// `inproc`, or `ros2`: drive the robot of a simulator over ROS 2 (`ros2.*` parameters,
    /// as for `eval`), planning on the world file `--world` names, which that simulator must
    /// serve (the physics simulator does).
    #[arg(long, value_enum, default_value = "inproc")]
    transport: TransportKind,
    /// Where to write the JSON results.
    #[arg(long, default_value = "runs/baseline.json")]
    output: PathBuf,
}

fn baseline(setup: &NodeSetup, args: BaselineArgs) -> Result<()> {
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

#[derive(Debug, Args)]
struct ExperimentArgs {
    /// Experiment file (methods, worlds, seeds, budget).
    #[arg(long, default_value = "params/experiments/table2.yaml")]
    config: PathBuf,
    /// The file's `quick` variant (about 10 minutes on 2 cores; results under `<name>-quick`).
    #[arg(long)]
    quick: bool,
    /// Results directory [default: results/<name>].
    #[arg(long)]
    output: Option<PathBuf>,
    /// Where each run keeps its checkpoints and metrics [default: <output>/runs].
    #[arg(long)]
    runs: Option<PathBuf>,
    /// Runs trained at once [default: the file's `jobs`].
    #[arg(long)]
    jobs: Option<usize>,
}

#[derive(Debug, Args)]
struct TrainArgs {
    /// Base settings: `paper` (Table I as printed) or `tuned`.
    #[arg(long, value_enum, default_value = "tuned")]
    profile: Profile,
    #[arg(long, value_enum)]
    transport: Option<TransportKind>,
    #[arg(long)]
    world: Option<String>,
    #[arg(long, value_enum)]
    algorithm: Option<Algorithm>,
    #[arg(long, value_enum)]
    replay: Option<ReplayKind>,
    #[arg(long)]
    episodes: Option<u32>,
    /// Budget in environment steps (0: by episodes alone).
    #[arg(long)]
    steps: Option<u64>,
    /// In-process environments stepped together.
    #[arg(long)]
    envs: Option<u32>,
    /// Robots driven together over ROS 2 (`ros2.robots`; several: `/robot_i/...`, as
    /// `sim_stub --robots N` serves them).
    #[arg(long)]
    robots: Option<u32>,
    #[arg(long)]
    seed: Option<u64>,
    /// Run directory.
    #[arg(long, default_value = "runs/train")]
    output: PathBuf,
    /// Continue from `<output>/checkpoint` (its stored config wins).
    #[arg(long)]
    resume: bool,
    /// Print the resolved configuration and exit.
    #[arg(long)]
    print_config: bool,
    #[command(flatten)]
    tap: TapArgs,
}

#[derive(Debug, Args)]
struct EvalArgs {
    #[command(flatten)]
    tap: TapArgs,
    /// Checkpoint directory (e.g. runs/train/checkpoint).
    #[arg(long)]
    checkpoint: PathBuf,
    #[arg(long, default_value_t = 100)]
    trials: u32,
    /// Seed of the trial start/goal pairs.
    #[arg(long, default_value_t = 12345)]
    seed: u64,
    /// World (default: the one trained on).
    #[arg(long)]
    world: Option<String>,
    /// Where to write the JSON results (default: next to the checkpoint).
    #[arg(long)]
    output: Option<PathBuf>,
    /// Run the trials in-process or over ROS 2 (a lockstep simulator on the domain).
    #[arg(long, value_enum, default_value = "inproc")]
    transport: TransportKind,
    /// Keep the driven path of the first N trials in the results (for plots and reports).
    #[arg(long, default_value_t = 0)]
    record_paths: u32,
    /// Write a failure report (failures.md, .json, .png: every collision and timeout on the
    /// map, and the collision rule checked against exact geometry) into this directory.
    #[arg(long)]
    report: Option<PathBuf>,
    /// With --report: the results `learner baseline --oracle` wrote for the same world, seed
    /// and trials; each failure is then marked avoidable (the oracle solved its trial),
    /// unavoidable (unsolvable) or unknown (out of its budget).
    #[arg(long, requires = "report")]
    oracle_verdicts: Option<PathBuf>,
}

#[derive(Debug, Args)]
struct QArgs {
    #[arg(long)]
    checkpoint: PathBuf,
    /// Comma-separated observation features (15 sector ranges / range_max, goal distance,
    /// heading, …). Several observations one after another are an episode from its start:
    /// a recurrent network carries its state through them, and the Q-values of each are
    /// printed as a list of lists.
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    observation: Vec<f32>,
}

fn q_values(args: QArgs) -> Result<()> {
    let (agent, c) = checkpoint::load_agent(&args.checkpoint, tch::Device::Cpu)?;
    let dim = c.observation.dim();
    if args.observation.is_empty() || !args.observation.len().is_multiple_of(dim) {
        bail!(
            "--observation has {} values; this checkpoint's network takes {dim} per observation",
            args.observation.len(),
        );
    }
    let mut memory = vec![0.0; agent.memory_width()];
    let q: Vec<Vec<f32>> = args
        .observation
        .chunks(dim)
        .map(|o| agent.q_values_batch(o, &mut memory).remove(0))
        .collect();
    if let [one] = q.as_slice() {
        println!("{}", serde_json::to_string(one)?);
    } else {
        println!("{}", serde_json::to_string(&q)?);
    }
    Ok(())
}

fn progress_bar(len: u64, what: &str) -> indicatif::ProgressBar {
    if std::io::stdout().is_terminal() {
        let bar = indicatif::ProgressBar::new(len);
        bar.set_style(
            indicatif::ProgressStyle::with_template(
                "{prefix} [{elapsed_precise}] {wide_bar} {pos}/{len} ETA {eta} {msg}",
            )
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        bar.set_prefix(what.to_string());
        bar
    } else {
        indicatif::ProgressBar::hidden()
    }
}

/// `config.envs` in-process simulators, or `config.ros2.robots` robots over ROS 2, each
/// recorded to `tap` when it is on.
fn connect(
    setup: &NodeSetup,
    config: &TrainConfig,
    kind: TransportKind,
    tap: &pernav_node::Tap,
) -> Result<Vec<Box<dyn Transport>>> {
    learner::transport::connect(setup.domain_id, &setup.names, config, kind, tap)
        .context("connecting to the environments")
}

fn train(setup: &NodeSetup, args: TrainArgs) -> Result<()> {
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

fn evaluate(setup: &NodeSetup, args: EvalArgs) -> Result<()> {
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

fn experiment(args: ExperimentArgs) -> Result<()> {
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

/// Serializes a clap value enum the way serde names it.
mod erased {
    pub trait Yaml {
        fn yaml(&self) -> String;
    }
    impl<T: serde::Serialize> Yaml for T {
        fn yaml(&self) -> String {
            serde_yaml_ng::to_string(self)
                .unwrap_or_default()
                .trim()
                .to_string()
        }
    }
}

fn main() -> Result<()> {
    let (args, ros_args) = split_args()?;
    let cli = Cli::parse_from(args);
    pernav_node::init_logging(ros_args.log_level.as_deref());
    let setup = NodeSetup::new("learner", &cli.common, ros_args)?;
    match cli.command {
        Command::Train(args) => train(&setup, args),
        Command::Eval(args) => evaluate(&setup, args),
        Command::Baseline(args) => baseline(&setup, args),
        Command::Q(args) => q_values(args),
        Command::Drive(args) => drive(&setup, args),
        Command::Actor(args) => actor(&setup, args),
        Command::Experiment(args) => experiment(args),
        Command::Replay(args) => replay(args),
    }
}
