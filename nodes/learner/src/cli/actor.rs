//! `learner actor`: an Ape-X actor over ROS 2.

use anyhow::{Context, Result};
use learner::{config::TrainConfig, transport::ros2::Ros2};
use pernav_node::NodeSetup;

use super::set_if_given;
use crate::ActorArgs;

pub(crate) fn run(setup: &NodeSetup, args: ActorArgs) -> Result<()> {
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
