//! Experience replay (Lin 1992; prioritized: Schaul et al. 2016, "Prioritized Experience
//! Replay"): a ring buffer of [`Transition`]s sampled uniformly or in proportion to
//! priority, behind one [`ReplayBuffer`] interface.

mod prioritized;
mod sequence;
mod storage;
mod sum_tree;
mod uniform;

pub use prioritized::{Prioritized, PrioritizedConfig};
pub use sequence::{Sequence, SequenceBatch, SequenceReplay};
pub use storage::Storage;
pub use sum_tree::SumTree;
pub use uniform::Uniform;

use rand::RngCore;

/// One step of experience (s, a, r, s', terminal).
#[derive(Clone, Debug, PartialEq)]
pub struct Transition {
    pub observation: Vec<f32>,
    pub action: i64,
    pub reward: f32,
    pub next_observation: Vec<f32>,
    /// True only when the episode really ended (goal or collision): no bootstrap from s'.
    /// A timeout is not terminal — the state had a future, we just stopped watching.
    pub terminal: bool,
    /// Environment steps from `observation` to `next_observation`: 1, or up to n for an
    /// n-step return (`reward` is then Σ γ^k r_k and the bootstrap is discounted by γ^steps).
    pub steps: u32,
    /// Taken by a teacher (`teacher.fraction`), not the policy: a demonstration, which the
    /// margin loss (`agent.margin_loss`, DQfD) holds the policy to.
    pub demonstration: bool,
}

impl Transition {
    /// Every number finite: the only transitions a replay buffer may hold (one NaN in a
    /// minibatch makes the loss, then every weight, NaN).
    pub fn is_finite(&self) -> bool {
        self.reward.is_finite()
            && self.observation.iter().all(|v| v.is_finite())
            && self.next_observation.iter().all(|v| v.is_finite())
    }
}

/// A sampled minibatch: flat row-major arrays ready to become tensors.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Batch {
    /// Buffer slots, for priority updates.
    pub indices: Vec<usize>,
    pub observations: Vec<f32>,      // [B * obs_dim]
    pub actions: Vec<i64>,           // [B]
    pub rewards: Vec<f32>,           // [B]
    pub next_observations: Vec<f32>, // [B * obs_dim]
    pub terminals: Vec<f32>,         // [B], 1.0 = no bootstrap
    /// Environment steps each reward spans (n-step returns), `[B]`.
    pub steps: Vec<f32>,
    /// 1.0 where the action was a teacher's, `[B]`.
    pub demonstrations: Vec<f32>,
    /// Importance-sampling weights (all 1 for uniform replay), eq. 7.
    pub weights: Vec<f32>, // [B]
}

impl Batch {
    pub fn len(&self) -> usize {
        self.indices.len()
    }
    pub fn is_empty(&self) -> bool {
        self.indices.is_empty()
    }
}

/// What the agent needs from a replay memory.
pub trait ReplayBuffer: Send {
    fn push(&mut self, transition: Transition);
    /// Stores a transition whose |δ| is already known (an Ape-X actor computed it);
    /// uniform replay ignores it.
    fn push_prioritized(&mut self, transition: Transition, td_error: f32) {
        let _ = td_error;
        self.push(transition);
    }
    fn len(&self) -> usize;
    fn is_empty(&self) -> bool {
        self.len() == 0
    }
    fn capacity(&self) -> usize;
    /// Samples `batch_size` transitions; `progress` in [0, 1] is the fraction of training
    /// done (PER anneals β with it).
    fn sample(&mut self, batch_size: usize, progress: f64, rng: &mut dyn RngCore) -> Batch;
    /// Feeds back |δ| for the sampled slots (PER); uniform replay ignores it.
    fn update_priorities(&mut self, indices: &[usize], td_errors: &[f32]);
    /// The underlying storage, for checkpoints.
    fn storage(&self) -> &Storage;
    /// PER's per-slot p^α and running max (None for uniform replay), for checkpoints.
    fn priorities(&self) -> Option<(Vec<f64>, f64)> {
        None
    }
}
