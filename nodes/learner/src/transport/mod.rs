//! Where observations come from and commands go: the simulator library in-process
//! ([`inproc`]), or ROS 2 topics ([`ros2`]). Both deliver the same messages, so the episode
//! logic is written once.

use pernav_msgs::{
    geometry_msgs::{Point, Twist},
    nav_msgs::Odometry,
    sensor_msgs::LaserScan,
};
pub mod apex;
mod connect;
pub mod guard;
pub mod inproc;
pub mod record;
pub mod ros2;
pub mod route_topics;
pub mod sim_tick;
pub mod tf;

pub use connect::{ConnectError, connect};
pub use inproc::{InProc, InProcError};

/// The error of creating a middleware entity: `what` it was, and why.
pub(crate) fn create<E: std::fmt::Debug>(what: &str) -> impl Fn(E) -> TransportError + '_ {
    move |e| TransportError::Reset(format!("creating {what}: {e:?}"))
}

/// A transport failure the loop can report or retry.
#[derive(Debug, thiserror::Error)]
pub enum TransportError {
    #[error("episode reset failed: {0}")]
    Reset(String),
    #[error("no observation: {0}")]
    Silent(String),
    /// Sim time went backwards: the simulator restarted and this episode is gone.
    #[error("the simulator restarted mid-episode")]
    Restarted,
    /// The episode cannot go on as it was (realtime data went stale); run it again.
    #[error("episode interrupted: {0}")]
    Interrupted(String),
    /// The route cannot be planned: a bad map or plan, or a frame the TF tree does not reach.
    #[error("route: {0}")]
    Route(String),
    /// Another node started a new episode (a new goal on `goal_pose`): the state and goal
    /// it starts from.
    #[error("another node started a new episode")]
    EpisodeChanged(Box<(Sensed, Point)>),
}

/// What one state of the robot looks like to the learner.
#[derive(Clone, Debug)]
pub struct Sensed {
    pub scan: LaserScan,
    pub odom: Odometry,
}

/// A map or a plan as a transport last received it, with where its frame sits relative
/// to odom (`p_frame = frame_from_odom · p_odom`).
#[derive(Clone, Debug)]
pub struct Located<T> {
    /// Counts up with every new map or plan the transport received.
    pub version: u64,
    pub value: std::sync::Arc<T>,
    pub frame_from_odom: crate::env::Frame,
}

pub trait Transport {
    /// Starts the episode that `episode_seed` determines; returns its first state and goal.
    ///
    /// # Errors
    /// The simulator refused or did not answer.
    fn reset(&mut self, episode_seed: u64) -> Result<(Sensed, Point), TransportError>;

    /// Sends one command; [`Transport::receive`] returns what it did. Apart, so that N
    /// robots' commands can all be on their way before the first answer is awaited.
    ///
    /// # Errors
    /// The command cannot be sent.
    fn send(&mut self, command: &Twist) -> Result<(), TransportError>;

    /// The state one control period after the command last sent.
    ///
    /// # Errors
    /// No fresh observation arrived, or no command was sent.
    fn receive(&mut self) -> Result<Sensed, TransportError>;

    /// Where the world's moving obstacles are now: ground truth for figures, never an
    /// input to a policy (in-process only; empty elsewhere).
    fn movers(&self) -> Vec<[f64; 2]> {
        Vec::new()
    }

    /// The newest map to plan the route on (`route.source: map`), `None` until one came.
    ///
    /// # Errors
    /// This transport has no map, the map is invalid, or its frame is not connected to
    /// odom.
    fn map(&mut self) -> Result<Option<Located<sim_stub::world::OccupancyMap>>, TransportError> {
        Err(TransportError::Route("this transport has no /map".into()))
    }

    /// The newest planned path (`route.source: plan`), `None` until one came.
    ///
    /// # Errors
    /// This transport has no plan, the plan is invalid, or its frame is not connected to
    /// odom.
    fn plan(&mut self) -> Result<Option<Located<crate::env::PlannedPath>>, TransportError> {
        Err(TransportError::Route(
            "this transport has no /plan (in-process, use route.source `world` or `map`)".into(),
        ))
    }

    /// The simulator itself, when it runs in this process (for recording what a viewer
    /// would see: obstacles and movers). Never an input to a policy.
    fn simulator(&self) -> Option<&sim_stub::Simulator> {
        None
    }

    /// The episode in flight ended (`goal`, `collision`, `timeout`): a recording marks it.
    fn ended(&mut self, outcome: &str) {
        let _ = outcome;
    }

    /// Sends one command and returns the state one control period later.
    ///
    /// # Errors
    /// As [`Transport::send`] and [`Transport::receive`].
    fn step(&mut self, command: &Twist) -> Result<Sensed, TransportError> {
        self.send(command)?;
        self.receive()
    }
}

impl<T: Transport + ?Sized> Transport for Box<T> {
    fn reset(&mut self, episode_seed: u64) -> Result<(Sensed, Point), TransportError> {
        (**self).reset(episode_seed)
    }
    fn send(&mut self, command: &Twist) -> Result<(), TransportError> {
        (**self).send(command)
    }
    fn receive(&mut self) -> Result<Sensed, TransportError> {
        (**self).receive()
    }
    fn map(&mut self) -> Result<Option<Located<sim_stub::world::OccupancyMap>>, TransportError> {
        (**self).map()
    }
    fn plan(&mut self) -> Result<Option<Located<crate::env::PlannedPath>>, TransportError> {
        (**self).plan()
    }
    fn movers(&self) -> Vec<[f64; 2]> {
        (**self).movers()
    }
    fn simulator(&self) -> Option<&sim_stub::Simulator> {
        (**self).simulator()
    }
    fn ended(&mut self, outcome: &str) {
        (**self).ended(outcome);
    }
}

/// Seed of episode `index` of a run seeded `seed` (SplitMix64, so nearby seeds differ).
pub fn episode_seed(seed: u64, index: u64) -> u64 {
    let mut z = seed
        ^ index
            .wrapping_mul(0x9e37_79b9_7f4a_7c15)
            .wrapping_add(0x2545_f491_4f6c_dd1d);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}
