//! The dexpipe IPC runtime: the iceoryx2 transport that carries the messages of the
//! `ipc-types` contract, and what every process does with it.
//!
//! - the transport: the node under a run's prefix ([`Transport`]), typed publishers (loan,
//!   write in place, send, notify: [`Publisher`]), typed subscribers that validate every
//!   message ([`Subscriber`]), the camera frame slice service ([`FramePublisher`],
//!   [`FrameSubscriber`]), the 10 Hz [`Heartbeat`] with its [`Counters`], and the [`Waiter`]
//!   that sleeps on subscribers and timerfd intervals;
//! - what every node loop does with it, written once: [`Waiter::attach`] reports a subscriber
//!   as fired on the first wait (what reached it before is handled like any message),
//!   [`CycleTimer`] times each unit of work against the loop's period (`last_cycle_ns`,
//!   `cycle_overruns`), [`PacedHeartbeat`] is the heartbeat on its interval (readiness, one
//!   report per beat, the last beat);
//! - [`admin`]: listing a run's nodes and services, removing what dead processes left;
//! - [`child`]: the child-process contract (arguments, settings file, exit codes) as one
//!   `main` every process binary calls.
//!
//! Only this crate depends on iceoryx2 directly. It does not re-export the contract: a user
//! names the messages from `ipc_types` and the ports from `dexpipe_runtime`, so that each
//! call site says which of the two it uses.
//!
//! A node loop:
//!
//! ```no_run
//! use std::time::Duration;
//!
//! use dexpipe_runtime::{Transport, Waiter, Woken};
//! use ipc_types::{CommandStatus, ControlCommand, PlantState, ProcessState, HEARTBEAT_PERIOD};
//! # fn main() -> Result<(), dexpipe_runtime::TransportError> {
//! let transport = Transport::open("example", "dexpipe_example_")?;
//! let states = transport.subscriber::<PlantState>()?;
//! let mut commands = transport.publisher::<ControlCommand>()?;
//! let waiter = Waiter::new()?;
//! let on_state = waiter.attach(&states)?;
//! let cycles = transport.cycle_timer(Some(Duration::from_millis(1)));
//! let health = |answered: u64| (ProcessState::Running, format!("{answered} states answered"));
//! let mut heartbeat = transport.heartbeat()?.start(&waiter, health(0))?;
//! let mut answered = 0;
//! let mut woken = Woken::default();
//! while waiter.wait(HEARTBEAT_PERIOD, &mut woken)?.is_ok() {
//!     if woken.fired(&on_state) {
//!         while let Some(state) = states.receive() {
//!             let cycle = cycles.start();
//!             commands.publish(Some(state.header.stamp_ns), |command| {
//!                 command.state_seq = state.header.seq;
//!                 command.status = CommandStatus::Ok.to_wire();
//!             })?;
//!             cycle.finish();
//!             answered += 1;
//!         }
//!     }
//!     heartbeat.report_if_due(&woken, || health(answered))?;
//! }
//! heartbeat.last_beat("stopping on a signal");
//! # Ok(())
//! # }
//! ```

pub mod admin;
pub mod child;
mod clock;
mod counters;
mod cycle;
mod error;
mod frame;
mod heartbeat;
mod input;
mod node;
mod publisher;
mod subscriber;
mod timer;
mod waiter;
mod wake;

pub use clock::monotonic_now_ns;
pub use counters::{CounterSnapshot, Counters};
pub use cycle::{Cycle, CycleTimer};
pub use error::TransportError;
pub use frame::{Frame, FramePublisher, FrameSubscriber};
pub use heartbeat::{Heartbeat, PacedHeartbeat};
pub use node::{
    config_for_prefix, prefix_from_env, process_from_env, Ipc, Transport, DEFAULT_PREFIX,
    PREFIX_ENV, PROCESS_ENV,
};
pub use publisher::Publisher;
pub use subscriber::{Received, Subscriber};
pub use waiter::{Attachment, Stop, Waiter, Wakeable, Woken};
pub use wake::Waker;
