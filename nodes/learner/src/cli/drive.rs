//! `learner drive`: [`deploy::drive`](super::deploy::drive) on libtorch's agent (recurrent
//! checkpoints included).

use anyhow::Result;
use learner::checkpoint;
use pernav_node::NodeSetup;

use super::deploy::{self, DriveArgs};

/// `drive` on libtorch's agent (recurrent checkpoints included).
pub(crate) fn run(setup: &NodeSetup, args: DriveArgs) -> Result<()> {
    let checkpoint = args.checkpoint.clone();
    deploy::drive(setup, args, &mut |params| {
        let (mut agent, trained) = checkpoint::load_agent(&checkpoint, tch::Device::Cpu)?;
        let c = deploy::drive_config(&trained, params)?;
        c.set_acting(&mut agent).map_err(anyhow::Error::msg)?;
        Ok((Box::new(agent) as Box<dyn learner::Policy>, c))
    })
}
