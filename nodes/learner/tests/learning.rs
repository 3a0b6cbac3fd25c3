//! Learning on a small problem with fixed seeds: DDQN+PER learns the corridor; all four
//! algorithm × replay combinations train and evaluate; a resumed run continues exactly as
//! an uninterrupted one.

use std::path::{Path, PathBuf};

use learner::{
    agent::{Algorithm, Optimizer},
    checkpoint,
    config::{Profile, ReplayKind, TrainConfig},
    eval,
    train::Trainer,
    transport::InProc,
};
use pernav_node::Parameters;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn corridor_config(seed: u64) -> TrainConfig {
    let mut params = Parameters::new();
    params
        .merge_file(&root().join("params/learner_corridor.yaml"), "/learner")
        .unwrap();
    let mut c = TrainConfig::from_params(Profile::Tuned, &params).unwrap();
    c.seed = seed;
    c
}

fn transport(c: &TrainConfig) -> InProc {
    c.inproc().unwrap()
}

/// A trainer that has run `config`'s budget in-process, on its own environments.
fn trained(config: &TrainConfig, dir: &Path) -> Trainer {
    let mut t = Trainer::new(config.clone()).unwrap();
    let mut envs = config.inproc_envs().unwrap();
    t.train(&mut envs, dir, |_| {}).unwrap();
    t
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("pernav-learning-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

#[test]
fn ddqn_with_per_learns_the_corridor() {
    let config = corridor_config(2);
    assert_eq!(
        (config.agent.algorithm, config.replay),
        (Algorithm::Ddqn, ReplayKind::Per)
    );
    let dir = scratch("ddqn-per");
    let mut t = Trainer::new(config.clone()).unwrap();
    let mut envs = config.inproc_envs().unwrap();
    assert_eq!(
        envs.len(),
        8,
        "the corridor file trains 8 environments at once"
    );
    t.train(&mut envs, &dir, |_| {}).unwrap();
    // The kept policy, on 50 held-out start/goal pairs.
    let (agent, _) = checkpoint::load_agent(&dir.join("best"), tch::Device::Cpu).unwrap();
    let (summary, _) = eval::evaluate(&agent, &config, &mut envs, 50, 12345, 0, |_| {}).unwrap();
    eprintln!("{}", summary.table());
    assert!(
        summary.success_rate >= 90.0,
        "DDQN+PER on the corridor: {summary:?}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn with_the_updates_on_their_own_thread_ddqn_per_learns_the_corridor_the_same_way_twice() {
    let mut config = corridor_config(2);
    config.parallel_updates = true;
    let runs: Vec<_> = ["parallel-a", "parallel-b"]
        .iter()
        .map(|name| {
            let dir = scratch(name);
            let t = trained(&config, &dir);
            let metrics = std::fs::read_to_string(dir.join("metrics.csv")).unwrap();
            (dir, t, metrics)
        })
        .collect();
    // However the threads were scheduled: the same run, row for row.
    assert_eq!(runs[0].2, runs[1].2, "a fixed seed, the same run");
    // `replay_ratio` exactly: every step earned by the end was taken.
    let t = &runs[0].1;
    let earned = (t.env_steps + 1 - config.learning_starts) as f64 * config.replay_ratio;
    assert_eq!(
        t.agent.updates,
        earned.floor() as u64,
        "{} env steps",
        t.env_steps
    );
    assert!(t.update_credit < 1.0);
    // It learned: the kept policy on 50 held-out pairs.
    let (agent, _) = checkpoint::load_agent(&runs[0].0.join("best"), tch::Device::Cpu).unwrap();
    let mut envs = config.inproc_envs().unwrap();
    let (summary, _) = eval::evaluate(&agent, &config, &mut envs, 50, 12345, 0, |_| {}).unwrap();
    assert!(
        summary.success_rate >= 90.0,
        "parallel DDQN+PER on the corridor: {summary:?}"
    );
    // Another run than the sequential loop's: the actions lag the weights by a step.
    let sequential = scratch("sequential");
    config.parallel_updates = false;
    trained(&config, &sequential);
    let theirs = std::fs::read_to_string(sequential.join("metrics.csv")).unwrap();
    assert_ne!(runs[0].2, theirs);
    for (dir, _, _) in &runs {
        let _ = std::fs::remove_dir_all(dir);
    }
    let _ = std::fs::remove_dir_all(&sequential);
}

#[test]
fn with_the_updates_on_their_own_thread_a_resumed_run_continues_exactly() {
    let mut config = corridor_config(9);
    config.episodes = 24;
    config.learning_starts = 100;
    config.checkpoint_every = 12;
    config.checkpoint_replay = true;
    config.eval_every = 6;
    config.parallel_updates = true;
    resumed_run_is_the_whole_run(&config, "parallel", |_, _| {});
}

#[test]
fn a_teachers_episodes_reach_their_goals_and_fill_the_replay_buffer() {
    // The tuned profile's rules and actions, which the teacher is for.
    let mut config = TrainConfig::profile(Profile::Tuned);
    config.world = "paper".into();
    config.seed = 4;
    config.envs = 4;
    config.threads = 1;
    config.episodes = 16;
    config.steps = 0;
    config.eval_every = 0;
    config.checkpoint_every = 0;
    config.learning_starts = 100_000;
    let dir = scratch("teacher");
    let run = |config: &TrainConfig| {
        let t = trained(config, &dir);
        let metrics = std::fs::read_to_string(dir.join("metrics.csv")).unwrap();
        let goals = metrics
            .lines()
            .skip(1)
            .filter(|l| l.contains(",goal,"))
            .count();
        let storage = t.replay.storage();
        let demonstrations = (0..storage.len())
            .filter(|&slot| storage.get(slot).demonstration)
            .count();
        assert!(
            demonstrations == 0 || demonstrations == storage.len(),
            "every transition of a taught episode is a demonstration, no other: {demonstrations} of {}",
            storage.len()
        );
        (t.replay.len(), t.env_steps, goals, demonstrations)
    };
    // ε = 1 before learning starts: the policy's own episodes wander.
    let (_, _, alone, shown) = run(&config);
    assert_eq!(shown, 0, "no teacher, no demonstration");
    config.teacher.fraction = 1.0;
    config.teacher.until = 1.0;
    let (stored, steps, taught, shown) = run(&config);
    assert_eq!(shown, stored, "the teacher drove every episode");
    assert_eq!(
        taught, 16,
        "A* + DWA on the lidar's hits reaches every goal of paper"
    );
    assert!(alone <= 8, "the random policy reached {alone} of 16");
    // Every step of the teacher's is a transition, but for the n-step returns still
    // pending in the episodes in flight when the budget ran out.
    let pending = u64::from(config.envs - 1) * (config.agent.n_step as u64 - 1);
    assert!(
        stored as u64 <= steps && steps - stored as u64 <= pending,
        "{stored} transitions of {steps} steps"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn mirror_replay_stores_each_transition_and_its_mirror_image() {
    let mut config = corridor_config(3);
    config.agent.mirror_replay = true;
    config.episodes = 0;
    config.steps = 64;
    config.learning_starts = 1_000;
    let dir = scratch("mirror-replay");
    // No gradient step yet, so the same seed drives the same steps with or without it.
    let (t, plain) = (trained(&config, &dir), {
        let mut c = config.clone();
        c.agent.mirror_replay = false;
        trained(&c, &dir)
    });
    let (stored, alone) = (t.replay.storage(), plain.replay.storage());
    assert!(!alone.is_empty());
    assert_eq!(stored.len(), 2 * alone.len(), "two for every transition");
    let m = learner::env::mirror::mirror(&config.observation, &config.actions).unwrap();
    let mut mirrored_pairs = 0;
    for slot in (0..stored.len()).step_by(2) {
        let (a, b) = (stored.get(slot), stored.get(slot + 1));
        assert_eq!(a, alone.get(slot / 2), "as it happened first");
        assert_eq!(b.observation, m.observations(&a.observation));
        assert_eq!(b.next_observation, m.observations(&a.next_observation));
        assert_eq!(b.action, m.action(a.action));
        assert_eq!(
            (b.reward, b.terminal, b.steps),
            (a.reward, a.terminal, a.steps)
        );
        mirrored_pairs += usize::from(a.observation != b.observation);
    }
    assert!(mirrored_pairs > 0, "the corridor is not seen only head-on");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn all_four_combinations_train_and_evaluate() {
    for algorithm in [Algorithm::Dqn, Algorithm::Ddqn] {
        for replay in [ReplayKind::Uniform, ReplayKind::Per] {
            let mut config = corridor_config(5);
            config.agent.algorithm = algorithm;
            config.replay = replay;
            config.episodes = 15;
            config.learning_starts = 200;
            config.eval_every = 0;
            let dir = scratch(&format!("{algorithm:?}-{replay:?}"));
            let mut t = Trainer::new(config.clone()).unwrap();
            let mut env = transport(&config);
            t.train(std::slice::from_mut(&mut env), &dir, |_| {})
                .unwrap();
            assert!(
                t.agent.updates > 0,
                "{algorithm:?}+{replay:?} took no gradient step"
            );
            let rows = std::fs::read_to_string(dir.join("metrics.csv"))
                .unwrap()
                .lines()
                .count();
            assert_eq!(rows, 16, "header + one row per episode");
            let (s, trials) = eval::evaluate(
                &t.agent,
                &config,
                std::slice::from_mut(&mut env),
                5,
                1,
                0,
                |_| {},
            )
            .unwrap();
            assert_eq!(s.successes + s.collisions + s.timeouts, 5);
            assert!(trials.iter().all(|t| t.result.steps > 0));
            let _ = std::fs::remove_dir_all(&dir);
        }
    }
}

#[test]
fn a_resumed_run_continues_exactly_as_an_uninterrupted_one() {
    // Adam and RMSprop (their state is in the checkpoint) and plain SGD (stateless).
    for optimizer in [Optimizer::Adam, Optimizer::Rmsprop, Optimizer::Sgd] {
        resumed_run_matches(optimizer);
    }
}

fn resumed_run_matches(optimizer: Optimizer) {
    let mut config = corridor_config(9);
    config.episodes = 24;
    config.learning_starts = 100;
    config.checkpoint_every = 12;
    config.checkpoint_replay = true;
    config.eval_every = 0;
    config.agent.optimizer = optimizer;
    if optimizer == Optimizer::Rmsprop {
        // libtorch's RMSprop fixes its rate: no schedule.
        config.agent.learning_rate_end = 0.0;
    }
    config.agent.learning_rate = if optimizer == Optimizer::Sgd {
        1e-2
    } else {
        1e-3
    };

    let name = format!("{optimizer:?}");
    resumed_run_is_the_whole_run(&config, &name, |whole, split| {
        // Control: the same checkpoint without the optimizer's state must drift, or this
        // test proves nothing.
        if optimizer == Optimizer::Sgd {
            return;
        }
        let control = scratch(&format!("control-{optimizer:?}"));
        copy_dir(split, &control);
        let moments = control.join("checkpoint/optimizer.safetensors");
        std::fs::remove_file(&moments).expect("the checkpoint saves optimizer.safetensors");
        let mut t3 = Trainer::resume(&control.join("checkpoint")).unwrap();
        t3.train(&mut [transport(&config)], &control, |_| {})
            .unwrap();
        assert_ne!(
            whole
                .agent
                .q_values(&vec![0.3f32; config.observation.dim()]),
            t3.agent.q_values(&vec![0.3f32; config.observation.dim()]),
            "{optimizer:?}: a fresh optimizer state should have changed the resumed run"
        );
        let _ = std::fs::remove_dir_all(&control);
    });
}

/// Trains `config` on one environment (an interrupted run loses the episodes in flight of
/// the others) whole, and again stopped after the episode-12 checkpoint (process gone) and
/// resumed from it: the two must agree row for row and weight for weight. `between` sees
/// the whole run and the interrupted run's directory before the resume.
fn resumed_run_is_the_whole_run(
    config: &TrainConfig,
    name: &str,
    between: impl FnOnce(&Trainer, &Path),
) {
    let whole = scratch(&format!("whole-{name}"));
    let mut t = Trainer::new(config.clone()).unwrap();
    t.train(&mut [transport(config)], &whole, |_| {}).unwrap();
    let split = scratch(&format!("split-{name}"));
    let mut t1 = Trainer::new(config.clone()).unwrap();
    t1.train_until(&mut [transport(config)], &split, 12, |_| {})
        .unwrap();
    drop(t1);
    between(&t, &split);
    let mut t2 = Trainer::resume(&split.join("checkpoint")).unwrap();
    assert_eq!(t2.episode, 12);
    t2.train(&mut [transport(config)], &split, |_| {}).unwrap();
    let read = |d: &Path| std::fs::read_to_string(d.join("metrics.csv")).unwrap();
    assert_eq!(
        read(&whole),
        read(&split),
        "{name}: metrics of the resumed run differ"
    );
    assert_eq!(t.agent.updates, t2.agent.updates);
    let probe = vec![0.3f32; config.observation.dim()];
    assert_eq!(t.agent.q_values(&probe), t2.agent.q_values(&probe));
    let _ = (
        std::fs::remove_dir_all(&whole),
        std::fs::remove_dir_all(&split),
    );
}

fn copy_dir(from: &std::path::Path, to: &std::path::Path) {
    std::fs::create_dir_all(to).unwrap();
    for entry in std::fs::read_dir(from).unwrap() {
        let entry = entry.unwrap();
        let target = to.join(entry.file_name());
        if entry.file_type().unwrap().is_dir() {
            copy_dir(&entry.path(), &target);
        } else {
            std::fs::copy(entry.path(), target).unwrap();
        }
    }
}

#[test]
fn corrupt_checkpoints_are_refused_with_the_field_named() {
    let dir = scratch("corrupt");
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(
        dir.join("state.json"),
        br#"{"version": 1, "config": {"world": 3}}"#,
    )
    .unwrap();
    let e = checkpoint::load_state(&dir).unwrap_err().to_string();
    assert!(e.contains("config.world"), "{e}");
    std::fs::write(dir.join("state.json"), b"not json").unwrap();
    assert!(checkpoint::load_state(&dir).is_err());
    let _ = std::fs::remove_dir_all(&dir);

    // Adam's state: a file that is not safetensors, then a moment of the wrong shape.
    let config = corridor_config(1);
    let t = Trainer::new(config).unwrap();
    checkpoint::save(&dir, &t.checkpoint().unwrap()).unwrap();
    let moments = dir.join("optimizer.safetensors");
    let saved = tch::Tensor::read_safetensors(&moments).unwrap();
    std::fs::write(&moments, b"garbage").unwrap();
    let e = Trainer::resume(&dir)
        .err()
        .expect("garbage moments")
        .to_string();
    assert!(e.contains("optimizer.safetensors"), "{e}");
    let mut bad = saved;
    let name = bad[0].0.clone();
    bad[0].1 = tch::Tensor::zeros([3], (tch::Kind::Float, tch::Device::Cpu));
    tch::Tensor::write_safetensors(&bad, &moments).unwrap();
    let e = Trainer::resume(&dir)
        .err()
        .expect("misshapen moments")
        .to_string();
    assert!(e.contains(&name), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// Steers at the goal using only the observation's last two features (goal distance and
/// heading): the environment side is right if this reaches goals in an empty room.
struct GoalSeeker {
    actions: learner::env::ActionTable,
}

impl learner::rollout::Driver for GoalSeeker {
    fn act(&mut self, features: &[f32]) -> i64 {
        let heading = f64::from(features[features.len() - 1]) * std::f64::consts::PI;
        let a = &self.actions;
        let want_w = (2.0 * heading).clamp(-1.5, 1.5);
        let want_v = if heading.abs() < 0.3 { 0.22 } else { 0.0 };
        let mut best = (f64::INFINITY, 0);
        for i in 0..a.len() {
            let t = a.twist(i as i64);
            let cost = (t.angular.z - want_w).abs() + 4.0 * (t.linear.x - want_v).abs();
            if cost < best.0 {
                best = (cost, i as i64);
            }
        }
        best.1
    }
    fn observe(
        &mut self,
        _: learner::replay::Transition,
    ) -> Result<(), learner::optim::OptimError> {
        Ok(())
    }
}

#[test]
fn a_scripted_goal_seeker_reaches_goals_in_the_empty_room() {
    let mut config = corridor_config(0);
    // The paper's state: the goal heading is the last feature.
    config.observation.velocity = false;
    config.observation.waypoint = false;
    config.world = "empty".into();
    config.reward.max_steps = 200;
    let mut env = transport(&config);
    let judge = learner::env::StepJudge {
        config: config.reward.clone(),
    };
    let planner = learner::run::planner::RoutePlanner::none();
    let spec =
        learner::rollout::EpisodeSpec::one_step(&config, &config.actions, &judge, &planner, false);
    let mut driver = GoalSeeker {
        actions: config.actions.clone(),
    };
    let mut goals = 0;
    for i in 0..40 {
        let r = learner::rollout::run_episode(&mut env, &spec, i, None, &mut driver).unwrap();
        goals += u32::from(r.outcome == Some(learner::env::Outcome::Goal));
    }
    assert!(goals >= 36, "the goal seeker reached {goals} of 40 goals");
}

/// Drives a fixed action sequence and keeps every transition the rollout emits.
fn scripted_transitions(
    config: &TrainConfig,
    n_step: u32,
    actions: &[i64],
) -> (
    Vec<learner::replay::Transition>,
    learner::rollout::EpisodeResult,
) {
    let mut env = transport(config);
    let judge = learner::env::StepJudge {
        config: config.reward.clone(),
    };
    let spec = learner::rollout::EpisodeSpec {
        observation: &config.observation,
        actions: &config.actions,
        judge: &judge,
        record_path: false,
        n_step,
        gamma: config.agent.gamma,
        planner: &learner::run::planner::RoutePlanner::none(),
        memory: 0,
        sequences: None,
        tracker: None,
        static_world: None,
    };
    let mut running = learner::rollout::Running::start(&mut env, &spec, 0, 11, None).unwrap();
    let mut out = vec![];
    let mut emit = |t: learner::replay::Transition| {
        out.push(t);
        Ok(())
    };
    for &a in actions.iter().cycle() {
        if let Some(result) = running.step(&mut env, &spec, a, &mut emit).unwrap() {
            return (out, result);
        }
    }
    unreachable!("the episode ends at max_steps")
}

#[test]
fn n_step_returns_sum_discounted_rewards_and_bootstrap_from_n_ahead() {
    let mut config = corridor_config(0);
    config.reward.max_steps = 40;
    config.observation.waypoint = false;
    // Straight ahead, a turn, straight (the paper's 25 actions): the episode of seed 11.
    config.actions = learner::env::ActionTable::default();
    let actions = [22, 22, 23, 22, 21, 22];
    let (one, r1) = scripted_transitions(&config, 1, &actions);
    let (three, r3) = scripted_transitions(&config, 3, &actions);
    assert_eq!(r1, r3, "the same episode either way");
    assert_eq!(one.len(), three.len(), "one transition per step");
    let g = config.agent.gamma;
    let len = one.len();
    for (t, tr) in three.iter().enumerate() {
        let k = (len - t).min(3);
        let expected: f64 = (0..k)
            .map(|i| g.powi(i as i32) * f64::from(one[t + i].reward))
            .sum();
        assert_eq!(tr.steps as usize, k, "transition {t}");
        assert!(
            (f64::from(tr.reward) - expected).abs() < 1e-4,
            "transition {t}: {} vs {expected}",
            tr.reward
        );
        assert_eq!(tr.observation, one[t].observation);
        assert_eq!(tr.next_observation, one[t + k - 1].next_observation);
        // Only the transitions reaching the real end are terminal.
        assert_eq!(tr.terminal, one[len - 1].terminal && t + k == len);
    }
}

#[test]
fn vectorised_training_is_the_same_run_for_the_same_seed_and_envs() {
    let mut config = corridor_config(4);
    config.episodes = 0;
    config.steps = 1500;
    config.envs = 4;
    config.learning_starts = 200;
    config.replay_ratio = 0.25;
    config.agent.n_step = 3;
    config.eval_every = 0;
    let run = |name: &str| {
        let dir = scratch(name);
        let mut t = Trainer::new(config.clone()).unwrap();
        let mut envs = config.inproc_envs().unwrap();
        assert_eq!(envs.len(), 4);
        t.train(&mut envs, &dir, |_| {}).unwrap();
        // The step budget ran out between episode ends: the last state is still saved.
        let saved = checkpoint::load_state(&dir.join("checkpoint")).unwrap();
        assert_eq!(saved.env_steps, t.env_steps);
        let metrics = std::fs::read_to_string(dir.join("metrics.csv")).unwrap();
        let _ = std::fs::remove_dir_all(&dir);
        (
            metrics,
            t.env_steps,
            t.agent.updates,
            t.agent.q_values(&vec![0.2; config.observation.dim()]),
        )
    };
    let (a, b) = (run("vec-a"), run("vec-b"));
    assert_eq!(a, b);
    assert!(
        a.1 >= 1500 && a.1 < 1504,
        "stops at the step budget: {}",
        a.1
    );
    // 0.25 gradient steps per environment step once learning starts.
    let expected = (a.1 - 199) / 4;
    assert!(
        a.2.abs_diff(expected) <= 1,
        "{} updates for {} steps",
        a.2,
        a.1
    );
    // Episodes from all four environments: their indices are each run's seeds, all distinct.
    let mut episodes: Vec<u32> =
        a.0.lines()
            .skip(1)
            .map(|l| l.split(',').next().unwrap().parse().unwrap())
            .collect();
    let n = episodes.len();
    episodes.sort_unstable();
    episodes.dedup();
    assert_eq!(episodes.len(), n);
}

#[test]
fn evaluation_results_do_not_depend_on_how_many_environments_run_them() {
    let config = corridor_config(6);
    let t = Trainer::new(config.clone()).unwrap();
    let (one, trials1) = eval::evaluate(
        &t.agent,
        &config,
        &mut [transport(&config)],
        12,
        5,
        2,
        |_| {},
    )
    .unwrap();
    let mut envs = TrainConfig {
        envs: 5,
        ..config.clone()
    }
    .inproc_envs()
    .unwrap();
    let (five, trials5) = eval::evaluate(&t.agent, &config, &mut envs, 12, 5, 2, |_| {}).unwrap();
    assert_eq!(one.table(), five.table());
    let key = |v: &[eval::Trial]| {
        v.iter()
            .map(|t| (t.index, t.seed, t.result.clone()))
            .collect::<Vec<_>>()
    };
    assert_eq!(key(&trials1), key(&trials5));
    assert!(!trials5[1].result.path.is_empty() && trials5[2].result.path.is_empty());
}

#[test]
fn the_classical_baseline_solves_the_paper_room() {
    let mut config = corridor_config(0);
    config.world = "paper".into();
    config.reward.max_steps = 300;
    let mut env = transport(&config);
    let world = env.simulator().world().clone();
    let (summary, trials) = learner::baseline::evaluate(
        |e: &learner::transport::InProc| e.simulator().world(),
        &config,
        &mut env,
        30,
        99,
        30,
        learner::baseline::Knowledge::Map,
    )
    .unwrap();
    assert!(summary.success_rate >= 95.0, "{}", summary.table());
    // Its failure report finds the collision rule consistent with exact geometry.
    let report = learner::failures::FailureReport::new(&world, &config, &trials);
    assert!(report.rule_agrees(), "{report:?}");
    assert_eq!(report.collisions, summary.collisions);
}

#[test]
fn the_failure_report_places_an_untrained_policys_crashes() {
    let mut config = corridor_config(1);
    config.world = "paper".into();
    let t = Trainer::new(config.clone()).unwrap();
    let (summary, trials) = eval::evaluate(
        &t.agent,
        &config,
        &mut [transport(&config)],
        20,
        3,
        20,
        |_| {},
    )
    .unwrap();
    let world = sim_stub::World::load("paper").unwrap();
    let report = learner::failures::FailureReport::new(&world, &config, &trials);
    assert_eq!(report.collisions, summary.collisions);
    assert_eq!(report.timeouts, summary.timeouts);
    assert_eq!(
        report.failures.len() as u32,
        summary.collisions + summary.timeouts
    );
    assert!(report.rule_agrees(), "{report:?}");
    for f in report
        .failures
        .iter()
        .filter(|f| f.outcome == learner::env::Outcome::Collision)
    {
        // The scan's minimum (or −inf below range_min, read as 0) matches exact geometry.
        assert!(
            f.obstacle_distance < config.reward.collision_distance + 0.01,
            "{f:?}"
        );
    }
    let dir = scratch("report");
    report.write(&dir, "untrained", "paper", &trials).unwrap();
    assert!(
        std::fs::read_to_string(dir.join("failures.md"))
            .unwrap()
            .contains("agree on every step")
    );
    assert!(dir.join("failures.png").exists());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_shield_keeps_an_untrained_policy_off_the_obstacles() {
    let mut config = corridor_config(1);
    config.world = "paper".into();
    config.reward.max_steps = 120;
    config.actions.linear = vec![0.055, 0.11, 0.165, 0.22];
    config.shield.greedy = false;
    let t = Trainer::new(config.clone()).unwrap();
    let crashes = |config: &TrainConfig| {
        let (summary, _) = eval::evaluate(
            &t.agent,
            config,
            &mut [transport(config), transport(config)],
            40,
            5,
            0,
            |_| {},
        )
        .unwrap();
        summary.collisions
    };
    let unshielded = crashes(&config);
    config.shield.greedy = true;
    let shielded = crashes(&config);
    // Random weights drive a fixed arc into something in most trials; the shield turns
    // away from what the scan shows ahead.
    assert!(unshielded >= 20, "unshielded collisions {unshielded} of 40");
    assert!(
        shielded * 4 <= unshielded,
        "shielded {shielded} against unshielded {unshielded} of 40"
    );
}

/// Counts the steps each episode seed's simulator state receives (validation resets the
/// same simulators the training episodes run in).
struct Counted {
    inner: InProc,
    seed: u64,
    steps: std::rc::Rc<std::cell::RefCell<std::collections::HashMap<u64, u32>>>,
}

impl learner::transport::Transport for Counted {
    fn reset(
        &mut self,
        seed: u64,
    ) -> Result<
        (
            learner::transport::Sensed,
            pernav_msgs::geometry_msgs::Point,
        ),
        learner::transport::TransportError,
    > {
        self.seed = seed;
        self.inner.reset(seed)
    }
    fn send(
        &mut self,
        command: &pernav_msgs::geometry_msgs::Twist,
    ) -> Result<(), learner::transport::TransportError> {
        *self.steps.borrow_mut().entry(self.seed).or_default() += 1;
        self.inner.send(command)
    }
    fn receive(
        &mut self,
    ) -> Result<learner::transport::Sensed, learner::transport::TransportError> {
        self.inner.receive()
    }
}

#[test]
fn validation_between_episodes_does_not_teleport_the_other_environments() {
    let mut config = corridor_config(8);
    config.episodes = 0;
    config.steps = 2000;
    config.envs = 4;
    config.eval_every = 3;
    config.eval_trials = 2;
    let steps = std::rc::Rc::new(std::cell::RefCell::new(std::collections::HashMap::new()));
    let mut envs: Vec<Counted> = config
        .inproc_envs()
        .unwrap()
        .into_iter()
        .map(|inner| Counted {
            inner,
            seed: 0,
            steps: steps.clone(),
        })
        .collect();
    let dir = scratch("no-teleport");
    let mut t = Trainer::new(config.clone()).unwrap();
    t.train(&mut envs, &dir, |_| {}).unwrap();
    let metrics = std::fs::read_to_string(dir.join("metrics.csv")).unwrap();
    let validations = std::fs::read_to_string(dir.join("validation.csv")).unwrap();
    let _ = std::fs::remove_dir_all(&dir);
    assert!(validations.lines().count() > 3, "validation ran");
    // Every logged episode ran all its steps in a simulator reset to its own seed: none
    // went on in a simulator that validation had moved to one of its trials.
    let steps = steps.borrow();
    for row in metrics.lines().skip(1) {
        let cols: Vec<&str> = row.split(',').collect();
        let (episode, taken): (u64, u32) = (cols[0].parse().unwrap(), cols[2].parse().unwrap());
        let seed = learner::transport::episode_seed(config.seed, episode);
        assert!(
            steps.get(&seed).copied().unwrap_or(0) >= taken,
            "episode {episode}: {taken} steps logged, {:?} in its own simulator state",
            steps.get(&seed)
        );
    }
}

#[test]
fn the_classical_baseline_plans_on_each_episodes_new_world() {
    // `gen:rooms` without a seed: a new world each trial, and A* plans on each one (a plan
    // on the first world would lead through the later worlds' walls).
    let mut config = corridor_config(0);
    config.world = "gen:rooms".into();
    config.route.source = learner::env::RouteSource::Map;
    config.reward.max_steps = 400;
    let mut env = transport(&config);
    let (summary, trials) = learner::baseline::evaluate(
        |e: &learner::transport::InProc| e.simulator().world(),
        &config,
        &mut env,
        12,
        5,
        0,
        learner::baseline::Knowledge::Map,
    )
    .unwrap();
    assert!(summary.success_rate >= 90.0, "{}", summary.table());
    let goals: std::collections::BTreeSet<_> = trials
        .iter()
        .map(|t| format!("{:?}", t.result.goal))
        .collect();
    assert_eq!(goals.len(), 12);
}

#[test]
fn the_failure_report_tells_mover_collisions_from_static_ones() {
    // A fast disc paces across every route of a bare room: A* + DWA (which sees it on the
    // scan) is hit by it sometimes; with nothing static near, each such crash is a mover's.
    let path = std::env::temp_dir().join(format!("pernav-crossing-{}.yaml", std::process::id()));
    std::fs::write(
        &path,
        "name: crossing\nbounds: {min: [0, 0], max: [4, 3]}\nwalls:\n  - polyline: [[0, 0], [4, 0], [4, 3], [0, 3], [0, 0]]\n\
         start_region: {min: [0.4, 0.4], max: [1.0, 2.6]}\ngoal_region: {min: [3.0, 0.4], max: [3.6, 2.6]}\n\
         movers:\n  - {circle: {radius: 0.2}, path: [[2, 0.3], [2, 2.7]], speed: 0.6}\n",
    )
    .unwrap();
    let mut config = corridor_config(0);
    config.world = path.display().to_string();
    config.reward.max_steps = 200;
    let mut env = transport(&config);
    let world = env.simulator().world().clone();
    let (summary, trials) = learner::baseline::evaluate(
        |e: &learner::transport::InProc| e.simulator().world(),
        &config,
        &mut env,
        40,
        5,
        40,
        learner::baseline::Knowledge::Map,
    )
    .unwrap();
    // Recorded trials keep the mover's track beside the robot's path, step for step: it
    // paces the line x = 2.
    for t in &trials {
        assert_eq!(t.result.movers.len(), t.result.path.len());
        assert!(
            t.result
                .movers
                .iter()
                .all(|at| at.len() == 1 && (at[0][0] - 2.0).abs() < 1e-9)
        );
        let ys: Vec<f64> = t.result.movers.iter().map(|at| at[0][1]).collect();
        assert!(
            ys.iter().any(|y| (y - ys[0]).abs() > 0.05),
            "the mover moved"
        );
    }
    // The trajectory figure draws the tracks (time as colour) under the paths.
    let with =
        std::env::temp_dir().join(format!("pernav-crossing-{}-with.png", std::process::id()));
    let without = with.with_file_name(format!(
        "pernav-crossing-{}-without.png",
        std::process::id()
    ));
    learner::run::figures::trials_on_map(&with, &config.world, "with movers", &trials[..4])
        .unwrap();
    let mut bare = trials[..4].to_vec();
    bare.iter_mut().for_each(|t| t.result.movers.clear());
    learner::run::figures::trials_on_map(&without, &config.world, "with movers", &bare).unwrap();
    assert_ne!(
        std::fs::read(&with).unwrap(),
        std::fs::read(&without).unwrap()
    );
    let _ = (std::fs::remove_file(&with), std::fs::remove_file(&without));
    let report = learner::failures::FailureReport::new(&world, &config, &trials);
    assert_eq!(report.collisions, summary.collisions);
    assert!(report.mover_collisions > 0, "{}", summary.table());
    assert_eq!(report.false_collisions, 0, "{report:?}");
    for f in &report.failures {
        assert_eq!(
            f.with_mover,
            f.outcome == learner::env::Outcome::Collision
                && f.obstacle_distance > config.reward.collision_distance + 0.01
        );
    }
    // The same room standing still: nothing to hit.
    let mut still = world.spec.clone();
    still.movers.clear();
    let text = serde_yaml_ng::to_string(&still).unwrap();
    std::fs::write(&path, text).unwrap();
    let mut env = transport(&config);
    let (summary, _) = learner::baseline::evaluate(
        |e: &learner::transport::InProc| e.simulator().world(),
        &config,
        &mut env,
        40,
        5,
        0,
        learner::baseline::Knowledge::Map,
    )
    .unwrap();
    std::fs::remove_file(&path).unwrap();
    assert_eq!(summary.collisions, 0, "{}", summary.table());
}

/// What an episode spec borrows besides the config: `config`'s route planner and judge.
struct SpecParts {
    planner: learner::run::planner::RoutePlanner,
    judge: learner::env::StepJudge,
}

impl SpecParts {
    fn new(config: &TrainConfig) -> Self {
        Self {
            planner: learner::run::planner::RoutePlanner::new(config).unwrap(),
            judge: learner::env::StepJudge {
                config: config.reward.clone(),
            },
        }
    }

    /// One-step transitions, γ 0.99, no recurrent state, no recorded path.
    fn spec<'a>(&'a self, config: &'a TrainConfig) -> learner::rollout::EpisodeSpec<'a> {
        learner::rollout::EpisodeSpec {
            observation: &config.observation,
            actions: &config.actions,
            judge: &self.judge,
            record_path: false,
            n_step: 1,
            gamma: 0.99,
            planner: &self.planner,
            memory: 0,
            sequences: None,
            tracker: None,
            static_world: None,
        }
    }
}

/// The action of the table's command (v, ω).
fn command(config: &TrainConfig, v: f64, w: f64) -> i64 {
    (0..config.actions.len() as i64)
        .find(|&a| {
            let t = config.actions.twist(a);
            t.linear.x == v && t.angular.z == w
        })
        .unwrap()
}

/// The transitions of `actions` sent one by one from the start of episode 7.
fn drive_transitions(config: &TrainConfig, actions: &[i64]) -> Vec<learner::replay::Transition> {
    let mut envs = config.inproc_envs().unwrap();
    let parts = SpecParts::new(config);
    let spec = parts.spec(config);
    let mut running = learner::rollout::Running::start(&mut envs[0], &spec, 0, 7, None).unwrap();
    let mut seen = vec![];
    for &a in actions {
        let mut emit = |t| {
            seen.push(t);
            Ok(())
        };
        running.step(&mut envs[0], &spec, a, &mut emit).unwrap();
    }
    seen
}

#[test]
fn a_policy_that_stacks_observations_learns_the_corridor_and_reloads() {
    let mut config = corridor_config(2);
    config.observation.history = 3;
    let frame = config.observation.frame_dim();
    assert_eq!(config.observation.dim(), 3 * frame + 4);
    // The first input of an episode is its first observation three times, no actions yet.
    let mut envs = config.inproc_envs().unwrap();
    let parts = SpecParts::new(&config);
    let spec = parts.spec(&config);
    let mut running = learner::rollout::Running::start(&mut envs[0], &spec, 0, 7, None).unwrap();
    let f = running.features().to_vec();
    assert_eq!(f.len(), config.observation.dim());
    assert_eq!(f[..frame], f[frame..2 * frame]);
    assert!(f[3 * frame..].iter().all(|&x| x == 0.0));
    let mut emit = |_| Ok(());
    running.step(&mut envs[0], &spec, 3, &mut emit).unwrap();
    let g = running.features();
    // One step on: the old frame moved back one slot, the action taken is the newest.
    assert_eq!(g[frame..2 * frame], f[..frame]);
    assert_eq!(
        g[3 * frame..3 * frame + 2],
        learner::rollout::scaled_action(spec.actions, spec.observation, 3)
    );

    let dir = scratch("history");
    let mut t = Trainer::new(config.clone()).unwrap();
    t.train(&mut envs, &dir, |_| {}).unwrap();
    // The checkpoint keeps the stack's size: eval rebuilds the same input.
    let (agent, saved) = checkpoint::load_agent(&dir.join("best"), tch::Device::Cpu).unwrap();
    assert_eq!(saved.observation.history, 3);
    let (summary, _) = eval::evaluate(&agent, &saved, &mut envs, 50, 12345, 0, |_| {}).unwrap();
    assert!(
        summary.success_rate >= 90.0,
        "history 3 on the corridor: {summary:?}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_policy_that_sees_its_trail_gets_it_last_in_the_frame_and_afresh_each_episode() {
    let mut config = corridor_config(2);
    config.observation.trail = 4;
    let frame = config.observation.frame_dim();
    config.observation.trail = 0;
    assert_eq!(config.observation.frame_dim() + 4, frame);
    config.observation.trail = 4;
    let mut envs = config.inproc_envs().unwrap();
    let parts = SpecParts::new(&config);
    let spec = parts.spec(&config);
    let trail = |r: &learner::rollout::Running| r.features()[frame - 4..].to_vec();
    let mut running = learner::rollout::Running::start(&mut envs[0], &spec, 0, 7, None).unwrap();
    assert_eq!(running.features().len(), config.observation.dim());
    assert_eq!(trail(&running), vec![0.0; 4]);
    // The slowest speed at the fastest turn: a 3.7 cm circle, so every earlier position is
    // within the radius once the last few steps no longer hide them.
    let circle = command(&config, 0.055, 1.5);
    let mut emit = |_| Ok(());
    // The start and the next RECENT − 1 positions are the last RECENT: left out.
    for _ in 1..learner::env::trail::RECENT {
        running
            .step(&mut envs[0], &spec, circle, &mut emit)
            .unwrap();
    }
    assert_eq!(trail(&running), vec![0.0; 4], "the last steps are left out");
    running
        .step(&mut envs[0], &spec, circle, &mut emit)
        .unwrap();
    assert!(
        trail(&running).iter().any(|&w| w > 0.0),
        "the start is behind now"
    );
    for _ in 0..12 {
        running
            .step(&mut envs[0], &spec, circle, &mut emit)
            .unwrap();
    }
    let seen = trail(&running);
    assert!(seen.iter().any(|&w| w > 0.5), "{seen:?}");
    assert!(seen.iter().all(|&w| (0.0..1.0).contains(&w)), "{seen:?}");
    // The network takes the wider input; a new episode starts with no trail.
    let agent = learner::agent::Agent::new(
        config.agent.clone(),
        config.observation.dim(),
        config.actions.len(),
        tch::Device::Cpu,
        0,
    )
    .unwrap();
    assert_eq!(
        agent.q_values(running.features()).len(),
        config.actions.len()
    );
    let again = learner::rollout::Running::start(&mut envs[0], &spec, 1, 8, None).unwrap();
    assert_eq!(trail(&again), vec![0.0; 4]);
}

#[test]
fn the_revisit_term_costs_a_lap_and_only_a_lap_without_showing_the_trail() {
    // The same circling drive twice, the second with `reward.revisit`; the policy sees no
    // trail in either.
    let mut config = corridor_config(2);
    let circle = [command(&config, 0.055, 1.5); 24];
    let mut drive = |revisit: f64| {
        config.reward.revisit = revisit;
        drive_transitions(&config, &circle)
            .into_iter()
            .map(|t| (t.observation, t.reward))
            .collect::<Vec<_>>()
    };
    let (plain, costly) = (drive(0.0), drive(-2.0));
    assert_eq!(plain.len(), 24);
    assert_eq!(costly.len(), 24);
    let recent = learner::env::trail::RECENT;
    for (k, ((obs, r), (obs2, r2))) in plain.iter().zip(&costly).enumerate() {
        assert_eq!(obs, obs2, "step {k}: the observation holds no trail");
        if k + 1 < recent {
            assert_eq!(r, r2, "step {k}: the last RECENT positions are left out");
        } else {
            // Back over its own 3.7 cm circle: up to 2 a step less.
            assert!(r2 < r && r - r2 <= 2.0 + 1e-6, "step {k}: {r} then {r2}");
        }
    }
}

#[test]
fn the_turn_term_costs_the_squared_yaw_rate_of_each_command() {
    let mut config = corridor_config(2);
    // Straight, sharp left, half right, straight, sharp right: the same drive twice.
    let drive = [
        (0.11, 0.0),
        (0.11, 1.5),
        (0.11, -0.75),
        (0.11, 0.0),
        (0.11, -1.5),
    ]
    .map(|(v, w)| command(&config, v, w));
    let mut rewards = |turn: f64| {
        config.reward.turn = turn;
        drive_transitions(&config, &drive)
            .into_iter()
            .map(|t| f64::from(t.reward))
            .collect::<Vec<_>>()
    };
    let (plain, costly) = (rewards(0.0), rewards(-2.0));
    let cost: Vec<f64> = plain.iter().zip(&costly).map(|(a, b)| a - b).collect();
    for (got, want) in cost.iter().zip([0.0, 2.0, 0.5, 0.0, 2.0]) {
        assert!((got - want).abs() < 1e-5, "{cost:?}");
    }
}

#[test]
fn a_recurrent_learner_cuts_episodes_into_overlapping_sequences() {
    let config = corridor_config(4);
    let mut envs = config.inproc_envs().unwrap();
    let parts = SpecParts::new(&config);
    let shape = learner::rollout::SequenceShape {
        burn_in: 3,
        unroll: 4,
    };
    let spec = learner::rollout::EpisodeSpec {
        n_step: 2,
        gamma: 0.9,
        memory: 2,
        sequences: Some(shape),
        tracker: None,
        static_world: None,
        ..parts.spec(&config)
    };
    let mut running = learner::rollout::Running::start(&mut envs[0], &spec, 0, 11, None).unwrap();
    // The features before each step, the state the policy had then, and the final one.
    let (mut seen, mut states, mut sequences) = (vec![], vec![], vec![]);
    let mut emit = |_: learner::replay::Transition| -> Result<(), learner::optim::OptimError> {
        panic!("a recurrent learner's episode emits sequences, not transitions")
    };
    let result = loop {
        seen.push(running.features().to_vec());
        states.push(running.memory().to_vec());
        let step = seen.len() as f32;
        running.set_memory(&[step, -step]);
        // The slowest, tightest turn: a long episode, so several sequences.
        let done = running.step(&mut envs[0], &spec, 0, &mut emit).unwrap();
        sequences.extend(running.take_sequences());
        if let Some(result) = done {
            break result;
        }
    };
    seen.push(running.features().to_vec());
    let steps = result.steps as usize;
    assert!(steps > 12, "{steps} steps");
    // Sequence k starts its trained steps at 4k, with up to 3 burn-in steps before and 2
    // more after for the 2-step targets; every step is trained on exactly once.
    let trained: usize = sequences.iter().map(|s| s.trained as usize).sum();
    assert_eq!(trained, steps);
    assert_eq!(sequences.len(), steps.div_ceil(4));
    let d = config.observation.dim();
    for (k, s) in sequences.iter().enumerate() {
        let start = 4 * k;
        let first = start - 3.min(start);
        assert_eq!(s.burn_in as usize, start - first, "sequence {k}");
        assert_eq!(s.len(), (start + 4 + 2).min(steps) - first, "sequence {k}");
        assert_eq!(
            s.start_state, states[first],
            "sequence {k}: the state before its first step"
        );
        for (j, o) in s.observations.chunks(d).enumerate() {
            assert_eq!(
                o,
                seen[first + j].as_slice(),
                "sequence {k}, observation {j}"
            );
        }
        assert!(s.is_valid(d, 2));
        // Only a real end stops the bootstrap, and only in the last sequence.
        let end = result.outcome.is_some_and(|o| o.is_terminal());
        assert_eq!(s.terminal, end && k + 1 == sequences.len(), "sequence {k}");
    }
    assert_eq!(states[0], [0.0, 0.0], "an episode starts from a zero state");
    assert_eq!(states[1], [1.0, -1.0]);
}

#[test]
fn a_recurrent_policy_learns_the_corridor_from_sequences_and_reloads() {
    let mut config = corridor_config(2);
    config.agent.recurrent = true;
    config.agent.recurrent_hidden = 64;
    config.agent.burn_in = 4;
    config.agent.unroll = 8;
    let dir = scratch("recurrent");
    let mut t = Trainer::new(config.clone()).unwrap();
    assert_eq!(t.agent.memory_width(), 64);
    let mut envs = config.inproc_envs().unwrap();
    t.train(&mut envs, &dir, |_| {}).unwrap();
    let sequences = t.sequences.as_ref().map_or(0, |s| s.len());
    assert!(sequences > 1000, "{sequences} sequences stored");
    assert!(
        t.replay.is_empty(),
        "no transitions: it learns from sequences"
    );
    assert!(t.agent.updates > 2000, "{} updates", t.agent.updates);
    // The checkpoint rebuilds the recurrent network: eval carries its state per trial.
    let (agent, saved) = checkpoint::load_agent(&dir.join("best"), tch::Device::Cpu).unwrap();
    assert!(saved.agent.recurrent);
    assert_eq!(agent.memory_width(), 64);
    let (summary, _) = eval::evaluate(&agent, &saved, &mut envs, 50, 12345, 0, |_| {}).unwrap();
    eprintln!("{}", summary.table());
    assert!(
        summary.success_rate >= 90.0,
        "recurrent DDQN+PER on the corridor: {summary:?}"
    );
    // What a policy is built from is the checkpoint's: eval cannot make it feed-forward.
    let mut params = Parameters::new();
    params.set_override("agent.recurrent", "false").unwrap();
    let err = saved.for_evaluation(&params).unwrap_err();
    assert!(err.contains("agent.recurrent"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}
