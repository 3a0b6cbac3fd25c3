//! `rosgraph_msgs`: the sim-time clock.

use serde::{Deserialize, Serialize};

use crate::{builtin_interfaces::Time, ros_message};

/// `rosgraph_msgs/msg/Clock`, published on `/clock` for `use_sim_time` nodes.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Clock {
    pub clock: Time,
}
ros_message!(Clock, "rosgraph_msgs/msg/Clock");
