//! The cost of planning a route per goal on a 20 m × 20 m map at 0.05 m (400 × 400 cells,
//! what map_server serves for a large room): the clearance of every cell (exact distance
//! transform) and the inflation weights once per map, then the cost field (Dijkstra over
//! the grid) once per goal; and one waypoint lookup, which runs every control step.
//!
//!     cargo bench -p learner --bench route

use criterion::{Criterion, criterion_group, criterion_main};
use learner::env::{FreeSpace, PathClearance};
use sim_stub::world::OccupancyMap;

/// A 20 m × 20 m room of 600 cylinders (radius 0.1 m) at seeded random places, rasterised
/// as sim_stub publishes its map.
fn big_map() -> OccupancyMap {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    let mut text = String::from(
        "name: big\nbounds: {min: [0, 0], max: [20, 20]}\n\
         walls:\n  - polyline: [[0, 0], [20, 0], [20, 20], [0, 20], [0, 0]]\nobstacles:\n",
    );
    for _ in 0..600 {
        let (x, y): (f64, f64) = (rng.random_range(0.5..19.5), rng.random_range(0.5..19.5));
        text += &format!("  - circle: {{center: [{x:.3}, {y:.3}], radius: 0.1}}\n");
    }
    let spec = sim_stub::WorldSpec::from_yaml(&text, "big").expect("a valid world file");
    let world = sim_stub::World::new(spec).expect("a valid world");
    OccupancyMap::of_world(&world, 0.05)
}

fn bench(c: &mut Criterion) {
    let map = big_map();
    let clearance = PathClearance {
        blocked: 0.13,
        inflation: 0.35,
        weight: 6.0,
    };
    let mut group = c.benchmark_group("route 20 m x 20 m at 0.05 m");
    group.sample_size(10);
    group.bench_function("free space (distance transform, weights)", |b| {
        b.iter(|| FreeSpace::from_map(&map, clearance))
    });
    let space = FreeSpace::from_map(&map, clearance);
    // A goal near one corner and a robot near the other that the route joins, so the field
    // covers the map's main free region.
    let free: Vec<[f64; 2]> = (1..399)
        .map(|k| [0.05 * k as f64 + 0.025, 0.05 * k as f64 + 0.025])
        .filter(|&p| space.is_free(p))
        .collect();
    let (goal, robot) = free
        .iter()
        .flat_map(|&g| free.iter().rev().map(move |&r| (g, r)))
        .find(|&(g, r)| space.field(g).reaches(r))
        .expect("two joined free cells on the diagonal");
    let field = space.field(goal);
    let reached = (0..400 * 400)
        .filter(|c| {
            field.reaches([
                0.05 * (c % 400) as f64 + 0.025,
                0.05 * (c / 400) as f64 + 0.025,
            ])
        })
        .count();
    println!("goal {goal:?}, robot {robot:?}: the field reaches {reached} of 160000 cells");
    group.bench_function("cost field to one goal (Dijkstra)", |b| {
        b.iter(|| space.field(goal))
    });
    group.bench_function("waypoint lookup (each control step)", |b| {
        b.iter(|| field.waypoint(robot, 0.5))
    });
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
