//! Environment steps per second of pernav_gym's Rust core with no Python in the loop:
//! [`GymVectorEnv`] on `paper` with 1, 16 and 64 worlds, random actions, episodes reset as
//! they end, with and without the shield's action masks; the median of 3 runs of 3 s
//! each, as `nodes/gym/benches/speed.py` measures the same worlds from Python.
//!
//!   cargo bench -p learner --bench gym

use std::time::Instant;

use learner::{
    config::Profile,
    run::gym::vector::{Autoreset, GymVectorEnv},
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn rate(worlds: usize, threads: usize, masks: bool) -> f64 {
    let params = [("world".to_owned(), "paper".to_owned())];
    let mut env = GymVectorEnv::new(
        Profile::Tuned,
        &params,
        worlds,
        Autoreset::NextStep,
        threads,
        masks,
    )
    .unwrap();
    env.reset(Some(0)).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let mut runs: Vec<f64> = (0..3)
        .map(|_| {
            let (start, mut steps) = (Instant::now(), 0_usize);
            while start.elapsed().as_secs_f64() < 3.0 {
                let actions: Vec<i64> = (0..worlds).map(|_| rng.random_range(0..20)).collect();
                std::hint::black_box(env.step(&actions).unwrap());
                steps += worlds;
            }
            steps as f64 / start.elapsed().as_secs_f64()
        })
        .collect();
    runs.sort_by(f64::total_cmp);
    runs[1]
}

fn main() {
    println!("| worlds | threads | env steps/s | with the shield's masks |\n|---|---|---|---|");
    for (worlds, threads) in [(1, 1), (16, 1), (16, 2), (64, 1), (64, 2)] {
        println!(
            "| {worlds} | {threads} | {:.0} | {:.0} |",
            rate(worlds, threads, false),
            rate(worlds, threads, true)
        );
    }
}
