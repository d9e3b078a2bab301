//! The dexpipe IPC contract: what travels between the processes, and on which service.
//!
//! - [`messages`]: the `#[repr(C)]`, [`ZeroCopySend`] message of every stream, with the common
//!   [`MsgHeader`] (seq, stamp, origin stamp, schema version), fixed capacities, compile-time
//!   layout assertions and one validation function per type;
//! - [`services`]: one [`ServiceDef`] per service (name and QoS), used by every opener, and the
//!   [`Message`] trait that ties each message type to its service.
//!
//! This crate is data and definitions only: it does not link the iceoryx2 runtime (only
//! `ZeroCopySend`'s trait and derive, from `iceoryx2-bb-elementary-traits` and
//! `iceoryx2-bb-derive-macros`). The transport that carries these messages (node, ports,
//! waiter, heartbeat, admin, the child-process contract) is `dexpipe-runtime`.
//!
//! ```
//! use ipc_types::{Message, PlantState, PlantStatus, IDENTITY_TRANSFORM, SCHEMA_VERSION};
//!
//! assert_eq!(<PlantState as Message>::SERVICE.name, "plant/state");
//! let mut state = PlantState::zeroed();
//! state.header.seq = 1;
//! state.header.schema_version = SCHEMA_VERSION;
//! state.status = PlantStatus::Ok.to_wire();
//! state.world_from_camera = IDENTITY_TRANSFORM;
//! state.world_from_object = IDENTITY_TRANSFORM;
//! assert_eq!(state.validate(), Ok(()));
//! ```

pub mod layouts;
pub mod messages;
pub mod services;

/// The derive of [`ZeroCopySend`] (`#[derive(ZeroCopySend)]` on a `#[repr(C)]` type; the trait
/// of the same name must be in scope, which importing this name does).
pub use iceoryx2_bb_derive_macros::ZeroCopySend;
/// Marks a type that can be sent through shared memory (no pointers, no heap, a stable
/// layout). The same trait iceoryx2 requires of a payload.
pub use iceoryx2_bb_elementary_traits::zero_copy_send::ZeroCopySend;
pub use messages::*;
pub use services::*;
