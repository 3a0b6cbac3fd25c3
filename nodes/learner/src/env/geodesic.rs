//! Shortest-path distance to the goal through free space (Dijkstra on the world's grid),
//! for progress shaping that does not punish the detour out of a dead zone: with
//! Euclidean progress, backing away from a wall with the goal behind it costs reward; with
//! the path distance, every step along the way round earns it. Potential-based, so the
//! optimal policy is unchanged (Ng et al. 1999).

use std::{cmp::Reverse, collections::BinaryHeap};

use sim_stub::World;

/// Grid edge, metres.
const RESOLUTION: f64 = 0.05;

/// Where the robot centre fits, on a grid over the world's bounds.
#[derive(Clone, Debug)]
pub struct FreeSpace {
    shape: Shape,
    free: Vec<bool>,
}

impl FreeSpace {
    pub fn new(world: &World) -> Self {
        let b = world.spec.bounds;
        let nx = ((b.max[0] - b.min[0]) / RESOLUTION).ceil().max(1.0) as usize;
        let ny = ((b.max[1] - b.min[1]) / RESOLUTION).ceil().max(1.0) as usize;
        let radius = world.spec.robot.radius;
        let mut free = Vec::with_capacity(nx * ny);
        for j in 0..ny {
            for i in 0..nx {
                let p = [
                    b.min[0] + (i as f64 + 0.5) * RESOLUTION,
                    b.min[1] + (j as f64 + 0.5) * RESOLUTION,
                ];
                free.push(b.contains(p) && world.distance_to_obstacles(p) > radius);
            }
        }
        Self {
            shape: Shape {
                origin: b.min,
                nx,
                ny,
            },
            free,
        }
    }

    /// Path distances to `goal` from every free cell reachable from it.
    pub fn field(&self, goal: [f64; 2]) -> DistanceField {
        let shape = self.shape;
        let mut distance = vec![f64::INFINITY; shape.nx * shape.ny];
        let mut heap = BinaryHeap::new();
        // Seed the goal's cell and its neighbours with their exact straight-line distance.
        let (gi, gj) = shape.cell_of(goal);
        for dj in -1..=1 {
            for di in -1..=1 {
                if let Some(c) = shape.index(gi + di, gj + dj)
                    && self.free[c]
                {
                    let q = shape.centre(c);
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
            let (i, j) = ((c % shape.nx) as i64, (c / shape.nx) as i64);
            for (di, dj) in [
                (-1, 0),
                (1, 0),
                (0, -1),
                (0, 1),
                (-1, -1),
                (-1, 1),
                (1, -1),
                (1, 1),
            ] {
                let Some(n) = shape.index(i + di, j + dj) else {
                    continue;
                };
                // No corner cutting: a diagonal needs both side cells free.
                let sides = [shape.index(i + di, j), shape.index(i, j + dj)];
                if !self.free[n] || sides.iter().any(|s| s.is_none_or(|s| !self.free[s])) {
                    continue;
                }
                let d = distance[c] + RESOLUTION * ((di * di + dj * dj) as f64).sqrt();
                if d < distance[n] {
                    distance[n] = d;
                    heap.push((Reverse(key(d)), n));
                }
            }
        }
        DistanceField {
            space: shape,
            distance,
            goal,
        }
    }
}

/// Order for f64 distances in the heap (non-negative, so the bits order like the values).
fn key(d: f64) -> u64 {
    d.to_bits()
}

#[derive(Clone, Copy, Debug)]
struct Shape {
    origin: [f64; 2],
    nx: usize,
    ny: usize,
}

impl Shape {
    fn cell_of(&self, p: [f64; 2]) -> (i64, i64) {
        (
            ((p[0] - self.origin[0]) / RESOLUTION).floor() as i64,
            ((p[1] - self.origin[1]) / RESOLUTION).floor() as i64,
        )
    }

    fn index(&self, i: i64, j: i64) -> Option<usize> {
        (i >= 0 && j >= 0 && (i as usize) < self.nx && (j as usize) < self.ny)
            .then(|| j as usize * self.nx + i as usize)
    }

    fn centre(&self, c: usize) -> [f64; 2] {
        [
            self.origin[0] + ((c % self.nx) as f64 + 0.5) * RESOLUTION,
            self.origin[1] + ((c / self.nx) as f64 + 0.5) * RESOLUTION,
        ]
    }
}

/// Path distance to one goal.
#[derive(Clone, Debug)]
pub struct DistanceField {
    space: Shape,
    distance: Vec<f64>,
    goal: [f64; 2],
}

impl DistanceField {
    /// Path distance from `p`: the smallest of (cell distance + straight line from the cell
    /// centre) over the reached cells around `p`, so it varies smoothly between cells; the
    /// straight-line distance where none is reached (outside free space).
    pub fn at(&self, p: [f64; 2]) -> f64 {
        let (i, j) = self.space.cell_of(p);
        let mut best = f64::INFINITY;
        for dj in -1..=1 {
            for di in -1..=1 {
                if let Some(c) = self.space.index(i + di, j + dj)
                    && self.distance[c].is_finite()
                {
                    let q = self.space.centre(c);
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
        let (i, j) = self.space.cell_of(p);
        // Start from the best reached cell around p.
        let mut current = None;
        let mut best = f64::INFINITY;
        for dj in -1..=1 {
            for di in -1..=1 {
                if let Some(c) = self.space.index(i + di, j + dj)
                    && self.distance[c] < best
                {
                    best = self.distance[c];
                    current = Some(c);
                }
            }
        }
        let Some(mut c) = current else {
            return self.goal;
        };
        let mut travelled = {
            let q = self.space.centre(c);
            (q[0] - p[0]).hypot(q[1] - p[1])
        };
        while travelled < lookahead {
            let (ci, cj) = ((c % self.space.nx) as i64, (c / self.space.nx) as i64);
            let mut next = None;
            let mut lowest = self.distance[c];
            for dj in -1..=1 {
                for di in -1..=1 {
                    if let Some(n) = self.space.index(ci + di, cj + dj)
                        && self.distance[n] < lowest
                    {
                        lowest = self.distance[n];
                        next = Some(n);
                    }
                }
            }
            let Some(n) = next else { return self.goal };
            let (a, b) = (self.space.centre(c), self.space.centre(n));
            travelled += (a[0] - b[0]).hypot(a[1] - b[1]);
            c = n;
        }
        self.space.centre(c)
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
