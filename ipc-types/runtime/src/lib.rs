//! The dexpipe IPC runtime: the iceoryx2 transport that carries the messages of the
//! `ipc-types` contract, and what every process does with it.
//!
//! - the transport: the node under a run's prefix ([`Transport`]), typed publishers (loan,
//!   write in place, send, notify: [`Publisher`]), typed subscribers that validate every
//!   message ([`Subscriber`]), the camera frame slice service ([`FramePublisher`],
//!   [`FrameSubscriber`]), the 10 Hz [`Heartbeat`] with its [`Counters`], and the [`Waiter`]
//!   that sleeps on subscribers and timerfd intervals;
//! - [`admin`]: listing a run's nodes and services, removing what dead processes left;
//! - [`child`]: the child-process contract (arguments, settings file, exit codes) as one
//!   `main` every process binary calls.
//!
//! Only this crate depends on iceoryx2 directly. It does not re-export the contract: a user
//! names the messages from `ipc_types` and the ports from `dexpipe_runtime`.
//!
//! ```no_run
//! use dexpipe_runtime::{Transport, Waiter, Woken};
//! use ipc_types::{PlantState, HEARTBEAT_PERIOD};
//! # fn main() -> Result<(), dexpipe_runtime::TransportError> {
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
mod clock;
mod counters;
mod error;
mod frame;
mod heartbeat;
mod input;
mod node;
mod publisher;
mod subscriber;
mod timer;
mod waiter;

pub use clock::monotonic_now_ns;
pub use counters::{CounterSnapshot, Counters};
pub use error::TransportError;
pub use frame::{Frame, FramePublisher, FrameSubscriber};
pub use heartbeat::Heartbeat;
pub use node::{config_for_prefix, prefix_from_env, Ipc, Transport, DEFAULT_PREFIX, PREFIX_ENV};
pub use publisher::Publisher;
pub use subscriber::{Received, Subscriber};
pub use waiter::{Attachment, Stop, Waiter, Wakeable, Woken};
