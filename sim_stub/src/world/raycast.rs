//! Ray casting against the world's ray compound: the lidar's one query, and a brute-force
//! twin the tests and benchmarks hold it to.

use parry2d::{
    math::{Pose, Vector},
    partitioning::TraversalAction,
    query::Ray,
};

use super::{Point2, World, v};

impl World {
    /// Distance along the unit direction `dir` from `origin` to the first surface, if any
    /// within `max`.
    ///
    /// # Performance
    /// A depth-first walk of the compound's BVH that prunes every node whose box the ray
    /// enters beyond the nearest hit so far (a slab test with a precomputed inverse
    /// direction); about 1.7× faster here than parry's best-first `Compound::cast_ray`,
    /// which keeps a priority queue per ray.
    pub fn cast_ray(&self, origin: Point2, dir: [f32; 2], max: f32) -> Option<f32> {
        let ray = Ray::new(v(origin), Vector::new(dir[0], dir[1]));
        let (o, inv) = ([ray.origin.x, ray.origin.y], [1.0 / dir[0], 1.0 / dir[1]]);
        let entry = |mins: Vector, maxs: Vector| -> f32 {
            let (mut t0, mut t1) = (0.0f32, f32::MAX);
            for (axis, (lo, hi)) in [(mins.x, maxs.x), (mins.y, maxs.y)].into_iter().enumerate() {
                let (a, b) = ((lo - o[axis]) * inv[axis], (hi - o[axis]) * inv[axis]);
                // NaN (a zero direction component with the origin on the slab) keeps the bounds.
                t0 = t0.max(a.min(b));
                t1 = t1.min(a.max(b));
            }
            if t0 <= t1 { t0 } else { f32::MAX }
        };
        let shapes = self.ray_compound.shapes();
        let mut best = max;
        let mut hit = false;
        self.ray_compound.bvh().traverse(|node| {
            if entry(node.mins(), node.maxs()) > best {
                return TraversalAction::Prune;
            }
            if let Some(leaf) = node.leaf_data() {
                let (pose, shape) = &shapes[leaf as usize];
                // Walls and polygon edges sit at the identity pose: skip the ray transform.
                let toi = if *pose == Pose::IDENTITY {
                    shape.cast_local_ray(&ray, best, true)
                } else {
                    shape.cast_ray(pose, &ray, best, true)
                };
                if let Some(t) = toi {
                    best = t;
                    hit = true;
                }
            }
            TraversalAction::Continue
        });
        hit.then_some(best)
    }

    /// The same query by testing every shape in turn: the reference for tests and benches.
    pub fn cast_ray_brute_force(&self, origin: Point2, dir: [f32; 2], max: f32) -> Option<f32> {
        let ray = Ray::new(v(origin), Vector::new(dir[0], dir[1]));
        self.ray_compound
            .shapes()
            .iter()
            .filter_map(|(pose, shape)| shape.cast_ray(pose, &ray, max, true))
            .min_by(f32::total_cmp)
    }
}
