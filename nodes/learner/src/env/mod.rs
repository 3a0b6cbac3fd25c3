//! The environment side, written once for every transport: observation from `/scan` and
//! `/odom` plus the goal, the discrete action table, reward and termination. The learner
//! computes all of it from messages, so it runs unchanged on Gazebo or a real robot.

pub mod action;
pub mod geodesic;
pub mod grid;
pub mod history;
pub mod mirror;
pub mod observation;
pub mod reward;
pub mod route;
pub mod scan_filter;
pub mod scan_frame;
pub mod scan_memory;
pub mod shield;
pub mod tracker;
pub mod trail;

pub use action::ActionTable;
pub use geodesic::{DistanceField, FreeSpace, PathClearance};
pub use history::History;
pub use observation::{Observation, ObservationConfig};
pub use reward::{Outcome, ProgressMetric, RewardConfig, StepJudge};
pub use route::{Frame, PlannedPath, Route, RouteConfig, RouteSource};
pub use scan_filter::ScanFilter;
pub use scan_memory::ScanMemory;
pub use shield::ShieldConfig;
pub use trail::Trail;
