//! The statistics the paper does not report: percentile-bootstrap confidence intervals
//! over seeds, the interquartile mean (IQM) and IQM differences between methods with
//! stratified bootstrap intervals, and the probability of improvement, as rliable does
//! (Agarwal et al., "Deep RL at the Edge of the Statistical Precipice", 2021).

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// Bootstrap resamples per interval.
pub const RESAMPLES: usize = 10_000;

/// A point estimate with its 95 % interval.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Estimate {
    pub value: f64,
    pub low: f64,
    pub high: f64,
}

impl Estimate {
    pub fn show(&self, digits: usize) -> String {
        if self.value.is_nan() {
            return "n/a".into();
        }
        format!(
            "{:.d$} [{:.d$}, {:.d$}]",
            self.value,
            self.low,
            self.high,
            d = digits
        )
    }
}

pub fn mean(x: &[f64]) -> f64 {
    if x.is_empty() {
        f64::NAN
    } else {
        x.iter().sum::<f64>() / x.len() as f64
    }
}

/// Mean of the middle 50 %: scores sorted, a quarter dropped from each end, with the
/// boundary scores weighted by the fraction of them inside (rliable's IQM, exact for any n).
pub fn iqm(x: &[f64]) -> f64 {
    if x.is_empty() {
        return f64::NAN;
    }
    let mut v = x.to_vec();
    v.sort_by(f64::total_cmp);
    let n = v.len() as f64;
    let (lo, hi) = (0.25 * n, 0.75 * n);
    let mut sum = 0.0;
    for (i, value) in v.iter().enumerate() {
        // Overlap of the score's slot [i, i+1) with [lo, hi).
        let w = ((i as f64 + 1.0).min(hi) - (i as f64).max(lo)).max(0.0);
        sum += w * value;
    }
    sum / (hi - lo)
}

fn percentile(sorted: &[f64], p: f64) -> f64 {
    let k = (p * (sorted.len() - 1) as f64).round() as usize;
    sorted[k.min(sorted.len() - 1)]
}

fn resample(x: &[f64], rng: &mut ChaCha8Rng) -> Vec<f64> {
    (0..x.len())
        .map(|_| x[rng.random_range(0..x.len())])
        .collect()
}

fn interval(value: f64, mut draws: Vec<f64>) -> Estimate {
    draws.retain(|d| d.is_finite());
    if draws.is_empty() || !value.is_finite() {
        return Estimate {
            value,
            low: f64::NAN,
            high: f64::NAN,
        };
    }
    draws.sort_by(f64::total_cmp);
    Estimate {
        value,
        low: percentile(&draws, 0.025),
        high: percentile(&draws, 0.975),
    }
}

/// `statistic(x)` with a 95 % percentile-bootstrap interval (runs resampled with replacement).
pub fn bootstrap(x: &[f64], statistic: fn(&[f64]) -> f64, seed: u64) -> Estimate {
    bootstrap_n(x, statistic, seed, RESAMPLES)
}

/// As [`bootstrap`] with `resamples` draws (a figure's band has hundreds of points).
pub fn bootstrap_n(
    x: &[f64],
    statistic: fn(&[f64]) -> f64,
    seed: u64,
    resamples: usize,
) -> Estimate {
    if x.is_empty() {
        return interval(f64::NAN, vec![]);
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let draws = (0..resamples)
        .map(|_| statistic(&resample(x, &mut rng)))
        .collect();
    interval(statistic(x), draws)
}

/// `statistic(a) − statistic(b)` with a stratified bootstrap interval (each group
/// resampled within itself).
pub fn bootstrap_difference(
    a: &[f64],
    b: &[f64],
    statistic: fn(&[f64]) -> f64,
    seed: u64,
) -> Estimate {
    if a.is_empty() || b.is_empty() {
        return interval(f64::NAN, vec![]);
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let draws = (0..RESAMPLES)
        .map(|_| statistic(&resample(a, &mut rng)) - statistic(&resample(b, &mut rng)))
        .collect();
    interval(statistic(a) - statistic(b), draws)
}

/// P(X > Y) for a run X of `a` and a run Y of `b`, ties counting half (rliable's
/// probability of improvement, the Mann–Whitney U statistic scaled to [0, 1]).
pub fn probability_of_improvement(a: &[f64], b: &[f64]) -> f64 {
    if a.is_empty() || b.is_empty() {
        return f64::NAN;
    }
    let mut wins = 0.0;
    for x in a {
        for y in b {
            wins += if x > y {
                1.0
            } else if x == y {
                0.5
            } else {
                0.0
            };
        }
    }
    wins / (a.len() * b.len()) as f64
}

/// Mean time of `a` over mean time of `b` on the trials both finished (`None`: not
/// finished), `a` holding one row per seed over the same trials as `b`; with a two-level
/// bootstrap interval that resamples seeds and, shared by every seed as in the runs, trials.
/// Below 1: `a` is faster on the same trials, and the interval says whether that is noise.
pub fn paired_time_ratio(a: &[Vec<Option<f64>>], b: &[Option<f64>], seed: u64) -> Estimate {
    let ratio = |seeds: &[usize], trials: &[usize]| {
        let (mut ta, mut tb) = (0.0, 0.0);
        for &s in seeds {
            for &t in trials {
                if let (Some(Some(x)), Some(Some(y))) = (a[s].get(t), b.get(t)) {
                    ta += x;
                    tb += y;
                }
            }
        }
        if tb > 0.0 { ta / tb } else { f64::NAN }
    };
    if a.is_empty() || b.is_empty() || a.iter().any(|row| row.len() != b.len()) {
        return interval(f64::NAN, vec![]);
    }
    let seeds: Vec<usize> = (0..a.len()).collect();
    let trials: Vec<usize> = (0..b.len()).collect();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let pick = |n: usize, rng: &mut ChaCha8Rng| -> Vec<usize> {
        (0..n).map(|_| rng.random_range(0..n)).collect()
    };
    let draws = (0..RESAMPLES / 5)
        .map(|_| {
            let s = pick(seeds.len(), &mut rng);
            let t = pick(trials.len(), &mut rng);
            ratio(&s, &t)
        })
        .collect();
    interval(ratio(&seeds, &trials), draws)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn iqm_matches_scipy_trim_mean_where_n_is_a_multiple_of_four() {
        // scipy.stats.trim_mean([1..8], 0.25) = mean(3, 4, 5, 6) = 4.5
        let x: Vec<f64> = (1..=8).map(f64::from).collect();
        assert!((iqm(&x) - 4.5).abs() < 1e-12);
        // One outlier does not move it.
        let mut y = x.clone();
        y[7] = 1e9;
        assert!((iqm(&y) - 4.5).abs() < 1e-12);
    }

    #[test]
    fn iqm_weights_boundary_scores_for_five_runs() {
        // n = 5: [1.25, 3.75) → 0.75·x₂ + x₃ + 0.75·x₄ over 2.5.
        let x = [10.0, 20.0, 30.0, 40.0, 50.0];
        assert!((iqm(&x) - (0.75 * 20.0 + 30.0 + 0.75 * 40.0) / 2.5).abs() < 1e-12);
    }

    #[test]
    fn bootstrap_interval_brackets_the_mean_and_shrinks_with_agreement() {
        let spread = [60.0, 70.0, 80.0, 90.0, 100.0];
        let e = bootstrap(&spread, mean, 1);
        assert_eq!(e.value, 80.0);
        assert!(e.low < 80.0 && e.high > 80.0 && e.low >= 60.0 && e.high <= 100.0);
        let same = bootstrap(&[85.0; 5], mean, 1);
        assert_eq!((same.low, same.high), (85.0, 85.0));
    }

    #[test]
    fn paired_ratio_counts_only_trials_both_finished_and_sees_a_steady_gain() {
        // `a` is 10 % faster on every trial both finished; its failure on trial 2 and the
        // baseline's on trial 3 must not count.
        let b: Vec<Option<f64>> = (0..200)
            .map(|i| (i != 3).then_some(10.0 + (i % 7) as f64))
            .collect();
        let a: Vec<Vec<Option<f64>>> = (0..5)
            .map(|_| {
                b.iter()
                    .enumerate()
                    .map(|(i, t)| {
                        if i == 2 {
                            None
                        } else {
                            Some(t.unwrap_or(99.0) * 0.9)
                        }
                    })
                    .collect()
            })
            .collect();
        let r = paired_time_ratio(&a, &b, 1);
        assert!((r.value - 0.9).abs() < 1e-12, "{r:?}");
        assert!(
            r.low <= r.value && r.value <= r.high && r.high < 1.0,
            "{r:?}"
        );
        // Noise either way around parity: the interval takes in 1.
        let noisy: Vec<Vec<Option<f64>>> = (0..5)
            .map(|s| {
                b.iter()
                    .enumerate()
                    .map(|(i, t)| t.map(|t| t * if (i + s) % 2 == 0 { 1.2 } else { 0.8 }))
                    .collect()
            })
            .collect();
        let r = paired_time_ratio(&noisy, &b, 1);
        assert!(r.low < 1.0 && r.high > 1.0, "{r:?}");
        // Rows of another length are another set of trials.
        assert!(paired_time_ratio(&[vec![Some(1.0)]], &b, 1).value.is_nan());
    }

    #[test]
    fn difference_of_separated_groups_excludes_zero() {
        let d = bootstrap_difference(&[90.0, 95.0, 99.0], &[10.0, 20.0, 15.0], iqm, 3);
        assert!(d.low > 0.0, "{d:?}");
        assert_eq!(
            probability_of_improvement(&[90.0, 95.0], &[10.0, 95.0]),
            0.625
        );
    }
}
