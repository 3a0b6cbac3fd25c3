//! The configuration's tests: the profiles, parameters over them, and validation.

use super::*;

#[test]
fn paper_profile_is_table_one_as_printed() {
    let p = TrainConfig::profile(Profile::Paper);
    assert_eq!((p.epsilon(0), p.epsilon(10_000)), (0.05, 0.05));
    assert_eq!(p.agent.gamma, 0.99);
    assert_eq!(p.agent.learning_rate, 0.03);
    assert_eq!(p.per.beta_start, 0.1);
    assert_eq!(p.episodes, 2500);
    assert_eq!(p.buffer_size, 3000);
    // The paper's state: 15 sectors, goal distance and heading.
    assert_eq!(p.observation.dim(), 17);
    p.validate().unwrap();
    TrainConfig::profile(Profile::Tuned).validate().unwrap();
}

#[test]
fn evaluation_takes_the_users_transport_but_not_a_different_policy() {
    let trained = TrainConfig::profile(Profile::Tuned);
    let mut params = pernav_node::Parameters::new();
    for (name, value) in [
        ("ros2.mode", "realtime"),
        ("ros2.reset", "std_srvs"),
        ("ros2.reset_service", "/reset_world"),
        ("ros2.goals", "[[1.2, 0.6]]"),
        // The same value the policy was trained with is no change.
        ("control_period", "0.25"),
    ] {
        params.set_override(name, value).unwrap();
    }
    let c = trained.for_evaluation(&params).unwrap();
    assert_eq!(c.ros2.mode, crate::transport::ros2::StepMode::Realtime);
    assert_eq!(c.ros2.goals, vec![[1.2, 0.6]]);
    assert_eq!(c.ros2.reset_service, "/reset_world");
    assert_eq!(c.observation, trained.observation);
    for (name, value, field) in [
        ("observation.range_scale", "3.5", "observation.range_scale"),
        ("control_period", "0.5", "control_period"),
        ("actions.linear", "[0.1, 0.2]", "actions.linear"),
        ("agent.dueling", "true", "agent.dueling"),
    ] {
        let mut params = pernav_node::Parameters::new();
        params.set_override(name, value).unwrap();
        let e = trained.for_evaluation(&params).unwrap_err();
        assert!(e.contains(&format!("`{field}`")), "{name}: {e}");
    }
    let mut params = pernav_node::Parameters::new();
    params.set_override("ros2.bogus", "1").unwrap();
    assert!(
        trained
            .for_evaluation(&params)
            .unwrap_err()
            .contains("ros2.bogus")
    );
}

#[test]
fn imperfections_reach_the_in_process_simulator_and_bad_ones_are_named() {
    let mut params = pernav_node::Parameters::new();
    params
        .set_override("imperfect.lidar_dropout", "0.5")
        .unwrap();
    params
        .set_override("imperfect.command_latency", "2")
        .unwrap();
    let c = TrainConfig::from_params(Profile::Tuned, &params).unwrap();
    let mut env = c.inproc().unwrap();
    assert_eq!(env.simulator().imperfections().command_latency, 2);
    let (sensed, _) = crate::transport::Transport::reset(&mut env, 7).unwrap();
    let dropped = sensed.scan.ranges.iter().filter(|r| r.is_nan()).count();
    assert!(
        (120..240).contains(&dropped),
        "{dropped} of 360 beams dropped"
    );
    // Evaluation may set them too: they are the robot's, not the policy's.
    let e = c.for_evaluation(&params).unwrap();
    assert_eq!(e.imperfect, c.imperfect);
    let mut params = pernav_node::Parameters::new();
    params.set_override("imperfect.odom_drift", "-1").unwrap();
    let e = TrainConfig::from_params(Profile::Tuned, &params).unwrap_err();
    assert!(e.contains("imperfect.odom_drift"), "{e}");
}

#[test]
fn a_range_encoding_is_a_parameter_and_an_unknown_one_is_named() {
    let mut params = pernav_node::Parameters::new();
    params
        .set_override("observation.range_encoding", "minmax")
        .unwrap();
    let c = TrainConfig::from_params(Profile::Tuned, &params).unwrap();
    assert_eq!(
        c.observation.range_encoding,
        crate::env::observation::RangeEncoding::MinMax
    );
    // Two features a sector: one more a sector than the profile's own.
    let linear = TrainConfig::profile(Profile::Tuned).observation;
    assert_eq!(
        c.observation.frame_dim(),
        linear.frame_dim() + linear.sectors
    );
    let mut params = pernav_node::Parameters::new();
    params
        .set_override("observation.range_encoding", "maxmin")
        .unwrap();
    let e = TrainConfig::from_params(Profile::Tuned, &params).unwrap_err();
    assert!(e.contains("range_encoding"), "{e}");
}

#[test]
fn bad_ros2_settings_are_refused_by_name() {
    let mut c = TrainConfig::profile(Profile::Tuned);
    c.ros2.max_skew = -1.0;
    assert!(c.validate().unwrap_err().contains("ros2.max_skew"));
    c.ros2.max_skew = 0.1;
    c.ros2.goals = vec![[1.0, f64::NAN]];
    assert!(c.validate().unwrap_err().contains("ros2.goals"));
    c.ros2.goals = vec![[1.0, 2.0]];
    c.ros2.step_timeout = 0.0;
    assert!(c.validate().unwrap_err().contains("ros2.step_timeout"));
    c.ros2.step_timeout = 1.0;
    c.ros2.robots = 0;
    assert!(c.validate().unwrap_err().contains("ros2.robots"));
    c.ros2.robots = 1;
    c.apex.batch = 0;
    assert!(c.validate().unwrap_err().contains("apex.batch"));
    c.apex.batch = 64;
    c.apex.weights_topic = "2bad//name".into();
    assert!(c.validate().unwrap_err().contains("apex.weights_topic"));
    c.apex.weights_topic = "pernav/weights".into();
    c.apex.max_backlog = c.apex.weights_every;
    assert!(c.validate().unwrap_err().contains("apex.max_backlog"));
    c.apex.max_backlog = 0;
    c.validate().unwrap();
}

#[test]
fn a_mirror_is_refused_by_name_where_there_is_none() {
    let mut c = TrainConfig::profile(Profile::Tuned);
    c.agent.mirror = true;
    c.validate().unwrap();
    assert!(c.symmetry().unwrap().is_some());
    c.observation.pose = true;
    let e = c.validate().unwrap_err();
    assert!(
        e.contains("agent.mirror") && e.contains("observation.pose"),
        "{e}"
    );
    c.observation.pose = false;
    c.actions.angular = vec![0.0, 0.75, 1.5];
    let e = c.validate().unwrap_err();
    assert!(e.contains("agent.mirror") && e.contains("actions"), "{e}");
    c.actions = TrainConfig::profile(Profile::Tuned).actions;
    c.agent.recurrent = true;
    let e = c.validate().unwrap_err();
    assert!(e.contains("agent.mirror"), "{e}");
    c.agent.mirror = false;
    c.agent.mirror_replay = true;
    let e = c.validate().unwrap_err();
    assert!(e.contains("agent.mirror_replay"), "{e}");
    c.agent.recurrent = false;
    c.validate().unwrap();
}

#[test]
fn the_teacher_drives_its_share_of_episodes_until_its_time_and_is_checked() {
    let teacher = TeacherConfig {
        fraction: 0.25,
        until: 0.5,
    };
    let driven = (0..10_000).filter(|&i| teacher.drives(i, 0.1)).count();
    assert!((2300..2700).contains(&driven), "{driven} of 10000");
    // The same episodes each time; none past `until`, none at 0.
    assert_eq!(
        driven,
        (0..10_000).filter(|&i| teacher.drives(i, 0.49)).count()
    );
    assert!(!(0..1000).any(|i| teacher.drives(i, 0.5)));
    assert!(!(0..1000).any(|i| TeacherConfig::default().drives(i, 0.0)));
    let mut c = TrainConfig::profile(Profile::Tuned);
    for bad in [-0.1, 1.5, f64::NAN] {
        c.teacher.fraction = bad;
        let e = c.validate().unwrap_err();
        assert!(e.contains("teacher.fraction"), "{e}");
    }
    c.teacher.fraction = 0.25;
    c.teacher.until = f64::INFINITY;
    let e = c.validate().unwrap_err();
    assert!(e.contains("teacher.until"), "{e}");
    c.teacher.until = 1.0;
    c.validate().unwrap();
    for bad in [-1.0, 101.0, f64::NAN] {
        c.agent.margin_loss = bad;
        let e = c.validate().unwrap_err();
        assert!(e.contains("agent.margin_loss"), "{e}");
    }
    c.agent.margin_loss = 1.0;
    for bad in [0.0, -0.8, f64::INFINITY] {
        c.agent.margin = bad;
        let e = c.validate().unwrap_err();
        assert!(e.contains("agent.margin"), "{e}");
    }
    c.agent.margin = 0.8;
    c.validate().unwrap();
    c.agent.recurrent = true;
    c.checkpoint_replay = false;
    let e = c.validate().unwrap_err();
    assert!(e.contains("agent.margin_loss"), "{e}");
}

#[test]
fn a_bad_scan_memory_is_refused_by_name() {
    let mut c = TrainConfig::profile(Profile::Tuned);
    c.observation.scan_memory = 17;
    let e = c.validate().unwrap_err();
    assert!(e.contains("observation.scan_memory"), "{e}");
    c.observation.scan_memory = 9;
    for cell in [0.0, -0.5, f64::NAN, f64::INFINITY] {
        c.observation.scan_memory_cell = cell;
        let e = c.validate().unwrap_err();
        assert!(e.contains("observation.scan_memory_cell"), "{e}");
    }
    c.observation.scan_memory_cell = 0.4;
    c.validate().unwrap();
    assert_eq!(
        c.observation.frame_dim(),
        TrainConfig::profile(Profile::Tuned).observation.frame_dim() + 81
    );
}

#[test]
fn a_bad_scan_filter_is_refused_by_name() {
    let mut c = TrainConfig::profile(Profile::Tuned);
    for median in [0, 4, 17] {
        c.scan_filter.median = median;
        let e = c.validate().unwrap_err();
        assert!(e.contains("scan_filter.median"), "{e}");
    }
    c.scan_filter.median = 5;
    c.validate().unwrap();
}

#[test]
fn a_bad_trail_is_refused_by_name() {
    let mut c = TrainConfig::profile(Profile::Tuned);
    c.observation.trail = 65;
    assert!(c.validate().unwrap_err().contains("observation.trail"));
    c.observation.trail = 8;
    for radius in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        c.observation.trail_radius = radius;
        let e = c.validate().unwrap_err();
        assert!(e.contains("observation.trail_radius"), "{e}");
    }
    c.observation.trail_radius = 2.0;
    c.validate().unwrap();
    for revisit in [0.5, -101.0, f64::NAN, f64::NEG_INFINITY] {
        c.reward.revisit = revisit;
        let e = c.validate().unwrap_err();
        assert!(e.contains("reward.revisit"), "{e}");
    }
    c.reward.revisit = -0.5;
    c.validate().unwrap();
    for turn in [0.1, -101.0, f64::NAN] {
        c.reward.turn = turn;
        let e = c.validate().unwrap_err();
        assert!(e.contains("reward.turn"), "{e}");
    }
    c.reward.turn = -1.0;
    c.validate().unwrap();
}
