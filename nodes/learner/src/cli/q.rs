//! `learner q`: the Q-values of a checkpoint for given observations, as JSON.

use anyhow::{Result, bail};
use learner::checkpoint;

use crate::QArgs;

pub(crate) fn run(args: QArgs) -> Result<()> {
    let (mut agent, c) = checkpoint::load_agent(&args.checkpoint, tch::Device::Cpu)?;
    if args.network {
        // The mirror is how the policy acts, not part of θ.
        agent.set_symmetry(None).map_err(anyhow::Error::msg)?;
    }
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
