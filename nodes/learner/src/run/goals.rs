//! What `drive` drives to and whom it tells: the goal's owner (`--goal`, `/goal_pose`, or a
//! goal of one of the two Nav2 actions), how an action goal ends with Nav2's error codes,
//! and its feedback.

use std::time::Duration;

use pernav_msgs::{
    geometry_msgs::PoseStamped,
    nav_msgs::Odometry,
    nav2_msgs::{
        FollowPath, FollowPathFeedback, FollowPathResult, NavigateToPose, NavigateToPoseFeedback,
        NavigateToPoseResult,
    },
};
use pernav_node::middleware::{GoalId, GoalStatusEnum};

use crate::run::actions::Goals;

/// How often the action servers and `speed_limit` are looked at.
pub const ACTIONS_EVERY: Duration = Duration::from_millis(20);
/// How often an action goal's feedback goes out (Nav2's navigators: about 5 Hz).
pub const FEEDBACK_EVERY: Duration = Duration::from_millis(200);
/// How long an action goal may be held (no route, a frame TF does not reach) before it
/// ends aborted with the reason: TF and a map or plan may come late, not forever.
pub const HOLD_LIMIT: Duration = Duration::from_secs(5);
/// The `controller_id` a `follow_path` goal may name (Nav2's default controller plugin's
/// name); an empty one is the only controller, as in controller_server.
pub const CONTROLLER_ID: &str = "FollowPath";

/// Who gave the goal being driven to.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Owner {
    None,
    /// `--goal`.
    Fixed,
    /// `/goal_pose`.
    Topic,
    Navigate(GoalId),
    Follow(GoalId),
}

impl Owner {
    pub fn is_action(self) -> bool {
        matches!(self, Owner::Navigate(_) | Owner::Follow(_))
    }

    pub fn action(self) -> &'static str {
        match self {
            Owner::Follow(_) => "follow_path",
            _ => "navigate_to_pose",
        }
    }
}

/// Why an action goal was aborted, for Nav2's error codes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Failure {
    /// A newer goal took its place (Nav2 aborts the old goal with no error code).
    Preempted,
    Tf,
    Path,
    Controller,
    Other,
}

/// The two action servers of one configured stretch.
pub struct Servers<'a> {
    pub navigate: &'a mut Goals<NavigateToPose>,
    pub follow: &'a mut Goals<FollowPath>,
}

impl Servers<'_> {
    /// Ends the goal `owner` names, if it is an action's.
    pub fn end(
        &mut self,
        owner: Owner,
        status: GoalStatusEnum,
        failure: Option<Failure>,
        why: &str,
    ) {
        match owner {
            Owner::Navigate(id) => {
                let error_code = match failure {
                    None | Some(Failure::Preempted) => NavigateToPoseResult::NONE,
                    Some(Failure::Tf) => NavigateToPoseResult::TF_ERROR,
                    Some(_) => NavigateToPoseResult::UNKNOWN,
                };
                let result = NavigateToPoseResult {
                    error_code,
                    error_msg: why.into(),
                };
                self.navigate.end(id, status, result);
            }
            Owner::Follow(id) => {
                let error_code = match failure {
                    None | Some(Failure::Preempted) => FollowPathResult::NONE,
                    Some(Failure::Tf) => FollowPathResult::TF_ERROR,
                    Some(Failure::Path) => FollowPathResult::INVALID_PATH,
                    Some(Failure::Controller) => FollowPathResult::INVALID_CONTROLLER,
                    Some(Failure::Other) => FollowPathResult::UNKNOWN,
                };
                let result = FollowPathResult {
                    error_code,
                    error_msg: why.into(),
                    ..Default::default()
                };
                self.follow.end(id, status, result);
            }
            Owner::None | Owner::Fixed | Owner::Topic => {}
        }
    }

    /// The goal's feedback: where the robot is (in odom), how far it has to go (along the
    /// route when there is one) and, at the speed it goes, how long.
    pub fn feedback(
        &self,
        owner: Owner,
        odom: &Odometry,
        distance: f64,
        speed: f64,
        elapsed: Duration,
    ) {
        let duration = |d: Duration| pernav_msgs::builtin_interfaces::Duration {
            sec: i32::try_from(d.as_secs()).unwrap_or(i32::MAX),
            nanosec: d.subsec_nanos(),
        };
        match owner {
            Owner::Navigate(id) => {
                let remaining = if speed > 0.01 {
                    Duration::try_from_secs_f64(distance / speed).unwrap_or_default()
                } else {
                    Duration::ZERO
                };
                self.navigate.feedback(
                    id,
                    NavigateToPoseFeedback {
                        current_pose: PoseStamped {
                            header: odom.header.clone(),
                            pose: odom.pose.pose,
                        },
                        navigation_time: duration(elapsed),
                        estimated_time_remaining: duration(remaining),
                        number_of_recoveries: 0,
                        distance_remaining: distance as f32,
                    },
                );
            }
            Owner::Follow(id) => self.follow.feedback(
                id,
                FollowPathFeedback {
                    distance_to_goal: distance as f32,
                    speed: speed as f32,
                },
            ),
            Owner::None | Owner::Fixed | Owner::Topic => {}
        }
    }
}
