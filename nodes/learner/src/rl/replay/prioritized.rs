//! Proportional prioritized replay (Schaul et al. 2016, paper eq. 5–7).
//!
//! p_i = |δ_i| + ε;  P(i) = p_i^α / Σ_k p_k^α  (eq. 6);  w_i = (N · P(i))^-β / max_j w_j (eq. 7),
//! with β annealed linearly from β₀ to 1 over training.

use rand::{Rng, RngCore};
use serde::{Deserialize, Serialize};

use super::{Batch, ReplayBuffer, Storage, SumTree, Transition};

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PrioritizedConfig {
    /// α: how much prioritization is used (0 = uniform).
    pub alpha: f64,
    /// β₀: importance-sampling correction at the start, annealed to 1.
    pub beta_start: f64,
    /// ε: keeps every priority above zero.
    pub epsilon: f64,
}

impl PrioritizedConfig {
    /// β for a training `progress` in [0, 1]: linear from β₀ to 1.
    pub fn beta(&self, progress: f64) -> f64 {
        self.beta_start + (1.0 - self.beta_start) * progress.clamp(0.0, 1.0)
    }
}

impl Default for PrioritizedConfig {
    fn default() -> Self {
        Self {
            alpha: 0.6,
            beta_start: 0.4,
            epsilon: 1e-3,
        }
    }
}

pub struct Prioritized {
    storage: Storage,
    /// Holds p_i^α per slot.
    tree: SumTree,
    config: PrioritizedConfig,
    /// Largest p_i = |δ| + ε seen so far (before the α power).
    max_priority: f64,
}

impl Prioritized {
    pub fn new(capacity: usize, obs_dim: usize, config: PrioritizedConfig) -> Self {
        Self {
            storage: Storage::new(capacity, obs_dim),
            tree: SumTree::new(capacity),
            config,
            max_priority: 1.0,
        }
    }

    /// P(i), eq. 6.
    pub fn probability(&self, slot: usize) -> f64 {
        self.tree.get(slot) / self.tree.total()
    }

    pub fn tree(&self) -> &SumTree {
        &self.tree
    }

    /// State beside the storage, for checkpoints: per-slot p^α and the running max.
    pub fn priorities(&self) -> (Vec<f64>, f64) {
        (
            (0..self.storage.len()).map(|i| self.tree.get(i)).collect(),
            self.max_priority,
        )
    }

    pub fn restore(
        storage: Storage,
        config: PrioritizedConfig,
        priorities: &[f64],
        max_priority: f64,
    ) -> Self {
        let mut tree = SumTree::new(storage.capacity());
        for (i, p) in priorities.iter().enumerate() {
            tree.set(i, *p);
        }
        Self {
            storage,
            tree,
            config,
            max_priority,
        }
    }
}

impl ReplayBuffer for Prioritized {
    fn push(&mut self, transition: Transition) {
        let slot = self.storage.push(&transition);
        // CRUCIAL: new transitions get the maximum priority so each is replayed at least
        // once before its TD error is known.
        self.tree
            .set(slot, self.max_priority.powf(self.config.alpha));
    }

    fn push_prioritized(&mut self, transition: Transition, td_error: f32) {
        let slot = self.storage.push(&transition);
        self.update_priorities(&[slot], &[td_error]);
    }

    fn len(&self) -> usize {
        self.storage.len()
    }

    fn capacity(&self) -> usize {
        self.storage.capacity()
    }

    fn sample(&mut self, batch_size: usize, progress: f64, rng: &mut dyn RngCore) -> Batch {
        assert!(!self.storage.is_empty(), "sampling an empty replay buffer");
        let total = self.tree.total();
        let segment = total / batch_size as f64;
        let n = self.storage.len() as f64;
        let beta = self.config.beta(progress);
        let mut indices = Vec::with_capacity(batch_size);
        let mut weights = Vec::with_capacity(batch_size);
        for k in 0..batch_size {
            // Stratified: one draw from each of batch_size equal slices of the total.
            let prefix = segment * (k as f64 + rng.random::<f64>());
            let slot = self.tree.find(prefix).min(self.storage.len() - 1);
            let p = self.tree.get(slot) / total; // P(i), eq. 6
            indices.push(slot);
            weights.push((n * p).powf(-beta)); // eq. 7 before normalization
        }
        // CRUCIAL: normalize by the largest weight so updates are only ever scaled down.
        let max = weights.iter().cloned().fold(f64::MIN_POSITIVE, f64::max);
        let weights = weights.into_iter().map(|w| (w / max) as f32).collect();
        self.storage.gather(indices, weights)
    }

    fn update_priorities(&mut self, indices: &[usize], td_errors: &[f32]) {
        for (&slot, &delta) in indices.iter().zip(td_errors) {
            let delta = if delta.is_finite() {
                f64::from(delta.abs())
            } else {
                self.max_priority
            };
            let p = delta + self.config.epsilon; // eq. 5 plus ε
            self.max_priority = self.max_priority.max(p);
            self.tree.set(slot, p.powf(self.config.alpha));
        }
    }

    fn storage(&self) -> &Storage {
        &self.storage
    }

    fn priorities(&self) -> Option<(Vec<f64>, f64)> {
        Some((
            (0..self.storage.len()).map(|i| self.tree.get(i)).collect(),
            self.max_priority,
        ))
    }
}
