//! The sim_stub library linked in: the same episodes and messages as over DDS, without DDS.

use pernav_msgs::geometry_msgs::{Point, Twist};
use sim_stub::{
    Simulator, Velocity, World,
    messages::{self, Frames},
};

use super::{Sensed, Transport, TransportError};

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
    /// Sent and not yet stepped.
    pending: Option<Twist>,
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
            pending: None,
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

    fn send(&mut self, command: &Twist) -> Result<(), TransportError> {
        self.pending = Some(*command);
        Ok(())
    }

    fn receive(&mut self) -> Result<Sensed, TransportError> {
        let command = self
            .pending
            .take()
            .ok_or_else(|| TransportError::Silent("receive without a command sent".into()))?;
        // Non-finite commands cannot come from the action table; the sim would stop the robot.
        let _ = self.sim.set_command(Velocity {
            linear: command.linear.x,
            angular: command.angular.z,
        });
        self.sim.step(self.control_period);
        Ok(self.sense())
    }
}
