//! The learning core (the paper's Sec. II): [`QNetwork`], [`replay`] (uniform and
//! prioritized, eq. 5–7), the DQN / DDQN [`Agent`] (eq. 3–4) and its optimizers. Knows
//! nothing of robots, simulators or ROS.

pub mod agent;
pub mod optim;
pub mod q_network;
pub mod recurrent;
pub mod replay;

pub use agent::{Agent, AgentConfig, Algorithm};
pub use q_network::QNetwork;
pub use recurrent::RecurrentQNetwork;
