//! One decision of a shipped policy: Q(s, ·) of one observation and its argmax, by
//! libtorch's agent (`learner drive`) and by the plain-Rust network (`pernav_drive`), on one
//! thread, plain and acting on the mirror (a batch of two).
//!
//!     cargo bench -p learner --bench policy

use std::path::Path;

use criterion::{Criterion, criterion_group, criterion_main};
use learner::{Policy, checkpoint};

fn bench(c: &mut Criterion) {
    tch::set_num_threads(1);
    let results = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../results");
    for (label, dir) in [
        ("paper 512 x 2", "table2/ddqn_per_paper"),
        (
            "generalist 512 x 2, mirrored",
            "generalisation-mirror/ddqn_per_gen_mirror",
        ),
    ] {
        let dir = results.join(dir);
        let (agent, config) = checkpoint::load_agent(&dir, tch::Device::Cpu).expect("a checkpoint");
        let (plain, _) = checkpoint::load_mlp(&dir).expect("a checkpoint");
        // An observation of the right width with varied values.
        let observation: Vec<f32> = (0..config.observation.dim())
            .map(|i| ((i * 37 % 17) as f32) / 17.0)
            .collect();
        let mut group = c.benchmark_group(format!("one decision, {label}"));
        group.bench_function("libtorch", |b| {
            b.iter(|| agent.greedy_batch(std::hint::black_box(&observation), &mut []))
        });
        group.bench_function("plain Rust (nalgebra, f64)", |b| {
            b.iter(|| plain.greedy_batch(std::hint::black_box(&observation), &mut []))
        });
        group.finish();
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
