//! The world file as written (`params/worlds/*.yaml`): bounds, walls, obstacles, robot,
//! lidar and episode settings, parsed with the field named on every error. Geometric
//! checks need the built world and live in [`super::World::new`].

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::kinematics::DriveLimits;

/// A point `[x, y]` in the world frame (`odom`), metres.
pub type Point2 = [f64; 2];

/// An axis-aligned rectangle, metres.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Region {
    pub min: Point2,
    pub max: Point2,
}

impl Region {
    pub fn contains(&self, p: Point2) -> bool {
        (0..2).all(|i| p[i] >= self.min[i] && p[i] <= self.max[i])
    }
}

/// A wall: a segment or an open polyline, zero thickness.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum Wall {
    Segment([Point2; 2]),
    Polyline(Vec<Point2>),
}

/// A solid obstacle.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum Obstacle {
    /// A rectangle of `size` [width, height] centred at `center`, rotated by `yaw` rad.
    Box {
        center: Point2,
        size: [f64; 2],
        #[serde(default)]
        yaw: f64,
    },
    Circle {
        center: Point2,
        radius: f64,
    },
    /// A convex polygon, vertices in either order.
    Polygon {
        points: Vec<Point2>,
    },
}

/// A mover's disc.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MoverCircle {
    pub radius: f64,
}

/// A mover's rectangle, kept axis-aligned as it moves.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MoverBox {
    pub size: [f64; 2],
}

/// What makes a mover an agent: it walks to goals of its own, drawn from `region`, and
/// steers around walls, obstacles, other movers and (where `sees_robot`) the robot by the
/// social force model (see [`crate::social_force`]).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AgentSpec {
    /// Where it stands when an episode starts; drawn per episode in `region` when absent.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub start: Option<Point2>,
    /// Where its start (when not given) and its goals are drawn; the bounds when absent.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub region: Option<Region>,
    /// false: it does not see the robot and walks into it (CrowdNav's invisible robot).
    #[serde(default = "yes")]
    pub sees_robot: bool,
}

fn yes() -> bool {
    true
}

/// An obstacle that moves: a person or another robot. Hit by the lidar and by the collision
/// test, never in `/map` or the route. Its shape is `circle` or `box` (one of the two). It
/// goes back and forth along `path` at `speed` m/s, or, given `agent`, walks to goals of
/// its own at a preferred `speed` (a disc only).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MoverSpec {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub circle: Option<MoverCircle>,
    #[serde(default, rename = "box", skip_serializing_if = "Option::is_none")]
    pub rectangle: Option<MoverBox>,
    /// The polyline it walks, two points or more, metres (none for an agent).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub path: Vec<Point2>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub agent: Option<AgentSpec>,
    pub speed: f64,
    /// Standard deviation of a per-step change to its speed, m/s (0: steady).
    #[serde(default)]
    pub jitter: f64,
}

impl MoverSpec {
    /// Half its extent along x and y (a disc's: its radius).
    pub fn half_extents(&self) -> [f64; 2] {
        match (self.circle, self.rectangle) {
            (Some(c), _) => [c.radius; 2],
            (None, Some(b)) => [0.5 * b.size[0], 0.5 * b.size[1]],
            (None, None) => [0.0; 2],
        }
    }
}

/// The robot disc and its drive.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RobotSpec {
    /// Radius of the collision disc (TurtleBot3 burger: 0.105 m).
    pub radius: f64,
    #[serde(flatten)]
    pub limits: DriveLimits,
}

impl Default for RobotSpec {
    fn default() -> Self {
        Self {
            radius: 0.105,
            limits: DriveLimits::default(),
        }
    }
}

/// How episodes are drawn in this world.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EpisodeSpec {
    /// Minimum start–goal distance, metres.
    pub min_separation: f64,
    /// Free space required around the robot disc at the start and around the goal, metres.
    pub clearance: f64,
    /// Range of start headings `[min, max]`, rad (default: any heading).
    pub start_yaw: [f64; 2],
}

impl Default for EpisodeSpec {
    fn default() -> Self {
        Self {
            min_separation: 1.0,
            clearance: 0.1,
            start_yaw: [-std::f64::consts::PI, std::f64::consts::PI],
        }
    }
}

/// A world file as written (see `params/worlds/*.yaml`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WorldSpec {
    pub name: String,
    pub bounds: Region,
    #[serde(default, with = "serde_yaml_ng::with::singleton_map_recursive")]
    pub walls: Vec<Wall>,
    #[serde(default, with = "serde_yaml_ng::with::singleton_map_recursive")]
    pub obstacles: Vec<Obstacle>,
    /// Moving obstacles (none: a static world).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub movers: Vec<MoverSpec>,
    #[serde(default)]
    pub robot: RobotSpec,
    #[serde(default)]
    pub lidar: LidarSpec,
    /// Where starts are drawn; the bounds when absent.
    pub start_region: Option<Region>,
    /// Where goals are drawn; the bounds when absent.
    pub goal_region: Option<Region>,
    #[serde(default)]
    pub episode: EpisodeSpec,
}

/// A world file that cannot be used: the field and the reason.
#[derive(Debug, thiserror::Error)]
pub enum WorldError {
    #[error("no shipped world {name:?} (shipped: {shipped}) and no file of that name")]
    Unknown { name: String, shipped: String },
    #[error("cannot read world file {path}: {source}")]
    Read {
        path: String,
        source: std::io::Error,
    },
    #[error("world file {path}: `{field}`: {reason}")]
    Parse {
        path: String,
        field: String,
        reason: String,
    },
    #[error("world `{world}`: `{field}`: {reason}")]
    Invalid {
        world: String,
        field: String,
        reason: String,
    },
}

/// Lidar settings (defaults: TurtleBot3 burger LDS-01).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LidarSpec {
    pub beams: u32,
    /// Angle of the first beam in `base_scan`, rad.
    pub angle_min: f64,
    /// Angular span covered by the beams (`angle_increment × beams`), rad.
    pub span: f64,
    pub range_min: f64,
    pub range_max: f64,
    /// Standard deviation of additive Gaussian range noise, metres (0: exact).
    pub noise_stddev: f64,
    /// Where the lidar sits on the robot: `[x, y, z, yaw]` of `base_scan` in
    /// `base_footprint` (metres, rad). Beams start there; a TurtleBot3's LDS-01 sits at
    /// [`LDS01_MOUNT`], 3.2 cm behind the centre.
    pub mount: [f64; 4],
}

/// The TurtleBot3 burger's `base_footprint` → `base_scan` (turtlebot3_description's URDF).
pub const LDS01_MOUNT: [f64; 4] = [-0.032, 0.0, 0.172, 0.0];

/// The most a lidar may sit from the robot's centre, metres (farther is a typo).
pub const MAX_MOUNT_OFFSET: f64 = 1.0;

/// `(field, reason)` for a mount that is not finite or sits implausibly far off.
pub fn validate_mount(mount: &[f64; 4]) -> Result<(), String> {
    if !mount.iter().all(|v| v.is_finite()) {
        return Err(format!(
            "must be four finite numbers [x, y, z, yaw], got {mount:?}"
        ));
    }
    if mount[0].hypot(mount[1]) > MAX_MOUNT_OFFSET || mount[2].abs() > MAX_MOUNT_OFFSET {
        return Err(format!(
            "must be within {MAX_MOUNT_OFFSET} m of the robot's centre, got {mount:?}"
        ));
    }
    Ok(())
}

impl Default for LidarSpec {
    fn default() -> Self {
        Self {
            beams: 360,
            angle_min: 0.0,
            span: std::f64::consts::TAU,
            range_min: 0.12,
            range_max: 3.5,
            noise_stddev: 0.0,
            mount: [0.0; 4],
        }
    }
}

impl LidarSpec {
    /// # Errors
    /// `(field, reason)` for an unusable setting.
    pub fn validate(&self) -> Result<(), (&'static str, String)> {
        if self.beams == 0 || self.beams > 100_000 {
            return Err((
                "beams",
                format!("must be in 1..=100000, got {}", self.beams),
            ));
        }
        if !(self.span.is_finite() && self.span > 0.0 && self.span <= std::f64::consts::TAU + 1e-9)
        {
            return Err(("span", format!("must be in (0, 2π], got {}", self.span)));
        }
        if !self.angle_min.is_finite() {
            return Err(("angle_min", "must be finite".into()));
        }
        if !(self.range_min.is_finite() && self.range_min >= 0.0) {
            return Err((
                "range_min",
                format!("must be zero or positive, got {}", self.range_min),
            ));
        }
        if !(self.range_max.is_finite() && self.range_max > self.range_min) {
            return Err((
                "range_max",
                format!("must be finite and above range_min, got {}", self.range_max),
            ));
        }
        if !(self.noise_stddev.is_finite() && self.noise_stddev >= 0.0) {
            return Err((
                "noise_stddev",
                format!("must be zero or positive, got {}", self.noise_stddev),
            ));
        }
        validate_mount(&self.mount).map_err(|why| ("mount", why))?;
        Ok(())
    }

    pub fn angle_increment(&self) -> f64 {
        self.span / f64::from(self.beams)
    }

    /// Angle of the last beam (what LaserScan calls angle_max).
    pub fn angle_max(&self) -> f64 {
        self.angle_min + self.angle_increment() * f64::from(self.beams - 1)
    }
}

impl WorldSpec {
    pub fn from_file(path: &Path) -> Result<Self, WorldError> {
        let text = std::fs::read_to_string(path).map_err(|source| WorldError::Read {
            path: path.display().to_string(),
            source,
        })?;
        Self::from_yaml(&text, &path.display().to_string())
    }

    /// # Errors
    /// As [`WorldSpec::from_file`]; `origin` names the source in messages.
    pub fn from_yaml(text: &str, origin: &str) -> Result<Self, WorldError> {
        let de = serde_yaml_ng::Deserializer::from_str(text);
        serde_path_to_error::deserialize(de).map_err(|e| WorldError::Parse {
            path: origin.into(),
            field: e.path().to_string(),
            reason: e.into_inner().to_string(),
        })
    }
}
