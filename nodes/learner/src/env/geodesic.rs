//! Shortest-path distance to the goal through free space (Dijkstra on the world's grid),
//! for progress shaping that does not punish the detour out of a dead zone: with
//! Euclidean progress, backing away from a wall with the goal behind it costs reward; with
//! the path distance, every step along the way round earns it. Potential-based, so the
//! optimal policy is unchanged (Ng et al. 1999).

use std::{cmp::Reverse, collections::BinaryHeap};

use sim_stub::World;

use super::grid::Grid;

/// Where the robot centre fits, on a grid over the world's bounds.
#[derive(Clone, Debug)]
pub struct FreeSpace {
    grid: Grid,
    free: Vec<bool>,
}

impl FreeSpace {
    pub fn new(world: &World) -> Self {
        let b = world.spec.bounds;
        let grid = Grid::over(&b);
        let radius = world.spec.robot.radius;
        let free = grid
            .centres()
            .map(|p| b.contains(p) && world.distance_to_obstacles(p) > radius)
            .collect();
        Self { grid, free }
    }

    /// Path distances to `goal` from every free cell reachable from it.
    pub fn field(&self, goal: [f64; 2]) -> DistanceField {
        let grid = self.grid;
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
                    heap.push((Reverse(key(d)), c));
                }
            }
        }
        while let Some((Reverse(k), c)) = heap.pop() {
            if k > key(distance[c]) {
                continue;
            }
            for (n, length) in grid.moves(c, |n| self.free[n]) {
                let d = distance[c] + length;
                if d < distance[n] {
                    distance[n] = d;
                    heap.push((Reverse(key(d)), n));
                }
            }
        }
        DistanceField {
            grid,
            distance,
            goal,
        }
    }
}

/// Order for f64 distances in the heap (non-negative, so the bits order like the values).
fn key(d: f64) -> u64 {
    d.to_bits()
}

/// Path distance to one goal.
#[derive(Clone, Debug)]
pub struct DistanceField {
    grid: Grid,
    distance: Vec<f64>,
    goal: [f64; 2],
}

impl DistanceField {
    /// Path distance from `p`: the smallest of (cell distance + straight line from the cell
    /// centre) over the reached cells around `p`, so it varies smoothly between cells; the
    /// straight-line distance where none is reached (outside free space).
    pub fn at(&self, p: [f64; 2]) -> f64 {
        let (i, j) = self.grid.cell_of(p);
        let mut best = f64::INFINITY;
        for dj in -1..=1 {
            for di in -1..=1 {
                if let Some(c) = self.grid.index(i + di, j + dj)
                    && self.distance[c].is_finite()
                {
                    let q = self.grid.centre(c);
                    best = best.min(self.distance[c] + (q[0] - p[0]).hypot(q[1] - p[1]));
                }
            }
        }
        let straight = (self.goal[0] - p[0]).hypot(self.goal[1] - p[1]);
        if best.is_finite() {
            best.max(straight)
        } else {
            straight
        }
    }
}

impl DistanceField {
    /// The point about `lookahead` metres along the shortest path from `p` (steepest descent
    /// over the grid), or the goal when it is nearer than that: the carrot a global planner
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
            let Some(n) = self.lowest_around(self.grid.coordinates(c), self.distance[c]) else {
                return self.goal;
            };
            let (a, b) = (self.grid.centre(c), self.grid.centre(n));
            travelled += (a[0] - b[0]).hypot(a[1] - b[1]);
            c = n;
        }
        self.grid.centre(c)
    }
}

impl DistanceField {
    /// The cell of the 3 × 3 block around `(i, j)` with the smallest distance below `below`
    /// (the first of equals in row order).
    fn lowest_around(&self, (i, j): (i64, i64), below: f64) -> Option<usize> {
        let mut lowest = below;
        let mut found = None;
        for dj in -1..=1 {
            for di in -1..=1 {
                if let Some(c) = self.grid.index(i + di, j + dj)
                    && self.distance[c] < lowest
                {
                    lowest = self.distance[c];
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

    #[test]
    fn the_way_round_the_wall_is_longer_than_the_straight_line() {
        let world = World::from_file(&sim_stub::world_path("paper")).unwrap();
        let space = FreeSpace::new(&world);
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
}
