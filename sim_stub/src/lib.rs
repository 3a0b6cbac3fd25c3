//! The simulator core behind `sim_stub`: a headless 2-D world (parry2d) with a
//! differential-drive robot and a lidar. The node and the learner's in-process transport
//! both drive [`Simulator`] directly.

pub mod episode;
pub mod kinematics;
pub mod lidar;
pub mod messages;
pub mod sim;
pub mod world;

pub use world::occupancy;

pub use episode::{Episode, EpisodeError};
pub use kinematics::{DriveLimits, Pose2, Velocity};
pub use lidar::{Lidar, LidarSpec};
pub use sim::{NonFiniteCommand, Simulator, StepReport};
pub use world::{World, WorldError, WorldSpec};

/// Directory of the shipped world files (`params/worlds`), for tools and tests.
pub fn worlds_dir() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../params/worlds")
}

/// Resolves a world argument: a path to a YAML file, or the name of a shipped world.
pub fn world_path(name_or_path: &str) -> std::path::PathBuf {
    let p = std::path::Path::new(name_or_path);
    if p.extension().is_some() || p.components().count() > 1 {
        p.to_path_buf()
    } else {
        worlds_dir().join(format!("{name_or_path}.yaml"))
    }
}
