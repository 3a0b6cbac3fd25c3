//! `drive`'s action servers: `navigate_to_pose` (a pose, as RViz's Nav2 goal tool and
//! nav2_simple_commander send it) and `follow_path` (a path, as bt_navigator hands it to its
//! controller). Here is the protocol's bookkeeping, rcl_action's goal state machine:
//! accepted → executing → succeeded, aborted or canceled, the status array on every change,
//! results kept for whoever asks late. What a goal means is the drive loop's.

use pernav_msgs::RosAction;
use pernav_node::{
    NameResolver,
    middleware::{
        ActionServer, CancelGoalResponseEnum, GoalId, GoalInfo, GoalStatus, GoalStatusEnum, Node,
    },
    ros::{LATCHED, SERVICE},
};
use ros2_client::{RmwRequestId, builtin_interfaces::Time, dds::ServiceMapping};

/// Ended goals kept for late result requests (rcl_action keeps them for its result
/// timeout; a count is simpler and bounds memory the same way).
const KEEP_ENDED: usize = 16;

/// What a client asked of the drive loop.
#[derive(Debug)]
pub enum Asked<G> {
    /// A goal accepted and now executing.
    Goal(GoalId, G),
    /// These goals are canceling: the loop stops the robot and ends them canceled.
    Cancel(Vec<GoalId>),
}

struct Entry<A: RosAction> {
    info: GoalInfo,
    status: GoalStatusEnum,
    result: Option<A::Result>,
}

/// One action server and its goals.
pub struct Goals<A: RosAction> {
    server: ActionServer<A>,
    goals: Vec<Entry<A>>,
    /// Result requests for goals that have not ended.
    waiting: Vec<(RmwRequestId, GoalId)>,
}

/// Whether a cancel request names a goal, by rcl_action's rules: a zero id and a zero stamp
/// name every goal; an id names its goal; a stamp adds every goal accepted at or before it.
fn named_by(asked: &GoalInfo, goal: &GoalInfo) -> bool {
    let by_id = asked.goal_id != GoalId::ZERO;
    let before = asked.stamp.to_nanos();
    (by_id && goal.goal_id == asked.goal_id)
        || (!by_id && before == 0)
        || (before != 0 && goal.stamp.to_nanos() <= before)
}

fn terminal(status: GoalStatusEnum) -> bool {
    matches!(
        status,
        GoalStatusEnum::Succeeded | GoalStatusEnum::Canceled | GoalStatusEnum::Aborted
    )
}

impl<A: RosAction> Goals<A> {
    /// Serves the action `name` (resolved like a topic: `navigate_to_pose` is
    /// `/navigate_to_pose` in the root namespace, as Nav2's servers are).
    ///
    /// # Errors
    /// A bad name, or the middleware refusing an entity.
    pub fn serve(
        node: &mut Node,
        names: &NameResolver,
        name: &str,
        mapping: ServiceMapping,
    ) -> Result<Self, String> {
        let resolved = names.resolve(name).map_err(|e| e.to_string())?;
        let ros_name = pernav_node::names::to_ros2_name(&resolved).map_err(|e| e.to_string())?;
        let server = node
            .create_action_server::<A>(mapping, &ros_name, SERVICE, LATCHED)
            .map_err(|e| format!("creating action {resolved}: {e}"))?;
        Ok(Self {
            server,
            goals: Vec::new(),
            waiting: Vec::new(),
        })
    }

    /// Answers what arrived. A goal is accepted when `accepting` (a managed node that is
    /// not active rejects, as Nav2's servers do) and starts executing at once; cancel
    /// requests are answered by rcl_action's rules (by id, by time, or all) and the goals
    /// they name come back for the loop to stop; result requests are answered once their
    /// goal has ended.
    pub fn poll(&mut self, accepting: bool) -> Vec<Asked<A::Goal>> {
        let mut asked = Vec::new();
        let mut changed = false;
        while let Some((request, goal_id, goal)) = self.server.take_goal() {
            let stamp = Time::now();
            if !accepting || self.goals.iter().any(|g| g.info.goal_id == goal_id) {
                tracing::warn!(
                    action = A::ROS_TYPE,
                    "goal {goal_id:?} rejected: {}",
                    if accepting {
                        "a goal with this id exists"
                    } else {
                        "the node is not active"
                    }
                );
                let _ = self.server.answer_goal(request, false, stamp);
                continue;
            }
            let _ = self.server.answer_goal(request, true, stamp);
            self.goals.push(Entry {
                info: GoalInfo { goal_id, stamp },
                status: GoalStatusEnum::Executing,
                result: None,
            });
            changed = true;
            asked.push(Asked::Goal(goal_id, goal));
        }
        while let Some((request, info)) = self.server.take_cancel() {
            let (code, canceling) = self.cancel(&info);
            let ids: Vec<GoalId> = canceling.iter().map(|g| g.goal_id).collect();
            let _ = self.server.answer_cancel(request, code, canceling);
            if !ids.is_empty() {
                changed = true;
                asked.push(Asked::Cancel(ids));
            }
        }
        while let Some((request, goal_id)) = self.server.take_result_request() {
            match self.goals.iter().find(|g| g.info.goal_id == goal_id) {
                Some(Entry {
                    status,
                    result: Some(result),
                    ..
                }) => {
                    let _ = self.server.answer_result(request, *status, result.clone());
                }
                Some(_) => self.waiting.push((request, goal_id)),
                // rcl_action's answer for a goal it does not know.
                None => {
                    let _ = self.server.answer_result(
                        request,
                        GoalStatusEnum::Unknown,
                        A::Result::default(),
                    );
                }
            }
        }
        if changed {
            self.publish_status();
        }
        asked
    }

    /// Which goals a cancel request names ([`named_by`]), now canceling.
    fn cancel(&mut self, asked: &GoalInfo) -> (CancelGoalResponseEnum, Vec<GoalInfo>) {
        let by_id = asked.goal_id != GoalId::ZERO;
        let named = |g: &Entry<A>| named_by(asked, &g.info);
        let mut canceling = Vec::new();
        for g in self.goals.iter_mut().filter(|g| named(g)) {
            if !terminal(g.status) {
                g.status = GoalStatusEnum::Canceling;
                canceling.push(g.info.clone());
            }
        }
        let code = if !canceling.is_empty() {
            CancelGoalResponseEnum::None
        } else if by_id && !self.goals.iter().any(|g| g.info.goal_id == asked.goal_id) {
            CancelGoalResponseEnum::UnknownGoal
        } else if by_id {
            CancelGoalResponseEnum::GoalTerminated
        } else {
            CancelGoalResponseEnum::Rejected
        };
        (code, canceling)
    }

    /// Ends a goal (a goal already ended keeps its first end), answers whoever waits for
    /// its result, and publishes the statuses.
    pub fn end(&mut self, goal_id: GoalId, status: GoalStatusEnum, result: A::Result) {
        let Some(g) = self
            .goals
            .iter_mut()
            .find(|g| g.info.goal_id == goal_id && !terminal(g.status))
        else {
            return;
        };
        g.status = status;
        g.result = Some(result.clone());
        self.waiting.retain(|(request, id)| {
            if *id == goal_id {
                let _ = self.server.answer_result(*request, status, result.clone());
                false
            } else {
                true
            }
        });
        let ended = self.goals.iter().filter(|g| terminal(g.status)).count();
        if ended > KEEP_ENDED {
            let mut drop = ended - KEEP_ENDED;
            self.goals.retain(|g| {
                let old = drop > 0 && terminal(g.status);
                drop -= usize::from(old);
                !old
            });
        }
        self.publish_status();
    }

    /// Ends every goal that has not ended (a node going inactive or away aborts them).
    pub fn end_all(&mut self, status: GoalStatusEnum, result: impl Fn() -> A::Result) {
        let open: Vec<GoalId> = self
            .goals
            .iter()
            .filter(|g| !terminal(g.status))
            .map(|g| g.info.goal_id)
            .collect();
        for id in open {
            self.end(id, status, result());
        }
    }

    pub fn feedback(&self, goal_id: GoalId, feedback: A::Feedback) {
        self.server.feedback(goal_id, feedback);
    }

    /// The status of `goal_id`, if it is known.
    pub fn status(&self, goal_id: GoalId) -> Option<GoalStatusEnum> {
        self.goals
            .iter()
            .find(|g| g.info.goal_id == goal_id)
            .map(|g| g.status)
    }

    fn publish_status(&self) {
        self.server.status(
            self.goals
                .iter()
                .map(|g| GoalStatus {
                    goal_info: g.info.clone(),
                    status: g.status,
                })
                .collect(),
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_cancel_names_goals_by_id_by_time_or_all() {
        let goal = |stamp: i64| GoalInfo {
            goal_id: GoalId::new_random(),
            stamp: Time::from_nanos(stamp),
        };
        let (early, late) = (goal(1_000), goal(2_000));
        let ask = |id: GoalId, stamp: i64| GoalInfo {
            goal_id: id,
            stamp: Time::from_nanos(stamp),
        };
        // All.
        assert!(named_by(&ask(GoalId::ZERO, 0), &early) && named_by(&ask(GoalId::ZERO, 0), &late));
        // By id only.
        assert!(named_by(&ask(late.goal_id, 0), &late) && !named_by(&ask(late.goal_id, 0), &early));
        // Accepted at or before a time.
        let before = ask(GoalId::ZERO, 1_500);
        assert!(named_by(&before, &early) && !named_by(&before, &late));
        // An id and a time: that goal and the earlier ones.
        let both = ask(late.goal_id, 1_000);
        assert!(named_by(&both, &late) && named_by(&both, &early));
        // A goal nobody named.
        assert!(!named_by(&ask(GoalId::new_random(), 0), &early));
    }
}
