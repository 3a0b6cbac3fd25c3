//! A grid over a world's bounds (5 cm) or a map's cells: cell indices, centres and the
//! 8-connected moves between free cells that A* and Dijkstra share (no corner cutting).

use sim_stub::world::Region;

/// Grid edge over a world's bounds, metres.
pub const RESOLUTION: f64 = 0.05;

/// The eight moves, straight ones first.
const MOVES: [(i64, i64); 8] = [
    (-1, 0),
    (1, 0),
    (0, -1),
    (0, 1),
    (-1, -1),
    (-1, 1),
    (1, -1),
    (1, 1),
];

#[derive(Clone, Copy, Debug)]
pub struct Grid {
    origin: [f64; 2],
    resolution: f64,
    nx: usize,
    ny: usize,
}

impl Grid {
    pub fn over(bounds: &Region) -> Self {
        let cells = |lo: f64, hi: f64| ((hi - lo) / RESOLUTION).ceil().max(1.0) as usize;
        Self {
            origin: bounds.min,
            resolution: RESOLUTION,
            nx: cells(bounds.min[0], bounds.max[0]),
            ny: cells(bounds.min[1], bounds.max[1]),
        }
    }

    /// `nx` × `ny` cells of edge `resolution` from `origin` (a map's cells in its own axes).
    pub fn cells(origin: [f64; 2], resolution: f64, nx: usize, ny: usize) -> Self {
        Self {
            origin,
            resolution,
            nx,
            ny,
        }
    }

    /// Cell edge, metres.
    pub fn resolution(&self) -> f64 {
        self.resolution
    }

    pub fn len(&self) -> usize {
        self.nx * self.ny
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Cell coordinates of `p` (possibly outside the grid).
    pub fn cell_of(&self, p: [f64; 2]) -> (i64, i64) {
        (
            ((p[0] - self.origin[0]) / self.resolution).floor() as i64,
            ((p[1] - self.origin[1]) / self.resolution).floor() as i64,
        )
    }

    /// The index of cell (i, j), `None` outside the grid.
    pub fn index(&self, i: i64, j: i64) -> Option<usize> {
        (i >= 0 && j >= 0 && (i as usize) < self.nx && (j as usize) < self.ny)
            .then(|| j as usize * self.nx + i as usize)
    }

    /// The index of the cell holding `p`, `None` outside the grid.
    pub fn index_of(&self, p: [f64; 2]) -> Option<usize> {
        let (i, j) = self.cell_of(p);
        self.index(i, j)
    }

    /// Coordinates of cell `c`.
    pub fn coordinates(&self, c: usize) -> (i64, i64) {
        ((c % self.nx) as i64, (c / self.nx) as i64)
    }

    pub fn centre(&self, c: usize) -> [f64; 2] {
        let (i, j) = self.coordinates(c);
        [
            self.origin[0] + (i as f64 + 0.5) * self.resolution,
            self.origin[1] + (j as f64 + 0.5) * self.resolution,
        ]
    }

    /// Every cell's centre, in index order.
    pub fn centres(&self) -> impl Iterator<Item = [f64; 2]> + '_ {
        (0..self.len()).map(|c| self.centre(c))
    }

    /// The free cells one move from `c` with the move's length, metres; a diagonal only
    /// where both side cells are free.
    pub fn moves(&self, c: usize, free: impl Fn(usize) -> bool) -> Vec<(usize, f64)> {
        let (i, j) = self.coordinates(c);
        let mut out = Vec::with_capacity(8);
        for (di, dj) in MOVES {
            let Some(n) = self.index(i + di, j + dj) else {
                continue;
            };
            let sides = [self.index(i + di, j), self.index(i, j + dj)];
            if !free(n) || sides.iter().any(|s| s.is_none_or(|s| !free(s))) {
                continue;
            }
            out.push((n, self.resolution * ((di * di + dj * dj) as f64).sqrt()));
        }
        out
    }
}
