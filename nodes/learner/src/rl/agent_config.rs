//! What an agent is built and trained with: the algorithm, the network's shape and the
//! optimizer's settings. Apart from the agent so that a configuration (and a drive-only
//! build without libtorch) can name them.

use serde::{Deserialize, Serialize};

/// Default hidden width of both fully connected layers (paper: "two FC layers of size 512").
pub const HIDDEN: i64 = 512;
/// Default number of hidden layers (the paper's two).
pub const DEPTH: u32 = 2;
/// The most hidden layers a feed-forward network may have.
pub const MAX_DEPTH: u32 = 4;

/// One named tensor of θ: (name, shape, values in row-major order).
pub type Parameter = (String, Vec<i64>, Vec<f32>);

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
    /// Width of the feed-forward network's hidden layers (the paper's 512; a policy
    /// exported from Stable-Baselines3's default `[64, 64]` has 64).
    pub hidden: i64,
    /// How many hidden layers it has, each `hidden` wide (the paper's 2; 1 to 4). Named
    /// `fc1` … `fc<depth>` in the checkpoint.
    pub depth: u32,
    /// n of n-step returns (1: the paper's one-step target). PER's priorities are then the
    /// n-step TD errors.
    pub n_step: u32,
    /// Learning rate at the end of training, reached linearly (equal to `learning_rate`
    /// or 0: constant). Adam and SGD only.
    pub learning_rate_end: f64,
    /// A recurrent Q-network (`RecurrentQNetwork`, R2D2-style): trained on stored
    /// sequences from their stored start states, acting with a state carried through the
    /// episode.
    pub recurrent: bool,
    /// Width of the recurrent network's layer and GRU state.
    pub recurrent_hidden: i64,
    /// Steps of a sequence that only warm its state up (R2D2's burn-in).
    pub burn_in: u32,
    /// Steps of a sequence the loss is on; sequences start this many steps apart.
    pub unroll: u32,
    /// η of a sequence's priority, η · max |δ| + (1 − η) · mean |δ|.
    pub priority_eta: f64,
    /// Act on ½ [Q(s, a) + Q(M s, M a)], M the task's left-right mirror
    /// ([`crate::rl::Symmetry`], given by whoever knows the observation's layout): a
    /// feed-forward policy's bias toward one side cancels. Not part of the trained
    /// weights, so any feed-forward checkpoint can act either way.
    pub mirror: bool,
    /// Store each transition twice, as it happened and mirrored (M s, M a, r, M s′): the
    /// same symmetry as data augmentation, so the network learns both sides from either.
    pub mirror_replay: bool,
    /// λ_E of DQfD's large-margin loss (Hester et al. 2018) on demonstrations (0: none).
    /// Without it the TD loss treats a teacher's step as any other, and a greedy policy
    /// need not prefer the teacher's action.
    pub margin_loss: f64,
    /// l(a_E, a) of the margin loss for a ≠ a_E: how far the demonstrated action's Q
    /// must stand above every other's.
    pub margin: f64,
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
            hidden: HIDDEN,
            depth: DEPTH,
            n_step: 1,
            learning_rate_end: 0.0,
            recurrent: false,
            recurrent_hidden: 128,
            burn_in: 8,
            unroll: 8,
            priority_eta: 0.9,
            mirror: false,
            mirror_replay: false,
            margin_loss: 0.0,
            margin: 0.8,
        }
    }
}
