//! The learning side of pernav: the paper's Q-network, replay and agent, and the
//! environment logic (observation, actions, reward) that turns `/scan` + `/odom` into a
//! Markov decision process. The `learner` node calls this library.

pub mod agent;
pub mod baseline;
pub mod checkpoint;
pub mod config;
pub mod drive;
pub mod env;
pub mod eval;
pub mod experiment;
pub mod failures;
pub mod optim;
pub mod q_network;
pub mod replay;
pub mod rollout;
pub mod train;
pub mod transport;
pub mod transport_ros2;

pub use agent::{Agent, AgentConfig, Algorithm};
pub use q_network::QNetwork;
