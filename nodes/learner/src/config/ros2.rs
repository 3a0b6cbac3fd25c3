//! The `ros2.*` section: how the ROS 2 transport steps, resets and names things.

use serde::{Deserialize, Serialize};

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum StepMode {
    /// One command, one simulator step: as fast as the simulator answers.
    Lockstep,
    /// A fixed control rate against a free-running simulator or a robot.
    Realtime,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ResetKind {
    /// pernav_msgs/srv/ResetEpisode: seeded random start and goal (sim_stub).
    ResetEpisode,
    /// std_srvs/srv/Empty (Gazebo's `/reset_world`, `/reset_simulation`): the robot goes
    /// back to its start; the goal comes from `goals` or `/goal_pose`.
    StdSrvs,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Ros2Config {
    /// `lockstep` (sim_stub's lockstep mode) or `realtime` (Gazebo, a robot).
    pub mode: StepMode,
    /// How episodes start: `reset_episode` or `std_srvs`.
    pub reset: ResetKind,
    /// The reset service: pernav_msgs/srv/ResetEpisode, or std_srvs/srv/Empty with `std_srvs`.
    pub reset_service: String,
    /// `std_srvs` resets: goals `[x, y]` in the odom frame, one per episode in turn
    /// (empty: the newest `/goal_pose`).
    pub goals: Vec<[f64; 2]>,
    /// Realtime: the most scan and odometry stamps may differ to count as one state, seconds.
    pub max_skew: f64,
    /// Realtime, `std_srvs` resets: seconds to let the simulator settle after a reset.
    pub reset_settle: f64,
    /// `enhanced` (rmw_fastrtps) or `cyclone` (rmw_cyclonedds).
    pub service_mapping: String,
    /// Seconds to wait for the observation after a command before re-sending it.
    pub step_timeout: f64,
    /// Seconds to wait for the simulator (discovery, service replies) before warning again.
    pub wait_warn_every: f64,
    /// Robots driven at once (1: the unprefixed names; N: robot i's names under `/robot_i`,
    /// as `sim_stub --robots N` serves them), stepped together like in-process `envs`.
    pub robots: u32,
    /// The first robot's index when this learner or actor drives only some of the robots
    /// a simulator serves: robots `/robot_<first_robot>` … (unset: `/robot_0` …, or the
    /// unprefixed names for one robot).
    pub first_robot: Option<u32>,
    /// Seconds the first episode waits for TF to place the scan's frame in the base frame
    /// (a `/tf_static` that arrives just after the first scan); none came by then: the scan
    /// is taken as centred.
    pub tf_wait: f64,
    /// The frame the robot's pose is taken in: empty, the odometry's own; `map`, the
    /// odometry placed by TF's map → odom as a localiser (AMCL, a SLAM node) corrects it,
    /// so a robot whose wheel odometry drifts still reaches goals given in the world.
    pub global_frame: String,
    /// Realtime counts control periods in `/clock` time (the learner's `use_sim_time`
    /// parameter, set by the run; not a `ros2.*` parameter of its own).
    #[serde(skip)]
    pub use_sim_time: bool,
    /// The learner's `scan_filter`, applied to each scan before TF places it.
    #[serde(skip)]
    pub scan_filter: crate::env::ScanFilter,
}

impl Default for Ros2Config {
    fn default() -> Self {
        Self {
            mode: StepMode::Lockstep,
            reset: ResetKind::ResetEpisode,
            reset_service: "/sim_stub/reset_episode".into(),
            goals: vec![],
            max_skew: 0.15,
            reset_settle: 0.3,
            service_mapping: "enhanced".into(),
            step_timeout: 1.0,
            wait_warn_every: 5.0,
            robots: 1,
            first_robot: None,
            tf_wait: 1.0,
            global_frame: String::new(),
            use_sim_time: false,
            scan_filter: crate::env::ScanFilter::default(),
        }
    }
}
