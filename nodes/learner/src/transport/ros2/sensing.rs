//! What comes in: the scan and odometry of one step, the scan placed where TF says the
//! lidar sits, and the pose in the global frame.

use std::time::{Duration, Instant};

use pernav_msgs::{nav_msgs::Odometry, sensor_msgs::LaserScan};

use super::{Ros2, StepMode, stepping::within};
use crate::transport::Sensed;

impl Ros2 {
    /// Before the first episode: up to `tf_wait` for TF to say where the scan's frame sits
    /// (transient-local `/tf_static` can land just after the first scan; taking that scan
    /// as centred would make the first episode another one than in-process).
    pub(super) fn wait_for_mount(&mut self, s: &Sensed) {
        let deadline = Instant::now() + Duration::from_secs_f64(self.config.tf_wait.max(0.0));
        let (base, scan) = (&s.odom.child_frame_id, &s.scan.header.frame_id);
        while self.io.route.base_from_scan(base, scan).is_none() && Instant::now() < deadline {
            std::thread::sleep(Duration::from_millis(10));
        }
    }

    /// The scan with every beam placed in the base frame, where TF says the lidar sits
    /// (as the odometry's `child_frame_id` → the scan's `frame_id`); as it came when TF
    /// does not say.
    pub(super) fn placed(&mut self, mut s: Sensed) -> Sensed {
        let (base, lidar) = (
            s.odom.child_frame_id.clone(),
            s.scan.header.frame_id.clone(),
        );
        self.config.scan_filter.apply(&mut s.scan);
        let mount = self.io.route.place_scan(&mut s.scan, &base);
        if self.mount_seen != Some(mount.is_some()) {
            match &mount {
                Some(m) => tracing::info!(
                    x = m.x,
                    y = m.y,
                    yaw = m.yaw,
                    "TF places {lidar} in {base}: beams measured from the base's centre"
                ),
                None => tracing::info!(
                    "no transform {base} → {lidar} on TF: the scan is taken as centred on the robot"
                ),
            }
            self.mount_seen = Some(mount.is_some());
        }
        self.localised(s)
    }

    /// The odometry's pose in `global_frame`, where TF places the odometry's frame (as it is
    /// when TF does not say, warned once). Twists stay in the base frame.
    pub(super) fn localised(&mut self, mut s: Sensed) -> Sensed {
        let global = self.config.global_frame.trim_start_matches('/');
        let odom = s.odom.header.frame_id.trim_start_matches('/');
        if global.is_empty() || global == odom {
            return s;
        }
        let Some(global_from_odom) = self.io.route.lookup(global, odom) else {
            if !self.warned_no_global {
                tracing::warn!(
                    "ros2.global_frame {global:?}: no transform {global} → {odom} on TF yet; \
                     taking the pose in {odom}"
                );
                self.warned_no_global = true;
            }
            return s;
        };
        let pose = &mut s.odom.pose.pose;
        let [x, y] = global_from_odom.apply([pose.position.x, pose.position.y]);
        let yaw = sim_stub::kinematics::wrap_angle(pose.orientation.yaw() + global_from_odom.yaw);
        pose.position.x = x;
        pose.position.y = y;
        pose.orientation = pernav_msgs::geometry_msgs::Quaternion::from_yaw(yaw);
        s.odom.header.frame_id = global.to_owned();
        s
    }

    /// The newest scan and odometry of one stamp, the odometry satisfying `fresh`, within
    /// `timeout`. Waits on the scan stream (event-driven; the simulator publishes odometry
    /// first, so it is there when its scan arrives).
    pub(super) fn sense(
        &self,
        timeout: Duration,
        fresh: impl Fn(&Odometry) -> bool,
    ) -> Option<Sensed> {
        let deadline = Instant::now() + timeout;
        let mut odom: Option<Odometry> = None;
        let mut scan: Option<LaserScan> = None;
        loop {
            while let Ok(Some((o, _))) = self.io.odoms.take() {
                if let Some(o) = self.guard.borrow_mut().odom(o)
                    && fresh(&o)
                {
                    odom = Some(o);
                }
            }
            while let Ok(Some((s, _))) = self.io.scans.take() {
                if let Some(s) = self.guard.borrow_mut().scan(s) {
                    scan = Some(s);
                }
            }
            if let (Some(o), Some(s)) = (&odom, &scan)
                && (s.header.stamp == o.header.stamp
                    || (self.config.mode == StepMode::Realtime
                        && within(s.header.stamp, o.header.stamp, self.config.max_skew)))
            {
                return Some(Sensed {
                    scan: s.clone(),
                    odom: o.clone(),
                });
            }
            let left = deadline.checked_duration_since(Instant::now())?;
            if let Some((s, o)) = self.wait_for_data(left) {
                if let Some(s) = s.and_then(|s| self.guard.borrow_mut().scan(s)) {
                    scan = Some(s);
                }
                if let Some(o) = o
                    .and_then(|o| self.guard.borrow_mut().odom(o))
                    .filter(|o| fresh(o))
                {
                    odom = Some(o);
                }
            }
        }
    }

    /// Blocks until a scan or an odometry sample arrives (at most `left`, and 20 ms).
    pub(super) fn wait_for_data(
        &self,
        left: Duration,
    ) -> Option<(Option<LaserScan>, Option<Odometry>)> {
        self.shared
            .runtime
            .block_on(async {
                tokio::time::timeout(left.min(Duration::from_millis(20)), async {
                    tokio::select! {
                        s = self.io.scans.async_take() => s.ok().map(|(s, _)| (Some(s), None)),
                        o = self.io.odoms.async_take() => o.ok().map(|(o, _)| (None, Some(o))),
                    }
                })
                .await
            })
            .ok()
            .flatten()
    }
}
