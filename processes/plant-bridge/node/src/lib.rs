//! The plant-bridge process: the plant played by a device over UDP (PROTOCOL.md).
//!
//! Every `control/command` becomes a command frame sent to `device_address` at once; every
//! state frame the device sends to `local_address` that is valid, from the device's address
//! and newer than the last one (sequence numbers per device session) is published as
//! `plant/state`. Everything else is dropped and counted ([`LinkCounters`]): lost (sequence
//! gaps), duplicated, reordered, late, corrupt (length, magic, version, CRC, field) and
//! foreign datagrams, and deadline misses and device restarts. When no state frame is accepted
//! within `receive_deadline_periods` control periods of the last, `plant/state` is published
//! once with status `Fault` (the last state's fields) and then once per heartbeat period
//! until the device answers again, which it does by itself (a restarted device has a new
//! session and its numbers start again). Nothing is published before the device's first
//! frame. The counters are in the heartbeat's status text (so in the recording) and logged
//! when the process stops.
//!
//! Threads: the main loop waits on `control/command` (a [`Waiter`]) and keeps the heartbeat;
//! a receiving thread blocks on the socket with the deadline as its timeout and publishes
//! `plant/state` through its own transport node (the runtime's waiter wakes on iceoryx2
//! events and timers only).

use std::net::{SocketAddr, UdpSocket};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, MutexGuard, PoisonError};
use std::time::Duration;

use dexpipe_runtime::{monotonic_now_ns, Transport, TransportError, Waiter, Woken};
use dexpipe_world::{InvalidSetting, Model};
use ipc_types::{ControlCommand, PlantState, ProcessState, HEARTBEAT_PERIOD};
use plant_bridge::link::Dropped;
use plant_bridge::{
    CommandFrame, FingerCommand, FingerState, FingerTruth, Frame, Header, Kind, LinkCounters,
    ReceiveLink, SimulationExtension, StateFrame, MAX_FINGERS,
};
use serde::Deserialize;

/// The process name: its node name and its heartbeat service `health/plant-bridge`.
pub const PROCESS_NAME: &str = "plant-bridge";

/// The settings of the process (`[processes.plant-bridge.settings]`); every key is optional.
#[derive(Debug, Clone, PartialEq, Eq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BridgeSettings {
    /// Where the device receives command frames, `host:port`.
    pub device_address: String,
    /// Where the bridge receives state frames, `host:port`; state frames are accepted only
    /// from `device_address`.
    pub local_address: String,
    /// Control periods (`hand.control_period_s`) without an accepted state frame after which
    /// `plant/state` says `Fault`, 1..=1000.
    pub receive_deadline_periods: u32,
}

impl Default for BridgeSettings {
    fn default() -> Self {
        Self {
            device_address: "127.0.0.1:47101".into(),
            local_address: "127.0.0.1:47100".into(),
            receive_deadline_periods: 3,
        }
    }
}

/// `text` as a socket address, or the setting `key` it is invalid for.
pub fn socket_address(key: &str, text: &str) -> Result<SocketAddr, InvalidSetting> {
    text.parse().map_err(|e| {
        InvalidSetting::new(
            key,
            format!("{text:?} is not an address host:port with a numeric host ({e})"),
        )
    })
}

impl BridgeSettings {
    /// Checks every key.
    pub fn validate(&self, model: &Model) -> Result<(), InvalidSetting> {
        self.addresses()?;
        if !(1..=1000).contains(&self.receive_deadline_periods) {
            return Err(InvalidSetting::new(
                "receive_deadline_periods",
                format!("must be in 1..=1000, got {}", self.receive_deadline_periods),
            ));
        }
        let _ = self.deadline(model);
        Ok(())
    }

    /// (device, local) addresses.
    pub fn addresses(&self) -> Result<(SocketAddr, SocketAddr), InvalidSetting> {
        Ok((
            socket_address("device_address", &self.device_address)?,
            socket_address("local_address", &self.local_address)?,
        ))
    }

    /// The receive deadline for `model`'s control period.
    pub fn deadline(&self, model: &Model) -> Duration {
        Duration::from_secs_f64(
            model.hand.control_period_s * f64::from(self.receive_deadline_periods),
        )
    }
}

// ---------------------------------------------------------------------------------------------
// The wire contract <-> the frames (both directions: the fake hand uses the inverses)
// ---------------------------------------------------------------------------------------------

/// The command frame of `command` (its header and `state_seq` left to the caller).
pub fn command_frame(command: &ControlCommand) -> CommandFrame {
    let mut frame = CommandFrame {
        phase: command.phase,
        status: command.status,
        num_fingers: command.num_fingers.min(MAX_FINGERS as u32),
        ..CommandFrame::default()
    };
    for (out, f) in frame.fingers.iter_mut().zip(&command.fingers) {
        *out = FingerCommand {
            actuator_force_n: f.actuator_force_n,
            position_setpoint_m: f.position_setpoint_m,
            force_setpoint_n: f.force_setpoint_n,
            mode: f.mode,
            motion: f.motion,
            preshape_id: f.preshape_id,
            bears_load: f.bears_load,
            preshape_point_m: f.preshape_point_m,
            preshape_direction: f.preshape_direction,
        };
    }
    frame
}

/// The `control/command` a command frame carries (the device side's view of it).
pub fn control_command(frame: &CommandFrame) -> ControlCommand {
    let mut command = ControlCommand {
        phase: frame.phase,
        status: frame.status,
        num_fingers: frame.num_fingers,
        ..ControlCommand::default()
    };
    command.header.seq = frame.header.seq;
    command.state_seq = frame.state_seq;
    for (out, f) in command.fingers.iter_mut().zip(&frame.fingers) {
        *out = ipc_types::FingerCommand {
            actuator_force_n: f.actuator_force_n,
            position_setpoint_m: f.position_setpoint_m,
            force_setpoint_n: f.force_setpoint_n,
            mode: f.mode,
            motion: f.motion,
            preshape_id: f.preshape_id,
            bears_load: f.bears_load,
            preshape_point_m: f.preshape_point_m,
            preshape_direction: f.preshape_direction,
        };
    }
    command
}

/// Fills `plant/state` from a state frame: the device's fields, and the simulation's truths
/// when the frame carries them (zeros otherwise: object status free, no slip).
pub fn fill_state(frame: &StateFrame, msg: &mut PlantState) {
    msg.sim_time_ns = frame.header.stamp_ns;
    msg.num_fingers = frame.num_fingers;
    msg.status = frame.status;
    msg.rejected_commands = frame.rejected_commands;
    msg.approach_complete = frame.approach_complete;
    let sim = frame.simulation.unwrap_or_default();
    for ((out, f), t) in msg.fingers.iter_mut().zip(&frame.fingers).zip(&sim.fingers) {
        out.position_m = f.position_m;
        out.velocity_m_per_s = f.velocity_m_per_s;
        out.force_n = f.force_n;
        out.in_contact = f.in_contact;
        out.preshape_id = f.preshape_id;
        out.moving = f.moving;
        out.sliding = t.sliding;
        out.tangential_force_n = t.tangential_force_n;
    }
    msg.world_from_camera = frame.world_from_camera;
    msg.object_status = sim.object_status;
    msg.world_from_object = sim.world_from_object;
    msg.max_displacement_m = sim.max_displacement_m;
    msg.max_rotation_rad = sim.max_rotation_rad;
    msg.first_slip_ns = sim.first_slip_ns;
}

/// The state frame of a simulated `plant/state` (with its simulation extension; header and
/// `command_seq` left to the caller).
pub fn state_frame(msg: &PlantState) -> StateFrame {
    let mut frame = StateFrame {
        num_fingers: msg.num_fingers.min(MAX_FINGERS as u32),
        status: msg.status,
        rejected_commands: msg.rejected_commands,
        approach_complete: msg.approach_complete,
        world_from_camera: msg.world_from_camera,
        ..StateFrame::default()
    };
    let mut sim = SimulationExtension {
        object_status: msg.object_status,
        world_from_object: msg.world_from_object,
        max_displacement_m: msg.max_displacement_m,
        max_rotation_rad: msg.max_rotation_rad,
        first_slip_ns: msg.first_slip_ns,
        ..SimulationExtension::default()
    };
    for ((f, t), m) in frame
        .fingers
        .iter_mut()
        .zip(sim.fingers.iter_mut())
        .zip(&msg.fingers)
    {
        *f = FingerState {
            position_m: m.position_m,
            velocity_m_per_s: m.velocity_m_per_s,
            force_n: m.force_n,
            in_contact: m.in_contact,
            preshape_id: m.preshape_id,
            moving: m.moving,
        };
        *t = FingerTruth {
            sliding: m.sliding,
            tangential_force_n: m.tangential_force_n,
        };
    }
    frame.simulation = Some(sim);
    frame
}

/// A session number for a sender starting now: non-zero, different at each start.
pub fn new_session() -> u32 {
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.subsec_nanos() ^ (d.as_secs() as u32).rotate_left(16))
        .unwrap_or(0);
    (nanos ^ std::process::id().rotate_left(8)).max(1)
}

// ---------------------------------------------------------------------------------------------
// The node
// ---------------------------------------------------------------------------------------------

/// What the bridge publishes for a datagram or a deadline.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Publish {
    /// An accepted state frame.
    State(StateFrame),
    /// The deadline passed: the last state with status Fault.
    Fault(StateFrame),
}

/// The bridge's logic without sockets or transport: commands in, frames out; datagrams in,
/// states to publish out.
#[derive(Debug, Clone)]
pub struct BridgeNode {
    session: u32,
    command_seq: u64,
    link: ReceiveLink,
    last_state: Option<StateFrame>,
    /// The device's `command_seq` in the last accepted state.
    applied_seq: u64,
    commands_sent: u64,
}

impl BridgeNode {
    /// A bridge with session `session` (non-zero) and a receive deadline of `deadline`.
    pub fn new(session: u32, deadline: Duration) -> Self {
        Self {
            session: session.max(1),
            command_seq: 0,
            link: ReceiveLink::new(Kind::State, deadline.as_nanos() as u64),
            last_state: None,
            applied_seq: 0,
            commands_sent: 0,
        }
    }

    /// The command frame of `command` at `now_ns`, numbered.
    pub fn on_command(&mut self, now_ns: u64, command: &ControlCommand) -> CommandFrame {
        self.command_seq += 1;
        self.commands_sent += 1;
        let mut frame = command_frame(command);
        frame.header = Header {
            session: self.session,
            seq: self.command_seq,
            stamp_ns: now_ns,
        };
        frame.state_seq = self.link.newest_seq().unwrap_or(0);
        frame
    }

    /// A datagram received at `now_ns`; `from_device` is false when it came from another
    /// address. Returns the state to publish, if it is accepted.
    pub fn on_datagram(
        &mut self,
        now_ns: u64,
        bytes: &[u8],
        from_device: bool,
    ) -> Result<StateFrame, Dropped> {
        match self.link.on_datagram(now_ns, bytes, from_device)? {
            Frame::State(state) => {
                self.last_state = Some(state);
                self.applied_seq = state.command_seq;
                Ok(state)
            }
            Frame::Command(_) => Err(Dropped::WrongKind),
        }
    }

    /// At `now_ns`: the Fault state to publish when the deadline has just passed.
    pub fn on_time(&mut self, now_ns: u64) -> Option<StateFrame> {
        if self.link.check_deadline(now_ns) {
            self.fault_state()
        } else {
            None
        }
    }

    /// The last state with status Fault (none before the first state).
    pub fn fault_state(&self) -> Option<StateFrame> {
        self.last_state.map(|mut s| {
            s.status = 2;
            s
        })
    }

    /// How long until the deadline passes, from `now_ns` (none when it cannot: before the
    /// first state or after it passed).
    pub fn until_deadline(&self, now_ns: u64) -> Option<Duration> {
        self.link
            .deadline_at()
            .map(|at| Duration::from_nanos(at.saturating_sub(now_ns)))
    }

    /// Command frames sent.
    pub fn commands_sent(&self) -> u64 {
        self.commands_sent
    }

    /// The `command_seq` the device reported applied in its last accepted state.
    pub fn applied_seq(&self) -> u64 {
        self.applied_seq
    }

    /// The deadline passed and no state came since.
    pub fn faulted(&self) -> bool {
        self.link.expired()
    }

    /// The counters.
    pub fn counters(&self) -> &LinkCounters {
        self.link.counters()
    }

    /// The state and status text for the heartbeat.
    pub fn health(&self) -> (ProcessState, String) {
        let c = self.counters();
        let state = if !self.link.connected() {
            ProcessState::Degraded
        } else if self.faulted() {
            ProcessState::Fault
        } else {
            ProcessState::Running
        };
        let what = if !self.link.connected() {
            "no device"
        } else if self.faulted() {
            "silent"
        } else {
            "ok"
        };
        // The heartbeat's text holds 96 bytes: the counters in short (all of them are
        // logged when the process stops).
        (
            state,
            format!(
                "{what}; lost={} dup={} reord={} late={} bad={} foreign={} miss={} resync={}",
                c.lost,
                c.duplicated,
                c.reordered,
                c.late,
                c.corrupt(),
                c.foreign,
                c.deadline_misses,
                c.resyncs
            ),
        )
    }
}

/// Why the node stopped other than by a signal.
#[derive(Debug, thiserror::Error)]
pub enum NodeError {
    /// The settings are unusable.
    #[error("invalid plant-bridge settings: {0}")]
    Settings(#[from] InvalidSetting),
    /// The transport failed.
    #[error(transparent)]
    Transport(#[from] TransportError),
    /// The socket failed.
    #[error("UDP socket on {address}: {source}")]
    Socket {
        /// The local address.
        address: SocketAddr,
        /// The error.
        source: std::io::Error,
    },
    /// The receiving thread failed.
    #[error("receiving thread: {0}")]
    Receiver(String),
}

fn lock(node: &Mutex<BridgeNode>) -> MutexGuard<'_, BridgeNode> {
    node.lock().unwrap_or_else(PoisonError::into_inner)
}

/// Sets the flag when dropped: the receiving thread stops however the main loop ends.
struct StopOnDrop(Arc<AtomicBool>);

impl Drop for StopOnDrop {
    fn drop(&mut self) {
        self.0.store(true, Ordering::SeqCst);
    }
}

/// The process loop: `control/command` to the device, the device's frames on `plant/state`,
/// and the heartbeat, until SIGINT or SIGTERM.
pub fn run(
    settings: BridgeSettings,
    model: &Model,
    transport: &Transport,
) -> Result<(), NodeError> {
    settings.validate(model)?;
    let (device, local) = settings.addresses()?;
    let socket = UdpSocket::bind(local).map_err(|source| NodeError::Socket {
        address: local,
        source,
    })?;
    let rx_socket = socket.try_clone().map_err(|source| NodeError::Socket {
        address: local,
        source,
    })?;
    let node = Arc::new(Mutex::new(BridgeNode::new(
        new_session(),
        settings.deadline(model),
    )));
    let stop = Arc::new(AtomicBool::new(false));
    let _stop_guard = StopOnDrop(stop.clone());
    let receiver = {
        let (node, stop, prefix) = (node.clone(), stop.clone(), transport.prefix().to_string());
        std::thread::Builder::new()
            .name("plant-bridge-rx".into())
            .spawn(move || receive(&rx_socket, device, &node, &stop, &prefix))
            .map_err(|e| NodeError::Receiver(e.to_string()))?
    };
    let commands = transport.subscriber::<ControlCommand>()?;
    let waiter = Waiter::new()?;
    let on_command = waiter.attach(&commands)?;
    let cycles = transport.cycle_timer(Some(Duration::from_secs_f64(model.hand.control_period_s)));
    let mut heartbeat = transport
        .heartbeat()?
        .start(&waiter, lock(&node).health())?;
    log::info!("bridging to the device at {device}, receiving on {local}");
    let mut woken = Woken::default();
    let mut warned_send = false;
    while let Ok(()) = waiter.wait(HEARTBEAT_PERIOD, &mut woken)? {
        if woken.fired(&on_command) {
            while let Some(command) = commands.receive() {
                let cycle = cycles.start();
                let frame = lock(&node).on_command(monotonic_now_ns(), &command);
                match socket.send_to(&frame.encode(), device) {
                    Ok(_) => warned_send = false,
                    Err(e) if !warned_send => {
                        log::warn!("sending command {} to {device}: {e}", frame.header.seq);
                        warned_send = true;
                    }
                    Err(_) => {}
                }
                cycle.finish();
            }
        }
        if receiver.is_finished() {
            break;
        }
        heartbeat.report_if_due(&woken, || lock(&node).health())?;
    }
    stop.store(true, Ordering::SeqCst);
    let received = receiver
        .join()
        .map_err(|_| NodeError::Receiver("panicked".into()))?;
    {
        let node = lock(&node);
        log::info!(
            "link counters at stop: commands={} applied={} {}",
            node.commands_sent(),
            node.applied_seq(),
            node.counters()
        );
    }
    received?;
    heartbeat.last_beat("stopping on a signal");
    Ok(())
}

/// The receiving thread: state frames to `plant/state`, the deadline's Fault, until `stop`.
fn receive(
    socket: &UdpSocket,
    device: SocketAddr,
    node: &Mutex<BridgeNode>,
    stop: &AtomicBool,
    prefix: &str,
) -> Result<(), NodeError> {
    let transport = Transport::open(PROCESS_NAME, prefix)?;
    let mut states = transport.publisher::<PlantState>()?;
    let local = socket.local_addr().map_err(|source| NodeError::Socket {
        address: device,
        source,
    })?;
    let socket_err = |source| NodeError::Socket {
        address: local,
        source,
    };
    socket.set_nonblocking(true).map_err(socket_err)?;
    let mut buf = [0u8; 2048];
    let mut warned = false;
    let mut last_fault_ns = 0u64;
    let repeat_ns = HEARTBEAT_PERIOD.as_nanos() as u64;
    while !stop.load(Ordering::SeqCst) {
        let now = monotonic_now_ns();
        let timeout = lock(node)
            .until_deadline(now)
            .unwrap_or(Duration::from_millis(20))
            .clamp(Duration::from_micros(20), Duration::from_millis(20));
        if wait_readable(socket, timeout).map_err(socket_err)? {
            // Every datagram waiting, each accepted state published in order.
            loop {
                let (n, from) = match socket.recv_from(&mut buf) {
                    Ok(got) => got,
                    Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => break,
                    Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
                    // Loopback reports an earlier send's unreachable port here; not a state.
                    Err(e) if e.kind() == std::io::ErrorKind::ConnectionRefused => continue,
                    Err(e) => return Err(socket_err(e)),
                };
                let now = monotonic_now_ns();
                let result = lock(node).on_datagram(now, &buf[..n], from == device);
                match result {
                    Ok(state) => {
                        warned = false;
                        states.publish(None, |m| fill_state(&state, m))?;
                    }
                    Err(why) => {
                        if !warned {
                            log::warn!("dropped a datagram of {n} bytes from {from}: {why:?}");
                            warned = true;
                        } else {
                            log::trace!("dropped a datagram from {from}: {why:?}");
                        }
                    }
                }
            }
        }
        let now = monotonic_now_ns();
        let fault = {
            let mut node = lock(node);
            match node.on_time(now) {
                Some(fault) => {
                    // Once per burst of misses (a slow host misses now and then).
                    let misses = node.counters().deadline_misses;
                    if misses == 1 || misses.is_multiple_of(100) {
                        log::warn!(
                            "no state frame within the deadline: plant/state Fault until the \
                             device answers (deadline miss {misses})"
                        );
                    } else {
                        log::debug!("deadline miss {misses}: plant/state Fault");
                    }
                    Some(fault)
                }
                None if node.faulted() && now.saturating_sub(last_fault_ns) >= repeat_ns => {
                    node.fault_state()
                }
                None => None,
            }
        };
        if fault.is_some() {
            last_fault_ns = now;
        }
        if let Some(state) = fault {
            states.publish(None, |m| fill_state(&state, m))?;
        }
    }
    Ok(())
}

/// Waits until `socket` has a datagram or `timeout` passes (to the microsecond: the deadline
/// is a few milliseconds, and a socket's own receive timeout counts in scheduler ticks).
pub fn wait_readable(socket: &UdpSocket, timeout: Duration) -> std::io::Result<bool> {
    use std::os::fd::AsRawFd;
    let mut fd = libc::pollfd {
        fd: socket.as_raw_fd(),
        events: libc::POLLIN,
        revents: 0,
    };
    let ts = libc::timespec {
        tv_sec: timeout.as_secs() as libc::time_t,
        tv_nsec: libc::c_long::from(timeout.subsec_nanos() as i32),
    };
    // SAFETY: one valid pollfd that outlives the call, a valid timespec, no signal mask.
    let n = unsafe { libc::ppoll(&mut fd, 1, &ts, std::ptr::null()) };
    if n < 0 {
        let e = std::io::Error::last_os_error();
        return if e.kind() == std::io::ErrorKind::Interrupted {
            Ok(false)
        } else {
            Err(e)
        };
    }
    Ok(n > 0)
}

#[cfg(test)]
mod tests;
