//! The sim_stub library linked in: the same episodes and messages as over DDS, without DDS.

use pernav_msgs::geometry_msgs::{Point, Twist};
use sim_stub::{
    Simulator, Velocity, World,
    messages::{self, Frames},
};

use super::{Located, Sensed, Transport, TransportError};
use crate::env::Frame;
use sim_stub::world::OccupancyMap;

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
    /// The world as sim_stub publishes it on `/map`, built on first use and again for each
    /// new world, with its version.
    map: Option<(u64, std::sync::Arc<OccupancyMap>)>,
    /// The name of the world `map` was built for.
    map_world: String,
    /// Applied to each scan in the lidar's frame, before it is placed in the base frame.
    scan_filter: crate::env::ScanFilter,
}

impl InProc {
    /// # Errors
    /// A world with no valid episode.
    pub fn new(
        world: World,
        physics_rate: f64,
        control_period: f64,
    ) -> Result<Self, sim_stub::EpisodeError> {
        let source = sim_stub::world::WorldSource::Fixed(Box::new(world));
        Self::from_source(source, physics_rate, control_period)
    }

    /// A fixed world, or a new world of a family each episode (`gen:<family>`).
    ///
    /// # Errors
    /// A world with no valid episode.
    pub fn from_source(
        source: sim_stub::world::WorldSource,
        physics_rate: f64,
        control_period: f64,
    ) -> Result<Self, sim_stub::EpisodeError> {
        Ok(Self {
            sim: Simulator::from_source(source, 0, physics_rate)?,
            frames: Frames::default(),
            control_period,
            pending: None,
            map: None,
            map_world: String::new(),
            scan_filter: crate::env::ScanFilter::default(),
        })
    }

    /// The scan in the base frame (the simulator knows its lidar's mount as a robot's TF
    /// tells it over ROS 2), and the odometry.
    fn sense(&mut self) -> Sensed {
        let mut scan = messages::scan(&mut self.sim, &self.frames, self.control_period as f32);
        let [x, y, _, yaw] = self.sim.lidar().spec.mount;
        let base_from_scan = Frame { x, y, yaw };
        self.scan_filter.apply(&mut scan);
        crate::env::scan_frame::to_base_frame(&mut scan, &base_from_scan, &self.frames.base);
        Sensed {
            scan,
            odom: messages::odometry(&self.sim, &self.frames),
        }
    }

    /// Puts the simulated lidar at `mount` (`[x, y, z, yaw]`, validated by the caller).
    pub fn set_lidar_mount(&mut self, mount: [f64; 4]) {
        self.sim.set_lidar_mount(mount);
    }

    pub fn simulator(&self) -> &Simulator {
        &self.sim
    }

    /// The median each scan takes over neighbouring beams (validated by the caller).
    pub fn set_scan_filter(&mut self, filter: crate::env::ScanFilter) {
        self.scan_filter = filter;
    }

    /// The simulator's imperfections, latency counted in this transport's control period.
    pub fn set_imperfections(&mut self, imperfect: sim_stub::imperfect::Imperfections) {
        self.sim.set_imperfections(imperfect, self.control_period);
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

    /// The world rasterised and sent through the OccupancyGrid message exactly as
    /// sim_stub publishes it (the resolution goes through f32), so a policy planned on it
    /// here sees the waypoints it will see on `/map`. Map and odom coincide.
    fn movers(&self) -> Vec<[f64; 2]> {
        self.sim.movers().iter().map(|m| m.position()).collect()
    }

    fn map(&mut self) -> Result<Option<Located<OccupancyMap>>, TransportError> {
        let world = self.sim.world();
        if self.map.is_none() || self.map_world != world.spec.name {
            let grid = OccupancyMap::of_world(world, sim_stub::world::map::RESOLUTION)
                .to_msg(Default::default());
            // Valid for every world that loads, but a huge one can exceed the map limits.
            let map = OccupancyMap::from_msg(&grid)
                .map_err(|e| TransportError::Route(format!("the world's map: {e}")))?;
            let version = self.map.as_ref().map_or(0, |(v, _)| v + 1);
            self.map = Some((version, std::sync::Arc::new(map)));
            self.map_world.clone_from(&world.spec.name);
        }
        let (version, map) = self.map.as_ref().expect("built above");
        Ok(Some(Located {
            version: *version,
            value: map.clone(),
            frame_from_odom: Frame::IDENTITY,
        }))
    }

    fn simulator(&self) -> Option<&Simulator> {
        Some(&self.sim)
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
