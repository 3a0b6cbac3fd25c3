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
    /// Row i's first `burn_in[i]` steps only warm its state up: no gradient flows through
    /// them (R2D2's burn-in), so the loss on the steps after trains from a state the
    /// current θ produced but does not chase it.
    pub fn unroll(&self, observations: &Tensor, h0: &Tensor, burn_in: &[i64]) -> Tensor {
        let t_len = observations.size()[1];
        let x = observations.apply(&self.fc).relu(); // [B, T, H]
        let longest = burn_in.iter().copied().max().unwrap_or(0);
        let device = observations.device();
        let mut h = h0.shallow_clone();
        let mut qs = Vec::with_capacity(t_len as usize);
        for t in 0..t_len {
            let nn::GRUState(next) = self
                .gru
                .step(&x.select(1, t), &nn::GRUState(h.unsqueeze(0)));
            let mut next = next.squeeze_dim(0); // [B, H]
            if t < longest {
                // m_i = 1 while row i is still burning in: its state is taken, not trained.
                let m: Vec<f32> = burn_in.iter().map(|&b| f32::from(t < b)).collect();
                let m = Tensor::from_slice(&m).to_device(device).view([-1, 1]);
                next = &m * next.detach() + (1.0 - &m) * &next;
            }
            qs.push(self.q_of(&next));
            h = next;
        }
        Tensor::stack(&qs, 1) // [B, T, A]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tch::Device;

    #[test]
    fn the_unroll_is_the_steps_one_after_another() {
        tch::manual_seed(11);
        let vs = nn::VarStore::new(Device::Cpu);
        let q = RecurrentQNetwork::new(&vs.root(), 5, 3, 8, false);
        let xs = Tensor::randn([2, 4, 5], (Kind::Float, Device::Cpu));
        let h0 = Tensor::randn([2, 8], (Kind::Float, Device::Cpu));
        let unrolled = q.unroll(&xs, &h0, &[2, 0]);
        let mut h = h0;
        for t in 0..4 {
            let (qt, next) = q.step(&xs.select(1, t), &h);
            let gap = (qt - unrolled.select(1, t)).abs().max().double_value(&[]);
            assert!(gap < 1e-5, "step {t}: {gap}");
            h = next;
        }
        // The state carries: the same observation after another history gives other values.
        let (a, _) = q.step(
            &xs.select(1, 0),
            &Tensor::zeros([2, 8], (Kind::Float, Device::Cpu)),
        );
        assert!(
            (a - unrolled.select(1, 0)).abs().max().double_value(&[]) > 1e-4,
            "h0 must matter"
        );
    }

    #[test]
    fn burn_in_steps_pass_no_gradient() {
        tch::manual_seed(2);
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
