//! Issue 41: the lidar-only tracker on scans sim_stub takes with known movers. The robot
//! stands in `paper` among 4 movers; each period's scan goes through what `A* + DWA,
//! tracked` does (the returns the map does not explain, clustered, tracked), and every
//! confirmed track is matched with the nearest true mover: where it is and how fast it goes.

use learner::{
    config::{Profile, TrainConfig},
    env::tracker::{Tracker, TrackerConfig},
    transport::Transport,
};
use pernav_msgs::geometry_msgs::Twist;

#[test]
fn issue_41_tracks_from_the_scan_follow_the_true_movers() {
    let mut config = TrainConfig::profile(Profile::Tuned);
    config.world = "paper:movers=4".into();
    let mut env = config.inproc().unwrap();
    let period = config.control_period;
    let (mut position_errors, mut velocity_errors, mut unmatched) = (vec![], vec![], 0);
    for episode in 0..4 {
        env.reset(41 + episode).unwrap();
        let mut tracker = Tracker::new(TrackerConfig::default());
        let mut before: Vec<[f64; 2]> = env.movers();
        for step in 0..60 {
            let sensed = env.step(&Twist::planar(0.0, 0.0)).unwrap();
            let sim = env.simulator();
            tracker.observe(&sensed.scan, sim.pose(), sim.world(), period);
            let now = env.movers();
            // Past the filters' settling, every confirmed track against its nearest mover.
            if step >= 10 {
                for track in tracker.tracks() {
                    let p = track.position();
                    let (k, d) = now
                        .iter()
                        .enumerate()
                        .map(|(k, m)| (k, (m[0] - p[0]).hypot(m[1] - p[1])))
                        .min_by(|a, b| a.1.total_cmp(&b.1))
                        .unwrap();
                    if d > 0.3 {
                        unmatched += 1;
                        continue;
                    }
                    let truth = [
                        (now[k][0] - before[k][0]) / period,
                        (now[k][1] - before[k][1]) / period,
                    ];
                    let v = track.velocity();
                    position_errors.push(d);
                    velocity_errors.push((v[0] - truth[0]).hypot(v[1] - truth[1]));
                }
            }
            before = now;
        }
    }
    let median = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let n = position_errors.len();
    assert!(n > 200, "{n} matched track-steps");
    let (p, v) = (median(&mut position_errors), median(&mut velocity_errors));
    eprintln!("{n} matched track-steps, {unmatched} unmatched; median error {p:.3} m, {v:.3} m/s");
    assert!(p < 0.05, "median position error {p} m");
    assert!(v < 0.1, "median velocity error {v} m/s");
    // Tracks of nothing (a corner the map half explains): rare.
    assert!(unmatched * 10 < n, "{unmatched} unmatched against {n}");
}

/// What the shield gets with `shield.movers`: each episode's confirmed tracks, in the
/// robot's base frame at its scan, next to the true movers seen from where the robot is;
/// and the observation's track slots (`observation.tracks`) filled from the same tracks.
#[test]
fn issue_41_an_episode_hands_the_shield_its_tracked_movers_in_the_base_frame() {
    let mut config = TrainConfig::profile(Profile::Tuned);
    config.world = "paper:movers=4".into();
    config.shield.movers = true;
    config.observation.waypoint = false;
    config.observation.history = 1;
    config.observation.tracks = 2;
    let mut env = config.inproc().unwrap();
    let tracks_at = config.observation.frame_dim() - 2 * learner::env::observation::TRACK_FEATURES;
    let judge = learner::env::StepJudge {
        config: config.reward.clone(),
    };
    let planner = learner::run::planner::RoutePlanner::none();
    let spec = |track: bool| learner::rollout::EpisodeSpec {
        tracker: track.then_some(&config.tracker),
        ..learner::rollout::EpisodeSpec::one_step(&config, &config.actions, &judge, &planner, false)
    };
    // The slowest action (the table may have no stop): the robot turns about where it is.
    let slowest = config
        .actions
        .commands()
        .enumerate()
        .min_by(|a, b| {
            (a.1.0.abs() + 0.1 * a.1.1.abs()).total_cmp(&(b.1.0.abs() + 0.1 * b.1.1.abs()))
        })
        .map(|(k, _)| k as i64)
        .unwrap();
    let mut errors = vec![];
    for episode in 0..12 {
        let spec = spec(true);
        let mut running = learner::rollout::Running::start(
            &mut env,
            &spec,
            episode,
            41 + u64::from(episode),
            None,
        )
        .unwrap();
        for step in 0..40 {
            if let Some(r) = running
                .step(&mut env, &spec, slowest, &mut |_| Ok(()))
                .unwrap()
            {
                eprintln!("episode {episode} ended at step {step}: {:?}", r.outcome);
                break;
            }
            let at = env.simulator().pose();
            let (s, c) = (-at.yaw).sin_cos();
            let seen: Vec<[f64; 2]> = env
                .movers()
                .iter()
                .map(|m| {
                    let (dx, dy) = (m[0] - at.x, m[1] - at.y);
                    [c * dx - s * dy, s * dx + c * dy]
                })
                .collect();
            let tracks = running.surroundings().tracks;
            // The observation's track slots: the nearest within range, present, in order.
            let features = &running.features()[tracks_at..];
            let within = tracks
                .iter()
                .filter(|t| t.position[0].hypot(t.position[1]) <= config.observation.tracks_range)
                .count();
            assert_eq!(features[0] == 1.0, within >= 1, "{features:?}");
            assert_eq!(features[5] == 1.0, within >= 2, "{features:?}");
            if step >= 10 {
                for t in tracks {
                    let d = seen
                        .iter()
                        .map(|m| (m[0] - t.position[0]).hypot(m[1] - t.position[1]))
                        .fold(f64::INFINITY, f64::min);
                    errors.push(d);
                }
            }
        }
    }
    errors.sort_by(f64::total_cmp);
    eprintln!(
        "{} track-steps, median {:.3} m",
        errors.len(),
        errors[errors.len() / 2]
    );
    assert!(errors.len() > 100, "{} track-steps", errors.len());
    let median = errors[errors.len() / 2];
    assert!(
        median < 0.05,
        "median distance to the nearest true mover {median} m"
    );
    // Off, an episode tracks nothing.
    let spec = spec(false);
    let mut running = learner::rollout::Running::start(&mut env, &spec, 0, 41, None).unwrap();
    for _ in 0..15 {
        running
            .step(&mut env, &spec, slowest, &mut |_| Ok(()))
            .unwrap();
    }
    assert!(running.surroundings().tracks.is_empty());
}
