//! The global route a local policy follows: a cost field planned on a grid (the world's
//! geometry or an OccupancyGrid from `/map`), or a path someone else planned (Nav2's
//! `/plan`). Either answers the two questions the observation and the reward ask — how far
//! is the goal along the route, and where is the carrot `lookahead` metres on — for a
//! robot position in the odom frame, so the policy never sees which one it is.

use pernav_msgs::{geometry_msgs::Pose, nav_msgs::Path};
use serde::{Deserialize, Serialize};
use sim_stub::Pose2;

use super::DistanceField;

/// Where the route is planned.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum RouteSource {
    /// On the world file's geometry (in-process, or a simulator serving that world).
    #[default]
    World,
    /// On the nav_msgs/OccupancyGrid of `/map` (map_server, slam_toolbox, sim_stub), or
    /// in-process on the world rasterised the way sim_stub publishes it.
    Map,
    /// Along the nav_msgs/Path of `/plan` (Nav2's planner server).
    Plan,
}

/// The route parameters (`route.*`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RouteConfig {
    /// `world`, `map` or `plan`.
    pub source: RouteSource,
    /// `plan`: a path counts for the current goal when it ends within this of it, metres
    /// (an older plan, for the previous goal, is not followed).
    pub plan_goal_tolerance: f64,
    /// Seconds to wait for a map or a plan before warning again.
    pub wait_warn_every: f64,
}

impl Default for RouteConfig {
    fn default() -> Self {
        Self {
            source: RouteSource::World,
            plan_goal_tolerance: 0.5,
            wait_warn_every: 5.0,
        }
    }
}

/// A planar rigid transform `p ↦ R(yaw)·p + t`: where one frame sits in another.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Frame {
    pub x: f64,
    pub y: f64,
    pub yaw: f64,
}

impl Frame {
    pub const IDENTITY: Self = Self {
        x: 0.0,
        y: 0.0,
        yaw: 0.0,
    };

    /// The child frame of a `geometry_msgs/Pose`-like transform, in its parent.
    pub fn of_pose(pose: &Pose) -> Self {
        Self {
            x: pose.position.x,
            y: pose.position.y,
            yaw: pose.orientation.yaw(),
        }
    }

    pub fn of_pose2(p: Pose2) -> Self {
        Self {
            x: p.x,
            y: p.y,
            yaw: p.yaw,
        }
    }

    pub fn apply(&self, p: [f64; 2]) -> [f64; 2] {
        let (s, c) = self.yaw.sin_cos();
        [self.x + c * p[0] - s * p[1], self.y + s * p[0] + c * p[1]]
    }

    pub fn inverse(&self) -> Self {
        let (s, c) = self.yaw.sin_cos();
        Self {
            x: -(c * self.x + s * self.y),
            y: s * self.x - c * self.y,
            yaw: -self.yaw,
        }
    }

    /// `self ∘ other`: first `other`, then `self` (a_from_c = a_from_b ∘ b_from_c).
    pub fn then_after(&self, other: &Self) -> Self {
        let [x, y] = self.apply([other.x, other.y]);
        Self {
            x,
            y,
            yaw: sim_stub::kinematics::wrap_angle(self.yaw + other.yaw),
        }
    }

    pub fn is_finite(&self) -> bool {
        self.x.is_finite() && self.y.is_finite() && self.yaw.is_finite()
    }
}

/// A path given as poses (Nav2's `/plan`), with the arc length at each of its points.
#[derive(Clone, Debug, PartialEq)]
pub struct PlannedPath {
    points: Vec<[f64; 2]>,
    /// Arc length from the first point to each point, metres.
    along: Vec<f64>,
}

/// A path no follower should take, and which field says so.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PathError {
    #[error("plan field `poses`: empty (nothing to follow)")]
    Empty,
    #[error("plan field `poses[{0}].pose.position`: not finite")]
    NotFinite(usize),
    #[error("plan field `header.frame_id`: empty (which frame is the plan in?)")]
    NoFrame,
}

impl PlannedPath {
    /// # Errors
    /// An empty path, a non-finite position, or no frame.
    pub fn from_msg(path: &Path) -> Result<Self, PathError> {
        if path.header.frame_id.is_empty() {
            return Err(PathError::NoFrame);
        }
        if path.poses.is_empty() {
            return Err(PathError::Empty);
        }
        let mut points = Vec::with_capacity(path.poses.len());
        for (i, pose) in path.poses.iter().enumerate() {
            let p = pose.pose.position;
            if !(p.x.is_finite() && p.y.is_finite()) {
                return Err(PathError::NotFinite(i));
            }
            points.push([p.x, p.y]);
        }
        Ok(Self::new(points))
    }

    /// `points` must not be empty ([`PlannedPath::from_msg`] checks that for a message).
    pub(crate) fn new(points: Vec<[f64; 2]>) -> Self {
        let mut along = Vec::with_capacity(points.len());
        let mut total = 0.0;
        for (i, p) in points.iter().enumerate() {
            if i > 0 {
                let q = points[i - 1];
                total += (p[0] - q[0]).hypot(p[1] - q[1]);
            }
            along.push(total);
        }
        Self { points, along }
    }

    pub fn end(&self) -> [f64; 2] {
        self.points[self.points.len() - 1]
    }

    /// The point of the path nearest `p`: its arc length, and its distance from `p`.
    fn nearest(&self, p: [f64; 2]) -> (f64, f64) {
        let mut best = (
            0.0,
            (p[0] - self.points[0][0]).hypot(p[1] - self.points[0][1]),
        );
        for i in 1..self.points.len() {
            let (a, b) = (self.points[i - 1], self.points[i]);
            let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
            let len2 = dx * dx + dy * dy;
            let t = if len2 > 0.0 {
                (((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / len2).clamp(0.0, 1.0)
            } else {
                0.0
            };
            let q = [a[0] + t * dx, a[1] + t * dy];
            let d = (p[0] - q[0]).hypot(p[1] - q[1]);
            if d < best.1 {
                best = (self.along[i - 1] + t * len2.sqrt(), d);
            }
        }
        best
    }

    /// The point at arc length `s` (clamped to the path).
    fn point_at(&self, s: f64) -> [f64; 2] {
        let last = self.along.len() - 1;
        if s >= self.along[last] {
            return self.points[last];
        }
        let i = self.along.partition_point(|&a| a <= s).max(1);
        let (a, b) = (self.points[i - 1], self.points[i]);
        let span = self.along[i] - self.along[i - 1];
        let t = if span > 0.0 {
            (s - self.along[i - 1]) / span
        } else {
            0.0
        };
        [a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])]
    }

    /// Distance to go: from `p` to the path, then along it to its end.
    pub fn at(&self, p: [f64; 2]) -> f64 {
        let (s, off) = self.nearest(p);
        off + (self.along[self.along.len() - 1] - s)
    }

    /// The lookahead point: `lookahead` metres along the path past the point nearest `p`
    /// (a pure-pursuit carrot), or the path's end.
    pub fn waypoint(&self, p: [f64; 2], lookahead: f64) -> [f64; 2] {
        let (s, _) = self.nearest(p);
        self.point_at(s + lookahead)
    }
}

/// What the route was planned on.
#[derive(Clone, Debug)]
enum Plan {
    Field(DistanceField),
    Path(PlannedPath),
}

/// A route to one goal, in the frame it was planned in, with where that frame sits
/// relative to odom.
#[derive(Clone, Debug)]
pub struct Route {
    plan: Plan,
    /// The plan's frame from the odom frame: `p_plan = plan_from_odom · p_odom`.
    plan_from_odom: Frame,
}

impl Route {
    /// A field planned in the odom frame's own coordinates (the world file's).
    pub fn field(field: DistanceField) -> Self {
        Self::field_in(field, Frame::IDENTITY)
    }

    /// A field planned in a frame that sits at `plan_from_odom`.
    pub fn field_in(field: DistanceField, plan_from_odom: Frame) -> Self {
        Self {
            plan: Plan::Field(field),
            plan_from_odom,
        }
    }

    /// A path given in a frame that sits at `plan_from_odom`.
    pub fn path_in(path: PlannedPath, plan_from_odom: Frame) -> Self {
        Self {
            plan: Plan::Path(path),
            plan_from_odom,
        }
    }

    /// A new localisation estimate (map → odom moved): the same plan, seen from odom anew.
    pub fn relocate(&mut self, plan_from_odom: Frame) {
        self.plan_from_odom = plan_from_odom;
    }

    /// Distance to the goal along the route from `p` (odom frame), metres.
    pub fn at(&self, p: [f64; 2]) -> f64 {
        let q = self.plan_from_odom.apply(p);
        match &self.plan {
            Plan::Field(f) => f.at(q),
            Plan::Path(path) => path.at(q),
        }
    }

    /// The carrot about `lookahead` metres on from `p`, in the odom frame.
    pub fn waypoint(&self, p: [f64; 2], lookahead: f64) -> [f64; 2] {
        let q = self.plan_from_odom.apply(p);
        let w = match &self.plan {
            Plan::Field(f) => f.waypoint(q, lookahead),
            Plan::Path(path) => path.waypoint(q, lookahead),
        };
        self.plan_from_odom.inverse().apply(w)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frames_compose_and_invert() {
        let a = Frame {
            x: 1.0,
            y: -2.0,
            yaw: 0.7,
        };
        let b = Frame {
            x: -0.5,
            y: 3.0,
            yaw: -2.0,
        };
        for p in [[0.0, 0.0], [1.5, -0.3], [-4.0, 2.0]] {
            let back = a.inverse().apply(a.apply(p));
            assert!((back[0] - p[0]).abs() < 1e-12 && (back[1] - p[1]).abs() < 1e-12);
            let (one, two) = (a.then_after(&b).apply(p), a.apply(b.apply(p)));
            assert!((one[0] - two[0]).abs() < 1e-12 && (one[1] - two[1]).abs() < 1e-12);
        }
    }

    #[test]
    fn a_path_gives_distance_to_go_and_the_lookahead_point() {
        // An L: (0,0) → (2,0) → (2,2).
        let path = PlannedPath::new(vec![[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [2.0, 2.0]]);
        assert!((path.at([0.0, 0.0]) - 4.0).abs() < 1e-12);
        // Off to the side: the distance to the path plus the rest of it.
        assert!((path.at([1.0, 0.5]) - 3.5).abs() < 1e-12);
        let w = path.waypoint([1.0, 0.1], 1.5);
        assert!(
            (w[0] - 2.0).abs() < 1e-12 && (w[1] - 0.5).abs() < 1e-12,
            "{w:?}"
        );
        assert_eq!(path.waypoint([1.9, 1.9], 0.5), [2.0, 2.0]);
        // A route in a frame turned a quarter turn from odom answers in odom coordinates.
        let quarter = Frame {
            x: 0.0,
            y: 0.0,
            yaw: std::f64::consts::FRAC_PI_2,
        };
        let route = Route::path_in(path, quarter);
        let p_odom = quarter.inverse().apply([1.0, 0.1]);
        let w = quarter.apply(route.waypoint(p_odom, 1.5));
        assert!(
            (w[0] - 2.0).abs() < 1e-9 && (w[1] - 0.5).abs() < 1e-9,
            "{w:?}"
        );
    }

    #[test]
    fn bad_plans_are_named() {
        use pernav_msgs::{geometry_msgs::PoseStamped, std_msgs::Header};
        let mut plan = Path {
            header: Header::new(Default::default(), "map"),
            poses: vec![],
        };
        assert_eq!(PlannedPath::from_msg(&plan), Err(PathError::Empty));
        let mut pose = PoseStamped::default();
        pose.pose.position.x = f64::NAN;
        plan.poses = vec![PoseStamped::default(), pose];
        assert_eq!(PlannedPath::from_msg(&plan), Err(PathError::NotFinite(1)));
        plan.poses.pop();
        plan.header.frame_id.clear();
        assert_eq!(PlannedPath::from_msg(&plan), Err(PathError::NoFrame));
    }
}
