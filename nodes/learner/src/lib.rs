//! The learning side of pernav: the paper's Q-network, replay and agent as a library the
//! `learner` node calls.

pub mod q_network;

pub use q_network::QNetwork;
