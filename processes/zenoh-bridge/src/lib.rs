//! The zenoh-bridge process: a pipeline across hosts. Chosen local iceoryx2 streams are
//! exported to the Zenoh key expressions `dexpipe/<pipeline>/<stream>`, and the remote ones
//! named in `import` are published on the local iceoryx2 services of the same names.
//!
//! - The payload is the message's fixed-layout bytes (for `camera/frame`, the frame header
//!   followed by its pixels), the Zenoh attachment its type name; every payload received is
//!   checked ([`wire`]: type, length, schema version, the message's own `validate`) and one that
//!   fails is dropped, counted by reason ([`DropCounts`], in the heartbeat's status text) and
//!   logged once per burst. Nothing else is added: a message crosses as it is.
//! - Loop prevention: a stream is exported or imported, never both ([`BridgeSettings::validate`]
//!   refuses it), so what a bridge imports is never exported back, and a bridge never
//!   subscribes on a key it publishes on.
//! - An imported message is published locally with the bridge's own sequence numbers and stamp
//!   (the local consumers' gap and latency checks are against the bridge) and the sender's
//!   origin stamp (`CLOCK_MONOTONIC` of the sending host: an end-to-end latency only on one
//!   host).
//! - Transport: Zenoh with its TCP link alone (`default-features = false`), in peer or client
//!   mode, on the `listen` and `connect` endpoints given (`tcp/<host>:<port>`), multicast
//!   scouting off: a bridge talks to the endpoints it is given and to no one else on the
//!   network. A peer retries its `connect` endpoints until they answer, so either side can be
//!   restarted.
//! - Threads: the main loop waits on the exported subscribers and a [`dexpipe_runtime::Waker`]
//!   (a [`Waiter`]); Zenoh's callbacks (on Zenoh's own threads, the sync `Wait` API, no runtime
//!   of ours) queue what they receive and wake it; the loop checks and publishes, and keeps the
//!   heartbeat: `Running` while a remote bridge is connected, `Degraded` while none is.
//!
//! `zenoh-bridge --settings FILE --inject STREAM --payload FILE` does not bridge: it publishes
//! the file's bytes once on the stream's key (with the stream's type name, or `--type-name`),
//! as soon as a subscriber matches, and exits; the tests use it to send what a remote bridge
//! must refuse, without Zenoh in their own dependencies.

pub mod wire;

use std::collections::VecDeque;
use std::path::PathBuf;
use std::sync::{Arc, Mutex, MutexGuard, PoisonError};
use std::time::{Duration, Instant};

use dexpipe_runtime::{
    Attachment, FramePublisher, FrameSubscriber, Publisher, Subscriber, Transport, TransportError,
    Waiter, Woken,
};
use dexpipe_world::{InvalidSetting, Model};
use ipc_types::{
    Contour, ControlCommand, ForceSetpoint, GraspPlan, Message, PlantState, ProcessState,
    TrackedGrasp, HEARTBEAT_PERIOD,
};
use serde::Deserialize;
use zenoh::Wait;

pub use wire::{DropCounts, Dropped, Stream};

/// The process name: its node name and its heartbeat service `health/zenoh-bridge`.
pub const PROCESS_NAME: &str = "zenoh-bridge";

/// Most payloads waiting between Zenoh's callbacks and the loop; more are dropped as
/// [`Dropped::QueueFull`].
pub const IMPORT_QUEUE: usize = 1024;

/// Most bytes waiting in the import queue (a few seconds of 1080p frames).
pub const IMPORT_QUEUE_BYTES: usize = 64 << 20;

/// How a bridge joins Zenoh.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Mode {
    /// A peer: connects to its `connect` endpoints and accepts on `listen`.
    Peer,
    /// A client of a Zenoh router (or of a peer) on its `connect` endpoints.
    Client,
}

impl Mode {
    fn as_str(self) -> &'static str {
        match self {
            Mode::Peer => "peer",
            Mode::Client => "client",
        }
    }
}

/// The settings of the process (`[processes.zenoh-bridge.settings]`).
#[derive(Debug, Clone, PartialEq, Eq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BridgeSettings {
    /// The pipeline's name in the keys, `dexpipe/<pipeline>/<stream>`: both halves of a
    /// pipeline use the same one (letters, digits, `_` and `-`).
    pub pipeline: String,
    /// `peer` or `client`.
    pub mode: Mode,
    /// Endpoints to accept on, `tcp/<host>:<port>` (TCP is the one link compiled in);
    /// default `tcp/127.0.0.1:7447`.
    pub listen: Vec<String>,
    /// Endpoints to connect to, `tcp/<host>:<port>`; a client needs one.
    pub connect: Vec<String>,
    /// Local streams published on their keys, e.g. `["vision/contour"]`.
    pub export: Vec<String>,
    /// Remote streams published on the local services of the same names.
    pub import: Vec<String>,
    /// The largest imported `camera/frame`, bytes (its shared memory is allocated up front).
    pub max_frame_bytes: usize,
}

impl Default for BridgeSettings {
    fn default() -> Self {
        Self {
            pipeline: "default".into(),
            mode: Mode::Peer,
            listen: vec!["tcp/127.0.0.1:7447".into()],
            connect: Vec::new(),
            export: Vec::new(),
            import: Vec::new(),
            max_frame_bytes: 1920 * 1080,
        }
    }
}

fn check_endpoint(key: &str, endpoint: &str) -> Result<(), InvalidSetting> {
    let address = endpoint.strip_prefix("tcp/").ok_or_else(|| {
        InvalidSetting::new(
            key,
            format!(
                "{endpoint:?}: only tcp/<host>:<port> endpoints (the TCP link is the one built in)"
            ),
        )
    })?;
    let (host, port) = address
        .rsplit_once(':')
        .ok_or_else(|| InvalidSetting::new(key, format!("{endpoint:?} has no :<port>")))?;
    if host.is_empty() || port.parse::<u16>().is_err() {
        return Err(InvalidSetting::new(
            key,
            format!("{endpoint:?} is not tcp/<host>:<port> with a port in 0..=65535"),
        ));
    }
    Ok(())
}

fn streams(key: &str, names: &[String]) -> Result<Vec<Stream>, InvalidSetting> {
    let mut out: Vec<Stream> = Vec::new();
    for name in names {
        let stream = Stream::from_name(name).ok_or_else(|| {
            InvalidSetting::new(
                key,
                format!(
                    "{name:?} is not a bridged stream (one of {})",
                    Stream::ALL.map(Stream::name).join(", ")
                ),
            )
        })?;
        if out.contains(&stream) {
            return Err(InvalidSetting::new(key, format!("{name:?} is named twice")));
        }
        out.push(stream);
    }
    Ok(out)
}

impl BridgeSettings {
    /// Checks every key.
    pub fn validate(&self, _model: &Model) -> Result<(), InvalidSetting> {
        if self.pipeline.is_empty()
            || !self
                .pipeline
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
        {
            return Err(InvalidSetting::new(
                "pipeline",
                format!(
                    "{:?}: letters, digits, _ and - only (a key chunk)",
                    self.pipeline
                ),
            ));
        }
        for e in &self.listen {
            check_endpoint("listen", e)?;
        }
        for e in &self.connect {
            check_endpoint("connect", e)?;
        }
        if self.mode == Mode::Client && self.connect.is_empty() {
            return Err(InvalidSetting::new(
                "connect",
                "a client needs an endpoint to connect to",
            ));
        }
        if self.listen.is_empty() && self.connect.is_empty() {
            return Err(InvalidSetting::new(
                "listen",
                "no listen and no connect endpoint: the bridge would reach no one",
            ));
        }
        let (export, import) = self.streams()?;
        if let Some(both) = export.iter().find(|s| import.contains(s)) {
            return Err(InvalidSetting::new(
                "import",
                format!(
                    "{:?} is also exported: an imported stream would be exported back (a loop)",
                    both.name()
                ),
            ));
        }
        if !(64 * 64..=64 << 20).contains(&self.max_frame_bytes) {
            return Err(InvalidSetting::new(
                "max_frame_bytes",
                format!("must be in 4096..=67108864, got {}", self.max_frame_bytes),
            ));
        }
        Ok(())
    }

    /// The (exported, imported) streams.
    pub fn streams(&self) -> Result<(Vec<Stream>, Vec<Stream>), InvalidSetting> {
        Ok((
            streams("export", &self.export)?,
            streams("import", &self.import)?,
        ))
    }

    /// The Zenoh configuration: the mode, the endpoints, multicast scouting off, connect
    /// retried every second at most.
    pub fn zenoh_config(&self) -> Result<zenoh::Config, BridgeError> {
        let mut config = zenoh::Config::default();
        let mut set = |key: &str, value: String| {
            config
                .insert_json5(key, &value)
                .map_err(|e| BridgeError::Config(format!("{key} = {value}: {e}")))
        };
        set("mode", format!("{:?}", self.mode.as_str()))?;
        set("listen/endpoints", json_list(&self.listen))?;
        set("connect/endpoints", json_list(&self.connect))?;
        set("scouting/multicast/enabled", "false".into())?;
        set(
            "connect/retry",
            "{period_init_ms: 100, period_max_ms: 1000, period_increase_factor: 2}".into(),
        )?;
        // A peer keeps trying its connect endpoints (the other half may start later or
        // restart); a client waits for its router as long.
        set("connect/timeout_ms", "-1".into())?;
        set("connect/exit_on_failure", "false".into())?;
        set("listen/exit_on_failure", "true".into())?;
        Ok(config)
    }
}

/// A list of strings as JSON.
fn json_list(items: &[String]) -> String {
    serde_json::Value::from(items.to_vec()).to_string()
}

/// Why the bridge stopped other than by a signal.
#[derive(Debug, thiserror::Error)]
pub enum BridgeError {
    /// The settings are unusable.
    #[error("invalid zenoh-bridge settings: {0}")]
    Settings(#[from] InvalidSetting),
    /// The transport failed.
    #[error(transparent)]
    Transport(#[from] TransportError),
    /// The Zenoh configuration was refused.
    #[error("zenoh configuration: {0}")]
    Config(String),
    /// Zenoh failed.
    #[error("zenoh: {0}")]
    Zenoh(String),
    /// `--inject`'s payload cannot be read.
    #[error("cannot read {path}: {source}")]
    Payload {
        /// The file.
        path: PathBuf,
        /// The error.
        source: std::io::Error,
    },
}

fn zenoh_err(what: &str) -> impl Fn(zenoh::Error) -> BridgeError + '_ {
    move |e| BridgeError::Zenoh(format!("{what}: {e}"))
}

/// The process's own arguments.
#[derive(Debug, Clone, clap::Args)]
pub struct BridgeArgs {
    /// Publish the bytes of `--payload` once on this stream's key and exit (no bridging).
    #[arg(long, value_name = "STREAM", requires = "payload")]
    pub inject: Option<String>,
    /// The payload `--inject` publishes.
    #[arg(long, value_name = "FILE")]
    pub payload: Option<PathBuf>,
    /// The type name `--inject` attaches (default: the stream's).
    #[arg(long, value_name = "NAME")]
    pub type_name: Option<String>,
}

// ---------------------------------------------------------------------------------------------
// Export: a local subscriber, a Zenoh publisher
// ---------------------------------------------------------------------------------------------

/// One exported stream.
trait Export {
    fn attach<'a>(&'a self, waiter: &'a Waiter) -> Result<Attachment<'a, 'a>, TransportError>;
    /// Publishes every message waiting; returns how many.
    fn forward(&self) -> Result<u64, BridgeError>;
}

struct Exported<T: Message> {
    stream: Stream,
    local: Subscriber<T>,
    remote: zenoh::pubsub::Publisher<'static>,
}

impl<T: Message> Export for Exported<T> {
    fn attach<'a>(&'a self, waiter: &'a Waiter) -> Result<Attachment<'a, 'a>, TransportError> {
        waiter.attach(&self.local)
    }

    fn forward(&self) -> Result<u64, BridgeError> {
        let mut n = 0;
        while let Some(message) = self.local.receive() {
            self.remote
                .put(wire::message_bytes::<T>(&message))
                .attachment(self.stream.type_name())
                .wait()
                .map_err(zenoh_err(self.stream.name()))?;
            n += 1;
        }
        Ok(n)
    }
}

struct ExportedFrames {
    local: FrameSubscriber,
    remote: zenoh::pubsub::Publisher<'static>,
}

impl Export for ExportedFrames {
    fn attach<'a>(&'a self, waiter: &'a Waiter) -> Result<Attachment<'a, 'a>, TransportError> {
        waiter.attach(&self.local)
    }

    fn forward(&self) -> Result<u64, BridgeError> {
        let mut n = 0;
        while let Some(frame) = self.local.receive() {
            self.remote
                .put(wire::frame_bytes(frame.header(), frame.pixels()))
                .attachment(Stream::CameraFrame.type_name())
                .wait()
                .map_err(zenoh_err(Stream::CameraFrame.name()))?;
            n += 1;
        }
        Ok(n)
    }
}

fn remote_publisher(
    session: &zenoh::Session,
    key: String,
) -> Result<zenoh::pubsub::Publisher<'static>, BridgeError> {
    session
        .declare_publisher(key.clone())
        // Sent at once rather than batched: the control rate's messages are small and late
        // ones are useless; a full link drops (latest wins, as the local services do).
        .express(true)
        .congestion_control(zenoh::qos::CongestionControl::Drop)
        .wait()
        .map_err(|e| BridgeError::Zenoh(format!("publisher on {key}: {e}")))
}

fn exporter(
    stream: Stream,
    transport: &Transport,
    session: &zenoh::Session,
    pipeline: &str,
) -> Result<Box<dyn Export>, BridgeError> {
    fn typed<T: Message>(
        stream: Stream,
        transport: &Transport,
        remote: zenoh::pubsub::Publisher<'static>,
    ) -> Result<Box<dyn Export>, BridgeError> {
        Ok(Box::new(Exported {
            stream,
            local: transport.subscriber::<T>()?,
            remote,
        }))
    }
    let remote = remote_publisher(session, stream.key(pipeline))?;
    match stream {
        Stream::CameraFrame => Ok(Box::new(ExportedFrames {
            local: transport.frame_subscriber()?,
            remote,
        })),
        Stream::Contour => typed::<Contour>(stream, transport, remote),
        Stream::GraspPlan => typed::<GraspPlan>(stream, transport, remote),
        Stream::TrackedGrasp => typed::<TrackedGrasp>(stream, transport, remote),
        Stream::ForceSetpoint => typed::<ForceSetpoint>(stream, transport, remote),
        Stream::ControlCommand => typed::<ControlCommand>(stream, transport, remote),
        Stream::PlantState => typed::<PlantState>(stream, transport, remote),
    }
}

// ---------------------------------------------------------------------------------------------
// Import: a Zenoh subscriber's queue, a local publisher
// ---------------------------------------------------------------------------------------------

/// A received payload: its stream's index in the import list, its bytes, its attachment.
struct Received {
    index: usize,
    payload: Vec<u8>,
    attachment: Option<Vec<u8>>,
}

/// What Zenoh's callbacks hand to the loop.
#[derive(Default)]
struct Inbox {
    queue: VecDeque<Received>,
    bytes: usize,
    overflowed: u64,
}

fn lock(inbox: &Mutex<Inbox>) -> MutexGuard<'_, Inbox> {
    inbox.lock().unwrap_or_else(PoisonError::into_inner)
}

/// One imported stream.
trait Import {
    fn stream(&self) -> Stream;
    /// Checks `payload` and publishes it locally.
    fn publish(
        &mut self,
        attachment: Option<&[u8]>,
        payload: &[u8],
    ) -> Result<Result<(), Dropped>, TransportError>;
}

struct Imported<T: Message> {
    stream: Stream,
    local: Publisher<T>,
}

impl<T: Message> Import for Imported<T> {
    fn stream(&self) -> Stream {
        self.stream
    }

    fn publish(
        &mut self,
        attachment: Option<&[u8]>,
        payload: &[u8],
    ) -> Result<Result<(), Dropped>, TransportError> {
        let message: T = match wire::decode(self.stream, attachment, payload) {
            Ok(m) => m,
            Err(why) => return Ok(Err(why)),
        };
        let origin = message.header().origin_stamp_ns;
        self.local.publish(Some(origin), |m| *m = message)?;
        Ok(Ok(()))
    }
}

struct ImportedFrames {
    local: FramePublisher,
}

impl Import for ImportedFrames {
    fn stream(&self) -> Stream {
        Stream::CameraFrame
    }

    fn publish(
        &mut self,
        attachment: Option<&[u8]>,
        payload: &[u8],
    ) -> Result<Result<(), Dropped>, TransportError> {
        let (header, pixels) = match wire::decode_frame(attachment, payload) {
            Ok(f) => f,
            Err(why) => return Ok(Err(why)),
        };
        if pixels.len() > self.local.capacity() {
            return Ok(Err(Dropped::WrongLength {
                expected: self.local.capacity(),
                got: pixels.len(),
            }));
        }
        let origin = header.header.origin_stamp_ns;
        self.local
            .publish(header, Some(origin), |out| out.copy_from_slice(pixels))?;
        Ok(Ok(()))
    }
}

fn importer(
    stream: Stream,
    transport: &Transport,
    max_frame_bytes: usize,
) -> Result<Box<dyn Import>, TransportError> {
    fn typed<T: Message>(
        stream: Stream,
        transport: &Transport,
    ) -> Result<Box<dyn Import>, TransportError> {
        Ok(Box::new(Imported {
            stream,
            local: transport.publisher::<T>()?,
        }))
    }
    match stream {
        Stream::CameraFrame => Ok(Box::new(ImportedFrames {
            local: transport.frame_publisher(max_frame_bytes)?,
        })),
        Stream::Contour => typed::<Contour>(stream, transport),
        Stream::GraspPlan => typed::<GraspPlan>(stream, transport),
        Stream::TrackedGrasp => typed::<TrackedGrasp>(stream, transport),
        Stream::ForceSetpoint => typed::<ForceSetpoint>(stream, transport),
        Stream::ControlCommand => typed::<ControlCommand>(stream, transport),
        Stream::PlantState => typed::<PlantState>(stream, transport),
    }
}

// ---------------------------------------------------------------------------------------------
// The loop
// ---------------------------------------------------------------------------------------------

/// What the bridge has done, for its heartbeat.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct BridgeCounts {
    /// Messages exported.
    pub exported: u64,
    /// Messages imported (published locally).
    pub imported: u64,
    /// Payloads dropped, by reason.
    pub dropped: DropCounts,
    /// Remote Zenoh sessions connected (peers, or routers for a client).
    pub remotes: usize,
    /// Remote sessions that were connected and are gone, counted even where a restarted
    /// remote joined again before the next heartbeat (it comes back under a new id).
    pub remotes_lost: u64,
}

impl BridgeCounts {
    /// The state and status text of the heartbeat (96 bytes at most).
    pub fn health(&self) -> (ProcessState, String) {
        let d = &self.dropped;
        let state = if self.remotes == 0 {
            ProcessState::Degraded
        } else {
            ProcessState::Running
        };
        (
            state,
            format!(
                "remotes={} lost={} out={} in={} drop={} (ver={} len={} type={} bad={} full={})",
                self.remotes,
                self.remotes_lost,
                self.exported,
                self.imported,
                d.total(),
                d.schema_version,
                d.wrong_length,
                d.wrong_type,
                d.invalid,
                d.queue_full
            ),
        )
    }
}

/// The ids of the remote sessions connected now (peers, or routers and peers for a client).
fn remote_ids(session: &zenoh::Session, mode: Mode) -> Vec<zenoh::session::ZenohId> {
    let mut ids: Vec<_> = session.info().peers_zid().wait().collect();
    if mode == Mode::Client {
        ids.extend(session.info().routers_zid().wait());
    }
    ids
}

/// The process loop: exports and imports until SIGINT or SIGTERM; with `--inject`, publishes
/// the payload once and returns.
pub fn run(
    settings: BridgeSettings,
    model: &Model,
    args: BridgeArgs,
    transport: &Transport,
) -> Result<(), BridgeError> {
    settings.validate(model)?;
    if let Some(stream) = &args.inject {
        return inject(&settings, stream, &args);
    }
    let (export, import) = settings.streams()?;
    let session = zenoh::open(settings.zenoh_config()?)
        .wait()
        .map_err(zenoh_err("opening the session"))?;
    let waiter = Waiter::new()?;
    let (on_import, waker) = waiter.waker()?;

    let exporters = export
        .iter()
        .map(|&s| exporter(s, transport, &session, &settings.pipeline))
        .collect::<Result<Vec<_>, _>>()?;
    let mut importers = import
        .iter()
        .map(|&s| importer(s, transport, settings.max_frame_bytes))
        .collect::<Result<Vec<_>, _>>()?;
    let inbox = Arc::new(Mutex::new(Inbox::default()));
    let mut subscribers = Vec::new();
    for (index, stream) in import.iter().enumerate() {
        let (inbox, waker) = (inbox.clone(), waker.clone());
        let key = stream.key(&settings.pipeline);
        let subscriber = session
            .declare_subscriber(key.clone())
            .callback(move |sample| {
                let payload = sample.payload().to_bytes().into_owned();
                let attachment = sample.attachment().map(|a| a.to_bytes().into_owned());
                {
                    let mut inbox = lock(&inbox);
                    if inbox.queue.len() >= IMPORT_QUEUE
                        || inbox.bytes + payload.len() > IMPORT_QUEUE_BYTES
                    {
                        inbox.overflowed += 1;
                    } else {
                        inbox.bytes += payload.len();
                        inbox.queue.push_back(Received {
                            index,
                            payload,
                            attachment,
                        });
                    }
                }
                waker.wake();
            })
            .wait()
            .map_err(|e| BridgeError::Zenoh(format!("subscriber on {key}: {e}")))?;
        subscribers.push(subscriber);
    }
    let attachments = exporters
        .iter()
        .map(|e| e.attach(&waiter))
        .collect::<Result<Vec<_>, _>>()?;

    let mut remotes = remote_ids(&session, settings.mode);
    let mut counts = BridgeCounts {
        remotes: remotes.len(),
        ..BridgeCounts::default()
    };
    let mut heartbeat = transport.heartbeat()?.start(&waiter, counts.health())?;
    log::info!(
        "bridging pipeline {:?} as a {} (listen {:?}, connect {:?}): export {:?}, import {:?}",
        settings.pipeline,
        settings.mode.as_str(),
        settings.listen,
        settings.connect,
        settings.export,
        settings.import
    );
    let mut warned_drop = false;
    let mut had_remote = counts.remotes > 0;
    let mut woken = Woken::default();
    let mut batch = Vec::new();
    while let Ok(()) = waiter.wait(HEARTBEAT_PERIOD, &mut woken)? {
        for (exporter, attachment) in exporters.iter().zip(&attachments) {
            if woken.fired(attachment) {
                counts.exported = counts.exported.saturating_add(exporter.forward()?);
            }
        }
        if woken.fired(&on_import) || !woken.is_empty() {
            let overflowed = {
                let mut inbox = lock(&inbox);
                batch.extend(inbox.queue.drain(..));
                inbox.bytes = 0;
                std::mem::take(&mut inbox.overflowed)
            };
            for _ in 0..overflowed {
                counts.dropped.count(&Dropped::QueueFull);
            }
            for received in batch.drain(..) {
                let Some(importer) = importers.get_mut(received.index) else {
                    continue;
                };
                match importer.publish(received.attachment.as_deref(), &received.payload)? {
                    Ok(()) => {
                        counts.imported = counts.imported.saturating_add(1);
                        warned_drop = false;
                    }
                    Err(why) => {
                        counts.dropped.count(&why);
                        if !warned_drop {
                            log::warn!(
                                "dropped a payload of {} bytes on {}: {why} (logged once until \
                                 one is accepted; counted in the heartbeat)",
                                received.payload.len(),
                                importer.stream().name()
                            );
                            warned_drop = true;
                        } else {
                            log::debug!("dropped a payload on {}: {why}", importer.stream().name());
                        }
                    }
                }
            }
        }
        if heartbeat.due(&woken) {
            let now = remote_ids(&session, settings.mode);
            let lost = remotes.iter().filter(|id| !now.contains(id)).count() as u64;
            if lost > 0 {
                log::warn!("{lost} remote session(s) gone");
            }
            counts.remotes_lost = counts.remotes_lost.saturating_add(lost);
            counts.remotes = now.len();
            remotes = now;
            if (counts.remotes > 0) != had_remote {
                had_remote = counts.remotes > 0;
                if had_remote {
                    log::info!("a remote bridge is connected ({} sessions)", counts.remotes);
                } else {
                    log::warn!("no remote bridge connected: nothing crosses until one is");
                }
            }
        }
        heartbeat.report_if_due(&woken, || counts.health())?;
    }
    log::info!("counts at stop: {counts:?}");
    heartbeat.last_beat("stopping on a signal");
    drop(attachments);
    drop(subscribers);
    session.close().wait().map_err(zenoh_err("closing"))?;
    Ok(())
}

/// `--inject`: the payload file once on `stream`'s key, as soon as a subscriber matches (at
/// most 10 s), then the session closed.
fn inject(settings: &BridgeSettings, stream: &str, args: &BridgeArgs) -> Result<(), BridgeError> {
    let stream = Stream::from_name(stream).ok_or_else(|| {
        InvalidSetting::new("--inject", format!("{stream:?} is not a bridged stream"))
    })?;
    let path = args.payload.clone().unwrap_or_default();
    let payload = std::fs::read(&path).map_err(|source| BridgeError::Payload {
        path: path.clone(),
        source,
    })?;
    let session = zenoh::open(settings.zenoh_config()?)
        .wait()
        .map_err(zenoh_err("opening the session"))?;
    let key = stream.key(&settings.pipeline);
    let publisher = remote_publisher(&session, key.clone())?;
    let deadline = Instant::now() + Duration::from_secs(10);
    loop {
        let matching = publisher
            .matching_status()
            .wait()
            .map_err(zenoh_err("matching status"))?
            .matching();
        if matching {
            break;
        }
        if Instant::now() > deadline {
            return Err(BridgeError::Zenoh(format!(
                "no subscriber on {key} within 10 s"
            )));
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    let type_name = args
        .type_name
        .clone()
        .unwrap_or_else(|| stream.type_name().to_string());
    publisher
        .put(payload.clone())
        .attachment(type_name.into_bytes())
        .wait()
        .map_err(zenoh_err("put"))?;
    log::info!("published {} bytes on {key}", payload.len());
    drop(publisher);
    session.close().wait().map_err(zenoh_err("closing"))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn settings(text: &str) -> BridgeSettings {
        toml::from_str(text).expect("settings")
    }

    #[test]
    fn a_stream_both_exported_and_imported_is_refused() {
        let model = Model::default();
        let s = settings(
            "listen = [\"tcp/127.0.0.1:7447\"]\nexport = [\"plant/state\"]\nimport = [\"plant/state\"]",
        );
        let err = s.validate(&model).expect_err("loop");
        assert_eq!(err.key, "import");
        let ok = settings(
            "listen = [\"tcp/127.0.0.1:7447\"]\nexport = [\"vision/contour\"]\nimport = [\"plant/state\"]",
        );
        ok.validate(&model).expect("valid");
        ok.zenoh_config().expect("zenoh accepts the configuration");
    }

    #[test]
    fn bad_keys_are_named() {
        let model = Model::default();
        let base = "listen = [\"tcp/127.0.0.1:7447\"]\nexport = [\"vision/contour\"]\n";
        for (extra, key) in [
            ("pipeline = \"a/b\"", "pipeline"),
            ("connect = [\"udp/127.0.0.1:1\"]", "connect"),
            ("connect = [\"tcp/127.0.0.1\"]", "connect"),
            ("connect = [\"tcp/127.0.0.1:70000\"]", "connect"),
            ("import = [\"health/camera-ingest\"]", "import"),
            ("import = [\"grasp/plan\", \"grasp/plan\"]", "import"),
            ("max_frame_bytes = 10", "max_frame_bytes"),
        ] {
            let err = settings(&format!("{base}{extra}"))
                .validate(&model)
                .expect_err(extra);
            assert_eq!(err.key, key, "{extra}");
        }
        let client = settings("mode = \"client\"\nlisten = []\nexport = [\"vision/contour\"]");
        assert_eq!(client.validate(&model).expect_err("client").key, "connect");
        assert!(toml::from_str::<BridgeSettings>("mode = \"router\"").is_err());
        assert!(toml::from_str::<BridgeSettings>("exports = []").is_err());
    }

    #[test]
    fn the_health_says_degraded_without_a_remote() {
        let mut c = BridgeCounts::default();
        assert_eq!(c.health().0, ProcessState::Degraded);
        c.remotes = 1;
        c.dropped = DropCounts {
            wrong_type: u64::MAX,
            wrong_length: u64::MAX,
            schema_version: u64::MAX,
            invalid: u64::MAX,
            queue_full: u64::MAX,
        };
        c.exported = u64::MAX;
        c.imported = u64::MAX;
        c.remotes_lost = 3;
        let (state, text) = c.health();
        assert_eq!(state, ProcessState::Running);
        assert!(text.starts_with("remotes=1 lost=3 "), "{text}");
    }
}
