//! The paper's 25 discrete actions: 5 linear × 5 angular speeds (action = 5·i + j).

use pernav_msgs::geometry_msgs::Twist;
use serde::{Deserialize, Serialize};

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ActionTable {
    /// Forward speeds, m/s.
    pub linear: Vec<f64>,
    /// Yaw rates, rad/s.
    pub angular: Vec<f64>,
}

impl Default for ActionTable {
    fn default() -> Self {
        Self {
            linear: vec![0.0, 0.055, 0.11, 0.165, 0.22],
            angular: vec![-1.5, -0.75, 0.0, 0.75, 1.5],
        }
    }
}

impl ActionTable {
    pub fn len(&self) -> usize {
        self.linear.len() * self.angular.len()
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The command for `action` (panics on an index outside the table: callers own it).
    pub fn twist(&self, action: i64) -> Twist {
        let a = action as usize;
        let (i, j) = (a / self.angular.len(), a % self.angular.len());
        Twist::planar(self.linear[i], self.angular[j])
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
}
