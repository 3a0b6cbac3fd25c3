//! A 2-D lidar: N beams cast through the world's BVH, REP 117 ranges (`+inf` for no
//! return within range_max, `-inf` closer than range_min), optional seeded Gaussian noise,
//! and the imperfections of [`crate::imperfect`]: dropped beams, a bias, the LDS-01 model.

use rand::Rng;
use rand_distr::{Distribution, Normal};

pub use crate::world::LidarSpec;
use crate::{
    imperfect::{Dropout, Imperfections, LidarProfile},
    kinematics::Pose2,
    movers::Movers,
    world::World,
};

/// Scratch for repeated scans: beam directions in the robot frame, computed once.
#[derive(Clone, Debug)]
pub struct Lidar {
    pub spec: LidarSpec,
    /// (cos, sin) of each beam angle in `base_scan` (the lidar's own frame).
    beam_in_robot: Vec<(f64, f64)>,
    noise: Option<Normal<f64>>,
    /// LDS-01's range-dependent noise instead of `noise`.
    lds01: bool,
    dropout: f64,
    dropout_value: f32,
    bias: f64,
}

impl Lidar {
    pub fn new(spec: LidarSpec) -> Self {
        Self::with(spec, &Imperfections::default())
    }

    /// The world's lidar `spec` as `imperfect` makes it (a profile replaces its geometry).
    pub fn with(mut spec: LidarSpec, imperfect: &Imperfections) -> Self {
        let lds01 = imperfect.lidar_profile == LidarProfile::Lds01;
        if lds01 {
            // The default lidar is the LDS-01's geometry, noise off (its own noise is below),
            // where a TurtleBot3 carries it.
            spec = LidarSpec {
                mount: crate::world::spec::LDS01_MOUNT,
                ..LidarSpec::default()
            };
        }
        let inc = spec.angle_increment();
        let beam_in_robot = (0..spec.beams)
            .map(|i| (spec.angle_min + inc * f64::from(i)).sin_cos())
            .map(|(s, c)| (c, s))
            .collect();
        let noise = (spec.noise_stddev > 0.0)
            .then(|| Normal::new(0.0, spec.noise_stddev).expect("validated stddev"));
        Self {
            spec,
            beam_in_robot,
            noise,
            lds01,
            dropout: imperfect.lidar_dropout,
            dropout_value: match imperfect.lidar_dropout_value {
                Dropout::Nan => f32::NAN,
                Dropout::Inf => f32::INFINITY,
            },
            bias: imperfect.lidar_bias,
        }
    }

    /// Ranges from the lidar of a robot at `pose` (the lidar at its mount) among the world
    /// and its movers, written into `ranges`.
    pub fn scan_into(
        &self,
        world: &World,
        movers: &Movers,
        pose: Pose2,
        rng: &mut impl Rng,
        ranges: &mut Vec<f32>,
    ) {
        if movers.is_empty() {
            self.scan_with(pose, rng, ranges, |origin, dir, max| {
                world.cast_ray(origin, dir, max)
            });
            return;
        }
        self.scan_with(pose, rng, ranges, |origin, dir, max| {
            let wall = world.cast_ray(origin, dir, max);
            match movers.cast_ray(origin, dir, wall.unwrap_or(max)) {
                Some(m) => Some(m),
                None => wall,
            }
        });
    }

    /// Each beam replaced by the dropout value at the dropout rate, drawn from `rng`.
    pub fn drop_beams(&self, ranges: &mut [f32], rng: &mut impl Rng) {
        if self.dropout > 0.0 {
            for r in ranges {
                if rng.random_bool(self.dropout) {
                    *r = self.dropout_value;
                }
            }
        }
    }

    /// The same scan with every beam tested against every shape: the reference.
    pub fn scan_brute_force(&self, world: &World, pose: Pose2, rng: &mut impl Rng) -> Vec<f32> {
        let mut ranges = Vec::new();
        self.scan_with(pose, rng, &mut ranges, |origin, dir, max| {
            world.cast_ray_brute_force(origin, dir, max)
        });
        ranges
    }

    fn scan_with(
        &self,
        pose: Pose2,
        rng: &mut impl Rng,
        ranges: &mut Vec<f32>,
        mut cast: impl FnMut([f64; 2], [f32; 2], f32) -> Option<f32>,
    ) {
        let [mount_x, mount_y, _, mount_yaw] = self.spec.mount;
        let (s, c) = pose.yaw.sin_cos();
        // lidar_in_world = world_from_robot * mount
        let origin = [
            pose.x + c * mount_x - s * mount_y,
            pose.y + s * mount_x + c * mount_y,
        ];
        let (s, c) = (pose.yaw + mount_yaw).sin_cos();
        let (range_min, range_max) = (self.spec.range_min, self.spec.range_max);
        ranges.clear();
        ranges.extend(self.beam_in_robot.iter().map(|&(bc, bs)| {
            // ray_in_world = world_from_lidar.rotation * beam_in_lidar
            let dir = [(c * bc - s * bs) as f32, (s * bc + c * bs) as f32];
            match cast(origin, dir, range_max as f32) {
                None => f32::INFINITY,
                Some(d) => {
                    let d = if self.lds01 {
                        let d = f64::from(d);
                        let sigma = if d < 0.5 { 0.015 } else { 0.05 * d };
                        d + sigma * rng.sample::<f64, _>(rand_distr::StandardNormal)
                    } else {
                        match &self.noise {
                            Some(n) => f64::from(d) + n.sample(rng),
                            None => f64::from(d),
                        }
                    } + self.bias;
                    if d < range_min {
                        f32::NEG_INFINITY
                    } else if d > range_max {
                        f32::INFINITY
                    } else {
                        d as f32
                    }
                }
            }
        }));
    }
}
