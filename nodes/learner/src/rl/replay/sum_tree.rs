//! A sum tree on a flat array: leaves hold priorities, each inner node the sum of its
//! children, so setting a priority and finding the leaf at a prefix sum are O(log n).

use serde::{Deserialize, Serialize};

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SumTree {
    /// Leaves start here (a power of two ≥ capacity); node k has children 2k and 2k+1.
    leaves: usize,
    nodes: Vec<f64>,
}

impl SumTree {
    pub fn new(capacity: usize) -> Self {
        let leaves = capacity.max(1).next_power_of_two();
        Self {
            leaves,
            nodes: vec![0.0; 2 * leaves],
        }
    }

    pub fn total(&self) -> f64 {
        self.nodes[1]
    }

    pub fn get(&self, index: usize) -> f64 {
        self.nodes[self.leaves + index]
    }

    /// Sets leaf `index` to `priority` (≥ 0, finite) and updates its ancestors.
    pub fn set(&mut self, index: usize, priority: f64) {
        debug_assert!(priority.is_finite() && priority >= 0.0);
        let mut k = self.leaves + index;
        self.nodes[k] = priority;
        while k > 1 {
            k /= 2;
            self.nodes[k] = self.nodes[2 * k] + self.nodes[2 * k + 1];
        }
    }

    /// The leaf whose cumulative range holds `prefix` (in [0, total)).
    ///
    /// Round-off can steer the descent into an empty subtree when `prefix` is at the very
    /// end; that case walks back to the nearest leaf with non-zero priority, so a zero
    /// (empty or unused) slot is never returned while any priority is positive.
    pub fn find(&self, prefix: f64) -> usize {
        let mut k = 1;
        let mut prefix = prefix.clamp(0.0, self.total());
        while k < self.leaves {
            let left = self.nodes[2 * k];
            if prefix < left || self.nodes[2 * k + 1] <= 0.0 {
                k *= 2;
            } else {
                prefix -= left;
                k = 2 * k + 1;
            }
        }
        let mut index = k - self.leaves;
        // CRUCIAL round-off guard: never return an empty slot.
        if self.nodes[k] <= 0.0 {
            if let Some(i) = (0..index).rev().find(|&i| self.get(i) > 0.0) {
                index = i;
            } else if let Some(i) = (index..self.leaves).find(|&i| self.get(i) > 0.0) {
                index = i;
            }
        }
        index
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn find_maps_prefix_sums_to_leaves() {
        let mut t = SumTree::new(5);
        for (i, p) in [1.0, 2.0, 3.0, 4.0, 5.0].into_iter().enumerate() {
            t.set(i, p);
        }
        assert_eq!(t.total(), 15.0);
        assert_eq!(t.find(0.0), 0);
        assert_eq!(t.find(0.99), 0);
        assert_eq!(t.find(1.0), 1);
        assert_eq!(t.find(5.99), 2);
        assert_eq!(t.find(14.999), 4);
        // At or beyond the total: the last non-empty leaf, never the empty padding.
        assert_eq!(t.find(15.0), 4);
        assert_eq!(t.find(1e9), 4);
    }

    #[test]
    fn zero_priority_slots_are_never_found() {
        let mut t = SumTree::new(8);
        t.set(2, 1.0);
        t.set(5, 1.0);
        for k in 0..=200 {
            let i = t.find(2.0 * k as f64 / 200.0);
            assert!(i == 2 || i == 5, "{i}");
        }
    }
}
