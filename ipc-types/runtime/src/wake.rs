//! Waking a [`Waiter`](crate::Waiter) from another thread: a Linux eventfd attached to its
//! wait set, written by a [`Waker`] (a worker thread that finished a long computation, so that
//! the loop that keeps the heartbeat picks up the result at once instead of at its next beat).

use std::sync::Arc;

use iceoryx2::prelude::*;

use crate::error::TransportError;

/// The eventfd behind a [`Waker`], attached to the wait set as a file descriptor.
#[derive(Debug)]
pub(crate) struct WakeFd {
    fd: FileDescriptor,
}

impl WakeFd {
    pub(crate) fn new() -> Result<Self, TransportError> {
        // SAFETY: eventfd has no memory effects; the result is checked.
        let raw = unsafe { libc::eventfd(0, libc::EFD_NONBLOCK | libc::EFD_CLOEXEC) };
        if raw < 0 {
            return Err(TransportError::Wait {
                reason: format!("eventfd: {}", std::io::Error::last_os_error()),
            });
        }
        // SAFETY: `raw` is a new descriptor that nothing else owns; FileDescriptor closes it.
        let fd = unsafe { FileDescriptor::new_unchecked(raw) };
        Ok(Self { fd })
    }

    pub(crate) fn raw(&self) -> i32 {
        // SAFETY: only reads the descriptor's number; it stays owned by `self.fd`.
        unsafe { self.fd.native_handle() }
    }
}

impl FileDescriptorBased for WakeFd {
    fn file_descriptor(&self) -> &FileDescriptor {
        &self.fd
    }
}

impl SynchronousMultiplexing for WakeFd {}

/// Wakes the [`Waiter`](crate::Waiter) it was made by ([`Waiter::waker`](crate::Waiter::waker))
/// from any thread: the attachment fires on the waiter's next (or current) wait. Wakes before
/// that wait coalesce into one.
#[derive(Debug, Clone)]
pub struct Waker {
    fd: Arc<WakeFd>,
}

impl Waker {
    pub(crate) fn new(fd: Arc<WakeFd>) -> Self {
        Self { fd }
    }

    /// Makes the attachment fire.
    pub fn wake(&self) {
        let one = 1u64.to_ne_bytes();
        // SAFETY: writes 8 bytes from a buffer of 8 to our eventfd; a counter at its maximum
        // (EAGAIN) is already readable, which is all a wake needs.
        let _ = unsafe { libc::write(self.fd.raw(), one.as_ptr().cast(), one.len()) };
    }
}

#[cfg(test)]
mod tests {
    use std::time::{Duration, Instant};

    use crate::{Waiter, Woken};

    /// Waits until `attachment` fires, failing after 30 s.
    fn wait_until_fired(waiter: &Waiter, attachment: &crate::Attachment<'_, 'static>) {
        let mut woken = Woken::default();
        let started = Instant::now();
        let long = Duration::from_secs(30);
        while !woken.fired(attachment) {
            assert!(
                started.elapsed() < long,
                "the wake did not reach the waiter"
            );
            waiter
                .wait(long, &mut woken)
                .expect("wait")
                .expect("no signal");
        }
    }

    /// The next short wait times out without the attachment firing.
    fn assert_quiet(waiter: &Waiter, attachment: &crate::Attachment<'_, 'static>, why: &str) {
        let mut woken = Woken::default();
        waiter
            .wait(Duration::from_millis(10), &mut woken)
            .expect("wait")
            .expect("no signal");
        assert!(!woken.fired(attachment), "{why}");
    }

    #[test]
    fn a_wake_from_another_thread_ends_the_wait() {
        let waiter = Waiter::new().expect("waiter");
        let (attachment, waker) = waiter.waker().expect("waker");
        assert_quiet(&waiter, &attachment, "fired before any wake");
        // The thread may wake before or during the wait: either way the wait ends.
        let thread = std::thread::spawn(move || waker.wake());
        wait_until_fired(&waiter, &attachment);
        thread.join().expect("thread");
        assert_quiet(&waiter, &attachment, "one wake fired twice");
    }

    #[test]
    fn wakes_before_a_wait_coalesce_into_one() {
        let waiter = Waiter::new().expect("waiter");
        let (attachment, waker) = waiter.waker().expect("waker");
        // Both wakes land before the wait (the thread is joined first), so they are one event.
        std::thread::spawn(move || {
            waker.wake();
            waker.wake();
        })
        .join()
        .expect("thread");
        wait_until_fired(&waiter, &attachment);
        assert_quiet(&waiter, &attachment, "two wakes before a wait fired twice");
    }
}
