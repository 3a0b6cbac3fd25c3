//! The paper's 25 discrete actions: 5 linear × 5 angular speeds (action = 5·i + j), with
//! or without the standstill command (0, 0).

use pernav_msgs::geometry_msgs::Twist;
use serde::{Deserialize, Serialize};

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ActionTable {
    /// Forward speeds, m/s.
    pub linear: Vec<f64>,
    /// Yaw rates, rad/s.
    pub angular: Vec<f64>,
    /// Keep the command (0, 0) if the lists make it. Standing still repeats the observation
    /// exactly, so a greedy policy that once prefers it stands there until the timeout;
    /// its value trails the best action's by only (1 − γ)·V, which approximation error hides.
    pub stop: bool,
}

impl Default for ActionTable {
    fn default() -> Self {
        Self {
            linear: vec![0.0, 0.055, 0.11, 0.165, 0.22],
            angular: vec![-1.5, -0.75, 0.0, 0.75, 1.5],
            stop: true,
        }
    }
}

impl ActionTable {
    /// The largest |yaw rate| in the table (0 for an empty one).
    pub fn max_angular(&self) -> f64 {
        self.angular.iter().fold(0.0, |m, w| m.max(w.abs()))
    }

    pub fn len(&self) -> usize {
        self.commands().count()
    }

    /// Every (linear, angular) pair in action order (row-major, the standstill left out
    /// unless `stop`): walking the table without looking each action up.
    pub fn commands(&self) -> impl Iterator<Item = (f64, f64)> + '_ {
        self.linear
            .iter()
            .flat_map(|&v| self.angular.iter().map(move |&w| (v, w)))
            .filter(|&(v, w)| self.stop || v != 0.0 || w != 0.0)
    }

    /// Every command in action order as the robot's drive executes it (a turn at full speed
    /// reduced to what its wheels can do): what a prediction of the robot's motion uses.
    pub fn driven<'a>(
        &'a self,
        drive: &'a sim_stub::DriveLimits,
    ) -> impl Iterator<Item = (f64, f64)> + 'a {
        self.commands().map(|(linear, angular)| {
            let v = drive.feasible(sim_stub::Velocity { linear, angular });
            (v.linear, v.angular)
        })
    }

    /// The fastest forward speed in the table, m/s (what "top speed" means in scores).
    pub fn top_speed(&self) -> f64 {
        self.linear.iter().fold(0.0, |a, &v| a.max(v.abs()))
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The command for `action` (panics on an index outside the table: callers own it).
    pub fn twist(&self, action: i64) -> Twist {
        let (v, w) = usize::try_from(action)
            .ok()
            .and_then(|a| self.commands().nth(a))
            .expect("action outside the table");
        Twist::planar(v, w)
    }

    /// # Errors
    /// Empty lists or non-finite speeds, naming the field.
    pub fn validate(&self) -> Result<(), String> {
        for (name, v) in [
            ("actions.linear", &self.linear),
            ("actions.angular", &self.angular),
        ] {
            if v.is_empty() || v.iter().any(|x| !x.is_finite()) {
                return Err(format!(
                    "`{name}` must be a non-empty list of finite speeds"
                ));
            }
        }
        if self.is_empty() {
            return Err("`actions.stop` is false and (0, 0) is the only command".into());
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn twenty_five_actions_in_row_major_order() {
        let t = ActionTable::default();
        assert_eq!(t.len(), 25);
        assert_eq!(t.twist(0), Twist::planar(0.0, -1.5));
        assert_eq!(t.twist(12), Twist::planar(0.11, 0.0));
        assert_eq!(t.twist(24), Twist::planar(0.22, 1.5));
    }

    #[test]
    fn without_the_standstill_the_later_actions_move_up_one() {
        let t = ActionTable {
            stop: false,
            ..ActionTable::default()
        };
        assert_eq!(t.len(), 24);
        assert_eq!(t.twist(1), Twist::planar(0.0, -0.75));
        assert_eq!(t.twist(2), Twist::planar(0.0, 0.75));
        assert_eq!(t.twist(23), Twist::planar(0.22, 1.5));
        assert!((0..24).all(|a| t.twist(a) != Twist::planar(0.0, 0.0)));
        let only_stop = ActionTable {
            linear: vec![0.0],
            angular: vec![0.0],
            stop: false,
        };
        assert!(only_stop.validate().unwrap_err().contains("actions.stop"));
    }
}
