//! Episodes: a collision-free start pose and a goal, at least `min_separation` apart, with
//! `clearance` around both, and connected through free space; drawn from a seeded RNG.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::{
    kinematics::Pose2,
    world::{Point2, World},
};

/// One episode's start and goal.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Episode {
    /// Counter: the first episode is 1.
    pub index: u32,
    pub start: Pose2,
    pub goal: Point2,
}

/// Why a start or goal was refused.
#[derive(Debug, PartialEq, thiserror::Error)]
pub enum EpisodeError {
    #[error("{what} ({x}, {y}) is not finite or outside the world bounds")]
    OutOfBounds { what: &'static str, x: f64, y: f64 },
    #[error("{what} ({x}, {y}) is within the robot radius plus clearance of an obstacle")]
    Blocked { what: &'static str, x: f64, y: f64 },
    #[error("the goal cannot be reached from the start through free space")]
    Unreachable,
    #[error("start yaw {0} is not finite")]
    BadYaw(f64),
    #[error("no valid start/goal pair found in {0} tries")]
    Exhausted(u32),
}

const MAX_TRIES: u32 = 10_000;

/// Checks a user-given start and goal against the world.
///
/// # Errors
/// Out of bounds, too close to an obstacle, or not connected.
pub fn validate(world: &World, start: Pose2, goal: Point2) -> Result<(), EpisodeError> {
    if !start.yaw.is_finite() {
        return Err(EpisodeError::BadYaw(start.yaw));
    }
    let clear = world.spec.robot.radius + world.spec.episode.clearance;
    for (what, p) in [("start", [start.x, start.y]), ("goal", goal)] {
        if !(p[0].is_finite() && p[1].is_finite() && world.spec.bounds.contains(p)) {
            return Err(EpisodeError::OutOfBounds {
                what,
                x: p[0],
                y: p[1],
            });
        }
        if world.distance_to_obstacles(p) < clear {
            return Err(EpisodeError::Blocked {
                what,
                x: p[0],
                y: p[1],
            });
        }
    }
    if !world.occupancy().connected([start.x, start.y], goal) {
        return Err(EpisodeError::Unreachable);
    }
    Ok(())
}

/// Draws a valid random start and goal from `rng`.
///
/// # Errors
/// [`EpisodeError::Exhausted`] if a world admits (almost) no valid pair.
pub fn sample(world: &World, rng: &mut impl Rng) -> Result<(Pose2, Point2), EpisodeError> {
    let spec = &world.spec;
    let start_region = spec.start_region.unwrap_or(spec.bounds);
    let goal_region = spec.goal_region.unwrap_or(spec.bounds);
    let uniform = |rng: &mut dyn rand::RngCore, lo: f64, hi: f64| {
        if hi > lo {
            rng.random_range(lo..=hi)
        } else {
            lo
        }
    };
    for _ in 0..MAX_TRIES {
        let start = Pose2 {
            x: uniform(rng, start_region.min[0], start_region.max[0]),
            y: uniform(rng, start_region.min[1], start_region.max[1]),
            yaw: crate::kinematics::wrap_angle(uniform(
                rng,
                spec.episode.start_yaw[0],
                spec.episode.start_yaw[1],
            )),
        };
        let goal = [
            uniform(rng, goal_region.min[0], goal_region.max[0]),
            uniform(rng, goal_region.min[1], goal_region.max[1]),
        ];
        let separation = (start.x - goal[0]).hypot(start.y - goal[1]);
        if separation >= spec.episode.min_separation && validate(world, start, goal).is_ok() {
            return Ok((start, goal));
        }
    }
    Err(EpisodeError::Exhausted(MAX_TRIES))
}

/// The episode that `seed` alone determines (what `ResetEpisode` with `use_seed` gives).
///
/// # Errors
/// As [`sample`].
pub fn sample_seeded(world: &World, seed: u64) -> Result<(Pose2, Point2), EpisodeError> {
    sample(world, &mut ChaCha8Rng::seed_from_u64(seed))
}
