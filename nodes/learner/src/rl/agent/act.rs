//! Acting on θ: Q-values, greedy and ε-greedy choices, one observation or a batch in one
//! forward pass, averaged over the mirror when the agent has one.

use rand::{Rng, RngCore};
use tch::{Device, Tensor};

use super::Agent;
use crate::rl::policy::{Policy, argmax};

impl Agent {
    /// Q(s, ·; θ) for one observation (a recurrent network: from the episode's start;
    /// with a mirror, its average).
    pub fn q_values(&self, observation: &[f32]) -> Vec<f32> {
        if self.symmetry.is_some() {
            return self
                .q_values_batch(observation, &mut [])
                .pop()
                .unwrap_or_default();
        }
        tch::no_grad(|| {
            let x = Tensor::from_slice(observation)
                .to_device(self.device)
                .view([1, self.obs_dim]);
            let q = self
                .online
                .forward(&x)
                .view([self.n_actions])
                .to_device(Device::Cpu);
            Vec::<f32>::try_from(&q).unwrap_or_default()
        })
    }

    /// The greedy action.
    pub fn greedy(&self, observation: &[f32]) -> i64 {
        argmax(&self.q_values(observation))
    }

    /// ε-greedy: a uniformly random action with probability ε, else the greedy one.
    pub fn act(&self, observation: &[f32], epsilon: f64, rng: &mut dyn RngCore) -> i64 {
        if rng.random::<f64>() < epsilon {
            rng.random_range(0..self.n_actions)
        } else {
            self.greedy(observation)
        }
    }

    /// Q(s, ·; θ) for a batch of observations `[n · obs_dim]`: `[n][A]`. A recurrent
    /// network reads each row's state h_{t−1} from `memory` (`[n · memory_width]`) and
    /// leaves h_t there; a feed-forward one ignores it (pass `&mut []`).
    pub fn q_values_batch(&self, observations: &[f32], memory: &mut [f32]) -> Vec<Vec<f32>> {
        let n = observations.len() as i64 / self.obs_dim.max(1);
        if n == 0 {
            return vec![];
        }
        if let Some(m) = &self.symmetry {
            // One forward pass over [s; M s]: rows n.. are the mirrors.
            let mut both = observations[..(n * self.obs_dim) as usize].to_vec();
            both.extend(m.observations(&both));
            let q = self.q_values_unmirrored(&both, &mut []);
            let (q, mirrored) = q.split_at(n as usize);
            return q
                .iter()
                .zip(mirrored)
                .map(|(q, qm)| m.average(q, qm))
                .collect();
        }
        self.q_values_unmirrored(observations, memory)
    }

    fn q_values_unmirrored(&self, observations: &[f32], memory: &mut [f32]) -> Vec<Vec<f32>> {
        let n = observations.len() as i64 / self.obs_dim.max(1);
        let width = self.memory_width();
        tch::no_grad(|| {
            let x = Tensor::from_slice(observations)
                .to_device(self.device)
                .view([n, self.obs_dim]);
            let h = (width > 0 && memory.len() == n as usize * width).then(|| {
                Tensor::from_slice(memory)
                    .to_device(self.device)
                    .view([n, width as i64])
            });
            let (q, next) = self.online.step(&x, h.as_ref());
            if let Some(next) = next
                && let Ok(next) = Vec::<f32>::try_from(&next.to_device(Device::Cpu).view([-1]))
                && next.len() == memory.len()
            {
                memory.copy_from_slice(&next);
            }
            let q = q.to_device(Device::Cpu).view([-1]); // [n·A]
            let flat = Vec::<f32>::try_from(&q).unwrap_or_default();
            flat.chunks(self.n_actions as usize)
                .map(<[f32]>::to_vec)
                .collect()
        })
    }

    /// ε-greedy per row with one forward pass: row i draws its coin (and random action)
    /// from `rng` in row order, so a run is the same for the same seed and batch size.
    pub fn act_batch(&self, observations: &[f32], epsilon: f64, rng: &mut dyn RngCore) -> Vec<i64> {
        self.act_batch_within(observations, &mut [], epsilon, rng, None)
    }

    /// [`Agent::act_batch`] with row i choosing only among the actions `allowed[i]` marks
    /// (a shield's mask; at least one per row), greedy and random choices alike.
    pub fn act_batch_within(
        &self,
        observations: &[f32],
        memory: &mut [f32],
        epsilon: f64,
        rng: &mut dyn RngCore,
        allowed: Option<&[Vec<bool>]>,
    ) -> Vec<i64> {
        let n = observations.len() / self.obs_dim.max(1) as usize;
        let explore: Vec<Option<i64>> = (0..n)
            .map(|i| {
                (rng.random::<f64>() < epsilon).then(|| match allowed.and_then(|m| m.get(i)) {
                    Some(mask) => {
                        let ok: Vec<i64> = (0..self.n_actions)
                            .filter(|&a| mask.get(a as usize).copied().unwrap_or(false))
                            .collect();
                        if ok.is_empty() {
                            rng.random_range(0..self.n_actions)
                        } else {
                            ok[rng.random_range(0..ok.len())]
                        }
                    }
                    None => rng.random_range(0..self.n_actions),
                })
            })
            .collect();
        // A recurrent network's state moves on every step, explored or not.
        if explore.iter().all(Option::is_some) && self.memory_width() == 0 {
            return explore.into_iter().flatten().collect();
        }
        let greedy = self.greedy_batch_within(observations, memory, allowed);
        explore
            .into_iter()
            .zip(greedy)
            .map(|(random, best)| random.unwrap_or(best))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use tch::Device;

    use crate::rl::{
        agent::{Agent, AgentConfig},
        symmetry::Symmetry,
    };

    #[test]
    fn a_mirrored_agent_values_a_state_and_its_mirror_alike() {
        // Features 0 ↔ 1 swap, feature 2 changes sign; actions 0 ↔ 2, 1 stays.
        let m = Symmetry::new(vec![1, 0, 2], vec![1.0, 1.0, -1.0], vec![2, 1, 0]).unwrap();
        let mut agent = Agent::new(AgentConfig::default(), 3, 3, Device::Cpu, 9).unwrap();
        let s = [0.3f32, -0.8, 0.5, 1.0, 0.2, -0.4];
        let plain = agent.q_values_batch(&s, &mut []);
        agent.set_symmetry(Some(m.clone())).unwrap();
        assert!(agent.mirrored());
        let q = agent.q_values_batch(&s, &mut []);
        let qm = agent.q_values_batch(&m.observations(&s), &mut []);
        for (row, mirrored) in q.iter().zip(&qm) {
            for a in 0..3 {
                let b = m.action(a as i64) as usize;
                assert!((row[a] - mirrored[b]).abs() < 1e-6, "{row:?} {mirrored:?}");
            }
        }
        // It is the mean of the network's two answers, and one row alike.
        let direct = agent.q_values(&s[..3]);
        assert!(q[0].iter().zip(&direct).all(|(a, b)| (a - b).abs() < 1e-6));
        let unmirrored_mirror = {
            let mut plain_agent = Agent::new(AgentConfig::default(), 3, 3, Device::Cpu, 9).unwrap();
            plain_agent.set_symmetry(None).unwrap();
            plain_agent.q_values_batch(&m.observations(&s), &mut [])
        };
        let mean = m.average(&plain[1], &unmirrored_mirror[1]);
        assert!(q[1].iter().zip(&mean).all(|(a, b)| (a - b).abs() < 1e-6));
        // Of another width, refused.
        let wide = Symmetry::new(vec![0, 1], vec![1.0; 2], vec![0, 1, 2]).unwrap();
        assert!(agent.set_symmetry(Some(wide)).is_err());
    }

    #[test]
    fn masked_actions_are_never_chosen_greedily_or_at_random() {
        use rand::SeedableRng;
        let agent = Agent::new(AgentConfig::default(), 4, 3, Device::Cpu, 3).unwrap();
        let rows: Vec<f32> = (0..40).map(|k| (k as f32 * 0.37).sin()).collect();
        let masks: Vec<Vec<bool>> = (0..10)
            .map(|i| vec![i % 2 == 0, true, i % 3 != 0])
            .collect();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(4);
        for epsilon in [0.0, 0.5, 1.0] {
            for _ in 0..20 {
                let chosen =
                    agent.act_batch_within(&rows, &mut [], epsilon, &mut rng, Some(&masks));
                for (a, mask) in chosen.iter().zip(&masks) {
                    assert!(
                        mask[*a as usize],
                        "ε {epsilon}: action {a} is masked in {mask:?}"
                    );
                }
            }
        }
        // Unmasked, the same rows and seed choose exactly what `act_batch` chooses.
        let mut a = rand_chacha::ChaCha8Rng::seed_from_u64(9);
        let mut b = rand_chacha::ChaCha8Rng::seed_from_u64(9);
        assert_eq!(
            agent.act_batch(&rows, 0.3, &mut a),
            agent.act_batch_within(&rows, &mut [], 0.3, &mut b, None)
        );
    }
}
