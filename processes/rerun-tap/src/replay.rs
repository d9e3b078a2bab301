//! Replaying a recording: its raw messages ([`crate::raw`]) published into a running pipeline
//! through the runtime's [`Publisher`]s and [`FramePublisher`], with their recorded relative
//! timing scaled by a speed, or as fast as the pipeline consumes them ([`Pace`]).
//!
//! A replay is a node of the pipeline like any other: it beats on `health/<process>`, so a
//! supervisor can run it as a process of a pipeline file (its `source`, config/replay.toml).
//!
//! A replayed message is the recorded one byte for byte except its header, which the
//! publisher stamps as it does every message: a new `seq` (from 1 per stream), `stamp_ns` the
//! replay's publish time, and `origin_stamp_ns` equal to it (a replayed message is a source).

use std::collections::BTreeMap;
use std::time::{Duration, Instant};

use dexpipe_runtime::{
    admin, process_from_env, FramePublisher, Heartbeat, Publisher, Subscriber, Transport,
    TransportError,
};
use ipc_types::*;

use crate::raw::{self, DecodeError};
use crate::recording::{stamp_of, Recording};

/// The streams a replay can publish (the heartbeats are never replayed: each process of the
/// pipeline beats for itself).
pub const REPLAYABLE: [&str; 7] = STREAMS;

/// How fast a replay publishes: at the recorded timing, as fast as the pipeline consumes, or
/// both (the recorded timing, its clock stopped while a message waits to be consumed).
#[derive(Debug, Clone, PartialEq)]
pub struct Pace {
    /// Recorded time per replayed time (2: twice as fast; finite, > 0); `None`: no timing,
    /// only with [`Pace::consumed`].
    pub speed: Option<f64>,
    /// Wait for each message of a stream to be consumed before the next message goes out.
    pub consumed: Option<Consumed>,
}

/// [`Pace::consumed`]: each message of the stream `on` (default: `camera/frame` when it is
/// replayed, else the first replayed stream) is followed by a wait until it was consumed: a
/// message derived from it (`origin_stamp_ns` equal to its stamp) appeared on a stream of the
/// prefix that is not replayed, or `timeout_s` passed (counted in
/// [`Replayed::not_consumed`]). The other streams' messages go out in recorded order between
/// them. So a slow consumer (a debug-build extractor) misses none of the paced messages.
#[derive(Debug, Clone, PartialEq)]
pub struct Consumed {
    /// The paced stream.
    pub on: Option<String>,
    /// The longest wait for one message's consumption, s.
    pub timeout_s: f64,
}

impl Pace {
    /// The recorded timing at `speed`.
    pub fn recorded(speed: f64) -> Self {
        Self {
            speed: Some(speed),
            consumed: None,
        }
    }
}

/// What to replay, and how fast.
#[derive(Debug, Clone)]
pub struct ReplayOptions {
    /// The streams to publish; empty: every replayable stream in the recording.
    pub streams: Vec<String>,
    /// How fast.
    pub pace: Pace,
    /// Start this many seconds after the recording's first selected message.
    pub from_s: Option<f64>,
    /// Stop this many seconds after the recording's first selected message.
    pub to_s: Option<f64>,
}

impl Default for ReplayOptions {
    fn default() -> Self {
        Self {
            streams: Vec::new(),
            pace: Pace::recorded(1.0),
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
    /// [`Pace::consumed`]: paced messages whose consumption was not seen in time.
    pub not_consumed: u64,
}

impl ReplayOptions {
    /// Checks the options against `recording` and decodes every message a replay with them
    /// would publish: what `replay` refuses before publishing anything.
    pub fn check(&self, recording: &Recording) -> Result<(), ReplayError> {
        for service in self.selected(recording)? {
            for bytes in recording.stream(service) {
                check(service, bytes)?;
            }
        }
        Ok(())
    }

    /// Checks the values against the recording: the selected streams, in the order given.
    fn selected(&self, recording: &Recording) -> Result<Vec<&'static str>, ReplayError> {
        match (self.pace.speed, &self.pace.consumed) {
            (Some(speed), _) if !(speed.is_finite() && speed > 0.0) => {
                return Err(ReplayError::Options(format!(
                    "--speed: expected a positive number, got {speed}"
                )));
            }
            (None, None) => {
                return Err(ReplayError::Options(
                    "a replay needs a speed, --as-fast-as-consumed or both".to_string(),
                ));
            }
            (_, Some(Consumed { timeout_s, .. }))
                if !(timeout_s.is_finite() && *timeout_s > 0.0) =>
            {
                return Err(ReplayError::Options(format!(
                    "--consume-timeout: expected a positive number of seconds, got {timeout_s}"
                )));
            }
            _ => {}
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
        let selected: Vec<&'static str> = if self.streams.is_empty() {
            REPLAYABLE
                .into_iter()
                .filter(|s| !recording.stream(s).is_empty())
                .collect()
        } else {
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
                .collect::<Result<_, _>>()?
        };
        if let Some(Consumed { on: Some(on), .. }) = &self.pace.consumed {
            if !selected.contains(&on.as_str()) {
                return Err(ReplayError::Options(format!(
                    "--pace-on {on}: not one of the replayed streams ({})",
                    selected.join(", ")
                )));
            }
        }
        Ok(selected)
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
) -> Result<u64, ReplayError> {
    let message: T = raw::decode_message(service, bytes)?;
    publisher.publish(None, |out| *out = message)?;
    Ok(publisher.last_stamp_ns())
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

    /// Publishes one recorded message; returns its new stamp.
    fn publish(&mut self, service: &str, bytes: &[u8]) -> Result<u64, ReplayError> {
        match self {
            Out::Frame(publisher) => {
                let (header, pixels) = raw::decode_frame(bytes)?;
                publisher.publish(header, None, |out| out.copy_from_slice(pixels))?;
                Ok(publisher.last_stamp_ns())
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

/// Publishes the selected streams of `recording` under `transport`'s prefix at `options`'
/// pace, until their end or a signal, beating on `health/<process>` throughout (its first
/// beat, before the first message, is the replay's readiness). Every recorded message is
/// decoded before the first is published, so a recording of another layout publishes nothing.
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
    let mut beat = Beat::start(transport)?;
    let Some(&(first_ns, _, _)) = timeline.first() else {
        beat.last("nothing to replay");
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
    // Paced: the stream whose consumption is awaited, and the streams that show it.
    let mut paced = match &options.pace.consumed {
        None => None,
        Some(Consumed { on, timeout_s }) => Some(Consumption::open(
            transport,
            &selected,
            on.as_deref(),
            *timeout_s,
        )?),
    };
    let mut replayed = Replayed::default();
    // The replay's clock: recorded time since `from_ns` divided by the speed, stopped while a
    // paced message waits for its consumption (`start` moves on by the wait).
    let mut start = Instant::now();
    for (stamp_ns, i, j) in timeline {
        if stamp_ns < from_ns || stamp_ns > to_ns {
            continue;
        }
        if let Some(speed) = options.pace.speed {
            let due = start + Duration::from_secs_f64((stamp_ns - from_ns) as f64 / 1e9 / speed);
            if !wait_until(transport, &mut beat, due, &replayed)? {
                return Ok(replayed);
            }
        }
        let service = selected[i];
        let stamp_ns = outs[i].publish(service, &recording.stream(service)[j])?;
        *replayed.per_stream.entry(service.to_string()).or_default() += 1;
        if let Some(paced) = paced.as_mut().filter(|p| p.stream == i) {
            let waited_since = Instant::now();
            let consumed = paced.wait_consumed(transport, &mut beat, stamp_ns, &replayed)?;
            start += waited_since.elapsed();
            match consumed {
                Some(true) => {}
                Some(false) => {
                    replayed.not_consumed += 1;
                    if replayed.not_consumed == 1 {
                        log::warn!(
                            "{service} seq {}: no message derived from it within {:.1} s \
                             (is its consumer running under this prefix?); counted, going on",
                            j + 1,
                            paced.timeout.as_secs_f64()
                        );
                    }
                }
                None => return Ok(replayed),
            }
        }
        beat.if_due(&replayed)?;
    }
    // iceoryx2 takes a publisher's samples that no subscriber has taken yet with it when it
    // goes: the publishers stay until the consumers have had the time to take the last ones.
    replayed.complete = wait_until(transport, &mut beat, Instant::now() + LINGER, &replayed)?;
    beat.last(if replayed.complete {
        "replayed to the end"
    } else {
        "stopped by a signal"
    });
    Ok(replayed)
}

/// Sleeps until `due`, beating on the way; false when a signal came. The last millisecond is
/// spun (yielding), so that a replayed message leaves within microseconds of its due time
/// rather than at the wait set's timer resolution.
fn wait_until(
    transport: &Transport,
    beat: &mut Beat,
    due: Instant,
    replayed: &Replayed,
) -> Result<bool, ReplayError> {
    const SPIN: Duration = Duration::from_millis(1);
    loop {
        beat.if_due(replayed)?;
        let left = due.saturating_duration_since(Instant::now());
        if left.is_zero() {
            return Ok(true);
        }
        if left > SPIN {
            let nap = (left - SPIN).min(HEARTBEAT_PERIOD);
            if !transport.sleep(nap) {
                return Ok(false);
            }
        } else {
            std::thread::yield_now();
        }
    }
}

/// The replay's heartbeat, beaten from its loop whenever [`HEARTBEAT_PERIOD`] has passed.
struct Beat {
    heartbeat: Heartbeat,
    last: Instant,
}

impl Beat {
    /// Beats at once: the replay is ready.
    fn start(transport: &Transport) -> Result<Self, ReplayError> {
        let mut heartbeat = transport.heartbeat()?;
        heartbeat.report((ProcessState::Running, "replaying".to_string()))?;
        Ok(Self {
            heartbeat,
            last: Instant::now(),
        })
    }

    fn if_due(&mut self, replayed: &Replayed) -> Result<(), ReplayError> {
        if self.last.elapsed() >= HEARTBEAT_PERIOD {
            let total: u64 = replayed.per_stream.values().sum();
            self.heartbeat.report((
                ProcessState::Running,
                format!("replayed {total}, not consumed {}", replayed.not_consumed),
            ))?;
            self.last = Instant::now();
        }
        Ok(())
    }

    fn last(&mut self, why: &str) {
        self.heartbeat.last_beat(why);
    }
}

/// [`Pace::consumed`]: the paced stream and subscribers to every stream of the prefix
/// that is not replayed, whose messages' origins show what was consumed.
struct Consumption {
    /// Index of the paced stream in the selected ones.
    stream: usize,
    timeout: Duration,
    derived: Vec<Origins>,
    origins: Vec<u64>,
}

/// Receives what waits on one stream, appending each message's `origin_stamp_ns`.
type Origins = Box<dyn FnMut(&mut Vec<u64>)>;

fn origins_of<T: Message>(transport: &Transport) -> Result<Origins, ReplayError> {
    let subscriber: Subscriber<T> = transport.subscriber()?;
    Ok(Box::new(move |out| {
        while let Some(message) = subscriber.receive() {
            out.push(message.header().origin_stamp_ns);
        }
    }))
}

impl Consumption {
    fn open(
        transport: &Transport,
        selected: &[&'static str],
        on: Option<&str>,
        timeout_s: f64,
    ) -> Result<Self, ReplayError> {
        // `ReplayOptions::selected` refused an `on` that is not replayed.
        let stream = selected
            .iter()
            .position(|s| Some(*s) == on)
            .or_else(|| selected.iter().position(|s| *s == CAMERA_FRAME.name))
            .unwrap_or(0);
        let mut derived = Vec::new();
        let not_replayed = |name: &str| !selected.contains(&name);
        if not_replayed(Contour::SERVICE.name) {
            derived.push(origins_of::<Contour>(transport)?);
        }
        if not_replayed(GraspPlan::SERVICE.name) {
            derived.push(origins_of::<GraspPlan>(transport)?);
        }
        if not_replayed(TrackedGrasp::SERVICE.name) {
            derived.push(origins_of::<TrackedGrasp>(transport)?);
        }
        if not_replayed(ForceSetpoint::SERVICE.name) {
            derived.push(origins_of::<ForceSetpoint>(transport)?);
        }
        if not_replayed(ControlCommand::SERVICE.name) {
            derived.push(origins_of::<ControlCommand>(transport)?);
        }
        if not_replayed(PlantState::SERVICE.name) {
            derived.push(origins_of::<PlantState>(transport)?);
        }
        Ok(Self {
            stream,
            timeout: Duration::from_secs_f64(timeout_s),
            derived,
            origins: Vec::new(),
        })
    }

    /// Waits until a message derived from the one stamped `stamp_ns` appears: `Some(true)`,
    /// `Some(false)` after the timeout, `None` on a signal.
    fn wait_consumed(
        &mut self,
        transport: &Transport,
        beat: &mut Beat,
        stamp_ns: u64,
        replayed: &Replayed,
    ) -> Result<Option<bool>, ReplayError> {
        let deadline = Instant::now() + self.timeout;
        loop {
            self.origins.clear();
            for receive in &mut self.derived {
                receive(&mut self.origins);
            }
            if self.origins.contains(&stamp_ns) {
                return Ok(Some(true));
            }
            if Instant::now() >= deadline {
                return Ok(Some(false));
            }
            beat.if_due(replayed)?;
            if !transport.sleep(POLL) {
                return Ok(None);
            }
        }
    }
}

/// How often a paced replay looks for the consumption of its last message.
const POLL: Duration = Duration::from_micros(500);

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

/// Runs [`replay`] on a node of its own under `prefix` (named by the supervisor when it runs
/// the replay, else `dexpipe-replay-<pid>`), and removes the prefix's node counter when this
/// replay created it and no node is left (as the inspection commands do).
pub fn replay_into(
    prefix: &str,
    recording: &Recording,
    options: &ReplayOptions,
) -> Result<Replayed, ReplayError> {
    let had_counter = !admin::node_counter_files(prefix).is_empty();
    let name = process_from_env(&format!("dexpipe-replay-{}", std::process::id()));
    let transport = Transport::open(&name, prefix)?;
    let result = replay(recording, options, &transport);
    drop(transport);
    if !had_counter {
        admin::remove_unused_node_counter(prefix);
    }
    result
}
