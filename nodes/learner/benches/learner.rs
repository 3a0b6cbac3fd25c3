//! The learner's hot paths, release build, 2 libtorch threads:
//! - one DDQN update (batch 64, 17 → 512 → 512 → 25, Huber, Adam, grad-norm clip),
//!   to compare with `benches/update_step.py` (the same step in PyTorch);
//! - PER sample(64) + priority update at 10^6 capacity, to compare with
//!   `benches/per_cpprb.py` (PyPI cpprb);
//! - uniform sample(64) at 10^6 for reference.
//!
//!     cargo bench -p learner --bench learner

use criterion::{Criterion, criterion_group, criterion_main};
use learner::{
    Agent, AgentConfig,
    replay::{Prioritized, PrioritizedConfig, ReplayBuffer, Transition, Uniform},
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const OBS: usize = 17;

fn filled(buffer: &mut dyn ReplayBuffer, n: usize, rng: &mut ChaCha8Rng) {
    for k in 0..n {
        buffer.push(Transition {
            observation: (0..OBS).map(|_| rng.random()).collect(),
            action: (k % 25) as i64,
            reward: rng.random(),
            next_observation: (0..OBS).map(|_| rng.random()).collect(),
            terminal: k % 50 == 0,
            steps: 1,
            demonstration: false,
        });
    }
}

fn bench(c: &mut Criterion) {
    tch::set_num_threads(
        std::env::var("BENCH_THREADS")
            .ok()
            .and_then(|s| s.parse().ok())
            .unwrap_or(2),
    );
    tch::manual_seed(0);
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let mut small = Uniform::new(10_000, OBS);
    filled(&mut small, 10_000, &mut rng);
    // Fresh batches in turn, as in training: one batch fitted thousands of times drives the
    // gradients and Adam's second moments into denormals, which the CPU steps slowly.
    let batches: Vec<_> = (0..256).map(|_| small.sample(64, 0.0, &mut rng)).collect();
    let mut agent = Agent::new(AgentConfig::default(), OBS, 25, tch::Device::Cpu, 0).unwrap();
    let mut k = 0;
    c.bench_function("ddqn_update_batch64", |b| {
        b.iter(|| {
            k = (k + 1) % batches.len();
            std::hint::black_box(agent.train(&batches[k]).unwrap().loss)
        })
    });

    let mut per = Prioritized::new(1_000_000, OBS, PrioritizedConfig::default());
    filled(&mut per, 1_000_000, &mut rng);
    let td: Vec<f32> = (0..64).map(|_| rng.random::<f32>() * 2.0).collect();
    c.bench_function("per_sample64_update_1e6", |b| {
        b.iter(|| {
            let batch = per.sample(64, 0.5, &mut rng);
            per.update_priorities(&batch.indices, &td);
            std::hint::black_box(batch.weights[0])
        })
    });
    let mut uniform = Uniform::new(1_000_000, OBS);
    filled(&mut uniform, 1_000_000, &mut rng);
    c.bench_function("uniform_sample64_1e6", |b| {
        b.iter(|| std::hint::black_box(uniform.sample(64, 0.5, &mut rng).rewards[0]))
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
