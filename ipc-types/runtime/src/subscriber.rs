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
        // The listener first: a sample can reach the subscriber from the moment it exists
        // (a service's history comes with the publisher's next send), and its notification
        // must find the listener already there.
        let listener = self
            .event_service(&T::SERVICE, name)?
            .listener_builder()
            .create()
            .map_err(|err| port_err("listener", name, err))?;
        let subscriber = self
            .pubsub::<T>(name)?
            .subscriber_builder()
            .create()
            .map_err(|err| port_err("subscriber", name, err))?;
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
            let sample = match next_sample(&self.listener, || self.subscriber.receive()) {
                Ok(Some(sample)) => sample,
                Ok(None) => return None,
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

/// The next sample `receive` takes from a subscriber whose notifications `listener` gets.
///
/// The notifications are consumed only once the buffer is empty, so that a sample that
/// arrives afterwards wakes the waiter again; and the buffer is looked at once more after
/// consuming them, because a sample that arrived between the empty look and the consuming
/// had its notification consumed too (it would wait, unseen, for the next event).
pub(crate) fn next_sample<S, E>(
    listener: &Listener<Ipc>,
    receive: impl Fn() -> Result<Option<S>, E>,
) -> Result<Option<S>, E> {
    match receive()? {
        Some(sample) => Ok(Some(sample)),
        None => {
            let _ = listener.try_wait(|_| {});
            receive()
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use core::cell::Cell;
    use core::time::Duration;

    use ipc_types::{PlantState, PlantStatus, IDENTITY_TRANSFORM};

    use super::*;
    use crate::{admin, Waiter, Woken};

    #[test]
    fn a_sample_that_arrives_while_the_notifications_are_consumed_is_not_left_behind() {
        let prefix = format!("dxut_consumed_{}_", std::process::id());
        {
            let transport = Transport::open("consumed", &prefix).unwrap();
            let sub = transport.subscriber::<PlantState>().unwrap();
            // The first look finds the buffer empty; a sample lands (and its notification is
            // consumed with the others) before the second.
            let looks = Cell::new(0);
            let receive = || -> Result<Option<u64>, ()> {
                looks.set(looks.get() + 1);
                Ok((looks.get() > 1).then_some(7))
            };
            assert_eq!(next_sample(&sub.listener, receive), Ok(Some(7)));
            assert_eq!(looks.get(), 2);
        }
        admin::remove_stale_resources(&prefix).unwrap();
        assert!(admin::resource_files(&prefix).is_empty());
    }

    #[test]
    fn messages_that_raised_no_event_are_handled_on_the_first_wait_after_attaching() {
        let prefix = format!("dxut_unannounced_{}_", std::process::id());
        {
            let transport = Transport::open("unannounced", &prefix).unwrap();
            let sub = transport.subscriber::<PlantState>().unwrap();
            let mut publisher = transport.publisher::<PlantState>().unwrap();
            publisher
                .publish(None, |s| {
                    s.status = PlantStatus::Ok.to_wire();
                    s.world_from_camera = IDENTITY_TRANSFORM;
                    s.world_from_object = IDENTITY_TRANSFORM;
                })
                .unwrap();
            // The message waits in the buffer with no notification, like one that reached
            // the subscriber before anyone could hear of it.
            sub.listener.try_wait(|_| {}).unwrap();
            let waiter = Waiter::new().unwrap();
            let on_state = waiter.attach(&sub).unwrap();
            let mut woken = Woken::default();
            waiter
                .wait(Duration::from_secs(1), &mut woken)
                .unwrap()
                .unwrap();
            assert!(woken.fired(&on_state), "the first wait did not report it");
            assert_eq!(sub.receive().map(|m| m.header.seq), Some(1));
            // Only once: from then on, events.
            waiter
                .wait(Duration::from_millis(20), &mut woken)
                .unwrap()
                .unwrap();
            assert!(!woken.fired(&on_state));
        }
        admin::remove_stale_resources(&prefix).unwrap();
        assert!(admin::resource_files(&prefix).is_empty());
    }
}
