//! The message types of every stream, their wire enums and their validation.
//!
//! Every type is `#[repr(C)]`, [`ZeroCopySend`](crate::ZeroCopySend), `Copy`, holds no pointers and is valid when
//! all its bytes are zero, so a publisher can zero a loaned sample in shared memory and fill it
//! in place. Variable-length data is a fixed-capacity array plus a length. Enumerations travel
//! as `u32` and are decoded with `from_wire`, which rejects unknown values.
//!
//! The types are defined one file per stream family and all re-exported here: `header` (the
//! common [`MsgHeader`] and the geometric types), `vision` (`camera/frame`, `vision/contour`),
//! `grasp` (`grasp/plan`, `grasp/tracked`), `control` (`force/setpoint`, `control/command`),
//! `plant` (`plant/state`) and `health` (`health/<process>`). This file holds what they
//! share: the schema version, the capacities, the validation helpers, and the layout
//! assertions of every type, the wire format at a glance.
//!
//! iceoryx2 compares a payload's type name when a service is opened; the payload types pin it
//! (`#[type_name]`) to their path in this module, so where a type is defined is not part of
//! the wire format.

/// Version of the message layouts in this module. Bump it whenever a layout changes; a consumer
/// drops messages whose header carries another version.
pub const SCHEMA_VERSION: u32 = 3;

/// Most points in one contour (`vision/contour`).
pub const MAX_CONTOUR_POINTS: usize = 4096;
/// Most contacts in one grasp (`grasp/plan`, `force/setpoint`, `grasp/tracked`).
pub const MAX_CONTACTS: usize = 4;
/// Most fingers of the hand (`control/command`, `plant/state`).
pub const MAX_FINGERS: usize = 4;
/// Most moves of a regrasp sequence carried in `grasp/plan`.
pub const MAX_REGRASP_STEPS: usize = 64;
/// Most boundary points carried in `grasp/plan` (the planner resamples to at most 200).
pub const MAX_BOUNDARY_POINTS: usize = 256;
/// Bytes of the force-closure grid bitmap of `grasp/plan` (one bit per (i, j) pair).
pub const GRID_BYTES: usize = MAX_BOUNDARY_POINTS * MAX_BOUNDARY_POINTS / 8;
/// Bytes of a process name in a heartbeat.
pub const PROCESS_NAME_LEN: usize = 32;
/// Bytes of the free-text status line of a heartbeat.
pub const STATUS_TEXT_LEN: usize = 96;

/// Why a received message was rejected. Holds no heap data so it can be produced in a hot
/// loop; `field` names the offending field.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct InvalidMessage {
    /// The offending field, e.g. `fingers.position_m`.
    pub field: &'static str,
    /// What is wrong with it.
    pub reason: &'static str,
}

impl core::fmt::Display for InvalidMessage {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "field `{}`: {}", self.field, self.reason)
    }
}

impl std::error::Error for InvalidMessage {}

fn invalid(field: &'static str, reason: &'static str) -> InvalidMessage {
    InvalidMessage { field, reason }
}

fn finite(field: &'static str, values: &[f64]) -> Result<(), InvalidMessage> {
    if values.iter().all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(invalid(field, "not a finite number"))
    }
}

fn finite_f32(field: &'static str, values: &[f32]) -> Result<(), InvalidMessage> {
    if values.iter().all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(invalid(field, "not a finite number"))
    }
}

fn within(field: &'static str, len: u32, capacity: usize) -> Result<usize, InvalidMessage> {
    let len = len as usize;
    if len <= capacity {
        Ok(len)
    } else {
        Err(invalid(field, "length over capacity"))
    }
}

fn flag(field: &'static str, value: u32) -> Result<bool, InvalidMessage> {
    match value {
        0 => Ok(false),
        1 => Ok(true),
        _ => Err(invalid(field, "flag is neither 0 nor 1")),
    }
}

/// Declares a `u32`-backed wire enumeration with `from_wire`, `to_wire` and `name`.
macro_rules! wire_enum {
    ($(#[$meta:meta])* pub enum $name:ident { $($(#[$vmeta:meta])* $variant:ident = $value:literal => $text:literal,)+ }) => {
        $(#[$meta])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
        pub enum $name { $($(#[$vmeta])* $variant = $value,)+ }

        impl $name {
            /// Decodes the wire value; `None` for a value this schema does not know.
            pub fn from_wire(value: u32) -> Option<Self> {
                match value { $($value => Some(Self::$variant),)+ _ => None }
            }
            /// The value that travels.
            pub fn to_wire(self) -> u32 { self as u32 }
            /// A short lower-case name for logs and recordings.
            pub fn name(self) -> &'static str { match self { $(Self::$variant => $text,)+ } }
        }

        impl core::fmt::Display for $name {
            fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result { f.write_str(self.name()) }
        }
    };
}

fn known<T>(field: &'static str, decoded: Option<T>) -> Result<T, InvalidMessage> {
    decoded.ok_or_else(|| invalid(field, "unknown enum value"))
}

fn finite_rows<const N: usize>(
    field: &'static str,
    rows: &[[f64; N]],
) -> Result<(), InvalidMessage> {
    rows.iter().try_for_each(|row| finite(field, row))
}

mod control;
mod grasp;
mod header;
mod health;
mod plant;
mod vision;

pub use control::*;
pub use grasp::*;
pub use header::*;
pub use health::*;
pub use plant::*;
pub use vision::*;

// Compile-time layout assertions: a change here is a change of the wire format and needs a
// new SCHEMA_VERSION.
macro_rules! assert_layout {
    ($($ty:ty => ($size:expr, $align:expr)),+ $(,)?) => {
        $(const _: () = {
            assert!(core::mem::size_of::<$ty>() == $size, concat!("size of ", stringify!($ty), " changed"));
            assert!(core::mem::align_of::<$ty>() == $align, concat!("alignment of ", stringify!($ty), " changed"));
        };)+
    };
}

assert_layout! {
    MsgHeader => (32, 8),
    Intrinsics => (32, 8),
    FrameHeader => (288, 8),
    Contour => (32_960, 8),
    PlanContact => (56, 8),
    RegraspStep => (56, 8),
    GraspPlan => (14_152, 8),
    TrackedGrasp => (200, 8),
    FingerCommand => (72, 8),
    ControlCommand => (344, 8),
    FingerState => (48, 8),
    PlantState => (536, 8),
    Health => (224, 8),
}
