//! Stepping: lockstep (one command, one simulator step, re-sent on a timeout) and realtime
//! (a fixed control rate in wall or `/clock` time, with only fresh data used).

use std::time::{Duration, Instant};

use pernav_msgs::{builtin_interfaces::Time, geometry_msgs::Twist};

use super::Ros2;
use crate::transport::{Sensed, TransportError};

impl Ros2 {
    /// The command `send` left for `receive`.
    pub(super) fn take_pending(&mut self) -> Result<(Twist, Instant), TransportError> {
        self.pending
            .take()
            .ok_or_else(|| TransportError::Silent("receive without a command sent".into()))
    }

    pub(super) fn receive_lockstep(&mut self) -> Result<Sensed, TransportError> {
        let (command, sent) = self.take_pending()?;
        let timeout = Duration::from_secs_f64(self.config.step_timeout);
        let last = self.last_stamp;
        let period = (self.control_period * 1e9) as i64;
        for attempt in 0.. {
            if attempt > 0
                && let Err(e) = self.io.cmd.publish(command)
            {
                tracing::warn!("publishing cmd_vel: {e:?}");
            }
            // Fresh: stamped after the last observation. More than one period later means the
            // simulator stepped twice (a re-send after a lost observation) — still fresh.
            // Stamped a second or more *before* it: sim time restarted (a new simulator).
            let restarted = |stamp: i64| stamp < last - 1_000_000_000;
            if let Some(s) = self.sense(timeout, |o| {
                nanos(o.header.stamp) > last || restarted(nanos(o.header.stamp))
            }) {
                let stamp = nanos(s.odom.header.stamp);
                if restarted(stamp) {
                    self.last_stamp = stamp;
                    return Err(TransportError::Restarted);
                }
                if last != i64::MIN
                    && stamp - last < period / 2
                    && attempt == 0
                    && !self.warned_short_step
                {
                    // Rewards per step and the policy's dynamics assume our period.
                    self.warned_short_step = true;
                    tracing::warn!(
                        "the simulator advanced {:.3} s of sim time for one command, but this \
                         learner's control_period is {:.3} s: give the simulator the same \
                         period (sim_stub: -p control_period:={})",
                        (stamp - last) as f64 * 1e-9,
                        self.control_period,
                        self.control_period
                    );
                }
                if stamp > last + period + period / 2 && attempt == 0 {
                    tracing::warn!(
                        "observation is {} ms after the last; the simulator stepped more than once",
                        (stamp - last) / 1_000_000
                    );
                }
                self.last_stamp = stamp;
                self.record_latency(sent);
                return Ok(s);
            }
            if attempt % 5 == 0 {
                tracing::warn!(
                    attempt,
                    service = %self.io.reset_service,
                    "no observation within {:.1} s of a command; re-sending",
                    timeout.as_secs_f64()
                );
            }
        }
        unreachable!("the loop above only exits by returning")
    }

    pub(super) fn record_latency(&mut self, sent: Instant) {
        let micros = sent.elapsed().as_micros().try_into().unwrap_or(u64::MAX);
        self.latencies.saturating_record(micros);
    }

    /// Keeps the newest scan and odometry the readers hold.
    pub(super) fn drain_newest(&mut self) {
        let guard = self.guard.get_mut();
        let (last_scan, last_odom) = (self.last_scan_stamp, self.last_stamp);
        // The newest arrival, unless it is older than a fresh sample already held (another
        // publisher's stale data must not push out the simulator's fresh one); a stamp more
        // than JUMP ahead of the last step's is dropped as a jump.
        let keep =
            |held: Option<i64>, new: i64, last: i64| held.is_none_or(|h| new >= h || h <= last);
        let jumped = |new: i64, last: i64| last != i64::MIN && new > last.saturating_add(JUMP);
        while let Ok(Some((s, _))) = self.io.scans.take() {
            let Some(s) = guard.scan(s) else { continue };
            let t = nanos(s.header.stamp);
            if jumped(t, last_scan) {
                guard.drops.note("scan: stamp jumped ahead");
            } else if keep(
                self.newest_scan.as_ref().map(|h| nanos(h.header.stamp)),
                t,
                last_scan,
            ) {
                self.newest_scan = Some(s);
            }
        }
        while let Ok(Some((o, _))) = self.io.odoms.take() {
            let Some(o) = guard.odom(o) else { continue };
            let t = nanos(o.header.stamp);
            if jumped(t, last_odom) {
                guard.drops.note("odom: stamp jumped ahead");
            } else if keep(
                self.newest_odom.as_ref().map(|h| nanos(h.header.stamp)),
                t,
                last_odom,
            ) {
                self.newest_odom = Some(o);
            }
        }
    }

    /// `use_sim_time`: takes every `/clock` sample that arrived; the newest is sim time now
    /// (it may go back: a reset of the simulation).
    pub(super) fn poll_clock(&mut self) -> Option<i64> {
        if let Some(clock) = &self.io.clock {
            while let Ok(Some((c, _))) = clock.take() {
                self.sim_now = Some(nanos(c.clock));
            }
        }
        self.sim_now
    }

    /// `use_sim_time`: waits until `/clock` reaches the end of the command's period,
    /// warning while the clock stands still (a paused simulator: the robot does not move
    /// either, so nothing is lost by waiting).
    pub(super) fn wait_for_sim_tick(&mut self) {
        let warn_every = Duration::from_secs_f64(self.config.wait_warn_every);
        let mut warned = Instant::now();
        loop {
            if self.poll_clock().is_some_and(|now| self.sim_tick.due(now)) {
                return;
            }
            if warned.elapsed() > warn_every {
                tracing::warn!(
                    now = self.sim_now.map_or(f64::NAN, |t| t as f64 * 1e-9),
                    until = self.sim_tick.next() as f64 * 1e-9,
                    "use_sim_time: /clock has not reached the end of the control period; waiting"
                );
                warned = Instant::now();
            }
            let Some(clock) = &self.io.clock else { return };
            if let Ok(Ok((c, _))) = self.shared.runtime.block_on(async {
                tokio::time::timeout(Duration::from_millis(20), clock.async_take()).await
            }) {
                self.sim_now = Some(nanos(c.clock));
            }
        }
    }

    /// Realtime: the command holds from now until the next tick of the control rate, in
    /// wall time, or with `use_sim_time` in `/clock` time.
    pub(super) fn send_realtime(&mut self, command: &Twist) {
        let period = Duration::from_secs_f64(self.control_period);
        if let Err(e) = self.io.cmd.publish(*command) {
            tracing::warn!("publishing cmd_vel: {e:?}");
        }
        if self.config.use_sim_time {
            let now = self.poll_clock().unwrap_or(i64::MIN);
            self.sim_tick.advance(now);
        }
        let sent = Instant::now();
        // A fixed rate: this command holds until the tick; a late learner starts afresh.
        self.next_tick += period;
        if self.next_tick < sent {
            self.next_tick = sent + period;
        }
        self.pending = Some((*command, sent));
    }

    pub(super) fn receive_realtime(&mut self) -> Result<Sensed, TransportError> {
        let (_, sent) = self.take_pending()?;
        let period = Duration::from_secs_f64(self.control_period);
        let timeout = Duration::from_secs_f64(self.config.step_timeout);
        if self.config.use_sim_time {
            self.wait_for_sim_tick();
        } else {
            std::thread::sleep(self.next_tick.saturating_duration_since(Instant::now()));
        }
        let (last_odom, last_scan) = (self.last_stamp, self.last_scan_stamp);
        let skew = self.config.max_skew;
        let restarted = |stamp: i64, last: i64| last != i64::MIN && stamp < last - 1_000_000_000;
        let waiting = Instant::now();
        let mut stopped = false;
        let warn_every = Duration::from_secs_f64(self.config.wait_warn_every);
        let mut warned = Instant::now();
        loop {
            self.drain_newest();
            if let (Some(s), Some(o)) = (&self.newest_scan, &self.newest_odom) {
                let (ts, to) = (nanos(s.header.stamp), nanos(o.header.stamp));
                // Both clocks went back: a new simulator. (One topic alone going back is
                // another publisher's stale data, not a restart.)
                if restarted(ts, last_scan) && restarted(to, last_odom) {
                    self.last_stamp = i64::MIN;
                    self.last_scan_stamp = i64::MIN;
                    return Err(TransportError::Restarted);
                }
                if ts > last_scan && to > last_odom && within(s.header.stamp, o.header.stamp, skew)
                {
                    if stopped {
                        // The robot stood still for part of this step: not the command's effect.
                        self.last_stamp = to;
                        self.last_scan_stamp = ts;
                        return Err(TransportError::Interrupted(
                            "scan or odometry went stale mid-episode".into(),
                        ));
                    }
                    let sensed = Sensed {
                        scan: s.clone(),
                        odom: o.clone(),
                    };
                    self.last_stamp = to;
                    self.last_scan_stamp = ts;
                    self.record_latency(sent);
                    if !self.config.use_sim_time && sent.elapsed() > period * 3 / 2 {
                        tracing::warn!(
                            "step took {} ms for a {} ms control period; sensors are slower than the control rate",
                            sent.elapsed().as_millis(),
                            period.as_millis()
                        );
                        self.next_tick = Instant::now();
                    }
                    return Ok(sensed);
                }
            }
            if !stopped && waiting.elapsed() > timeout {
                // Blind: stop the robot rather than let the last command run on.
                let _ = self.io.cmd.publish(Twist::default());
                stopped = true;
                warned = Instant::now();
                let at = |t: Option<Time>| t.map_or(f64::NAN, |t| nanos(t) as f64 * 1e-9);
                tracing::warn!(
                    newest_scan = at(self.newest_scan.as_ref().map(|s| s.header.stamp)),
                    newest_odom = at(self.newest_odom.as_ref().map(|o| o.header.stamp)),
                    last_scan = last_scan as f64 * 1e-9,
                    last_odom = last_odom as f64 * 1e-9,
                    "no fresh scan and odometry (newer than the last step's, stamped within {skew} s of each other) for {:.1} s; robot stopped, waiting",
                    timeout.as_secs_f64()
                );
            } else if stopped && warned.elapsed() > warn_every {
                tracing::warn!("still no fresh scan and odometry; waiting");
                warned = Instant::now();
            }
            if let Some((s, o)) = self.wait_for_data(timeout) {
                if s.is_some() {
                    self.newest_scan = s;
                }
                if o.is_some() {
                    self.newest_odom = o;
                }
            }
        }
    }
}

/// Realtime: a stamp this far past the last step's is a jump, not the next sample, ns.
const JUMP: i64 = 10_000_000_000;

/// Whether two stamps are at most `seconds` apart.
pub(super) fn within(a: Time, b: Time, seconds: f64) -> bool {
    ((nanos(a) - nanos(b)).abs() as f64) <= seconds * 1e9
}

pub(super) fn nanos(t: Time) -> i64 {
    t.to_nanos()
}
