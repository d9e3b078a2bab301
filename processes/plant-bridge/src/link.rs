//! The receiving side of a link: which datagrams are accepted, and the counters of those that
//! are not. Both ends use it: the bridge on the device's state frames, the fake hand on the
//! bridge's command frames (and on its own sent stream, to log what its impairments did to
//! the order the receiver sees).

use crate::frame::{decode, Frame, FrameError, Kind};

/// How far back (in sequence numbers) a receiver remembers what it has seen: an older
/// datagram is `late` (it cannot tell a duplicate from a reordered one).
pub const REORDER_WINDOW: u64 = 128;

/// How a sequence number relates to those seen before.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Arrival {
    /// Newer than every one before (the first of a session too); `skipped` numbers between
    /// it and the newest before it have not arrived (counted lost until they do).
    InOrder {
        /// Sequence numbers jumped over.
        skipped: u64,
    },
    /// Seen before.
    Duplicate,
    /// Older than the newest, not seen before, within [`REORDER_WINDOW`]: it fills a gap.
    Reordered,
    /// Older than the window.
    Late,
}

/// The sequence numbers of one session seen so far.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct SequenceTracker {
    /// The newest sequence number; `None` before the first.
    newest: Option<u64>,
    /// Bit i: `newest - i` has arrived.
    seen: u128,
}

impl SequenceTracker {
    /// Classifies `seq` and records it.
    pub fn arrive(&mut self, seq: u64) -> Arrival {
        let Some(newest) = self.newest else {
            self.newest = Some(seq);
            self.seen = 1;
            return Arrival::InOrder { skipped: 0 };
        };
        if seq > newest {
            let ahead = seq - newest;
            self.seen = if ahead >= 128 { 0 } else { self.seen << ahead } | 1;
            self.newest = Some(seq);
            return Arrival::InOrder { skipped: ahead - 1 };
        }
        let behind = newest - seq;
        if behind >= REORDER_WINDOW {
            return Arrival::Late;
        }
        let bit = 1u128 << behind;
        if self.seen & bit != 0 {
            Arrival::Duplicate
        } else {
            self.seen |= bit;
            Arrival::Reordered
        }
    }

    /// The newest sequence number seen.
    pub fn newest(&self) -> Option<u64> {
        self.newest
    }
}

/// What a receiver counted, over its whole run (every session).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct LinkCounters {
    /// Frames accepted (in order, from the peer, valid).
    pub accepted: u64,
    /// Sequence numbers skipped that have not arrived (yet).
    pub lost: u64,
    /// Frames seen before, dropped.
    pub duplicated: u64,
    /// Frames older than the newest (stale), dropped; each fills a gap counted lost.
    pub reordered: u64,
    /// Frames older than the reorder window, dropped.
    pub late: u64,
    /// Datagrams of the wrong length (truncated, padded), dropped.
    pub bad_length: u64,
    /// Datagrams without the magic, dropped.
    pub bad_magic: u64,
    /// Frames of another protocol version, dropped.
    pub bad_version: u64,
    /// Frames whose CRC does not match, dropped.
    pub bad_crc: u64,
    /// Frames with a field out of range or of the wrong kind, dropped.
    pub bad_field: u64,
    /// Datagrams from an address other than the peer's, dropped.
    pub foreign: u64,
    /// Times the receive deadline passed without an accepted frame.
    pub deadline_misses: u64,
    /// New sessions of the peer (restarts) after the first.
    pub resyncs: u64,
}

impl LinkCounters {
    /// Every datagram dropped as corrupt (length, magic, version, CRC, field).
    pub fn corrupt(&self) -> u64 {
        self.bad_length + self.bad_magic + self.bad_version + self.bad_crc + self.bad_field
    }

    /// Every datagram dropped (corrupt, stale or foreign).
    pub fn dropped(&self) -> u64 {
        self.corrupt() + self.duplicated + self.reordered + self.late + self.foreign
    }
}

impl std::fmt::Display for LinkCounters {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "accepted={} lost={} duplicated={} reordered={} late={} bad_length={} bad_magic={} \
             bad_version={} bad_crc={} bad_field={} foreign={} deadline_misses={} resyncs={}",
            self.accepted,
            self.lost,
            self.duplicated,
            self.reordered,
            self.late,
            self.bad_length,
            self.bad_magic,
            self.bad_version,
            self.bad_crc,
            self.bad_field,
            self.foreign,
            self.deadline_misses,
            self.resyncs
        )
    }
}

/// Why a datagram was dropped.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Dropped {
    /// Not a valid frame.
    Corrupt(FrameError),
    /// Valid, but not the kind this receiver takes.
    WrongKind,
    /// Valid, but stale: a duplicate, reordered or late.
    Stale(Arrival),
    /// From another address.
    Foreign,
}

/// One receiving end: accepts the in-order frames of one kind from its peer, counts the rest,
/// and keeps the receive deadline.
#[derive(Debug, Clone)]
pub struct ReceiveLink {
    kind: Kind,
    deadline_ns: u64,
    session: Option<u32>,
    tracker: SequenceTracker,
    last_accepted_ns: Option<u64>,
    expired: bool,
    counters: LinkCounters,
}

impl ReceiveLink {
    /// A receiver of `kind` frames whose peer must send within `deadline_ns` of the last
    /// accepted frame.
    pub fn new(kind: Kind, deadline_ns: u64) -> Self {
        Self {
            kind,
            deadline_ns,
            session: None,
            tracker: SequenceTracker::default(),
            last_accepted_ns: None,
            expired: false,
            counters: LinkCounters::default(),
        }
    }

    /// Handles a datagram received at `now_ns`; `from_peer` is false when it came from
    /// another address. Returns the frame when it is accepted.
    pub fn on_datagram(
        &mut self,
        now_ns: u64,
        bytes: &[u8],
        from_peer: bool,
    ) -> Result<Frame, Dropped> {
        let c = &mut self.counters;
        if !from_peer {
            c.foreign += 1;
            return Err(Dropped::Foreign);
        }
        let frame = match decode(bytes) {
            Ok(frame) => frame,
            Err(e) => {
                match e {
                    FrameError::Length { .. } => c.bad_length += 1,
                    FrameError::Magic(_) => c.bad_magic += 1,
                    FrameError::Version(_) => c.bad_version += 1,
                    FrameError::Crc { .. } => c.bad_crc += 1,
                    FrameError::Field(_) => c.bad_field += 1,
                }
                return Err(Dropped::Corrupt(e));
            }
        };
        let kind = match frame {
            Frame::Command(_) => Kind::Command,
            Frame::State(_) => Kind::State,
        };
        if kind != self.kind {
            c.bad_field += 1;
            return Err(Dropped::WrongKind);
        }
        let header = frame.header();
        if self.session != Some(header.session) {
            // A new session of the peer (it restarted): its numbers start again.
            if self.session.is_some() {
                c.resyncs += 1;
            }
            self.session = Some(header.session);
            self.tracker = SequenceTracker::default();
        }
        match self.tracker.arrive(header.seq) {
            Arrival::InOrder { skipped } => {
                c.lost += skipped;
                c.accepted += 1;
                self.last_accepted_ns = Some(now_ns);
                self.expired = false;
                Ok(frame)
            }
            other => {
                match other {
                    Arrival::Duplicate => c.duplicated += 1,
                    Arrival::Reordered => {
                        c.reordered += 1;
                        c.lost = c.lost.saturating_sub(1);
                    }
                    _ => c.late += 1,
                }
                Err(Dropped::Stale(other))
            }
        }
    }

    /// True once when the deadline has passed at `now_ns` since the last accepted frame (not
    /// before the first); from then on [`ReceiveLink::expired`] until a frame is accepted.
    pub fn check_deadline(&mut self, now_ns: u64) -> bool {
        match self.last_accepted_ns {
            Some(t) if !self.expired && now_ns.saturating_sub(t) > self.deadline_ns => {
                self.expired = true;
                self.counters.deadline_misses += 1;
                true
            }
            _ => false,
        }
    }

    /// When the deadline passes (ns, the clock of `now_ns`), if it has not yet.
    pub fn deadline_at(&self) -> Option<u64> {
        match self.last_accepted_ns {
            Some(t) if !self.expired => Some(t + self.deadline_ns),
            _ => None,
        }
    }

    /// The deadline passed and no frame came since.
    pub fn expired(&self) -> bool {
        self.expired
    }

    /// A frame was accepted at some time.
    pub fn connected(&self) -> bool {
        self.last_accepted_ns.is_some()
    }

    /// The counters.
    pub fn counters(&self) -> &LinkCounters {
        &self.counters
    }

    /// The newest accepted sequence number of the current session.
    pub fn newest_seq(&self) -> Option<u64> {
        self.tracker.newest()
    }
}
