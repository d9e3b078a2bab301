//! The periodic timer behind [`Waiter::every`](crate::Waiter::every): a Linux timerfd on an
//! absolute grid.

use core::time::Duration;

use iceoryx2::prelude::*;

use crate::error::TransportError;

/// A periodic timer on `CLOCK_MONOTONIC`: a Linux timerfd firing on the absolute grid
/// `start + k * period`, attached to the wait set as a file descriptor.
///
/// iceoryx2 0.10's own `attach_interval` wakes through its epoll timeout, which it rounds up to
/// whole milliseconds: a 1 ms interval fired up to 1 ms late, and a 1 kHz loop on it ran at
/// about 930 Hz with a median period error of 130 us (`loop_timing` bench). A timerfd is a
/// kernel high-resolution timer, so the period holds.
#[derive(Debug)]
pub(crate) struct IntervalTimer {
    fd: FileDescriptor,
}

impl IntervalTimer {
    pub(crate) fn new(period: Duration) -> Result<Self, TransportError> {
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

    pub(crate) fn raw(&self) -> i32 {
        // SAFETY: only reads the descriptor's number; it stays owned by `self.fd`.
        unsafe { self.fd.native_handle() }
    }
}

/// Reads a fired timerfd's expiration count, so that it stops being readable until the next
/// expiration (the wait set's epoll is level-triggered).
pub(crate) fn drain_timer(raw: i32) {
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
