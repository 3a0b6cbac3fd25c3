//! The simulator core behind `sim_stub`: a headless 2-D world (parry2d) with a
//! differential-drive robot and a lidar. The node and the learner's in-process transport
//! both drive [`Simulator`] directly.

pub mod config;
pub mod episode;
pub mod imperfect;
pub mod kinematics;
pub mod lidar;
pub mod messages;
pub mod movers;
pub mod sim;
pub mod social_force;
pub mod world;

pub use world::occupancy;

pub use episode::{Episode, EpisodeError};
pub use kinematics::{DriveLimits, Pose2, Velocity};
pub use lidar::{Lidar, LidarSpec};
pub use sim::{NonFiniteCommand, Simulator, StepReport};
pub use world::{World, WorldError, WorldSpec};

/// The shipped worlds (`params/worlds/*.yaml`), compiled in so that an installed or copied
/// binary finds them without the source tree.
pub const SHIPPED_WORLDS: [(&str, &str); 4] = [
    ("empty", include_str!("../../params/worlds/empty.yaml")),
    (
        "corridor",
        include_str!("../../params/worlds/corridor.yaml"),
    ),
    ("paper", include_str!("../../params/worlds/paper.yaml")),
    (
        "deadzones",
        include_str!("../../params/worlds/deadzones.yaml"),
    ),
];

/// The YAML of a shipped world, by name.
pub fn shipped_world(name: &str) -> Option<&'static str> {
    SHIPPED_WORLDS
        .iter()
        .find(|(n, _)| *n == name)
        .map(|(_, text)| *text)
}
