//! The agent: DQN (Mnih et al. 2015) or Double DQN (van Hasselt et al. 2016, paper eq. 3)
//! with an online and a target [`QNetwork`], trained on replay batches with the paper's
//! squared TD loss (eq. 4) or Huber, weighted by PER's importance-sampling weights.

use rand::{Rng, RngCore};
use serde::{Deserialize, Serialize};
use tch::{Device, Kind, Reduction, Tensor, nn, nn::Module, nn::OptimizerConfig};

use crate::{
    QNetwork,
    optim::{AdamConfig, FusedAdam, OptimError, RmsProp, RmsPropConfig},
    replay::Batch,
};

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Algorithm {
    /// Target max_a' Q(s', a'; θ⁻).
    Dqn,
    /// Target Q(s', argmax_a' Q(s', a'; θ); θ⁻), eq. 3.
    Ddqn,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Loss {
    /// Squared TD error, the paper's eq. 4.
    Mse,
    /// Huber (smooth L1), as in the DQN papers' error clipping.
    Huber,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Optimizer {
    /// libtorch's fused Adam kernel, its moments saved in checkpoints (exact resume).
    Adam,
    /// libtorch's C++ RMSprop, its running averages saved in checkpoints (exact resume).
    Rmsprop,
    /// Plain SGD: stateless, so a resumed run matches an uninterrupted one exactly.
    Sgd,
}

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

/// How θ⁻ follows θ.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum TargetUpdate {
    /// Hard copy every `target_update_every` gradient steps.
    Hard,
    /// θ⁻ ← τθ + (1 − τ)θ⁻ after every gradient step.
    Polyak,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AgentConfig {
    pub algorithm: Algorithm,
    /// Discount γ.
    pub gamma: f64,
    pub learning_rate: f64,
    pub optimizer: Optimizer,
    pub loss: Loss,
    /// Max global gradient norm (0 = no clipping).
    pub grad_clip_norm: f64,
    pub target_update: TargetUpdate,
    /// Gradient steps between hard copies.
    pub target_update_every: u64,
    /// τ of Polyak averaging.
    pub tau: f64,
    /// The dueling head (Wang et al. 2016) instead of the paper's plain linear head.
    pub dueling: bool,
    /// n of n-step returns (1: the paper's one-step target). PER's priorities are then the
    /// n-step TD errors.
    pub n_step: u32,
    /// Learning rate at the end of training, reached linearly (equal to `learning_rate`
    /// or 0: constant). Adam and SGD only.
    pub learning_rate_end: f64,
}

impl Default for AgentConfig {
    fn default() -> Self {
        Self {
            algorithm: Algorithm::Ddqn,
            gamma: 0.99,
            learning_rate: 5e-4,
            optimizer: Optimizer::Adam,
            loss: Loss::Huber,
            grad_clip_norm: 10.0,
            target_update: TargetUpdate::Hard,
            target_update_every: 500,
            tau: 0.005,
            dueling: false,
            n_step: 1,
            learning_rate_end: 0.0,
        }
    }
}

/// One named tensor of θ: (name, shape, values in row-major order).
pub type Parameter = (String, Vec<i64>, Vec<f32>);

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

/// Index of the largest value (the last of equals; 0 for an empty slice).
fn argmax(q: &[f32]) -> i64 {
    q.iter()
        .enumerate()
        .max_by(|a, b| a.1.total_cmp(b.1))
        .map_or(0, |(i, _)| i as i64)
}

/// Index of the largest value among those `allowed` marks (all of them if it marks none).
fn argmax_within(q: &[f32], allowed: &[bool]) -> i64 {
    q.iter()
        .zip(allowed)
        .enumerate()
        .filter(|(_, (_, ok))| **ok)
        .max_by(|a, b| a.1.0.total_cmp(b.1.0))
        .map_or_else(|| argmax(q), |(i, _)| i as i64)
}

pub struct Agent {
    pub config: AgentConfig,
    pub device: Device,
    pub online_vars: nn::VarStore,
    pub target_vars: nn::VarStore,
    online: QNetwork,
    target: QNetwork,
    optimizer: Update,
    obs_dim: i64,
    n_actions: i64,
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
        // libtorch's generator is process-global: hold it from seeding to the last weight
        // drawn, or an agent built at the same time on another thread (another test, an eval
        // beside a trainer) would interleave its draws and the same seed would give other weights.
        static INIT: std::sync::Mutex<()> = std::sync::Mutex::new(());
        let _guard = INIT.lock().unwrap_or_else(|poisoned| poisoned.into_inner());
        // Before this thread's first libtorch parallel region, so its workers inherit it.
        crate::optim::flush_denormals();
        tch::manual_seed(seed as i64);
        let (obs_dim, n_actions) = (obs_dim as i64, n_actions as i64);
        let online_vars = nn::VarStore::new(device);
        let dueling = config.dueling;
        let online = QNetwork::with_head(&online_vars.root(), obs_dim, n_actions, dueling);
        let mut target_vars = nn::VarStore::new(device);
        let target = QNetwork::with_head(&target_vars.root(), obs_dim, n_actions, dueling);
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
            updates: 0,
        })
    }

    /// Q(s, ·; θ) for one observation.
    pub fn q_values(&self, observation: &[f32]) -> Vec<f32> {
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
        let (observations, actions, weights, target) = self.inputs(batch);
        let q = self
            .online
            .forward(&observations)
            .gather(1, &actions, false)
            .squeeze_dim(1); // [B]
        let td = &target - &q; // [B]
        let elementwise = match self.config.loss {
            Loss::Mse => q.mse_loss(&target, Reduction::None),
            Loss::Huber => q.huber_loss(&target, Reduction::None, 1.0),
        };
        // IS weights (all 1 for uniform replay) correct PER's sampling bias, eq. 7.
        let loss = (elementwise * &weights).mean(Kind::Float);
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
        if batch.is_empty() {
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

    /// Q(s, ·; θ) for a batch of observations `[n · obs_dim]`: `[n][A]`.
    pub fn q_values_batch(&self, observations: &[f32]) -> Vec<Vec<f32>> {
        let n = observations.len() as i64 / self.obs_dim.max(1);
        if n == 0 {
            return vec![];
        }
        tch::no_grad(|| {
            let x = Tensor::from_slice(observations)
                .to_device(self.device)
                .view([n, self.obs_dim]);
            let q = self.online.forward(&x).to_device(Device::Cpu).view([-1]); // [n·A]
            let flat = Vec::<f32>::try_from(&q).unwrap_or_default();
            flat.chunks(self.n_actions as usize)
                .map(<[f32]>::to_vec)
                .collect()
        })
    }

    /// The greedy action of each of a batch of observations (one forward pass).
    pub fn greedy_batch(&self, observations: &[f32]) -> Vec<i64> {
        self.q_values_batch(observations)
            .iter()
            .map(|q| argmax(q))
            .collect()
    }

    /// ε-greedy per row with one forward pass: row i draws its coin (and random action)
    /// from `rng` in row order, so a run is the same for the same seed and batch size.
    pub fn act_batch(&self, observations: &[f32], epsilon: f64, rng: &mut dyn RngCore) -> Vec<i64> {
        self.act_batch_within(observations, epsilon, rng, None)
    }

    /// [`Agent::act_batch`] with row i choosing only among the actions `allowed[i]` marks
    /// (a shield's mask; at least one per row), greedy and random choices alike.
    pub fn act_batch_within(
        &self,
        observations: &[f32],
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
        if explore.iter().all(Option::is_some) {
            return explore.into_iter().flatten().collect();
        }
        let greedy = self.greedy_batch_within(observations, allowed);
        explore
            .into_iter()
            .zip(greedy)
            .map(|(random, best)| random.unwrap_or(best))
            .collect()
    }

    /// The greedy action of each row among those `allowed` marks (all when `None`).
    pub fn greedy_batch_within(
        &self,
        observations: &[f32],
        allowed: Option<&[Vec<bool>]>,
    ) -> Vec<i64> {
        let Some(masks) = allowed else {
            return self.greedy_batch(observations);
        };
        self.q_values_batch(observations)
            .iter()
            .zip(masks)
            .map(|(q, mask)| argmax_within(q, mask))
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_masked_argmax_skips_the_masked_best() {
        assert_eq!(argmax_within(&[1.0, 5.0, 3.0], &[true, false, true]), 2);
        assert_eq!(argmax_within(&[1.0, 5.0, 3.0], &[true, true, true]), 1);
        assert_eq!(argmax_within(&[1.0, 5.0, 3.0], &[false, false, false]), 1);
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
                let chosen = agent.act_batch_within(&rows, epsilon, &mut rng, Some(&masks));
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
            agent.act_batch_within(&rows, 0.3, &mut b, None)
        );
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
