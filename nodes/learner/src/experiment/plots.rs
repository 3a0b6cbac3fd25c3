//! The figures (plotters, PNG): Fig. 3's learning curves with a confidence band per method,
//! and evaluation trajectories drawn on the world map. Text uses an embedded DejaVu Sans,
//! so the figures look the same on a machine without fonts.

use std::path::Path;

use plotters::prelude::*;

use super::{Method, RunResult, stats, world_key};
use crate::run::figures::{atomic_png, draw_err, trials_on_map};

/// Episodes in each moving average of the learning curves.
pub const WINDOW: usize = 50;
/// Most points drawn per curve.
const POINTS: usize = 300;

fn color(method: Method) -> RGBColor {
    match method {
        Method::Dqn => RGBColor(31, 119, 180),
        Method::Ddqn => RGBColor(255, 127, 14),
        Method::DqnPer => RGBColor(44, 160, 44),
        Method::DdqnPer => RGBColor(214, 39, 40),
    }
}

/// Trailing moving average over `WINDOW` episodes.
fn smooth(x: &[f64]) -> Vec<f64> {
    let mut out = Vec::with_capacity(x.len());
    let mut sum = 0.0;
    for i in 0..x.len() {
        sum += x[i];
        if i >= WINDOW {
            sum -= x[i - WINDOW];
        }
        out.push(sum / (i + 1).min(WINDOW) as f64);
    }
    out
}

/// `curve` (one value per finished episode, finishing at `at[e]` on the x-axis) read at `x`:
/// the value of the last episode finished by then (None before the first).
fn value_at(curve: &[f64], at: &[f64], x: f64) -> Option<f64> {
    let k = at.partition_point(|&a| a <= x);
    (k > 0).then(|| curve[k - 1])
}

/// Mean over runs with a 95 % bootstrap band at `POINTS` x positions up to the longest run
/// (a finished run holds its last value): (x, mean, low, high). Each run is (curve, x of
/// each point).
fn band(runs: &[(Vec<f64>, Vec<f64>)]) -> Vec<(f64, f64, f64, f64)> {
    let end = runs
        .iter()
        .map(|(_, at)| at.last().copied().unwrap_or(0.0))
        .fold(f64::NEG_INFINITY, f64::max);
    if !end.is_finite() || end <= 0.0 {
        return vec![];
    }
    (1..=POINTS)
        .filter_map(|i| {
            let x = end * i as f64 / POINTS as f64;
            let at: Vec<f64> = runs.iter().filter_map(|(c, a)| value_at(c, a, x)).collect();
            (at.len() == runs.len()).then(|| {
                let est = stats::bootstrap_n(&at, stats::mean, i as u64 ^ 0x5eed, 1000);
                (x, est.value, est.low, est.high)
            })
        })
        .collect()
}

/// Fig. 3 against environment steps and wall time: per-episode return (the paper's
/// "cumulative reward") and training success rate as `WINDOW`-episode moving averages over
/// environment steps, and validation success over training wall time; mean over seeds
/// with a 95 % band, per method.
///
/// # Errors
/// The PNG cannot be drawn or written.
pub fn learning_curves(
    path: &Path,
    world: &str,
    methods: &[Method],
    runs: &[RunResult],
) -> Result<(), String> {
    type Band = Vec<(f64, f64, f64, f64)>;
    let series: Vec<(Method, [Band; 3])> = methods
        .iter()
        .filter_map(|&m| {
            let g: Vec<&RunResult> = runs
                .iter()
                .filter(|r| r.id.world == world && r.id.method == m && r.id.variant.is_empty())
                .collect();
            if g.is_empty() {
                return None;
            }
            let steps = |r: &RunResult| -> Vec<f64> {
                if r.episode_steps.len() == r.returns.len() {
                    r.episode_steps.iter().map(|&s| s as f64).collect()
                } else {
                    (1..=r.returns.len()).map(|e| e as f64).collect()
                }
            };
            let returns: Vec<_> = g.iter().map(|r| (smooth(&r.returns), steps(r))).collect();
            let success: Vec<_> = g
                .iter()
                .map(|r| {
                    let s: Vec<f64> = r
                        .successes
                        .iter()
                        .map(|&s| if s { 100.0 } else { 0.0 })
                        .collect();
                    (smooth(&s), steps(r))
                })
                .collect();
            let validation: Vec<_> = g
                .iter()
                .map(|r| {
                    (
                        r.validation.iter().map(|v| v.2).collect::<Vec<_>>(),
                        r.validation.iter().map(|v| v.3 / 60.0).collect::<Vec<_>>(),
                    )
                })
                .collect();
            Some((m, [band(&returns), band(&success), band(&validation)]))
        })
        .collect();
    let x_end = |k: usize| {
        series
            .iter()
            .flat_map(|s| s.1[k].last().map(|p| p.0))
            .fold(1.0, f64::max)
    };
    let (lo, hi) = series
        .iter()
        .flat_map(|s| s.1[0].iter())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
            (lo.min(p.2), hi.max(p.3))
        });
    let (lo, hi) = if lo.is_finite() && hi > lo {
        (lo, hi)
    } else {
        (-1.0, 1.0)
    };
    atomic_png(path, (1100, 1300), |root| {
        let panels = root.split_evenly((3, 1));
        let panes: [(&str, &str, f64, f64); 3] = [
            (
                "episode return (cumulative reward)",
                "environment steps",
                lo,
                hi,
            ),
            ("training success rate (%)", "environment steps", 0.0, 100.0),
            (
                "validation success (%)",
                "training wall time (min)",
                0.0,
                100.0,
            ),
        ];
        for (k, (panel, (label, x_label, y0, y1))) in panels.iter().zip(panes).enumerate() {
            let smoothing = if k < 2 {
                format!(", {WINDOW}-episode moving average")
            } else {
                ", finished runs hold their last".to_string()
            };
            let mut chart = ChartBuilder::on(panel)
                .caption(
                    format!(
                        "{}: {label}{smoothing}, mean and 95 % CI over seeds",
                        world_key(world)
                    ),
                    ("sans-serif", 18),
                )
                .margin(12)
                .x_label_area_size(36)
                .y_label_area_size(56)
                .build_cartesian_2d(0.0..x_end(k), y0..y1)
                .map_err(draw_err)?;
            chart
                .configure_mesh()
                .x_desc(x_label)
                .y_desc(label)
                .label_style(("sans-serif", 14))
                .draw()
                .map_err(draw_err)?;
            for (m, bands) in &series {
                let pts = &bands[k];
                let c = color(*m);
                let mut poly: Vec<(f64, f64)> = pts.iter().map(|p| (p.0, p.2)).collect();
                poly.extend(pts.iter().rev().map(|p| (p.0, p.3)));
                chart
                    .draw_series(std::iter::once(Polygon::new(poly, c.mix(0.18).filled())))
                    .map_err(draw_err)?;
                chart
                    .draw_series(LineSeries::new(
                        pts.iter().map(|p| (p.0, p.1)),
                        c.stroke_width(2),
                    ))
                    .map_err(draw_err)?
                    .label(m.label())
                    .legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2))
                    });
            }
            chart
                .configure_series_labels()
                .position(SeriesLabelPosition::LowerRight)
                .label_font(("sans-serif", 14))
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK)
                .draw()
                .map_err(draw_err)?;
        }
        Ok(())
    })
}

/// Evaluation trajectories on the map: obstacles in grey, each trial's path coloured by
/// its outcome, start as a dot and goal as a cross.
///
/// # Errors
/// The world cannot be read, or the PNG cannot be drawn or written.
pub fn trajectories(path: &Path, run: &RunResult) -> Result<(), String> {
    let caption = format!(
        "{} on `{}`, seed {}: first {} evaluation trials (green goal, red collision, orange timeout)",
        run.id.method.label(),
        world_key(&run.id.world),
        run.id.seed,
        run.trials
            .iter()
            .filter(|t| !t.result.path.is_empty())
            .count()
    );
    trials_on_map(path, &run.id.world, &caption, &run.trials)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn moving_average_is_trailing_and_exact_at_the_start() {
        let x: Vec<f64> = (0..60).map(f64::from).collect();
        let s = smooth(&x);
        assert_eq!(s[0], 0.0);
        assert_eq!(s[1], 0.5);
        // Episodes 10..=59.
        assert_eq!(s[59], (10..60).sum::<i32>() as f64 / 50.0);
    }

    #[test]
    fn curves_are_read_at_the_last_episode_finished_by_then() {
        let curve = [1.0, 2.0, 3.0];
        let at = [10.0, 20.0, 30.0];
        assert_eq!(value_at(&curve, &at, 5.0), None);
        assert_eq!(value_at(&curve, &at, 10.0), Some(1.0));
        assert_eq!(value_at(&curve, &at, 29.9), Some(2.0));
        // Two runs of different length: the band runs to the longer, the shorter holding
        // its last value (7); it starts where both have a point.
        let b = band(&[
            (curve.to_vec(), at.to_vec()),
            (vec![5.0, 7.0], vec![15.0, 25.0]),
        ]);
        let last = b.last().unwrap();
        assert!(
            (last.0 - 30.0).abs() < 1e-9 && (last.1 - 5.0).abs() < 1e-9,
            "{last:?}"
        );
        assert!(b.iter().all(|p| p.0 >= 15.0));
    }
}
