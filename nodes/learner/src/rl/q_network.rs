//! The paper's Q-network (Sec. II-A): two fully connected layers of 512 with ReLU
//! (`agent.depth` layers of `agent.hidden`), then a linear head with one Q-value per discrete action; optionally the dueling head of Wang et
//! al. 2016, Q(s, a) = V(s) + A(s, a) − mean_a' A(s, a').

use tch::{Device, Kind, Tensor, nn, nn::Module};

pub use super::agent_config::{DEPTH, HIDDEN};

/// Q(s, ·; θ): observation `[B, obs_dim]` → action values `[B, n_actions]`.
#[derive(Debug)]
pub struct QNetwork {
    /// `fc1` … `fc<depth>`, each followed by a ReLU.
    layers: Vec<nn::Linear>,
    /// Q(s, ·), or A(s, ·) with the dueling head.
    head: nn::Linear,
    /// V(s) of the dueling head.
    value: Option<nn::Linear>,
    obs_dim: i64,
    n_actions: i64,
}

impl QNetwork {
    /// Builds the layers under `path` (whose var store holds θ).
    pub fn new(path: &nn::Path, obs_dim: i64, n_actions: i64) -> Self {
        Self::with_head(path, obs_dim, n_actions, false, HIDDEN, DEPTH)
    }

    /// As [`QNetwork::new`], with the dueling head when `dueling`, and `depth` hidden layers
    /// of `hidden` units.
    pub fn with_head(
        path: &nn::Path,
        obs_dim: i64,
        n_actions: i64,
        dueling: bool,
        hidden: i64,
        depth: u32,
    ) -> Self {
        let linear =
            |name: &str, from: i64, to: i64| nn::linear(path / name, from, to, Default::default());
        // Built in name order, as before there was a depth: one seed, the same weights.
        let layers = (1..=depth.max(1))
            .map(|k| {
                linear(
                    &format!("fc{k}"),
                    if k == 1 { obs_dim } else { hidden },
                    hidden,
                )
            })
            .collect();
        Self {
            layers,
            head: linear("head", hidden, n_actions),
            value: dueling.then(|| linear("value", hidden, 1)),
            obs_dim,
            n_actions,
        }
    }

    pub fn obs_dim(&self) -> i64 {
        self.obs_dim
    }

    pub fn n_actions(&self) -> i64 {
        self.n_actions
    }
}

impl Module for QNetwork {
    fn forward(&self, observations: &Tensor) -> Tensor {
        let hidden = self
            .layers
            .iter()
            .fold(observations.shallow_clone(), |x, layer| {
                x.apply(layer).relu()
            }); // [B, hidden]
        let head = hidden.apply(&self.head); // [B, A]
        match &self.value {
            None => head,
            // Dueling: V(s) + A(s, a) − mean_a' A(s, a'), so V and A stay identifiable.
            Some(value) => hidden.apply(value) + &head - head.mean_dim(1, true, Kind::Float),
        }
    }
}

/// CUDA when libtorch sees a GPU, else CPU (everything here is tested on CPU).
pub fn default_device() -> Device {
    Device::cuda_if_available()
}

#[cfg(test)]
mod tests {
    use super::*;
    use tch::nn::OptimizerConfig;

    #[test]
    fn forward_and_backward_on_cpu_change_the_prediction() {
        let _generator = crate::rl::seeded(7);
        let vs = nn::VarStore::new(Device::Cpu);
        let q = QNetwork::new(&vs.root(), 17, 25);
        assert_eq!(vs.variables().len(), 6);
        let n_params: i64 = vs
            .trainable_variables()
            .iter()
            .map(|t| t.numel() as i64)
            .sum();
        assert_eq!(n_params, 17 * 512 + 512 + 512 * 512 + 512 + 512 * 25 + 25);

        let x = Tensor::randn([64, 17], (Kind::Float, Device::Cpu));
        let target = Tensor::ones([64, 25], (Kind::Float, Device::Cpu));
        let mut opt = nn::Adam::default().build(&vs, 1e-3).unwrap();
        let loss_before = q.forward(&x).mse_loss(&target, tch::Reduction::Mean);
        assert_eq!(q.forward(&x).size(), vec![64, 25]);
        for _ in 0..20 {
            let loss = q.forward(&x).mse_loss(&target, tch::Reduction::Mean);
            opt.backward_step(&loss);
        }
        let loss_after = q.forward(&x).mse_loss(&target, tch::Reduction::Mean);
        let (b, a) = (loss_before.double_value(&[]), loss_after.double_value(&[]));
        assert!(
            a < 0.5 * b,
            "20 Adam steps should halve the loss: {b} -> {a}"
        );
        // Every parameter received a gradient.
        for v in vs.trainable_variables() {
            assert!(v.grad().defined());
        }
    }

    #[test]
    fn dueling_q_is_value_plus_centred_advantage() {
        let _generator = crate::rl::seeded(3);
        let vs = nn::VarStore::new(Device::Cpu);
        let q = QNetwork::with_head(&vs.root(), 5, 4, true, HIDDEN, DEPTH);
        assert_eq!(vs.variables().len(), 8);
        let x = Tensor::randn([3, 5], (Kind::Float, Device::Cpu));
        let out = q.forward(&x); // [3, 4]
        assert_eq!(out.size(), vec![3, 4]);
        // mean_a Q(s, a) = V(s) exactly.
        let hidden = q
            .layers
            .iter()
            .fold(x.shallow_clone(), |x, l| x.apply(l).relu());
        let v = hidden.apply(q.value.as_ref().unwrap()).squeeze_dim(1);
        let gap = (out.mean_dim(1, false, Kind::Float) - v)
            .abs()
            .max()
            .double_value(&[]);
        assert!(gap < 1e-5, "{gap}");
    }
}
