//! The typed subscriber: messages received in place from shared memory, every one validated
//! (an invalid one is counted, warned about once per burst, and dropped).

use core::marker::PhantomData;
use core::ops::Deref;

use iceoryx2::port::listener::Listener;
use iceoryx2::port::subscriber::Subscriber as IoxSubscriber;
use iceoryx2::sample::Sample;
use ipc_types::{health_service_name, Health, Message};

use crate::error::{port_err, TransportError};
use crate::input::InputChecker;
use crate::node::{Ipc, Transport};
use crate::waiter::Wakeable;

impl Transport {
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
            checker: InputChecker::new(name, self.counters().clone()),
            _type: PhantomData,
        })
    }

    /// A subscriber on the heartbeat of `process`.
    pub fn health_subscriber(&self, process: &str) -> Result<Subscriber<Health>, TransportError> {
        self.subscriber_on(&health_service_name(process))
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
                    self.checker.receive_failed(err);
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
        self.checker.invalid_count()
    }

    /// Messages missed (sequence gaps) by this subscriber.
    pub fn missed_count(&self) -> u64 {
        self.checker.missed_count()
    }
}
