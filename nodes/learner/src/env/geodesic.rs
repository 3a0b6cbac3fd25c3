//! Shortest-path distance to the goal through free space (Dijkstra on the world's grid),
//! for progress shaping that does not punish the detour out of a dead zone: with
//! Euclidean progress, backing away from a wall with the goal behind it costs reward; with
//! the path distance, every step along the way round earns it. Potential-based, so the
//! optimal policy is unchanged (Ng et al. 1999).
//!
//! The path is the one a Nav2 user's planner would pick: cells where the collision rule
//! would fire are blocked, and steps close to obstacles cost more (an inflation layer), so
//! the route and its waypoint go through the wide doorway rather than a slot the robot
//! cannot pass without a proximity warning or a crash. The potential stays in metres: the
//! length of that cheapest route.

use std::{cmp::Reverse, collections::BinaryHeap, sync::Arc};

use sim_stub::{
    World,
    world::{OccupancyMap, map::Cell},
};

use super::grid::Grid;

/// How the route keeps its distance from obstacles (distances from the robot centre).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PathClearance {
    /// Cells nearer than this to an obstacle are blocked (the learner's collision rule).
    pub blocked: f64,
    /// Steps nearer than this cost more (0: no inflation, the plain shortest path).
    pub inflation: f64,
    /// Extra cost at `blocked`, as a multiple of the step's length, falling linearly to 0
    /// at `inflation`.
    pub weight: f64,
}

/// Where the robot centre fits, on a grid over the world's bounds, and what each cell
/// costs to cross.
#[derive(Clone, Debug)]
pub struct FreeSpace {
    grid: Grid,
    free: Vec<bool>,
    /// Cost of a metre through each cell (1 away from obstacles).
    weight: Arc<[f64]>,
}

impl FreeSpace {
    pub fn new(world: &World, clearance: PathClearance) -> Self {
        let b = world.spec.bounds;
        let grid = Grid::over(&b);
        // The disc must fit too, whatever the collision rule says.
        let blocked = clearance.blocked.max(world.spec.robot.radius);
        let distances: Vec<f64> = grid
            .centres()
            .map(|p| {
                if b.contains(p) {
                    world.distance_to_obstacles(p)
                } else {
                    0.0
                }
            })
            .collect();
        Self::from_distances(grid, &distances, blocked, clearance)
    }

    /// Free space on an occupancy grid, in the grid's own axes (from its origin corner):
    /// a cell's clearance is the distance from its centre to the nearest cell that is not
    /// free (occupied or unknown, as map_server's thresholds say; off the map counts as
    /// unknown) less half a cell, the edge of that cell.
    pub fn from_map(map: &OccupancyMap, clearance: PathClearance) -> Self {
        let grid = Grid::cells([0.0, 0.0], map.resolution, map.width, map.height);
        let free: Vec<bool> = map
            .data
            .iter()
            .map(|&v| Cell::of(v) == Cell::Free)
            .collect();
        let cells = distance_transform(&free, map.width, map.height);
        let half = 0.5 * map.resolution;
        let distances: Vec<f64> = cells
            .iter()
            .map(|&d| (d * map.resolution - half).max(0.0))
            .collect();
        Self::from_distances(grid, &distances, clearance.blocked, clearance)
    }

    /// Blocked cells and step weights from each cell centre's distance to obstacles.
    fn from_distances(
        grid: Grid,
        distances: &[f64],
        blocked: f64,
        clearance: PathClearance,
    ) -> Self {
        let free = distances.iter().map(|&d| d > blocked).collect();
        let weight: Arc<[f64]> = distances
            .iter()
            .map(|&d| {
                let span = clearance.inflation - blocked;
                if span <= 0.0 {
                    return 1.0;
                }
                1.0 + clearance.weight * ((clearance.inflation - d) / span).clamp(0.0, 1.0)
            })
            .collect();
        Self { grid, free, weight }
    }

    /// Whether the robot centre fits at `p` (grid axes).
    pub fn is_free(&self, p: [f64; 2]) -> bool {
        self.grid.index_of(p).is_some_and(|c| self.free[c])
    }

    /// Route lengths to `goal` from every free cell reachable from it, along the cheapest
    /// routes.
    pub fn field(&self, goal: [f64; 2]) -> DistanceField {
        let grid = self.grid;
        let mut cost = vec![f64::INFINITY; grid.len()];
        let mut distance = vec![f64::INFINITY; grid.len()];
        let mut heap = BinaryHeap::new();
        // Seed the goal's cell and its neighbours with their exact straight-line distance.
        let (gi, gj) = grid.cell_of(goal);
        for dj in -1..=1 {
            for di in -1..=1 {
                if let Some(c) = grid.index(gi + di, gj + dj)
                    && self.free[c]
                {
                    let q = grid.centre(c);
                    let d = (q[0] - goal[0]).hypot(q[1] - goal[1]);
                    distance[c] = d;
                    cost[c] = d * self.weight[c];
                    heap.push((Reverse(key(cost[c])), c));
                }
            }
        }
        while let Some((Reverse(k), c)) = heap.pop() {
            if k > key(cost[c]) {
                continue;
            }
            for (n, length) in grid.moves(c, |n| self.free[n]) {
                // The step's cost: the mean of the two cells' weights over its length.
                let step = length * 0.5 * (self.weight[c] + self.weight[n]);
                if cost[c] + step < cost[n] {
                    cost[n] = cost[c] + step;
                    distance[n] = distance[c] + length;
                    heap.push((Reverse(key(cost[n])), n));
                }
            }
        }
        DistanceField {
            grid,
            cost,
            distance,
            weight: Arc::clone(&self.weight),
            goal,
        }
    }
}

/// Each cell's Euclidean distance, in cells, to the nearest cell that is not `free`, with
/// a ring of such cells round the grid (Felzenszwalb and Huttenlocher's exact transform:
/// one pass of lower envelopes of parabolas along rows, then along columns).
fn distance_transform(free: &[bool], nx: usize, ny: usize) -> Vec<f64> {
    // Padded by one cell on every side: the ring is the map's edge.
    let (w, h) = (nx + 2, ny + 2);
    // A finite stand-in for infinity keeps the envelope's arithmetic free of NaN.
    const FAR: f64 = 1e20;
    let mut squared = vec![0.0; w * h];
    for j in 0..ny {
        for i in 0..nx {
            if free[j * nx + i] {
                squared[(j + 1) * w + i + 1] = FAR;
            }
        }
    }
    let mut line = Vec::new();
    let mut out = Vec::new();
    for j in 0..h {
        line.clear();
        line.extend_from_slice(&squared[j * w..(j + 1) * w]);
        lower_envelope(&line, &mut out);
        squared[j * w..(j + 1) * w].copy_from_slice(&out);
    }
    for i in 0..w {
        line.clear();
        line.extend((0..h).map(|j| squared[j * w + i]));
        lower_envelope(&line, &mut out);
        for (j, &d) in out.iter().enumerate() {
            squared[j * w + i] = d;
        }
    }
    let mut cells = Vec::with_capacity(nx * ny);
    for j in 0..ny {
        for i in 0..nx {
            cells.push(squared[(j + 1) * w + i + 1].sqrt());
        }
    }
    cells
}

/// d(q) = min_p (q − p)² + f(p), the 1-D squared distance transform of `f`.
fn lower_envelope(f: &[f64], d: &mut Vec<f64>) {
    let n = f.len();
    d.clear();
    d.resize(n, 0.0);
    if n == 0 {
        return;
    }
    // v: the parabolas of the envelope; z: where each takes over from the previous one.
    let mut v = vec![0usize; n];
    let mut z = vec![0.0f64; n + 1];
    let mut k = 0;
    z[0] = f64::NEG_INFINITY;
    z[1] = f64::INFINITY;
    let meet = |q: usize, p: usize| {
        let (qf, pf) = (q as f64, p as f64);
        ((f[q] + qf * qf) - (f[p] + pf * pf)) / (2.0 * (qf - pf))
    };
    for q in 1..n {
        let mut s = meet(q, v[k]);
        while s <= z[k] {
            k -= 1;
            s = meet(q, v[k]);
        }
        k += 1;
        v[k] = q;
        z[k] = s;
        z[k + 1] = f64::INFINITY;
    }
    k = 0;
    for (q, out) in d.iter_mut().enumerate() {
        while z[k + 1] < q as f64 {
            k += 1;
        }
        let dq = q as f64 - v[k] as f64;
        *out = dq * dq + f[v[k]];
    }
}

/// Order for f64 distances in the heap (non-negative, so the bits order like the values).
fn key(d: f64) -> u64 {
    d.to_bits()
}

/// Route cost and length to one goal.
#[derive(Clone, Debug)]
pub struct DistanceField {
    grid: Grid,
    /// Cost of the cheapest route from each cell (what the route minimises).
    cost: Vec<f64>,
    /// Length of that route, metres (the potential).
    distance: Vec<f64>,
    weight: Arc<[f64]>,
    goal: [f64; 2],
}

impl DistanceField {
    /// Route length from `p`: through the reached cell around `p` that is cheapest to get
    /// to (its cost plus the straight line from its centre), so it varies smoothly between
    /// cells; the straight-line distance where none is reached (outside free space).
    pub fn at(&self, p: [f64; 2]) -> f64 {
        let (i, j) = self.grid.cell_of(p);
        let mut best = (f64::INFINITY, f64::INFINITY);
        for dj in -1..=1 {
            for di in -1..=1 {
                if let Some(c) = self.grid.index(i + di, j + dj)
                    && self.cost[c].is_finite()
                {
                    let q = self.grid.centre(c);
                    let hop = (q[0] - p[0]).hypot(q[1] - p[1]);
                    let cost = self.cost[c] + hop * self.weight[c];
                    if cost < best.0 {
                        best = (cost, self.distance[c] + hop);
                    }
                }
            }
        }
        let straight = (self.goal[0] - p[0]).hypot(self.goal[1] - p[1]);
        if best.1.is_finite() {
            best.1.max(straight)
        } else {
            straight
        }
    }
}

impl DistanceField {
    /// Whether the route reaches `p`'s cell (a start the goal can be driven to from).
    pub fn reaches(&self, p: [f64; 2]) -> bool {
        self.grid
            .index_of(p)
            .is_some_and(|c| self.cost[c].is_finite())
    }
}

impl DistanceField {
    /// The point about `lookahead` metres along the cheapest route from `p` (steepest descent
    /// of its cost over the grid), or the goal when it is nearer than that: the carrot a global planner
    /// hands a local controller.
    pub fn waypoint(&self, p: [f64; 2], lookahead: f64) -> [f64; 2] {
        if self.at(p) <= lookahead {
            return self.goal;
        }
        // Start from the best reached cell around p.
        let Some(mut c) = self.lowest_around(self.grid.cell_of(p), f64::INFINITY) else {
            return self.goal;
        };
        let mut travelled = {
            let q = self.grid.centre(c);
            (q[0] - p[0]).hypot(q[1] - p[1])
        };
        while travelled < lookahead {
            let Some(n) = self.lowest_around(self.grid.coordinates(c), self.cost[c]) else {
                return self.goal;
            };
            let (a, b) = (self.grid.centre(c), self.grid.centre(n));
            travelled += (a[0] - b[0]).hypot(a[1] - b[1]);
            c = n;
        }
        self.grid.centre(c)
    }
}

impl FreeSpace {
    /// Length of the shortest route from `start` to `goal` at any angle, metres (None:
    /// unreachable): the grid route, string-pulled (each corner cut where the straight
    /// line stays on free cells), so it is not the 8-connected grid's up to 8 % longer
    /// zigzag.
    pub fn shortest_route(&self, start: [f64; 2], goal: [f64; 2]) -> Option<f64> {
        let field = self.field(goal);
        if !field.reaches(start) {
            return None;
        }
        // Down the field from the start's cell to the goal's.
        let mut points = vec![start];
        let mut c = field.lowest_around(self.grid.cell_of(start), f64::INFINITY)?;
        points.push(self.grid.centre(c));
        while let Some(n) = field.lowest_around(self.grid.coordinates(c), field.cost[c]) {
            points.push(self.grid.centre(n));
            c = n;
        }
        points.push(goal);
        // Greedy string pulling: from each anchor, the furthest point still in sight.
        let mut length = 0.0;
        let mut anchor = 0;
        while anchor + 1 < points.len() {
            let mut next = anchor + 1;
            for k in (anchor + 2..points.len()).rev() {
                if self.in_sight(points[anchor], points[k]) {
                    next = k;
                    break;
                }
            }
            let (a, b) = (points[anchor], points[next]);
            length += (a[0] - b[0]).hypot(a[1] - b[1]);
            anchor = next;
        }
        Some(length)
    }

    /// Whether the segment `a`–`b` crosses free cells only (sampled every quarter cell).
    fn in_sight(&self, a: [f64; 2], b: [f64; 2]) -> bool {
        let d = (a[0] - b[0]).hypot(a[1] - b[1]);
        let n = (d / (0.25 * self.grid.resolution())).ceil().max(1.0) as usize;
        (0..=n).all(|k| {
            let t = k as f64 / n as f64;
            self.is_free([a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])])
        })
    }
}

impl DistanceField {
    /// The cell of the 3 × 3 block around `(i, j)` with the smallest cost below `below`
    /// (the first of equals in row order).
    fn lowest_around(&self, (i, j): (i64, i64), below: f64) -> Option<usize> {
        let mut lowest = below;
        let mut found = None;
        for dj in -1..=1 {
            for di in -1..=1 {
                if let Some(c) = self.grid.index(i + di, j + dj)
                    && self.cost[c] < lowest
                {
                    lowest = self.cost[c];
                    found = Some(c);
                }
            }
        }
        found
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The shortest path, blocked where the disc does not fit.
    const PLAIN: PathClearance = PathClearance {
        blocked: 0.0,
        inflation: 0.0,
        weight: 0.0,
    };

    #[test]
    fn the_shortest_route_is_the_straight_line_in_the_open_and_bends_round_a_wall() {
        let world = World::load("empty").unwrap();
        let space = FreeSpace::new(&world, PLAIN);
        // At 22.5°, where the 8-connected grid is longest (8 % over).
        let (a, b): ([f64; 2], [f64; 2]) = ([-1.5, -0.6], [1.5, 0.642]);
        let straight = (b[0] - a[0]).hypot(b[1] - a[1]);
        let route = space.shortest_route(a, b).unwrap();
        assert!((route - straight).abs() < 0.02, "{route} vs {straight}");
        assert!(
            space.field(b).at(a) > straight * 1.05,
            "the grid route zigzags"
        );
        // Round `paper`'s wall stub (x = 0, y from −3 to −1.6): longer than the straight
        // metre, shorter than the grid's zigzag by at most its 8 %.
        let world = World::load("paper").unwrap();
        let space = FreeSpace::new(&world, PLAIN);
        let (a, b) = ([-0.5, -2.5], [0.5, -2.5]);
        let route = space.shortest_route(a, b).unwrap();
        let grid = space.field(b).at(a);
        assert!(
            route > 2.5 && route <= grid + 1e-9 && route >= grid / 1.09,
            "{route} vs {grid}"
        );
        assert_eq!(
            space.shortest_route(a, [0.0, -2.5]),
            None,
            "inside the stub"
        );
    }

    #[test]
    fn the_way_round_the_wall_is_longer_than_the_straight_line() {
        let world = World::load("paper").unwrap();
        let space = FreeSpace::new(&world, PLAIN);
        // Either side of the lower wall stub (x = 0, y from −3 to −1.6).
        let (a, b) = ([-0.5, -2.5], [0.5, -2.5]);
        let field = space.field(b);
        let d = field.at(a);
        assert!(d > 2.5, "round the stub: {d}");
        // The carrot from there leads up the wall toward its end (y = −1.6), not through it.
        let w = field.waypoint(a, 0.5);
        assert!(w[1] > a[1] + 0.3 && w[0] < 0.0, "{w:?}");
        assert_eq!(field.waypoint([0.45, -2.5], 0.5), b);
        // Open floor: close to the straight line.
        let field = space.field([-2.0, -0.5]);
        let d = field.at([-2.0, 0.0]);
        assert!((d - 0.5).abs() < 0.05, "{d}");
        // Continuous along a straight drive: no jumps larger than the distance moved.
        let field = space.field([2.5, 2.5]);
        let mut last = field.at([-2.5, -2.6]);
        for k in 1..100 {
            let x = -2.5 + 0.02 * f64::from(k);
            let now = field.at([x, -2.6]);
            assert!(
                (now - last).abs() <= 0.03,
                "jump at x = {x}: {last} -> {now}"
            );
            last = now;
        }
    }

    #[test]
    fn the_distance_transform_is_exact_against_brute_force() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let (nx, ny) = (23, 17);
        for _ in 0..20 {
            let free: Vec<bool> = (0..nx * ny).map(|_| rng.random_bool(0.9)).collect();
            let fast = distance_transform(&free, nx, ny);
            for j in 0..ny as i64 {
                for i in 0..nx as i64 {
                    // Every blocked cell, and the ring round the grid.
                    let mut best = f64::INFINITY;
                    for q in -1..=ny as i64 {
                        for p in -1..=nx as i64 {
                            let inside = (0..nx as i64).contains(&p) && (0..ny as i64).contains(&q);
                            if !inside || !free[q as usize * nx + p as usize] {
                                best = best.min(((p - i) as f64).hypot((q - j) as f64));
                            }
                        }
                    }
                    let got = fast[j as usize * nx + i as usize];
                    assert!((got - best).abs() < 1e-9, "({i}, {j}): {got} vs {best}");
                }
            }
        }
    }

    #[test]
    fn the_map_route_follows_the_world_route_within_a_cell() {
        // The same world planned from its geometry and from its rasterised map: route
        // lengths agree to a few centimetres (half a cell of rasterisation either way).
        let world = World::load("paper").unwrap();
        let clear = PathClearance {
            blocked: 0.13,
            inflation: 0.35,
            weight: 6.0,
        };
        let map = OccupancyMap::of_world(&world, 0.05);
        let exact = FreeSpace::new(&world, clear).field([2.4, 0.6]);
        let gridded = FreeSpace::from_map(&map, clear);
        let origin = [map.origin[0], map.origin[1]];
        let to_grid = |p: [f64; 2]| [p[0] - origin[0], p[1] - origin[1]];
        let field = gridded.field(to_grid([2.4, 0.6]));
        for from in [[-2.0, -2.0], [1.6, -0.2], [-2.5, 2.5], [0.5, 0.5]] {
            let (a, b) = (exact.at(from), field.at(to_grid(from)));
            assert!((a - b).abs() < 0.1 + 0.03 * a, "from {from:?}: {a} vs {b}");
        }
    }

    #[test]
    fn unknown_cells_are_not_crossed() {
        // An empty 2 m × 1 m map split by a column of unknown cells: no route across.
        let (w, h) = (40, 20);
        let mut data = vec![0i8; w * h];
        for j in 0..h {
            data[j * w + 20] = -1;
        }
        let map = OccupancyMap {
            frame_id: "map".into(),
            resolution: 0.05,
            width: w,
            height: h,
            origin: [0.0, 0.0, 0.0],
            data,
        };
        let space = FreeSpace::from_map(&map, PLAIN);
        let field = space.field([1.5, 0.5]);
        assert!(field.reaches([1.2, 0.5]));
        assert!(!field.reaches([0.5, 0.5]));
    }

    #[test]
    fn the_route_takes_the_doorway_the_robot_fits_through() {
        // South of the tilted bar on `paper`, to the pocket east of it: the slot between the
        // bar's end and the box below it is 0.26 m wide, too narrow for the collision rule
        // (0.13 m either side of the centre). The plain shortest path squeezes through it;
        // the route with clearance goes round the bar's west end.
        let world = World::load("paper").unwrap();
        let (from, goal) = ([1.6, -0.2], [2.4, 0.6]);
        let clear = PathClearance {
            blocked: 0.13,
            inflation: 0.35,
            weight: 6.0,
        };
        let plain = FreeSpace::new(&world, PLAIN).field(goal).at(from);
        let field = FreeSpace::new(&world, clear).field(goal);
        let routed = field.at(from);
        assert!(plain < 1.4, "the slot: {plain}");
        assert!(routed > plain + 1.0, "round the bar: {routed} vs {plain}");
        // Following the carrot keeps the centre clear of the collision distance all the way.
        let mut p = from;
        for _ in 0..200 {
            let w = field.waypoint(p, 0.1);
            if w == goal {
                break;
            }
            assert!(world.distance_to_obstacles(w) > 0.13, "{w:?}");
            p = w;
        }
        assert_eq!(field.waypoint(p, 0.1), goal, "reached from {p:?}");
        // The potential stays in metres: it shrinks by about the distance driven.
        let next = field.waypoint(from, 0.5);
        let drop = routed - field.at(next);
        assert!((0.4..=0.6).contains(&drop), "{drop}");
    }
}
