//! `builtin_interfaces`: Time and Duration exactly as on the wire.
//!
//! ros2-client's own `Time` folds `nanosec` into seconds; these keep the two fields as
//! received, so a decode–encode round trip is byte exact.

use serde::{Deserialize, Serialize};

use crate::ros_message;

/// `builtin_interfaces/msg/Time`.
#[derive(
    Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize,
)]
pub struct Time {
    pub sec: i32,
    pub nanosec: u32,
}
ros_message!(Time, "builtin_interfaces/msg/Time");

/// `builtin_interfaces/msg/Duration`.
#[derive(
    Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize,
)]
pub struct Duration {
    pub sec: i32,
    pub nanosec: u32,
}
ros_message!(Duration, "builtin_interfaces/msg/Duration");

impl Time {
    /// From nanoseconds since the epoch (or since sim start, for sim time).
    pub fn from_nanos(nanos: i64) -> Self {
        Self {
            sec: nanos.div_euclid(1_000_000_000) as i32,
            nanosec: nanos.rem_euclid(1_000_000_000) as u32,
        }
    }

    pub fn to_nanos(self) -> i64 {
        i64::from(self.sec) * 1_000_000_000 + i64::from(self.nanosec)
    }

    /// From seconds as a float (sim time); rounds to the nearest nanosecond.
    pub fn from_secs_f64(secs: f64) -> Self {
        Self::from_nanos((secs * 1e9).round() as i64)
    }

    pub fn as_secs_f64(self) -> f64 {
        self.to_nanos() as f64 * 1e-9
    }
}

impl From<ros2_client::builtin_interfaces::Time> for Time {
    fn from(t: ros2_client::builtin_interfaces::Time) -> Self {
        Self::from_nanos(t.to_nanos())
    }
}

impl From<Time> for ros2_client::builtin_interfaces::Time {
    fn from(t: Time) -> Self {
        Self::from_nanos(t.to_nanos())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nanos_round_trip_including_negative_times() {
        for nanos in [
            0,
            1,
            999_999_999,
            1_000_000_000,
            -1,
            -1_500_000_000,
            1_765_000_000_123_456_789,
        ] {
            let t = Time::from_nanos(nanos);
            assert!(t.nanosec < 1_000_000_000);
            assert_eq!(t.to_nanos(), nanos);
        }
        assert_eq!(
            Time::from_secs_f64(1.25),
            Time {
                sec: 1,
                nanosec: 250_000_000
            }
        );
    }
}
