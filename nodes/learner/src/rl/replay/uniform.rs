//! Uniform replay: every stored transition equally likely.

use rand::{Rng, RngCore};

use super::{Batch, ReplayBuffer, Storage, Transition};

pub struct Uniform {
    storage: Storage,
}

impl Uniform {
    pub fn new(capacity: usize, obs_dim: usize) -> Self {
        Self {
            storage: Storage::new(capacity, obs_dim),
        }
    }

    pub fn from_storage(storage: Storage) -> Self {
        Self { storage }
    }
}

impl ReplayBuffer for Uniform {
    fn push(&mut self, transition: Transition) {
        self.storage.push(&transition);
    }
    fn len(&self) -> usize {
        self.storage.len()
    }
    fn capacity(&self) -> usize {
        self.storage.capacity()
    }
    fn sample(&mut self, batch_size: usize, _progress: f64, rng: &mut dyn RngCore) -> Batch {
        let n = self.storage.len();
        assert!(n > 0, "sampling an empty replay buffer");
        let indices = (0..batch_size).map(|_| rng.random_range(0..n)).collect();
        self.storage.gather(indices, vec![1.0; batch_size])
    }
    fn update_priorities(&mut self, _indices: &[usize], _td_errors: &[f32]) {}
    fn storage(&self) -> &Storage {
        &self.storage
    }
}
