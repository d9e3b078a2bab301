//! What travels on a Zenoh key: the streams a bridge can carry, their key expressions, and the
//! check of every payload received from a remote bridge (pure functions, no IPC, no Zenoh).
//!
//! A payload is the message's fixed-layout bytes exactly as they lie in shared memory (for
//! `camera/frame`, the [`FrameHeader`] followed by the pixels); the Zenoh attachment carries
//! the payload's type name (`ipc_types::messages::PlantState`), the name iceoryx2 pins for the
//! service. A received payload is accepted only when its type name is the key's, its length is
//! the type's (for a frame: the header's and the pixels' the header announces), its schema
//! version is this build's [`SCHEMA_VERSION`] and the message validates.

use ipc_types::{
    Contour, ControlCommand, ForceSetpoint, FrameHeader, GraspPlan, Message, PlantState,
    TrackedGrasp, SCHEMA_VERSION,
};

/// The root of every key: `dexpipe/<pipeline>/<stream>`.
pub const KEY_ROOT: &str = "dexpipe";

/// A stream a bridge can export or import.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Stream {
    /// `camera/frame` (a [`FrameHeader`] and its pixels).
    CameraFrame,
    /// `vision/contour`.
    Contour,
    /// `grasp/plan`.
    GraspPlan,
    /// `grasp/tracked`.
    TrackedGrasp,
    /// `force/setpoint`.
    ForceSetpoint,
    /// `control/command`.
    ControlCommand,
    /// `plant/state`.
    PlantState,
}

impl Stream {
    /// Every stream, in `ipc_types::STREAMS`' order.
    pub const ALL: [Stream; 7] = [
        Stream::CameraFrame,
        Stream::Contour,
        Stream::GraspPlan,
        Stream::TrackedGrasp,
        Stream::ForceSetpoint,
        Stream::ControlCommand,
        Stream::PlantState,
    ];

    /// The service name, e.g. `plant/state`.
    pub fn name(self) -> &'static str {
        match self {
            Stream::CameraFrame => ipc_types::CAMERA_FRAME.name,
            Stream::Contour => Contour::SERVICE.name,
            Stream::GraspPlan => GraspPlan::SERVICE.name,
            Stream::TrackedGrasp => TrackedGrasp::SERVICE.name,
            Stream::ForceSetpoint => ForceSetpoint::SERVICE.name,
            Stream::ControlCommand => ControlCommand::SERVICE.name,
            Stream::PlantState => PlantState::SERVICE.name,
        }
    }

    /// The stream of service `name`, if a bridge carries it (heartbeats are not bridged).
    pub fn from_name(name: &str) -> Option<Stream> {
        Stream::ALL.into_iter().find(|s| s.name() == name)
    }

    /// The payload's type name, the one iceoryx2 pins for the service (for `camera/frame`, its
    /// user header's).
    pub fn type_name(self) -> &'static str {
        match self {
            Stream::CameraFrame => "ipc_types::messages::FrameHeader",
            Stream::Contour => "ipc_types::messages::Contour",
            Stream::GraspPlan => "ipc_types::messages::GraspPlan",
            Stream::TrackedGrasp => "ipc_types::messages::TrackedGrasp",
            Stream::ForceSetpoint => "ipc_types::messages::ForceSetpoint",
            Stream::ControlCommand => "ipc_types::messages::ControlCommand",
            Stream::PlantState => "ipc_types::messages::PlantState",
        }
    }

    /// The key expression of the stream in `pipeline`: `dexpipe/<pipeline>/<stream>`.
    pub fn key(self, pipeline: &str) -> String {
        format!("{KEY_ROOT}/{pipeline}/{}", self.name())
    }
}

/// Why a received payload was dropped.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum Dropped {
    /// The attachment does not name the key's type (or is missing).
    #[error("type {got:?}, expected {expected}")]
    WrongType {
        /// The key's type name.
        expected: &'static str,
        /// What the attachment said (lossy UTF-8), empty when missing.
        got: String,
    },
    /// The payload's length is not the type's.
    #[error("{got} bytes, expected {expected}")]
    WrongLength {
        /// The type's length (for a frame: the header's and its pixels').
        expected: usize,
        /// The payload's.
        got: usize,
    },
    /// The message was written under another schema version.
    #[error("schema version {got}, this build reads {SCHEMA_VERSION}")]
    SchemaVersion {
        /// The message's version.
        got: u32,
    },
    /// The message does not validate.
    #[error("invalid message: {0}")]
    Invalid(String),
    /// The import queue was full (the local side does not keep up).
    #[error("import queue full")]
    QueueFull,
}

/// Counts of dropped payloads, by reason.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct DropCounts {
    /// [`Dropped::WrongType`].
    pub wrong_type: u64,
    /// [`Dropped::WrongLength`].
    pub wrong_length: u64,
    /// [`Dropped::SchemaVersion`].
    pub schema_version: u64,
    /// [`Dropped::Invalid`].
    pub invalid: u64,
    /// [`Dropped::QueueFull`].
    pub queue_full: u64,
}

impl DropCounts {
    /// Counts one drop.
    pub fn count(&mut self, why: &Dropped) {
        let slot = match why {
            Dropped::WrongType { .. } => &mut self.wrong_type,
            Dropped::WrongLength { .. } => &mut self.wrong_length,
            Dropped::SchemaVersion { .. } => &mut self.schema_version,
            Dropped::Invalid(_) => &mut self.invalid,
            Dropped::QueueFull => &mut self.queue_full,
        };
        *slot = slot.saturating_add(1);
    }

    /// Every drop.
    pub fn total(&self) -> u64 {
        [
            self.wrong_type,
            self.wrong_length,
            self.schema_version,
            self.invalid,
            self.queue_full,
        ]
        .into_iter()
        .fold(0, u64::saturating_add)
    }
}

/// The bytes of `message` as they lie in memory (the wire form).
pub fn message_bytes<T: Message>(message: &T) -> &[u8] {
    // SAFETY: `T: Message` is `repr(C)` plain data (integers, floats and arrays of them) whose
    // every byte is initialised: publishers zero a sample before they fill it, and
    // `Message::zeroed` starts every other value from zeros. The slice borrows `message`.
    unsafe {
        core::slice::from_raw_parts(
            core::ptr::from_ref(message).cast::<u8>(),
            core::mem::size_of::<T>(),
        )
    }
}

fn check_type(stream: Stream, attachment: Option<&[u8]>) -> Result<(), Dropped> {
    let expected = stream.type_name();
    match attachment {
        Some(tag) if tag == expected.as_bytes() => Ok(()),
        other => Err(Dropped::WrongType {
            expected,
            got: other.map_or_else(String::new, |t| String::from_utf8_lossy(t).into_owned()),
        }),
    }
}

/// Reads a `T` from exactly `size_of::<T>()` bytes (any alignment).
fn read_plain<T: Message>(bytes: &[u8]) -> Result<T, Dropped> {
    let expected = core::mem::size_of::<T>();
    if bytes.len() != expected {
        return Err(Dropped::WrongLength {
            expected,
            got: bytes.len(),
        });
    }
    // SAFETY: the length is the type's; `T: Message` is plain data made of integers, floats
    // and arrays of them, for which every bit pattern is a value (enums travel as integers and
    // are checked by `validate`); `read_unaligned` needs no alignment.
    Ok(unsafe { core::ptr::read_unaligned(bytes.as_ptr().cast::<T>()) })
}

/// The message of `stream` (not `camera/frame`) in a payload received with `attachment`.
pub fn decode<T: Message>(
    stream: Stream,
    attachment: Option<&[u8]>,
    bytes: &[u8],
) -> Result<T, Dropped> {
    check_type(stream, attachment)?;
    let message: T = read_plain(bytes)?;
    let version = message.header().schema_version;
    if version != SCHEMA_VERSION {
        return Err(Dropped::SchemaVersion { got: version });
    }
    message
        .validate()
        .map_err(|e| Dropped::Invalid(e.to_string()))?;
    Ok(message)
}

/// The wire form of a frame: its header's bytes, then its pixels.
pub fn frame_bytes(header: &FrameHeader, pixels: &[u8]) -> Vec<u8> {
    // SAFETY: as in `message_bytes`: `FrameHeader` is plain data, zeroed before it is filled.
    let header_bytes = unsafe {
        core::slice::from_raw_parts(
            core::ptr::from_ref(header).cast::<u8>(),
            core::mem::size_of::<FrameHeader>(),
        )
    };
    let mut out = Vec::with_capacity(header_bytes.len() + pixels.len());
    out.extend_from_slice(header_bytes);
    out.extend_from_slice(pixels);
    out
}

/// A `camera/frame` payload received with `attachment`: the header and its pixels.
pub fn decode_frame<'b>(
    attachment: Option<&[u8]>,
    bytes: &'b [u8],
) -> Result<(FrameHeader, &'b [u8]), Dropped> {
    check_type(Stream::CameraFrame, attachment)?;
    let header_len = core::mem::size_of::<FrameHeader>();
    if bytes.len() < header_len {
        return Err(Dropped::WrongLength {
            expected: header_len,
            got: bytes.len(),
        });
    }
    let (head, pixels) = bytes.split_at(header_len);
    // SAFETY: `head` has the header's length; `FrameHeader` is plain data (integers, floats,
    // arrays), every bit pattern a value; `read_unaligned` needs no alignment.
    let header: FrameHeader = unsafe { core::ptr::read_unaligned(head.as_ptr().cast()) };
    if header.header.schema_version != SCHEMA_VERSION {
        return Err(Dropped::SchemaVersion {
            got: header.header.schema_version,
        });
    }
    header
        .validate(pixels.len())
        .map_err(|e| Dropped::Invalid(e.to_string()))?;
    if pixels.len() != header.payload_len() {
        return Err(Dropped::WrongLength {
            expected: header_len + header.payload_len(),
            got: bytes.len(),
        });
    }
    Ok((header, pixels))
}

#[cfg(test)]
mod tests {
    use super::*;
    use ipc_types::MsgHeader;

    fn state() -> PlantState {
        let mut s = PlantState::zeroed();
        s.header = MsgHeader {
            seq: 1,
            stamp_ns: 10,
            origin_stamp_ns: 10,
            schema_version: SCHEMA_VERSION,
            reserved: 0,
        };
        s.status = ipc_types::PlantStatus::Ok.to_wire();
        s
    }

    fn tag(stream: Stream) -> Option<&'static [u8]> {
        Some(stream.type_name().as_bytes())
    }

    #[test]
    fn a_message_round_trips_through_its_bytes() {
        let s = state();
        let back: PlantState = decode(
            Stream::PlantState,
            tag(Stream::PlantState),
            message_bytes(&s),
        )
        .expect("valid");
        assert_eq!(message_bytes(&back), message_bytes(&s));
    }

    #[test]
    fn wrong_type_length_and_version_are_told_apart() {
        let s = state();
        let bytes = message_bytes(&s);
        assert!(matches!(
            decode::<PlantState>(Stream::PlantState, tag(Stream::GraspPlan), bytes),
            Err(Dropped::WrongType { .. })
        ));
        assert!(matches!(
            decode::<PlantState>(Stream::PlantState, None, bytes),
            Err(Dropped::WrongType { .. })
        ));
        assert_eq!(
            decode::<PlantState>(
                Stream::PlantState,
                tag(Stream::PlantState),
                &bytes[..bytes.len() - 1]
            ),
            Err(Dropped::WrongLength {
                expected: bytes.len(),
                got: bytes.len() - 1
            })
        );
        let mut old = state();
        old.header.schema_version = SCHEMA_VERSION + 1;
        assert_eq!(
            decode::<PlantState>(
                Stream::PlantState,
                tag(Stream::PlantState),
                message_bytes(&old)
            ),
            Err(Dropped::SchemaVersion {
                got: SCHEMA_VERSION + 1
            })
        );
        let mut zero_seq = state();
        zero_seq.header.seq = 0;
        assert!(matches!(
            decode::<PlantState>(
                Stream::PlantState,
                tag(Stream::PlantState),
                message_bytes(&zero_seq)
            ),
            Err(Dropped::Invalid(_))
        ));
    }

    #[test]
    fn a_frame_must_carry_the_pixels_its_header_announces() {
        let mut header = FrameHeader {
            width_px: 4,
            height_px: 2,
            stride_bytes: 4,
            format: ipc_types::PixelFormat::Mono8.to_wire(),
            ..FrameHeader::default()
        };
        header.header = state().header;
        let pixels = [7u8; 8];
        let bytes = frame_bytes(&header, &pixels);
        let (back, px) = decode_frame(tag(Stream::CameraFrame), &bytes).expect("valid");
        assert_eq!((back.width_px, px), (4, &pixels[..]));
        assert!(matches!(
            decode_frame(tag(Stream::CameraFrame), &bytes[..bytes.len() - 1]),
            Err(Dropped::WrongLength { .. } | Dropped::Invalid(_))
        ));
        let mut longer = bytes.clone();
        longer.push(0);
        assert!(matches!(
            decode_frame(tag(Stream::CameraFrame), &longer),
            Err(Dropped::WrongLength { .. })
        ));
        assert!(matches!(
            decode_frame(tag(Stream::CameraFrame), &bytes[..10]),
            Err(Dropped::WrongLength { .. })
        ));
    }

    #[test]
    fn every_stream_has_a_key_under_its_pipeline() {
        for s in Stream::ALL {
            assert_eq!(Stream::from_name(s.name()), Some(s));
            assert_eq!(s.key("p"), format!("dexpipe/p/{}", s.name()));
        }
        assert_eq!(Stream::from_name("health/camera-ingest"), None);
        assert_eq!(Stream::ALL.map(Stream::name), ipc_types::STREAMS);
    }
}
