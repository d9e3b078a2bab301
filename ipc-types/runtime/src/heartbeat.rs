//! The heartbeat of a process: its [`Health`] with the [`Counters`], published on
//! `health/<process>` every [`HEARTBEAT_PERIOD`]; and the way a node loop keeps it
//! ([`PacedHeartbeat`]: readiness, one report per beat, the last beat).

use std::sync::Arc;

use ipc_types::{
    health_service_name, write_text, Health, ProcessState, HEARTBEAT_PERIOD, PROCESS_NAME_LEN,
};

use crate::counters::Counters;
use crate::error::TransportError;
use crate::node::Transport;
use crate::publisher::Publisher;
use crate::waiter::{Attachment, Waiter, Woken};

impl Transport {
    /// This process's heartbeat publisher on `health/<process>`.
    pub fn heartbeat(&self) -> Result<Heartbeat, TransportError> {
        let publisher = self.publisher_on::<Health>(&health_service_name(self.process()))?;
        let mut process = [0u8; PROCESS_NAME_LEN];
        write_text(&mut process, self.process());
        Ok(Heartbeat {
            publisher,
            counters: self.counters().clone(),
            process,
            state: ProcessState::Starting,
            status_text: String::new(),
        })
    }
}

/// The heartbeat of a process, published on `health/<process>` every [`HEARTBEAT_PERIOD`]
/// (a node loop puts it on its interval with [`Heartbeat::start`]).
pub struct Heartbeat {
    publisher: Publisher<Health>,
    counters: Arc<Counters>,
    process: [u8; PROCESS_NAME_LEN],
    state: ProcessState,
    status_text: String,
}

impl Heartbeat {
    /// Sets the state and status text reported from the next beat on; logs a change.
    /// A change of state is logged at info, a new status text alone at debug (processes put
    /// counters in it).
    pub fn set_state(&mut self, state: ProcessState, status_text: &str) {
        if state != self.state {
            log::info!("state {} -> {state}: {status_text}", self.state);
        } else if status_text != self.status_text {
            log::debug!("{state}: {status_text}");
        }
        self.state = state;
        if status_text != self.status_text {
            self.status_text.clear();
            self.status_text.push_str(status_text);
        }
    }

    /// The state reported.
    pub fn state(&self) -> ProcessState {
        self.state
    }

    /// Sets the state and the status line, then beats: a node loop's heartbeat tick.
    pub fn report(
        &mut self,
        (state, status_text): (ProcessState, String),
    ) -> Result<(), TransportError> {
        self.set_state(state, &status_text);
        self.beat()
    }

    /// The last beat of a process that stops cleanly, saying `why`; a failure to send it is
    /// ignored, the process is leaving.
    pub fn last_beat(&mut self, why: &str) {
        self.set_state(ProcessState::Stopping, why);
        let _ = self.beat();
    }

    /// Publishes one heartbeat with the current counters.
    pub fn beat(&mut self) -> Result<(), TransportError> {
        let counters = self.counters.snapshot();
        let (process, state) = (self.process, self.state);
        let status_text = &self.status_text;
        self.publisher.publish(None, |health| {
            health.pid = std::process::id();
            health.state = state.to_wire();
            health.msgs_in = counters.msgs_in;
            health.msgs_out = counters.msgs_out;
            health.invalid_in = counters.invalid_in;
            health.missed_in = counters.missed_in;
            health.cycle_overruns = counters.cycle_overruns;
            health.last_latency_ns = counters.last_latency_ns;
            health.last_cycle_ns = counters.last_cycle_ns;
            health.process = process;
            write_text(&mut health.status_text, status_text);
        })?;
        Ok(())
    }
}

impl Heartbeat {
    /// Puts the heartbeat on its interval in `waiter` (every [`HEARTBEAT_PERIOD`]) and reports
    /// `health` at once: the first heartbeat is the process's readiness.
    pub fn start(
        mut self,
        waiter: &Waiter,
        health: (ProcessState, String),
    ) -> Result<PacedHeartbeat<'_>, TransportError> {
        let interval = waiter.every(HEARTBEAT_PERIOD)?;
        self.report(health)?;
        Ok(PacedHeartbeat {
            heartbeat: self,
            interval,
        })
    }
}

/// A node loop's heartbeat: a [`Heartbeat`] on its interval in the loop's [`Waiter`]
/// ([`Heartbeat::start`]), reported with [`PacedHeartbeat::report_if_due`] on every wake-up.
pub struct PacedHeartbeat<'w> {
    heartbeat: Heartbeat,
    interval: Attachment<'w, 'static>,
}

impl PacedHeartbeat<'_> {
    /// True when the heartbeat's interval fired in `woken`.
    pub fn due(&self, woken: &Woken) -> bool {
        woken.fired(&self.interval)
    }

    /// On the beat (the interval fired in `woken`), reports `health()`, the node's state and
    /// status line; true when it did.
    pub fn report_if_due(
        &mut self,
        woken: &Woken,
        health: impl FnOnce() -> (ProcessState, String),
    ) -> Result<bool, TransportError> {
        if !self.due(woken) {
            return Ok(false);
        }
        self.heartbeat.report(health())?;
        Ok(true)
    }

    /// Reports `health` now, off the beat (news that should not wait for the next one).
    pub fn report(&mut self, health: (ProcessState, String)) -> Result<(), TransportError> {
        self.heartbeat.report(health)
    }

    /// The last beat of a process that stops cleanly, saying `why`; a failure to send it is
    /// ignored, the process is leaving.
    pub fn last_beat(&mut self, why: &str) {
        self.heartbeat.last_beat(why);
    }
}
