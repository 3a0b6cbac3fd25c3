//! Every imperfection does what it says, and with all of them off the robot is the
//! perfect one, draw for draw.

use sim_stub::{
    Pose2, Simulator, Velocity, World,
    imperfect::{Dropout, Imperfections, LidarProfile},
};

const PERIOD: f64 = 0.25;

fn sim(imperfect: Imperfections) -> Simulator {
    let mut sim = Simulator::new(World::load("empty").unwrap(), 3, 50.0).unwrap();
    sim.set_imperfections(imperfect, PERIOD);
    sim.reset_episode_given(
        Pose2 {
            x: -1.0,
            y: 0.0,
            yaw: 0.0,
        },
        [1.0, 0.0],
    )
    .unwrap();
    sim
}

fn exact_scan() -> Vec<f32> {
    sim(Imperfections::default()).scan()
}

#[test]
fn all_off_is_the_perfect_robot() {
    let mut a = Simulator::new(World::load("empty").unwrap(), 3, 50.0).unwrap();
    let mut b = Simulator::new(World::load("empty").unwrap(), 3, 50.0).unwrap();
    b.set_imperfections(Imperfections::default(), PERIOD);
    for k in 0..20 {
        let c = Velocity {
            linear: 0.2,
            angular: 0.5 * f64::from(k % 3) - 0.5,
        };
        a.set_command(c).unwrap();
        b.set_command(c).unwrap();
        a.step(PERIOD);
        b.step(PERIOD);
        assert_eq!(a.pose(), b.pose());
        assert_eq!(b.odom_pose(), b.pose());
        assert_eq!(a.scan(), b.scan());
    }
}

#[test]
fn dropped_beams_read_nan_or_inf_at_the_rate() {
    for (value, check) in [
        (Dropout::Nan, f32::is_nan as fn(f32) -> bool),
        (Dropout::Inf, |r: f32| r == f32::INFINITY),
    ] {
        let mut s = sim(Imperfections {
            lidar_dropout: 0.2,
            lidar_dropout_value: value,
            ..Default::default()
        });
        let exact = exact_scan();
        // Beams that meet a wall (the far corners are out of range): only dropouts miss.
        assert!(exact.iter().filter(|r| r.is_finite()).count() > 300);
        let (mut dropped, mut total) = (0, 0);
        for _ in 0..50 {
            // The robot at rest: each step's scan draws anew.
            s.step(PERIOD);
            let scan = s.scan();
            for (r, e) in scan.iter().zip(&exact).filter(|(_, e)| e.is_finite()) {
                total += 1;
                if check(*r) {
                    dropped += 1;
                } else {
                    assert_eq!(r, e, "a beam kept is the exact one");
                }
            }
        }
        let rate = f64::from(dropped) / f64::from(total);
        assert!((rate - 0.2).abs() < 0.01, "{value:?}: rate {rate}");
    }
}

#[test]
fn a_scan_is_the_same_at_one_instant_and_new_at_the_next() {
    // What makes sim_stub (which also scans at a reset) and the in-process simulator see
    // the same noise: the draws follow the episode and the sim time, not how often the
    // lidar was read.
    let imperfect = Imperfections {
        lidar_dropout: 0.3,
        ..Default::default()
    };
    let mut s = sim(imperfect.clone());
    let first = s.scan();
    let again = s.scan();
    assert_eq!(format!("{first:?}"), format!("{again:?}"));
    s.step(PERIOD);
    let next = s.scan();
    assert_ne!(format!("{first:?}"), format!("{next:?}"));
    // A simulator that read its lidar ten more times sees the same scan at the next step.
    let mut t = sim(imperfect);
    for _ in 0..10 {
        t.scan();
    }
    t.step(PERIOD);
    assert_eq!(format!("{next:?}"), format!("{:?}", t.scan()));
}

#[test]
fn a_bias_shifts_every_return() {
    let mut s = sim(Imperfections {
        lidar_bias: 0.05,
        ..Default::default()
    });
    for (r, e) in s
        .scan()
        .iter()
        .zip(&exact_scan())
        .filter(|(_, e)| **e < 3.4)
    {
        assert!((r - e - 0.05).abs() < 1e-5, "{r} vs {e}");
    }
}

#[test]
fn the_lds01_profile_has_its_geometry_rate_and_range_dependent_noise() {
    let mut s = sim(Imperfections {
        lidar_profile: LidarProfile::Lds01,
        ..Default::default()
    });
    let spec = &s.lidar().spec;
    assert_eq!(
        (spec.beams, spec.range_min, spec.range_max),
        (360, 0.12, 3.5)
    );
    assert_eq!(LidarProfile::Lds01.scan_rate(), Some(5.0));
    let exact = exact_scan();
    // Near (< 0.5 m) and far (> 1 m) beams: σ 15 mm against 5 % of the range.
    let mut s2 = Simulator::new(World::load("empty").unwrap(), 3, 50.0).unwrap();
    s2.set_imperfections(
        Imperfections {
            lidar_profile: LidarProfile::Lds01,
            ..Default::default()
        },
        PERIOD,
    );
    s2.reset_episode_given(
        Pose2 {
            x: -1.6,
            y: 0.0,
            yaw: 0.0,
        },
        [1.0, 0.0],
    )
    .unwrap();
    let exact_near = {
        let mut e = Simulator::new(World::load("empty").unwrap(), 3, 50.0).unwrap();
        e.reset_episode_given(
            Pose2 {
                x: -1.6,
                y: 0.0,
                yaw: 0.0,
            },
            [1.0, 0.0],
        )
        .unwrap();
        e.scan()
    };
    let spread = |sim: &mut Simulator, exact: &[f32], beam: usize| {
        let errors: Vec<f64> = (0..400)
            .map(|_| {
                sim.step(PERIOD);
                f64::from(sim.scan()[beam] - exact[beam])
            })
            .collect();
        let mean = errors.iter().sum::<f64>() / errors.len() as f64;
        (errors.iter().map(|e| (e - mean).powi(2)).sum::<f64>() / errors.len() as f64).sqrt()
    };
    // Beam 180 faces −x: the wall 0.4 m behind at x = −2 from x = −1.6.
    assert!((exact_near[180] - 0.4).abs() < 1e-3, "{}", exact_near[180]);
    let near = spread(&mut s2, &exact_near, 180);
    assert!((near - 0.015).abs() < 0.003, "near σ {near}");
    // Beam 0 faces +x: the wall 3 m ahead from x = −1.
    let far = spread(&mut s, &exact, 0);
    let expected = 0.05 * f64::from(exact[0]);
    assert!(
        (far - expected).abs() < 0.2 * expected,
        "far σ {far} vs {expected}"
    );
}

#[test]
fn odometry_drifts_from_the_true_pose_and_resets_with_the_episode() {
    let mut s = sim(Imperfections {
        odom_drift: 0.1,
        ..Default::default()
    });
    let mut exact = sim(Imperfections::default());
    for k in 0..40 {
        let c = Velocity {
            linear: 0.2,
            angular: if k < 20 { 0.4 } else { -0.4 },
        };
        s.set_command(c).unwrap();
        exact.set_command(c).unwrap();
        s.step(PERIOD);
        exact.step(PERIOD);
    }
    // The truth is untouched by drift; only odometry's belief moves away from it.
    assert_eq!(s.pose(), exact.pose());
    let (o, p) = (s.odom_pose(), s.pose());
    let error = (o.x - p.x).hypot(o.y - p.y);
    assert!(error > 0.005, "odometry error {error} after 2 m");
    assert!(error < 0.5, "odometry error {error}: drift, not chaos");
    s.reset_world();
    assert_eq!(s.odom_pose(), s.pose());
}

#[test]
fn a_command_takes_effect_k_periods_late() {
    for k in [1u32, 3] {
        let mut s = sim(Imperfections {
            command_latency: k,
            ..Default::default()
        });
        s.set_command(Velocity {
            linear: 0.2,
            angular: 0.0,
        })
        .unwrap();
        for step in 0..k {
            s.step(PERIOD);
            assert_eq!(s.pose().x, -1.0, "latency {k}: moved during period {step}");
        }
        s.step(PERIOD);
        assert!(
            s.pose().x > -1.0 + 0.04,
            "latency {k}: the command never arrived"
        );
    }
}

#[test]
fn actuation_noise_scales_each_command_by_its_own_draw() {
    let mut s = sim(Imperfections {
        actuation_noise: 0.1,
        ..Default::default()
    });
    let mut ratios = vec![];
    for _ in 0..300 {
        s.reset_world();
        s.set_command(Velocity {
            linear: 0.1,
            angular: 0.0,
        })
        .unwrap();
        s.step(PERIOD);
        // After 0.25 s at most 0.1·(1+e) m/s (acceleration over in 0.04 s).
        ratios.push(s.velocity().linear / 0.1);
    }
    let mean = ratios.iter().sum::<f64>() / ratios.len() as f64;
    let sd = (ratios.iter().map(|r| (r - mean).powi(2)).sum::<f64>() / ratios.len() as f64).sqrt();
    assert!((mean - 1.0).abs() < 0.02, "mean {mean}");
    assert!((sd - 0.1).abs() < 0.02, "σ {sd}");
}

#[test]
fn bad_values_are_named() {
    for (imperfect, field) in [
        (
            Imperfections {
                lidar_dropout: 1.5,
                ..Default::default()
            },
            "lidar_dropout",
        ),
        (
            Imperfections {
                lidar_dropout: f64::NAN,
                ..Default::default()
            },
            "lidar_dropout",
        ),
        (
            Imperfections {
                lidar_bias: f64::INFINITY,
                ..Default::default()
            },
            "lidar_bias",
        ),
        (
            Imperfections {
                odom_drift: -0.1,
                ..Default::default()
            },
            "odom_drift",
        ),
        (
            Imperfections {
                actuation_noise: 2.0,
                ..Default::default()
            },
            "actuation_noise",
        ),
        (
            Imperfections {
                command_latency: 1000,
                ..Default::default()
            },
            "command_latency",
        ),
    ] {
        assert_eq!(imperfect.validate().unwrap_err().0, field);
    }
    let e = serde_yaml_ng::from_str::<Imperfections>("lidar_dropout_value: zero").unwrap_err();
    assert!(e.to_string().contains("nan"), "{e}");
}
