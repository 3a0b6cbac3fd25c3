//! `pernav_drive`: `learner drive` without libtorch. The feed-forward policy of a
//! checkpoint evaluated in plain Rust (learner::rl::Mlp), for a robot's computer.
//!
//! Build: `cargo build --release -p learner --no-default-features --features jazzy --bin pernav_drive`

use anyhow::Result;
use clap::Parser;
use learner::checkpoint;
use pernav_node::{CommonArgs, NodeSetup, split_args};

#[path = "../cli/deploy.rs"]
mod deploy;

/// Drives a robot to goals from `/goal_pose` with a trained checkpoint, as `learner drive`
/// does, without libtorch (feed-forward checkpoints only).
#[derive(Debug, Parser)]
#[command(
    version,
    after_help = "ROS arguments: --ros-args [-r from:=to] [-r __ns:=/ns] [-p name:=value] [--params-file FILE]"
)]
struct Cli {
    #[command(flatten)]
    common: CommonArgs,
    #[command(flatten)]
    drive: deploy::DriveArgs,
}

fn main() -> Result<()> {
    let (args, ros_args) = split_args()?;
    let cli = Cli::parse_from(args);
    pernav_node::init_logging(ros_args.log_level.as_deref());
    // The node is `learner` as under `learner drive`, so parameter files and remappings
    // written for one serve the other.
    let setup = NodeSetup::new("learner", &cli.common, ros_args)?;
    let checkpoint = cli.drive.checkpoint.clone();
    deploy::drive(&setup, cli.drive, &mut |params| {
        let (mut policy, trained) = checkpoint::load_mlp(&checkpoint)?;
        let c = deploy::drive_config(&trained, params)?;
        policy
            .set_symmetry(c.symmetry().map_err(anyhow::Error::msg)?)
            .map_err(anyhow::Error::msg)?;
        Ok((Box::new(policy) as Box<dyn learner::Policy>, c))
    })
}
