//! The learning side of pernav: the paper's Q-network, replay and agent, and the
//! environment logic (observation, actions, reward) that turns `/scan` + `/odom` into a
//! Markov decision process. The `learner` node calls this library.

pub mod agent;
pub mod env;
pub mod q_network;
pub mod replay;

pub use agent::{Agent, AgentConfig, Algorithm};
pub use q_network::QNetwork;
