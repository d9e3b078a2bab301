//! Replaying a recording: its raw messages ([`crate::raw`]) published into a running pipeline
//! through the runtime's [`Publisher`]s and [`FramePublisher`], with their recorded relative
//! timing scaled by a speed.
//!
//! A replayed message is the recorded one byte for byte except its header, which the
//! publisher stamps as it does every message: a new `seq` (from 1 per stream), `stamp_ns` the
//! replay's publish time, and `origin_stamp_ns` equal to it (a replayed message is a source).

use std::collections::BTreeMap;
use std::time::{Duration, Instant};

use dexpipe_runtime::{admin, FramePublisher, Publisher, Transport, TransportError};
use ipc_types::*;

use crate::raw::{self, DecodeError};
use crate::recording::{stamp_of, Recording};

/// The streams a replay can publish (the heartbeats are never replayed: each process of the
/// pipeline beats for itself).
pub const REPLAYABLE: [&str; 7] = STREAMS;

/// What to replay, and how fast.
#[derive(Debug, Clone)]
pub struct ReplayOptions {
    /// The streams to publish; empty: every replayable stream in the recording.
    pub streams: Vec<String>,
    /// Recorded time per replayed time (2: twice as fast); finite and > 0.
    pub speed: f64,
    /// Start this many seconds after the recording's first selected message.
    pub from_s: Option<f64>,
    /// Stop this many seconds after the recording's first selected message.
    pub to_s: Option<f64>,
}

impl Default for ReplayOptions {
    fn default() -> Self {
        Self {
            streams: Vec::new(),
            speed: 1.0,
            from_s: None,
            to_s: None,
        }
    }
}

/// Why a replay failed.
#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    /// An option is out of range or names an unknown stream.
    #[error("{0}")]
    Options(String),
    /// A recorded message is not one of this schema.
    #[error(transparent)]
    Decode(#[from] DecodeError),
    /// The transport failed.
    #[error(transparent)]
    Transport(#[from] TransportError),
}

/// What a replay published, per stream.
#[derive(Debug, Default, Clone, PartialEq, Eq)]
pub struct Replayed {
    /// Messages published per service name.
    pub per_stream: BTreeMap<String, u64>,
    /// False when a signal stopped the replay before its end.
    pub complete: bool,
}

impl ReplayOptions {
    /// Checks the values against the recording: the selected streams, in the order given.
    fn selected(&self, recording: &Recording) -> Result<Vec<&'static str>, ReplayError> {
        if !(self.speed.is_finite() && self.speed > 0.0) {
            return Err(ReplayError::Options(format!(
                "--speed: expected a positive number, got {}",
                self.speed
            )));
        }
        for (name, value) in [("--from", self.from_s), ("--to", self.to_s)] {
            if value.is_some_and(|s| !(s.is_finite() && s >= 0.0)) {
                return Err(ReplayError::Options(format!(
                    "{name}: expected seconds >= 0"
                )));
            }
        }
        if let (Some(from), Some(to)) = (self.from_s, self.to_s) {
            if to < from {
                return Err(ReplayError::Options(format!(
                    "--to {to} is before --from {from}"
                )));
            }
        }
        if self.streams.is_empty() {
            return Ok(REPLAYABLE
                .into_iter()
                .filter(|s| !recording.stream(s).is_empty())
                .collect());
        }
        self.streams
            .iter()
            .map(|wanted| {
                REPLAYABLE.into_iter().find(|s| s == wanted).ok_or_else(|| {
                    ReplayError::Options(format!(
                        "--streams: {wanted} cannot be replayed (one of {})",
                        REPLAYABLE.join(", ")
                    ))
                })
            })
            .collect()
    }
}

/// One publisher per replayed stream.
enum Out {
    Frame(FramePublisher),
    Contour(Publisher<Contour>),
    Plan(Publisher<GraspPlan>),
    Tracked(Publisher<TrackedGrasp>),
    Setpoint(Publisher<ForceSetpoint>),
    Command(Publisher<ControlCommand>),
    State(Publisher<PlantState>),
}

fn publish_as<T: Message>(
    publisher: &mut Publisher<T>,
    service: &str,
    bytes: &[u8],
) -> Result<(), ReplayError> {
    let message: T = raw::decode_message(service, bytes)?;
    publisher.publish(None, |out| *out = message)?;
    Ok(())
}

impl Out {
    fn open(
        transport: &Transport,
        service: &str,
        recording: &Recording,
    ) -> Result<Self, ReplayError> {
        Ok(match service {
            s if s == CAMERA_FRAME.name => {
                // Sized for the largest recorded frame.
                let mut largest = 0;
                for bytes in recording.stream(s) {
                    largest = largest.max(raw::decode_frame(bytes)?.1.len());
                }
                Out::Frame(transport.frame_publisher(largest.max(1))?)
            }
            s if s == Contour::SERVICE.name => Out::Contour(transport.publisher()?),
            s if s == GraspPlan::SERVICE.name => Out::Plan(transport.publisher()?),
            s if s == TrackedGrasp::SERVICE.name => Out::Tracked(transport.publisher()?),
            s if s == ForceSetpoint::SERVICE.name => Out::Setpoint(transport.publisher()?),
            s if s == ControlCommand::SERVICE.name => Out::Command(transport.publisher()?),
            s if s == PlantState::SERVICE.name => Out::State(transport.publisher()?),
            other => return Err(ReplayError::Options(format!("{other} cannot be replayed"))),
        })
    }

    fn publish(&mut self, service: &str, bytes: &[u8]) -> Result<(), ReplayError> {
        match self {
            Out::Frame(publisher) => {
                let (header, pixels) = raw::decode_frame(bytes)?;
                publisher.publish(header, None, |out| out.copy_from_slice(pixels))?;
                Ok(())
            }
            Out::Contour(p) => publish_as(p, service, bytes),
            Out::Plan(p) => publish_as(p, service, bytes),
            Out::Tracked(p) => publish_as(p, service, bytes),
            Out::Setpoint(p) => publish_as(p, service, bytes),
            Out::Command(p) => publish_as(p, service, bytes),
            Out::State(p) => publish_as(p, service, bytes),
        }
    }
}

/// Publishes the selected streams of `recording` under `transport`'s prefix, with their
/// recorded relative timing divided by the speed, until their end or a signal. Every
/// recorded message is decoded before the first is published, so a recording of another
/// layout publishes nothing.
pub fn replay(
    recording: &Recording,
    options: &ReplayOptions,
    transport: &Transport,
) -> Result<Replayed, ReplayError> {
    let selected = options.selected(recording)?;
    // (stamp, stream, message) in recorded order across streams.
    let mut timeline: Vec<(u64, usize, usize)> = Vec::new();
    for (i, service) in selected.iter().enumerate() {
        for (j, bytes) in recording.stream(service).iter().enumerate() {
            check(service, bytes)?;
            timeline.push((stamp_of(bytes), i, j));
        }
    }
    timeline.sort_unstable();
    let Some(&(first_ns, _, _)) = timeline.first() else {
        return Ok(Replayed {
            complete: true,
            ..Replayed::default()
        });
    };
    let secs_to_ns = |s: f64| (s * 1e9) as u64;
    let from_ns = first_ns.saturating_add(options.from_s.map_or(0, secs_to_ns));
    let to_ns = options
        .to_s
        .map_or(u64::MAX, |s| first_ns.saturating_add(secs_to_ns(s)));
    let mut outs = selected
        .iter()
        .map(|s| Out::open(transport, s, recording))
        .collect::<Result<Vec<_>, _>>()?;
    let mut replayed = Replayed::default();
    let start = Instant::now();
    for (stamp_ns, i, j) in timeline {
        if stamp_ns < from_ns || stamp_ns > to_ns {
            continue;
        }
        let due =
            start + Duration::from_secs_f64((stamp_ns - from_ns) as f64 / 1e9 / options.speed);
        loop {
            let left = due.saturating_duration_since(Instant::now());
            if left.is_zero() {
                break;
            }
            if !transport.sleep(left) {
                return Ok(replayed);
            }
        }
        let service = selected[i];
        outs[i].publish(service, &recording.stream(service)[j])?;
        *replayed.per_stream.entry(service.to_string()).or_default() += 1;
    }
    // iceoryx2 takes a publisher's samples that no subscriber has taken yet with it when it
    // goes: the publishers stay until the consumers have had the time to take the last ones.
    replayed.complete = transport.sleep(LINGER);
    Ok(replayed)
}

/// How long the publishers outlive the last replayed message.
pub const LINGER: Duration = Duration::from_millis(500);

/// Decodes `bytes` as `service`'s message type, to refuse a recording before publishing.
fn check(service: &str, bytes: &[u8]) -> Result<(), DecodeError> {
    match service {
        s if s == CAMERA_FRAME.name => raw::decode_frame(bytes).map(|_| ()),
        s if s == Contour::SERVICE.name => raw::decode_message::<Contour>(s, bytes).map(|_| ()),
        s if s == GraspPlan::SERVICE.name => raw::decode_message::<GraspPlan>(s, bytes).map(|_| ()),
        s if s == TrackedGrasp::SERVICE.name => {
            raw::decode_message::<TrackedGrasp>(s, bytes).map(|_| ())
        }
        s if s == ForceSetpoint::SERVICE.name => {
            raw::decode_message::<ForceSetpoint>(s, bytes).map(|_| ())
        }
        s if s == ControlCommand::SERVICE.name => {
            raw::decode_message::<ControlCommand>(s, bytes).map(|_| ())
        }
        s if s == PlantState::SERVICE.name => {
            raw::decode_message::<PlantState>(s, bytes).map(|_| ())
        }
        _ => Ok(()),
    }
}

/// Runs [`replay`] on a node of its own under `prefix`, and removes the prefix's node counter
/// when this replay created it and no node is left (as the inspection commands do).
pub fn replay_into(
    prefix: &str,
    recording: &Recording,
    options: &ReplayOptions,
) -> Result<Replayed, ReplayError> {
    let had_counter = !admin::node_counter_files(prefix).is_empty();
    let transport = Transport::open(&format!("dexpipe-replay-{}", std::process::id()), prefix)?;
    let result = replay(recording, options, &transport);
    drop(transport);
    if !had_counter {
        admin::remove_unused_node_counter(prefix);
    }
    result
}
