//! Input checking, shared by every subscriber: validation, sequence gaps per publisher, the
//! counters, and warnings at most once per burst.

use core::cell::{Cell, RefCell};
use core::time::Duration;
use std::sync::Arc;
use std::time::Instant;

use iceoryx2::identifiers::UniquePublisherId;
use ipc_types::{InvalidMessage, MsgHeader};

use crate::counters::Counters;

/// Warns about dropped input at most once per second, saying how many were dropped meanwhile.
#[derive(Debug)]
struct BurstWarn {
    last: Cell<Option<Instant>>,
    suppressed: Cell<u64>,
}

impl BurstWarn {
    const PERIOD: Duration = Duration::from_secs(1);

    fn new() -> Self {
        Self {
            last: Cell::new(None),
            suppressed: Cell::new(0),
        }
    }

    fn warn(&self, service: &str, what: core::fmt::Arguments<'_>) {
        let now = Instant::now();
        match self.last.get() {
            Some(last) if now.duration_since(last) < Self::PERIOD => {
                self.suppressed.set(self.suppressed.get() + 1);
            }
            _ => {
                let more = self.suppressed.replace(0);
                if more > 0 {
                    log::warn!("{service}: {what} ({more} more since the last warning)");
                } else {
                    log::warn!("{service}: {what}");
                }
                self.last.set(Some(now));
            }
        }
    }
}

/// Per-subscriber input bookkeeping: validation, sequence gaps per publisher, counters.
#[derive(Debug)]
pub(crate) struct InputChecker {
    service: String,
    counters: Arc<Counters>,
    /// Last seq seen per publisher (a restarted producer is a new publisher).
    last_seq: RefCell<Vec<(UniquePublisherId, u64)>>,
    invalid: Cell<u64>,
    missed: Cell<u64>,
    /// Gaps are expected (a consumer that samples a latest-wins stream): counted here, not as
    /// missed input in the heartbeat.
    sampling: bool,
    warn: BurstWarn,
}

impl InputChecker {
    const TRACKED_PUBLISHERS: usize = 8;

    pub(crate) fn new(service: &str, counters: Arc<Counters>) -> Self {
        Self {
            service: service.to_string(),
            counters,
            last_seq: RefCell::new(Vec::with_capacity(Self::TRACKED_PUBLISHERS)),
            invalid: Cell::new(0),
            missed: Cell::new(0),
            sampling: false,
            warn: BurstWarn::new(),
        }
    }

    /// Accepts or drops one message; true when accepted. Sequence bookkeeping comes first, so
    /// that a dropped invalid message is not also counted as missed.
    pub(crate) fn check(
        &self,
        origin: UniquePublisherId,
        header: &MsgHeader,
        valid: Result<(), InvalidMessage>,
    ) -> bool {
        let in_order = {
            let mut last_seq = self.last_seq.borrow_mut();
            match last_seq.iter_mut().find(|(id, _)| *id == origin) {
                Some((_, last)) if header.seq <= *last => false,
                Some((_, last)) => {
                    let gap = header.seq - *last - 1;
                    if gap > 0 {
                        self.missed.set(self.missed.get() + gap);
                        if !self.sampling {
                            self.counters.missed_in(gap);
                        }
                    }
                    *last = header.seq;
                    true
                }
                None => {
                    if last_seq.len() == Self::TRACKED_PUBLISHERS {
                        last_seq.remove(0);
                    }
                    last_seq.push((origin, header.seq));
                    true
                }
            }
        };
        let rejection = match (valid, in_order) {
            (Err(err), _) => Some(format!("dropped an invalid message: {err}")),
            (Ok(()), false) => Some(format!(
                "dropped an out-of-order message (seq {})",
                header.seq
            )),
            (Ok(()), true) => None,
        };
        if let Some(why) = rejection {
            self.invalid.set(self.invalid.get() + 1);
            self.counters.invalid_in();
            self.warn.warn(&self.service, format_args!("{why}"));
            return false;
        }
        self.counters
            .message_in(header.stamp_ns.saturating_sub(header.origin_stamp_ns));
        true
    }

    /// A receive that failed in iceoryx2: warned about, once per burst.
    pub(crate) fn receive_failed(&self, err: impl core::fmt::Debug) {
        self.warn
            .warn(&self.service, format_args!("receive failed: {err:?}"));
    }

    /// Messages dropped as invalid.
    pub(crate) fn invalid_count(&self) -> u64 {
        self.invalid.get()
    }

    /// Counts sequence gaps only here, not as missed input (see `sampling`).
    pub(crate) fn sampling(&mut self) {
        self.sampling = true;
    }

    /// Messages missed (sequence gaps).
    pub(crate) fn missed_count(&self) -> u64 {
        self.missed.get()
    }
}
