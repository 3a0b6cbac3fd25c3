//! Where the robot centre can be: a grid over the bounds, each cell free when the robot
//! disc placed at its centre touches nothing, labelled by connected component, so that
//! episodes only pair a start with a goal the robot can actually reach.

use std::collections::VecDeque;

use parry2d::{math::Pose, query::PointQuery, shape::Compound};

use super::{
    spec::{Point2, Region, WorldSpec},
    v,
};

/// Cell edge, metres; coarse enough to build in milliseconds, fine next to a 0.1 m robot.
const RESOLUTION: f64 = 0.05;
/// Extra margin on the robot radius when marking cells free.
const MARGIN: f64 = 0.01;

#[derive(Clone, Debug)]
pub struct Occupancy {
    origin: Point2,
    resolution: f64,
    nx: usize,
    ny: usize,
    /// Connected-component label per cell, `None` for blocked cells.
    labels: Vec<Option<u32>>,
}

impl Occupancy {
    pub(crate) fn new(compound: &Compound, spec: &WorldSpec) -> Self {
        let b = spec.bounds;
        let resolution = RESOLUTION;
        let nx = ((b.max[0] - b.min[0]) / resolution).ceil().max(1.0) as usize;
        let ny = ((b.max[1] - b.min[1]) / resolution).ceil().max(1.0) as usize;
        let clear = spec.robot.radius + MARGIN;
        let mut free = vec![false; nx * ny];
        for j in 0..ny {
            for i in 0..nx {
                let p = [
                    b.min[0] + (i as f64 + 0.5) * resolution,
                    b.min[1] + (j as f64 + 0.5) * resolution,
                ];
                let inside = p[0] - clear >= b.min[0]
                    && p[0] + clear <= b.max[0]
                    && p[1] - clear >= b.min[1]
                    && p[1] + clear <= b.max[1];
                free[j * nx + i] = inside
                    && f64::from(compound.distance_to_point(&Pose::IDENTITY, v(p), true)) >= clear;
            }
        }
        let mut labels = vec![None; nx * ny];
        let mut next = 0u32;
        for start in 0..nx * ny {
            if !free[start] || labels[start].is_some() {
                continue;
            }
            labels[start] = Some(next);
            let mut queue = VecDeque::from([start]);
            while let Some(c) = queue.pop_front() {
                let (i, j) = (c % nx, c / nx);
                let neighbours = [
                    (i > 0).then(|| c - 1),
                    (i + 1 < nx).then(|| c + 1),
                    (j > 0).then(|| c - nx),
                    (j + 1 < ny).then(|| c + nx),
                ];
                for n in neighbours.into_iter().flatten() {
                    if free[n] && labels[n].is_none() {
                        labels[n] = Some(next);
                        queue.push_back(n);
                    }
                }
            }
            next += 1;
        }
        Self {
            origin: b.min,
            resolution,
            nx,
            ny,
            labels,
        }
    }

    fn cell(&self, p: Point2) -> Option<usize> {
        let i = ((p[0] - self.origin[0]) / self.resolution).floor();
        let j = ((p[1] - self.origin[1]) / self.resolution).floor();
        (i >= 0.0 && j >= 0.0 && (i as usize) < self.nx && (j as usize) < self.ny)
            .then(|| j as usize * self.nx + i as usize)
    }

    /// The component of the cell holding `p`, `None` if blocked or outside.
    pub fn component(&self, p: Point2) -> Option<u32> {
        self.labels[self.cell(p)?]
    }

    /// Whether the robot can drive from `a` to `b` (both in free cells of one component).
    pub fn connected(&self, a: Point2, b: Point2) -> bool {
        matches!((self.component(a), self.component(b)), (Some(x), Some(y)) if x == y)
    }

    /// Centres of the free cells within `region`.
    pub fn free_cells_in(&self, region: &Region) -> Vec<Point2> {
        let mut out = Vec::new();
        for j in 0..self.ny {
            for i in 0..self.nx {
                let p = [
                    self.origin[0] + (i as f64 + 0.5) * self.resolution,
                    self.origin[1] + (j as f64 + 0.5) * self.resolution,
                ];
                if region.contains(p) && self.labels[j * self.nx + i].is_some() {
                    out.push(p);
                }
            }
        }
        out
    }

    /// Whether some free cell of `from` shares a component with some free cell of `to`.
    pub fn any_reachable(&self, from: &Region, to: &Region) -> bool {
        let sources: std::collections::HashSet<u32> = self
            .free_cells_in(from)
            .iter()
            .filter_map(|p| self.component(*p))
            .collect();
        self.free_cells_in(to)
            .iter()
            .filter_map(|p| self.component(*p))
            .any(|c| sources.contains(&c))
    }
}
