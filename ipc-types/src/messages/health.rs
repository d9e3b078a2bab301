//! `health/<process>`: the heartbeat every process publishes, and its text fields.

use super::*;
use crate::ZeroCopySend;

wire_enum! {
    /// A process's own view of its health.
    pub enum ProcessState {
        /// Initialising.
        Starting = 1 => "starting",
        /// Working normally.
        Running = 2 => "running",
        /// Working, but inputs are stale or invalid.
        Degraded = 3 => "degraded",
        /// In a fault state (e.g. safe command, hardware lost).
        Fault = 4 => "fault",
        /// Shutting down.
        Stopping = 5 => "stopping",
    }
}

/// A heartbeat, published by every process at 10 Hz.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("ipc_types::messages::Health")]
pub struct Health {
    /// Common header.
    pub header: MsgHeader,
    /// Process id.
    pub pid: u32,
    /// A [`ProcessState`].
    pub state: u32,
    /// Messages received and accepted.
    pub msgs_in: u64,
    /// Messages published.
    pub msgs_out: u64,
    /// Messages received and dropped as invalid.
    pub invalid_in: u64,
    /// Messages missed (sequence gaps seen by subscribers).
    pub missed_in: u64,
    /// Cycles that overran their period.
    pub cycle_overruns: u64,
    /// Last end-to-end latency seen (`stamp_ns - origin_stamp_ns` of an input), ns.
    pub last_latency_ns: u64,
    /// Duration of the last work cycle (e.g. per-frame compute), ns.
    pub last_cycle_ns: u64,
    /// The process name, NUL padded UTF-8.
    pub process: [u8; PROCESS_NAME_LEN],
    /// A short free-text status, NUL padded UTF-8.
    pub status_text: [u8; STATUS_TEXT_LEN],
}

impl Health {
    /// The process name.
    pub fn process_name(&self) -> &str {
        text_from(&self.process)
    }

    /// The status text.
    pub fn status(&self) -> &str {
        text_from(&self.status_text)
    }

    /// Checks every field.
    pub fn validate(&self) -> Result<(), InvalidMessage> {
        self.header.validate()?;
        known("state", ProcessState::from_wire(self.state))?;
        if core::str::from_utf8(trim_nul(&self.process)).is_err() {
            return Err(invalid("process", "not UTF-8"));
        }
        if core::str::from_utf8(trim_nul(&self.status_text)).is_err() {
            return Err(invalid("status_text", "not UTF-8"));
        }
        Ok(())
    }
}

fn trim_nul(bytes: &[u8]) -> &[u8] {
    let end = bytes.iter().position(|&b| b == 0).unwrap_or(bytes.len());
    &bytes[..end]
}

fn text_from(bytes: &[u8]) -> &str {
    core::str::from_utf8(trim_nul(bytes)).unwrap_or("<invalid utf-8>")
}

/// Copies `text` into a NUL-padded fixed buffer, cutting at a character boundary.
pub fn write_text(buffer: &mut [u8], text: &str) {
    let mut end = text.len().min(buffer.len());
    while !text.is_char_boundary(end) {
        end -= 1;
    }
    buffer.fill(0);
    buffer[..end].copy_from_slice(&text.as_bytes()[..end]);
}
