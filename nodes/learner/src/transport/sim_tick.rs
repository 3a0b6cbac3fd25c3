//! A fixed control rate in `/clock` time (`use_sim_time`), for the realtime transport and
//! `drive`: a simulator at any real-time factor gets one decision per control period of its
//! own time.

use std::time::Duration;

/// When, in sim time, the current command's period ends.
#[derive(Debug, Clone, Copy)]
pub struct SimTicker {
    period: i64,
    next: i64,
}

impl SimTicker {
    /// Due at once: the first command starts its period when it is sent.
    pub fn new(period: Duration) -> Self {
        Self {
            period: i64::try_from(period.as_nanos()).unwrap_or(i64::MAX).max(1),
            next: i64::MIN,
        }
    }

    /// Due at once again (a new episode).
    pub fn restart(&mut self) {
        self.next = i64::MIN;
    }

    /// Whether the period ended by `now`, or the clock went back (a simulator's reset),
    /// which ends it too.
    pub fn due(&self, now: i64) -> bool {
        now >= self.next || self.next > now.saturating_add(2 * self.period)
    }

    /// A command sent at `now` holds one period on from the last tick, so the rate does not
    /// drift; a late sender, or a clock that went back, starts afresh from `now`.
    pub fn advance(&mut self, now: i64) {
        self.next = self.next.saturating_add(self.period);
        if self.next <= now || self.next > now.saturating_add(2 * self.period) {
            self.next = now.saturating_add(self.period);
        }
    }

    /// The end of the current period, nanoseconds of sim time.
    pub fn next(&self) -> i64 {
        self.next
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const P: i64 = 250_000_000;

    fn ticker() -> SimTicker {
        SimTicker::new(Duration::from_millis(250))
    }

    #[test]
    fn ticks_once_a_period_without_drift() {
        let mut t = ticker();
        assert!(t.due(0));
        t.advance(0);
        assert_eq!(t.next(), P);
        assert!(!t.due(P - 1));
        // Sent a little late: the next period still ends on the grid.
        assert!(t.due(P + 10));
        t.advance(P + 10);
        assert_eq!(t.next(), 2 * P);
    }

    #[test]
    fn a_late_sender_or_a_clock_that_went_back_starts_afresh() {
        let mut t = ticker();
        t.advance(0);
        // Three periods late.
        t.advance(4 * P);
        assert_eq!(t.next(), 5 * P);
        // A reset: the clock is back at 0.1 s, more than two periods before the tick.
        assert!(!t.due(5 * P - 1));
        assert!(t.due(100_000_000));
        t.advance(100_000_000);
        assert_eq!(t.next(), 100_000_000 + P);
        t.restart();
        assert!(t.due(0));
    }
}
