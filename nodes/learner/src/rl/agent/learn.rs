//! Learning θ: the TD target (eq. 3), the loss (eq. 4, IS-weighted by eq. 7), one
//! optimizer step, the target network's update, and the recurrent network's sequences.

use tch::{Device, Kind, Reduction, Tensor, nn, nn::OptimizerConfig};

use super::{Agent, AgentConfig, Algorithm, Loss, Net, Optimizer, TargetUpdate};
use crate::{
    optim::{AdamConfig, FusedAdam, OptimError, RmsProp, RmsPropConfig},
    replay::{Batch, SequenceBatch},
};

/// θ's update rule (see `optim` for why Adam and RMSprop are not tch's wrappers).
pub(super) enum Update {
    Adam(FusedAdam),
    Rmsprop(RmsProp),
    Sgd(nn::Optimizer),
}

impl Update {
    /// False for RMSprop, whose libtorch options fix the rate at construction.
    pub(super) fn new(vars: &nn::VarStore, config: &AgentConfig) -> Result<Self, tch::TchError> {
        Ok(match config.optimizer {
            Optimizer::Adam => {
                Update::Adam(FusedAdam::new(vars, AdamConfig::new(config.learning_rate)))
            }
            Optimizer::Rmsprop => Update::Rmsprop(
                RmsProp::new(vars, RmsPropConfig::new(config.learning_rate))
                    .map_err(|e| tch::TchError::Torch(e.to_string()))?,
            ),
            Optimizer::Sgd => Update::Sgd(nn::Sgd::default().build(vars, config.learning_rate)?),
        })
    }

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

fn not_recurrent(what: &str) -> OptimError {
    OptimError::Torch(format!(
        "{what}: the network is recurrent; it trains on sequences"
    ))
}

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

impl Agent {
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
    use tch::{Device, Tensor};

    use super::*;
    use crate::rl::agent::AgentConfig;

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
