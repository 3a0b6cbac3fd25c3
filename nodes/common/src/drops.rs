//! Counting what a node refuses from the outside (hostile or broken topic data, bad
//! requests) and saying so at a bounded rate: a flood of bad samples must not become a
//! flood of log lines, and none may pass silently.

use std::{
    collections::BTreeMap,
    time::{Duration, Instant},
};

/// Counts of dropped inputs by reason; logs a summary at most once per `every`.
#[derive(Debug)]
pub struct Drops {
    /// Where the inputs came from, for the log line (`learner`, `sim_stub`).
    what: &'static str,
    every: Duration,
    total: BTreeMap<&'static str, u64>,
    /// Counts since the last log line.
    recent: BTreeMap<&'static str, u64>,
    last_log: Option<Instant>,
}

impl Drops {
    pub fn new(what: &'static str) -> Self {
        Self::every(what, Duration::from_secs(5))
    }

    pub fn every(what: &'static str, every: Duration) -> Self {
        Self {
            what,
            every,
            total: BTreeMap::new(),
            recent: BTreeMap::new(),
            last_log: None,
        }
    }

    /// Counts one dropped input; logs the counts since the last line when `every` has
    /// passed (the first drop is logged at once).
    pub fn note(&mut self, reason: &'static str) {
        *self.total.entry(reason).or_default() += 1;
        *self.recent.entry(reason).or_default() += 1;
        if self.last_log.is_none_or(|t| t.elapsed() >= self.every) {
            self.flush();
        }
    }

    /// Logs what was dropped since the last line, if anything.
    pub fn flush(&mut self) {
        if self.recent.is_empty() {
            return;
        }
        let counts: Vec<String> = self
            .recent
            .iter()
            .map(|(r, n)| format!("{r} ×{n}"))
            .collect();
        tracing::warn!(
            "{}: dropped {} (since the start: {})",
            self.what,
            counts.join(", "),
            self.total.values().sum::<u64>()
        );
        self.recent.clear();
        self.last_log = Some(Instant::now());
    }

    pub fn count(&self, reason: &str) -> u64 {
        self.total.get(reason).copied().unwrap_or(0)
    }

    pub fn total(&self) -> u64 {
        self.total.values().sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_every_drop_and_logs_at_most_once_per_period() {
        let mut d = Drops::every("test", Duration::from_secs(3600));
        for _ in 0..1000 {
            d.note("scan: no beams");
        }
        d.note("odom: non-finite");
        assert_eq!(
            (d.count("scan: no beams"), d.count("odom: non-finite")),
            (1000, 1)
        );
        assert_eq!(d.total(), 1001);
        // The first drop was logged; the rest wait for the period (or a flush).
        assert_eq!(d.recent.values().sum::<u64>(), 1000);
        d.flush();
        assert!(d.recent.is_empty() && d.total() == 1001);
    }
}
