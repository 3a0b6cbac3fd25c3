//! Sensors and actuation as a real robot has them: lidar beams that drop out, a range
//! bias, the TurtleBot3 LDS-01's range-dependent noise; odometry that drifts; commands that
//! arrive late and are executed with noise. Every option defaults to off (a perfect robot),
//! and each draws from its own seeded stream, so turning one on leaves the others' draws
//! unchanged.

use serde::{Deserialize, Serialize};

/// What a dropped beam reads (REP 117: NaN is "no reading", +inf "nothing within range").
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Dropout {
    #[default]
    Nan,
    Inf,
}

/// A lidar model whose geometry and noise replace the world's.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum LidarProfile {
    /// The world's own lidar.
    #[default]
    World,
    /// ROBOTIS LDS-01 (TurtleBot3): 360 beams, 0.12–3.5 m, 5 Hz, accuracy ±15 mm under
    /// 0.5 m and ±5 % beyond (its datasheet), taken here as one standard deviation.
    Lds01,
}

impl LidarProfile {
    /// The scan rate the model has, Hz (`None`: the node's `scan_rate`).
    pub fn scan_rate(self) -> Option<f64> {
        match self {
            LidarProfile::World => None,
            LidarProfile::Lds01 => Some(5.0),
        }
    }
}

/// The imperfections of one robot, all off by default.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Imperfections {
    /// The lidar model (`world` or `lds01`).
    pub lidar_profile: LidarProfile,
    /// Fraction of beams that return nothing, 0–1, each beam drawn on its own.
    pub lidar_dropout: f64,
    /// What a dropped beam reads: `nan` or `inf`.
    pub lidar_dropout_value: Dropout,
    /// Added to every return before clipping to the range limits, metres.
    pub lidar_bias: f64,
    /// Odometry drift: the twist odometry integrates is the true one times (1 + e), e
    /// Gaussian with this standard deviation, drawn every physics step for each of v and ω.
    pub odom_drift: f64,
    /// Commands take effect this many control periods after they arrive.
    pub command_latency: u32,
    /// Actuation noise: each command is executed as itself times (1 + e), e Gaussian with
    /// this standard deviation, drawn once per command for each of v and ω.
    pub actuation_noise: f64,
}

/// The largest command latency, control periods.
pub const MAX_LATENCY: u32 = 100;

impl Imperfections {
    /// Whether every option is off.
    pub fn is_perfect(&self) -> bool {
        *self == Self::default()
    }

    /// # Errors
    /// `(field, reason)` for the first unusable option.
    pub fn validate(&self) -> Result<(), (&'static str, String)> {
        if !(0.0..=1.0).contains(&self.lidar_dropout) {
            return Err((
                "lidar_dropout",
                format!("must be a fraction in [0, 1], got {}", self.lidar_dropout),
            ));
        }
        if !(self.lidar_bias.is_finite() && self.lidar_bias.abs() <= 1.0) {
            return Err((
                "lidar_bias",
                format!("must be in [-1, 1] m, got {}", self.lidar_bias),
            ));
        }
        for (field, value) in [
            ("odom_drift", self.odom_drift),
            ("actuation_noise", self.actuation_noise),
        ] {
            if !(value.is_finite() && (0.0..=1.0).contains(&value)) {
                return Err((
                    field,
                    format!("must be a standard deviation in [0, 1], got {value}"),
                ));
            }
        }
        if self.command_latency > MAX_LATENCY {
            return Err((
                "command_latency",
                format!(
                    "must be at most {MAX_LATENCY} control periods, got {}",
                    self.command_latency
                ),
            ));
        }
        Ok(())
    }
}
