//! Time arithmetic that cannot panic on a configuration the supervisor accepted.
//!
//! The configuration holds seconds as `f64` (any positive finite number passes its checks,
//! `1e20` and `1e300` included), and [`Duration::from_secs_f64`] panics beyond `u64::MAX`
//! seconds, as does `Instant + Duration` on overflow. Here a span too long to represent is
//! `None`, and so is a deadline that would overflow: both mean *never*, which is what a
//! timeout of 1e300 s means in practice.

use std::time::Duration;

/// `seconds` as a [`Duration`]; `None` (never) when it is too long to represent. Negative
/// and NaN values, which the configuration rejects, are `None` too.
pub(crate) fn secs(seconds: f64) -> Option<Duration> {
    Duration::try_from_secs_f64(seconds).ok()
}

/// The delay before restart number `restarts + 1`: `base_s` doubled for each restart already
/// made; `None` (never) once it is too long to represent.
pub(crate) fn backoff(base_s: f64, restarts: u32) -> Option<Duration> {
    if base_s == 0.0 {
        // 0 * 2^n is 0 for every n, also where 2^n overflows to infinity (0 * inf is NaN).
        return Some(Duration::ZERO);
    }
    // Past 2^1023 the product is infinite anyway; the clamp only keeps the exponent an i32.
    let exponent = i32::try_from(restarts).unwrap_or(i32::MAX);
    secs(base_s * 2f64.powi(exponent))
}

/// The delay before restarting a process whose exit is number `loop_exits` of a crash loop
/// (0: the first exit, no other within the window before it): none for the first, then
/// `base_s` doubled for each further exit, at most `max_s`. `None` (never) only when `max_s`
/// itself is too long to represent and the doubled delay is too.
pub(crate) fn crash_loop_backoff(base_s: f64, max_s: f64, loop_exits: u32) -> Option<Duration> {
    let Some(doublings) = loop_exits.checked_sub(1) else {
        return Some(Duration::ZERO);
    };
    match (backoff(base_s, doublings), secs(max_s)) {
        (Some(delay), Some(max)) => Some(delay.min(max)),
        (delay, None) => delay,
        (None, max) => max,
    }
}

/// `span` after `from`; `None` (never) when `span` is `None` or the sum overflows.
pub(crate) fn after(from: Duration, span: Option<Duration>) -> Option<Duration> {
    span.and_then(|span| from.checked_add(span))
}

/// The earlier of two deadlines, `None` being never.
pub(crate) fn earliest(a: Option<Duration>, b: Option<Duration>) -> Option<Duration> {
    match (a, b) {
        (Some(a), Some(b)) => Some(a.min(b)),
        (a, None) => a,
        (None, b) => b,
    }
}

/// True once `now` has reached `deadline` (never for `None`).
pub(crate) fn reached(now: Duration, deadline: Option<Duration>) -> bool {
    deadline.is_some_and(|deadline| now >= deadline)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spans_too_long_for_a_duration_are_never() {
        assert_eq!(secs(1.5), Some(Duration::from_millis(1500)));
        assert_eq!(
            secs(1e20),
            None,
            "`--duration 1e20` is past u64::MAX seconds"
        );
        assert_eq!(secs(1e300), None);
        assert_eq!(secs(f64::MAX), None);
        assert_eq!(secs(f64::INFINITY), None);
        assert_eq!(secs(f64::NAN), None);
        assert_eq!(secs(-1.0), None);
        // The longest span that fits is kept.
        assert!(secs(1.8e19).is_some());
    }

    #[test]
    fn backoff_doubles_per_restart() {
        let b = |n| backoff(0.5, n).map(|d| d.as_secs_f64());
        assert_eq!(b(0), Some(0.5));
        assert_eq!(b(1), Some(1.0));
        assert_eq!(b(2), Some(2.0));
        assert_eq!(b(5), Some(16.0));
    }

    #[test]
    fn a_zero_backoff_stays_zero_after_any_number_of_restarts() {
        // 2^1024 overflows to infinity and 0 * inf is NaN: from_secs_f64 would panic.
        for restarts in [0, 1, 1023, 1024, 5000, i32::MAX as u32, u32::MAX] {
            assert_eq!(backoff(0.0, restarts), Some(Duration::ZERO), "{restarts}");
        }
    }

    #[test]
    fn a_backoff_that_overflows_is_never() {
        assert_eq!(backoff(1e300, 0), None);
        assert_eq!(
            backoff(1e10, 40),
            None,
            "1e10 * 2^40 s is past u64::MAX seconds"
        );
        assert_eq!(backoff(0.5, 1024), None, "2^1024 is infinite");
        assert_eq!(backoff(0.5, 5000), None);
        // A restart count past i32::MAX must not wrap to a negative exponent (a tiny delay).
        assert_eq!(backoff(0.5, u32::MAX), None);
        assert_eq!(backoff(0.5, i32::MAX as u32 + 1), None);
    }

    #[test]
    fn a_crash_loop_restarts_at_once_then_backs_off_doubling_up_to_its_cap() {
        let b = |n| crash_loop_backoff(0.5, 3.0, n).map(|d| d.as_secs_f64());
        assert_eq!(b(0), Some(0.0), "the first exit is restarted at once");
        assert_eq!(b(1), Some(0.5));
        assert_eq!(b(2), Some(1.0));
        assert_eq!(b(3), Some(2.0));
        assert_eq!(b(4), Some(3.0), "capped");
        assert_eq!(b(u32::MAX), Some(3.0), "capped, also past any doubling");
        // A cap too long to represent does not cap; the doubled delay still may be never.
        assert_eq!(
            crash_loop_backoff(0.5, 1e300, 2).map(|d| d.as_secs_f64()),
            Some(1.0)
        );
        assert_eq!(crash_loop_backoff(0.5, 1e300, 5000), None);
        assert_eq!(
            crash_loop_backoff(0.0, 1e300, u32::MAX),
            Some(Duration::ZERO)
        );
    }

    #[test]
    fn deadlines_that_overflow_are_never() {
        let t = Duration::from_secs(10);
        assert_eq!(
            after(t, Some(Duration::from_secs(5))),
            Some(Duration::from_secs(15))
        );
        assert_eq!(after(t, None), None);
        assert_eq!(after(t, Some(Duration::MAX)), None);
        assert_eq!(after(Duration::MAX, Some(Duration::from_nanos(1))), None);
        assert!(!reached(Duration::MAX, None));
        assert!(reached(t, Some(t)));
        assert!(!reached(t, Some(t + Duration::from_nanos(1))));
    }

    #[test]
    fn earliest_treats_none_as_never() {
        let (a, b) = (Some(Duration::from_secs(1)), Some(Duration::from_secs(2)));
        assert_eq!(earliest(a, b), a);
        assert_eq!(earliest(b, a), a);
        assert_eq!(earliest(None, b), b);
        assert_eq!(earliest(a, None), a);
        assert_eq!(earliest(None, None), None);
    }
}
