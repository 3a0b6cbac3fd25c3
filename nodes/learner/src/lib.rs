//! The learning side of pernav, by layer:
//! - [`rl`]: the paper's Q-network, replay buffers, agent and optimizers (no ROS, no sim);
//! - [`env`]: observation, actions, reward and termination from `/scan` + `/odom` + goal;
//! - [`transport`]: where observations come from (the simulator in-process, or ROS 2);
//! - [`run`]: rollouts, training, evaluation, deployment, checkpoints, the classical
//!   baseline and failure reports, on top of the three above;
//! - [`experiment`]: the Table II grid and its report, on top of `run`.
//!
//! The `learner` node is a thin CLI over this library.

pub mod config;
pub mod env;
pub mod experiment;
pub mod rl;
pub mod run;
pub mod transport;

pub use rl::{Agent, AgentConfig, Algorithm, QNetwork, agent, optim, q_network, recurrent, replay};
pub use run::{baseline, checkpoint, drive, eval, failures, oracle, rollout, train};
