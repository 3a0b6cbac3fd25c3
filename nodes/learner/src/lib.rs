//! The learning side of pernav, by layer:
//! - [`rl`]: the paper's Q-network, replay buffers, agent and optimizers (no ROS, no sim);
//! - [`env`]: observation, actions, reward and termination from `/scan` + `/odom` + goal;
//! - [`transport`]: where observations come from (the simulator in-process, or ROS 2);
//! - [`run`]: rollouts, training, evaluation, deployment, checkpoints, the classical
//!   baseline and failure reports, on top of the three above;
//! - [`experiment`]: the Table II grid and its report, on top of `run`.
//!
//! The `learner` node is a thin CLI over this library. Without the `torch` feature (on by
//! default) the library is what `pernav_drive` needs: acting, not learning.

pub mod config;
pub mod env;
#[cfg(feature = "torch")]
pub mod experiment;
pub mod rl;
pub mod run;
pub mod transport;

pub use rl::replay;
#[cfg(feature = "torch")]
pub use rl::{Agent, QNetwork, agent, optim, q_network, recurrent};
pub use rl::{AgentConfig, Algorithm, Mlp, Policy};
#[cfg(feature = "torch")]
pub use run::{baseline, eval, failures, oracle, rollout, train};
pub use run::{checkpoint, drive};
