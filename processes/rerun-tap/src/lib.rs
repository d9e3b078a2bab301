//! rerun-tap: subscribes to every dexpipe stream and logs it to rerun, as an `.rrd` recording
//! or to a live viewer, each message's exact bytes beside what the viewer shows ([`raw`]); and
//! reads a recording back ([`recording`]) to replay it into a pipeline ([`replay`]) or
//! summarise the run ([`summary`]), the `dexpipe-recording` binary ([`cli`]). The only crate
//! that depends on the rerun SDK.
//!
//! Every message is logged at its own time: the `stamp` timeline holds the message's
//! `header.stamp_ns` (`CLOCK_MONOTONIC`, so streams of all processes line up) and the `seq`
//! timeline its sequence number. Entity paths:
//!
//! | stream | entity | archetype |
//! |---|---|---|
//! | `camera/frame` | `camera/image` | Image (grey), at most `image_rate_hz` |
//! | `vision/contour` | `camera/image/contour` | LineStrips2D over the image, px |
//! | `vision/contour` | `vision/area_px2`, `vision/principal_axis_rad` | Scalars |
//! | `grasp/tracked` | `camera/image/grasp` | Points2D over the image, px |
//! | `grasp/tracked` | `verdict/tracker` (1 synthesised, 2 translated, 3 lost), `verdict/tracker_failed_criteria` | Scalars, beside `verdict/plant` |
//! | `grasp/plan` | `object/contacts` | Points2D, object plane, m |
//! | `grasp/plan` | `object/boundary`, `object/regrasp_path` (one strip per finger) | LineStrips2D, object plane, m |
//! | `grasp/plan` | `grasp/grid` | Image: the force-closure grid I_k of the start grasp's first contact |
//! | `grasp/plan` | `grasp/plan/step`, `grasp/plan/quality` | Scalars |
//! | `force/setpoint` | `force/contacts_n` (normal, t1, t2 per contact), `force/norm_n`, `force/iterations`, `force/solve_us` | Scalars |
//! | `control/command` | `control/actuator_force_n` (one per finger), `control/phase` | Scalars |
//! | `plant/state` | `plant/position_m`, `plant/velocity_m_per_s`, `plant/force_n`, `plant/tangential_force_n`, `plant/sliding` (one per finger), `plant/object_pose` (x m, y m, theta rad), `plant/max_displacement_m` (m, rad) | Scalars |
//! | `plant/state` | `verdict/plant` (0 free, 1 held, 2 slipping, 3 dropped) | Scalars, beside `verdict/tracker` |
//! | `plant/state` | `plant/phase_portrait` (one strip per finger: position mm, velocity mm/s, the last 2 s, every 20th state) | LineStrips2D ([`phase_portrait`]) |
//! | `health/<p>` | `health/<p>/msgs_in`, `msgs_out`, `invalid_in`, `missed_in`, `latency_us`, `cycle_us` | Scalars |
//! | status changes | `log/<source>` | TextLog |
//! | every stream | `raw/<service>` (`raw/camera/frame` at `image_rate_hz` only), static `raw` | Blob `bytes`: the message's exact bytes; Scalars `schema_version` and, once closed, `messages_logged` ([`raw`]) |
//!
//! The Scalars and the raw bytes of the message streams are buffered as columns and sent one
//! chunk per entity and period ([`columns`]); the file is written by [`mod@file`], which keeps
//! rerun's footer only for a short run. A recording starts with the layout of [`blueprint`].
//! `--record FILE --connect URL` writes the file and streams to a viewer at once ([`viewer`]).
//!
//! Adding a stream is one line in [`Tap::subscribe_all`] plus its [`Tapped`] impl.

pub mod blueprint;
pub mod cli;
pub mod columns;
pub mod discovery;
pub mod file;
pub mod heap;
pub mod phase_portrait;
pub mod raw;
pub mod recording;
pub mod replay;
pub mod summary;
pub mod viewer;

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::time::{Duration, Instant};

use dexpipe_runtime::*;
use dexpipe_world::InvalidSetting;
use ipc_types::*;
use re_sdk::RecordingStream;
use re_sdk_types::archetypes;

/// Settings of the tap (`[processes.rerun-tap.settings]`).
#[derive(Debug, Clone, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TapSettings {
    /// Most camera images logged per second (0 logs none); contours are always logged.
    pub image_rate_hz: f64,
    /// How long rows are batched into one chunk when recording to a file, s: the time series
    /// (scalars and raw bytes, buffered by the tap as columns) and the other rows (batched
    /// by rerun). Fewer, larger chunks make a smaller file (each chunk carries its schema); a
    /// live viewer always gets low-latency batching instead (the series every 0.1 s).
    pub file_batch_s: f64,
    /// The recording keeps rerun's end-of-file manifest (the footer `rerun rrd verify` checks
    /// and random access uses) for this many chunks at most; past them it is dropped, so that
    /// the tap's memory stays flat in a long run (rerun keeps the manifest in memory until the
    /// file closes). 0: never a footer.
    pub footer_max_chunks: u64,
    /// Application id of the recording.
    pub application_id: String,
}

impl Default for TapSettings {
    fn default() -> Self {
        Self {
            image_rate_hz: 5.0,
            file_batch_s: 5.0,
            footer_max_chunks: 2048,
            application_id: "dexpipe".into(),
        }
    }
}

impl TapSettings {
    /// Checks the values.
    pub fn validate(&self) -> Result<(), InvalidSetting> {
        if !(self.image_rate_hz.is_finite() && self.image_rate_hz >= 0.0) {
            return Err(InvalidSetting::new(
                "image_rate_hz",
                "expected a non-negative number",
            ));
        }
        if !(self.file_batch_s.is_finite() && self.file_batch_s > 0.0 && self.file_batch_s <= 60.0)
        {
            return Err(InvalidSetting::new(
                "file_batch_s",
                "expected seconds in (0, 60]",
            ));
        }
        if self.footer_max_chunks > 1_000_000 {
            return Err(InvalidSetting::new(
                "footer_max_chunks",
                "expected a count in 0..=1000000",
            ));
        }
        if self.application_id.is_empty() {
            return Err(InvalidSetting::new("application_id", "expected a name"));
        }
        Ok(())
    }
}

/// The process name: its node name and its heartbeat service `health/rerun-tap`.
pub const PROCESS_NAME: &str = "rerun-tap";

/// Where the recording goes.
#[derive(Debug, Clone)]
pub enum Sink {
    /// An `.rrd` file.
    File(RecordTo),
    /// A live viewer at this gRPC URL (e.g. `rerun+http://127.0.0.1:9876/proxy`).
    Viewer(String),
    /// Both at once (rerun's multiple sinks): the file is written whether or not the viewer
    /// is there.
    FileAndViewer(RecordTo, String),
}

impl std::fmt::Display for Sink {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let file = |f: &mut std::fmt::Formatter<'_>, to: &RecordTo| {
            let how = if to.append {
                "continuing"
            } else {
                "recording to"
            };
            write!(f, "{how} {}", to.path.display())
        };
        match self {
            Sink::File(to) => file(f, to),
            Sink::Viewer(url) => write!(f, "streaming to the viewer at {url}"),
            Sink::FileAndViewer(to, url) => {
                file(f, to)?;
                write!(f, " and streaming to the viewer at {url}")
            }
        }
    }
}

/// The recording file, and whether it is started or continued.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RecordTo {
    /// The `.rrd` file.
    pub path: PathBuf,
    /// Continue the recording already there (a restarted recorder) rather than start it over
    /// ([`file::RecordingFile::continue_after`]).
    pub append: bool,
}

/// The tap's own command-line arguments: a file, a viewer or both.
#[derive(Debug, Clone, clap::Args)]
#[group(required = true, multiple = true)]
pub struct SinkArgs {
    /// Write an .rrd recording to FILE.
    #[arg(long, value_name = "FILE")]
    pub record: Option<PathBuf>,
    /// Continue the recording in --record's FILE after its last whole message instead of
    /// starting it over: what the supervisor passes to a restarted recorder, so that a run's
    /// recording keeps what was recorded before the restart (a missing FILE is started).
    #[arg(long, requires = "record")]
    pub append: bool,
    /// Stream to a live viewer (default URL of `rerun`'s viewer when given without a value);
    /// at that default, when none listens, one is started (`rerun` on PATH) where possible.
    #[arg(long, value_name = "URL", num_args = 0..=1, default_missing_value = "rerun+http://127.0.0.1:9876/proxy")]
    pub connect: Option<String>,
}

impl SinkArgs {
    /// The sinks the arguments name (clap guarantees at least one).
    pub fn sink(&self) -> Sink {
        let file = |path: &PathBuf| RecordTo {
            path: path.clone(),
            append: self.append,
        };
        match (&self.record, &self.connect) {
            (Some(path), Some(url)) => Sink::FileAndViewer(file(path), url.clone()),
            (Some(path), None) => Sink::File(file(path)),
            (None, url) => Sink::Viewer(url.clone().unwrap_or_default()),
        }
    }
}

/// The proxy endpoint of a viewer URL, and for the local viewer's default port a viewer
/// listening there: one is started when none listens (re_sdk's spawn, the `rerun` executable
/// on PATH). A viewer that cannot be started
/// (none installed, no display) is a warning, not an error: the stream goes on buffering for
/// one that comes later, and a file sink beside it is written regardless.
fn viewer_endpoint(url: &str) -> Result<re_sdk::external::re_uri::ProxyUri, TapError> {
    use re_sdk::external::re_uri::RedapUri;
    let uri = match url.parse::<RedapUri>() {
        Ok(RedapUri::Proxy(uri)) => uri,
        Ok(_) => {
            return Err(TapError::Rerun(format!(
                "--connect {url}: not a viewer's proxy URL (rerun+http://HOST:PORT/proxy)"
            )))
        }
        Err(err) => return Err(TapError::Rerun(format!("--connect {url}: {err}"))),
    };
    // Only the local viewer's own port: a viewer elsewhere is someone else's to start.
    let local = matches!(
        uri.origin.host.to_string().as_str(),
        "127.0.0.1" | "localhost"
    );
    if local && uri.origin.port == re_sdk::DEFAULT_SERVER_PORT {
        let options = re_sdk::SpawnOptions {
            port: uri.origin.port,
            wait_for_bind: false,
            ..re_sdk::SpawnOptions::default()
        };
        if let Err(err) = re_sdk::spawn(&options) {
            log::warn!("no viewer at {url}, and none could be started: {err}");
        }
    }
    Ok(uri)
}

/// Why the tap failed.
#[derive(Debug, thiserror::Error)]
pub enum TapError {
    /// Bad settings.
    #[error("invalid settings: {0}")]
    Settings(#[from] InvalidSetting),
    /// The recording could not be opened or written.
    #[error("rerun: {0}")]
    Rerun(String),
    /// The transport failed.
    #[error(transparent)]
    Transport(#[from] TransportError),
}

/// A message the tap knows how to log.
pub trait Tapped: Message {
    /// Logs the message; the time cursor is already at the message's stamp and seq.
    fn log_to(&self, tap: &mut TapState) -> Result<(), re_sdk::RecordingStreamError>;
}

/// What the tap remembers between messages (for text logs on change, image rate), and the
/// time series it has not yet sent.
#[derive(Debug)]
pub struct TapState {
    rec: RecordingStream,
    last_text: BTreeMap<String, String>,
    logged: u64,
    portraits: phase_portrait::PhasePortraits,
    columns: columns::Columns,
    /// The message being logged's place on the timelines.
    now: columns::RowTime,
    /// How often the buffered series are sent.
    flush_period: Duration,
}

impl TapState {
    fn new(rec: RecordingStream, flush_period: Duration) -> Self {
        Self {
            rec,
            last_text: BTreeMap::new(),
            logged: 0,
            portraits: phase_portrait::PhasePortraits::default(),
            columns: columns::Columns::default(),
            now: columns::RowTime::default(),
            flush_period,
        }
    }

    /// Puts the time cursor (of rows logged directly and of buffered ones) at `header`'s
    /// stamp and sequence number.
    fn set_time(&mut self, header: &MsgHeader) {
        self.rec
            .set_time("stamp", Duration::from_nanos(header.stamp_ns));
        self.rec.set_time_sequence("seq", header.seq as i64);
        self.now = columns::RowTime {
            stamp_ns: i64::try_from(header.stamp_ns).unwrap_or(i64::MAX),
            seq: header.seq as i64,
        };
    }

    fn text_on_change(
        &mut self,
        source: &str,
        text: String,
        level: &str,
    ) -> Result<(), re_sdk::RecordingStreamError> {
        if self.last_text.get(source) != Some(&text) {
            self.rec.log(
                format!("log/{source}"),
                &archetypes::TextLog::new(text.as_str()).with_level(level),
            )?;
            self.last_text.insert(source.to_string(), text);
        }
        Ok(())
    }

    /// A `Scalars` row on `path` at the current message's time (buffered, sent as columns).
    fn scalars(
        &mut self,
        path: &str,
        values: impl IntoIterator<Item = f64>,
    ) -> Result<(), re_sdk::RecordingStreamError> {
        self.columns.push_scalars(&self.rec, path, self.now, values)
    }

    /// The current message's exact bytes on `raw_entity` (buffered, sent as columns).
    fn raw_bytes(
        &mut self,
        raw_entity: &str,
        bytes: Vec<u8>,
    ) -> Result<(), re_sdk::RecordingStreamError> {
        self.columns
            .push_blob(&self.rec, raw_entity, raw::BYTES_FIELD, self.now, bytes)
    }
}

impl Tapped for Contour {
    fn log_to(&self, tap: &mut TapState) -> Result<(), re_sdk::RecordingStreamError> {
        let strip: Vec<[f32; 2]> = self
            .points()
            .iter()
            .chain(self.points().first())
            .copied()
            .collect();
        tap.rec.log(
            "camera/image/contour",
            &archetypes::LineStrips2D::new([strip]),
        )?;
        tap.scalars("vision/area_px2", [self.area_px2])?;
        tap.scalars("vision/principal_axis_rad", [self.principal_axis_rad])?;
        let status = ContourStatus::from_wire(self.status).map_or("?", |s| s.name());
        tap.text_on_change("contour-extraction", format!("contour: {status}"), "INFO")
    }
}

impl Tapped for TrackedGrasp {
    fn log_to(&self, tap: &mut TapState) -> Result<(), re_sdk::RecordingStreamError> {
        let n = (self.num_points as usize).min(MAX_CONTACTS);
        let points = self.image_points_px[..n]
            .iter()
            .map(|p| [p[0] as f32, p[1] as f32]);
        tap.rec.log(
            "camera/image/grasp",
            &archetypes::Points2D::new(points).with_radii([4.0]),
        )?;
        // The tracker's analysis beside the plant's verdict (`verdict/plant`).
        tap.scalars("verdict/tracker", [f64::from(self.status)])?;
        tap.scalars(
            "verdict/tracker_failed_criteria",
            [f64::from(self.failed_criteria)],
        )?;
        let status = TrackStatus::from_wire(self.status).map_or("?", |s| s.name());
        let method = TrackMethod::from_wire(self.method).map_or("?", |s| s.name());
        let level = if self.status == TrackStatus::Lost.to_wire() {
            "WARN"
        } else {
            "INFO"
        };
        let kind = GraspType::from_wire(self.grasp_type).map_or("?", |k| k.name());
        tap.text_on_change(
            "grasp-tracker",
            format!("grasp {status} ({method}, {kind})"),
            level,
        )
    }
}

impl Tapped for GraspPlan {
    fn log_to(&self, tap: &mut TapState) -> Result<(), re_sdk::RecordingStreamError> {
        let n = (self.num_contacts as usize).min(MAX_CONTACTS);
        let points = self.contacts[..n]
            .iter()
            .map(|c| [c.position_m[0] as f32, c.position_m[1] as f32]);
        tap.rec
            .log("object/contacts", &archetypes::Points2D::new(points))?;
        let nb = (self.num_boundary as usize).min(MAX_BOUNDARY_POINTS);
        if nb > 0 {
            // The object, and each finger's path over the regrasp sequence (thesis Fig. 1.5).
            let boundary = &self.boundary_m[..nb];
            let outline: Vec<[f32; 2]> = boundary.iter().chain(boundary.first()).copied().collect();
            tap.rec
                .log("object/boundary", &archetypes::LineStrips2D::new([outline]))?;
            let steps = &self.steps[..(self.num_steps as usize).min(MAX_REGRASP_STEPS)];
            let at = |i: u32| boundary.get(i as usize).copied().unwrap_or([0.0, 0.0]);
            let paths: Vec<Vec<[f32; 2]>> = (0..3)
                .map(|f| {
                    std::iter::once(self.start[f])
                        .chain(steps.iter().map(|s| s.contacts[f]))
                        .map(at)
                        .collect()
                })
                .collect();
            tap.rec
                .log("object/regrasp_path", &archetypes::LineStrips2D::new(paths))?;
            // The grid I_k of the fixed contact (thesis Fig. 1.4b): white where force closure.
            let mut grid = Vec::with_capacity(nb * nb);
            for i in 0..nb {
                for j in 0..nb {
                    grid.push(if self.grid_bit(i, j) { 255u8 } else { 0 });
                }
            }
            tap.rec.log(
                "grasp/grid",
                &archetypes::Image::from_l8(grid, [nb as u32, nb as u32]),
            )?;
        }
        tap.scalars("grasp/plan/step", [self.current_step as f64])?;
        tap.scalars("grasp/plan/quality", [self.quality])?;
        let status = PlanStatus::from_wire(self.status).map_or("?", |s| s.name());
        let contacts: Vec<u32> = self.contacts[..n]
            .iter()
            .map(|c| c.boundary_index)
            .collect();
        tap.text_on_change(
            "grasp-planner",
            format!(
                "plan {status}: contacts {contacts:?}, step {}/{}",
                self.current_step, self.num_steps
            ),
            "INFO",
        )
    }
}

impl Tapped for ForceSetpoint {
    fn log_to(&self, tap: &mut TapState) -> Result<(), re_sdk::RecordingStreamError> {
        let n = (self.num_contacts as usize).min(MAX_CONTACTS);
        tap.scalars(
            "force/contacts_n",
            self.forces_n[..n].iter().flatten().copied(),
        )?;
        tap.scalars("force/norm_n", [self.norm_n])?;
        tap.scalars("force/iterations", [self.iterations as f64])?;
        tap.scalars("force/solve_us", [self.solve_ns as f64 / 1e3])?;
        let status = AllocationStatus::from_wire(self.status).map_or("?", |s| s.name());
        let level = if self.status == AllocationStatus::Optimal.to_wire() {
            "INFO"
        } else {
            "WARN"
        };
        tap.text_on_change("force-allocator", format!("allocation {status}"), level)
    }
}

impl Tapped for ControlCommand {
    fn log_to(&self, tap: &mut TapState) -> Result<(), re_sdk::RecordingStreamError> {
        let n = (self.num_fingers as usize).min(MAX_FINGERS);
        tap.scalars(
            "control/actuator_force_n",
            self.fingers[..n].iter().map(|f| f.actuator_force_n),
        )?;
        tap.scalars("control/phase", [self.phase as f64])?;
        let phase = TaskPhase::from_wire(self.phase).map_or("?", |s| s.name());
        let status = CommandStatus::from_wire(self.status).map_or("?", |s| s.name());
        let level = if self.status == CommandStatus::Ok.to_wire() {
            "INFO"
        } else {
            "WARN"
        };
        tap.text_on_change(
            "contact-controller",
            format!("phase {phase}, {status}"),
            level,
        )
    }
}

impl Tapped for PlantState {
    fn log_to(&self, tap: &mut TapState) -> Result<(), re_sdk::RecordingStreamError> {
        if let Some(strips) = tap.portraits.push(self) {
            tap.rec.log(
                blueprint::PHASE_PORTRAIT,
                &archetypes::LineStrips2D::new(strips),
            )?;
        }
        let fingers = &self.fingers[..(self.num_fingers as usize).min(MAX_FINGERS)];
        tap.scalars("plant/position_m", fingers.iter().map(|f| f.position_m))?;
        tap.scalars(
            "plant/velocity_m_per_s",
            fingers.iter().map(|f| f.velocity_m_per_s),
        )?;
        tap.scalars("plant/force_n", fingers.iter().map(|f| f.force_n))?;
        tap.scalars(
            "plant/tangential_force_n",
            fingers.iter().map(|f| f.tangential_force_n),
        )?;
        tap.scalars(
            "plant/sliding",
            fingers.iter().map(|f| f64::from(f.sliding)),
        )?;
        let m = &self.world_from_object;
        tap.scalars(
            "plant/object_pose",
            [m[0][3], m[1][3], m[1][0].atan2(m[0][0])],
        )?;
        tap.scalars(
            "plant/max_displacement_m",
            [self.max_displacement_m, self.max_rotation_rad],
        )?;
        tap.scalars("verdict/plant", [f64::from(self.object_status)])?;
        let object = ObjectStatus::from_wire(self.object_status).map_or("?", |s| s.name());
        let status = PlantStatus::from_wire(self.status).map_or("?", |s| s.name());
        let level = if self.status == PlantStatus::Ok.to_wire() {
            "INFO"
        } else {
            "WARN"
        };
        tap.text_on_change("plant", format!("plant {status}, object {object}"), level)
    }
}

impl Tapped for Health {
    fn log_to(&self, tap: &mut TapState) -> Result<(), re_sdk::RecordingStreamError> {
        let p = self.process_name().to_string();
        for (name, value) in [
            ("msgs_in", self.msgs_in as f64),
            ("msgs_out", self.msgs_out as f64),
            ("invalid_in", self.invalid_in as f64),
            ("missed_in", self.missed_in as f64),
            ("latency_us", self.last_latency_ns as f64 / 1e3),
            ("cycle_us", self.last_cycle_ns as f64 / 1e3),
        ] {
            tap.scalars(&format!("health/{p}/{name}"), [value])?;
        }
        let state = ProcessState::from_wire(self.state).unwrap_or(ProcessState::Running);
        let level = match state {
            ProcessState::Degraded => "WARN",
            ProcessState::Fault => "ERROR",
            _ => "INFO",
        };
        tap.text_on_change(&p, format!("{state}: {}", self.status()), level)
    }
}

/// Counts of what the tap took off shared memory, per stream.
#[derive(Debug, Default, Clone)]
pub struct TapCounts {
    /// Messages handed to the writer per service name.
    pub per_stream: BTreeMap<String, u64>,
    /// Frames received but not logged (image rate limit).
    pub frames_skipped: u64,
    /// Messages dropped because the writer's queue was full (also counted as missed in the
    /// tap's heartbeat).
    pub dropped_queue_full: u64,
    /// Per service name, messages its subscriber missed (sequence gaps: published, never
    /// received; counted as missed in the tap's heartbeat), where any were (set at the end).
    pub missed: BTreeMap<String, u64>,
}

/// One message taken off shared memory, to be logged by the writer thread.
type Job = Box<dyn FnOnce(&mut TapState) -> Result<(), re_sdk::RecordingStreamError> + Send>;

/// Most messages waiting for the writer: about two seconds of the default pipeline (three
/// 1 kHz streams and the slower ones). When the writer falls further behind, new messages
/// are dropped, counted and logged, and the loop that receives them and beats never waits.
pub const WRITE_QUEUE_CAPACITY: usize = 8192;
/// Most often a full writer queue is logged.
const DROP_LOG_PERIOD: Duration = Duration::from_secs(1);
/// How often a tap with a live viewer sends its buffered time series (a file alone sends
/// them every `file_batch_s`): the viewer's latency on those streams.
const VIEWER_FLUSH_PERIOD: Duration = Duration::from_millis(100);

/// The writer thread: logs the messages of its queue to rerun (serialising, batching and
/// writing happen there and in rerun's own threads), off the thread that receives and beats.
struct Writer {
    jobs: Option<crossbeam::channel::Sender<Job>>,
    thread: Option<std::thread::JoinHandle<Result<u64, TapError>>>,
    counters: std::sync::Arc<Counters>,
    last_drop_log: Option<(Instant, u64)>,
}

impl Writer {
    fn start(state: TapState, counters: std::sync::Arc<Counters>) -> Result<Self, TapError> {
        let (jobs, queue) = crossbeam::channel::bounded::<Job>(WRITE_QUEUE_CAPACITY);
        let thread = std::thread::Builder::new()
            .name("rerun-writer".into())
            .spawn(move || write_all(state, &queue))
            .map_err(|err| TapError::Rerun(format!("cannot start the writer thread: {err}")))?;
        Ok(Self {
            jobs: Some(jobs),
            thread: Some(thread),
            counters,
            last_drop_log: None,
        })
    }

    /// Queues `job`; when the queue is full, drops it, counts it and logs (at most once per
    /// [`DROP_LOG_PERIOD`]). Fails only when the writer has stopped (its error).
    fn send(&mut self, job: Job, counts: &mut TapCounts) -> Result<bool, TapError> {
        let Some(jobs) = &self.jobs else {
            return Err(TapError::Rerun("the writer was stopped".into()));
        };
        match jobs.try_send(job) {
            Ok(()) => Ok(true),
            Err(crossbeam::channel::TrySendError::Full(_)) => {
                counts.dropped_queue_full += 1;
                self.counters.dropped_in(1);
                let now = Instant::now();
                let logged = self.last_drop_log.map_or(0, |(_, n)| n);
                if self
                    .last_drop_log
                    .is_none_or(|(at, _)| now.duration_since(at) >= DROP_LOG_PERIOD)
                {
                    log::warn!(
                        "the rerun writer is behind (its queue of {WRITE_QUEUE_CAPACITY} is \
                         full): {} messages dropped since the last report, {} in all",
                        counts.dropped_queue_full - logged,
                        counts.dropped_queue_full
                    );
                    self.last_drop_log = Some((now, counts.dropped_queue_full));
                }
                Ok(false)
            }
            Err(crossbeam::channel::TrySendError::Disconnected(_)) => Err(self
                .finish()
                .err()
                .unwrap_or_else(|| TapError::Rerun("the writer stopped".into()))),
        }
    }

    /// Closes the queue and waits for the writer to log what is in it and flush it; the
    /// number of messages it logged.
    fn finish(&mut self) -> Result<u64, TapError> {
        self.jobs = None;
        let Some(thread) = self.thread.take() else {
            return Err(TapError::Rerun("the writer was stopped".into()));
        };
        thread
            .join()
            .map_err(|_| TapError::Rerun("the writer thread panicked".into()))?
    }
}

impl Drop for Writer {
    /// On an error path (the tap not finished): the writer still logs what it was given and
    /// flushes before the process goes on to exit.
    fn drop(&mut self) {
        self.jobs = None;
        if let Some(thread) = self.thread.take() {
            if let Ok(Err(err)) = thread.join() {
                log::warn!("the rerun writer failed: {err}");
            }
        }
    }
}

/// The writer thread's loop: every queued message until the queue is closed, the buffered
/// series sent every flush period (and at the end), then a flush.
fn write_all(
    mut state: TapState,
    queue: &crossbeam::channel::Receiver<Job>,
) -> Result<u64, TapError> {
    let rerun = |err: re_sdk::RecordingStreamError| TapError::Rerun(err.to_string());
    let mut written = 0;
    let mut next_send = Instant::now() + state.flush_period;
    loop {
        match queue.recv_deadline(next_send) {
            Ok(job) => {
                job(&mut state).map_err(rerun)?;
                written += 1;
            }
            Err(crossbeam::channel::RecvTimeoutError::Timeout) => {}
            Err(crossbeam::channel::RecvTimeoutError::Disconnected) => break,
        }
        let now = Instant::now();
        if now >= next_send {
            state.columns.send_all(&state.rec).map_err(rerun)?;
            next_send = now + state.flush_period;
        }
    }
    state.columns.send_all(&state.rec).map_err(rerun)?;
    raw::log_end(&state.rec, written).map_err(rerun)?;
    state
        .rec
        .flush_with_timeout(FLUSH_TIMEOUT)
        .map_err(|err| TapError::Rerun(err.to_string()))?;
    Ok(written)
}

/// The tap: one subscriber per stream, one per discovered heartbeat service; what they
/// receive goes to the writer thread.
pub struct Tap<'t> {
    transport: &'t Transport,
    settings: TapSettings,
    frames: FrameSubscriber,
    streams: Vec<Box<dyn Drain + 't>>,
    health: BTreeMap<String, Subscriber<Health>>,
    last_image_stamp_ns: Option<u64>,
    writer: Writer,
    counts: TapCounts,
}

trait Drain {
    fn drain(&self, writer: &mut Writer, counts: &mut TapCounts) -> Result<(), TapError>;
    /// The stream's service name and the messages its subscriber missed (sequence gaps).
    fn missed(&self) -> (&'static str, u64);
}

struct Stream<T: Tapped>(Subscriber<T>);

impl<T: Tapped + Send> Drain for Stream<T> {
    fn drain(&self, writer: &mut Writer, counts: &mut TapCounts) -> Result<(), TapError> {
        drain_one(&self.0, T::SERVICE.name, writer, counts)
    }

    fn missed(&self) -> (&'static str, u64) {
        (T::SERVICE.name, self.0.missed_count())
    }
}

fn drain_one<T: Tapped + Send>(
    sub: &Subscriber<T>,
    service: &str,
    writer: &mut Writer,
    counts: &mut TapCounts,
) -> Result<(), TapError> {
    let mut n = 0;
    while let Some(received) = sub.receive() {
        // The exact bytes from the shared-memory sample (a typed copy need not keep padding).
        let bytes = raw::message_bytes(&*received).to_vec();
        let message: T = *received;
        drop(received);
        let raw_entity = raw::entity(service);
        let job: Job = Box::new(move |state: &mut TapState| {
            state.set_time(message.header());
            message.log_to(state)?;
            state.logged += 1;
            state.raw_bytes(&raw_entity, bytes)
        });
        if writer.send(job, counts)? {
            n += 1;
        }
    }
    if n > 0 {
        *counts.per_stream.entry(service.to_string()).or_default() += n;
    }
    Ok(())
}

impl<'t> Tap<'t> {
    /// Opens the recording, starts the writer thread and subscribes to every stream.
    pub fn new(
        transport: &'t Transport,
        settings: TapSettings,
        sink: &Sink,
    ) -> Result<Self, TapError> {
        settings.validate()?;
        let application_id = re_sdk::ApplicationId::try_new(settings.application_id.clone())
            .map_err(|err| InvalidSetting::new("application_id", err.to_string()))?;
        let mut builder = re_sdk::RecordingStreamBuilder::new(application_id);
        let rerun = |err: re_sdk::RecordingStreamError| TapError::Rerun(err.to_string());
        let file_batching = re_sdk::log::ChunkBatcherConfig {
            flush_tick: Duration::from_secs_f64(settings.file_batch_s),
            ..re_sdk::log::ChunkBatcherConfig::DEFAULT
        };
        let rec = match sink {
            Sink::Viewer(url) => {
                let uri = viewer_endpoint(url)?;
                builder.set_sinks((re_sdk::sink::GrpcSink::new(uri),))
            }
            Sink::File(to) | Sink::FileAndViewer(to, _) => {
                let file = if to.append {
                    let (file, id) = file::RecordingFile::continue_after(&to.path, file_batching)
                        .map_err(TapError::Rerun)?;
                    // The same recording, so that viewers and readers see one run.
                    if let Some(id) = id {
                        builder = builder.recording_id(id);
                    }
                    file
                } else {
                    file::RecordingFile::create(&to.path, file_batching, settings.footer_max_chunks)
                        .map_err(TapError::Rerun)?
                };
                let sink: Box<dyn re_sdk::sink::LogSink> = match sink {
                    Sink::FileAndViewer(_, url) => Box::new(viewer::FileAndViewerSink::new(
                        file,
                        viewer_endpoint(url)?,
                        file_batching,
                    )),
                    _ => Box::new(file),
                };
                builder
                    .batcher_config(file_batching)
                    .buffered()
                    .inspect(|rec| rec.set_sink(sink))
            }
        }
        .map_err(rerun)?;
        blueprint::send(&rec).map_err(rerun)?;
        raw::log_schema_version(&rec).map_err(rerun)?;
        let flush_period = match sink {
            Sink::File(_) => Duration::from_secs_f64(settings.file_batch_s),
            Sink::FileAndViewer(..) | Sink::Viewer(_) => VIEWER_FLUSH_PERIOD,
        };
        let state = TapState::new(rec, flush_period);
        let mut tap = Self {
            transport,
            settings,
            frames: transport.frame_subscriber()?.sampling(),
            streams: Vec::new(),
            health: BTreeMap::new(),
            last_image_stamp_ns: None,
            writer: Writer::start(state, transport.counters().clone())?,
            counts: TapCounts::default(),
        };
        tap.subscribe_all()?;
        Ok(tap)
    }

    /// One line per stream.
    fn subscribe_all(&mut self) -> Result<(), TapError> {
        self.subscribe::<Contour>()?;
        self.subscribe::<GraspPlan>()?;
        self.subscribe::<TrackedGrasp>()?;
        self.subscribe::<ForceSetpoint>()?;
        self.subscribe::<ControlCommand>()?;
        self.subscribe::<PlantState>()?;
        Ok(())
    }

    fn subscribe<T: Tapped + Send>(&mut self) -> Result<(), TapError> {
        let sub = self.transport.subscriber::<T>()?;
        self.streams.push(Box::new(Stream(sub)));
        Ok(())
    }

    /// Subscribes to the heartbeat services there are now (listing them takes tens of ms:
    /// the loop uses [`discovery::HealthDiscovery`] instead).
    pub fn discover_health(&mut self) -> Result<(), TapError> {
        for service in admin::list_services(self.transport.prefix())? {
            if service.pattern != "publish-subscribe" {
                continue;
            }
            if let Some(process) = service.name.strip_prefix(HEALTH_PREFIX) {
                self.subscribe_health(process)?;
            }
        }
        Ok(())
    }

    /// Subscribes to `process`'s heartbeats, unless already subscribed.
    pub fn subscribe_health(&mut self, process: &str) -> Result<(), TapError> {
        if !self.health.contains_key(process) {
            let sub = self.transport.health_subscriber(process)?;
            self.health.insert(process.to_string(), sub);
        }
        Ok(())
    }

    /// Hands everything waiting on every subscriber to the writer (never waits on it).
    pub fn drain(&mut self) -> Result<(), TapError> {
        self.drain_frames()?;
        for stream in &self.streams {
            stream.drain(&mut self.writer, &mut self.counts)?;
        }
        for (process, sub) in &self.health {
            let service = health_service_name(process);
            drain_one(sub, &service, &mut self.writer, &mut self.counts)?;
        }
        Ok(())
    }

    fn drain_frames(&mut self) -> Result<(), TapError> {
        let min_gap_ns = if self.settings.image_rate_hz > 0.0 {
            (1e9 / self.settings.image_rate_hz) as u64
        } else {
            u64::MAX
        };
        while let Some(frame) = self.frames.receive() {
            let header = frame.header();
            let due = self
                .last_image_stamp_ns
                .is_none_or(|last| header.header.stamp_ns.saturating_sub(last) >= min_gap_ns);
            if !due || self.settings.image_rate_hz == 0.0 {
                self.counts.frames_skipped += 1;
                continue;
            }
            self.last_image_stamp_ns = Some(header.header.stamp_ns);
            let (w, h, stride) = (
                header.width_px,
                header.height_px,
                header.stride_bytes as usize,
            );
            let mut pixels = Vec::with_capacity(w as usize * h as usize);
            for row in frame.pixels().chunks(stride).take(h as usize) {
                pixels.extend_from_slice(row.get(..w as usize).unwrap_or(row));
            }
            let bytes = raw::frame_bytes(header, frame.pixels());
            let frame_header = header.header;
            drop(frame);
            let job: Job = Box::new(move |state: &mut TapState| {
                state.set_time(&frame_header);
                state
                    .rec
                    .log("camera/image", &archetypes::Image::from_l8(pixels, [w, h]))?;
                state.logged += 1;
                raw::log_bytes(&state.rec, CAMERA_FRAME.name, bytes)
            });
            if self.writer.send(job, &mut self.counts)? {
                *self
                    .counts
                    .per_stream
                    .entry(CAMERA_FRAME.name.to_string())
                    .or_default() += 1;
            }
        }
        Ok(())
    }

    /// The wakeable sources, for the caller's [`Waiter`].
    pub fn frames(&self) -> &FrameSubscriber {
        &self.frames
    }

    /// What was taken off shared memory so far.
    pub fn counts(&self) -> &TapCounts {
        &self.counts
    }

    /// Hands what is waiting to the writer, then waits for it to log everything queued and
    /// flush it (giving up on the flush after [`FLUSH_TIMEOUT`]: a
    /// live viewer may be gone); the number of messages written.
    pub fn finish(mut self) -> Result<(TapCounts, u64), TapError> {
        self.drain()?;
        let streams = self.streams.iter().map(|s| s.missed());
        let health = self
            .health
            .iter()
            .map(|(process, sub)| (process.as_str(), sub.missed_count()));
        let frames = std::iter::once((CAMERA_FRAME.name, self.frames.missed_count()));
        for (stream, missed) in streams.chain(frames) {
            if missed > 0 {
                self.counts.missed.insert(stream.to_string(), missed);
            }
        }
        for (process, missed) in health {
            if missed > 0 {
                self.counts
                    .missed
                    .insert(format!("health/{process}"), missed);
            }
        }
        let written = self.writer.finish()?;
        Ok((self.counts, written))
    }
}

/// How often the tap drains its subscribers: it is a recorder, so it batches (10 ms keeps the
/// 1 kHz streams' 256-deep buffers far from overflowing) instead of waking per message.
const DRAIN_PERIOD: Duration = Duration::from_millis(10);
/// How often heartbeat services that appeared are subscribed to.
const DISCOVERY_PERIOD: Duration = Duration::from_secs(1);
/// Longest the final flush may take (well inside the supervisor's grace period).
const FLUSH_TIMEOUT: Duration = Duration::from_secs(2);

/// The process loop: records every stream into `sink` until SIGINT or SIGTERM, then hands
/// what is waiting to the writer and waits for it to close the recording. The loop only
/// moves messages from shared memory into the writer's queue, so a slow writer never delays
/// a heartbeat.
pub fn run(settings: TapSettings, sink: &Sink, transport: &Transport) -> Result<(), TapError> {
    let heartbeat = transport.heartbeat()?;
    let mut tap = Tap::new(transport, settings, sink)?;
    tap.discover_health()?;
    let discovery = discovery::HealthDiscovery::start(transport.prefix(), DISCOVERY_PERIOD)
        .map_err(|err| TapError::Rerun(format!("cannot start the discovery thread: {err}")))?;
    let waiter = Waiter::new()?;
    let drain = waiter.every(DRAIN_PERIOD)?;
    let discover = waiter.every(DISCOVERY_PERIOD)?;
    // A cycle is one drain of every subscriber; a late one only batches more.
    let cycles = transport.cycle_timer(None);
    let recording = || (ProcessState::Running, sink.to_string());
    let mut heartbeat = heartbeat.start(&waiter, recording())?;
    let mut woken = Woken::default();
    while waiter.wait(DISCOVERY_PERIOD, &mut woken)?.is_ok() {
        if woken.fired(&drain) {
            let cycle = cycles.start();
            tap.drain()?;
            cycle.finish();
        }
        if woken.fired(&discover) {
            for process in discovery.new_processes() {
                tap.subscribe_health(&process)?;
            }
        }
        heartbeat.report_if_due(&woken, recording)?;
    }
    heartbeat.last_beat("flushing the recording");
    let (counts, written) = tap.finish()?;
    log::info!(
        "recorded {:?} ({written} messages written); {} frames skipped by the image rate, {} \
         messages dropped as the writer's queue was full, not received {:?} (camera/frame is \
         sampled at the image rate, so frames skipped there are not losses)",
        counts.per_stream,
        counts.frames_skipped,
        counts.dropped_queue_full,
        counts.missed
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    //! The writer queue: a full queue is a counted drop, in the heartbeat's counters too.
    #![allow(clippy::unwrap_used)]

    use super::*;

    #[test]
    fn a_full_writer_queue_drops_counts_and_never_waits() {
        let (rec, _storage) = re_sdk::RecordingStreamBuilder::new("tap-test")
            .memory()
            .unwrap();
        let state = TapState::new(rec, Duration::from_millis(100));
        let counters = std::sync::Arc::new(Counters::default());
        let mut writer = Writer::start(state, counters.clone()).unwrap();
        let mut counts = TapCounts::default();
        // The first job holds the writer until released, once it has started.
        let (started_tx, started) = crossbeam::channel::bounded::<()>(1);
        let (release, release_rx) = crossbeam::channel::bounded::<()>(1);
        let hold: Job = Box::new(move |_| {
            started_tx.send(()).ok();
            release_rx.recv().ok();
            Ok(())
        });
        assert!(writer.send(hold, &mut counts).unwrap());
        started.recv_timeout(Duration::from_secs(10)).unwrap();
        // The queue takes its capacity, then drops (without waiting for the writer).
        let noop = || -> Job { Box::new(|_| Ok(())) };
        for _ in 0..WRITE_QUEUE_CAPACITY {
            assert!(writer.send(noop(), &mut counts).unwrap());
        }
        assert!(!writer.send(noop(), &mut counts).unwrap());
        assert!(!writer.send(noop(), &mut counts).unwrap());
        assert_eq!(counts.dropped_queue_full, 2);
        assert_eq!(counters.snapshot().missed_in, 2, "in the heartbeat");
        release.send(()).unwrap();
        assert_eq!(writer.finish().unwrap(), 1 + WRITE_QUEUE_CAPACITY as u64);
    }
}
