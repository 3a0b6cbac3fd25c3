//! A spatial median over neighbouring beams, before anything reads the scan. A real lidar's
//! ranges are noisy beam by beam (the LDS-01: ±15 mm under 0.5 m), and the collision rule,
//! the observation's sector minima and the shield all take a minimum over many beams: the
//! minimum of noisy beams sits well below the true clearance. With 360 beams and a wall
//! 0.16 m away, 4 scans in 10 have a beam under the 0.13 m collision rule; after a median of
//! 5 neighbours none of 400 do (`tests/transfer.rs`), while any obstacle that covers three
//! of the five beams (a 1 cm post at 0.13 m covers four) keeps its range. It runs on the
//! beams as measured, before the scan is placed in the base frame: the placement fills empty
//! bins with a neighbour's reading, which would copy a noisy beam before the median saw it.
//! laser_filters' `LaserScanSpeckleFilter` does the same job on ROS 2 robots.

use pernav_msgs::sensor_msgs::LaserScan;
use serde::{Deserialize, Serialize};

/// The largest window: wider would round off obstacles a robot must see.
pub const MAX_MEDIAN: usize = 15;

#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ScanFilter {
    /// Each beam becomes the median of this many neighbouring beams, itself in the middle
    /// (odd, 1..=15; 1: the scan as it came).
    pub median: usize,
}

impl Default for ScanFilter {
    fn default() -> Self {
        Self { median: 1 }
    }
}

impl ScanFilter {
    /// # Errors
    /// `(field, reason)` for a window that is even, zero or wider than [`MAX_MEDIAN`].
    pub fn validate(&self) -> Result<(), (&'static str, String)> {
        if self.median.is_multiple_of(2) || self.median > MAX_MEDIAN {
            return Err((
                "median",
                format!(
                    "must be an odd number of beams in 1..={MAX_MEDIAN}, got {}",
                    self.median
                ),
            ));
        }
        Ok(())
    }

    /// Filters `scan` in place. Readings order as REP 117 means them: `-inf` (closer than
    /// `range_min`) below every return, `+inf` (nothing in range) above; NaN (no reading)
    /// takes no part, and a beam whose whole window is NaN stays NaN. A full turn wraps
    /// round; a partial scan's window shrinks at its ends.
    pub fn apply(&self, scan: &mut LaserScan) {
        let n = scan.ranges.len();
        if self.median <= 1 || n < 2 {
            return;
        }
        let half = self.median / 2;
        let span = n as f64 * f64::from(scan.angle_increment).abs();
        let full = (span - std::f64::consts::TAU).abs() < f64::from(scan.angle_increment).abs();
        let ranges = &scan.ranges;
        let mut window = Vec::with_capacity(self.median);
        let filtered = (0..n)
            .map(|i| {
                window.clear();
                for k in 0..self.median {
                    let j = i as i64 + k as i64 - half as i64;
                    let j = if full {
                        Some(j.rem_euclid(n as i64) as usize)
                    } else {
                        usize::try_from(j).ok().filter(|&j| j < n)
                    };
                    if let Some(r) = j.map(|j| ranges[j]).filter(|r| !r.is_nan()) {
                        window.push(r);
                    }
                }
                if window.is_empty() {
                    return ranges[i];
                }
                window.sort_by(f32::total_cmp);
                // An even count (a NaN or a scan's end in the window): the lower middle, the
                // side that keeps an obstacle.
                window[(window.len() - 1) / 2]
            })
            .collect();
        scan.ranges = filtered;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scan(ranges: Vec<f32>, full: bool) -> LaserScan {
        let n = ranges.len() as f32;
        let span = if full { std::f32::consts::TAU } else { 1.0 };
        LaserScan {
            angle_min: -span / 2.0,
            angle_max: span / 2.0,
            angle_increment: span / n,
            range_min: 0.12,
            range_max: 3.5,
            ranges,
            ..LaserScan::default()
        }
    }

    fn median(window: usize, ranges: Vec<f32>, full: bool) -> Vec<f32> {
        let mut s = scan(ranges, full);
        ScanFilter { median: window }.apply(&mut s);
        s.ranges
    }

    #[test]
    fn a_single_short_beam_is_removed_and_a_wide_obstacle_kept() {
        let mut r = vec![1.0; 36];
        r[5] = 0.05;
        r[20..26].fill(0.3);
        let out = median(5, r, true);
        assert_eq!(out[5], 1.0);
        assert!(out[20..26].iter().all(|&v| v == 0.3), "{out:?}");
    }

    #[test]
    fn one_is_the_scan_as_it_came() {
        let r = vec![1.0, f32::NAN, 0.2, f32::NEG_INFINITY, f32::INFINITY];
        let out = median(1, r.clone(), false);
        assert_eq!(format!("{out:?}"), format!("{r:?}"));
    }

    #[test]
    fn infinities_order_as_rep_117_says_and_nan_takes_no_part() {
        // Two -inf of three: too close to measure, still.
        let out = median(
            3,
            vec![f32::NEG_INFINITY, f32::NEG_INFINITY, 0.5, 0.5],
            false,
        );
        assert_eq!(out[1], f32::NEG_INFINITY);
        // A lone +inf among returns is a return; a lone return among +inf is nothing.
        let out = median(
            3,
            vec![0.4, f32::INFINITY, 0.4, f32::INFINITY, f32::INFINITY],
            false,
        );
        assert_eq!(out[1], 0.4);
        assert_eq!(out[3], f32::INFINITY);
        // NaN neighbours drop out; a window of NaN only stays NaN.
        let out = median(3, vec![f32::NAN, 0.7, f32::NAN, f32::NAN, f32::NAN], false);
        assert_eq!(out[0], 0.7);
        assert!(out[3].is_nan());
    }

    #[test]
    fn a_full_turn_wraps_and_a_partial_scan_does_not() {
        let mut r = vec![2.0; 10];
        r[9] = 0.3;
        r[8] = 0.3;
        // Full: beam 0's window is 9, 0, 1 → 0.3, 2, 2; beam 9's is 8, 9, 0 → 0.3.
        let out = median(3, r.clone(), true);
        assert_eq!((out[0], out[9]), (2.0, 0.3));
        // Partial: beam 9's window is 8, 9 only, the lower middle 0.3.
        let out = median(3, r, false);
        assert_eq!(out[9], 0.3);
    }

    #[test]
    fn even_zero_or_wide_windows_are_refused_by_name() {
        for bad in [0, 2, 17] {
            let (field, why) = ScanFilter { median: bad }.validate().unwrap_err();
            assert_eq!(field, "median");
            assert!(why.contains(&bad.to_string()), "{why}");
        }
        assert!(ScanFilter { median: 5 }.validate().is_ok());
    }
}
