//! Reward and termination from observations alone: goal reached (distance below a
//! threshold), collision (minimum range below a threshold), timeout (step limit).

use serde::{Deserialize, Serialize};

use super::Observation;

/// What "progress toward the goal" is measured in.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ProgressMetric {
    /// Straight-line distance (needs nothing but odometry).
    Euclidean,
    /// Shortest-path distance through the world's free space (needs the world file: the
    /// in-process simulator's, or sim_stub's of the same name).
    Geodesic,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RewardConfig {
    /// Reward on reaching the goal.
    pub goal: f64,
    /// Reward (negative) on collision.
    pub collision: f64,
    /// Reward per metre of progress toward the goal.
    pub progress: f64,
    /// How that progress is measured.
    pub progress_metric: ProgressMetric,
    /// Reward added every step (negative: a time penalty).
    pub step: f64,
    /// Goal reached when closer than this, metres.
    pub goal_distance: f64,
    /// Collision when any range is below this, metres (from the lidar at the robot centre).
    pub collision_distance: f64,
    /// Episode step limit (timeout).
    pub max_steps: u32,
    /// Reward (negative) per step at the collision distance, shrinking linearly to 0 at
    /// `proximity_distance`: a dense warning before the sparse crash (0: off, the paper).
    pub proximity: f64,
    /// Minimum range below which the proximity term starts, metres.
    pub proximity_distance: f64,
    /// The route geodesic progress and the waypoint follow keeps this far from obstacles
    /// where it can (robot centre to obstacle, metres; 0: the plain shortest path) …
    pub path_inflation: f64,
    /// … by costing a step at the collision distance this many times its length extra,
    /// falling linearly to nothing at `path_inflation`.
    pub path_inflation_weight: f64,
    /// Reward (negative) per step at a place the robot's odometry trail already covers,
    /// scaled by how densely ([`super::Trail::revisited`]; 0: off). A count-based
    /// exploration term for a policy with no map: a second lap of a dead-end room costs.
    pub revisit: f64,
    /// Reward (negative) per step times (ω / ω_max)², the commanded yaw rate over the
    /// action table's sharpest (0: off). A control-effort cost: two steps at half the
    /// rate cost half of one sharp step and one straight, so a steady arc beats a weave.
    pub turn: f64,
}

impl Default for RewardConfig {
    fn default() -> Self {
        Self {
            goal: 10.0,
            collision: -10.0,
            progress: 20.0,
            progress_metric: ProgressMetric::Euclidean,
            step: -0.02,
            goal_distance: 0.2,
            collision_distance: 0.15,
            max_steps: 400,
            proximity: 0.0,
            proximity_distance: 0.3,
            path_inflation: 0.0,
            path_inflation_weight: 0.0,
            revisit: 0.0,
            turn: 0.0,
        }
    }
}

/// How a step ended the episode, if it did.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Outcome {
    Running,
    Goal,
    Collision,
    Timeout,
}

impl Outcome {
    /// The name recordings and reports use.
    pub fn as_str(self) -> &'static str {
        match self {
            Outcome::Running => "running",
            Outcome::Goal => "goal",
            Outcome::Collision => "collision",
            Outcome::Timeout => "timeout",
        }
    }
    /// Terminal for bootstrapping: goal and collision end the MDP; a timeout does not.
    pub fn is_terminal(self) -> bool {
        matches!(self, Outcome::Goal | Outcome::Collision)
    }
    pub fn is_done(self) -> bool {
        self != Outcome::Running
    }
}

/// Judges each step of an episode.
#[derive(Clone, Debug)]
pub struct StepJudge {
    pub config: RewardConfig,
}

impl StepJudge {
    /// Reward and outcome of the step `before → after`, the `steps`-th of the episode.
    pub fn judge(&self, before: &Observation, after: &Observation, steps: u32) -> (f64, Outcome) {
        let c = &self.config;
        if after.goal_distance < c.goal_distance {
            return (c.goal, Outcome::Goal);
        }
        if after.min_range < c.collision_distance {
            return (c.collision, Outcome::Collision);
        }
        let (from, to) = match c.progress_metric {
            ProgressMetric::Euclidean => (before.goal_distance, after.goal_distance),
            ProgressMetric::Geodesic => (before.progress_distance, after.progress_distance),
        };
        let mut reward = c.progress * (from - to) + c.step;
        if c.proximity != 0.0 && c.proximity_distance > c.collision_distance {
            let depth = (c.proximity_distance - after.min_range)
                / (c.proximity_distance - c.collision_distance);
            reward += c.proximity * depth.clamp(0.0, 1.0);
        }
        let outcome = if steps >= c.max_steps {
            Outcome::Timeout
        } else {
            Outcome::Running
        };
        (reward, outcome)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn obs(goal_distance: f64, min_range: f64) -> Observation {
        Observation {
            features: vec![],
            min_range,
            goal_distance,
            progress_distance: goal_distance,
            goal_heading: 0.0,
        }
    }

    #[test]
    fn goal_collision_timeout_and_progress() {
        let j = StepJudge {
            config: RewardConfig::default(),
        };
        assert_eq!(
            j.judge(&obs(1.0, 1.0), &obs(0.1, 1.0), 3),
            (10.0, Outcome::Goal)
        );
        assert_eq!(
            j.judge(&obs(1.0, 1.0), &obs(0.9, 0.1), 3),
            (-10.0, Outcome::Collision)
        );
        let (r, o) = j.judge(&obs(1.0, 1.0), &obs(0.9, 1.0), 3);
        assert!((r - (20.0 * 0.1 - 0.02)).abs() < 1e-12 && o == Outcome::Running);
        assert_eq!(
            j.judge(&obs(1.0, 1.0), &obs(1.0, 1.0), 400).1,
            Outcome::Timeout
        );
        assert!(!Outcome::Timeout.is_terminal() && Outcome::Collision.is_terminal());
    }

    #[test]
    fn proximity_warns_between_its_distance_and_a_collision() {
        let j = StepJudge {
            config: RewardConfig {
                proximity: -2.0,
                proximity_distance: 0.35,
                step: 0.0,
                ..RewardConfig::default()
            },
        };
        // Collision at 0.15: halfway (0.25 m) costs half of 2.
        let (r, _) = j.judge(&obs(1.0, 1.0), &obs(1.0, 0.25), 1);
        assert!((r + 1.0).abs() < 1e-12, "{r}");
        assert_eq!(j.judge(&obs(1.0, 1.0), &obs(1.0, 0.5), 1).0, 0.0);
    }
}
