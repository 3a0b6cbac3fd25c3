//! `learner`: trains, evaluates and deploys a DQN-family agent as a ROS 2 node.

use anyhow::{Result, bail};
use clap::{Parser, Subcommand};
use pernav_node::{CommonArgs, NodeSetup, split_args};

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
    /// Train an agent (transport `inproc` or `ros2`).
    Train,
    /// Evaluate a checkpoint on N seeded random start/goal trials.
    Eval,
    /// Deploy a checkpoint: drive to goals from `/goal_pose`.
    Drive,
    /// Reproduce the paper's Table II and Fig. 3.
    Experiment,
}

fn main() -> Result<()> {
    let (args, ros_args) = split_args()?;
    let cli = Cli::parse_from(args);
    pernav_node::init_logging(ros_args.log_level.as_deref());
    let _setup = NodeSetup::new("learner", &cli.common, ros_args)?;
    bail!(
        "`learner {:?}` is not available yet in this build",
        cli.command
    )
}
