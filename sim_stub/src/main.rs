//! `sim_stub`: the headless parry2d world as a ROS 2 node.

use anyhow::Result;
use clap::Parser;
use pernav_node::{CommonArgs, NodeSetup, split_args};

/// Headless 2-D world with a differential-drive robot and a lidar, served over ROS 2.
#[derive(Debug, Parser)]
#[command(version)]
struct Cli {
    #[command(flatten)]
    common: CommonArgs,
}

fn main() -> Result<()> {
    let (args, ros_args) = split_args()?;
    let cli = Cli::parse_from(args);
    pernav_node::init_logging(ros_args.log_level.as_deref());
    let _setup = NodeSetup::new("sim_stub", &cli.common, ros_args)?;
    anyhow::bail!("the simulator is not available yet in this build")
}
