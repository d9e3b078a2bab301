//! The plant protocol of `PROTOCOL.md` without sockets or IPC: the fixed-layout little-endian
//! frames ([`frame`]), their CRC-32 ([`crc32`]), the receiving side's sequence, session and
//! deadline accounting ([`link`]), and the seeded impairments of the fake hand
//! ([`impair`]). Time is handed in (`now_ns`), never read.

pub mod crc;
pub mod frame;
pub mod impair;
pub mod link;

pub use crc::crc32;
pub use frame::{
    decode, CommandFrame, FingerCommand, FingerState, FingerTruth, Frame, FrameError, Header, Kind,
    SimulationExtension, StateFrame, COMMAND_LEN, MAGIC, MAX_FINGERS, STATE_LEN, VERSION,
};
pub use impair::{Impairment, Injected, Injector};
pub use link::{Arrival, LinkCounters, ReceiveLink, SequenceTracker, REORDER_WINDOW};
