//! The agent: DQN (Mnih et al. 2015) or Double DQN (van Hasselt et al. 2016, paper eq. 3)
//! with an online and a target [`QNetwork`], trained on replay batches with the paper's
//! squared TD loss (eq. 4) or Huber, weighted by PER's importance-sampling weights.
//!
//! One concept a file: what θ is and how it is built and copied here, how the agent acts
//! on it in [`act`](self) (`act.rs`), and how it learns in `learn.rs`.

mod act;
mod learn;

use tch::{Device, Kind, Tensor, nn, nn::Module};

pub use super::agent_config::Parameter;
pub use super::agent_config::{AgentConfig, Algorithm, Loss, Optimizer, TargetUpdate};
use crate::{
    QNetwork,
    recurrent::RecurrentQNetwork,
    rl::{policy::Policy, symmetry::Symmetry},
};
use learn::Update;
pub use learn::{TrainStats, sequence_targets, td_target};

/// The Q-network either way: feed-forward on one observation, or recurrent on an
/// observation and the state before it.
#[derive(Debug)]
enum Net {
    Mlp(QNetwork),
    Gru(RecurrentQNetwork),
}

impl Net {
    fn new(path: &nn::Path, obs_dim: i64, n_actions: i64, config: &AgentConfig) -> Self {
        if config.recurrent {
            Net::Gru(RecurrentQNetwork::new(
                path,
                obs_dim,
                n_actions,
                config.recurrent_hidden,
                config.dueling,
            ))
        } else {
            Net::Mlp(QNetwork::with_head(
                path,
                obs_dim,
                n_actions,
                config.dueling,
                config.hidden,
                config.depth,
            ))
        }
    }

    /// Q `[B, A]` of one step; a recurrent network also takes h_{t−1} `[B, H]` (zeros when
    /// `None`) and returns h_t.
    fn step(&self, x: &Tensor, h: Option<&Tensor>) -> (Tensor, Option<Tensor>) {
        match self {
            Net::Mlp(q) => (q.forward(x), None),
            Net::Gru(q) => {
                let zeros;
                let h = match h {
                    Some(h) => h,
                    None => {
                        zeros = Tensor::zeros([x.size()[0], q.hidden()], (Kind::Float, x.device()));
                        &zeros
                    }
                };
                let (values, next) = q.step(x, h);
                (values, Some(next))
            }
        }
    }

    fn forward(&self, x: &Tensor) -> Tensor {
        self.step(x, None).0
    }
}

pub struct Agent {
    pub config: AgentConfig,
    pub device: Device,
    pub online_vars: nn::VarStore,
    pub target_vars: nn::VarStore,
    online: Net,
    target: Net,
    optimizer: Update,
    obs_dim: i64,
    n_actions: i64,
    /// The mirror greedy choices average over (`config.mirror`).
    symmetry: Option<Symmetry>,
    /// Gradient steps taken.
    pub updates: u64,
}

impl Agent {
    /// Builds θ from `seed` (θ⁻ = θ).
    ///
    /// # Errors
    /// libtorch cannot build the optimizer.
    pub fn new(
        config: AgentConfig,
        obs_dim: usize,
        n_actions: usize,
        device: Device,
        seed: u64,
    ) -> Result<Self, tch::TchError> {
        // Before this thread's first libtorch parallel region, so its workers inherit it.
        crate::optim::flush_denormals();
        // Held to the last weight drawn (an eval beside a trainer builds agents at once).
        let _generator = crate::rl::seeded(seed as i64);
        let (obs_dim, n_actions) = (obs_dim as i64, n_actions as i64);
        let online_vars = nn::VarStore::new(device);
        let online = Net::new(&online_vars.root(), obs_dim, n_actions, &config);
        let mut target_vars = nn::VarStore::new(device);
        let target = Net::new(&target_vars.root(), obs_dim, n_actions, &config);
        target_vars.copy(&online_vars)?;
        target_vars.freeze();
        let optimizer = Update::new(&online_vars, &config)?;
        Ok(Self {
            config,
            device,
            online_vars,
            target_vars,
            online,
            target,
            optimizer,
            obs_dim,
            n_actions,
            symmetry: None,
            updates: 0,
        })
    }

    /// The mirror to average Q over when `config.mirror` is set (`None`: act on Q alone).
    ///
    /// # Errors
    /// A symmetry of another width or action count, or one for a recurrent network (its
    /// state would need a mirrored twin).
    pub fn set_symmetry(&mut self, symmetry: Option<Symmetry>) -> Result<(), String> {
        if let Some(m) = &symmetry {
            if m.observation_dim() != self.obs_dim as usize
                || m.n_actions() != self.n_actions as usize
            {
                return Err(format!(
                    "the mirror maps {} features and {} actions; the network takes {} and has {}",
                    m.observation_dim(),
                    m.n_actions(),
                    self.obs_dim,
                    self.n_actions
                ));
            }
            if self.memory_width() > 0 {
                return Err("a recurrent network cannot act on a mirror".into());
            }
        }
        self.symmetry = symmetry;
        Ok(())
    }

    /// Whether greedy choices average over the mirror.
    pub fn mirrored(&self) -> bool {
        self.symmetry.is_some()
    }

    /// Width of the state a recurrent network carries through an episode (0: none).
    pub fn memory_width(&self) -> usize {
        match &self.online {
            Net::Mlp(_) => 0,
            Net::Gru(q) => q.hidden() as usize,
        }
    }

    /// θ by name, in name order: (name, shape, values).
    pub fn parameters(&self) -> Vec<Parameter> {
        let mut named: Vec<_> = self.online_vars.variables().into_iter().collect();
        named.sort_by(|a, b| a.0.cmp(&b.0));
        named
            .into_iter()
            .map(|(name, t)| {
                let values = Vec::<f32>::try_from(
                    &t.detach()
                        .to_device(Device::Cpu)
                        .to_kind(Kind::Float)
                        .view([-1]),
                )
                .unwrap_or_default();
                (name, t.size(), values)
            })
            .collect()
    }

    /// Sets θ and θ⁻ to `parameters` (an actor's copy of the learner's network).
    ///
    /// # Errors
    /// A parameter missing, unknown or of another shape, by name; nothing is changed then.
    pub fn load_parameters(&mut self, parameters: &[Parameter]) -> Result<(), String> {
        let online = self.online_vars.variables();
        if parameters.len() != online.len() {
            return Err(format!(
                "{} parameters, the network has {}",
                parameters.len(),
                online.len()
            ));
        }
        for (name, shape, values) in parameters {
            let Some(t) = online.get(name) else {
                return Err(format!("unknown parameter {name:?}"));
            };
            let elements: i64 = shape.iter().product();
            if t.size() != *shape || usize::try_from(elements).ok() != Some(values.len()) {
                return Err(format!(
                    "parameter {name:?}: shape {shape:?} with {} values, the network's is {:?}",
                    values.len(),
                    t.size()
                ));
            }
            if !values.iter().all(|v| v.is_finite()) {
                return Err(format!("parameter {name:?}: non-finite values"));
            }
        }
        tch::no_grad(|| {
            let target = self.target_vars.variables();
            for (name, shape, values) in parameters {
                let v = Tensor::from_slice(values)
                    .view(shape.as_slice())
                    .to_device(self.device);
                if let Some(mut t) = online.get(name).map(Tensor::shallow_clone) {
                    t.copy_(&v);
                }
                if let Some(mut t) = target.get(name).map(Tensor::shallow_clone) {
                    t.copy_(&v);
                }
            }
        });
        Ok(())
    }
}

impl Policy for Agent {
    fn memory_width(&self) -> usize {
        Agent::memory_width(self)
    }

    fn q_values_batch(&self, observations: &[f32], memory: &mut [f32]) -> Vec<Vec<f32>> {
        Agent::q_values_batch(self, observations, memory)
    }
}
