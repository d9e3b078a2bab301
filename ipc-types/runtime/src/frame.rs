//! The `camera/frame` service: a `[u8]` pixel slice with a [`FrameHeader`] user header,
//! written straight into a statically allocated shared-memory sample and read in place.

use std::sync::Arc;

use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher as IoxPublisher;
use iceoryx2::port::subscriber::Subscriber as IoxSubscriber;
use iceoryx2::prelude::*;
use iceoryx2::sample::Sample;
use iceoryx2::service::port_factory::publish_subscribe;
use ipc_types::{FrameHeader, MsgHeader, CAMERA_FRAME, SCHEMA_VERSION};

use crate::clock::monotonic_now_ns;
use crate::counters::Counters;
use crate::error::{port_err, send_err, service_err, TransportError};
use crate::input::InputChecker;
use crate::node::{Ipc, Transport};
use crate::subscriber::next_sample;
use crate::waiter::Wakeable;

impl Transport {
    fn frame_service(
        &self,
    ) -> Result<publish_subscribe::PortFactory<Ipc, [u8], FrameHeader>, TransportError> {
        let def = CAMERA_FRAME;
        let service_name = ServiceName::new(def.name).map_err(|err| service_err(def.name, err))?;
        self.node()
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
            stamp_ns: 0,
            capacity: max_frame_bytes,
            counters: self.counters().clone(),
        })
    }

    /// The `camera/frame` subscriber.
    pub fn frame_subscriber(&self) -> Result<FrameSubscriber, TransportError> {
        let name = CAMERA_FRAME.name;
        // The listener first, as for every subscriber (`Transport::subscriber_on`).
        let listener = self
            .event_service(&CAMERA_FRAME, name)?
            .listener_builder()
            .create()
            .map_err(|err| port_err("listener", name, err))?;
        let subscriber = self
            .frame_service()?
            .subscriber_builder()
            .create()
            .map_err(|err| port_err("subscriber", name, err))?;
        Ok(FrameSubscriber {
            subscriber,
            listener,
            checker: InputChecker::new(name, self.counters().clone()),
        })
    }
}

/// The camera frame publisher: the pixel slice is written straight into the loaned
/// shared-memory sample.
pub struct FramePublisher {
    publisher: IoxPublisher<Ipc, [u8], FrameHeader>,
    notifier: Notifier<Ipc>,
    seq: u64,
    /// `stamp_ns` of the last published message (0 before the first).
    stamp_ns: u64,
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
        let rendered = self.try_publish(header, origin_stamp_ns, |pixels| {
            render(pixels);
            Ok::<(), std::convert::Infallible>(())
        })?;
        match rendered {
            Ok(seq) => Ok(seq),
            Err(never) => match never {},
        }
    }

    /// As [`publish`](Self::publish), with a `render` that can fail: a frame whose render
    /// failed is not sent (its loan is returned, no `seq` is used) and the render's error is
    /// the inner `Err`.
    pub fn try_publish<E>(
        &mut self,
        header: FrameHeader,
        origin_stamp_ns: Option<u64>,
        render: impl FnOnce(&mut [u8]) -> Result<(), E>,
    ) -> Result<Result<u64, E>, TransportError> {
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
        if let Err(err) = render(sample.payload_mut()) {
            // Dropping the loan returns it unsent.
            return Ok(Err(err));
        }
        // Stamped once the pixels are written: the stamp is the publish time.
        self.seq += 1;
        let now = monotonic_now_ns();
        self.stamp_ns = now;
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
        self.counters.message_out();
        Ok(Ok(self.seq))
    }

    /// `stamp_ns` of the last published frame (0 before the first): what the messages derived
    /// from it carry as their `origin_stamp_ns`.
    pub fn last_stamp_ns(&self) -> u64 {
        self.stamp_ns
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
            let sample = match next_sample(&self.listener, || self.subscriber.receive()) {
                Ok(Some(sample)) => sample,
                Ok(None) => return None,
                Err(err) => {
                    self.checker.receive_failed(err);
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
        self.checker.invalid_count()
    }

    /// Frames missed (sequence gaps) by this subscriber.
    pub fn missed_count(&self) -> u64 {
        self.checker.missed_count()
    }

    /// For a consumer that wants only some of the frames (the recorder, at its image rate):
    /// frames it did not receive are still counted by [`Self::missed_count`], but not as
    /// missed input in its heartbeat. Frames are latest-wins, so such a consumer loses no
    /// frame it would have kept when it skips the ones between.
    pub fn sampling(mut self) -> Self {
        self.checker.sampling();
        self
    }
}
