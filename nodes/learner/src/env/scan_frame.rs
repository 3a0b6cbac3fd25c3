//! The scan placed in the robot's base frame. A lidar mounted off the centre (a TurtleBot3's
//! LDS-01 sits 3.2 cm behind it) sees each obstacle at a range and bearing that are not the
//! centre's: a wall 0.15 m behind the centre is 0.118 m from the lidar, inside the collision
//! rule. Every beam's point is moved into the base frame and the scan binned again there,
//! so the observation, the collision rule, the shield, the trail, the scan memory and the
//! classical planner all measure from the centre, as the policy learnt.

use pernav_msgs::sensor_msgs::LaserScan;

use super::Frame;

/// Whether `base_from_scan` moves anything (a lidar on the centre, facing forward).
pub fn is_centred(base_from_scan: &Frame) -> bool {
    base_from_scan.x.abs() < 1e-9
        && base_from_scan.y.abs() < 1e-9
        && base_from_scan.yaw.abs() < 1e-9
}

/// `scan` as a lidar at the base's centre, facing its x axis, would have seen it: the same
/// beam angles and count, each bin the nearest point that lands in it, in `base_frame`.
///
/// A bin no point lands in (the points spread as the lidar moves off the centre) takes the
/// nearer of its nearest neighbours on each side, so a gap never opens where an obstacle is.
/// Beams with no return (`+inf`, NaN) keep their direction; one closer than `range_min`
/// (`-inf`) stays `-inf` in its bin, whatever else lands there. Intensities do not survive the
/// move and are dropped. A centred lidar's scan is left exactly as it came.
pub fn to_base_frame(scan: &mut LaserScan, base_from_scan: &Frame, base_frame: &str) {
    if is_centred(base_from_scan) || scan.ranges.is_empty() {
        return;
    }
    let n = scan.ranges.len();
    let (angle_min, increment) = (f64::from(scan.angle_min), f64::from(scan.angle_increment));
    if !(increment.is_finite() && increment != 0.0 && angle_min.is_finite()) {
        return;
    }
    // A full turn wraps round; a partial one drops what falls outside its span.
    let full = ((n as f64 * increment).abs() - std::f64::consts::TAU).abs() < increment.abs();
    let bin = |angle: f64| -> Option<usize> {
        let j = ((angle - angle_min) / increment).round() as i64;
        if full {
            Some(j.rem_euclid(n as i64) as usize)
        } else {
            usize::try_from(j).ok().filter(|&j| j < n)
        }
    };
    let mut binned: Vec<Option<f32>> = vec![None; n];
    for (k, &r) in scan.ranges.iter().enumerate() {
        let angle = angle_min + k as f64 * increment;
        let (value, bearing) = if r.is_finite() {
            // point_in_base = base_from_scan * point_in_scan
            let r = f64::from(r);
            let [x, y] = base_from_scan.apply([r * angle.cos(), r * angle.sin()]);
            (x.hypot(y) as f32, y.atan2(x))
        } else {
            (r, angle + base_from_scan.yaw)
        };
        if let Some(j) = bin(bearing) {
            binned[j] = Some(binned[j].map_or(value, |old| nearer(old, value)));
        }
    }
    let landed: Vec<usize> = (0..n).filter(|&j| binned[j].is_some()).collect();
    if landed.is_empty() {
        return;
    }
    let mut ranges = Vec::with_capacity(n);
    for j in 0..n {
        let value = match binned[j] {
            Some(v) => v,
            None => {
                // The nearest bins with a point on each side (round the turn when full).
                let after = landed.iter().copied().find(|&l| l > j);
                let before = landed.iter().copied().rev().find(|&l| l < j);
                let (before, after) = if full {
                    (
                        before.or(landed.last().copied()),
                        after.or(landed.first().copied()),
                    )
                } else {
                    (before, after)
                };
                let pick = |l: Option<usize>| l.and_then(|l| binned[l]);
                match (pick(before), pick(after)) {
                    (Some(a), Some(b)) => nearer(a, b),
                    (Some(a), None) | (None, Some(a)) => a,
                    (None, None) => f32::INFINITY,
                }
            }
        };
        ranges.push(value);
    }
    scan.ranges = ranges;
    scan.intensities.clear();
    scan.header.frame_id = base_frame.to_owned();
}

/// Of two readings of one bin, the one that matters for safety: `-inf` (too close to
/// measure) over any return, the shorter return over a longer one, a return over none.
fn nearer(a: f32, b: f32) -> f32 {
    match (a.is_finite(), b.is_finite()) {
        _ if a == f32::NEG_INFINITY || b == f32::NEG_INFINITY => f32::NEG_INFINITY,
        (true, true) => a.min(b),
        (true, false) => a,
        (false, true) => b,
        (false, false) => a,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f32::consts::{PI, TAU};

    /// A 360-beam scan of a square room `half` metres each side of a lidar at (`x`, `y`) in
    /// the room's frame (the base at the origin), the lidar facing +x.
    fn room_scan(half: f32, x: f32, y: f32) -> LaserScan {
        let n = 360;
        let increment = TAU / n as f32;
        let ranges = (0..n)
            .map(|k| {
                let a = -PI + k as f32 * increment;
                let (s, c) = a.sin_cos();
                // The ray from (x, y) to the first wall of the square.
                let to = |d: f32, p: f32| match d {
                    d if d > 1e-6 => (half - p) / d,
                    d if d < -1e-6 => (-half - p) / d,
                    _ => f32::INFINITY,
                };
                to(c, x).min(to(s, y))
            })
            .collect();
        LaserScan {
            angle_min: -PI,
            angle_increment: increment,
            range_min: 0.12,
            range_max: 3.5,
            ranges,
            ..LaserScan::default()
        }
    }

    #[test]
    fn a_lidar_behind_the_centre_sees_the_room_as_the_centre_does() {
        let centre = room_scan(0.5, 0.0, 0.0);
        let mut behind = room_scan(0.5, -0.032, 0.0);
        // From the lidar the wall behind is 3.2 cm nearer than it is from the centre.
        let back = behind.ranges[0];
        assert!((back - 0.468).abs() < 1e-5, "{back}");
        let mount = Frame {
            x: -0.032,
            y: 0.0,
            yaw: 0.0,
        };
        to_base_frame(&mut behind, &mount, "base_footprint");
        assert_eq!(behind.header.frame_id, "base_footprint");
        assert_eq!(behind.ranges.len(), centre.ranges.len());
        for (k, (a, b)) in behind.ranges.iter().zip(&centre.ranges).enumerate() {
            // Within a bin's width of the wall's slope: at most a few millimetres here.
            assert!((a - b).abs() < 0.01, "beam {k}: {a} against {b}");
        }
        let min = |s: &LaserScan| s.ranges.iter().copied().fold(f32::INFINITY, f32::min);
        assert!((min(&behind) - min(&centre)).abs() < 1e-3);
    }

    #[test]
    fn a_turned_lidar_is_turned_back() {
        let mut scan = room_scan(0.5, 0.0, 0.0);
        // A single near point straight ahead of a lidar turned 90° left: the robot's left.
        for r in &mut scan.ranges {
            *r = f32::INFINITY;
        }
        scan.ranges[180] = 0.3; // angle 0 in the lidar's frame
        let mount = Frame {
            x: 0.0,
            y: 0.0,
            yaw: std::f64::consts::FRAC_PI_2,
        };
        to_base_frame(&mut scan, &mount, "base_link");
        let nearest = (0..360)
            .min_by(|&a, &b| scan.ranges[a].total_cmp(&scan.ranges[b]))
            .unwrap();
        assert_eq!(nearest, 270, "+90° is beam 270 of a scan from −π");
        assert!((scan.ranges[270] - 0.3).abs() < 1e-6);
        // Nothing else came near: the empty bins took the no-return of their neighbours.
        assert!(scan.ranges.iter().filter(|r| r.is_finite()).count() <= 3);
    }

    #[test]
    fn too_close_beams_win_their_bin_and_a_centred_scan_is_untouched() {
        let mut scan = room_scan(0.5, -0.032, 0.0);
        scan.ranges[10] = f32::NEG_INFINITY;
        scan.ranges[11] = f32::NAN;
        let before = scan.clone();
        to_base_frame(&mut scan, &Frame::IDENTITY, "base_footprint");
        assert_eq!(scan.header.frame_id, before.header.frame_id);
        assert_eq!(format!("{:?}", scan.ranges), format!("{:?}", before.ranges));
        let mount = Frame {
            x: -0.032,
            y: 0.0,
            yaw: 0.0,
        };
        to_base_frame(&mut scan, &mount, "base_footprint");
        assert!(scan.ranges.contains(&f32::NEG_INFINITY));
        assert_eq!(nearer(f32::NAN, 0.4), 0.4, "a return over none");
        assert_eq!(nearer(0.2, 0.4), 0.2);
        assert_eq!(nearer(0.2, f32::NEG_INFINITY), f32::NEG_INFINITY);
    }
}
