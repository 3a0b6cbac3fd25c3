//! A run's environments from its configuration: in-process simulators, robots over ROS 2,
//! each recorded when the run records.

use sim_stub::world::WorldSource;

use super::{InProc, InProcError, Transport, TransportError, record, ros2};
use crate::config::{TrainConfig, TransportKind};

/// Why the environments of a run cannot be reached.
#[derive(Debug, thiserror::Error)]
pub enum ConnectError {
    #[error(transparent)]
    InProc(#[from] InProcError),
    #[error("over ROS 2: {0}")]
    Ros2(#[from] TransportError),
    #[error(
        "transport `actors` is for `learner train` (transitions from `learner actor` processes); use inproc or ros2"
    )]
    Actors,
}

/// `config.envs` in-process simulators, or `config.ros2.robots` robots over ROS 2 (each
/// waiting for a new map only when its simulator says the episode has one), each recorded to
/// `tap` when it is on (over ROS 2 the recording then reads `/map` too, whatever the route's
/// source, so that a replay has the map).
///
/// # Errors
/// A world that cannot be loaded, a participant that cannot start, or `actors`.
pub fn connect(
    domain: u16,
    names: &pernav_node::NameResolver,
    config: &TrainConfig,
    kind: TransportKind,
    tap: &pernav_node::Tap,
) -> Result<Vec<Box<dyn Transport>>, ConnectError> {
    let envs = connect_bare(domain, names, config, kind, tap.is_on())?;
    if !tap.is_on() {
        return Ok(envs);
    }
    let n = envs.len();
    Ok(envs
        .into_iter()
        .enumerate()
        .map(|(i, env)| {
            Box::new(record::Recording::new(env, tap.clone(), i, n)) as Box<dyn Transport>
        })
        .collect())
}

fn connect_bare(
    domain: u16,
    names: &pernav_node::NameResolver,
    config: &TrainConfig,
    kind: TransportKind,
    read_map: bool,
) -> Result<Vec<Box<dyn Transport>>, ConnectError> {
    Ok(match kind {
        TransportKind::Inproc => config
            .inproc_envs()?
            .into_iter()
            .map(|env| Box::new(env) as Box<dyn Transport>)
            .collect(),
        TransportKind::Ros2 => {
            if config.envs > 1 {
                tracing::info!(
                    envs = config.envs,
                    robots = config.ros2.robots,
                    "over ROS 2 `ros2.robots` robots are driven; `envs` applies in-process only"
                );
            }
            ros2::Ros2::fleet(
                domain,
                names,
                config.ros2_config(),
                config.control_period,
                config.observation.sectors,
                // Only which topics are read: the route is planned per `config.route`.
                if read_map && config.route.source == crate::env::RouteSource::World {
                    crate::env::RouteSource::Map
                } else {
                    config.route.source
                },
            )?
            .into_iter()
            .map(|robot| Box::new(robot) as Box<dyn Transport>)
            .collect()
        }
        TransportKind::Actors => return Err(ConnectError::Actors),
    })
}

impl TrainConfig {
    /// The world file's static map, for the tracker where `envs` run no simulator of their
    /// own (`None`: nothing tracks movers, every environment is in-process and its
    /// simulator's world serves, or the world is not a loadable file). Read only where it is
    /// needed: in-process, validation starts an evaluation every few episodes.
    pub fn movers_map<T: Transport>(&self, envs: &[T]) -> Option<sim_stub::World> {
        if !self.tracks_movers() || envs.iter().all(|e| e.simulator().is_some()) {
            return None;
        }
        sim_stub::World::load(&self.world).ok()
    }
    /// The in-process simulator of the configured world, physics rate and control period.
    ///
    /// # Errors
    /// An unreadable or invalid world file, or a world with no valid episode.
    pub fn inproc(&self) -> Result<InProc, InProcError> {
        let world = WorldSource::load(&self.world).map_err(|source| InProcError::World {
            world: self.world.clone(),
            source,
        })?;
        let mut env = InProc::from_source(world, self.physics_rate, self.control_period).map_err(
            |source| InProcError::Episode {
                world: self.world.clone(),
                source,
            },
        )?;
        if !self.imperfect.is_perfect() {
            env.set_imperfections(self.imperfect.clone());
        }
        if let Some(mount) = self.lidar_mount {
            env.set_lidar_mount(mount);
        }
        env.set_scan_filter(self.scan_filter.clone());
        let simulated = &env.simulator().world().spec.robot.limits;
        if *simulated != self.drive {
            tracing::warn!(
                world = %self.world,
                "the world's robot drives with other limits than the learner predicts \
                 (parameter `drive`): {simulated:?} against {:?}",
                self.drive
            );
        }
        Ok(env)
    }

    /// `envs` in-process simulators (vectorised training).
    ///
    /// # Errors
    /// As [`TrainConfig::inproc`].
    pub fn inproc_envs(&self) -> Result<Vec<InProc>, InProcError> {
        (0..self.envs.max(1)).map(|_| self.inproc()).collect()
    }
}
