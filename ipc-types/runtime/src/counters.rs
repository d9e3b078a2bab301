//! The counters a process reports in its heartbeat: the ports count what they move, the loop
//! records its cycles, the [`Heartbeat`](crate::Heartbeat) reads them all.

use std::sync::atomic::{AtomicU64, Ordering};

/// The counters a process reports in its heartbeat. Ports update them; [`Heartbeat`] reads.
///
/// [`Heartbeat`]: crate::Heartbeat
#[derive(Debug, Default)]
pub struct Counters {
    msgs_in: AtomicU64,
    msgs_out: AtomicU64,
    invalid_in: AtomicU64,
    missed_in: AtomicU64,
    cycle_overruns: AtomicU64,
    last_latency_ns: AtomicU64,
    last_cycle_ns: AtomicU64,
}

/// A snapshot of [`Counters`].
#[derive(Debug, Default, Clone, Copy, PartialEq, Eq)]
pub struct CounterSnapshot {
    /// Messages received and accepted.
    pub msgs_in: u64,
    /// Messages published.
    pub msgs_out: u64,
    /// Messages dropped as invalid.
    pub invalid_in: u64,
    /// Messages missed (sequence gaps).
    pub missed_in: u64,
    /// Work cycles that overran their period.
    pub cycle_overruns: u64,
    /// Last end-to-end latency, ns.
    pub last_latency_ns: u64,
    /// Last work cycle duration, ns.
    pub last_cycle_ns: u64,
}

impl Counters {
    /// Records a cycle that overran its period.
    pub fn cycle_overrun(&self) {
        self.cycle_overruns.fetch_add(1, Ordering::Relaxed);
    }

    /// Records the duration of the last work cycle.
    pub fn set_last_cycle_ns(&self, ns: u64) {
        self.last_cycle_ns.store(ns, Ordering::Relaxed);
    }

    /// `count` messages were received but then dropped by the process itself (a queue of its
    /// own was full): reported as missed, like sequence gaps, so that no loss goes uncounted.
    pub fn dropped_in(&self, count: u64) {
        self.missed_in(count);
    }

    /// Reads every counter.
    pub fn snapshot(&self) -> CounterSnapshot {
        CounterSnapshot {
            msgs_in: self.msgs_in.load(Ordering::Relaxed),
            msgs_out: self.msgs_out.load(Ordering::Relaxed),
            invalid_in: self.invalid_in.load(Ordering::Relaxed),
            missed_in: self.missed_in.load(Ordering::Relaxed),
            cycle_overruns: self.cycle_overruns.load(Ordering::Relaxed),
            last_latency_ns: self.last_latency_ns.load(Ordering::Relaxed),
            last_cycle_ns: self.last_cycle_ns.load(Ordering::Relaxed),
        }
    }

    /// A message was published.
    pub(crate) fn message_out(&self) {
        self.msgs_out.fetch_add(1, Ordering::Relaxed);
    }

    /// A message was received and accepted; its end-to-end latency was `latency_ns`.
    pub(crate) fn message_in(&self, latency_ns: u64) {
        self.msgs_in.fetch_add(1, Ordering::Relaxed);
        self.last_latency_ns.store(latency_ns, Ordering::Relaxed);
    }

    /// A message was dropped as invalid.
    pub(crate) fn invalid_in(&self) {
        self.invalid_in.fetch_add(1, Ordering::Relaxed);
    }

    /// `count` messages were missed (a sequence gap).
    pub(crate) fn missed_in(&self, count: u64) {
        self.missed_in.fetch_add(count, Ordering::Relaxed);
    }
}
