//! The paper's Q-network (Sec. II-A): two fully connected layers of 512 with ReLU, then a
//! linear head with one Q-value per discrete action.

use tch::{Device, Tensor, nn, nn::Module};

/// Hidden width of both fully connected layers (paper: "two FC layers of size 512").
pub const HIDDEN: i64 = 512;

/// Q(s, ·; θ): observation `[B, obs_dim]` → action values `[B, n_actions]`.
#[derive(Debug)]
pub struct QNetwork {
    net: nn::Sequential,
    obs_dim: i64,
    n_actions: i64,
}

impl QNetwork {
    /// Builds the layers under `path` (whose var store holds θ).
    pub fn new(path: &nn::Path, obs_dim: i64, n_actions: i64) -> Self {
        let net = nn::seq()
            .add(nn::linear(
                path / "fc1",
                obs_dim,
                HIDDEN,
                Default::default(),
            ))
            .add_fn(|x| x.relu())
            .add(nn::linear(path / "fc2", HIDDEN, HIDDEN, Default::default()))
            .add_fn(|x| x.relu())
            .add(nn::linear(
                path / "head",
                HIDDEN,
                n_actions,
                Default::default(),
            ));
        Self {
            net,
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
        self.net.forward(observations) // [B, n_actions]
    }
}

/// CUDA when libtorch sees a GPU, else CPU (everything here is tested on CPU).
pub fn default_device() -> Device {
    Device::cuda_if_available()
}

#[cfg(test)]
mod tests {
    use super::*;
    use tch::{Kind, nn::OptimizerConfig};

    #[test]
    fn forward_and_backward_on_cpu_change_the_prediction() {
        tch::manual_seed(7);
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
}
