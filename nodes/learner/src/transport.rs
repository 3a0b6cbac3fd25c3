//! Where observations come from and commands go: the simulator library in-process, or
//! ROS 2 topics. Both deliver the same messages, so the episode logic is written once.

use pernav_msgs::{
    geometry_msgs::{Point, Twist},
    nav_msgs::Odometry,
    sensor_msgs::LaserScan,
};
use sim_stub::{
    Simulator, Velocity, World,
    messages::{self, Frames},
};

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

pub trait Transport {
    /// Starts the episode that `episode_seed` determines; returns its first state and goal.
    ///
    /// # Errors
    /// The simulator refused or did not answer.
    fn reset(&mut self, episode_seed: u64) -> Result<(Sensed, Point), TransportError>;

    /// Sends one command and returns the state one control period later.
    ///
    /// # Errors
    /// No fresh observation arrived.
    fn step(&mut self, command: &Twist) -> Result<Sensed, TransportError>;
}

impl<T: Transport + ?Sized> Transport for Box<T> {
    fn reset(&mut self, episode_seed: u64) -> Result<(Sensed, Point), TransportError> {
        (**self).reset(episode_seed)
    }
    fn step(&mut self, command: &Twist) -> Result<Sensed, TransportError> {
        (**self).step(command)
    }
}

/// Why the in-process simulator cannot start.
#[derive(Debug, thiserror::Error)]
pub enum InProcError {
    #[error("world {world:?}: {source}")]
    World {
        world: String,
        source: sim_stub::WorldError,
    },
    #[error("world {world:?} has no valid episode: {source}")]
    Episode {
        world: String,
        source: sim_stub::EpisodeError,
    },
}

/// The sim_stub library linked in: same episodes and messages as over DDS, no DDS.
pub struct InProc {
    sim: Simulator,
    frames: Frames,
    control_period: f64,
}

impl InProc {
    /// # Errors
    /// A world with no valid episode.
    pub fn new(
        world: World,
        physics_rate: f64,
        control_period: f64,
    ) -> Result<Self, sim_stub::EpisodeError> {
        Ok(Self {
            sim: Simulator::new(world, 0, physics_rate)?,
            frames: Frames::default(),
            control_period,
        })
    }

    /// `config.envs` simulators of the configured world (vectorised training).
    ///
    /// # Errors
    /// As [`InProc::for_config`].
    pub fn many_for_config(config: &crate::config::TrainConfig) -> Result<Vec<Self>, InProcError> {
        (0..config.envs.max(1))
            .map(|_| Self::for_config(config))
            .collect()
    }

    /// The world, physics rate and control period a training configuration names.
    ///
    /// # Errors
    /// An unreadable or invalid world file, or a world with no valid episode.
    pub fn for_config(config: &crate::config::TrainConfig) -> Result<Self, InProcError> {
        let world = World::from_file(&sim_stub::world_path(&config.world)).map_err(|source| {
            InProcError::World {
                world: config.world.clone(),
                source,
            }
        })?;
        Self::new(world, config.physics_rate, config.control_period).map_err(|source| {
            InProcError::Episode {
                world: config.world.clone(),
                source,
            }
        })
    }

    fn sense(&mut self) -> Sensed {
        Sensed {
            scan: messages::scan(&mut self.sim, &self.frames, self.control_period as f32),
            odom: messages::odometry(&self.sim, &self.frames),
        }
    }

    pub fn simulator(&self) -> &Simulator {
        &self.sim
    }
}

impl Transport for InProc {
    fn reset(&mut self, episode_seed: u64) -> Result<(Sensed, Point), TransportError> {
        let episode = self
            .sim
            .reset_episode_random(Some(episode_seed))
            .map_err(|e| TransportError::Reset(e.to_string()))?;
        Ok((
            self.sense(),
            Point {
                x: episode.goal[0],
                y: episode.goal[1],
                z: 0.0,
            },
        ))
    }

    fn step(&mut self, command: &Twist) -> Result<Sensed, TransportError> {
        // Non-finite commands cannot come from the action table; the sim would stop the robot.
        let _ = self.sim.set_command(Velocity {
            linear: command.linear.x,
            angular: command.angular.z,
        });
        self.sim.step(self.control_period);
        Ok(self.sense())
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
