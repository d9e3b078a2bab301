//! What a run did, read back from its recording's raw messages alone
//! (`dexpipe-recording summary RUN.rrd`): the task phases with the time each was first
//! commanded, the plant's verdict, the regrasp steps completed, each process's restarts and
//! drop counters, and every stream's message count and rate.

use std::collections::BTreeMap;

use ipc_types::*;
use serde::Serialize;

use crate::raw;
use crate::recording::{stamp_of, Recording};

/// A phase and when the controller first commanded it, s after the recording's first message.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PhaseAt {
    /// The phase's name (`approach`, `close`, ...).
    pub phase: String,
    /// First commanded, s.
    pub at_s: f64,
}

/// The plant's verdict on the object.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Verdict {
    /// The object's status in the last plant state (`held`, `dropped`, ...), if any.
    pub final_status: Option<String>,
    /// The plant reported the object held at least once.
    pub held: bool,
    /// When the object was first reported dropped, s.
    pub dropped_at_s: Option<f64>,
}

/// One process as its heartbeats tell it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ProcessSummary {
    /// Restarts: process ids seen beyond the first.
    pub restarts: usize,
    /// Invalid messages dropped on input (last heartbeat of each life, summed).
    pub invalid_in: u64,
    /// Messages lost to a full buffer (same).
    pub missed_in: u64,
}

/// One stream.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StreamSummary {
    /// Messages recorded (for `camera/frame`, those logged at the tap's `image_rate_hz`).
    pub messages: usize,
    /// Mean rate between the first and the last, Hz (0 with fewer than two).
    pub rate_hz: f64,
}

/// A run's summary.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RunSummary {
    /// Recorded span, first to last message, s.
    pub duration_s: f64,
    /// Task phases in order of first appearance.
    pub phases: Vec<PhaseAt>,
    /// The plant's verdict.
    pub verdict: Verdict,
    /// Regrasp steps the controller reported completed (its last command).
    pub regrasp_steps_completed: u32,
    /// Per process (from `health/<process>`).
    pub processes: BTreeMap<String, ProcessSummary>,
    /// Per service.
    pub streams: BTreeMap<String, StreamSummary>,
}

fn decoded<'r, T: Message>(recording: &'r Recording) -> impl Iterator<Item = T> + 'r {
    let service = T::SERVICE.name;
    recording
        .stream(service)
        .iter()
        .filter_map(move |bytes| raw::decode_message::<T>(service, bytes).ok())
}

/// Summarises `recording`.
pub fn summarise(recording: &Recording) -> RunSummary {
    let stamps = recording.streams.values().flatten().map(|b| stamp_of(b));
    let first_ns = stamps.clone().min().unwrap_or(0);
    let last_ns = stamps.max().unwrap_or(0);
    let secs = |ns: u64| ns.saturating_sub(first_ns) as f64 / 1e9;

    let mut phases: Vec<PhaseAt> = Vec::new();
    let mut regrasp_steps_completed = 0;
    for command in decoded::<ControlCommand>(recording) {
        let name = TaskPhase::from_wire(command.phase).map_or("?", |p| p.name());
        if !phases.iter().any(|p| p.phase == name) {
            phases.push(PhaseAt {
                phase: name.to_string(),
                at_s: secs(command.header.stamp_ns),
            });
        }
        regrasp_steps_completed = command.completed_steps;
    }

    let mut verdict = Verdict {
        final_status: None,
        held: false,
        dropped_at_s: None,
    };
    for state in decoded::<PlantState>(recording) {
        let Some(status) = ObjectStatus::from_wire(state.object_status) else {
            continue;
        };
        verdict.held |= status == ObjectStatus::Held;
        if status == ObjectStatus::Dropped && verdict.dropped_at_s.is_none() {
            verdict.dropped_at_s = Some(secs(state.header.stamp_ns));
        }
        verdict.final_status = Some(status.name().to_string());
    }

    let mut processes = BTreeMap::new();
    for (service, messages) in &recording.streams {
        let Some(process) = service.strip_prefix(HEALTH_PREFIX) else {
            continue;
        };
        // The last heartbeat of each life (pid), in order.
        let mut lives: Vec<Health> = Vec::new();
        for bytes in messages {
            let Ok(health) = raw::decode_message::<Health>(service, bytes) else {
                continue;
            };
            match lives.last_mut() {
                Some(last) if last.pid == health.pid => *last = health,
                _ => lives.push(health),
            }
        }
        let mut pids: Vec<u32> = lives.iter().map(|h| h.pid).collect();
        pids.sort_unstable();
        pids.dedup();
        processes.insert(
            process.to_string(),
            ProcessSummary {
                restarts: pids.len().saturating_sub(1),
                invalid_in: lives.iter().map(|h| h.invalid_in).sum(),
                missed_in: lives.iter().map(|h| h.missed_in).sum(),
            },
        );
    }

    let streams = recording
        .streams
        .iter()
        .map(|(service, messages)| {
            let (first, last) = (
                messages.first().map_or(0, |b| stamp_of(b)),
                messages.last().map_or(0, |b| stamp_of(b)),
            );
            let span_s = last.saturating_sub(first) as f64 / 1e9;
            let rate_hz = if messages.len() > 1 && span_s > 0.0 {
                (messages.len() - 1) as f64 / span_s
            } else {
                0.0
            };
            (
                service.clone(),
                StreamSummary {
                    messages: messages.len(),
                    rate_hz,
                },
            )
        })
        .collect();

    RunSummary {
        duration_s: secs(last_ns),
        phases,
        verdict,
        regrasp_steps_completed,
        processes,
        streams,
    }
}
