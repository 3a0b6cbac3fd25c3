//! The route's inputs over ROS 2, as a Nav2 stack provides them: `/map` (map_server,
//! slam_toolbox: reliable, transient local), `/plan` (Nav2's planner server) and the TF
//! tree (`/tf`, `/tf_static`) that places their frame relative to odom. Shared by the
//! ROS 2 transport (train, eval) and by `drive`; never blocks.

use std::sync::Arc;

use pernav_msgs::{
    nav_msgs::{OccupancyGrid, Path},
    sensor_msgs::LaserScan,
    tf2_msgs::TFMessage,
};
use pernav_node::middleware::{self, Subscription};
use pernav_node::{
    NameResolver,
    ros::{self, MAP, RELIABLE_SUBSCRIBER, TF},
};
use sim_stub::world::OccupancyMap;

use super::{Located, TransportError, create, tf::TfTree};
use crate::env::{Frame, PlannedPath, RouteSource};

/// The newest sample of a topic, validated: its version, the value or why not, its frame.
type Newest<T> = Option<(u64, Result<Arc<T>, String>, String)>;

pub struct RouteTopics {
    maps: Option<Subscription<OccupancyGrid>>,
    plans: Option<Subscription<Path>>,
    tf: Subscription<TFMessage>,
    tf_static: Subscription<TFMessage>,
    tree: TfTree,
    /// With the frame each came in.
    map: Newest<OccupancyMap>,
    plan: Newest<PlannedPath>,
    /// A path given by a `follow_path` goal: followed instead of `/plan` while it is set.
    followed: Newest<PlannedPath>,
    versions: u64,
    /// The newest map's stamp, nanoseconds.
    map_stamp: i64,
    /// Transforms refused as unusable (counted, logged once).
    refused_tf: usize,
}

impl RouteTopics {
    /// Subscribes what `source` needs (nothing but TF for `world`).
    ///
    /// # Errors
    /// DDS refused an entity or a name is invalid.
    pub fn new(
        node: &mut middleware::Node,
        names: &NameResolver,
        source: RouteSource,
    ) -> Result<Self, TransportError> {
        let maps = (source == RouteSource::Map)
            .then(|| ros::subscription(node, names, "map", MAP).map_err(create("map")))
            .transpose()?;
        let plans = (source == RouteSource::Plan)
            .then(|| {
                ros::subscription(node, names, "plan", RELIABLE_SUBSCRIBER).map_err(create("plan"))
            })
            .transpose()?;
        Ok(Self {
            maps,
            plans,
            tf: ros::subscription(node, names, "tf", TF).map_err(create("tf"))?,
            tf_static: ros::subscription(node, names, "tf_static", MAP)
                .map_err(create("tf_static"))?,
            tree: TfTree::default(),
            map: None,
            plan: None,
            followed: None,
            versions: 0,
            map_stamp: i64::MIN,
            refused_tf: 0,
        })
    }

    /// Takes everything that arrived.
    pub fn poll(&mut self) {
        for sub in [&self.tf_static, &self.tf] {
            while let Ok(Some((m, _))) = sub.take() {
                let refused = self.tree.insert(&m);
                if refused > 0 && self.refused_tf == 0 {
                    tracing::warn!(
                        "tf: {refused} unusable transforms ignored (non-finite or unnamed frames)"
                    );
                }
                self.refused_tf += refused;
            }
        }
        if let Some(maps) = &self.maps {
            while let Ok(Some((grid, _))) = maps.take() {
                self.versions += 1;
                self.map_stamp = grid.header.stamp.to_nanos();
                let frame = grid.header.frame_id.clone();
                let map = OccupancyMap::from_msg(&grid)
                    .map(Arc::new)
                    .map_err(|e| e.to_string());
                if let Err(e) = &map {
                    tracing::warn!("/map refused: {e}");
                } else {
                    tracing::info!(
                        width = grid.info.width,
                        height = grid.info.height,
                        resolution = grid.info.resolution,
                        "new map"
                    );
                }
                self.map = Some((self.versions, map, frame));
            }
        }
        if let Some(plans) = &self.plans {
            while let Ok(Some((path, _))) = plans.take() {
                self.versions += 1;
                let frame = path.header.frame_id.clone();
                let plan = PlannedPath::from_msg(&path)
                    .map(Arc::new)
                    .map_err(|e| e.to_string());
                if let Err(e) = &plan {
                    tracing::warn!("/plan refused: {e}");
                }
                self.plan = Some((self.versions, plan, frame));
            }
        }
    }

    /// The newest map, placed relative to `odom_frame`.
    ///
    /// # Errors
    /// The map was invalid, or its frame is not connected to odom.
    pub fn map(
        &mut self,
        odom_frame: &str,
    ) -> Result<Option<Located<OccupancyMap>>, TransportError> {
        self.map_since(odom_frame, i64::MIN)
    }

    /// The newest map if it is stamped at or after `not_before` (nanoseconds): a simulator
    /// that draws a new world each episode stamps its map with the episode's start.
    ///
    /// # Errors
    /// As [`RouteTopics::map`].
    pub fn map_since(
        &mut self,
        odom_frame: &str,
        not_before: i64,
    ) -> Result<Option<Located<OccupancyMap>>, TransportError> {
        self.poll();
        if self.map_stamp < not_before {
            return Ok(None);
        }
        Self::located(&self.map, &self.tree, odom_frame)
    }

    /// The newest plan, placed relative to `odom_frame`.
    ///
    /// # Errors
    /// The plan was invalid, or its frame is not connected to odom.
    pub fn plan(
        &mut self,
        odom_frame: &str,
    ) -> Result<Option<Located<PlannedPath>>, TransportError> {
        self.poll();
        if self.followed.is_some() {
            return Self::located(&self.followed, &self.tree, odom_frame);
        }
        Self::located(&self.plan, &self.tree, odom_frame)
    }

    /// Follows `path` (a `follow_path` goal's) instead of `/plan`, as a new plan; `None`
    /// goes back to `/plan`.
    ///
    /// # Errors
    /// The path is not one to follow (empty, not finite, no frame), naming the field.
    pub fn follow(&mut self, path: Option<&Path>) -> Result<(), String> {
        let Some(path) = path else {
            self.followed = None;
            return Ok(());
        };
        let plan = PlannedPath::from_msg(path).map_err(|e| e.to_string())?;
        self.versions += 1;
        self.followed = Some((
            self.versions,
            Ok(Arc::new(plan)),
            path.header.frame_id.clone(),
        ));
        Ok(())
    }

    /// A point given in `frame` (a goal from RViz, in `map`), in the odom frame.
    ///
    /// # Errors
    /// TF is published but does not connect `frame` to odom.
    pub fn to_odom(
        &mut self,
        frame: &str,
        p: pernav_msgs::geometry_msgs::Point,
        odom_frame: &str,
    ) -> Result<pernav_msgs::geometry_msgs::Point, TransportError> {
        if frame.is_empty() {
            return Ok(p);
        }
        self.poll();
        let [x, y] = frame_from_odom(&self.tree, frame, odom_frame)?
            .inverse()
            .apply([p.x, p.y]);
        Ok(pernav_msgs::geometry_msgs::Point { x, y, z: p.z })
    }

    /// Where the scan's frame sits in the robot's base frame (`base_footprint` →
    /// `base_scan`, from `/tf_static` as robot_state_publisher publishes a URDF's fixed
    /// joints, or `/tf`): `None` when TF does not say, and the scan is taken as centred.
    pub fn base_from_scan(&mut self, base_frame: &str, scan_frame: &str) -> Option<Frame> {
        let (base, scan) = (
            base_frame.trim_start_matches('/'),
            scan_frame.trim_start_matches('/'),
        );
        if base.is_empty() || scan.is_empty() {
            return None;
        }
        self.lookup(base, scan)
    }

    /// Every beam of `scan` measured from the base's centre, where TF says the lidar sits (as
    /// it came when TF does not say), before the observation, the collision rule, the shield
    /// or A* + DWA see it. The mount used, if any.
    pub fn place_scan(&mut self, scan: &mut LaserScan, base_frame: &str) -> Option<Frame> {
        let mount = self.base_from_scan(base_frame, &scan.header.frame_id)?;
        crate::env::scan_frame::to_base_frame(scan, &mount, base_frame);
        Some(mount)
    }

    /// `target_from_source` from TF, as heard so far.
    pub fn lookup(&mut self, target: &str, source: &str) -> Option<Frame> {
        if target.trim_start_matches('/') == source.trim_start_matches('/') {
            return Some(Frame::IDENTITY);
        }
        self.poll();
        self.tree.lookup(target, source)
    }

    fn located<T>(
        newest: &Newest<T>,
        tree: &TfTree,
        odom_frame: &str,
    ) -> Result<Option<Located<T>>, TransportError> {
        let Some((version, value, frame)) = newest else {
            return Ok(None);
        };
        let value = value.clone().map_err(TransportError::Route)?;
        let frame_from_odom = frame_from_odom(tree, frame, odom_frame)?;
        Ok(Some(Located {
            version: *version,
            value,
            frame_from_odom,
        }))
    }
}

/// How a frame TF does not reach is told apart from other reasons a route cannot be had
/// (an action goal ends with Nav2's `TF_ERROR` for it).
pub const NO_TRANSFORM: &str = "the TF tree has no transform";

/// Where odom sits in `frame`: from the TF tree; the identity when `frame` is odom, or
/// when nobody publishes TF at all (a simulator whose odometry is its map).
///
/// # Errors
/// TF is published but does not connect `frame` to odom.
fn frame_from_odom(tree: &TfTree, frame: &str, odom_frame: &str) -> Result<Frame, TransportError> {
    if frame.trim_start_matches('/') == odom_frame.trim_start_matches('/') || tree.is_empty() {
        return Ok(Frame::IDENTITY);
    }
    tree.lookup(frame, odom_frame).ok_or_else(|| {
        TransportError::Route(format!(
            "header.frame_id {frame:?}: {NO_TRANSFORM} from {frame:?} to {odom_frame:?} \
             (publish {frame} → {odom_frame} on /tf or /tf_static)"
        ))
    })
}
