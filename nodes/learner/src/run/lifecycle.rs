//! The managed node's state machine (ROS 2's node lifecycle, as rcl_lifecycle's default
//! one): unconfigured → configure → inactive → activate → active, and back by deactivate
//! and cleanup; shutdown from any primary state to finalized. `drive -p managed:=true`
//! serves it on the `lifecycle_msgs` services so nav2_lifecycle_manager can bring it up.

use futures::{StreamExt, pin_mut};
use pernav_msgs::{
    RosService,
    lifecycle_msgs::{
        ChangeState, ChangeStateResponse, GetAvailableStates, GetAvailableStatesResponse,
        GetAvailableTransitions, GetAvailableTransitionsResponse, GetState, GetStateResponse,
        State, Transition, TransitionDescription, TransitionEvent,
    },
};
use pernav_node::{
    NameResolver,
    middleware::{Node, Publisher, Server},
    ros::{self, SERVICE},
};
use ros2_client::dds::ServiceMapping;
use tokio::sync::{mpsc, oneshot, watch};

/// A primary state.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Primary {
    Unconfigured,
    Inactive,
    Active,
    Finalized,
}

/// What a transition asks the node to do.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Step {
    Configure,
    Cleanup,
    Activate,
    Deactivate,
    Shutdown,
}

fn state(id: u8, label: &str) -> State {
    State {
        id,
        label: label.into(),
    }
}

fn transition(id: u8, label: &str) -> Transition {
    Transition {
        id,
        label: label.into(),
    }
}

impl Primary {
    pub fn state(self) -> State {
        match self {
            Primary::Unconfigured => state(State::PRIMARY_STATE_UNCONFIGURED, "unconfigured"),
            Primary::Inactive => state(State::PRIMARY_STATE_INACTIVE, "inactive"),
            Primary::Active => state(State::PRIMARY_STATE_ACTIVE, "active"),
            Primary::Finalized => state(State::PRIMARY_STATE_FINALIZED, "finalized"),
        }
    }

    /// The transitions that leave this state: (id, step, the state it passes through).
    fn exits(self) -> &'static [(u8, Step)] {
        match self {
            Primary::Unconfigured => &[
                (Transition::TRANSITION_CONFIGURE, Step::Configure),
                (Transition::TRANSITION_UNCONFIGURED_SHUTDOWN, Step::Shutdown),
            ],
            Primary::Inactive => &[
                (Transition::TRANSITION_CLEANUP, Step::Cleanup),
                (Transition::TRANSITION_ACTIVATE, Step::Activate),
                (Transition::TRANSITION_INACTIVE_SHUTDOWN, Step::Shutdown),
            ],
            Primary::Active => &[
                (Transition::TRANSITION_DEACTIVATE, Step::Deactivate),
                (Transition::TRANSITION_ACTIVE_SHUTDOWN, Step::Shutdown),
            ],
            Primary::Finalized => &[],
        }
    }

    /// The transitions available here, as `~/get_available_transitions` lists them.
    pub fn available(self) -> Vec<TransitionDescription> {
        self.exits()
            .iter()
            .map(|&(id, step)| TransitionDescription {
                transition: transition(id, step.label()),
                start_state: self.state(),
                goal_state: step.passing(),
            })
            .collect()
    }

    /// The step `asked` names from this state (by id, or by label when the id is 0), or
    /// why it is refused.
    ///
    /// # Errors
    /// A transition that does not leave this state, or one nobody knows.
    pub fn resolve(self, asked: &Transition) -> Result<Step, String> {
        self.exit(asked).map(|(_, step)| step)
    }

    /// As [`Primary::resolve`], with the transition's id.
    fn exit(self, asked: &Transition) -> Result<(u8, Step), String> {
        let found = self.exits().iter().find(|&&(id, step)| {
            if asked.id == 0 {
                asked.label == step.label()
            } else {
                asked.id == id
            }
        });
        match found {
            Some(&exit) => Ok(exit),
            None => Err(format!(
                "transition {} `{}` is not available in state `{}` (available: {})",
                asked.id,
                asked.label,
                self.state().label,
                self.exits()
                    .iter()
                    .map(|(id, s)| format!("{id} `{}`", s.label()))
                    .collect::<Vec<_>>()
                    .join(", ")
            )),
        }
    }

    /// Where a step that succeeded leaves the node.
    pub fn after(self, step: Step) -> Primary {
        match step {
            Step::Configure | Step::Deactivate => Primary::Inactive,
            Step::Cleanup => Primary::Unconfigured,
            Step::Activate => Primary::Active,
            Step::Shutdown => Primary::Finalized,
        }
    }
}

/// Every primary and transition state, as `~/get_available_states` lists them.
pub fn all_states() -> Vec<State> {
    let mut states: Vec<State> = [
        Primary::Unconfigured,
        Primary::Inactive,
        Primary::Active,
        Primary::Finalized,
    ]
    .map(Primary::state)
    .to_vec();
    states.push(state(State::PRIMARY_STATE_UNKNOWN, "unknown"));
    for step in [
        Step::Configure,
        Step::Cleanup,
        Step::Shutdown,
        Step::Activate,
        Step::Deactivate,
    ] {
        states.push(step.passing());
    }
    states.push(state(
        State::TRANSITION_STATE_ERRORPROCESSING,
        "errorprocessing",
    ));
    states
}

/// Every transition between primary states, as `~/get_transition_graph` lists them.
pub fn graph() -> Vec<TransitionDescription> {
    [Primary::Unconfigured, Primary::Inactive, Primary::Active]
        .into_iter()
        .flat_map(Primary::available)
        .collect()
}

impl Step {
    pub fn label(self) -> &'static str {
        match self {
            Step::Configure => "configure",
            Step::Cleanup => "cleanup",
            Step::Activate => "activate",
            Step::Deactivate => "deactivate",
            Step::Shutdown => "shutdown",
        }
    }

    /// The transition state the node passes through.
    pub fn passing(self) -> State {
        match self {
            Step::Configure => state(State::TRANSITION_STATE_CONFIGURING, "configuring"),
            Step::Cleanup => state(State::TRANSITION_STATE_CLEANINGUP, "cleaningup"),
            Step::Activate => state(State::TRANSITION_STATE_ACTIVATING, "activating"),
            Step::Deactivate => state(State::TRANSITION_STATE_DEACTIVATING, "deactivating"),
            Step::Shutdown => state(State::TRANSITION_STATE_SHUTTINGDOWN, "shuttingdown"),
        }
    }

    /// The transition that ends the step: its callback's success or failure, as rcl
    /// labels them.
    pub fn ending(self, success: bool) -> Transition {
        let base = match self {
            Step::Configure => Transition::TRANSITION_ON_CONFIGURE_SUCCESS,
            Step::Cleanup => Transition::TRANSITION_ON_CLEANUP_SUCCESS,
            Step::Activate => Transition::TRANSITION_ON_ACTIVATE_SUCCESS,
            Step::Deactivate => Transition::TRANSITION_ON_DEACTIVATE_SUCCESS,
            Step::Shutdown => Transition::TRANSITION_ON_SHUTDOWN_SUCCESS,
        };
        if success {
            transition(base, "transition_success")
        } else {
            transition(base + 1, "transition_failure")
        }
    }
}

/// A change the node was asked for, and where its answer goes.
pub type Change = (Transition, oneshot::Sender<bool>);

/// The managed node's services (answered by a task of their own, so a query is answered
/// whatever the drive loop is doing) and its `~/transition_event` publisher.
pub struct Managed {
    pub at: Primary,
    changes: mpsc::Receiver<Change>,
    state: watch::Sender<Primary>,
    events: Publisher<TransitionEvent>,
    task: tokio::task::JoinHandle<()>,
}

fn server<S: RosService>(
    node: &mut Node,
    names: &NameResolver,
    mapping: ServiceMapping,
    name: &str,
) -> Result<Server<S::Request, S::Response>, String> {
    let resolved = names.resolve(name).map_err(|e| e.to_string())?;
    let ros_name = pernav_node::names::to_ros2_name(&resolved).map_err(|e| e.to_string())?;
    node.create_server::<S::Request, S::Response>(mapping, &ros_name, &S::type_name(), SERVICE)
        .map_err(|e| format!("creating service {resolved}: {e}"))
}

impl Managed {
    /// Serves `~/change_state`, `~/get_state`, `~/get_available_states`,
    /// `~/get_available_transitions` and `~/get_transition_graph`, starting unconfigured.
    ///
    /// # Errors
    /// The middleware refuses an entity.
    pub fn serve(
        node: &mut Node,
        names: &NameResolver,
        mapping: ServiceMapping,
    ) -> Result<Self, String> {
        let change = server::<ChangeState>(node, names, mapping, "~/change_state")?;
        let get_state = server::<GetState>(node, names, mapping, "~/get_state")?;
        let states = server::<GetAvailableStates>(node, names, mapping, "~/get_available_states")?;
        let transitions =
            server::<GetAvailableTransitions>(node, names, mapping, "~/get_available_transitions")?;
        let graph =
            server::<GetAvailableTransitions>(node, names, mapping, "~/get_transition_graph")?;
        let events = ros::publisher::<TransitionEvent>(node, names, "~/transition_event", SERVICE)
            .map_err(|e| e.to_string())?;
        let (changes_in, changes) = mpsc::channel::<Change>(4);
        let (state, seen) = watch::channel(Primary::Unconfigured);
        let task = tokio::spawn(async move {
            let (change_s, get_s, states_s, transitions_s, graph_s) = (
                change.receive_request_stream(),
                get_state.receive_request_stream(),
                states.receive_request_stream(),
                transitions.receive_request_stream(),
                graph.receive_request_stream(),
            );
            pin_mut!(change_s, get_s, states_s, transitions_s, graph_s);
            loop {
                let at = *seen.borrow();
                tokio::select! {
                    Some(Ok((id, request))) = change_s.next() => {
                        let (reply, answer) = oneshot::channel();
                        if changes_in.send((request.transition, reply)).await.is_err() {
                            break;
                        }
                        let success = answer.await.unwrap_or(false);
                        let _ = change.async_send_response(id, ChangeStateResponse { success }).await;
                        // Shut down: the answer was the last thing to do.
                        if *seen.borrow() == Primary::Finalized {
                            break;
                        }
                    }
                    Some(Ok((id, _))) = get_s.next() => {
                        let _ = get_state
                            .async_send_response(id, GetStateResponse { current_state: at.state() })
                            .await;
                    }
                    Some(Ok((id, _))) = states_s.next() => {
                        let _ = states
                            .async_send_response(id, GetAvailableStatesResponse { available_states: all_states() })
                            .await;
                    }
                    Some(Ok((id, _))) = transitions_s.next() => {
                        let _ = transitions
                            .async_send_response(id, GetAvailableTransitionsResponse { available_transitions: at.available() })
                            .await;
                    }
                    Some(Ok((id, _))) = graph_s.next() => {
                        let _ = graph
                            .async_send_response(id, GetAvailableTransitionsResponse { available_transitions: self::graph() })
                            .await;
                    }
                    else => break,
                }
            }
        });
        Ok(Self {
            at: Primary::Unconfigured,
            changes,
            state,
            events,
            task,
        })
    }

    /// The next change asked for (cancel-safe: for `select!`).
    pub async fn next(&mut self) -> Option<Change> {
        self.changes.recv().await
    }

    fn event(&self, transition: Transition, start_state: State, goal_state: State) {
        let timestamp = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_nanos() as u64);
        let _ = self.events.publish(TransitionEvent {
            timestamp,
            transition,
            start_state,
            goal_state,
        });
    }

    /// The step a change names from the current state, announced as begun, with where its
    /// answer goes; `None` when it is not available now (refused here, with a warning).
    pub fn begin(&self, (asked, reply): Change) -> Option<(Step, oneshot::Sender<bool>)> {
        let (id, step) = match self.at.exit(&asked) {
            Ok(exit) => exit,
            Err(why) => {
                tracing::warn!("lifecycle: {why}");
                let _ = reply.send(false);
                return None;
            }
        };
        self.event(
            Transition {
                id,
                label: step.label().into(),
            },
            self.at.state(),
            step.passing(),
        );
        Some((step, reply))
    }

    /// Ends `step`: into the state it leads to, or back where it began on failure.
    pub fn finish(&mut self, step: Step, success: bool) {
        let goal = if success {
            self.at.after(step)
        } else {
            self.at
        };
        self.event(step.ending(success), step.passing(), goal.state());
        tracing::info!(
            state = goal.state().label,
            "lifecycle: {} {}",
            step.label(),
            if success { "done" } else { "failed" }
        );
        self.at = goal;
        let _ = self.state.send(goal);
    }
}

impl Managed {
    /// Lets the answer to a `shutdown` go out before the services go away.
    pub async fn close(mut self) {
        if self.at == Primary::Finalized {
            let _ = tokio::time::timeout(std::time::Duration::from_secs(1), &mut self.task).await;
        }
    }
}

impl Drop for Managed {
    fn drop(&mut self) {
        self.task.abort();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn by_id(id: u8) -> Transition {
        transition(id, "")
    }

    #[test]
    fn the_states_follow_rcls_default_machine_and_refuse_out_of_order() {
        let mut at = Primary::Unconfigured;
        for (id, then) in [
            (Transition::TRANSITION_CONFIGURE, Primary::Inactive),
            (Transition::TRANSITION_ACTIVATE, Primary::Active),
            (Transition::TRANSITION_DEACTIVATE, Primary::Inactive),
            (Transition::TRANSITION_CLEANUP, Primary::Unconfigured),
            (Transition::TRANSITION_CONFIGURE, Primary::Inactive),
            (Transition::TRANSITION_INACTIVE_SHUTDOWN, Primary::Finalized),
        ] {
            at = at.after(at.resolve(&by_id(id)).unwrap());
            assert_eq!(at, then);
        }
        // Out of order: activate before configure, configure twice, anything after shutdown.
        let e = Primary::Unconfigured
            .resolve(&by_id(Transition::TRANSITION_ACTIVATE))
            .unwrap_err();
        assert!(e.contains("unconfigured") && e.contains("configure"), "{e}");
        assert!(
            Primary::Inactive
                .resolve(&by_id(Transition::TRANSITION_CONFIGURE))
                .is_err()
        );
        assert!(
            Primary::Active
                .resolve(&by_id(Transition::TRANSITION_INACTIVE_SHUTDOWN))
                .is_err()
        );
        assert!(Primary::Finalized.available().is_empty());
        // By label when the id is 0, as `ros2 lifecycle set` may ask.
        let shutdown = transition(0, "shutdown");
        for from in [Primary::Unconfigured, Primary::Inactive, Primary::Active] {
            assert_eq!(from.resolve(&shutdown), Ok(Step::Shutdown));
        }
        assert!(
            Primary::Active
                .resolve(&transition(0, "configure"))
                .is_err()
        );
    }

    #[test]
    fn the_lists_name_every_state_and_transition_once() {
        let states = all_states();
        assert_eq!(states.len(), 11);
        let mut ids: Vec<u8> = states.iter().map(|s| s.id).collect();
        ids.sort_unstable();
        ids.dedup();
        assert_eq!(ids, vec![0, 1, 2, 3, 4, 10, 11, 12, 13, 14, 15]);
        let graph = graph();
        assert_eq!(graph.len(), 7);
        assert!(
            graph
                .iter()
                .all(|t| t.start_state.id <= 3 && t.goal_state.id >= 10)
        );
        let configure = &Primary::Unconfigured.available()[0];
        assert_eq!(
            (configure.transition.id, configure.goal_state.label.as_str()),
            (1, "configuring")
        );
        assert_eq!(Step::Configure.ending(true).id, 10);
        assert_eq!(Step::Activate.ending(false).id, 31);
    }
}
