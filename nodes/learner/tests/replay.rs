//! Replay against brute force: the sum tree under random operations, PER sampling
//! frequencies (chi-square), IS weights (eq. 7), and ring-buffer wrap-around.

use learner::replay::{Prioritized, PrioritizedConfig, ReplayBuffer, SumTree, Transition, Uniform};
use proptest::prelude::*;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn transition(k: usize) -> Transition {
    Transition {
        observation: vec![k as f32; 3],
        action: (k % 25) as i64,
        reward: k as f32,
        next_observation: vec![-(k as f32); 3],
        terminal: k.is_multiple_of(2),
        steps: 1 + (k % 3) as u32,
        demonstration: k.is_multiple_of(5),
    }
}

proptest! {
    #[test]
    fn sum_tree_matches_brute_force(capacity in 1usize..200, ops in prop::collection::vec((0usize..200, 0.0f64..10.0, 0.0f64..1.0), 1..300)) {
        let mut tree = SumTree::new(capacity);
        let mut reference = vec![0.0f64; capacity];
        for (slot, priority, u) in ops {
            let slot = slot % capacity;
            tree.set(slot, priority);
            reference[slot] = priority;
            let total: f64 = reference.iter().sum();
            prop_assert!((tree.total() - total).abs() < 1e-9 * total.max(1.0));
            if total > 0.0 {
                let prefix = u * total;
                let found = tree.find(prefix);
                // Brute force: the first leaf whose cumulative sum exceeds the prefix.
                let mut acc = 0.0;
                let expected = reference.iter().position(|p| { acc += p; prefix < acc }).unwrap_or(capacity - 1);
                prop_assert!(reference[found] > 0.0, "found an empty slot {}", found);
                let cum_before: f64 = reference[..found].iter().sum();
                prop_assert!(found == expected || (cum_before - prefix).abs() < 1e-9 || (cum_before + reference[found] - prefix).abs() < 1e-9,
                    "prefix {} -> {} (expected {})", prefix, found, expected);
            }
        }
    }
}

#[test]
fn per_sampling_frequencies_match_p_alpha() {
    // Priorities |δ| + ε for 8 slots; α = 0.7.
    let config = PrioritizedConfig {
        alpha: 0.7,
        beta_start: 0.4,
        epsilon: 1e-6,
    };
    let mut buffer = Prioritized::new(8, 3, config);
    for k in 0..8 {
        buffer.push(transition(k));
    }
    let deltas: Vec<f32> = vec![0.1, 0.5, 1.0, 2.0, 0.0, 3.0, 0.25, 1.5];
    buffer.update_priorities(&(0..8).collect::<Vec<_>>(), &deltas);
    let p: Vec<f64> = deltas
        .iter()
        .map(|d| (f64::from(*d) + 1e-6).powf(0.7))
        .collect();
    let total: f64 = p.iter().sum();
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let mut counts = [0u64; 8];
    let draws = 100_000;
    for _ in 0..draws / 50 {
        for i in buffer.sample(50, 0.0, &mut rng).indices {
            counts[i] += 1;
        }
    }
    // Pearson chi-square, 7 degrees of freedom: 24.32 is the 0.999 quantile.
    let chi2: f64 = (0..8)
        .filter(|&i| p[i] > 1e-3)
        .map(|i| {
            let expected = draws as f64 * p[i] / total;
            (counts[i] as f64 - expected).powi(2) / expected
        })
        .sum();
    assert!(chi2 < 24.32, "chi-square {chi2}, counts {counts:?}");
    assert!(
        counts[4] < 50,
        "a zero-error slot is (almost) never drawn: {}",
        counts[4]
    );
}

#[test]
fn importance_weights_follow_eq_7() {
    let config = PrioritizedConfig {
        alpha: 1.0,
        beta_start: 0.5,
        epsilon: 1e-9,
    };
    let mut buffer = Prioritized::new(4, 3, config);
    for k in 0..4 {
        buffer.push(transition(k));
    }
    buffer.update_priorities(&[0, 1, 2, 3], &[1.0, 2.0, 3.0, 4.0]);
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    for progress in [0.0, 0.5, 1.0] {
        let beta = 0.5 + 0.5 * progress;
        let batch = buffer.sample(64, progress, &mut rng);
        // w_i = (N · P(i))^-β / max_j w_j over the batch.
        let raw: Vec<f64> = batch
            .indices
            .iter()
            .map(|&i| (4.0 * (i as f64 + 1.0) / 10.0).powf(-beta))
            .collect();
        let max = raw.iter().cloned().fold(0.0, f64::max);
        for (w, r) in batch.weights.iter().zip(&raw) {
            assert!(
                (f64::from(*w) - r / max).abs() < 1e-6,
                "β {beta}: {w} vs {}",
                r / max
            );
        }
        assert!(batch.weights.iter().all(|w| *w <= 1.0));
    }
}

#[test]
fn new_transitions_enter_at_max_priority() {
    let mut buffer = Prioritized::new(4, 3, PrioritizedConfig::default());
    buffer.push(transition(0));
    buffer.update_priorities(&[0], &[5.0]);
    buffer.push(transition(1));
    assert_eq!(buffer.tree().get(1), buffer.tree().get(0));
}

#[test]
fn buffers_wrap_around_at_capacity() {
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let mut uniform = Uniform::new(5, 3);
    let mut per = Prioritized::new(5, 3, PrioritizedConfig::default());
    for k in 0..12 {
        uniform.push(transition(k));
        per.push(transition(k));
    }
    for buffer in [&mut uniform as &mut dyn ReplayBuffer, &mut per] {
        assert_eq!(buffer.len(), 5);
        // Slots hold transitions 10, 11, 7, 8, 9: the oldest were overwritten.
        let held: Vec<f32> = (0..5).map(|i| buffer.storage().get(i).reward).collect();
        assert_eq!(held, vec![10.0, 11.0, 7.0, 8.0, 9.0]);
        let batch = buffer.sample(100, 0.0, &mut rng);
        assert!(batch.rewards.iter().all(|r| *r >= 7.0));
        assert_eq!(batch.observations.len(), 300);
    }
}
