//! The ring buffer itself: flat arrays of observations, actions, rewards and flags.

use serde::{Deserialize, Serialize};

use super::{Batch, Transition};

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Storage {
    capacity: usize,
    obs_dim: usize,
    /// Next slot to write.
    cursor: usize,
    len: usize,
    observations: Vec<f32>,
    next_observations: Vec<f32>,
    actions: Vec<i64>,
    rewards: Vec<f32>,
    terminals: Vec<f32>,
    /// Steps each stored reward spans; empty in checkpoints written before n-step returns
    /// (read as all 1).
    #[serde(default)]
    steps: Vec<f32>,
    /// 1.0 where a teacher acted; empty in checkpoints written before the teacher (read
    /// as none).
    #[serde(default)]
    demonstrations: Vec<f32>,
}

impl Storage {
    pub fn new(capacity: usize, obs_dim: usize) -> Self {
        assert!(capacity > 0, "replay capacity must be positive");
        Self {
            capacity,
            obs_dim,
            cursor: 0,
            len: 0,
            observations: vec![0.0; capacity * obs_dim],
            next_observations: vec![0.0; capacity * obs_dim],
            actions: vec![0; capacity],
            rewards: vec![0.0; capacity],
            terminals: vec![0.0; capacity],
            steps: vec![1.0; capacity],
            demonstrations: vec![0.0; capacity],
        }
    }

    pub fn capacity(&self) -> usize {
        self.capacity
    }
    pub fn len(&self) -> usize {
        self.len
    }
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
    pub fn obs_dim(&self) -> usize {
        self.obs_dim
    }

    /// Checks a deserialized storage against the expected shape and content (filling in
    /// the n-step column of an older checkpoint): a checkpoint is external input, and what
    /// it holds is trained on, so it must pass what [`Transition::is_finite`] and the action
    /// table would have let into the buffer.
    ///
    /// # Errors
    /// Array lengths that disagree with capacity and observation size, a non-finite stored
    /// value, an action outside `0..n_actions`, or a step count below 1.
    pub fn validate(
        &mut self,
        capacity: usize,
        obs_dim: usize,
        n_actions: usize,
    ) -> Result<(), String> {
        self.validate_shape(capacity, obs_dim)?;
        let rows = 0..self.len * obs_dim;
        let finite = |v: &[f32]| v.iter().all(|x| x.is_finite());
        if !finite(&self.observations[rows.clone()]) || !finite(&self.next_observations[rows]) {
            return Err("a stored observation is not finite".into());
        }
        if !finite(&self.rewards[..self.len]) {
            return Err("a stored reward is not finite".into());
        }
        if let Some(a) = self.actions[..self.len]
            .iter()
            .find(|a| !(0..n_actions as i64).contains(a))
        {
            return Err(format!("stored action {a} is outside 0..{n_actions}"));
        }
        if !self.terminals[..self.len]
            .iter()
            .all(|t| *t == 0.0 || *t == 1.0)
        {
            return Err("a stored terminal flag is neither 0 nor 1".into());
        }
        if !self.steps[..self.len]
            .iter()
            .all(|s| s.is_finite() && *s >= 1.0)
        {
            return Err("a stored step count is below 1 or not finite".into());
        }
        if !self.demonstrations[..self.len]
            .iter()
            .all(|d| *d == 0.0 || *d == 1.0)
        {
            return Err("a stored demonstration flag is neither 0 nor 1".into());
        }
        Ok(())
    }

    fn validate_shape(&mut self, capacity: usize, obs_dim: usize) -> Result<(), String> {
        if self.steps.is_empty() {
            self.steps = vec![1.0; self.capacity];
        }
        if self.demonstrations.is_empty() {
            self.demonstrations = vec![0.0; self.capacity];
        }
        let ok = self.capacity == capacity
            && self.obs_dim == obs_dim
            && self.len <= capacity
            && self.cursor < capacity
            && (self.len == capacity || self.cursor == self.len)
            && self.observations.len() == capacity * obs_dim
            && self.next_observations.len() == capacity * obs_dim
            && self.actions.len() == capacity
            && self.rewards.len() == capacity
            && self.terminals.len() == capacity
            && self.steps.len() == capacity
            && self.demonstrations.len() == capacity;
        if ok {
            Ok(())
        } else {
            Err(format!(
                "stored arrays do not fit capacity {capacity} × observation size {obs_dim}"
            ))
        }
    }

    /// Writes `t` over the oldest slot once full; returns the slot written.
    pub fn push(&mut self, t: &Transition) -> usize {
        assert_eq!(t.observation.len(), self.obs_dim, "observation size");
        assert_eq!(
            t.next_observation.len(),
            self.obs_dim,
            "next observation size"
        );
        let slot = self.cursor;
        let row = slot * self.obs_dim..(slot + 1) * self.obs_dim;
        self.observations[row.clone()].copy_from_slice(&t.observation);
        self.next_observations[row].copy_from_slice(&t.next_observation);
        self.actions[slot] = t.action;
        self.rewards[slot] = t.reward;
        self.terminals[slot] = if t.terminal { 1.0 } else { 0.0 };
        self.steps[slot] = t.steps as f32;
        self.demonstrations[slot] = if t.demonstration { 1.0 } else { 0.0 };
        self.cursor = (self.cursor + 1) % self.capacity;
        self.len = (self.len + 1).min(self.capacity);
        slot
    }

    pub fn get(&self, slot: usize) -> Transition {
        let row = slot * self.obs_dim..(slot + 1) * self.obs_dim;
        Transition {
            observation: self.observations[row.clone()].to_vec(),
            action: self.actions[slot],
            reward: self.rewards[slot],
            next_observation: self.next_observations[row].to_vec(),
            terminal: self.terminals[slot] > 0.5,
            steps: self.steps[slot] as u32,
            demonstration: self.demonstrations[slot] > 0.5,
        }
    }

    /// Gathers `indices` into a batch with the given IS weights.
    pub fn gather(&self, indices: Vec<usize>, weights: Vec<f32>) -> Batch {
        let d = self.obs_dim;
        let mut b = Batch {
            observations: Vec::with_capacity(indices.len() * d),
            next_observations: Vec::with_capacity(indices.len() * d),
            ..Batch::default()
        };
        for &i in &indices {
            b.observations
                .extend_from_slice(&self.observations[i * d..(i + 1) * d]);
            b.next_observations
                .extend_from_slice(&self.next_observations[i * d..(i + 1) * d]);
            b.actions.push(self.actions[i]);
            b.rewards.push(self.rewards[i]);
            b.terminals.push(self.terminals[i]);
            b.steps.push(self.steps[i]);
            b.demonstrations.push(self.demonstrations[i]);
        }
        b.indices = indices;
        b.weights = weights;
        b
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn one(demonstration: bool) -> Transition {
        Transition {
            observation: vec![0.5, -0.5],
            action: 2,
            reward: 1.0,
            next_observation: vec![0.25, 0.0],
            terminal: false,
            steps: 3,
            demonstration,
        }
    }

    #[test]
    fn a_checkpoint_from_before_the_teacher_reads_as_holding_no_demonstration() {
        let mut storage = Storage::new(4, 2);
        storage.push(&one(true));
        storage.push(&one(false));
        let mut json: serde_json::Value = serde_json::to_value(&storage).unwrap();
        let back: Storage = serde_json::from_value(json.clone()).unwrap();
        assert!(back.get(0).demonstration && !back.get(1).demonstration);
        // Older files have neither the n-step nor the demonstration column.
        let fields = json.as_object_mut().unwrap();
        fields.remove("demonstrations");
        fields.remove("steps");
        let mut old: Storage = serde_json::from_value(json.clone()).unwrap();
        old.validate(4, 2, 3).unwrap();
        assert_eq!((old.get(0).demonstration, old.get(0).steps), (false, 1));
        // A flag that is neither 0 nor 1 is refused by name.
        let mut bad = back;
        bad.demonstrations[1] = 0.5;
        let e = bad.validate(4, 2, 3).unwrap_err();
        assert!(e.contains("demonstration"), "{e}");
    }
}
