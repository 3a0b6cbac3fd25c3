//! The world as map_server would serve it: an occupancy grid over the bounds, and the
//! checks a grid from another node must pass before anything plans on it.
//!
//! One type for both directions, so the map sim_stub publishes on `/map` and the grid
//! the learner plans on in-process are the same cells, built by the same code.

use pernav_msgs::{
    builtin_interfaces::Time,
    geometry_msgs::Pose,
    nav_msgs::{MapMetaData, OccupancyGrid},
    std_msgs::Header,
};

use super::{Point2, World};

/// The cell edge of the map sim_stub publishes on `/map`, metres (map_server's and
/// slam_toolbox's usual 5 cm).
pub const RESOLUTION: f64 = 0.05;

/// The value of an occupied cell (map_server's trinary `100`).
pub const OCCUPIED: i8 = 100;
/// The value of a free cell.
pub const FREE: i8 = 0;
/// The value of a cell nobody has seen (REP 118 / map_server: −1).
pub const UNKNOWN: i8 = -1;
/// map_server's trinary thresholds, percent: a cell at or above this is occupied.
pub const OCCUPIED_AT: i8 = 65;
/// ... and at or below this free; values between, and −1, are unknown.
pub const FREE_AT: i8 = 25;

/// How far past a cell's edge a wall may lie and still be in the cell, metres.
const EDGE_TOLERANCE: f64 = 1e-5;

/// The most cells a map may have: 100 m × 100 m at 5 cm, as for world files.
pub const MAX_CELLS: u64 = 4_000_000;

/// How a cell counts for planning, after map_server's thresholds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Cell {
    Free,
    Occupied,
    Unknown,
}

impl Cell {
    /// map_server's trinary interpretation of a cell value.
    pub fn of(value: i8) -> Self {
        if value >= OCCUPIED_AT {
            Cell::Occupied
        } else if (0..=FREE_AT).contains(&value) {
            Cell::Free
        } else {
            Cell::Unknown
        }
    }
}

/// A map no planner should trust, and which field says so.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MapError {
    #[error("map field `{field}`: {reason}")]
    Invalid { field: &'static str, reason: String },
}

fn invalid(field: &'static str, reason: impl Into<String>) -> MapError {
    MapError::Invalid {
        field,
        reason: reason.into(),
    }
}

/// A validated occupancy grid on the plane (the origin's yaw is kept: map_server allows
/// a rotated origin).
#[derive(Clone, Debug, PartialEq)]
pub struct OccupancyMap {
    /// The frame the origin is given in (`map`).
    pub frame_id: String,
    /// Metres per cell.
    pub resolution: f64,
    pub width: usize,
    pub height: usize,
    /// The corner of cell (0, 0): x, y and the grid's yaw in `frame_id`.
    pub origin: [f64; 3],
    /// Row-major from cell (0, 0), values as on the wire.
    pub data: Vec<i8>,
}

impl OccupancyMap {
    /// The world rasterised at `resolution`: a cell is occupied when a wall or obstacle
    /// comes within half a cell of its centre (so every wall is an unbroken chain of
    /// cells, whatever its angle; a wall on a cell's edge, as the bounds' walls are, is in
    /// it), free otherwise.
    pub fn of_world(world: &World, resolution: f64) -> Self {
        let b = world.spec.bounds;
        let cells = |lo: f64, hi: f64| ((hi - lo) / resolution).ceil().max(1.0) as usize;
        let (width, height) = (cells(b.min[0], b.max[0]), cells(b.min[1], b.max[1]));
        let mut data = Vec::with_capacity(width * height);
        for j in 0..height {
            for i in 0..width {
                let p = [
                    b.min[0] + (i as f64 + 0.5) * resolution,
                    b.min[1] + (j as f64 + 0.5) * resolution,
                ];
                // The tolerance: parry measures in f32, and walls often lie on cell edges.
                let hit = !b.contains(p)
                    || world.distance_to_obstacles(p) <= 0.5 * resolution + EDGE_TOLERANCE;
                data.push(if hit { OCCUPIED } else { FREE });
            }
        }
        Self {
            frame_id: "map".into(),
            resolution,
            width,
            height,
            origin: [b.min[0], b.min[1], 0.0],
            data,
        }
    }

    /// Checks a grid from another node: positive, sane resolution; width × height equal
    /// to the data's length and within [`MAX_CELLS`]; a finite origin with a unit
    /// quaternion turning about z only; a frame named.
    ///
    /// # Errors
    /// The first field that is wrong, named.
    pub fn from_msg(grid: &OccupancyGrid) -> Result<Self, MapError> {
        let info = &grid.info;
        let resolution = f64::from(info.resolution);
        if !(resolution.is_finite() && (1e-3..=10.0).contains(&resolution)) {
            return Err(invalid(
                "info.resolution",
                format!("{resolution} m per cell (expected 0.001 to 10)"),
            ));
        }
        let cells = u64::from(info.width) * u64::from(info.height);
        if info.width == 0 || info.height == 0 {
            return Err(invalid(
                "info.width",
                format!("{} × {} cells: the map is empty", info.width, info.height),
            ));
        }
        if cells > MAX_CELLS {
            return Err(invalid(
                "info.width",
                format!(
                    "{} × {} cells: more than {MAX_CELLS}",
                    info.width, info.height
                ),
            ));
        }
        if grid.data.len() as u64 != cells {
            return Err(invalid(
                "data",
                format!(
                    "{} values for {} × {} cells",
                    grid.data.len(),
                    info.width,
                    info.height
                ),
            ));
        }
        let o = &info.origin;
        let p = o.position;
        if !(p.x.is_finite() && p.y.is_finite() && p.z.is_finite()) {
            return Err(invalid(
                "info.origin.position",
                format!("({}, {}, {}) is not finite", p.x, p.y, p.z),
            ));
        }
        let q = o.orientation;
        let norm = (q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w).sqrt();
        if !(norm.is_finite() && (norm - 1.0).abs() < 1e-3 && q.x.abs() < 1e-3 && q.y.abs() < 1e-3)
        {
            return Err(invalid(
                "info.origin.orientation",
                "not a unit quaternion about z (a ground map is planar)",
            ));
        }
        if grid.header.frame_id.is_empty() {
            return Err(invalid(
                "header.frame_id",
                "empty (which frame is the map in?)",
            ));
        }
        Ok(Self {
            frame_id: grid.header.frame_id.clone(),
            resolution,
            width: info.width as usize,
            height: info.height as usize,
            origin: [p.x, p.y, q.yaw()],
            data: grid.data.clone(),
        })
    }

    /// The message map_server would publish for this grid.
    pub fn to_msg(&self, stamp: Time) -> OccupancyGrid {
        OccupancyGrid {
            header: Header::new(stamp, self.frame_id.clone()),
            info: MapMetaData {
                map_load_time: stamp,
                resolution: self.resolution as f32,
                width: self.width as u32,
                height: self.height as u32,
                origin: Pose::planar(self.origin[0], self.origin[1], self.origin[2]),
            },
            data: self.data.clone(),
        }
    }

    /// Cell (i, j)'s interpretation; cells off the grid are unknown.
    pub fn cell(&self, i: i64, j: i64) -> Cell {
        if i < 0 || j < 0 || i as usize >= self.width || j as usize >= self.height {
            return Cell::Unknown;
        }
        Cell::of(self.data[j as usize * self.width + i as usize])
    }

    /// The cell holding `p` (in the map's frame), possibly off the grid.
    pub fn cell_of(&self, p: Point2) -> (i64, i64) {
        let g = self.to_grid(p);
        (
            (g[0] / self.resolution).floor() as i64,
            (g[1] / self.resolution).floor() as i64,
        )
    }

    /// `p` in the grid's own axes, from its origin corner.
    pub fn to_grid(&self, p: Point2) -> Point2 {
        let (s, c) = self.origin[2].sin_cos();
        let (dx, dy) = (p[0] - self.origin[0], p[1] - self.origin[1]);
        [c * dx + s * dy, -s * dx + c * dy]
    }

    /// A point given in the grid's own axes, in the map's frame.
    pub fn from_grid(&self, g: Point2) -> Point2 {
        let (s, c) = self.origin[2].sin_cos();
        [
            self.origin[0] + c * g[0] - s * g[1],
            self.origin[1] + s * g[0] + c * g[1],
        ]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_rasterised_world_blocks_its_walls_and_frees_its_floor() {
        let world = World::load("paper").unwrap();
        let map = OccupancyMap::of_world(&world, 0.05);
        let b = world.spec.bounds;
        assert_eq!(map.width, ((b.max[0] - b.min[0]) / 0.05).ceil() as usize);
        assert_eq!(map.data.len(), map.width * map.height);
        // The outer wall is occupied all round; every cell agrees with the geometry
        // beyond half a cell's tolerance either way.
        for i in 0..map.width as i64 {
            assert_eq!(map.cell(i, 0), Cell::Occupied);
        }
        let mut free = 0;
        for j in 0..map.height as i64 {
            for i in 0..map.width as i64 {
                let centre = map.from_grid([(i as f64 + 0.5) * 0.05, (j as f64 + 0.5) * 0.05]);
                let d = world.distance_to_obstacles(centre);
                if d > 0.026 && b.contains(centre) {
                    assert_eq!(map.cell(i, j), Cell::Free, "{centre:?}");
                    free += 1;
                } else if d < 0.024 {
                    assert_eq!(map.cell(i, j), Cell::Occupied, "{centre:?}");
                }
            }
        }
        assert!(free > map.data.len() / 2, "{free} free cells");
        // Round trip through the message: the cells and origin exactly, the resolution
        // through f32 as on the wire (and exactly from then on).
        let back = OccupancyMap::from_msg(&map.to_msg(Time::default())).unwrap();
        assert_eq!((&back.data, back.origin), (&map.data, map.origin));
        assert_eq!(back.resolution, f64::from(0.05f32));
        let again = OccupancyMap::from_msg(&back.to_msg(Time::default())).unwrap();
        assert!(again == back);
    }

    #[test]
    fn thresholds_are_map_servers() {
        assert_eq!(Cell::of(100), Cell::Occupied);
        assert_eq!(Cell::of(65), Cell::Occupied);
        assert_eq!(Cell::of(64), Cell::Unknown);
        assert_eq!(Cell::of(26), Cell::Unknown);
        assert_eq!(Cell::of(25), Cell::Free);
        assert_eq!(Cell::of(0), Cell::Free);
        assert_eq!(Cell::of(-1), Cell::Unknown);
    }

    #[test]
    fn bad_grids_name_their_field() {
        let good =
            OccupancyMap::of_world(&World::load("empty").unwrap(), 0.05).to_msg(Time::default());
        let field = |grid: OccupancyGrid| match OccupancyMap::from_msg(&grid) {
            Err(MapError::Invalid { field, .. }) => field,
            Ok(_) => "accepted",
        };
        let mut g = good.clone();
        g.info.resolution = 0.0;
        assert_eq!(field(g), "info.resolution");
        let mut g = good.clone();
        g.info.resolution = f32::NAN;
        assert_eq!(field(g), "info.resolution");
        let mut g = good.clone();
        g.info.resolution = 1e6;
        assert_eq!(field(g), "info.resolution");
        let mut g = good.clone();
        g.info.width += 1;
        assert_eq!(field(g), "data");
        let mut g = good.clone();
        g.info.width = 0;
        assert_eq!(field(g), "info.width");
        let mut g = good.clone();
        g.info.width = u32::MAX;
        g.info.height = u32::MAX;
        assert_eq!(field(g), "info.width");
        let mut g = good.clone();
        g.info.origin.position.x = f64::NAN;
        assert_eq!(field(g), "info.origin.position");
        let mut g = good.clone();
        g.info.origin.orientation.w = 0.3;
        assert_eq!(field(g), "info.origin.orientation");
        let mut g = good.clone();
        g.header.frame_id.clear();
        assert_eq!(field(g), "header.frame_id");
        assert_eq!(field(good), "accepted");
    }

    #[test]
    fn a_rotated_origin_maps_points_both_ways() {
        let mut map = OccupancyMap::of_world(&World::load("empty").unwrap(), 0.05);
        map.origin = [1.0, -2.0, 0.7];
        for p in [[0.0, 0.0], [3.2, -1.1], [-4.0, 2.5]] {
            let back = map.from_grid(map.to_grid(p));
            assert!((back[0] - p[0]).abs() < 1e-12 && (back[1] - p[1]).abs() < 1e-12);
        }
    }
}
