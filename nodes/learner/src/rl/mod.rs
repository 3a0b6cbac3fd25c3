//! The learning core (the paper's Sec. II): [`QNetwork`], [`replay`] (uniform and
//! prioritized, eq. 5–7), the DQN / DDQN [`Agent`] (eq. 3–4) and its optimizers. Knows
//! nothing of robots, simulators or ROS. Without the `torch` feature only what acting
//! needs is here: the [`policy`] in plain Rust, the configuration and the mirror.

#[cfg(feature = "torch")]
pub mod agent;
pub mod agent_config;
#[cfg(feature = "torch")]
pub mod optim;
pub mod policy;
#[cfg(feature = "torch")]
pub mod q_network;
#[cfg(feature = "torch")]
pub mod recurrent;
pub mod replay;
pub mod symmetry;

#[cfg(feature = "torch")]
pub use agent::Agent;
pub use agent_config::{AgentConfig, Algorithm};
pub use policy::{Mlp, Policy};
#[cfg(feature = "torch")]
pub use q_network::QNetwork;
#[cfg(feature = "torch")]
pub use recurrent::RecurrentQNetwork;
pub use symmetry::Symmetry;

#[cfg(feature = "torch")]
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
