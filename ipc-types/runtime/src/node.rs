//! One process's connection to a pipeline run: the iceoryx2 node under the run's prefix, and
//! the service builders every port goes through, so that every opener uses the service's one
//! [`ServiceDef`].

use core::time::Duration;
use std::sync::Arc;

use iceoryx2::node::NodeWaitFailure;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::{event, publish_subscribe};
use ipc_types::{Message, ServiceDef};

use crate::counters::Counters;
use crate::error::{service_err, TransportError};

/// The iceoryx2 service variant used across processes.
pub type Ipc = ipc::Service;

/// Environment variable through which the supervisor hands every child the run's prefix.
pub const PREFIX_ENV: &str = "DEXPIPE_PREFIX";
/// Environment variable through which the supervisor hands every child its name in the
/// pipeline file (`[processes.<name>]`): the name of its node and of its heartbeat service
/// `health/<name>`, which is where the supervisor listens.
pub const PROCESS_ENV: &str = "DEXPIPE_PROCESS";
/// Prefix used when neither the command line nor the environment names one.
pub const DEFAULT_PREFIX: &str = "dexpipe_";

/// The iceoryx2 configuration of a run with `prefix`: every shared-memory segment and every
/// file in the iceoryx2 root directory starts with it.
pub fn config_for_prefix(prefix: &str) -> Result<Config, TransportError> {
    quiet_iceoryx2_log();
    let mut config = Config::global_config().clone();
    config.global.prefix =
        FileName::new(prefix.as_bytes()).map_err(|err| TransportError::Prefix {
            prefix: prefix.to_string(),
            reason: format!("{err:?}"),
        })?;
    Ok(config)
}

/// iceoryx2 logs through its own logger; keep it to errors (it would warn on every start that
/// no iceoryx2 config file exists, which is expected) unless `IOX2_LOG_LEVEL` says otherwise.
pub(crate) fn quiet_iceoryx2_log() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| iceoryx2::prelude::set_log_level_from_env_or(LogLevel::Error));
}

/// Installs iceoryx2's SIGINT/SIGTERM handlers now. iceoryx2 0.10 installs them at the first
/// look for a termination request (a node's or a wait set's wait), not with the node: until
/// then either signal kills the process by its default action, and what the node created stays
/// in shared memory. The look consumes a request that came meanwhile, so it is raised again.
fn handle_termination_signals_now(node: &Node<Ipc>) {
    // Its only errors are a termination request and an interrupt.
    if node.wait(Duration::ZERO).is_err() {
        // SAFETY: raise has no memory effects; the handler now installed records it.
        unsafe {
            libc::raise(libc::SIGTERM);
        }
    }
}

/// SIGINT and SIGTERM blocked on this thread while it lives (pending ones are delivered when
/// it drops, to whatever handler is installed by then).
struct TerminationSignalsBlocked {
    previous: libc::sigset_t,
}

impl TerminationSignalsBlocked {
    fn new() -> Self {
        // SAFETY: the sets are plain data initialised by sigemptyset before use; the calls
        // only change this thread's signal mask.
        unsafe {
            let mut set: libc::sigset_t = std::mem::zeroed();
            let mut previous: libc::sigset_t = std::mem::zeroed();
            libc::sigemptyset(&mut set);
            libc::sigaddset(&mut set, libc::SIGINT);
            libc::sigaddset(&mut set, libc::SIGTERM);
            libc::pthread_sigmask(libc::SIG_BLOCK, &set, &mut previous);
            Self { previous }
        }
    }
}

impl Drop for TerminationSignalsBlocked {
    fn drop(&mut self) {
        // SAFETY: restores the mask saved in `new`.
        unsafe {
            libc::pthread_sigmask(libc::SIG_SETMASK, &self.previous, std::ptr::null_mut());
        }
    }
}

/// The prefix named by [`PREFIX_ENV`], else [`DEFAULT_PREFIX`].
pub fn prefix_from_env() -> String {
    std::env::var(PREFIX_ENV).unwrap_or_else(|_| DEFAULT_PREFIX.to_string())
}

/// The process name named by [`PROCESS_ENV`], else `default` (the binary's own name, for a
/// process started by hand). A name that is not a valid node name is refused by
/// [`Transport::open`].
pub fn process_from_env(default: &str) -> String {
    std::env::var(PROCESS_ENV)
        .ok()
        .filter(|name| !name.is_empty())
        .unwrap_or_else(|| default.to_string())
}

/// One process's connection to a pipeline run: an iceoryx2 node under the run's prefix.
///
/// Its ports are made by the methods of the files that define them: [`Transport::publisher`],
/// [`Transport::subscriber`], [`Transport::frame_publisher`], [`Transport::frame_subscriber`],
/// [`Transport::heartbeat`].
pub struct Transport {
    node: Node<Ipc>,
    process: String,
    prefix: String,
    counters: Arc<Counters>,
}

impl core::fmt::Debug for Transport {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Transport")
            .field("process", &self.process)
            .field("prefix", &self.prefix)
            .finish()
    }
}

/// Makes the prefix's global management segment owner-only (0600).
///
/// Every file iceoryx2 0.10 creates for a run is its owner's alone (0600) but one: the node
/// counter every node of the prefix increments for its id,
/// `/dev/shm/<prefix><40 hex>_node.<version>.global_mgmt`, is created world-writable on
/// purpose (`enable_global_access`), so that any user's node can join the prefix. A run is one
/// user's: its first node takes that away, so that another user can neither change the counter
/// nor create a node under the prefix. Files of other prefixes (`<prefix>x_...`) are not
/// matched; a file of another owner cannot be changed and is left as it is.
fn restrict_global_management(prefix: &str) {
    use std::os::unix::fs::PermissionsExt;
    let Ok(entries) = std::fs::read_dir("/dev/shm") else {
        return;
    };
    for entry in entries.flatten() {
        let name = entry.file_name();
        let Some(rest) = name.to_str().and_then(|n| n.strip_prefix(prefix)) else {
            continue;
        };
        let (hash, tail) = rest.split_at(rest.len().min(40));
        let ours = hash.len() == 40
            && hash.bytes().all(|b| b.is_ascii_hexdigit())
            && tail.starts_with("_node.")
            && tail.ends_with(".global_mgmt");
        if ours {
            let path = entry.path();
            if let Err(err) =
                std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o600))
            {
                log::debug!("cannot make {} owner-only: {err}", path.display());
            }
        }
    }
}

impl Transport {
    /// Opens the transport of `process` under `prefix`; the prefix's node counter becomes
    /// owner-only (see `restrict_global_management`).
    pub fn open(process: &str, prefix: &str) -> Result<Self, TransportError> {
        let config = config_for_prefix(prefix)?;
        let node_err = |reason: String| TransportError::Node {
            process: process.to_string(),
            reason,
        };
        let name = NodeName::new(process).map_err(|err| node_err(format!("{err:?}")))?;
        // The node is listed alive once created, before its handlers exist: SIGINT/SIGTERM
        // wait (blocked) until they do, so that a signal in between is handled, not fatal.
        let blocked = TerminationSignalsBlocked::new();
        let node = NodeBuilder::new()
            .name(&name)
            .config(&config)
            .signal_handling_mode(SignalHandlingMode::HandleTerminationRequests)
            .create::<Ipc>()
            .map_err(|err| node_err(format!("{err:?}")))?;
        handle_termination_signals_now(&node);
        drop(blocked);
        restrict_global_management(prefix);
        Ok(Self {
            node,
            process: process.to_string(),
            prefix: prefix.to_string(),
            counters: Arc::default(),
        })
    }

    /// The process name.
    pub fn process(&self) -> &str {
        &self.process
    }

    /// The run's prefix.
    pub fn prefix(&self) -> &str {
        &self.prefix
    }

    /// The counters reported in this process's heartbeat.
    pub fn counters(&self) -> &Arc<Counters> {
        &self.counters
    }

    /// The underlying node, for inspection tools (service listing).
    pub fn node(&self) -> &Node<Ipc> {
        &self.node
    }

    /// Sleeps for `period`; false once SIGINT or SIGTERM has been received. A sleep cut short
    /// by another signal (the SIGCONT after a SIGSTOP) is not one: the next look checks for a
    /// termination request.
    pub fn sleep(&self, period: Duration) -> bool {
        match self.node.wait(period) {
            Ok(()) => true,
            Err(NodeWaitFailure::TerminationRequest) => false,
            Err(NodeWaitFailure::Interrupt) => self.node.wait(Duration::ZERO).is_ok(),
        }
    }

    /// The event service paired with the publish-subscribe service `name` (its publishers
    /// notify, its subscribers listen), sized by `def`'s QoS.
    pub(crate) fn event_service(
        &self,
        def: &ServiceDef,
        name: &str,
    ) -> Result<event::PortFactory<Ipc>, TransportError> {
        let service_name = ServiceName::new(name).map_err(|err| service_err(name, err))?;
        self.node
            .service_builder(&service_name)
            .event()
            .max_notifiers(def.qos.max_publishers)
            .max_listeners(def.qos.max_subscribers)
            .max_nodes(def.qos.max_nodes)
            .open_or_create()
            .map_err(|err| service_err(name, err))
    }

    /// The publish-subscribe service `name` of `T`, with `T`'s QoS.
    pub(crate) fn pubsub<T: Message>(
        &self,
        name: &str,
    ) -> Result<publish_subscribe::PortFactory<Ipc, T, ()>, TransportError> {
        let qos = T::SERVICE.qos;
        let service_name = ServiceName::new(name).map_err(|err| service_err(name, err))?;
        self.node
            .service_builder(&service_name)
            .publish_subscribe::<T>()
            .history_size(qos.history)
            .subscriber_max_buffer_size(qos.subscriber_buffer)
            .max_publishers(qos.max_publishers)
            .max_subscribers(qos.max_subscribers)
            .max_nodes(qos.max_nodes)
            .enable_safe_overflow(qos.safe_overflow)
            .open_or_create()
            .map_err(|err| service_err(name, err))
    }
}
