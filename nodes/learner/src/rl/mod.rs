//! The learning core (the paper's Sec. II): [`QNetwork`], [`replay`] (uniform and
//! prioritized, eq. 5–7), the DQN / DDQN [`Agent`] (eq. 3–4) and its optimizers. Knows
//! nothing of robots, simulators or ROS.

pub mod agent;
pub mod optim;
pub mod q_network;
pub mod recurrent;
pub mod replay;
pub mod symmetry;

pub use agent::{Agent, AgentConfig, Algorithm};
pub use q_network::QNetwork;
pub use recurrent::RecurrentQNetwork;
pub use symmetry::Symmetry;

/// Seeds libtorch's generator and holds it until the guard drops.
///
/// The generator is process-global: two threads that seed it and then draw (an agent built
/// beside another, two tests) interleave their draws, and the same seed gives other weights.
/// Everything here that seeds it goes through this one lock.
pub fn seeded(seed: i64) -> std::sync::MutexGuard<'static, ()> {
    static GENERATOR: std::sync::Mutex<()> = std::sync::Mutex::new(());
    let guard = GENERATOR
        .lock()
        .unwrap_or_else(|poisoned| poisoned.into_inner());
    tch::manual_seed(seed);
    guard
}
