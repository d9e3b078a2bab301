//! The small transport layer every process uses: a node under the run's prefix, typed
//! publishers that loan, write in place, send and notify, typed subscribers woken through a
//! [`Waiter`] (an iceoryx2 WaitSet), the camera frame slice service, and the heartbeat.

use core::cell::{Cell, RefCell};
use core::marker::PhantomData;
use core::ops::Deref;
use core::time::Duration;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::Instant;

use iceoryx2::identifiers::UniquePublisherId;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher as IoxPublisher;
use iceoryx2::port::subscriber::Subscriber as IoxSubscriber;
use iceoryx2::prelude::*;
use iceoryx2::sample::Sample;
use iceoryx2::waitset::WaitSetRunResult;

use ipc_types::*;

/// The iceoryx2 service variant used across processes.
pub type Ipc = ipc::Service;

/// Environment variable through which the supervisor hands every child the run's prefix.
pub const PREFIX_ENV: &str = "DEXPIPE_PREFIX";
/// Prefix used when neither the command line nor the environment names one.
pub const DEFAULT_PREFIX: &str = "dexpipe_";

/// A transport failure: which operation, on which service, and iceoryx2's reason.
#[derive(Debug, thiserror::Error)]
pub enum TransportError {
    /// The prefix cannot be used as an iceoryx2 file name prefix.
    #[error("invalid iceoryx2 prefix {prefix:?}: {reason}")]
    Prefix { prefix: String, reason: String },
    /// The node could not be created.
    #[error("cannot create the iceoryx2 node of {process}: {reason}")]
    Node { process: String, reason: String },
    /// A service could not be opened or created (e.g. its QoS disagrees with the opener's).
    #[error("cannot open service {service}: {reason}")]
    Service { service: String, reason: String },
    /// A port could not be created.
    #[error("cannot create a {port} on {service}: {reason}")]
    Port {
        port: &'static str,
        service: String,
        reason: String,
    },
    /// A sample could not be loaned or sent.
    #[error("cannot publish on {service}: {reason}")]
    Send { service: String, reason: String },
    /// A frame is larger than the frame service was sized for.
    #[error("a frame of {bytes} bytes exceeds the {capacity} bytes the camera/frame publisher was sized for")]
    FrameTooLarge { bytes: usize, capacity: usize },
    /// The wait set failed.
    #[error("waiting failed: {reason}")]
    Wait { reason: String },
}

fn service_err(service: &str, err: impl core::fmt::Debug) -> TransportError {
    TransportError::Service {
        service: service.to_string(),
        reason: format!("{err:?}"),
    }
}

fn port_err(port: &'static str, service: &str, err: impl core::fmt::Debug) -> TransportError {
    TransportError::Port {
        port,
        service: service.to_string(),
        reason: format!("{err:?}"),
    }
}

fn send_err(service: &str, err: impl core::fmt::Debug) -> TransportError {
    TransportError::Send {
        service: service.to_string(),
        reason: format!("{err:?}"),
    }
}

/// `CLOCK_MONOTONIC` now, ns. The clock is system-wide, so stamps compare across processes.
pub fn monotonic_now_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime writes into the timespec we own; CLOCK_MONOTONIC always exists on
    // Linux.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

/// The counters a process reports in its heartbeat. Ports update them; [`Heartbeat`] reads.
#[derive(Debug, Default)]
pub struct Counters {
    msgs_in: AtomicU64,
    msgs_out: AtomicU64,
    invalid_in: AtomicU64,
    missed_in: AtomicU64,
    cycle_overruns: AtomicU64,
    last_latency_ns: AtomicU64,
    last_cycle_ns: AtomicU64,
}

/// A snapshot of [`Counters`].
#[derive(Debug, Default, Clone, Copy, PartialEq, Eq)]
pub struct CounterSnapshot {
    /// Messages received and accepted.
    pub msgs_in: u64,
    /// Messages published.
    pub msgs_out: u64,
    /// Messages dropped as invalid.
    pub invalid_in: u64,
    /// Messages missed (sequence gaps).
    pub missed_in: u64,
    /// Work cycles that overran their period.
    pub cycle_overruns: u64,
    /// Last end-to-end latency, ns.
    pub last_latency_ns: u64,
    /// Last work cycle duration, ns.
    pub last_cycle_ns: u64,
}

impl Counters {
    /// Records a cycle that overran its period.
    pub fn cycle_overrun(&self) {
        self.cycle_overruns.fetch_add(1, Ordering::Relaxed);
    }

    /// Records the duration of the last work cycle.
    pub fn set_last_cycle_ns(&self, ns: u64) {
        self.last_cycle_ns.store(ns, Ordering::Relaxed);
    }

    /// Reads every counter.
    pub fn snapshot(&self) -> CounterSnapshot {
        CounterSnapshot {
            msgs_in: self.msgs_in.load(Ordering::Relaxed),
            msgs_out: self.msgs_out.load(Ordering::Relaxed),
            invalid_in: self.invalid_in.load(Ordering::Relaxed),
            missed_in: self.missed_in.load(Ordering::Relaxed),
            cycle_overruns: self.cycle_overruns.load(Ordering::Relaxed),
            last_latency_ns: self.last_latency_ns.load(Ordering::Relaxed),
            last_cycle_ns: self.last_cycle_ns.load(Ordering::Relaxed),
        }
    }
}

/// One process's connection to a pipeline run: an iceoryx2 node under the run's prefix.
pub struct Transport {
    node: Node<Ipc>,
    process: String,
    prefix: String,
    counters: Arc<Counters>,
}

impl core::fmt::Debug for Transport {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Transport")
            .field("process", &self.process)
            .field("prefix", &self.prefix)
            .finish()
    }
}

/// The iceoryx2 configuration of a run with `prefix`: every shared-memory segment and every
/// file in the iceoryx2 root directory starts with it.
pub fn config_for_prefix(prefix: &str) -> Result<Config, TransportError> {
    quiet_iceoryx2_log();
    let mut config = Config::global_config().clone();
    config.global.prefix =
        FileName::new(prefix.as_bytes()).map_err(|err| TransportError::Prefix {
            prefix: prefix.to_string(),
            reason: format!("{err:?}"),
        })?;
    Ok(config)
}

/// iceoryx2 logs through its own logger; keep it to errors (it would warn on every start that
/// no iceoryx2 config file exists, which is expected) unless `IOX2_LOG_LEVEL` says otherwise.
pub(crate) fn quiet_iceoryx2_log() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| iceoryx2::prelude::set_log_level_from_env_or(LogLevel::Error));
}

/// The prefix named by [`PREFIX_ENV`], else [`DEFAULT_PREFIX`].
pub fn prefix_from_env() -> String {
    std::env::var(PREFIX_ENV).unwrap_or_else(|_| DEFAULT_PREFIX.to_string())
}

impl Transport {
    /// Opens the transport of `process` under `prefix`.
    pub fn open(process: &str, prefix: &str) -> Result<Self, TransportError> {
        let config = config_for_prefix(prefix)?;
        let node_err = |reason: String| TransportError::Node {
            process: process.to_string(),
            reason,
        };
        let name = NodeName::new(process).map_err(|err| node_err(format!("{err:?}")))?;
        let node = NodeBuilder::new()
            .name(&name)
            .config(&config)
            .signal_handling_mode(SignalHandlingMode::HandleTerminationRequests)
            .create::<Ipc>()
            .map_err(|err| node_err(format!("{err:?}")))?;
        Ok(Self {
            node,
            process: process.to_string(),
            prefix: prefix.to_string(),
            counters: Arc::default(),
        })
    }

    /// The process name.
    pub fn process(&self) -> &str {
        &self.process
    }

    /// The run's prefix.
    pub fn prefix(&self) -> &str {
        &self.prefix
    }

    /// The counters reported in this process's heartbeat.
    pub fn counters(&self) -> &Arc<Counters> {
        &self.counters
    }

    /// The underlying node, for inspection tools (service listing).
    pub fn node(&self) -> &Node<Ipc> {
        &self.node
    }

    /// Sleeps for `period`; false once SIGINT or SIGTERM has been received.
    pub fn sleep(&self, period: Duration) -> bool {
        self.node.wait(period).is_ok()
    }

    fn event_service(
        &self,
        def: &ServiceDef,
        name: &str,
    ) -> Result<iceoryx2::service::port_factory::event::PortFactory<Ipc>, TransportError> {
        let service_name = ServiceName::new(name).map_err(|err| service_err(name, err))?;
        self.node
            .service_builder(&service_name)
            .event()
            .max_notifiers(def.qos.max_publishers)
            .max_listeners(def.qos.max_subscribers)
            .max_nodes(def.qos.max_nodes)
            .open_or_create()
            .map_err(|err| service_err(name, err))
    }

    fn pubsub<T: Message>(
        &self,
        name: &str,
    ) -> Result<
        iceoryx2::service::port_factory::publish_subscribe::PortFactory<Ipc, T, ()>,
        TransportError,
    > {
        let qos = T::SERVICE.qos;
        let service_name = ServiceName::new(name).map_err(|err| service_err(name, err))?;
        self.node
            .service_builder(&service_name)
            .publish_subscribe::<T>()
            .history_size(qos.history)
            .subscriber_max_buffer_size(qos.subscriber_buffer)
            .max_publishers(qos.max_publishers)
            .max_subscribers(qos.max_subscribers)
            .max_nodes(qos.max_nodes)
            .enable_safe_overflow(qos.safe_overflow)
            .open_or_create()
            .map_err(|err| service_err(name, err))
    }

    /// A publisher on `T`'s service.
    pub fn publisher<T: Message>(&self) -> Result<Publisher<T>, TransportError> {
        self.publisher_on(T::SERVICE.name)
    }

    /// A publisher of `T` on the service `name` (heartbeats, test services).
    pub fn publisher_on<T: Message>(&self, name: &str) -> Result<Publisher<T>, TransportError> {
        let service = self.pubsub::<T>(name)?;
        let publisher = service
            .publisher_builder()
            .create()
            .map_err(|err| port_err("publisher", name, err))?;
        let notifier = self
            .event_service(&T::SERVICE, name)?
            .notifier_builder()
            .create()
            .map_err(|err| port_err("notifier", name, err))?;
        Ok(Publisher {
            publisher,
            notifier,
            seq: 0,
            service: name.to_string(),
            counters: self.counters.clone(),
        })
    }

    /// A subscriber on `T`'s service.
    pub fn subscriber<T: Message>(&self) -> Result<Subscriber<T>, TransportError> {
        self.subscriber_on(T::SERVICE.name)
    }

    /// A subscriber of `T` on the service `name`.
    pub fn subscriber_on<T: Message>(&self, name: &str) -> Result<Subscriber<T>, TransportError> {
        let service = self.pubsub::<T>(name)?;
        let subscriber = service
            .subscriber_builder()
            .create()
            .map_err(|err| port_err("subscriber", name, err))?;
        let listener = self
            .event_service(&T::SERVICE, name)?
            .listener_builder()
            .create()
            .map_err(|err| port_err("listener", name, err))?;
        Ok(Subscriber {
            subscriber,
            listener,
            checker: InputChecker::new(name, self.counters.clone()),
            _type: PhantomData,
        })
    }

    fn frame_service(
        &self,
    ) -> Result<
        iceoryx2::service::port_factory::publish_subscribe::PortFactory<Ipc, [u8], FrameHeader>,
        TransportError,
    > {
        let def = CAMERA_FRAME;
        let service_name = ServiceName::new(def.name).map_err(|err| service_err(def.name, err))?;
        self.node
            .service_builder(&service_name)
            .publish_subscribe::<[u8]>()
            .user_header::<FrameHeader>()
            .history_size(def.qos.history)
            .subscriber_max_buffer_size(def.qos.subscriber_buffer)
            .max_publishers(def.qos.max_publishers)
            .max_subscribers(def.qos.max_subscribers)
            .max_nodes(def.qos.max_nodes)
            .enable_safe_overflow(def.qos.safe_overflow)
            .open_or_create()
            .map_err(|err| service_err(def.name, err))
    }

    /// The `camera/frame` publisher, its shared memory statically allocated for frames of up
    /// to `max_frame_bytes` (the largest configured `stride * height`).
    pub fn frame_publisher(
        &self,
        max_frame_bytes: usize,
    ) -> Result<FramePublisher, TransportError> {
        let name = CAMERA_FRAME.name;
        let publisher = self
            .frame_service()?
            .publisher_builder()
            .initial_max_slice_len(max_frame_bytes)
            .allocation_strategy(AllocationStrategy::Static)
            .create()
            .map_err(|err| port_err("publisher", name, err))?;
        let notifier = self
            .event_service(&CAMERA_FRAME, name)?
            .notifier_builder()
            .create()
            .map_err(|err| port_err("notifier", name, err))?;
        Ok(FramePublisher {
            publisher,
            notifier,
            seq: 0,
            capacity: max_frame_bytes,
            counters: self.counters.clone(),
        })
    }

    /// The `camera/frame` subscriber.
    pub fn frame_subscriber(&self) -> Result<FrameSubscriber, TransportError> {
        let name = CAMERA_FRAME.name;
        let subscriber = self
            .frame_service()?
            .subscriber_builder()
            .create()
            .map_err(|err| port_err("subscriber", name, err))?;
        let listener = self
            .event_service(&CAMERA_FRAME, name)?
            .listener_builder()
            .create()
            .map_err(|err| port_err("listener", name, err))?;
        Ok(FrameSubscriber {
            subscriber,
            listener,
            checker: InputChecker::new(name, self.counters.clone()),
        })
    }

    /// This process's heartbeat publisher on `health/<process>`.
    pub fn heartbeat(&self) -> Result<Heartbeat, TransportError> {
        let publisher = self.publisher_on::<Health>(&health_service_name(&self.process))?;
        let mut process = [0u8; PROCESS_NAME_LEN];
        write_text(&mut process, &self.process);
        Ok(Heartbeat {
            publisher,
            counters: self.counters.clone(),
            process,
            state: ProcessState::Starting,
            status_text: String::new(),
        })
    }

    /// A subscriber on the heartbeat of `process`.
    pub fn health_subscriber(&self, process: &str) -> Result<Subscriber<Health>, TransportError> {
        self.subscriber_on(&health_service_name(process))
    }
}

/// A typed publisher: loans a sample in shared memory, zeroes it, lets the caller write the
/// message in place, stamps the header, sends, and notifies the paired event service.
pub struct Publisher<T: Message> {
    publisher: IoxPublisher<Ipc, T, ()>,
    notifier: Notifier<Ipc>,
    seq: u64,
    service: String,
    counters: Arc<Counters>,
}

impl<T: Message> Publisher<T> {
    /// Publishes one message written in place by `fill`. `origin_stamp_ns` is the stamp of the
    /// input the message was derived from (`None` for a source). Returns the message's `seq`.
    pub fn publish(
        &mut self,
        origin_stamp_ns: Option<u64>,
        fill: impl FnOnce(&mut T),
    ) -> Result<u64, TransportError> {
        let mut sample = self
            .publisher
            .loan_uninit()
            .map_err(|err| send_err(&self.service, err))?;
        // SAFETY: `Message` guarantees that all-zero bytes are a valid `T`, so after zeroing
        // the payload is initialised.
        let mut sample = unsafe {
            sample.payload_mut().as_mut_ptr().write_bytes(0, 1);
            sample.assume_init()
        };
        let message = sample.payload_mut();
        fill(message);
        self.seq += 1;
        let now = monotonic_now_ns();
        let header = message.header_mut();
        header.seq = self.seq;
        header.stamp_ns = now;
        header.origin_stamp_ns = origin_stamp_ns.unwrap_or(now).min(now);
        header.schema_version = SCHEMA_VERSION;
        sample.send().map_err(|err| send_err(&self.service, err))?;
        self.notifier
            .notify()
            .map_err(|err| send_err(&self.service, err))?;
        self.counters.msgs_out.fetch_add(1, Ordering::Relaxed);
        Ok(self.seq)
    }

    /// Sequence number of the last published message.
    pub fn last_seq(&self) -> u64 {
        self.seq
    }
}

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
struct InputChecker {
    service: String,
    counters: Arc<Counters>,
    /// Last seq seen per publisher (a restarted producer is a new publisher).
    last_seq: RefCell<Vec<(UniquePublisherId, u64)>>,
    invalid: Cell<u64>,
    missed: Cell<u64>,
    warn: BurstWarn,
}

impl InputChecker {
    const TRACKED_PUBLISHERS: usize = 8;

    fn new(service: &str, counters: Arc<Counters>) -> Self {
        Self {
            service: service.to_string(),
            counters,
            last_seq: RefCell::new(Vec::with_capacity(Self::TRACKED_PUBLISHERS)),
            invalid: Cell::new(0),
            missed: Cell::new(0),
            warn: BurstWarn::new(),
        }
    }

    /// Accepts or drops one message; true when accepted. Sequence bookkeeping comes first, so
    /// that a dropped invalid message is not also counted as missed.
    fn check(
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
                        self.counters.missed_in.fetch_add(gap, Ordering::Relaxed);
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
            self.counters.invalid_in.fetch_add(1, Ordering::Relaxed);
            self.warn.warn(&self.service, format_args!("{why}"));
            return false;
        }
        self.counters.msgs_in.fetch_add(1, Ordering::Relaxed);
        self.counters.last_latency_ns.store(
            header.stamp_ns.saturating_sub(header.origin_stamp_ns),
            Ordering::Relaxed,
        );
        true
    }
}

/// A message received in place in shared memory; dereferences to the message.
pub struct Received<T: Message> {
    sample: Sample<Ipc, T, ()>,
}

impl<T: Message> Deref for Received<T> {
    type Target = T;
    fn deref(&self) -> &T {
        self.sample.payload()
    }
}

/// Something a [`Waiter`] can wake on.
pub trait Wakeable {
    /// The listener of the paired event service.
    fn listener(&self) -> &Listener<Ipc>;
}

/// A typed subscriber. Every received message is validated; invalid ones are counted, logged
/// once per burst and dropped, and the subscriber carries on.
pub struct Subscriber<T: Message> {
    subscriber: IoxSubscriber<Ipc, T, ()>,
    listener: Listener<Ipc>,
    checker: InputChecker,
    _type: PhantomData<T>,
}

impl<T: Message> Wakeable for Subscriber<T> {
    fn listener(&self) -> &Listener<Ipc> {
        &self.listener
    }
}

impl<T: Message> Subscriber<T> {
    /// The next valid message, or `None` when none is waiting. Call it until `None` after a
    /// wake-up: the pending notifications are consumed here.
    pub fn receive(&self) -> Option<Received<T>> {
        loop {
            let sample = match self.subscriber.receive() {
                Ok(Some(sample)) => sample,
                Ok(None) => {
                    // Consume the notifications only once the buffer is empty, so that a
                    // sample that arrives afterwards wakes the waiter again.
                    let _ = self.listener.try_wait(|_| {});
                    return None;
                }
                Err(err) => {
                    self.checker.warn.warn(
                        &self.checker.service,
                        format_args!("receive failed: {err:?}"),
                    );
                    return None;
                }
            };
            let message = sample.payload();
            if self
                .checker
                .check(sample.origin(), message.header(), message.validate())
            {
                return Some(Received { sample });
            }
        }
    }

    /// The newest valid message waiting (older ones are consumed and counted as received).
    pub fn latest(&self) -> Option<Received<T>> {
        let mut newest = None;
        while let Some(message) = self.receive() {
            newest = Some(message);
        }
        newest
    }

    /// Messages dropped as invalid by this subscriber.
    pub fn invalid_count(&self) -> u64 {
        self.checker.invalid.get()
    }

    /// Messages missed (sequence gaps) by this subscriber.
    pub fn missed_count(&self) -> u64 {
        self.checker.missed.get()
    }
}

/// The camera frame publisher: the pixel slice is written straight into the loaned
/// shared-memory sample.
pub struct FramePublisher {
    publisher: IoxPublisher<Ipc, [u8], FrameHeader>,
    notifier: Notifier<Ipc>,
    seq: u64,
    capacity: usize,
    counters: Arc<Counters>,
}

impl FramePublisher {
    /// Publishes one frame: `header` describes it (its `header` field is stamped here), and
    /// `render` writes the `stride * height` pixel bytes in place into shared memory. Returns
    /// the frame's `seq`.
    pub fn publish(
        &mut self,
        header: FrameHeader,
        origin_stamp_ns: Option<u64>,
        render: impl FnOnce(&mut [u8]),
    ) -> Result<u64, TransportError> {
        let bytes = header.payload_len();
        if bytes > self.capacity {
            return Err(TransportError::FrameTooLarge {
                bytes,
                capacity: self.capacity,
            });
        }
        let name = CAMERA_FRAME.name;
        let sample = self
            .publisher
            .loan_slice_uninit(bytes)
            .map_err(|err| send_err(name, err))?;
        // SAFETY: the frame segment is shared memory that the OS zero-fills when it is created
        // and that only ever holds bytes written by earlier frames, so every byte of the slice
        // is initialised; `u8` has no invalid bit patterns. Skipping the zeroing keeps the
        // renderer the only writer of each pixel (no extra pass over a 2 MB frame).
        let mut sample = unsafe { sample.assume_init() };
        render(sample.payload_mut());
        // Stamped once the pixels are written: the stamp is the publish time.
        self.seq += 1;
        let now = monotonic_now_ns();
        let user_header = sample.user_header_mut();
        *user_header = header;
        user_header.header = MsgHeader {
            seq: self.seq,
            stamp_ns: now,
            origin_stamp_ns: origin_stamp_ns.unwrap_or(now).min(now),
            schema_version: SCHEMA_VERSION,
            reserved: 0,
        };
        sample.send().map_err(|err| send_err(name, err))?;
        self.notifier.notify().map_err(|err| send_err(name, err))?;
        self.counters.msgs_out.fetch_add(1, Ordering::Relaxed);
        Ok(self.seq)
    }

    /// The largest frame, in bytes, this publisher can carry.
    pub fn capacity(&self) -> usize {
        self.capacity
    }
}

/// A camera frame received in place in shared memory.
pub struct Frame {
    sample: Sample<Ipc, [u8], FrameHeader>,
}

impl Frame {
    /// The frame's description.
    pub fn header(&self) -> &FrameHeader {
        self.sample.user_header()
    }

    /// The pixel bytes, `stride * height`, borrowed from shared memory (no copy).
    pub fn pixels(&self) -> &[u8] {
        let len = self.header().payload_len();
        &self.sample.payload()[..len]
    }
}

/// The camera frame subscriber.
pub struct FrameSubscriber {
    subscriber: IoxSubscriber<Ipc, [u8], FrameHeader>,
    listener: Listener<Ipc>,
    checker: InputChecker,
}

impl Wakeable for FrameSubscriber {
    fn listener(&self) -> &Listener<Ipc> {
        &self.listener
    }
}

impl FrameSubscriber {
    /// The next valid frame, or `None`.
    pub fn receive(&self) -> Option<Frame> {
        loop {
            let sample = match self.subscriber.receive() {
                Ok(Some(sample)) => sample,
                Ok(None) => {
                    let _ = self.listener.try_wait(|_| {});
                    return None;
                }
                Err(err) => {
                    self.checker.warn.warn(
                        &self.checker.service,
                        format_args!("receive failed: {err:?}"),
                    );
                    return None;
                }
            };
            let header = sample.user_header();
            let valid = header.validate(sample.payload().len());
            if self.checker.check(sample.origin(), &header.header, valid) {
                return Some(Frame { sample });
            }
        }
    }

    /// The newest valid frame waiting; older ones are skipped (latest wins).
    pub fn latest(&self) -> Option<Frame> {
        let mut newest = None;
        while let Some(frame) = self.receive() {
            newest = Some(frame);
        }
        newest
    }

    /// Frames dropped as invalid.
    pub fn invalid_count(&self) -> u64 {
        self.checker.invalid.get()
    }
}

/// The heartbeat of a process, published on `health/<process>` every [`HEARTBEAT_PERIOD`].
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

/// Why a [`Waiter::wait`] returned without events.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stop {
    /// SIGINT or SIGTERM was received: shut down.
    Signal,
}

/// An attachment of a [`Waiter`]; ask [`Woken::fired`] whether it fired.
pub struct Attachment<'w, 'a> {
    // Field order matters: the guard (which detaches the timer's descriptor from the wait
    // set) is dropped before the timer it refers to.
    guard: WaitSetGuard<'w, 'a, Ipc>,
    /// The timer of an [`Waiter::every`] attachment, and the waiter that drains it.
    timer: Option<(Box<IntervalTimer>, &'w Waiter)>,
}

impl Drop for Attachment<'_, '_> {
    fn drop(&mut self) {
        if let Some((timer, waiter)) = &self.timer {
            let raw = timer.raw();
            waiter.timers.borrow_mut().retain(|(_, fd)| *fd != raw);
        }
    }
}

/// A periodic timer on `CLOCK_MONOTONIC`: a Linux timerfd firing on the absolute grid
/// `start + k * period`, attached to the wait set as a file descriptor.
///
/// iceoryx2 0.10's own `attach_interval` wakes through its epoll timeout, which it rounds up to
/// whole milliseconds: a 1 ms interval fired up to 1 ms late, and a 1 kHz loop on it ran at
/// about 930 Hz with a median period error of 130 us (`loop_timing` bench). A timerfd is a
/// kernel high-resolution timer, so the period holds.
#[derive(Debug)]
struct IntervalTimer {
    fd: FileDescriptor,
}

impl IntervalTimer {
    fn new(period: Duration) -> Result<Self, TransportError> {
        let err = |what: &str| TransportError::Wait {
            reason: format!("{what}: {}", std::io::Error::last_os_error()),
        };
        if period.is_zero() {
            return Err(TransportError::Wait {
                reason: "an interval of zero".into(),
            });
        }
        // SAFETY: timerfd_create has no memory effects; the result is checked.
        let raw = unsafe {
            libc::timerfd_create(
                libc::CLOCK_MONOTONIC,
                libc::TFD_NONBLOCK | libc::TFD_CLOEXEC,
            )
        };
        if raw < 0 {
            return Err(err("timerfd_create"));
        }
        // SAFETY: `raw` is a new descriptor that nothing else owns; FileDescriptor closes it.
        let fd = unsafe { FileDescriptor::new_unchecked(raw) };
        let mut now = libc::timespec {
            tv_sec: 0,
            tv_nsec: 0,
        };
        // SAFETY: writes the current time into `now`.
        if unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut now) } != 0 {
            return Err(err("clock_gettime"));
        }
        let timespec = |d: Duration| libc::timespec {
            tv_sec: d.as_secs() as libc::time_t,
            tv_nsec: libc::c_long::from(d.subsec_nanos() as i32),
        };
        let now = Duration::new(now.tv_sec as u64, now.tv_nsec as u32);
        let spec = libc::itimerspec {
            it_interval: timespec(period),
            it_value: timespec(now + period),
        };
        // SAFETY: `raw` is our timerfd; `spec` is a valid itimerspec; no old value is asked.
        let set = unsafe {
            libc::timerfd_settime(raw, libc::TFD_TIMER_ABSTIME, &spec, core::ptr::null_mut())
        };
        if set != 0 {
            return Err(err("timerfd_settime"));
        }
        Ok(Self { fd })
    }

    fn raw(&self) -> i32 {
        // SAFETY: only reads the descriptor's number; it stays owned by `self.fd`.
        unsafe { self.fd.native_handle() }
    }
}

/// Reads a fired timerfd's expiration count, so that it stops being readable until the next
/// expiration (the wait set's epoll is level-triggered).
fn drain_timer(raw: i32) {
    let mut expirations = [0u8; 8];
    // SAFETY: reads at most 8 bytes into a buffer of 8; a non-blocking descriptor with nothing
    // to read returns EAGAIN, which is fine.
    let _ = unsafe { libc::read(raw, expirations.as_mut_ptr().cast(), expirations.len()) };
}

impl FileDescriptorBased for IntervalTimer {
    fn file_descriptor(&self) -> &FileDescriptor {
        &self.fd
    }
}

impl SynchronousMultiplexing for IntervalTimer {}

/// The attachments that fired in one [`Waiter::wait`].
#[derive(Default)]
pub struct Woken {
    ids: Vec<WaitSetAttachmentId<Ipc>>,
}

impl Woken {
    /// True when `attachment` fired (a message arrived, or its interval elapsed).
    pub fn fired(&self, attachment: &Attachment<'_, '_>) -> bool {
        self.ids
            .iter()
            .any(|id| id.has_event_from(&attachment.guard))
    }

    /// True when nothing fired (the wait timed out).
    pub fn is_empty(&self) -> bool {
        self.ids.is_empty()
    }
}

/// Event-driven waiting on subscribers and intervals (an iceoryx2 WaitSet); ends on SIGINT or
/// SIGTERM.
pub struct Waiter {
    waitset: WaitSet<Ipc>,
    /// The timers of [`Waiter::every`] attachments, drained when they fire.
    timers: RefCell<Vec<(WaitSetAttachmentId<Ipc>, i32)>>,
}

impl Waiter {
    /// A waiter that handles SIGINT and SIGTERM.
    pub fn new() -> Result<Self, TransportError> {
        let waitset = WaitSetBuilder::new()
            .signal_handling_mode(SignalHandlingMode::HandleTerminationRequests)
            .create::<Ipc>()
            .map_err(|err| TransportError::Wait {
                reason: format!("{err:?}"),
            })?;
        Ok(Self {
            waitset,
            timers: RefCell::new(Vec::new()),
        })
    }

    /// Wakes when `source` receives a message.
    pub fn attach<'w, 'a>(
        &'w self,
        source: &'a impl Wakeable,
    ) -> Result<Attachment<'w, 'a>, TransportError> {
        let guard = self
            .waitset
            .attach_notification(source.listener())
            .map_err(|err| TransportError::Wait {
                reason: format!("{err:?}"),
            })?;
        Ok(Attachment { guard, timer: None })
    }

    /// Wakes every `period`, on a fixed grid from now (a late wake-up does not shift the
    /// next one), to the precision of the kernel's high-resolution timers.
    pub fn every(&self, period: Duration) -> Result<Attachment<'_, 'static>, TransportError> {
        let timer = Box::new(IntervalTimer::new(period)?);
        // SAFETY: the reference outlives its use: the guard that holds it is dropped before
        // the boxed timer (field order of `Attachment`), the box is never moved out or
        // replaced, and moving the `Attachment` does not move the timer's heap allocation.
        let timer_ref: &'static IntervalTimer = unsafe { &*core::ptr::from_ref(timer.as_ref()) };
        let guard =
            self.waitset
                .attach_notification(timer_ref)
                .map_err(|err| TransportError::Wait {
                    reason: format!("{err:?}"),
                })?;
        self.timers
            .borrow_mut()
            .push((WaitSetAttachmentId::from_guard(&guard), timer.raw()));
        Ok(Attachment {
            guard,
            timer: Some((timer, self)),
        })
    }

    /// Waits until an attachment fires or `timeout` passes, and records what fired in `woken`.
    /// `Err(Stop::Signal)` once a termination signal was received.
    pub fn wait(
        &self,
        timeout: Duration,
        woken: &mut Woken,
    ) -> Result<Result<(), Stop>, TransportError> {
        woken.ids.clear();
        let timers = self.timers.borrow();
        let result = self
            .waitset
            .wait_and_process_once_with_timeout(
                |id| {
                    if let Some((_, raw)) = timers.iter().find(|(timer, _)| *timer == id) {
                        drain_timer(*raw);
                    }
                    woken.ids.push(id);
                    CallbackProgression::Continue
                },
                timeout,
            )
            .map_err(|err| TransportError::Wait {
                reason: format!("{err:?}"),
            })?;
        Ok(match result {
            WaitSetRunResult::TerminationRequest | WaitSetRunResult::Interrupt => Err(Stop::Signal),
            WaitSetRunResult::StopRequest | WaitSetRunResult::AllEventsHandled => Ok(()),
        })
    }
}
