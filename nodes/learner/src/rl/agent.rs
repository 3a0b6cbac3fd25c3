//! The agent: DQN (Mnih et al. 2015) or Double DQN (van Hasselt et al. 2016, paper eq. 3)
//! with an online and a target [`QNetwork`], trained on replay batches with the paper's
//! squared TD loss (eq. 4) or Huber, weighted by PER's importance-sampling weights.

use rand::{Rng, RngCore};
use tch::{Device, Kind, Reduction, Tensor, nn, nn::Module, nn::OptimizerConfig};

pub use super::agent_config::{AgentConfig, Algorithm, Loss, Optimizer, TargetUpdate};
use crate::{
    QNetwork,
    optim::{AdamConfig, FusedAdam, OptimError, RmsProp, RmsPropConfig},
    recurrent::RecurrentQNetwork,
    replay::{Batch, SequenceBatch},
    rl::{
        policy::{Policy, argmax},
        symmetry::Symmetry,
    },
};

/// θ's update rule (see `optim` for why Adam and RMSprop are not tch's wrappers).
enum Update {
    Adam(FusedAdam),
    Rmsprop(RmsProp),
    Sgd(nn::Optimizer),
}

impl Update {
    /// False for RMSprop, whose libtorch options fix the rate at construction.
    fn set_lr(&mut self, lr: f64) -> bool {
        match self {
            Update::Adam(adam) => adam.set_lr(lr),
            Update::Rmsprop(_) => return false,
            Update::Sgd(sgd) => sgd.set_lr(lr),
        }
        true
    }

    fn zero_grad(&mut self) -> Result<(), OptimError> {
        match self {
            Update::Adam(adam) => adam.zero_grad(),
            Update::Rmsprop(rmsprop) => rmsprop.zero_grad(),
            Update::Sgd(sgd) => {
                sgd.zero_grad();
                Ok(())
            }
        }
    }

    /// One step on the last backward's gradients, their global norm clipped to `clip`
    /// (0 = none).
    fn step(&mut self, clip: f64) -> Result<(), OptimError> {
        match self {
            Update::Adam(adam) => adam.step(clip).map(drop),
            Update::Rmsprop(rmsprop) => rmsprop.step(clip).map(drop),
            Update::Sgd(sgd) => {
                if clip > 0.0 {
                    sgd.clip_grad_norm(clip);
                }
                sgd.step();
                Ok(())
            }
        }
    }
}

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

fn not_recurrent(what: &str) -> OptimError {
    OptimError::Torch(format!(
        "{what}: the network is recurrent; it trains on sequences"
    ))
}

pub use super::agent_config::Parameter;

/// What one gradient step reports.
#[derive(Clone, Debug, PartialEq)]
pub struct TrainStats {
    pub loss: f64,
    pub mean_q: f64,
    /// δ_i per batch row (eq. 5 with the algorithm's target), for priorities.
    pub td_errors: Vec<f32>,
}

/// y = r + γᵏ (1 − terminal) · Q_target(s', a*), with a* chosen by the target net (DQN) or
/// the online net (DDQN, eq. 3); k = 1, or the steps an n-step reward spans (`discounts`
/// holds γᵏ per row). All inputs `[B]` or `[B, A]`; returns `[B]`.
pub fn td_target(
    algorithm: Algorithm,
    discounts: &Tensor,
    rewards: &Tensor,
    terminals: &Tensor,
    next_q_online: &Tensor,
    next_q_target: &Tensor,
) -> Tensor {
    let next_value = match algorithm {
        Algorithm::Dqn => next_q_target.max_dim(1, false).0, // [B]
        // The one line where DDQN differs: the online net selects a', the target net evaluates it.
        Algorithm::Ddqn => next_q_target
            .gather(1, &next_q_online.argmax(1, true), false)
            .squeeze_dim(1), // [B]
    };
    // CRUCIAL: no bootstrap past a real end (goal, collision); a timeout still bootstraps.
    rewards + discounts * (1.0 - terminals) * next_value
}

/// The n-step targets of a batch of sequences and the mask of the steps they train:
/// `values` `[B, T+1]` holds Q_target(o_k, a*) at every position. For row i, steps
/// burn_in..burn_in + trained (within its length) get
/// y_k = Σ_{j<n'} γʲ r_{k+j} + γ^{n'} · value(o_{k+n'}), n' = min(n, len − k), with no
/// bootstrap when the sequence ends the episode for real and k + n' is its end.
pub fn sequence_targets(
    batch: &SequenceBatch,
    values: &[f32],
    gamma: f64,
    n_step: u32,
) -> (Vec<f32>, Vec<f32>) {
    let (steps, n) = (batch.steps, n_step.max(1) as usize);
    let mut targets = vec![0.0f32; batch.len() * steps];
    let mut mask = vec![0.0f32; batch.len() * steps];
    for i in 0..batch.len() {
        let len = batch.lengths[i];
        let first = batch.burn_in[i] as usize;
        let rewards = &batch.rewards[i * steps..i * steps + len];
        for k in first..(first + batch.trained[i]).min(len) {
            let reach = n.min(len - k);
            let ret = rewards[k..k + reach]
                .iter()
                .rev()
                .fold(0.0, |acc, r| f64::from(*r) + gamma * acc);
            // CRUCIAL: no bootstrap past a real end; a cut or a timeout bootstraps.
            let end = batch.terminals[i] && k + reach == len;
            let boot = if end {
                0.0
            } else {
                gamma.powi(reach as i32) * f64::from(values[i * (steps + 1) + k + reach])
            };
            targets[i * steps + k] = (ret + boot) as f32;
            mask[i * steps + k] = 1.0;
        }
    }
    (targets, mask)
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
        let optimizer = match config.optimizer {
            Optimizer::Adam => Update::Adam(FusedAdam::new(
                &online_vars,
                AdamConfig::new(config.learning_rate),
            )),
            Optimizer::Rmsprop => Update::Rmsprop(
                RmsProp::new(&online_vars, RmsPropConfig::new(config.learning_rate))
                    .map_err(|e| tch::TchError::Torch(e.to_string()))?,
            ),
            Optimizer::Sgd => {
                Update::Sgd(nn::Sgd::default().build(&online_vars, config.learning_rate)?)
            }
        };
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

    /// One gradient step on `batch` (the narrow `train()`: everything else is the loop's).
    ///
    /// # Errors
    /// libtorch refuses the optimizer step (never seen).
    pub fn train(&mut self, batch: &Batch) -> Result<TrainStats, OptimError> {
        if self.memory_width() > 0 {
            return Err(not_recurrent("a batch of transitions"));
        }
        let (observations, actions, weights, target) = self.inputs(batch);
        let all = self.online.forward(&observations); // [B, A]
        let q = all.gather(1, &actions, false).squeeze_dim(1); // [B]
        let td = &target - &q; // [B]
        let elementwise = match self.config.loss {
            Loss::Mse => q.mse_loss(&target, Reduction::None),
            Loss::Huber => q.huber_loss(&target, Reduction::None, 1.0),
        };
        // IS weights (all 1 for uniform replay) correct PER's sampling bias, eq. 7.
        let mut loss = (elementwise * &weights).mean(Kind::Float);
        if self.config.margin_loss > 0.0 && batch.demonstrations.len() == batch.len() {
            loss += self.margin_loss(batch, &all, &actions, &q);
        }
        self.optimizer.zero_grad()?;
        loss.backward();
        self.optimizer.step(self.config.grad_clip_norm)?;
        self.updates += 1;
        self.follow_target();

        let td_errors =
            Vec::<f32>::try_from(&td.detach().to_device(Device::Cpu)).unwrap_or_default();
        Ok(TrainStats {
            loss: loss.double_value(&[]),
            mean_q: q.mean(Kind::Float).double_value(&[]),
            td_errors,
        })
    }

    /// DQfD's large-margin term on the batch's demonstrations (Hester et al. 2018, eq. 2):
    ///   J_E = max_a [Q(s, a) + l(a_E, a)] − Q(s, a_E),   l = margin for a ≠ a_E, else 0,
    /// zero once the teacher's action a_E leads every other by the margin; λ_E · mean.
    fn margin_loss(&self, batch: &Batch, all: &Tensor, actions: &Tensor, q: &Tensor) -> Tensor {
        let b = batch.len() as i64;
        let demonstrations = Tensor::from_slice(&batch.demonstrations)
            .to_device(self.device)
            .view([b]); // [B], 1 where a teacher acted
        let margins = all
            .full_like(self.config.margin)
            .scatter_value(1, actions, 0.0); // [B, A]
        let (best, _) = (all + margins).max_dim(1, false); // [B]
        ((best - q) * demonstrations).mean(Kind::Float) * self.config.margin_loss
    }

    /// A batch as tensors: s `[B, D]`, a `[B, 1]`, IS weights `[B]`, and the TD target y
    /// `[B]` (no gradient).
    fn inputs(&self, batch: &Batch) -> (Tensor, Tensor, Tensor, Tensor) {
        let b = batch.len() as i64;
        let to =
            |v: &[f32], shape: &[i64]| Tensor::from_slice(v).to_device(self.device).view(shape);
        let observations = to(&batch.observations, &[b, self.obs_dim]); // [B, D]
        let next_observations = to(&batch.next_observations, &[b, self.obs_dim]); // [B, D]
        let actions = Tensor::from_slice(&batch.actions)
            .to_device(self.device)
            .view([b, 1]); // [B, 1]
        let rewards = to(&batch.rewards, &[b]); // [B]
        let terminals = to(&batch.terminals, &[b]); // [B]
        let weights = to(&batch.weights, &[b]); // [B]
        let gamma = self.config.gamma;
        let discounts: Vec<f32> = batch
            .steps
            .iter()
            .map(|&k| gamma.powf(f64::from(k)) as f32)
            .collect();
        let discounts = to(&discounts, &[b]); // [B], γᵏ

        let target = tch::no_grad(|| {
            let next_q_target = self.target.forward(&next_observations); // [B, A]
            let next_q_online = match self.config.algorithm {
                Algorithm::Ddqn => self.online.forward(&next_observations), // [B, A]
                Algorithm::Dqn => next_q_target.shallow_clone(),
            };
            td_target(
                self.config.algorithm,
                &discounts,
                &rewards,
                &terminals,
                &next_q_online,
                &next_q_target,
            )
        }); // [B]
        (observations, actions, weights, target)
    }

    /// δ per row of `batch` under the current θ and θ⁻, without training: an Ape-X
    /// actor's initial priorities, computed where the data is.
    pub fn td_errors(&self, batch: &Batch) -> Vec<f32> {
        if batch.is_empty() || self.memory_width() > 0 {
            return vec![];
        }
        tch::no_grad(|| {
            let (observations, actions, _, target) = self.inputs(batch);
            let q = self
                .online
                .forward(&observations)
                .gather(1, &actions, false)
                .squeeze_dim(1);
            Vec::<f32>::try_from(&(target - q).to_device(Device::Cpu)).unwrap_or_default()
        })
    }

    /// One gradient step on stored sequences (R2D2). Both networks unroll each sequence
    /// from its stored start state; the loss is on the `trained` steps after the burn-in,
    /// each against its n-step target inside the sequence,
    /// y_k = Σ_{j<n'} γʲ r_{k+j} + γ^{n'} (1 − terminal) · Q_target(o_{k+n'}, a*),
    /// n' = min(n, len − k), a* as in [`td_target`]. `td_errors` holds each sequence's
    /// priority, η · max_k |δ_k| + (1 − η) · mean_k |δ_k|.
    ///
    /// # Errors
    /// The network is not recurrent, or libtorch refuses the optimizer step.
    pub fn train_sequences(&mut self, batch: &SequenceBatch) -> Result<TrainStats, OptimError> {
        let (Net::Gru(online), Net::Gru(target)) = (&self.online, &self.target) else {
            return Err(OptimError::Torch(
                "a batch of sequences: the network is not recurrent".into(),
            ));
        };
        let (b, t, d) = (batch.len() as i64, batch.steps as i64, self.obs_dim);
        let width = online.hidden();
        let to =
            |v: &[f32], shape: &[i64]| Tensor::from_slice(v).to_device(self.device).view(shape);
        let observations = to(&batch.observations, &[b, t + 1, d]); // [B, T+1, D]
        let h0 = to(&batch.start_states, &[b, width]); // [B, H]
        let q = online.unroll(&observations, &h0, &batch.burn_in); // [B, T+1, A]
        // a* and its value at every position: the online net picks (DDQN), the target net
        // values; both from the same stored state.
        let next_value = tch::no_grad(|| {
            let next_target = target.unroll_values(&observations, &h0);
            match self.config.algorithm {
                Algorithm::Dqn => next_target.max_dim(2, false).0,
                Algorithm::Ddqn => next_target
                    .gather(2, &q.detach().argmax(2, true), false)
                    .squeeze_dim(2),
            }
        }); // [B, T+1]
        let values =
            Vec::<f32>::try_from(&next_value.to_device(Device::Cpu).view([-1])).unwrap_or_default();
        let (targets, mask) =
            sequence_targets(batch, &values, self.config.gamma, self.config.n_step);
        let steps = batch.steps;
        let y = to(&targets, &[b, t]);
        let m = to(&mask, &[b, t]);
        let actions = Tensor::from_slice(&batch.actions)
            .to_device(self.device)
            .view([b, t, 1]);
        let taken = q.narrow(1, 0, t).gather(2, &actions, false).squeeze_dim(2); // [B, T]
        let elementwise = match self.config.loss {
            Loss::Mse => taken.mse_loss(&y, Reduction::None),
            Loss::Huber => taken.huber_loss(&y, Reduction::None, 1.0),
        };
        let w = to(&batch.weights, &[b, 1]);
        let count = m.sum(Kind::Float).clamp_min(1.0);
        let loss = (elementwise * &m * w).sum(Kind::Float) / &count;
        self.optimizer.zero_grad()?;
        loss.backward();
        self.optimizer.step(self.config.grad_clip_norm)?;
        self.updates += 1;
        self.follow_target();

        let delta = ((&y - taken.detach()).abs() * &m).to_device(Device::Cpu);
        let delta = Vec::<f32>::try_from(&delta.view([-1])).unwrap_or_default();
        let eta = self.config.priority_eta as f32;
        let priorities = (0..batch.len())
            .map(|i| {
                let row = &delta[i * steps..(i + 1) * steps];
                let k = mask[i * steps..(i + 1) * steps]
                    .iter()
                    .sum::<f32>()
                    .max(1.0);
                let max = row.iter().copied().fold(0.0, f32::max);
                eta * max + (1.0 - eta) * row.iter().sum::<f32>() / k
            })
            .collect();
        let mean_q = (taken.detach() * &m).sum(Kind::Float) / count;
        Ok(TrainStats {
            loss: loss.double_value(&[]),
            mean_q: mean_q.double_value(&[]),
            td_errors: priorities,
        })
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

    /// The optimizer's state for a checkpoint (empty for plain SGD, which has none).
    ///
    /// # Errors
    /// libtorch refuses to hand it over (never seen).
    pub fn optimizer_state(&self) -> Result<Vec<(String, Tensor)>, OptimError> {
        match &self.optimizer {
            Update::Adam(adam) => Ok(adam.state()),
            Update::Rmsprop(rmsprop) => rmsprop.state(),
            Update::Sgd(_) => Ok(Vec::new()),
        }
    }

    /// Whether [`Agent::optimizer_state`] has anything to save.
    pub fn optimizer_has_state(&self) -> bool {
        !matches!(self.optimizer, Update::Sgd(_))
    }

    /// Restores [`Agent::optimizer_state`].
    ///
    /// # Errors
    /// A tensor missing or of the wrong shape, by name.
    pub fn load_optimizer_state(&mut self, named: &[(String, Tensor)]) -> Result<(), OptimError> {
        match &mut self.optimizer {
            Update::Adam(adam) => adam.load_state(named),
            Update::Rmsprop(rmsprop) => rmsprop.load_state(named),
            Update::Sgd(_) => Ok(()),
        }
    }

    /// The learning rate for training `progress` in [0, 1]: linear from `learning_rate` to
    /// `learning_rate_end` (when that is set).
    pub fn set_progress(&mut self, progress: f64) {
        let c = &self.config;
        if c.learning_rate_end > 0.0 && c.learning_rate_end != c.learning_rate {
            let lr = c.learning_rate
                + (c.learning_rate_end - c.learning_rate) * progress.clamp(0.0, 1.0);
            self.optimizer.set_lr(lr);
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

    fn follow_target(&mut self) {
        let (every, tau) = (self.config.target_update_every, self.config.tau);
        match self.config.target_update {
            TargetUpdate::Hard => {
                if every > 0 && self.updates.is_multiple_of(every) {
                    let _ = self.target_vars.copy(&self.online_vars);
                }
            }
            TargetUpdate::Polyak => tch::no_grad(|| {
                let online = self.online_vars.variables();
                for (name, mut t) in self.target_vars.variables() {
                    if let Some(o) = online.get(&name) {
                        t.copy_(&(o * tau + &t * (1.0 - tau)));
                    }
                }
            }),
        }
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

#[cfg(test)]
mod tests {
    use super::*;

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
    fn dqn_and_ddqn_targets_match_hand_computation() {
        // Two transitions, three actions.
        let rewards = Tensor::from_slice(&[1.0f32, -1.0]);
        let terminals = Tensor::from_slice(&[0.0f32, 1.0]);
        let next_q_online = Tensor::from_slice(&[1.0f32, 3.0, 2.0, 0.0, 0.0, 9.0]).view([2, 3]);
        let next_q_target = Tensor::from_slice(&[5.0f32, 4.0, 6.0, 7.0, 7.0, 7.0]).view([2, 3]);
        let gamma = Tensor::from_slice(&[0.9f32, 0.9]);
        // DQN: 1 + 0.9 · max(5, 4, 6) = 6.4; terminal row: −1.
        let dqn = td_target(
            Algorithm::Dqn,
            &gamma,
            &rewards,
            &terminals,
            &next_q_online,
            &next_q_target,
        );
        // DDQN: online argmax is action 1, target value 4 → 1 + 0.9 · 4 = 4.6; terminal row: −1.
        let ddqn = td_target(
            Algorithm::Ddqn,
            &gamma,
            &rewards,
            &terminals,
            &next_q_online,
            &next_q_target,
        );
        let dqn = Vec::<f32>::try_from(&dqn).unwrap();
        let ddqn = Vec::<f32>::try_from(&ddqn).unwrap();
        assert!(
            (dqn[0] - 6.4).abs() < 1e-6 && (dqn[1] + 1.0).abs() < 1e-6,
            "{dqn:?}"
        );
        assert!(
            (ddqn[0] - 4.6).abs() < 1e-6 && (ddqn[1] + 1.0).abs() < 1e-6,
            "{ddqn:?}"
        );
    }

    #[test]
    fn a_train_step_reduces_the_td_error_on_its_batch() {
        let mut agent = Agent::new(
            AgentConfig {
                loss: Loss::Mse,
                ..Default::default()
            },
            4,
            3,
            Device::Cpu,
            0,
        )
        .unwrap();
        let batch = Batch {
            indices: vec![0, 1],
            observations: vec![0.1, 0.2, 0.3, 0.4, -0.1, 0.0, 0.5, 0.2],
            actions: vec![2, 0],
            rewards: vec![1.0, -1.0],
            next_observations: vec![0.0; 8],
            terminals: vec![1.0, 1.0],
            steps: vec![1.0, 1.0],
            weights: vec![1.0, 1.0],
            ..Batch::default()
        };
        let first = agent.train(&batch).unwrap();
        for _ in 0..50 {
            agent.train(&batch).unwrap();
        }
        let last = agent.train(&batch).unwrap();
        assert!(
            last.loss < 0.1 * first.loss,
            "{} -> {}",
            first.loss,
            last.loss
        );
        assert_eq!(last.td_errors.len(), 2);
    }

    fn two_rows() -> Batch {
        Batch {
            indices: vec![0, 1],
            observations: vec![0.1, 0.2, 0.3, 0.4, -0.1, 0.0, 0.5, 0.2],
            actions: vec![2, 0],
            rewards: vec![1.0, -1.0],
            next_observations: vec![0.3, 0.1, 0.0, 0.2, 0.0, 0.0, 0.1, 0.0],
            terminals: vec![0.0, 1.0],
            steps: vec![3.0, 1.0],
            weights: vec![1.0, 1.0],
            ..Batch::default()
        }
    }

    #[test]
    fn an_actors_td_errors_are_the_ones_a_train_step_would_report() {
        let batch = two_rows();
        let agent = Agent::new(AgentConfig::default(), 4, 3, Device::Cpu, 5).unwrap();
        let mut same = Agent::new(AgentConfig::default(), 4, 3, Device::Cpu, 5).unwrap();
        let actor = agent.td_errors(&batch);
        let learner = same.train(&batch).unwrap().td_errors;
        assert_eq!(actor.len(), 2);
        for (a, l) in actor.iter().zip(&learner) {
            assert!((a - l).abs() < 1e-6, "{actor:?} vs {learner:?}");
        }
        assert_ne!(actor[0], 0.0);
    }

    #[test]
    fn the_margin_loss_puts_the_teachers_action_a_margin_above_every_other() {
        // Row 0 demonstrates action 1; its TD target (r = 0, terminal) alone gives no
        // reason to prefer it over 0 or 2, whose Q the TD loss never touches.
        let mut batch = two_rows();
        batch.actions = vec![1, 0];
        batch.rewards = vec![0.0, -1.0];
        batch.terminals = vec![1.0, 1.0];
        batch.demonstrations = vec![1.0, 0.0];
        let margin = AgentConfig {
            margin_loss: 1.0,
            ..AgentConfig::default()
        };
        let mut taught = Agent::new(margin.clone(), 4, 3, Device::Cpu, 5).unwrap();
        let mut plain = Agent::new(AgentConfig::default(), 4, 3, Device::Cpu, 5).unwrap();
        for _ in 0..300 {
            taught.train(&batch).unwrap();
            plain.train(&batch).unwrap();
        }
        let gap = |q: Vec<f32>| q[1] - q[0].max(q[2]);
        let (with, without) = (
            gap(taught.q_values(&batch.observations[..4])),
            gap(plain.q_values(&batch.observations[..4])),
        );
        assert!(with >= 0.7, "the demonstrated action leads by {with}");
        assert!(
            with > without + 0.3,
            "{with} with the margin, {without} without"
        );
        // A batch without demonstrations trains exactly as without the term.
        batch.demonstrations = vec![0.0, 0.0];
        let mut a = Agent::new(margin, 4, 3, Device::Cpu, 6).unwrap();
        let mut b = Agent::new(AgentConfig::default(), 4, 3, Device::Cpu, 6).unwrap();
        for _ in 0..3 {
            assert_eq!(a.train(&batch).unwrap(), b.train(&batch).unwrap());
        }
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

    #[test]
    fn sequence_targets_sum_n_rewards_inside_the_sequence_and_stop_at_a_real_end() {
        // Two rows, T = 3, n = 2, γ = 0.5. Row 0: length 3, burn-in 1, 2 trained steps,
        // cut from a longer episode. Row 1: length 2, no burn-in, ends in a collision.
        let batch = SequenceBatch {
            indices: vec![0, 1],
            steps: 3,
            rewards: vec![1.0, 2.0, 4.0, 8.0, 16.0, 0.0],
            lengths: vec![3, 2],
            burn_in: vec![1, 0],
            trained: vec![2, 2],
            terminals: vec![false, true],
            ..Default::default()
        };
        // Values at positions 0..=3 of each row.
        let values = [10.0, 20.0, 30.0, 40.0, 50.0, 60.0, 70.0, 80.0];
        let (y, mask) = sequence_targets(&batch, &values, 0.5, 2);
        assert_eq!(mask, [0.0, 1.0, 1.0, 1.0, 1.0, 0.0]);
        // Row 0, k = 1: 2 + 0.5·4 + 0.25·V(o_3) = 4 + 10; k = 2: one step left, 4 + 0.5·40.
        assert_eq!(y[1], 14.0);
        assert_eq!(y[2], 24.0);
        // Row 1, k = 0: 8 + 0.5·16, then the end: no bootstrap; k = 1: 16, no bootstrap.
        assert_eq!(y[3], 16.0);
        assert_eq!(y[4], 16.0);
    }

    #[test]
    fn a_sequence_step_reduces_the_loss_and_gives_one_priority_a_sequence() {
        let config = AgentConfig {
            recurrent: true,
            recurrent_hidden: 16,
            loss: Loss::Mse,
            ..Default::default()
        };
        let mut agent = Agent::new(config, 2, 3, Device::Cpu, 4).unwrap();
        assert_eq!(agent.memory_width(), 16);
        assert!(agent.train(&two_rows()).is_err(), "transitions are refused");
        let batch = SequenceBatch {
            indices: vec![0, 1],
            steps: 3,
            observations: (0..16).map(|k| (k as f32 * 0.3).sin()).collect(),
            actions: vec![0, 1, 2, 2, 1, 0],
            rewards: vec![1.0, 0.0, -1.0, 0.5, 0.5, 0.0],
            lengths: vec![3, 2],
            burn_in: vec![1, 0],
            trained: vec![2, 2],
            terminals: vec![false, true],
            start_states: vec![0.1; 32],
            weights: vec![1.0, 0.5],
        };
        let first = agent.train_sequences(&batch).unwrap();
        assert_eq!(first.td_errors.len(), 2);
        assert!(first.td_errors.iter().all(|p| p.is_finite() && *p > 0.0));
        for _ in 0..60 {
            agent.train_sequences(&batch).unwrap();
        }
        let last = agent.train_sequences(&batch).unwrap();
        assert!(
            last.loss < 0.5 * first.loss,
            "{} -> {}",
            first.loss,
            last.loss
        );
        // Acting carries the state: the same observation twice gives other values.
        let mut memory = vec![0.0; 16];
        let a = agent.q_values_batch(&[0.2, 0.1], &mut memory);
        assert!(memory.iter().any(|h| *h != 0.0));
        let b = agent.q_values_batch(&[0.2, 0.1], &mut memory);
        assert_ne!(a, b);
    }

    #[test]
    fn parameters_carry_the_network_to_another_agent_and_bad_ones_change_nothing() {
        let learner = Agent::new(AgentConfig::default(), 4, 3, Device::Cpu, 1).unwrap();
        let mut actor = Agent::new(AgentConfig::default(), 4, 3, Device::Cpu, 2).unwrap();
        let s = [0.1f32, -0.2, 0.3, 0.0];
        assert_ne!(learner.q_values(&s), actor.q_values(&s));
        let mut params = learner.parameters();
        let names: Vec<_> = params.iter().map(|p| p.0.clone()).collect();
        let mut sorted = names.clone();
        sorted.sort();
        assert_eq!(names, sorted, "name order");
        let before = actor.q_values(&s);
        params[0].2.pop();
        let err = actor.load_parameters(&params).unwrap_err();
        assert!(err.contains(&params[0].0), "{err}");
        assert_eq!(actor.q_values(&s), before, "a refused load changes nothing");
        let params = learner.parameters();
        actor.load_parameters(&params).unwrap();
        assert_eq!(learner.q_values(&s), actor.q_values(&s));
        // θ⁻ too: the actor's priorities use both.
        assert_eq!(learner.td_errors(&two_rows()), actor.td_errors(&two_rows()));
    }
}
