//! A policy that sees time: the last K observations and the K − 1 actions between them,
//! newest first, as the network input (DQN's frame stacking, Mnih et al. 2015). A moving
//! obstacle's speed, a command's latency or a drifting odometry show only across steps.

use std::collections::VecDeque;

/// An action as the history stacks it: its command over the observation's speed scales.
/// (`drive` stacks the same, so a deployed policy sees what it trained on.)
pub fn scaled_action(
    actions: &crate::env::ActionTable,
    observation: &crate::env::ObservationConfig,
    action: i64,
) -> [f32; 2] {
    let twist = actions.twist(action);
    [
        (twist.linear.x / observation.max_linear) as f32,
        (twist.angular.z / observation.max_angular) as f32,
    ]
}

/// The stack of one episode.
#[derive(Clone, Debug)]
pub struct History {
    frames: VecDeque<Vec<f32>>,
    /// Each action as (v / max_linear, ω / max_angular), newest first.
    actions: VecDeque<[f32; 2]>,
}

impl History {
    /// The stack at an episode's first observation: `first` K times over, no actions yet
    /// (zeros: the robot starts at rest).
    pub fn start(k: usize, first: &[f32]) -> Self {
        let k = k.max(1);
        Self {
            frames: std::iter::repeat_n(first.to_vec(), k).collect(),
            actions: std::iter::repeat_n([0.0; 2], k - 1).collect(),
        }
    }

    /// After `action` (scaled as above) the robot observed `next`.
    pub fn push(&mut self, action: [f32; 2], next: &[f32]) {
        if self.frames.len() > 1 {
            self.actions.pop_back();
            self.actions.push_front(action);
        }
        self.frames.pop_back();
        self.frames.push_front(next.to_vec());
    }

    /// The network input: frames newest first, then the actions newest first.
    pub fn features(&self) -> Vec<f32> {
        self.frames
            .iter()
            .flatten()
            .copied()
            .chain(self.actions.iter().flatten().copied())
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_stack_holds_the_last_k_frames_and_the_actions_between_them() {
        let mut h = History::start(3, &[1.0, 1.0]);
        assert_eq!(
            h.features(),
            [1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 0.0, 0.0, 0.0, 0.0]
        );
        h.push([0.5, -1.0], &[2.0, 2.0]);
        assert_eq!(
            h.features(),
            [2.0, 2.0, 1.0, 1.0, 1.0, 1.0, 0.5, -1.0, 0.0, 0.0]
        );
        h.push([1.0, 0.0], &[3.0, 3.0]);
        h.push([0.25, 0.5], &[4.0, 4.0]);
        assert_eq!(
            h.features(),
            [4.0, 4.0, 3.0, 3.0, 2.0, 2.0, 0.25, 0.5, 1.0, 0.0]
        );
        // K = 1 is the observation alone.
        let mut one = History::start(1, &[7.0]);
        one.push([1.0, 1.0], &[8.0]);
        assert_eq!(one.features(), [8.0]);
    }
}
