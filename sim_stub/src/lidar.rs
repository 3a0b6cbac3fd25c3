//! A 2-D lidar: N beams cast through the world's BVH, REP 117 ranges (`+inf` for no
//! return within range_max, `-inf` closer than range_min), optional seeded Gaussian noise.

use rand::Rng;
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};

use crate::{kinematics::Pose2, world::World};

/// Lidar settings (defaults: TurtleBot3 burger LDS-01).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LidarSpec {
    pub beams: u32,
    /// Angle of the first beam in `base_scan`, rad.
    pub angle_min: f64,
    /// Angular span covered by the beams (`angle_increment × beams`), rad.
    pub span: f64,
    pub range_min: f64,
    pub range_max: f64,
    /// Standard deviation of additive Gaussian range noise, metres (0: exact).
    pub noise_stddev: f64,
}

impl Default for LidarSpec {
    fn default() -> Self {
        Self {
            beams: 360,
            angle_min: 0.0,
            span: std::f64::consts::TAU,
            range_min: 0.12,
            range_max: 3.5,
            noise_stddev: 0.0,
        }
    }
}

impl LidarSpec {
    /// # Errors
    /// `(field, reason)` for an unusable setting.
    pub fn validate(&self) -> Result<(), (&'static str, String)> {
        if self.beams == 0 || self.beams > 100_000 {
            return Err((
                "beams",
                format!("must be in 1..=100000, got {}", self.beams),
            ));
        }
        if !(self.span.is_finite() && self.span > 0.0 && self.span <= std::f64::consts::TAU + 1e-9)
        {
            return Err(("span", format!("must be in (0, 2π], got {}", self.span)));
        }
        if !self.angle_min.is_finite() {
            return Err(("angle_min", "must be finite".into()));
        }
        if !(self.range_min.is_finite() && self.range_min >= 0.0) {
            return Err((
                "range_min",
                format!("must be zero or positive, got {}", self.range_min),
            ));
        }
        if !(self.range_max.is_finite() && self.range_max > self.range_min) {
            return Err((
                "range_max",
                format!("must be finite and above range_min, got {}", self.range_max),
            ));
        }
        if !(self.noise_stddev.is_finite() && self.noise_stddev >= 0.0) {
            return Err((
                "noise_stddev",
                format!("must be zero or positive, got {}", self.noise_stddev),
            ));
        }
        Ok(())
    }

    pub fn angle_increment(&self) -> f64 {
        self.span / f64::from(self.beams)
    }

    /// Angle of the last beam (what LaserScan calls angle_max).
    pub fn angle_max(&self) -> f64 {
        self.angle_min + self.angle_increment() * f64::from(self.beams - 1)
    }
}

/// Scratch for repeated scans: beam directions in the robot frame, computed once.
#[derive(Clone, Debug)]
pub struct Lidar {
    pub spec: LidarSpec,
    /// (cos, sin) of each beam angle in `base_scan`.
    beam_in_robot: Vec<(f64, f64)>,
    noise: Option<Normal<f64>>,
}

impl Lidar {
    pub fn new(spec: LidarSpec) -> Self {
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
        }
    }

    /// Ranges from a lidar at `pose` (the robot centre), written into `ranges`.
    pub fn scan_into(&self, world: &World, pose: Pose2, rng: &mut impl Rng, ranges: &mut Vec<f32>) {
        self.scan_with(pose, rng, ranges, |origin, dir, max| {
            world.cast_ray(origin, dir, max)
        });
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
        let (s, c) = pose.yaw.sin_cos();
        let (range_min, range_max) = (self.spec.range_min, self.spec.range_max);
        ranges.clear();
        ranges.extend(self.beam_in_robot.iter().map(|&(bc, bs)| {
            // ray_in_world = world_from_robot.rotation * beam_in_robot
            let dir = [(c * bc - s * bs) as f32, (s * bc + c * bs) as f32];
            match cast([pose.x, pose.y], dir, range_max as f32) {
                None => f32::INFINITY,
                Some(d) => {
                    let d = match &self.noise {
                        Some(n) => f64::from(d) + n.sample(rng),
                        None => f64::from(d),
                    };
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
