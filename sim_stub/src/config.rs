//! The node's parameters (`sim_stub: ros__parameters:`), one doc line per field.

use serde::{Deserialize, Serialize};

use crate::imperfect::Imperfections;

/// How the world advances.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Mode {
    /// Physics at `physics_rate` in wall-clock time, like Gazebo.
    #[default]
    Realtime,
    /// Each /cmd_vel advances `control_period` of sim time as fast as the CPU allows.
    Lockstep,
}

impl Mode {
    pub fn as_str(self) -> &'static str {
        match self {
            Mode::Realtime => "realtime",
            Mode::Lockstep => "lockstep",
        }
    }
}

#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimConfig {
    /// World: shipped name or YAML path.
    pub world: String,
    /// `realtime` or `lockstep`.
    pub mode: Mode,
    /// Seed of the episode stream and of lidar noise.
    pub seed: u64,
    /// Physics rate, Hz.
    pub physics_rate: f64,
    /// Scan publication rate in realtime mode, Hz.
    pub scan_rate: f64,
    /// Odometry publication rate in realtime mode, Hz.
    pub odom_rate: f64,
    /// Sim time one /cmd_vel advances in lockstep mode, seconds.
    pub control_period: f64,
    /// Service wire mapping: `enhanced` (rmw_fastrtps, ROS 2 default) or `cyclone`.
    pub service_mapping: String,
    /// The fixed frame of `/map` and the root of the TF tree (REP 105).
    pub map_frame: String,
    pub odom_frame: String,
    pub base_frame: String,
    pub scan_frame: String,
    /// Overrides the world's lidar noise (metres, standard deviation).
    pub lidar_noise_stddev: Option<f64>,
    /// Accepted for launch-file compatibility; the sim always stamps with sim time.
    pub use_sim_time: bool,
    /// Independent copies of the world, robot i under the prefix `/robot_i` (1: today's
    /// names, no prefix).
    pub robots: u32,
    /// Sensor and actuation imperfections, all off by default (`imperfect.lidar_dropout`,
    /// …; see [`Imperfections`]). `command_latency` counts `control_period`s.
    pub imperfect: Imperfections,
    /// The lidar's mount (`lidar.mount`), over the world file's and the lidar profile's.
    pub lidar: LidarParams,
    /// Realtime mode: sim seconds per wall second (Gazebo's real-time factor; 1: wall time).
    pub real_time_factor: f64,
}

/// `lidar.*` parameters.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LidarParams {
    /// `[x, y, z, yaw]` of `base_scan` in `base_footprint` (unset: the world file's, or
    /// the TurtleBot3's with `imperfect.lidar_profile: lds01`).
    pub mount: Option<[f64; 4]>,
}

/// The most robots one sim_stub serves (each is a Simulator and 8 DDS endpoints).
pub const MAX_ROBOTS: u32 = 256;

impl Default for SimConfig {
    fn default() -> Self {
        Self {
            world: "paper".into(),
            mode: Mode::Realtime,
            seed: 0,
            physics_rate: 50.0,
            scan_rate: 10.0,
            odom_rate: 30.0,
            control_period: 0.1,
            service_mapping: "enhanced".into(),
            map_frame: "map".into(),
            odom_frame: "odom".into(),
            base_frame: "base_footprint".into(),
            scan_frame: "base_scan".into(),
            lidar_noise_stddev: None,
            use_sim_time: false,
            robots: 1,
            imperfect: Imperfections::default(),
            lidar: LidarParams::default(),
            real_time_factor: 1.0,
        }
    }
}

/// A parameter value the node cannot run with.
#[derive(Debug, thiserror::Error)]
#[error("parameter `{field}`: {reason}")]
pub struct ConfigError {
    pub field: String,
    pub reason: String,
}

impl SimConfig {
    /// Scans per second in realtime mode: the lidar profile's own rate, else `scan_rate`.
    pub fn effective_scan_rate(&self) -> f64 {
        self.imperfect
            .lidar_profile
            .scan_rate()
            .unwrap_or(self.scan_rate)
    }

    /// # Errors
    /// The first unusable field.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let positive = |field: &'static str, value: f64, max: f64| {
            if value.is_finite() && value > 0.0 && value <= max {
                Ok(())
            } else {
                Err(ConfigError {
                    field: field.into(),
                    reason: format!("must be in (0, {max}], got {value}"),
                })
            }
        };
        positive("physics_rate", self.physics_rate, 10_000.0)?;
        positive("scan_rate", self.scan_rate, 1_000.0)?;
        positive("odom_rate", self.odom_rate, 1_000.0)?;
        positive("control_period", self.control_period, 60.0)?;
        positive("real_time_factor", self.real_time_factor, 1_000.0)?;
        if let Some(mount) = &self.lidar.mount {
            crate::world::spec::validate_mount(mount).map_err(|reason| ConfigError {
                field: "lidar.mount".into(),
                reason,
            })?;
        }
        pernav_node::ros::service_mapping(&self.service_mapping).map_err(|e| ConfigError {
            field: "service_mapping".into(),
            reason: e.to_string(),
        })?;
        for (field, frame) in [
            ("map_frame", &self.map_frame),
            ("odom_frame", &self.odom_frame),
            ("base_frame", &self.base_frame),
            ("scan_frame", &self.scan_frame),
        ] {
            if frame.is_empty() {
                return Err(ConfigError {
                    field: field.into(),
                    reason: "must not be empty".into(),
                });
            }
        }
        if !(1..=MAX_ROBOTS).contains(&self.robots) {
            return Err(ConfigError {
                field: "robots".into(),
                reason: format!("must be in [1, {MAX_ROBOTS}], got {}", self.robots),
            });
        }
        if let Some(s) = self.lidar_noise_stddev
            && !(s.is_finite() && s >= 0.0)
        {
            return Err(ConfigError {
                field: "lidar_noise_stddev".into(),
                reason: format!("must be zero or positive, got {s}"),
            });
        }
        self.imperfect
            .validate()
            .map_err(|(field, reason)| ConfigError {
                field: format!("imperfect.{field}"),
                reason,
            })?;
        Ok(())
    }
}
