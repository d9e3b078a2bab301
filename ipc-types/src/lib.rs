//! The dexpipe IPC contract.
//!
//! Every process of the pipeline depends on this crate and nothing else of ours for its
//! communication:
//!
//! - [`messages`]: the `#[repr(C)]`, [`ZeroCopySend`] message of every stream, with the common
//!   [`MsgHeader`] (seq, stamp, origin stamp, schema version), fixed capacities, compile-time
//!   layout assertions and one validation function per type;
//! - [`services`]: one [`ServiceDef`] per service (name and QoS), used by every opener;
//! - [`child`]: the child-process contract (arguments, settings file, exit codes) as one
//!   `main` every process binary calls;
//! - [`transport`]: the node under a run's prefix, typed publishers (loan, write in place,
//!   send, notify), typed subscribers woken through a [`Waiter`], the camera frame slice
//!   service and the 10 Hz [`Heartbeat`].
//!
//! Only this crate depends on iceoryx2 directly.
//!
//! ```no_run
//! use ipc_types::{PlantState, Transport, Waiter, Woken, HEARTBEAT_PERIOD};
//! # fn main() -> Result<(), ipc_types::TransportError> {
//! let transport = Transport::open("example", "dexpipe_example_")?;
//! let states = transport.subscriber::<PlantState>()?;
//! let mut heartbeat = transport.heartbeat()?;
//! let waiter = Waiter::new()?;
//! let on_state = waiter.attach(&states)?;
//! let on_beat = waiter.every(HEARTBEAT_PERIOD)?;
//! let mut woken = Woken::default();
//! while waiter.wait(HEARTBEAT_PERIOD, &mut woken)?.is_ok() {
//!     if woken.fired(&on_state) {
//!         while let Some(state) = states.receive() {
//!             println!("sim time {} ns", state.sim_time_ns);
//!         }
//!     }
//!     if woken.fired(&on_beat) {
//!         heartbeat.beat()?;
//!     }
//! }
//! # Ok(())
//! # }
//! ```

pub mod admin;
pub mod child;
pub mod messages;
pub mod services;
pub mod transport;

pub use iceoryx2::prelude::ZeroCopySend;
pub use messages::*;
pub use services::*;
pub use transport::*;
