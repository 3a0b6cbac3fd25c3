//! `std_srvs`: the empty service used by `/reset_world` and `/reset_simulation`.

use serde::{Deserialize, Serialize};

use crate::{RosService, ros_message};

/// `std_srvs/srv/Empty` request. Empty IDL structs carry one placeholder byte on the wire.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct EmptyRequest {
    pub structure_needs_at_least_one_member: u8,
}
ros_message!(EmptyRequest, "std_srvs/srv/Empty_Request");

/// `std_srvs/srv/Empty` response.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct EmptyResponse {
    pub structure_needs_at_least_one_member: u8,
}
ros_message!(EmptyResponse, "std_srvs/srv/Empty_Response");

/// `std_srvs/srv/Empty`.
pub struct Empty;

impl RosService for Empty {
    type Request = EmptyRequest;
    type Response = EmptyResponse;
    const ROS_TYPE: &'static str = "std_srvs/srv/Empty";
}
