//! The header every message starts with, and the geometric types the messages share.

use super::*;
use crate::ZeroCopySend;

/// The header every message starts with.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
pub struct MsgHeader {
    /// Per-publisher sequence number, starting at 1 and increasing by one per message.
    pub seq: u64,
    /// `CLOCK_MONOTONIC` time at which the message was published, ns.
    pub stamp_ns: u64,
    /// Stamp of the camera frame or plant state this message was derived from, ns; equal to
    /// `stamp_ns` for a source. `stamp_ns - origin_stamp_ns` is the end-to-end latency.
    pub origin_stamp_ns: u64,
    /// [`SCHEMA_VERSION`] of the publisher.
    pub schema_version: u32,
    /// Zero.
    pub reserved: u32,
}

impl MsgHeader {
    pub(super) fn validate(&self) -> Result<(), InvalidMessage> {
        if self.schema_version != SCHEMA_VERSION {
            return Err(invalid("header.schema_version", "unknown schema version"));
        }
        if self.seq == 0 {
            return Err(invalid("header.seq", "sequence numbers start at 1"));
        }
        if self.origin_stamp_ns > self.stamp_ns {
            return Err(invalid(
                "header.origin_stamp_ns",
                "origin is later than the stamp",
            ));
        }
        Ok(())
    }
}

/// A 4x4 homogeneous rigid transform, row-major (`m[row][col]`), metres.
pub type Transform = [[f64; 4]; 4];
/// A 3x3 projective map, row-major.
pub type Matrix3 = [[f64; 3]; 3];

/// The identity [`Transform`].
pub const IDENTITY_TRANSFORM: Transform = [
    [1.0, 0.0, 0.0, 0.0],
    [0.0, 1.0, 0.0, 0.0],
    [0.0, 0.0, 1.0, 0.0],
    [0.0, 0.0, 0.0, 1.0],
];
