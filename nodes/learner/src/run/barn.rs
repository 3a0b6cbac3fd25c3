//! How fast a trial was against the fastest it could have been, as the BARN challenge
//! scores navigation (Xiao et al., "Autonomous Ground Navigation in Highly Constrained
//! Spaces", 2022): a trial's optimal time OT is its shortest route driven at top speed, and
//! its score is success × OT / clip(T, 2·OT, 8·OT), from 0 (failed, or slower than 8·OT)
//! to 0.5 (2·OT or faster; BARN's cap, since no robot drives its optimal route at top speed
//! everywhere).

use serde::{Deserialize, Serialize};

use crate::{
    config::TrainConfig,
    env::{FreeSpace, Outcome, PathClearance},
    eval::{Trial, trial_seed},
    transport::Transport,
};

/// Shortest route length of each evaluation trial (`trial_seed(seed, i)` for i < trials),
/// metres: the trial's world and start/goal drawn exactly as `eval` and `baseline` draw
/// them, then the shortest route at any angle over the route's 5 cm grid where the
/// collision rule allows the robot centre, with no inflation (the plain shortest route,
/// not the one the waypoint follows), less the goal distance (the goal counts as reached
/// that far from it).
///
/// # Errors
/// The world cannot be loaded or has no valid episode.
pub fn shortest_routes(config: &TrainConfig, trials: u32, seed: u64) -> Result<Vec<f64>, String> {
    let mut env = config.inproc().map_err(|e| e.to_string())?;
    let clearance = PathClearance {
        blocked: config.reward.collision_distance,
        inflation: 0.0,
        weight: 0.0,
    };
    // A fixed world's free space serves every trial; a generated world changes per trial.
    let mut free: Option<(String, FreeSpace)> = None;
    (0..trials)
        .map(|i| {
            let (_, goal) = env
                .reset(trial_seed(seed, i))
                .map_err(|e| format!("trial {i}: {e}"))?;
            let sim = env.simulator();
            let world = sim.world();
            if free
                .as_ref()
                .is_none_or(|(name, _)| *name != world.spec.name)
            {
                free = Some((world.spec.name.clone(), FreeSpace::new(world, clearance)));
            }
            let (_, space) = free.as_ref().expect("set above");
            let start = sim.pose();
            // Unreachable cannot happen for a validated episode; NaN scores it as unknown.
            let route = space
                .shortest_route([start.x, start.y], [goal.x, goal.y])
                .unwrap_or(f64::NAN);
            // The goal counts as reached `goal_distance` from it: that much is not driven.
            Ok((route - config.reward.goal_distance).max(0.0))
        })
        .collect()
}

/// A trial's BARN score: `OT / clip(T, 2·OT, 8·OT)` on success, else 0.
pub fn score(success: bool, time: f64, optimal_time: f64) -> f64 {
    if !success || optimal_time.is_nan() || optimal_time <= 0.0 || !time.is_finite() {
        return 0.0;
    }
    optimal_time / time.clamp(2.0 * optimal_time, 8.0 * optimal_time)
}

/// The time measures of one evaluation.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TimeScore {
    /// Mean BARN score over all trials (failures 0), 0–0.5.
    pub barn_score: f64,
    /// Mean over successful trials of T / OT (1: the shortest route at top speed).
    #[serde(deserialize_with = "crate::eval::null_as_nan")]
    pub time_over_optimal: f64,
    /// Mean OT over all trials, seconds.
    pub optimal_time: f64,
    /// Each trial's time to goal in trial order (`None`: not reached), so two methods on
    /// the same trials can be compared trial by trial.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub times: Vec<Option<f64>>,
}

/// The scores of `trials` (sorted by index, as `eval` returns them) whose shortest routes
/// are `routes`, at the action table's top speed.
pub fn time_score(trials: &[Trial], routes: &[f64], top_speed: f64) -> TimeScore {
    let optimal: Vec<f64> = trials
        .iter()
        .map(|t| routes.get(t.index as usize).copied().unwrap_or(f64::NAN) / top_speed)
        .collect();
    let goal = |t: &Trial| t.result.outcome == Some(Outcome::Goal);
    let n = trials.len().max(1) as f64;
    let barn = trials
        .iter()
        .zip(&optimal)
        .map(|(t, &ot)| score(goal(t), t.result.time, ot))
        .sum::<f64>()
        / n;
    let ratios: Vec<f64> = trials
        .iter()
        .zip(&optimal)
        .filter(|(t, ot)| goal(t) && ot.is_finite() && **ot > 0.0)
        .map(|(t, ot)| t.result.time / ot)
        .collect();
    TimeScore {
        barn_score: barn,
        time_over_optimal: if ratios.is_empty() {
            f64::NAN
        } else {
            ratios.iter().sum::<f64>() / ratios.len() as f64
        },
        optimal_time: optimal.iter().filter(|o| o.is_finite()).sum::<f64>() / n,
        times: trials
            .iter()
            .map(|t| goal(t).then_some(t.result.time))
            .collect(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_score_is_capped_at_twice_and_floored_at_eight_times_the_optimal_time() {
        assert_eq!(score(true, 10.0, 10.0), 0.5);
        assert_eq!(score(true, 20.0, 10.0), 0.5);
        assert!((score(true, 40.0, 10.0) - 0.25).abs() < 1e-12);
        assert_eq!(score(true, 80.0, 10.0), 0.125);
        assert_eq!(score(true, 800.0, 10.0), 0.125);
        assert_eq!(score(false, 20.0, 10.0), 0.0);
        assert_eq!(score(true, f64::NAN, 10.0), 0.0);
        assert_eq!(score(true, 20.0, 0.0), 0.0);
    }

    #[test]
    fn an_empty_room_route_is_the_straight_line() {
        let config = TrainConfig {
            world: "empty".into(),
            ..TrainConfig::profile(crate::config::Profile::Tuned)
        };
        let routes = shortest_routes(&config, 20, 3).unwrap();
        let mut env = config.inproc().unwrap();
        for (i, route) in routes.iter().enumerate() {
            let (_, goal) = env.reset(trial_seed(3, i as u32)).unwrap();
            let p = env.simulator().pose();
            let straight = (goal.x - p.x).hypot(goal.y - p.y);
            // The straight line, less the goal distance (within a grid cell).
            let expected = straight - config.reward.goal_distance;
            assert!((route - expected).abs() < 0.05, "{route} vs {expected}");
        }
    }

    #[test]
    fn a_wall_lengthens_the_route() {
        let config = TrainConfig {
            world: "deadzones".into(),
            ..TrainConfig::profile(crate::config::Profile::Tuned)
        };
        let routes = shortest_routes(&config, 30, 5).unwrap();
        let mut env = config.inproc().unwrap();
        let mut longer = 0;
        for (i, route) in routes.iter().enumerate() {
            let (_, goal) = env.reset(trial_seed(5, i as u32)).unwrap();
            let p = env.simulator().pose();
            let straight = (goal.x - p.x).hypot(goal.y - p.y);
            assert!(*route >= straight - config.reward.goal_distance - 0.05);
            longer += usize::from(*route > straight * 1.15);
        }
        assert!(longer > 0, "no route in deadzones bends round a wall");
    }
}
