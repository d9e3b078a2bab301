//! The stale-input watchdog: counts control periods without a fresh `plant/state`.

/// Health of the input stream.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum InputHealth {
    /// Fresh input within the limit.
    Fresh,
    /// No fresh input for `limit` periods or more, but for fewer than `limit + hold_periods`:
    /// hold the last command.
    Holding,
    /// No fresh input for `limit + hold_periods` periods or more: command the safe state.
    Stale,
}

/// Counts consecutive control periods without fresh input; `Holding` from the `limit`-th one,
/// `Stale` from the `(limit + hold_periods)`-th one, until fresh input returns.
#[derive(Debug, Clone, PartialEq)]
pub struct StaleInputWatchdog {
    limit: u32,
    hold_periods: u32,
    missed: u32,
    faults: u64,
}

impl StaleInputWatchdog {
    /// A watchdog that holds after `limit` periods without input (at least 1) and goes stale
    /// `hold_periods` periods later (0: at once).
    pub fn new(limit: u32, hold_periods: u32) -> Self {
        Self {
            limit: limit.max(1),
            hold_periods,
            missed: 0,
            faults: 0,
        }
    }

    /// One control period: `fresh` says whether a new valid input arrived in it.
    pub fn tick(&mut self, fresh: bool) -> InputHealth {
        if fresh {
            self.missed = 0;
            return InputHealth::Fresh;
        }
        self.missed = self.missed.saturating_add(1);
        if self.missed == self.limit {
            self.faults += 1;
        }
        self.health()
    }

    /// The health now.
    pub fn health(&self) -> InputHealth {
        if self.missed < self.limit {
            InputHealth::Fresh
        } else if self.missed - self.limit < self.hold_periods {
            InputHealth::Holding
        } else {
            InputHealth::Stale
        }
    }

    /// Periods without input so far.
    pub fn missed_periods(&self) -> u32 {
        self.missed
    }

    /// Times the input went stale (held or safe).
    pub fn faults(&self) -> u64 {
        self.faults
    }
}
