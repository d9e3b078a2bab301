//! The timing of a node's units of work (a frame rendered, a control step, a contour
//! tracked): each one's duration goes to the heartbeat's `last_cycle_ns`, and one that took
//! longer than its budget (the loop's period) is counted in `cycle_overruns`.

use core::time::Duration;
use std::sync::Arc;
use std::time::Instant;

use crate::counters::Counters;
use crate::node::Transport;

impl Transport {
    /// A timer of this process's work cycles against `budget` (its period; `None`: durations
    /// only, no overrun counting, for work that has no period, e.g. one step per input).
    pub fn cycle_timer(&self, budget: Option<Duration>) -> CycleTimer {
        CycleTimer::new(self.counters().clone(), budget)
    }
}

/// Times units of work against a budget and records them in the heartbeat's counters.
#[derive(Debug, Clone)]
pub struct CycleTimer {
    counters: Arc<Counters>,
    budget: Option<Duration>,
}

impl CycleTimer {
    /// A timer that records into `counters` (see [`Transport::cycle_timer`]).
    pub fn new(counters: Arc<Counters>, budget: Option<Duration>) -> Self {
        Self { counters, budget }
    }

    /// Starts timing one unit of work; [`Cycle::finish`] records it. A cycle dropped
    /// unfinished records nothing (work that turned out to be no cycle, or an error).
    pub fn start(&self) -> Cycle<'_> {
        Cycle {
            timer: self,
            started: Instant::now(),
        }
    }

    /// Records one unit of work that took `took` (measured elsewhere, e.g. a solver's own
    /// time); true when it overran the budget.
    pub fn record(&self, took: Duration) -> bool {
        self.counters
            .set_last_cycle_ns(u64::try_from(took.as_nanos()).unwrap_or(u64::MAX));
        let overran = self.budget.is_some_and(|budget| took > budget);
        if overran {
            self.counters.cycle_overrun();
        }
        overran
    }

    /// The budget a cycle is held to.
    pub fn budget(&self) -> Option<Duration> {
        self.budget
    }
}

/// One unit of work being timed.
#[must_use = "a cycle records nothing unless it is finished"]
#[derive(Debug)]
pub struct Cycle<'t> {
    timer: &'t CycleTimer,
    started: Instant,
}

impl Cycle<'_> {
    /// Ends the cycle, records it (its duration, and an overrun when it took longer than the
    /// budget) and returns how long it took.
    pub fn finish(self) -> Duration {
        let took = self.started.elapsed();
        self.timer.record(took);
        took
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cycles_record_their_duration_and_count_overruns_against_the_budget() {
        let counters = Arc::new(Counters::default());
        let strict = CycleTimer::new(counters.clone(), Some(Duration::from_micros(50)));
        assert!(
            !strict.record(Duration::from_micros(50)),
            "at the budget is in time"
        );
        assert_eq!(counters.snapshot().last_cycle_ns, 50_000);
        assert!(strict.record(Duration::from_micros(51)));
        assert_eq!(counters.snapshot().cycle_overruns, 1);

        let unbudgeted = CycleTimer::new(counters.clone(), None);
        assert!(!unbudgeted.record(Duration::from_secs(3600)));
        assert_eq!(counters.snapshot().last_cycle_ns, 3_600_000_000_000);
        assert_eq!(counters.snapshot().cycle_overruns, 1);

        // A timed cycle records what it measured; an unfinished one records nothing.
        let none = CycleTimer::new(counters.clone(), Some(Duration::ZERO));
        let took = none.start().finish();
        assert_eq!(counters.snapshot().last_cycle_ns, took.as_nanos() as u64);
        let overruns = counters.snapshot().cycle_overruns;
        assert_eq!(overruns, 1 + u64::from(took > Duration::ZERO));
        drop(none.start());
        assert_eq!(counters.snapshot().last_cycle_ns, took.as_nanos() as u64);
        assert_eq!(counters.snapshot().cycle_overruns, overruns);
    }
}
