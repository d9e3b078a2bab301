//! The exact bytes of every message, kept in the recording beside its visual entities, so that
//! a run can be replayed into a pipeline (`dexpipe-recording replay`) and summarised from the
//! recording alone (`dexpipe-recording summary`).
//!
//! Layout in the recording:
//! - the static entity `raw` holds `schema_version` (a Scalar: the [`SCHEMA_VERSION`] of the
//!   tap that wrote it) — a reader refuses a recording of another version — and, once the tap
//!   has closed the recording, `messages_logged` (a reader refuses a recording without it as
//!   cut short);
//! - each stream has the entity `raw/<service>` (`raw/plant/state`, `raw/health/<process>`,
//!   ...), one row per recorded message on the `stamp` and `seq` timelines, with one Blob
//!   component `bytes`: the `#[repr(C)]` message as it was in shared memory, its
//!   [`MsgHeader`] (seq, stamps, schema version) first;
//! - `raw/camera/frame`'s `bytes` are the [`FrameHeader`] followed by the `stride * height`
//!   pixel bytes, for the frames logged at `image_rate_hz` only (the others are not kept).

use ipc_types::{FrameHeader, Message, MsgHeader, CAMERA_FRAME, SCHEMA_VERSION};
use re_sdk::RecordingStream;
use re_sdk_types::{components, AnyValues};

/// The static entity that holds the recording's schema version.
pub const RAW_ROOT: &str = "raw";
/// The component of [`RAW_ROOT`] that holds the schema version.
pub const SCHEMA_VERSION_FIELD: &str = "schema_version";
/// The Blob component of `raw/<service>` that holds one message's bytes.
pub const BYTES_FIELD: &str = "bytes";
/// The component of [`RAW_ROOT`], logged statically as the recorder closes the recording,
/// that holds the number of messages it logged: a recording without it was cut short.
pub const END_FIELD: &str = "messages_logged";

/// The entity of a stream's raw messages.
pub fn entity(service: &str) -> String {
    format!("{RAW_ROOT}/{service}")
}

/// Logs the recording's schema version, once, statically.
pub fn log_schema_version(rec: &RecordingStream) -> Result<(), re_sdk::RecordingStreamError> {
    rec.log_static(
        RAW_ROOT,
        &AnyValues::default().with_component::<components::Scalar>(
            SCHEMA_VERSION_FIELD,
            [f64::from(SCHEMA_VERSION)],
        ),
    )
}

/// Marks the recording closed by its recorder, after `messages_logged` messages (the last
/// thing logged).
pub fn log_end(
    rec: &RecordingStream,
    messages_logged: u64,
) -> Result<(), re_sdk::RecordingStreamError> {
    rec.log_static(
        RAW_ROOT,
        &AnyValues::default()
            .with_component::<components::Scalar>(END_FIELD, [messages_logged as f64]),
    )
}

/// Logs one message's bytes (from [`message_bytes`] or [`frame_bytes`]) on `raw/<service>`
/// (the time cursor is at its stamp).
pub fn log_bytes(
    rec: &RecordingStream,
    service: &str,
    bytes: Vec<u8>,
) -> Result<(), re_sdk::RecordingStreamError> {
    rec.log(
        entity(service),
        &AnyValues::default().with_component::<components::Blob>(BYTES_FIELD, [bytes]),
    )
}

/// The bytes of `message`, as it lies in shared memory.
pub fn message_bytes<T: Message>(message: &T) -> &[u8] {
    // SAFETY: a `Message` is `#[repr(C)]` integers, floats and arrays of them, and a received
    // one lies in a shared-memory sample that its publisher zeroed before filling it in
    // place, so all `size_of::<T>()` bytes, padding included, are initialised; the slice
    // borrows `message` and does not outlive it.
    unsafe {
        std::slice::from_raw_parts((message as *const T).cast::<u8>(), std::mem::size_of::<T>())
    }
}

/// Logs `message`'s bytes on `raw/<service>` (the time cursor is at its stamp).
pub fn log_message<T: Message>(
    rec: &RecordingStream,
    service: &str,
    message: &T,
) -> Result<(), re_sdk::RecordingStreamError> {
    log_bytes(rec, service, message_bytes(message).to_vec())
}

/// Logs a frame's header and its pixel bytes on `raw/camera/frame`.
pub fn log_frame(
    rec: &RecordingStream,
    header: &FrameHeader,
    pixels: &[u8],
) -> Result<(), re_sdk::RecordingStreamError> {
    log_bytes(rec, CAMERA_FRAME.name, frame_bytes(header, pixels))
}

/// A frame's header followed by its pixel bytes: what `raw/camera/frame` keeps of it.
pub fn frame_bytes(header: &FrameHeader, pixels: &[u8]) -> Vec<u8> {
    let mut bytes = Vec::with_capacity(std::mem::size_of::<FrameHeader>() + pixels.len());
    bytes.extend_from_slice(frame_header_bytes(header));
    bytes.extend_from_slice(pixels);
    bytes
}

fn frame_header_bytes(header: &FrameHeader) -> &[u8] {
    // SAFETY: as in `message_bytes`: `FrameHeader` is `#[repr(C)]` integers, floats and
    // arrays of them, and the one the tap hands here is the user header of a shared-memory
    // sample its publisher wrote whole.
    unsafe {
        std::slice::from_raw_parts(
            (header as *const FrameHeader).cast::<u8>(),
            std::mem::size_of::<FrameHeader>(),
        )
    }
}

/// Why recorded bytes are not a message of this schema.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum DecodeError {
    /// The bytes are not the size of the type (another layout).
    #[error("{service}: {len} bytes, expected {expected} (another message layout)")]
    Size {
        /// The stream.
        service: String,
        /// Bytes found.
        len: usize,
        /// The type's size.
        expected: usize,
    },
    /// The header carries another schema version.
    #[error("{service}: schema version {found}, this build speaks {SCHEMA_VERSION}")]
    SchemaVersion {
        /// The stream.
        service: String,
        /// The version in the header.
        found: u32,
    },
}

/// Copies `bytes` into a `T`: the exact message that was recorded.
fn copy_into<T: Copy>(zeroed: T, bytes: &[u8]) -> T {
    let mut value = zeroed;
    let n = std::mem::size_of::<T>().min(bytes.len());
    // SAFETY: callers pass `T` made of integers, floats and arrays of them (a `Message` or
    // `FrameHeader`), for which every bit pattern is valid; at most `size_of::<T>()` bytes
    // are written into `value`, which the source cannot overlap.
    unsafe {
        std::ptr::copy_nonoverlapping(bytes.as_ptr(), (&mut value as *mut T).cast::<u8>(), n);
    }
    value
}

fn check_version(service: &str, header: &MsgHeader) -> Result<(), DecodeError> {
    if header.schema_version != SCHEMA_VERSION {
        return Err(DecodeError::SchemaVersion {
            service: service.to_string(),
            found: header.schema_version,
        });
    }
    Ok(())
}

/// The message of type `T` recorded as `bytes` on `service`.
pub fn decode_message<T: Message>(service: &str, bytes: &[u8]) -> Result<T, DecodeError> {
    let expected = std::mem::size_of::<T>();
    if bytes.len() != expected {
        return Err(DecodeError::Size {
            service: service.to_string(),
            len: bytes.len(),
            expected,
        });
    }
    let message = copy_into(T::zeroed(), bytes);
    check_version(service, message.header())?;
    Ok(message)
}

/// The frame recorded as `bytes`: its header and its pixel bytes.
pub fn decode_frame(bytes: &[u8]) -> Result<(FrameHeader, &[u8]), DecodeError> {
    let header_len = std::mem::size_of::<FrameHeader>();
    let size_error = |expected| DecodeError::Size {
        service: CAMERA_FRAME.name.to_string(),
        len: bytes.len(),
        expected,
    };
    if bytes.len() < header_len {
        return Err(size_error(header_len));
    }
    let header = copy_into(FrameHeader::default(), &bytes[..header_len]);
    check_version(CAMERA_FRAME.name, &header.header)?;
    let pixels = &bytes[header_len..];
    if pixels.len() != header.payload_len() {
        return Err(size_error(header_len + header.payload_len()));
    }
    Ok((header, pixels))
}

#[cfg(test)]
mod tests {
    use super::*;
    use ipc_types::{PlantState, PlantStatus, IDENTITY_TRANSFORM};

    fn state() -> PlantState {
        let mut state = PlantState::zeroed();
        state.header.seq = 7;
        state.header.stamp_ns = 1_000;
        state.header.schema_version = SCHEMA_VERSION;
        state.status = PlantStatus::Ok.to_wire();
        state.world_from_camera = IDENTITY_TRANSFORM;
        state.world_from_object = IDENTITY_TRANSFORM;
        state.num_fingers = 3;
        state.fingers[1].force_n = 1.25;
        state
    }

    #[test]
    fn a_message_comes_back_byte_for_byte() {
        let state = state();
        let back: PlantState =
            decode_message("plant/state", message_bytes(&state)).expect("decodes");
        assert_eq!(message_bytes(&back), message_bytes(&state));
        assert_eq!(back.fingers[1].force_n, 1.25);
    }

    #[test]
    fn another_size_or_schema_version_is_refused() {
        let state = state();
        let bytes = message_bytes(&state);
        assert!(matches!(
            decode_message::<PlantState>("plant/state", &bytes[1..]),
            Err(DecodeError::Size { .. })
        ));
        let mut other = state;
        other.header.schema_version = SCHEMA_VERSION + 1;
        assert_eq!(
            decode_message::<PlantState>("plant/state", message_bytes(&other)),
            Err(DecodeError::SchemaVersion {
                service: "plant/state".into(),
                found: SCHEMA_VERSION + 1
            })
        );
    }

    #[test]
    fn a_frame_keeps_its_header_and_pixels() {
        let mut header = FrameHeader::default();
        header.header.schema_version = SCHEMA_VERSION;
        header.header.seq = 3;
        header.width_px = 3;
        header.height_px = 2;
        header.stride_bytes = 4;
        let pixels: Vec<u8> = (0..8).collect();
        let mut bytes = frame_header_bytes(&header).to_vec();
        bytes.extend_from_slice(&pixels);
        let (back, back_pixels) = decode_frame(&bytes).expect("decodes");
        assert_eq!(back, header);
        assert_eq!(back_pixels, &pixels[..]);
        assert!(decode_frame(&bytes[..bytes.len() - 1]).is_err());
    }
}
