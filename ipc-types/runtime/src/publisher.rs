//! The typed publisher: a message written in place into a loaned shared-memory sample,
//! stamped, sent, and announced on the paired event service.

use std::sync::Arc;

use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher as IoxPublisher;
use ipc_types::{Message, SCHEMA_VERSION};

use crate::clock::monotonic_now_ns;
use crate::counters::Counters;
use crate::error::{port_err, send_err, TransportError};
use crate::node::{Ipc, Transport};

impl Transport {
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
            stamp_ns: 0,
            service: name.to_string(),
            counters: self.counters().clone(),
        })
    }
}

/// A typed publisher: loans a sample in shared memory, zeroes it, lets the caller write the
/// message in place, stamps the header, sends, and notifies the paired event service.
pub struct Publisher<T: Message> {
    publisher: IoxPublisher<Ipc, T, ()>,
    notifier: Notifier<Ipc>,
    seq: u64,
    /// `stamp_ns` of the last published message (0 before the first).
    stamp_ns: u64,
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
        self.stamp_ns = now;
        header.origin_stamp_ns = origin_stamp_ns.unwrap_or(now).min(now);
        header.schema_version = SCHEMA_VERSION;
        sample.send().map_err(|err| send_err(&self.service, err))?;
        self.notifier
            .notify()
            .map_err(|err| send_err(&self.service, err))?;
        self.counters.message_out();
        Ok(self.seq)
    }

    /// Sequence number of the last published message.
    pub fn last_seq(&self) -> u64 {
        self.seq
    }

    /// `stamp_ns` of the last published message (0 before the first): what the messages
    /// derived from it carry as their `origin_stamp_ns`.
    pub fn last_stamp_ns(&self) -> u64 {
        self.stamp_ns
    }
}
