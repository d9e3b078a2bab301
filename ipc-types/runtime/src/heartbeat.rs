//! The heartbeat of a process: its [`Health`] with the [`Counters`], published on
//! `health/<process>` every [`HEARTBEAT_PERIOD`](ipc_types::HEARTBEAT_PERIOD).

use std::sync::Arc;

use ipc_types::{health_service_name, write_text, Health, ProcessState, PROCESS_NAME_LEN};

use crate::counters::Counters;
use crate::error::TransportError;
use crate::node::Transport;
use crate::publisher::Publisher;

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

/// The heartbeat of a process, published on `health/<process>` every
/// [`HEARTBEAT_PERIOD`](ipc_types::HEARTBEAT_PERIOD).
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
