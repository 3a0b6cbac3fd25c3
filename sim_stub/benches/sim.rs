//! In-process simulator speed on `paper` with the 360-beam lidar: one control step (0.1 s
//! of physics at 50 Hz, then a scan), BVH ray casts against brute force in the same run.
//!
//!     cargo bench -p sim_stub --bench sim

use criterion::{Criterion, criterion_group, criterion_main};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use sim_stub::{Simulator, Velocity, World};

fn drive(sim: &mut Simulator, k: &mut u64) {
    // A fixed, varied command pattern; reset on contact so the robot keeps moving.
    *k += 1;
    let command = Velocity {
        linear: 0.22,
        angular: ((*k % 17) as f64 - 8.0) * 0.3,
    };
    sim.set_command(command).unwrap();
    if sim.step(0.1).contact {
        sim.reset_episode_random(None).unwrap();
    }
}

fn bench(c: &mut Criterion) {
    let world = World::load("paper").unwrap();
    let mut group = c.benchmark_group("paper_360_beams");
    let mut sim = Simulator::new(world.clone(), 1, 50.0).unwrap();
    let mut ranges = Vec::with_capacity(360);
    let mut k = 0;
    group.bench_function("step_and_scan_bvh", |b| {
        b.iter(|| {
            drive(&mut sim, &mut k);
            sim.scan_into(&mut ranges);
            std::hint::black_box(&ranges);
        })
    });
    let mut sim = Simulator::new(world.clone(), 1, 50.0).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let mut k = 0;
    group.bench_function("step_and_scan_brute_force", |b| {
        b.iter(|| {
            drive(&mut sim, &mut k);
            let ranges = sim
                .lidar()
                .scan_brute_force(sim.world(), sim.pose(), &mut rng);
            std::hint::black_box(ranges);
        })
    });
    let mut sim = Simulator::new(world, 1, 50.0).unwrap();
    group.bench_function("scan_only_bvh", |b| {
        b.iter(|| {
            sim.scan_into(&mut ranges);
            std::hint::black_box(&ranges);
        })
    });
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
