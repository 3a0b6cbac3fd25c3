//! Replay of sequences for a recurrent Q-network (R2D2, Kapturowski et al. 2019): each
//! item is a stretch of one episode with the actor's state at its start, sampled uniformly
//! or in proportion to a sequence priority p = η · max_t |δ_t| + (1 − η) · mean_t |δ_t|
//! (R2D2's mix; the max keeps one bad step from being averaged away).

use rand::{Rng, RngCore};

use super::{PrioritizedConfig, SumTree};

/// A stretch of one episode: `burn_in` steps that only warm the state up, `trained` steps
/// the loss is on, then up to n more whose rewards and observations feed the n-step targets.
#[derive(Clone, Debug, PartialEq)]
pub struct Sequence {
    /// o_0 … o_len, flat: one more observation than actions (the last step's next state).
    pub observations: Vec<f32>,
    pub actions: Vec<i64>,
    pub rewards: Vec<f32>,
    /// The actor's state h before o_0 (zeros at an episode's start).
    pub start_state: Vec<f32>,
    pub burn_in: u32,
    pub trained: u32,
    /// The last step ended the episode for real (goal, collision): no bootstrap from o_len.
    /// A timeout, or a stretch cut from a longer episode, still bootstraps.
    pub terminal: bool,
}

impl Sequence {
    /// Steps (actions) it holds.
    pub fn len(&self) -> usize {
        self.actions.len()
    }

    pub fn is_empty(&self) -> bool {
        self.actions.is_empty()
    }

    /// Every number finite and the parts the same length (the only sequences a buffer may
    /// hold: one NaN makes every weight NaN).
    pub fn is_valid(&self, obs_dim: usize, hidden: usize) -> bool {
        let n = self.len();
        n > 0
            && self.rewards.len() == n
            && self.observations.len() == (n + 1) * obs_dim
            && self.start_state.len() == hidden
            && (self.burn_in + self.trained) as usize <= n
            && self.trained > 0
            && self.observations.iter().all(|v| v.is_finite())
            && self.rewards.iter().all(|v| v.is_finite())
            && self.start_state.iter().all(|v| v.is_finite())
    }
}

/// A sampled minibatch, padded to the longest sequence: flat row-major arrays.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SequenceBatch {
    /// Buffer slots, for priority updates.
    pub indices: Vec<usize>,
    /// Steps of the longest sequence (T); observations hold T + 1 per row.
    pub steps: usize,
    pub observations: Vec<f32>, // [B * (T+1) * D], zeros past a row's end
    pub actions: Vec<i64>,      // [B * T]
    pub rewards: Vec<f32>,      // [B * T]
    pub lengths: Vec<usize>,    // [B]
    pub burn_in: Vec<i64>,      // [B]
    pub trained: Vec<usize>,    // [B]
    pub terminals: Vec<bool>,   // [B]
    pub start_states: Vec<f32>, // [B * H]
    /// Importance-sampling weights (all 1 when uniform), eq. 7.
    pub weights: Vec<f32>, // [B]
}

impl SequenceBatch {
    pub fn len(&self) -> usize {
        self.indices.len()
    }

    pub fn is_empty(&self) -> bool {
        self.indices.is_empty()
    }
}

/// The ring of sequences, with priorities when `config` is given.
pub struct SequenceReplay {
    items: Vec<Sequence>,
    capacity: usize,
    cursor: usize,
    obs_dim: usize,
    hidden: usize,
    /// PER on sequence priorities; uniform when `None`.
    config: Option<PrioritizedConfig>,
    tree: SumTree,
    max_priority: f64,
}

impl SequenceReplay {
    /// Room for `capacity` sequences of `obs_dim`-wide observations and `hidden`-wide states.
    pub fn new(
        capacity: usize,
        obs_dim: usize,
        hidden: usize,
        config: Option<PrioritizedConfig>,
    ) -> Self {
        let capacity = capacity.max(1);
        Self {
            items: Vec::with_capacity(capacity.min(4096)),
            capacity,
            cursor: 0,
            obs_dim,
            hidden,
            config,
            tree: SumTree::new(capacity),
            max_priority: 1.0,
        }
    }

    pub fn len(&self) -> usize {
        self.items.len()
    }

    pub fn is_empty(&self) -> bool {
        self.items.is_empty()
    }

    pub fn capacity(&self) -> usize {
        self.capacity
    }

    /// Stores `sequence` (at the highest priority seen, so it is sampled soon), replacing
    /// the oldest when full. Returns false, storing nothing, for an invalid one.
    pub fn push(&mut self, sequence: Sequence) -> bool {
        if !sequence.is_valid(self.obs_dim, self.hidden) {
            return false;
        }
        let slot = self.cursor;
        if slot < self.items.len() {
            self.items[slot] = sequence;
        } else {
            self.items.push(sequence);
        }
        self.cursor = (self.cursor + 1) % self.capacity;
        let alpha = self.config.as_ref().map_or(0.0, |c| c.alpha);
        self.tree.set(slot, self.max_priority.powf(alpha));
        true
    }

    /// P(i) of a stored slot.
    pub fn probability(&self, slot: usize) -> f64 {
        self.tree.get(slot) / self.tree.total()
    }

    /// Samples `batch_size` sequences (stratified by priority, or uniformly); `progress` in
    /// [0, 1] anneals PER's β.
    ///
    /// # Panics
    /// The buffer is empty.
    pub fn sample(&self, batch_size: usize, progress: f64, rng: &mut dyn RngCore) -> SequenceBatch {
        assert!(!self.items.is_empty(), "sampling an empty sequence buffer");
        let n = self.items.len();
        let mut indices = Vec::with_capacity(batch_size);
        let mut weights = Vec::with_capacity(batch_size);
        match &self.config {
            None => {
                for _ in 0..batch_size {
                    indices.push(rng.random_range(0..n));
                    weights.push(1.0);
                }
            }
            Some(config) => {
                let total = self.tree.total();
                let segment = total / batch_size as f64;
                let beta = config.beta(progress);
                for k in 0..batch_size {
                    let prefix = segment * (k as f64 + rng.random::<f64>());
                    let slot = self.tree.find(prefix).min(n - 1);
                    let p = self.tree.get(slot) / total; // P(i), eq. 6
                    indices.push(slot);
                    weights.push((n as f64 * p).powf(-beta)); // eq. 7
                }
                let max = weights.iter().copied().fold(f64::MIN_POSITIVE, f64::max);
                weights.iter_mut().for_each(|w| *w /= max);
            }
        }
        self.gather(indices, weights.into_iter().map(|w| w as f32).collect())
    }

    fn gather(&self, indices: Vec<usize>, weights: Vec<f32>) -> SequenceBatch {
        let d = self.obs_dim;
        let steps = indices
            .iter()
            .map(|&i| self.items[i].len())
            .max()
            .unwrap_or(0);
        let mut batch = SequenceBatch {
            steps,
            weights,
            ..SequenceBatch::default()
        };
        for &i in &indices {
            let s = &self.items[i];
            let pad = steps - s.len();
            batch.observations.extend_from_slice(&s.observations);
            batch.observations.extend(std::iter::repeat_n(0.0, pad * d));
            batch.actions.extend_from_slice(&s.actions);
            batch.actions.extend(std::iter::repeat_n(0, pad));
            batch.rewards.extend_from_slice(&s.rewards);
            batch.rewards.extend(std::iter::repeat_n(0.0, pad));
            batch.lengths.push(s.len());
            batch.burn_in.push(i64::from(s.burn_in));
            batch.trained.push(s.trained as usize);
            batch.terminals.push(s.terminal);
            batch.start_states.extend_from_slice(&s.start_state);
        }
        batch.indices = indices;
        batch
    }

    /// Feeds back each sampled sequence's priority (η-mixed |δ|); uniform replay ignores it.
    pub fn update_priorities(&mut self, indices: &[usize], priorities: &[f32]) {
        let Some(config) = &self.config else {
            return;
        };
        for (&slot, &delta) in indices.iter().zip(priorities) {
            let delta = if delta.is_finite() {
                f64::from(delta.abs())
            } else {
                self.max_priority
            };
            let p = delta + config.epsilon;
            self.max_priority = self.max_priority.max(p);
            self.tree.set(slot, p.powf(config.alpha));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    fn sequence(len: usize, tag: f32) -> Sequence {
        Sequence {
            observations: vec![tag; (len + 1) * 2],
            actions: vec![1; len],
            rewards: vec![tag; len],
            start_state: vec![0.0; 3],
            burn_in: 0,
            trained: len as u32,
            terminal: false,
        }
    }

    #[test]
    fn a_batch_pads_short_sequences_and_keeps_their_lengths() {
        let mut replay = SequenceReplay::new(4, 2, 3, None);
        assert!(replay.push(sequence(3, 1.0)));
        assert!(replay.push(sequence(1, 2.0)));
        let batch = replay.gather(vec![0, 1], vec![1.0, 1.0]);
        assert_eq!(batch.steps, 3);
        assert_eq!(batch.lengths, [3, 1]);
        assert_eq!(batch.observations.len(), 2 * 4 * 2);
        // Row 1: two real observations (o_0, o_1), then zeros.
        assert_eq!(&batch.observations[8..12], &[2.0; 4]);
        assert_eq!(&batch.observations[12..16], &[0.0; 4]);
        assert_eq!(batch.rewards, [1.0, 1.0, 1.0, 2.0, 0.0, 0.0]);
    }

    #[test]
    fn invalid_sequences_are_refused_and_the_ring_replaces_the_oldest() {
        let mut replay = SequenceReplay::new(2, 2, 3, None);
        let mut bad = sequence(2, 1.0);
        bad.rewards[1] = f32::NAN;
        assert!(!replay.push(bad));
        let mut short = sequence(2, 1.0);
        short.observations.pop();
        assert!(!replay.push(short));
        assert!(replay.is_empty());
        for tag in [1.0, 2.0, 3.0] {
            assert!(replay.push(sequence(1, tag)));
        }
        assert_eq!(replay.len(), 2);
        let tags: Vec<f32> = replay.items.iter().map(|s| s.rewards[0]).collect();
        assert_eq!(tags, [3.0, 2.0]);
    }

    #[test]
    fn sequence_priorities_steer_sampling() {
        let config = PrioritizedConfig {
            alpha: 1.0,
            ..Default::default()
        };
        let mut replay = SequenceReplay::new(8, 2, 3, Some(config));
        for tag in 0..4 {
            replay.push(sequence(2, tag as f32));
        }
        replay.update_priorities(&[0, 1, 2, 3], &[9.0, 1.0, 1.0, 1.0]);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let mut hits = [0usize; 4];
        for _ in 0..200 {
            for i in replay.sample(4, 0.0, &mut rng).indices {
                hits[i] += 1;
            }
        }
        // P(0) = 9.001 / 12.004 ≈ 0.75.
        let share = hits[0] as f64 / 800.0;
        assert!((share - 0.75).abs() < 0.06, "{hits:?}");
        let batch = replay.sample(4, 0.0, &mut rng);
        let w0 = batch
            .indices
            .iter()
            .zip(&batch.weights)
            .find(|(i, _)| **i == 0)
            .map(|(_, w)| *w);
        if let Some(w0) = w0 {
            assert!(
                batch.weights.iter().all(|w| *w >= w0),
                "{:?}",
                batch.weights
            );
        }
    }
}
