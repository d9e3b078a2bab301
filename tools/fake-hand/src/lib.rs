//! The fake hand: the plant simulator (`plant_simulator_node::PlantNode`, the same mapping
//! of commands and states as the `plant-simulator` process) behind the UDP plant protocol of
//! PROTOCOL.md, as a device would be, on its own clock (`hand.control_period_s`, 1 kHz by
//! default; `plant.speedup` scales it, `plant.realtime` is ignored: a device never waits for
//! its host).
//!
//! Every period it applies the command frames that arrived from `bridge_address` in order
//! (stale, duplicated, corrupt or foreign ones are dropped and counted as the bridge counts),
//! steps the simulation and sends its state frame, with the simulation extension, to
//! `bridge_address` through the seeded [`Injector`] of `[impairment]`. Its only IPC is its
//! heartbeat (the supervisor's readiness and liveness), whose status text carries the
//! injected counts.
//!
//! `injection_log` (a path) gets one line per datagram decision while an impairment is set
//! (`seq=N drop`, `seq=N delay_ns=D copies=C held_back=B`), and a `summary` line once per
//! heartbeat period and at exit: what was injected, and what a receiver of the sent stream
//! counts (`expected: accepted=... lost=... duplicated=... reordered=... late=...`).

use std::fs::File;
use std::io::{BufWriter, Write};
use std::net::{SocketAddr, UdpSocket};
use std::path::PathBuf;

use dexpipe_runtime::{monotonic_now_ns, Transport, TransportError, Waiter, Woken};
use dexpipe_world::{InvalidSetting, Model};
use ipc_types::{PlantState as PlantStateMsg, ProcessState, HEARTBEAT_PERIOD};
use plant_bridge::impair::Decision;
use plant_bridge::{Frame, Header, Impairment, Injector, Kind, LinkCounters, ReceiveLink};
use plant_bridge_node::{control_command, new_session, socket_address, state_frame};
use plant_simulator_node::{PlantNode, PlantSettings};
use serde::Deserialize;

/// The process name: its heartbeat service `health/fake-hand`.
pub const PROCESS_NAME: &str = "fake-hand";

/// The settings of the process (`[processes.fake-hand.settings]`); every key is optional.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FakeHandSettings {
    /// Where the fake hand receives command frames (the bridge's `device_address`).
    pub local_address: String,
    /// Where it sends state frames (the bridge's `local_address`); command frames are
    /// accepted only from there.
    pub bridge_address: String,
    /// What to do to the state frames on their way.
    pub impairment: Impairment,
    /// The injection log's path (none: no log).
    pub injection_log: Option<PathBuf>,
    /// The simulated plant: the `plant-simulator` process's settings table.
    pub plant: PlantSettings,
    /// Answer each command frame at once (apply it, step, send), stepping on the clock only
    /// after a period without one: a benchmark's device, for the round trip of the bridge
    /// itself (a real device keeps its clock; the default).
    pub lockstep: bool,
}

impl Default for FakeHandSettings {
    fn default() -> Self {
        Self {
            local_address: "127.0.0.1:47101".into(),
            bridge_address: "127.0.0.1:47100".into(),
            impairment: Impairment::default(),
            injection_log: None,
            plant: PlantSettings::default(),
            lockstep: false,
        }
    }
}

impl FakeHandSettings {
    /// Checks every key.
    pub fn validate(&self, model: &Model) -> Result<(), InvalidSetting> {
        self.addresses()?;
        self.impairment
            .validate()
            .map_err(|e| InvalidSetting::new(format!("impairment.{}", e.key), e.reason))?;
        self.plant.validate(model).map_err(|e| {
            if e.key.starts_with("world.") || e.key.starts_with("hand.") {
                e
            } else {
                InvalidSetting::new(format!("plant.{}", e.key), e.reason)
            }
        })
    }

    /// (local, bridge) addresses.
    pub fn addresses(&self) -> Result<(SocketAddr, SocketAddr), InvalidSetting> {
        Ok((
            socket_address("local_address", &self.local_address)?,
            socket_address("bridge_address", &self.bridge_address)?,
        ))
    }
}

/// The fake hand without sockets or transport: command datagrams in, state datagrams out.
#[derive(Debug, Clone)]
pub struct FakeHand {
    plant: PlantNode,
    session: u32,
    seq: u64,
    commands: ReceiveLink,
    applied_seq: u64,
    injector: Injector<Vec<u8>>,
    log_decisions: bool,
}

impl FakeHand {
    /// A fake hand of validated `settings` with session `session`.
    pub fn new(
        settings: &FakeHandSettings,
        model: &Model,
        session: u32,
    ) -> Result<Self, InvalidSetting> {
        Ok(Self {
            plant: PlantNode::new(&settings.plant, model)?,
            session: session.max(1),
            seq: 0,
            commands: ReceiveLink::new(Kind::Command, u64::MAX),
            applied_seq: 0,
            injector: Injector::new(settings.impairment),
            log_decisions: !settings.impairment.is_perfect(),
        })
    }

    /// A datagram received at `now_ns` (`from_bridge` false: from another address): an
    /// in-order command frame is applied, anything else counted and dropped.
    pub fn on_datagram(&mut self, now_ns: u64, bytes: &[u8], from_bridge: bool) -> bool {
        if let Ok(Frame::Command(frame)) = self.commands.on_datagram(now_ns, bytes, from_bridge) {
            self.applied_seq = frame.header.seq;
            if let Err(e) = self.plant.on_command(&control_command(&frame)) {
                log::debug!("command {} rejected: {e}", frame.header.seq);
            }
            true
        } else {
            false
        }
    }

    /// One period at `now_ns`: steps the plant, queues its state frame, and returns the
    /// datagrams due now and the log lines of the decision.
    pub fn tick(&mut self, now_ns: u64) -> (Vec<Vec<u8>>, Option<String>) {
        let state = self.plant.step();
        let mut msg = PlantStateMsg::default();
        PlantNode::fill(&state, &mut msg);
        self.seq += 1;
        let mut frame = state_frame(&msg);
        frame.header = Header {
            session: self.session,
            seq: self.seq,
            stamp_ns: msg.sim_time_ns,
        };
        frame.command_seq = self.applied_seq;
        let decision = self
            .injector
            .push(now_ns, self.seq, frame.encode().to_vec());
        let line = self.log_decisions.then(|| match decision {
            Decision::Drop => format!("seq={} drop", self.seq),
            Decision::Delay {
                delay_ns,
                copies,
                held_back,
            } => format!(
                "seq={} delay_ns={delay_ns} copies={copies} held_back={held_back}",
                self.seq
            ),
        });
        let due = self.injector.due(now_ns);
        (due.into_iter().map(|(_, d)| d).collect(), line)
    }

    /// The summary line of the injection log.
    pub fn summary(&self) -> String {
        let i = self.injector.injected();
        format!(
            "summary offered={} dropped={} duplicated={} held_back={} sent={} expected: {}",
            i.offered, i.dropped, i.duplicated, i.held_back, i.sent, i.expected
        )
    }

    /// What the fake hand counted of the bridge's command frames.
    pub fn command_counters(&self) -> &LinkCounters {
        self.commands.counters()
    }

    /// The heartbeat's state and status text.
    pub fn health(&self) -> (ProcessState, String) {
        let (state, text) = self.plant.health(self.applied_seq > 0);
        let i = self.injector.injected();
        // The heartbeat's text holds 96 bytes; the injection log has everything.
        (
            state,
            format!(
                "{text}; drop={} dup={} held={}",
                i.dropped, i.duplicated, i.held_back
            ),
        )
    }
}

/// Why the fake hand stopped other than by a signal.
#[derive(Debug, thiserror::Error)]
pub enum FakeHandError {
    /// The settings are unusable.
    #[error("invalid fake-hand settings: {0}")]
    Settings(#[from] InvalidSetting),
    /// The transport failed.
    #[error(transparent)]
    Transport(#[from] TransportError),
    /// The socket or the log failed.
    #[error("{what}: {source}")]
    Io {
        /// What failed.
        what: String,
        /// The error.
        source: std::io::Error,
    },
}

fn failed(what: impl Into<String>) -> impl FnOnce(std::io::Error) -> FakeHandError {
    let what = what.into();
    move |source| FakeHandError::Io { what, source }
}

/// The process loop, until SIGINT or SIGTERM.
pub fn run(
    settings: FakeHandSettings,
    model: &Model,
    transport: &Transport,
) -> Result<(), FakeHandError> {
    settings.validate(model)?;
    let (local, bridge) = settings.addresses()?;
    let mut hand = FakeHand::new(&settings, model, new_session())?;
    let socket = UdpSocket::bind(local).map_err(failed(format!("bind {local}")))?;
    socket
        .set_nonblocking(true)
        .map_err(failed("non-blocking socket"))?;
    let log = match &settings.injection_log {
        Some(path) => Some(BufWriter::new(
            File::create(path).map_err(failed(format!("create {}", path.display())))?,
        )),
        None => None,
    };
    let period = settings.plant.tick(model.hand.control_period_s);
    let mut io = Io {
        socket,
        bridge,
        log,
        warned: false,
    };
    log::info!("fake hand on {local}, sending to {bridge} every {period:?}");
    if settings.lockstep {
        run_lockstep(&mut hand, &mut io, period, transport)?;
    } else {
        run_clocked(&mut hand, &mut io, period, transport)?;
    }
    let summary = hand.summary();
    io.write(&summary, true)?;
    log::info!("stopping: {summary}; commands {}", hand.command_counters());
    Ok(())
}

/// The socket, the bridge's address and the injection log.
struct Io {
    socket: UdpSocket,
    bridge: SocketAddr,
    log: Option<BufWriter<File>>,
    warned: bool,
}

impl Io {
    /// Applies every command frame waiting; true when one was applied.
    fn receive(&mut self, hand: &mut FakeHand) -> Result<bool, FakeHandError> {
        let mut buf = [0u8; 2048];
        let mut applied = false;
        loop {
            match self.socket.recv_from(&mut buf) {
                Ok((n, from)) => {
                    applied |= hand.on_datagram(monotonic_now_ns(), &buf[..n], from == self.bridge);
                }
                Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => return Ok(applied),
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                // Loopback reports an earlier send's unreachable port here; not ours.
                Err(e) if e.kind() == std::io::ErrorKind::ConnectionRefused => {}
                Err(e) => return Err(failed("receive")(e)),
            }
        }
    }

    /// One period of the hand: step, send what is due, log the decision.
    fn step(&mut self, hand: &mut FakeHand) -> Result<(), FakeHandError> {
        let (due, line) = hand.tick(monotonic_now_ns());
        for datagram in due {
            match self.socket.send_to(&datagram, self.bridge) {
                Ok(_) => self.warned = false,
                Err(e) if !self.warned => {
                    log::warn!("sending a state frame to {}: {e}", self.bridge);
                    self.warned = true;
                }
                Err(_) => {}
            }
        }
        match line {
            Some(line) => self.write(&line, false),
            None => Ok(()),
        }
    }

    fn write(&mut self, line: &str, flush: bool) -> Result<(), FakeHandError> {
        if let Some(log) = &mut self.log {
            writeln!(log, "{line}").map_err(failed("injection log"))?;
            if flush {
                log.flush().map_err(failed("injection log"))?;
            }
        }
        Ok(())
    }
}

/// On the device's own clock: every period, the commands received, one step, its frame.
fn run_clocked(
    hand: &mut FakeHand,
    io: &mut Io,
    period: std::time::Duration,
    transport: &Transport,
) -> Result<(), FakeHandError> {
    let waiter = Waiter::new()?;
    let on_tick = waiter.every(period)?;
    let cycles = transport.cycle_timer(Some(period));
    let mut heartbeat = transport.heartbeat()?.start(&waiter, hand.health())?;
    let mut woken = Woken::default();
    while let Ok(()) = waiter.wait(HEARTBEAT_PERIOD, &mut woken)? {
        if woken.fired(&on_tick) {
            let cycle = cycles.start();
            io.receive(hand)?;
            io.step(hand)?;
            cycle.finish();
        }
        if heartbeat.due(&woken) {
            io.write(&hand.summary(), true)?;
        }
        heartbeat.report_if_due(&woken, || hand.health())?;
    }
    heartbeat.last_beat("stopping on a signal");
    Ok(())
}

/// Lockstep: a step as soon as a command frame is applied, or after a period without one.
fn run_lockstep(
    hand: &mut FakeHand,
    io: &mut Io,
    period: std::time::Duration,
    transport: &Transport,
) -> Result<(), FakeHandError> {
    use std::time::{Duration, Instant};
    let mut heartbeat = transport.heartbeat()?;
    heartbeat.report(hand.health())?;
    let mut next_beat = Instant::now() + HEARTBEAT_PERIOD;
    let mut last_step = Instant::now();
    // A termination request interrupts the wait, and the node reports it.
    while transport.sleep(Duration::ZERO) {
        let until = (last_step + period)
            .min(next_beat)
            .saturating_duration_since(Instant::now());
        let readable = plant_bridge_node::wait_readable(&io.socket, until)
            .map_err(failed("wait for commands"))?;
        if (readable && io.receive(hand)?) || last_step.elapsed() >= period {
            last_step = Instant::now();
            io.step(hand)?;
        }
        if Instant::now() >= next_beat {
            next_beat += HEARTBEAT_PERIOD;
            io.write(&hand.summary(), true)?;
            heartbeat.report(hand.health())?;
        }
    }
    heartbeat.last_beat("stopping on a signal");
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    #[test]
    fn defaults_validate_and_keys_are_named_from_the_table() {
        let s: FakeHandSettings = toml::from_str("").expect("empty");
        s.validate(&Model::default()).expect("valid");
        let key = |text: &str| {
            toml::from_str::<FakeHandSettings>(text)
                .expect("parse")
                .validate(&Model::default())
                .expect_err("invalid")
                .key
        };
        assert_eq!(key("[impairment]\nloss = 1.5"), "impairment.loss");
        assert_eq!(key("[plant]\nspeedup = 0.0"), "plant.speedup");
        assert_eq!(key("bridge_address = \"x\""), "bridge_address");
        assert!(toml::from_str::<FakeHandSettings>("[impairment]\nlos = 0.1").is_err());
    }

    #[test]
    fn the_fake_hand_applies_commands_and_answers_with_state_frames() {
        let mut hand =
            FakeHand::new(&FakeHandSettings::default(), &Model::default(), 5).expect("hand");
        let (out, line) = hand.tick(0);
        assert!(line.is_none(), "no impairment, no log line");
        let Ok(Frame::State(s)) = plant_bridge::decode(&out[0]) else {
            panic!("a state frame");
        };
        assert_eq!((s.header.session, s.header.seq, s.command_seq), (5, 1, 0));
        assert!(s.simulation.is_some());
        let mut bridge = plant_bridge_node::BridgeNode::new(9, Duration::from_millis(3));
        let mut command = ipc_types::ControlCommand {
            num_fingers: 3,
            status: ipc_types::CommandStatus::Ok.to_wire(),
            phase: ipc_types::TaskPhase::Close.to_wire(),
            ..Default::default()
        };
        command.fingers[0].mode = ipc_types::ControlMode::Force.to_wire();
        let frame = bridge.on_command(1, &command);
        hand.on_datagram(2, &frame.encode(), false);
        assert_eq!(hand.command_counters().foreign, 1);
        hand.on_datagram(2, &frame.encode(), true);
        hand.on_datagram(2, &frame.encode(), true);
        assert_eq!(hand.command_counters().duplicated, 1);
        let (out, _) = hand.tick(1_000_000);
        let state = bridge.on_datagram(3, &out[0], true).expect("accepted");
        assert_eq!(state.command_seq, 1, "the device applied command 1");
    }
}
