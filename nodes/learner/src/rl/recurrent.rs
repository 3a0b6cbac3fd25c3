//! A recurrent Q-network (DRQN, Hausknecht & Stone 2015; R2D2, Kapturowski et al. 2019):
//! one fully connected layer with ReLU, a GRU that carries the episode so far, then the
//! linear (or dueling) head. Q(o_t, h_{t−1}) → (Q(·), h_t): the state h is what the policy
//! remembers of a mover's motion, a command's latency or a drifting odometry.
//!
//! Names follow PyTorch's (`fc.weight`, `gru.weight_ih_l0`, …, `head.weight`), so
//! `torch.nn.GRU` loads the same safetensors and computes the same values.

use tch::{Kind, Tensor, nn, nn::RNN};

/// Q(o, h; θ) step by step, or over a stored sequence from its stored start state.
#[derive(Debug)]
pub struct RecurrentQNetwork {
    fc: nn::Linear,
    gru: nn::GRU,
    head: nn::Linear,
    value: Option<nn::Linear>,
    obs_dim: i64,
    hidden: i64,
}

impl RecurrentQNetwork {
    /// Builds the layers under `path`: `obs_dim` → `hidden` (ReLU) → GRU(`hidden`) →
    /// `n_actions`, with the dueling head when `dueling`.
    pub fn new(path: &nn::Path, obs_dim: i64, n_actions: i64, hidden: i64, dueling: bool) -> Self {
        let linear =
            |name: &str, from: i64, to: i64| nn::linear(path / name, from, to, Default::default());
        Self {
            fc: linear("fc", obs_dim, hidden),
            gru: nn::gru(path / "gru", hidden, hidden, Default::default()),
            head: linear("head", hidden, n_actions),
            value: dueling.then(|| linear("value", hidden, 1)),
            obs_dim,
            hidden,
        }
    }

    /// Width of the state h.
    pub fn hidden(&self) -> i64 {
        self.hidden
    }

    pub fn obs_dim(&self) -> i64 {
        self.obs_dim
    }

    fn q_of(&self, h: &Tensor) -> Tensor {
        let head = h.apply(&self.head);
        match &self.value {
            None => head,
            Some(value) => h.apply(value) + &head - head.mean_dim(-1, true, Kind::Float),
        }
    }

    /// One step: observations `[B, D]` and states h_{t−1} `[B, H]` → (Q `[B, A]`, h_t `[B, H]`).
    pub fn step(&self, observations: &Tensor, h: &Tensor) -> (Tensor, Tensor) {
        let x = observations.apply(&self.fc).relu();
        let nn::GRUState(next) = self.gru.step(&x, &nn::GRUState(h.unsqueeze(0)));
        let next = next.squeeze_dim(0);
        (self.q_of(&next), next)
    }

    /// A stored sequence: observations `[B, T, D]` from states `h0` `[B, H]` → Q `[B, T, A]`.
    /// Row i's first `burn_in[i]` steps only warm its state up (R2D2's burn-in): they run
    /// without gradient, so the loss on the steps after trains from a state the current θ
    /// produced but does not chase it, and their Q-values (never trained on, never a
    /// target) are left at zero.
    pub fn unroll(&self, observations: &Tensor, h0: &Tensor, burn_in: &[i64]) -> Tensor {
        let (b, t_len) = (observations.size()[0], observations.size()[1]);
        let burn_in: Vec<i64> = burn_in.iter().map(|&k| k.clamp(0, t_len - 1)).collect();
        let longest = burn_in.iter().copied().max().unwrap_or(0);
        let shortest = burn_in.iter().copied().min().unwrap_or(0);
        let (device, width) = (observations.device(), self.hidden);
        let x = observations.apply(&self.fc).relu(); // [B, T, H]
        // Each row's state at the end of its burn-in, in one fused call without gradient.
        let start = if longest == 0 {
            h0.shallow_clone()
        } else {
            tch::no_grad(|| {
                let warm = x.narrow(1, 0, longest).detach();
                let (out, _) = self.gru.seq_init(&warm, &nn::GRUState(h0.unsqueeze(0)));
                let states = Tensor::cat(&[h0.unsqueeze(1), out], 1); // [B, longest + 1, H]
                let at = Tensor::from_slice(&burn_in)
                    .to_device(device)
                    .view([b, 1, 1])
                    .expand([b, 1, width], false);
                states.gather(1, &at, false).squeeze_dim(1)
            })
        };
        // The trained part of every row, shifted to the front (zeros after its end), in one
        // fused call with gradient; then back in place.
        let zeros = |n: i64, w: i64| Tensor::zeros([n, w], (Kind::Float, device));
        let shifted: Vec<Tensor> = (0..b)
            .map(|i| {
                let k = burn_in[i as usize];
                let row = x.get(i).narrow(0, k, t_len - k);
                Tensor::cat(&[row, zeros(k - shortest, width)], 0)
            })
            .collect();
        let (out, _) = self.gru.seq_init(
            &Tensor::stack(&shifted, 0),
            &nn::GRUState(start.unsqueeze(0)),
        );
        let q = self.q_of(&out); // [B, T − shortest, A]
        let n_actions = q.size()[2];
        let placed: Vec<Tensor> = (0..b)
            .map(|i| {
                let k = burn_in[i as usize];
                Tensor::cat(&[zeros(k, n_actions), q.get(i).narrow(0, 0, t_len - k)], 0)
            })
            .collect();
        debug_assert_eq!(t_len - shortest, q.size()[1]);
        Tensor::stack(&placed, 0) // [B, T, A]
    }

    /// [`RecurrentQNetwork::unroll`] without gradient (the target network's values): one
    /// fused GRU call over the whole sequence.
    pub fn unroll_values(&self, observations: &Tensor, h0: &Tensor) -> Tensor {
        tch::no_grad(|| {
            let x = observations.apply(&self.fc).relu();
            let (out, _) = self.gru.seq_init(&x, &nn::GRUState(h0.unsqueeze(0)));
            self.q_of(&out)
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tch::Device;

    #[test]
    fn the_unroll_is_the_steps_one_after_another() {
        let _generator = crate::rl::seeded(11);
        let vs = nn::VarStore::new(Device::Cpu);
        let q = RecurrentQNetwork::new(&vs.root(), 5, 3, 8, false);
        let xs = Tensor::randn([2, 4, 5], (Kind::Float, Device::Cpu));
        let h0 = Tensor::randn([2, 8], (Kind::Float, Device::Cpu));
        let burn_in = [2, 0];
        let unrolled = q.unroll(&xs, &h0, &burn_in);
        let values = q.unroll_values(&xs, &h0);
        let mut h = h0.shallow_clone();
        for t in 0..4 {
            let (qt, next) = q.step(&xs.select(1, t), &h);
            let gap = (&qt - values.select(1, t)).abs().max().double_value(&[]);
            assert!(gap < 1e-5, "values, step {t}: {gap}");
            for (row, &k) in burn_in.iter().enumerate() {
                let got = unrolled.get(row as i64).get(t);
                let want = if t < k {
                    qt.get(row as i64).zeros_like()
                } else {
                    qt.get(row as i64)
                };
                let gap = (got - want).abs().max().double_value(&[]);
                assert!(gap < 1e-5, "row {row}, step {t}: {gap}");
            }
            h = next;
        }
        // The state carries: the same observation after another history gives other values.
        let (a, _) = q.step(
            &xs.select(1, 0),
            &Tensor::zeros([2, 8], (Kind::Float, Device::Cpu)),
        );
        assert!(
            (a - values.select(1, 0)).abs().max().double_value(&[]) > 1e-4,
            "h0 must matter"
        );
    }

    #[test]
    fn burn_in_steps_pass_no_gradient() {
        let _generator = crate::rl::seeded(2);
        let vs = nn::VarStore::new(Device::Cpu);
        let q = RecurrentQNetwork::new(&vs.root(), 3, 2, 4, false);
        let xs = Tensor::randn([1, 3, 3], (Kind::Float, Device::Cpu)).set_requires_grad(true);
        let h0 = Tensor::zeros([1, 4], (Kind::Float, Device::Cpu));
        // Loss on the last step only; two burn-in steps: x_0 and x_1 get no gradient
        // through the state, x_2 does.
        q.unroll(&xs, &h0, &[2])
            .select(1, 2)
            .sum(Kind::Float)
            .backward();
        let g = xs
            .grad()
            .abs()
            .sum_dim_intlist(2, false, Kind::Float)
            .view([-1]);
        let g = Vec::<f32>::try_from(&g).unwrap();
        assert_eq!(g[0], 0.0, "{g:?}");
        assert_eq!(g[1], 0.0, "{g:?}");
        assert!(g[2] > 0.0, "{g:?}");
    }
}
