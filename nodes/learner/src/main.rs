//! `learner`: trains, evaluates and deploys a DQN-family agent.

//!
//! This file holds the arguments and the dispatch; each subcommand's body is in `cli/`.

use std::path::PathBuf;

use anyhow::Result;
use clap::{Args, Parser, Subcommand};
use learner::{
    agent::Algorithm,
    config::{Profile, ReplayKind, TransportKind},
};
use pernav_node::{CommonArgs, NodeSetup, split_args};

mod cli;
use cli::deploy::{DriveArgs, TapArgs};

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
    /// Print Q(s, ·) of a checkpoint for one observation, as JSON: what the policy acts on,
    /// or the network's own (`--network`).
    Q(QArgs),
    /// Deploy a checkpoint: drive to goals from `/goal_pose`.
    ///
    /// Who may command the robot: over DDS, anyone. Without DDS Security (rustdds cannot
    /// give it yet), any participant on the domain can publish `/goal_pose`, `/scan`,
    /// `/odom` or `/map`, call NavigateToPose and answer resets; a domain id keeps apart,
    /// it does not protect. To decide who may steer the robot, use Zenoh with mutual TLS and
    /// the router's roles (the manual's Security chapter):
    ///
    ///   scripts/make-keystore ks
    ///   scripts/zenoh-router --config ks/zenoh/router.json5 &
    ///   RMW_IMPLEMENTATION=rmw_zenoh_cpp ZENOH_SESSION_CONFIG_URI=ks/zenoh/learner.json5
    ///     learner drive --checkpoint ...
    ///
    /// and give goals with the operator's certificate (`ks/zenoh/operator.json5`).
    #[command(verbatim_doc_comment)]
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
    /// The network's own Q(s, ·; θ), as `online.safetensors` computes it in PyTorch. Without
    /// it, the values the policy acts on: for a checkpoint trained with `agent.mirror`, the
    /// mean of Q(s, ·) and the mirrored Q(M s, ·).
    #[arg(long)]
    network: bool,
}

fn main() -> Result<()> {
    let (args, ros_args) = split_args()?;
    let cli = Cli::parse_from(args);
    pernav_node::init_logging(ros_args.log_level.as_deref());
    let setup = NodeSetup::new("learner", &cli.common, ros_args)?;
    match cli.command {
        Command::Train(args) => cli::train::run(&setup, args),
        Command::Eval(args) => cli::eval::run(&setup, args),
        Command::Baseline(args) => cli::baseline::run(&setup, args),
        Command::Q(args) => cli::q::run(args),
        Command::Drive(args) => cli::drive::run(&setup, args),
        Command::Actor(args) => cli::actor::run(&setup, args),
        Command::Experiment(args) => cli::experiment::run(args),
        Command::Replay(args) => cli::replay::run(args),
    }
}
