//! The global planner beside the policy: plans each episode's route from the source
//! `route.source` names (the world file, the transport's `/map`, or its `/plan`), and
//! plans again when a new map or plan arrives mid-episode.

use std::{
    sync::{Arc, Mutex, PoisonError},
    time::{Duration, Instant},
};

use pernav_msgs::geometry_msgs::Point;
use sim_stub::world::{OccupancyMap, map::Cell};

use crate::{
    config::TrainConfig,
    env::{Frame, FreeSpace, PathClearance, Route, RouteConfig, RouteSource},
    transport::{Located, Transport, TransportError},
};

/// A route with what it was planned on (to tell when to plan again).
#[derive(Clone, Debug)]
pub struct Planned {
    pub route: Route,
    /// The map's or plan's version (`None`: the world file, which never changes).
    pub version: Option<u64>,
}

pub struct RoutePlanner {
    config: RouteConfig,
    clearance: PathClearance,
    /// Whether the observation or the reward uses a route at all.
    needed: bool,
    /// `world`: the world file's free space.
    world: Option<FreeSpace>,
    /// `map`: the free space of the last map planned on (the N environments of a run
    /// share one world, so one entry serves them all). `Arc`, so a planner can move to
    /// another thread with its world (pernav_gym's vector steps worlds on several), and a
    /// Mutex, so Python may drop a pernav_gym environment on any thread.
    cache: Mutex<Option<(Arc<OccupancyMap>, Arc<FreeSpace>)>>,
}

impl RoutePlanner {
    /// # Errors
    /// `route.source: world` and the world file cannot be read.
    pub fn new(config: &TrainConfig) -> Result<Self, String> {
        Ok(Self {
            config: config.route.clone(),
            clearance: config.path_clearance(),
            needed: config.needs_route(),
            world: config.free_space()?,
            cache: Mutex::new(None),
        })
    }

    /// A planner that plans nothing: straight-line progress, no waypoint.
    pub fn none() -> Self {
        Self {
            config: RouteConfig::default(),
            clearance: PathClearance {
                blocked: 0.0,
                inflation: 0.0,
                weight: 0.0,
            },
            needed: false,
            world: None,
            cache: Mutex::new(None),
        }
    }

    /// The route from `start` to `goal` (odom frame) on what the transport has now,
    /// waiting for a first map or plan; `None` when nothing needs a route.
    ///
    /// # Errors
    /// The map or plan is invalid, out of reach of the TF tree, or has start or goal in a
    /// cell that is not free.
    pub fn plan(
        &self,
        transport: &mut dyn Transport,
        start: Point,
        goal: Point,
    ) -> Result<Option<Planned>, TransportError> {
        if !self.needed {
            return Ok(None);
        }
        match self.config.source {
            RouteSource::World => Ok(self.on_world(goal)),
            RouteSource::Map => {
                let map = self.wait("map", || transport.map())?;
                self.on_map(&map, start, goal).map(Some)
            }
            RouteSource::Plan => {
                let tolerance = self.config.plan_goal_tolerance;
                let plan = self.wait("plan", || {
                    Ok(transport.plan()?.filter(|p| ends_near(p, goal, tolerance)))
                })?;
                Ok(self.on_plan(&plan, goal))
            }
        }
    }

    /// Whether the observation or the reward uses a route at all.
    pub fn needed(&self) -> bool {
        self.needed
    }

    pub fn source(&self) -> RouteSource {
        self.config.source
    }

    /// The route on the world file's geometry (`None` unless `route.source: world`).
    pub fn on_world(&self, goal: Point) -> Option<Planned> {
        self.world.as_ref().map(|space| Planned {
            route: Route::field(space.field([goal.x, goal.y])),
            version: None,
        })
    }

    /// Whether `p` (odom) is in the world file's free space, where the robot can stand
    /// (`None`: the route is not the world file's).
    pub fn world_free(&self, p: Point) -> Option<bool> {
        self.world.as_ref().map(|space| space.is_free([p.x, p.y]))
    }

    /// The route along `plan`, `None` when it does not lead to `goal`.
    pub fn on_plan(&self, plan: &Located<crate::env::PlannedPath>, goal: Point) -> Option<Planned> {
        ends_near(plan, goal, self.config.plan_goal_tolerance).then(|| Planned {
            route: Route::path_in((*plan.value).clone(), plan.frame_from_odom),
            version: Some(plan.version),
        })
    }

    /// Plans again when the transport has a newer map or plan, and follows a new
    /// map → odom; a plan for another goal is not taken.
    ///
    /// # Errors
    /// As [`RoutePlanner::plan`].
    pub fn refresh(
        &self,
        transport: &mut dyn Transport,
        planned: &mut Planned,
        position: Point,
        goal: Point,
    ) -> Result<(), TransportError> {
        // A bad new map or plan (refused and logged where it arrived), or a TF gap, leaves
        // the current route in place.
        let keep = |e: TransportError| match e {
            TransportError::Route(why) => {
                tracing::debug!("keeping the current route: {why}");
                Ok(())
            }
            e => Err(e),
        };
        match self.config.source {
            RouteSource::World => Ok(()),
            RouteSource::Map => match transport.map() {
                Ok(Some(map)) if Some(map.version) == planned.version => {
                    planned.route.relocate(grid_from_odom(&map));
                    Ok(())
                }
                Ok(Some(map)) => match self.on_map(&map, position, goal) {
                    Ok(p) => {
                        *planned = p;
                        Ok(())
                    }
                    Err(e) => keep(e),
                },
                Ok(None) => Ok(()),
                Err(e) => keep(e),
            },
            RouteSource::Plan => match transport.plan() {
                Ok(Some(plan)) if Some(plan.version) == planned.version => {
                    planned.route.relocate(plan.frame_from_odom);
                    Ok(())
                }
                Ok(Some(plan)) => {
                    if let Some(p) = self.on_plan(&plan, goal) {
                        *planned = p;
                    }
                    Ok(())
                }
                Ok(None) => Ok(()),
                Err(e) => keep(e),
            },
        }
    }

    /// Polls `get` until it has something, warning every `wait_warn_every` seconds.
    fn wait<T>(
        &self,
        what: &str,
        mut get: impl FnMut() -> Result<Option<T>, TransportError>,
    ) -> Result<T, TransportError> {
        let every = Duration::from_secs_f64(self.config.wait_warn_every);
        let mut warn_at = Instant::now() + every;
        loop {
            // A bad map or plan, or a frame TF does not reach yet, is waited out (another
            // may come) and said every `wait_warn_every` seconds.
            let why = match get() {
                Ok(Some(value)) => return Ok(value),
                Ok(None) => {
                    format!("waiting for a {what} to plan the route on (route.source: {what})")
                }
                Err(TransportError::Route(e)) => format!("waiting for a usable {what}: {e}"),
                Err(e) => return Err(e),
            };
            if Instant::now() >= warn_at {
                tracing::warn!("{why}");
                warn_at = Instant::now() + every;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
    }

    /// The route on `map` from `start` to `goal`, both of which must lie in free cells.
    ///
    /// # Errors
    /// Start or goal in an occupied or unknown cell.
    pub fn on_map(
        &self,
        map: &Located<OccupancyMap>,
        start: Point,
        goal: Point,
    ) -> Result<Planned, TransportError> {
        let grid_from_odom = grid_from_odom(map);
        for (what, p) in [("start", start), ("goal", goal)] {
            let q = map.frame_from_odom.apply([p.x, p.y]);
            let (i, j) = map.value.cell_of(q);
            match map.value.cell(i, j) {
                Cell::Free => {}
                cell => {
                    return Err(TransportError::Route(format!(
                        "the {what} ({:.3}, {:.3}) lies in a{} cell of the map (frame {:?}, \
                         cell ({i}, {j}))",
                        q[0],
                        q[1],
                        if cell == Cell::Occupied {
                            "n occupied"
                        } else {
                            "n unknown"
                        },
                        map.value.frame_id
                    )));
                }
            }
        }
        let space = self.space(&map.value);
        let g = grid_from_odom.apply([goal.x, goal.y]);
        Ok(Planned {
            route: Route::field_in(space.field(g), grid_from_odom),
            version: Some(map.version),
        })
    }

    fn space(&self, map: &Arc<OccupancyMap>) -> Arc<FreeSpace> {
        let mut cache = self.cache.lock().unwrap_or_else(PoisonError::into_inner);
        if let Some((m, space)) = cache.as_ref()
            && (Arc::ptr_eq(m, map) || **m == **map)
        {
            return space.clone();
        }
        let space = Arc::new(FreeSpace::from_map(map, self.clearance));
        *cache = Some((map.clone(), space.clone()));
        space
    }
}

/// The map's grid axes from odom: grid_from_map ∘ map_from_odom.
pub fn grid_from_odom(map: &Located<OccupancyMap>) -> Frame {
    let o = map.value.origin;
    let map_from_grid = Frame {
        x: o[0],
        y: o[1],
        yaw: o[2],
    };
    map_from_grid.inverse().then_after(&map.frame_from_odom)
}

/// Whether a plan leads to `goal` (odom frame), within `tolerance` metres.
fn ends_near(plan: &Located<crate::env::PlannedPath>, goal: Point, tolerance: f64) -> bool {
    let g = plan.frame_from_odom.apply([goal.x, goal.y]);
    let end = plan.value.end();
    (end[0] - g[0]).hypot(end[1] - g[1]) <= tolerance
}
