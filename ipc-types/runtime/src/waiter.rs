//! Event-driven waiting: an iceoryx2 WaitSet on the subscribers' listeners and on interval
//! timers, ended by SIGINT or SIGTERM.

use core::cell::RefCell;
use core::time::Duration;
use std::sync::Arc;

use iceoryx2::port::listener::Listener;
use iceoryx2::prelude::*;
use iceoryx2::waitset::WaitSetRunResult;

use crate::error::{wait_err, TransportError};
use crate::node::Ipc;
use crate::timer::{drain_timer, IntervalTimer};
use crate::wake::{WakeFd, Waker};

/// Something a [`Waiter`] can wake on.
pub trait Wakeable {
    /// The listener of the paired event service.
    fn listener(&self) -> &Listener<Ipc>;
}

/// Why a [`Waiter::wait`] returned without events.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stop {
    /// SIGINT or SIGTERM was received: shut down.
    Signal,
}

/// An attachment of a [`Waiter`]; ask [`Woken::fired`] whether it fired.
pub struct Attachment<'w, 'a> {
    // Field order matters: the guard (which detaches the descriptor from the wait set) is
    // dropped before the timer or eventfd it refers to.
    guard: WaitSetGuard<'w, 'a, Ipc>,
    /// The descriptor of an [`Waiter::every`] or [`Waiter::waker`] attachment, and the waiter
    /// that drains it when it fires.
    drained: Option<(i32, &'w Waiter)>,
    /// The timer of an [`Waiter::every`] attachment.
    _timer: Option<Box<IntervalTimer>>,
    /// The eventfd of a [`Waiter::waker`] attachment (its [`Waker`]s share it).
    _wake: Option<Arc<WakeFd>>,
}

impl Drop for Attachment<'_, '_> {
    fn drop(&mut self) {
        if let Some((raw, waiter)) = self.drained {
            waiter.timers.borrow_mut().retain(|(_, fd)| *fd != raw);
        }
    }
}

/// The attachments that fired in one [`Waiter::wait`].
#[derive(Default)]
pub struct Woken {
    ids: Vec<WaitSetAttachmentId<Ipc>>,
}

impl Woken {
    /// True when `attachment` fired: a message arrived (or, on the first wait after it was
    /// attached, messages may be waiting from before), or its interval elapsed.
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
///
/// A subscriber counts as fired on the first wait after it is attached, so that what reached
/// it before (a service's history, messages published while the process was setting up) is
/// handled by the same code as any message, and a node needs no look at its buffers of its
/// own after attaching. From then on every message raises an event: the subscriber's listener
/// exists before it can receive, and it consumes its notifications so that none is lost.
pub struct Waiter {
    waitset: WaitSet<Ipc>,
    /// The descriptors of [`Waiter::every`] and [`Waiter::waker`] attachments, drained when
    /// they fire.
    timers: RefCell<Vec<(WaitSetAttachmentId<Ipc>, i32)>>,
    /// Subscribers attached since the last wait, which reports them as fired.
    attached: RefCell<Vec<WaitSetAttachmentId<Ipc>>>,
}

impl Waiter {
    /// A waiter that handles SIGINT and SIGTERM.
    pub fn new() -> Result<Self, TransportError> {
        let waitset = WaitSetBuilder::new()
            .signal_handling_mode(SignalHandlingMode::HandleTerminationRequests)
            .create::<Ipc>()
            .map_err(wait_err)?;
        Ok(Self {
            waitset,
            timers: RefCell::new(Vec::new()),
            attached: RefCell::new(Vec::new()),
        })
    }

    /// Wakes when `source` receives a message, and on the next wait whatever it holds: the
    /// next [`Waiter::wait`] reports it as fired without waiting, for the messages that
    /// reached it before it was attached.
    pub fn attach<'w, 'a>(
        &'w self,
        source: &'a impl Wakeable,
    ) -> Result<Attachment<'w, 'a>, TransportError> {
        let guard = self
            .waitset
            .attach_notification(source.listener())
            .map_err(wait_err)?;
        self.attached
            .borrow_mut()
            .push(WaitSetAttachmentId::from_guard(&guard));
        Ok(Attachment {
            guard,
            drained: None,
            _timer: None,
            _wake: None,
        })
    }

    /// Wakes every `period`, on a fixed grid from now (a late wake-up does not shift the
    /// next one), to the precision of the kernel's high-resolution timers.
    pub fn every(&self, period: Duration) -> Result<Attachment<'_, 'static>, TransportError> {
        let timer = Box::new(IntervalTimer::new(period)?);
        // SAFETY: the reference outlives its use: the guard that holds it is dropped before
        // the boxed timer (field order of `Attachment`), the box is never moved out or
        // replaced, and moving the `Attachment` does not move the timer's heap allocation.
        let timer_ref: &'static IntervalTimer = unsafe { &*core::ptr::from_ref(timer.as_ref()) };
        let guard = self
            .waitset
            .attach_notification(timer_ref)
            .map_err(wait_err)?;
        self.timers
            .borrow_mut()
            .push((WaitSetAttachmentId::from_guard(&guard), timer.raw()));
        Ok(Attachment {
            guard,
            drained: Some((timer.raw(), self)),
            _timer: Some(timer),
            _wake: None,
        })
    }

    /// Wakes when the returned [`Waker`] (or a clone, from any thread) is woken: how a loop
    /// hears that its worker thread finished, without waiting for its next interval.
    pub fn waker(&self) -> Result<(Attachment<'_, 'static>, Waker), TransportError> {
        let wake = Arc::new(WakeFd::new()?);
        // SAFETY: as in `every`: the guard that holds the reference is dropped before the
        // attachment's own `Arc` (field order of `Attachment`), so the eventfd outlives it.
        let wake_ref: &'static WakeFd = unsafe { &*Arc::as_ptr(&wake) };
        let guard = self
            .waitset
            .attach_notification(wake_ref)
            .map_err(wait_err)?;
        self.timers
            .borrow_mut()
            .push((WaitSetAttachmentId::from_guard(&guard), wake.raw()));
        Ok((
            Attachment {
                guard,
                drained: Some((wake.raw(), self)),
                _timer: None,
                _wake: Some(wake.clone()),
            },
            Waker::new(wake),
        ))
    }

    /// Waits until an attachment fires or `timeout` passes, and records what fired in `woken`;
    /// returns at once after new subscribers were attached ([`Waiter::attach`]), reporting
    /// them with whatever else fired. `Err(Stop::Signal)` once a termination signal was
    /// received.
    pub fn wait(
        &self,
        timeout: Duration,
        woken: &mut Woken,
    ) -> Result<Result<(), Stop>, TransportError> {
        woken.ids.clear();
        let attached = self.attached.take();
        let timeout = if attached.is_empty() {
            timeout
        } else {
            Duration::ZERO
        };
        let timers = self.timers.borrow();
        let mut run = |timeout: Duration| {
            self.waitset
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
                .map_err(wait_err)
        };
        let mut result = run(timeout)?;
        if result == WaitSetRunResult::Interrupt {
            // The wait was interrupted by a signal: SIGINT or SIGTERM, or one that is none
            // (the SIGCONT after a SIGSTOP, a debugger's). The next look checks for a
            // termination request first; anything else is a wake-up with nothing fired, not
            // an end of the loop.
            result = run(Duration::ZERO)?;
        }
        for id in attached {
            if !woken.ids.contains(&id) {
                woken.ids.push(id);
            }
        }
        Ok(match result {
            WaitSetRunResult::TerminationRequest => Err(Stop::Signal),
            WaitSetRunResult::Interrupt
            | WaitSetRunResult::StopRequest
            | WaitSetRunResult::AllEventsHandled => Ok(()),
        })
    }
}
