//! The `apex.*` section: the Ape-X topics, batch sizes and the actors' exploration.

use serde::{Deserialize, Serialize};

/// Names and rates of the Ape-X topics (`apex.*` parameters).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ApexConfig {
    pub transitions_topic: String,
    pub weights_topic: String,
    /// Transitions per TransitionBatch an actor sends.
    pub batch: u32,
    /// Gradient steps between two Weights publications.
    pub weights_every: u64,
    /// Actors pause while the learner owes more gradient steps than this for the data it
    /// has (0: never): on a shared machine they would otherwise take its CPU and fill the
    /// buffer with data of old policies. At least twice `weights_every`.
    pub max_backlog: u64,
    /// Actors in the run (for ε_i = base^(1 + alpha · i / (N − 1))).
    pub actors: u32,
    pub epsilon_base: f64,
    pub epsilon_alpha: f64,
}

impl Default for ApexConfig {
    fn default() -> Self {
        Self {
            transitions_topic: "pernav/transitions".into(),
            weights_topic: "pernav/weights".into(),
            batch: 64,
            weights_every: 100,
            max_backlog: 400,
            actors: 1,
            // The Ape-X paper's values.
            epsilon_base: 0.4,
            epsilon_alpha: 7.0,
        }
    }
}

impl ApexConfig {
    /// Actor `index`'s fixed exploration rate, ε_i = base^(1 + α i / (N − 1)) (one actor:
    /// base).
    pub fn epsilon(&self, index: u32) -> f64 {
        let n = self.actors.max(1);
        let spread = if n > 1 {
            f64::from(index) / f64::from(n - 1)
        } else {
            0.0
        };
        self.epsilon_base.powf(1.0 + self.epsilon_alpha * spread)
    }
}
