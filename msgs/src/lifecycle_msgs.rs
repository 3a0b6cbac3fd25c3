//! `lifecycle_msgs`: what a managed node (REP / design "node lifecycle") serves and
//! publishes, so that `nav2_lifecycle_manager` or `ros2 lifecycle` can bring it up and down.

use serde::{Deserialize, Serialize};

use crate::{RosService, ros_message};

/// `lifecycle_msgs/msg/State`: a primary or transition state.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct State {
    pub id: u8,
    pub label: String,
}
ros_message!(State, "lifecycle_msgs/msg/State");

impl State {
    pub const PRIMARY_STATE_UNKNOWN: u8 = 0;
    pub const PRIMARY_STATE_UNCONFIGURED: u8 = 1;
    pub const PRIMARY_STATE_INACTIVE: u8 = 2;
    pub const PRIMARY_STATE_ACTIVE: u8 = 3;
    pub const PRIMARY_STATE_FINALIZED: u8 = 4;
    pub const TRANSITION_STATE_CONFIGURING: u8 = 10;
    pub const TRANSITION_STATE_CLEANINGUP: u8 = 11;
    pub const TRANSITION_STATE_SHUTTINGDOWN: u8 = 12;
    pub const TRANSITION_STATE_ACTIVATING: u8 = 13;
    pub const TRANSITION_STATE_DEACTIVATING: u8 = 14;
    pub const TRANSITION_STATE_ERRORPROCESSING: u8 = 15;
}

/// `lifecycle_msgs/msg/Transition`.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Transition {
    pub id: u8,
    pub label: String,
}
ros_message!(Transition, "lifecycle_msgs/msg/Transition");

impl Transition {
    pub const TRANSITION_CREATE: u8 = 0;
    pub const TRANSITION_CONFIGURE: u8 = 1;
    pub const TRANSITION_CLEANUP: u8 = 2;
    pub const TRANSITION_ACTIVATE: u8 = 3;
    pub const TRANSITION_DEACTIVATE: u8 = 4;
    pub const TRANSITION_UNCONFIGURED_SHUTDOWN: u8 = 5;
    pub const TRANSITION_INACTIVE_SHUTDOWN: u8 = 6;
    pub const TRANSITION_ACTIVE_SHUTDOWN: u8 = 7;
    pub const TRANSITION_DESTROY: u8 = 8;
    pub const TRANSITION_ON_CONFIGURE_SUCCESS: u8 = 10;
    pub const TRANSITION_ON_CONFIGURE_FAILURE: u8 = 11;
    pub const TRANSITION_ON_CONFIGURE_ERROR: u8 = 12;
    pub const TRANSITION_ON_CLEANUP_SUCCESS: u8 = 20;
    pub const TRANSITION_ON_CLEANUP_FAILURE: u8 = 21;
    pub const TRANSITION_ON_CLEANUP_ERROR: u8 = 22;
    pub const TRANSITION_ON_ACTIVATE_SUCCESS: u8 = 30;
    pub const TRANSITION_ON_ACTIVATE_FAILURE: u8 = 31;
    pub const TRANSITION_ON_ACTIVATE_ERROR: u8 = 32;
    pub const TRANSITION_ON_DEACTIVATE_SUCCESS: u8 = 40;
    pub const TRANSITION_ON_DEACTIVATE_FAILURE: u8 = 41;
    pub const TRANSITION_ON_DEACTIVATE_ERROR: u8 = 42;
    pub const TRANSITION_ON_SHUTDOWN_SUCCESS: u8 = 50;
    pub const TRANSITION_ON_SHUTDOWN_FAILURE: u8 = 51;
    pub const TRANSITION_ON_SHUTDOWN_ERROR: u8 = 52;
    pub const TRANSITION_ON_ERROR_SUCCESS: u8 = 60;
    pub const TRANSITION_ON_ERROR_FAILURE: u8 = 61;
    pub const TRANSITION_ON_ERROR_ERROR: u8 = 62;
    pub const TRANSITION_CALLBACK_SUCCESS: u8 = 97;
    pub const TRANSITION_CALLBACK_FAILURE: u8 = 98;
    pub const TRANSITION_CALLBACK_ERROR: u8 = 99;
}

/// `lifecycle_msgs/msg/TransitionDescription`: a transition and the states it joins.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct TransitionDescription {
    pub transition: Transition,
    pub start_state: State,
    pub goal_state: State,
}
ros_message!(
    TransitionDescription,
    "lifecycle_msgs/msg/TransitionDescription"
);

/// `lifecycle_msgs/msg/TransitionEvent`, on `~/transition_event` at every transition.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct TransitionEvent {
    /// Nanoseconds (rcl: the node's clock).
    pub timestamp: u64,
    pub transition: Transition,
    pub start_state: State,
    pub goal_state: State,
}
ros_message!(TransitionEvent, "lifecycle_msgs/msg/TransitionEvent");

/// `lifecycle_msgs/srv/ChangeState` request: the transition by id, or by label when the
/// id is 0 (as `ros2 lifecycle set` may send it).
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct ChangeStateRequest {
    pub transition: Transition,
}
ros_message!(ChangeStateRequest, "lifecycle_msgs/srv/ChangeState_Request");

#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct ChangeStateResponse {
    pub success: bool,
}
ros_message!(
    ChangeStateResponse,
    "lifecycle_msgs/srv/ChangeState_Response"
);

/// `lifecycle_msgs/srv/ChangeState`.
pub struct ChangeState;

impl RosService for ChangeState {
    type Request = ChangeStateRequest;
    type Response = ChangeStateResponse;
    const ROS_TYPE: &'static str = "lifecycle_msgs/srv/ChangeState";
}

/// The request of the three lifecycle queries: empty (one placeholder byte on the wire).
macro_rules! empty_request {
    ($name:ident, $ros:literal) => {
        #[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
        pub struct $name {
            pub structure_needs_at_least_one_member: u8,
        }
        ros_message!($name, $ros);
    };
}

empty_request!(GetStateRequest, "lifecycle_msgs/srv/GetState_Request");

#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct GetStateResponse {
    pub current_state: State,
}
ros_message!(GetStateResponse, "lifecycle_msgs/srv/GetState_Response");

/// `lifecycle_msgs/srv/GetState`.
pub struct GetState;

impl RosService for GetState {
    type Request = GetStateRequest;
    type Response = GetStateResponse;
    const ROS_TYPE: &'static str = "lifecycle_msgs/srv/GetState";
}

empty_request!(
    GetAvailableStatesRequest,
    "lifecycle_msgs/srv/GetAvailableStates_Request"
);

#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct GetAvailableStatesResponse {
    pub available_states: Vec<State>,
}
ros_message!(
    GetAvailableStatesResponse,
    "lifecycle_msgs/srv/GetAvailableStates_Response"
);

/// `lifecycle_msgs/srv/GetAvailableStates`.
pub struct GetAvailableStates;

impl RosService for GetAvailableStates {
    type Request = GetAvailableStatesRequest;
    type Response = GetAvailableStatesResponse;
    const ROS_TYPE: &'static str = "lifecycle_msgs/srv/GetAvailableStates";
}

empty_request!(
    GetAvailableTransitionsRequest,
    "lifecycle_msgs/srv/GetAvailableTransitions_Request"
);

#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct GetAvailableTransitionsResponse {
    pub available_transitions: Vec<TransitionDescription>,
}
ros_message!(
    GetAvailableTransitionsResponse,
    "lifecycle_msgs/srv/GetAvailableTransitions_Response"
);

/// `lifecycle_msgs/srv/GetAvailableTransitions` (also `~/get_transition_graph`).
pub struct GetAvailableTransitions;

impl RosService for GetAvailableTransitions {
    type Request = GetAvailableTransitionsRequest;
    type Response = GetAvailableTransitionsResponse;
    const ROS_TYPE: &'static str = "lifecycle_msgs/srv/GetAvailableTransitions";
}
