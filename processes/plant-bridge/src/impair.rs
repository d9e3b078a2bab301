//! Seeded impairments of a datagram stream (the fake hand's): added latency, jitter, loss,
//! duplication and reordering, and the record of what was injected and of what a receiver
//! will therefore count.

use serde::Deserialize;

use crate::link::{Arrival, LinkCounters, SequenceTracker};

/// What to do to the stream (`[impairment]`); every key is optional, the default is a
/// perfect link.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Impairment {
    /// Seed of the random choices.
    pub seed: u64,
    /// Delay added to every datagram, s (>= 0).
    pub latency_s: f64,
    /// Largest extra delay, uniform in [0, jitter_s], s (>= 0).
    pub jitter_s: f64,
    /// Probability that a datagram is dropped, [0, 1).
    pub loss: f64,
    /// Probability that a datagram is sent twice, [0, 1).
    pub duplicate: f64,
    /// Probability that a datagram is held back by `reorder_delay_s`, [0, 1).
    pub reorder: f64,
    /// How long a reordered datagram is held back, s (> 0).
    pub reorder_delay_s: f64,
}

impl Default for Impairment {
    fn default() -> Self {
        Self {
            seed: 1,
            latency_s: 0.0,
            jitter_s: 0.0,
            loss: 0.0,
            duplicate: 0.0,
            reorder: 0.0,
            reorder_delay_s: 0.0025,
        }
    }
}

/// A value of an [`Impairment`] out of range: its key and why.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{key}: {reason}")]
pub struct InvalidImpairment {
    /// The key, relative to the impairment table.
    pub key: &'static str,
    /// Why.
    pub reason: String,
}

impl Impairment {
    /// Checks every value.
    pub fn validate(&self) -> Result<(), InvalidImpairment> {
        let delay = |key, v: f64| {
            if v.is_finite() && (0.0..=10.0).contains(&v) {
                Ok(())
            } else {
                Err(InvalidImpairment {
                    key,
                    reason: format!("must be in [0, 10] s, got {v}"),
                })
            }
        };
        let probability = |key, v: f64| {
            if (0.0..1.0).contains(&v) {
                Ok(())
            } else {
                Err(InvalidImpairment {
                    key,
                    reason: format!("must be in [0, 1), got {v}"),
                })
            }
        };
        delay("latency_s", self.latency_s)?;
        delay("jitter_s", self.jitter_s)?;
        delay("reorder_delay_s", self.reorder_delay_s)?;
        if self.reorder_delay_s == 0.0 {
            return Err(InvalidImpairment {
                key: "reorder_delay_s",
                reason: "must be > 0".into(),
            });
        }
        probability("loss", self.loss)?;
        probability("duplicate", self.duplicate)?;
        probability("reorder", self.reorder)?;
        Ok(())
    }

    /// True when it changes nothing.
    pub fn is_perfect(&self) -> bool {
        self.latency_s == 0.0
            && self.jitter_s == 0.0
            && self.loss == 0.0
            && self.duplicate == 0.0
            && self.reorder == 0.0
    }
}

/// What an [`Injector`] did, and what the receiver of its output will count (given a link
/// that itself loses, duplicates and reorders nothing, like loopback).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Injected {
    /// Datagrams handed in.
    pub offered: u64,
    /// Dropped on purpose.
    pub dropped: u64,
    /// Sent twice on purpose.
    pub duplicated: u64,
    /// Held back on purpose.
    pub held_back: u64,
    /// Datagrams sent, copies included.
    pub sent: u64,
    /// The receiver's counts of the sent stream in the order it was sent: `lost`,
    /// `duplicated`, `reordered`, `late` (and `accepted`).
    pub expected: LinkCounters,
}

/// A deterministic generator (SplitMix64).
#[derive(Debug, Clone)]
struct Rng(u64);

impl Rng {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in [0, 1).
    fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// One decision of an [`Injector`] on a datagram, for the log.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Decision {
    /// Dropped.
    Drop,
    /// Delayed by this much, ns; `copies` 2 when duplicated; `held_back` when reordered.
    Delay {
        /// The delay, ns.
        delay_ns: u64,
        /// 1, or 2 when duplicated.
        copies: u32,
        /// Held back by the reorder delay.
        held_back: bool,
    },
}

/// A queue that delays, drops, duplicates and holds back datagrams as an [`Impairment`]
/// says, with a seeded generator.
#[derive(Debug, Clone)]
pub struct Injector<T> {
    config: Impairment,
    rng: Rng,
    /// (release time, order of entry, sequence number, datagram).
    queue: Vec<(u64, u64, u64, T)>,
    entries: u64,
    sent_order: SequenceTracker,
    injected: Injected,
}

impl<T: Clone> Injector<T> {
    /// An injector of a validated `config`.
    pub fn new(config: Impairment) -> Self {
        Self {
            config,
            rng: Rng(config.seed),
            queue: Vec::new(),
            entries: 0,
            sent_order: SequenceTracker::default(),
            injected: Injected::default(),
        }
    }

    /// Hands in datagram `seq` at `now_ns`; returns what was decided.
    pub fn push(&mut self, now_ns: u64, seq: u64, datagram: T) -> Decision {
        let c = self.config;
        self.injected.offered += 1;
        // Every datagram draws the same numbers whatever is decided, so that one setting does
        // not change the others' choices.
        let (loss, dup, reorder, jitter) = (
            self.rng.unit(),
            self.rng.unit(),
            self.rng.unit(),
            self.rng.unit(),
        );
        if loss < c.loss {
            self.injected.dropped += 1;
            return Decision::Drop;
        }
        let held_back = reorder < c.reorder;
        let delay_s =
            c.latency_s + jitter * c.jitter_s + if held_back { c.reorder_delay_s } else { 0.0 };
        let delay_ns = (delay_s * 1e9).round() as u64;
        let copies = if dup < c.duplicate { 2 } else { 1 };
        if copies == 2 {
            self.injected.duplicated += 1;
        }
        if held_back {
            self.injected.held_back += 1;
        }
        for _ in 0..copies {
            self.queue
                .push((now_ns + delay_ns, self.entries, seq, datagram.clone()));
            self.entries += 1;
        }
        Decision::Delay {
            delay_ns,
            copies,
            held_back,
        }
    }

    /// The datagrams due at `now_ns`, in the order to send them (release time, then entry);
    /// counted as sent.
    pub fn due(&mut self, now_ns: u64) -> Vec<(u64, T)> {
        let mut due: Vec<_> = Vec::new();
        let mut i = 0;
        while i < self.queue.len() {
            if self.queue[i].0 <= now_ns {
                due.push(self.queue.swap_remove(i));
            } else {
                i += 1;
            }
        }
        due.sort_by_key(|&(at, entry, _, _)| (at, entry));
        let e = &mut self.injected.expected;
        for (_, _, seq, _) in &due {
            self.injected.sent += 1;
            match self.sent_order.arrive(*seq) {
                Arrival::InOrder { skipped } => {
                    e.accepted += 1;
                    e.lost += skipped;
                }
                Arrival::Duplicate => e.duplicated += 1,
                Arrival::Reordered => {
                    e.reordered += 1;
                    e.lost = e.lost.saturating_sub(1);
                }
                Arrival::Late => e.late += 1,
            }
        }
        due.into_iter().map(|(_, _, seq, d)| (seq, d)).collect()
    }

    /// The earliest release time queued.
    pub fn next_due(&self) -> Option<u64> {
        self.queue.iter().map(|q| q.0).min()
    }

    /// What was injected so far.
    pub fn injected(&self) -> &Injected {
        &self.injected
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(config: Impairment, n: u64) -> (Injected, Vec<u64>) {
        let mut inj = Injector::new(config);
        let mut out = Vec::new();
        for seq in 1..=n {
            let now = seq * 1_000_000;
            inj.push(now, seq, ());
            out.extend(inj.due(now).into_iter().map(|(s, ())| s));
        }
        out.extend(inj.due(u64::MAX).into_iter().map(|(s, ())| s));
        (*inj.injected(), out)
    }

    #[test]
    fn a_perfect_link_passes_everything_in_order() {
        let (injected, out) = run(Impairment::default(), 100);
        assert_eq!(out, (1..=100).collect::<Vec<_>>());
        assert_eq!(injected.expected.accepted, 100);
        assert_eq!(injected.expected.lost, 0);
    }

    #[test]
    fn impairments_are_seeded_and_their_expected_counts_match_a_receiver() {
        let config = Impairment {
            seed: 7,
            jitter_s: 0.002,
            loss: 0.05,
            duplicate: 0.01,
            reorder: 0.01,
            ..Impairment::default()
        };
        config.validate().expect("valid");
        let (a, out) = run(config, 5000);
        let (b, out_b) = run(config, 5000);
        assert_eq!((a, &out), (b, &out_b), "the same seed, the same stream");
        let (c, _) = run(Impairment { seed: 8, ..config }, 5000);
        assert_ne!(a, c, "another seed, another stream");
        assert!((150..350).contains(&a.dropped), "{a:?}");
        assert!(a.duplicated > 20 && a.held_back > 20, "{a:?}");
        assert_eq!(a.sent, a.offered - a.dropped + a.duplicated);
        // A receiver of the sent stream counts what the injector expected.
        let mut rx = SequenceTracker::default();
        let mut counts = LinkCounters::default();
        for seq in out {
            match rx.arrive(seq) {
                Arrival::InOrder { skipped } => {
                    counts.accepted += 1;
                    counts.lost += skipped;
                }
                Arrival::Duplicate => counts.duplicated += 1,
                Arrival::Reordered => {
                    counts.reordered += 1;
                    counts.lost -= 1;
                }
                Arrival::Late => counts.late += 1,
            }
        }
        assert_eq!(counts, a.expected);
        assert_eq!(a.expected.lost, a.dropped, "every drop is a gap");
        assert!(
            a.expected.reordered > 0,
            "2 ms of jitter reorders 1 ms apart"
        );
        assert!(a.expected.duplicated >= a.duplicated);
    }

    #[test]
    fn out_of_range_values_name_their_key() {
        let bad = |i: Impairment| i.validate().expect_err("invalid").key;
        let d = Impairment::default();
        assert_eq!(bad(Impairment { loss: 1.0, ..d }), "loss");
        assert_eq!(
            bad(Impairment {
                jitter_s: -1.0,
                ..d
            }),
            "jitter_s"
        );
        assert_eq!(
            bad(Impairment {
                latency_s: f64::NAN,
                ..d
            }),
            "latency_s"
        );
        assert_eq!(
            bad(Impairment {
                reorder_delay_s: 0.0,
                ..d
            }),
            "reorder_delay_s"
        );
    }
}
