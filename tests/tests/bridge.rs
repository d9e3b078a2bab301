//! The plant behind its hardware protocol (PROTOCOL.md): `plant-bridge` and the `fake-hand`
//! device over loopback UDP, through the supervisor. The whole default task; the same with an
//! impaired link, whose counters must equal what the fake hand injected; the fake hand killed
//! during the hold and started again; and datagrams a test sends at the bridge that are
//! corrupt or from another address.

use std::collections::BTreeMap;
use std::net::UdpSocket;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use dexpipe_runtime::{monotonic_now_ns, Subscriber, Transport};
use dexpipe_tests::*;
use ipc_types::{CommandStatus, ControlCommand, PlantState, PlantStatus, TaskPhase};
use plant_bridge::{crc32, Header, StateFrame, STATE_LEN};

const PERIOD_NS: u64 = 1_000_000;

/// Two free loopback ports: (the bridge's, the device's).
fn free_ports() -> (u16, u16) {
    let a = UdpSocket::bind("127.0.0.1:0").expect("bind");
    let b = UdpSocket::bind("127.0.0.1:0").expect("bind");
    let port = |s: &UdpSocket| s.local_addr().expect("address").port();
    (port(&a), port(&b))
}

/// config/hardware.toml on `ports`, with each (from, to) replacement made (each must apply).
fn hardware_config(ports: (u16, u16), edits: &[(&str, &str)]) -> String {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/hardware.toml");
    let mut text = std::fs::read_to_string(path).expect("config/hardware.toml");
    let mut edits: Vec<(String, String)> = edits
        .iter()
        .map(|(a, b)| (a.to_string(), b.to_string()))
        .collect();
    edits.push(("127.0.0.1:47100".into(), format!("127.0.0.1:{}", ports.0)));
    edits.push(("127.0.0.1:47101".into(), format!("127.0.0.1:{}", ports.1)));
    for (from, to) in edits {
        assert!(text.contains(&from), "hardware.toml has no {from:?}");
        text = text.replace(&from, &to);
    }
    text
}

/// Runs `config` to its end; returns the supervisor's output.
fn run_to_success(test: &str, config: &str) -> (String, Scratch) {
    let scratch = Scratch::new(test);
    let file = scratch.write("hardware.toml", config);
    let run = run_config(&file, &scratch, test, Duration::from_secs(120));
    assert_eq!(run.code, 0, "the run failed:\n{}", run.output);
    (run.output, scratch)
}

/// The `key=value` pairs after `marker` on the last line of `text` that has it.
fn counters_after(text: &str, marker: &str) -> BTreeMap<String, u64> {
    let line = text
        .lines()
        .rev()
        .find(|l| l.contains(marker))
        .unwrap_or_else(|| panic!("no line with {marker:?} in:\n{text}"));
    let rest = &line[line.find(marker).expect("marker") + marker.len()..];
    rest.split_whitespace()
        .filter_map(|kv| {
            let (k, v) = kv.split_once('=')?;
            Some((k.to_string(), v.parse().ok()?))
        })
        .collect()
}

const BRIDGE_STOP: &str = "link counters at stop:";

#[test]
fn the_default_task_over_the_bridge_and_the_fake_hand_is_held_at_the_end() {
    let _serial = serial();
    let (output, _scratch) = run_to_success("bridge_task", &hardware_config(free_ports(), &[]));
    // require_held = true: success means held at the end and never dropped.
    assert!(output.contains("result:   success"), "{output}");
    let c = counters_after(&output, BRIDGE_STOP);
    assert!(
        c["accepted"] > 5000,
        "the device's states came through: {c:?}"
    );
    assert_eq!(
        c["lost"] + c["duplicated"] + c["reordered"] + c["late"],
        0,
        "{c:?}"
    );
    assert!(
        c["applied"] > 5000,
        "the device applied the commands: {c:?}"
    );
}

#[test]
fn an_impaired_link_still_succeeds_and_the_bridge_counts_what_the_fake_hand_injected() {
    let _serial = serial();
    let scratch = Scratch::new("bridge_impaired_log");
    let log: PathBuf = scratch.path.join("injected.log");
    let mut doc: toml::Table = hardware_config(free_ports(), &[]).parse().expect("TOML");
    let hand = doc["processes"]["fake-hand"]["settings"]
        .as_table_mut()
        .expect("the fake hand's settings");
    hand.insert(
        "injection_log".into(),
        toml::Value::String(log.to_str().expect("path").into()),
    );
    hand.insert(
        "impairment".into(),
        toml::Value::Table(
            "seed = 7\nloss = 0.05\njitter_s = 0.002\nduplicate = 0.01"
                .parse()
                .expect("TOML"),
        ),
    );
    let config = toml::to_string(&doc).expect("TOML");
    let (output, _run) = run_to_success("bridge_impaired", &config);
    let injected = std::fs::read_to_string(&log).expect("the injection log");
    let summary = counters_after(&injected, "summary");
    let expected = counters_after(&injected, "expected:");
    let bridge = counters_after(&output, BRIDGE_STOP);
    // The impairments did happen (so that the comparison below can fail).
    assert!(summary["dropped"] > 100, "{summary:?}");
    assert!(summary["duplicated"] > 10, "{summary:?}");
    assert!(
        expected["reordered"] > 100,
        "2 ms of jitter reorders: {expected:?}"
    );
    for key in ["accepted", "lost", "duplicated", "reordered", "late"] {
        assert_eq!(
            bridge[key], expected[key],
            "{key}: the bridge counted {bridge:?}, the fake hand injected {expected:?}"
        );
    }
    for key in [
        "bad_length",
        "bad_magic",
        "bad_version",
        "bad_crc",
        "bad_field",
        "foreign",
    ] {
        assert_eq!(bridge[key], 0, "{key}: {bridge:?}");
    }
}

/// Everything received on `sub` so far.
fn drain<T: ipc_types::Message + Copy>(sub: &Subscriber<T>, into: &mut Vec<T>) {
    while let Some(m) = sub.receive() {
        into.push(*m);
    }
}

/// The bridge, the fake hand and the controller without vision (config/contact.toml's task).
fn loop_config(ports: (u16, u16), deadline_periods: u32) -> String {
    format!(
        r#"
[pipeline]
name = "bridge-loop"
grace_period_s = 3.0
heartbeat_timeout_s = 1.5

[hand]
fingers = 3
force_noise_sigma_n = 0.01

[processes.plant-bridge]
binary = "plant-bridge"
source = true
stop_after = ["fake-hand"]
[processes.plant-bridge.settings]
device_address = "127.0.0.1:{device}"
local_address = "127.0.0.1:{bridge}"
receive_deadline_periods = {deadline_periods}

[processes.fake-hand]
binary = "fake-hand"
source = true
depends_on = ["plant-bridge"]
restart = "on-failure"
crash_loop_backoff_s = 0.5
[processes.fake-hand.settings]
local_address = "127.0.0.1:{device}"
bridge_address = "127.0.0.1:{bridge}"
[processes.fake-hand.settings.plant.camera]
approach_s = 0.2

[processes.contact-controller]
binary = "contact-controller"
depends_on = ["plant-bridge"]
[processes.contact-controller.settings]
stale_limit_periods = 3
"#,
        bridge = ports.0,
        device = ports.1,
    )
}

fn start_loop(test: &str, config: &str) -> (Supervisor, Scratch, String) {
    let scratch = Scratch::new(test);
    let file = scratch.write("loop.toml", config);
    let prefix = unique_prefix(test);
    let logs = scratch.path.join("logs");
    let sup = Supervisor::start(&[
        "run",
        file.to_str().expect("path"),
        "--prefix",
        &prefix,
        "--log-dir",
        logs.to_str().expect("path"),
    ]);
    (sup, scratch, prefix)
}

fn ready(sup: &mut Supervisor, name: &str, not_pid: Option<u32>) -> u32 {
    let ready = format!("{name} is ready (pid ");
    let line = sup.wait_for_line(Duration::from_secs(30), |l| {
        l.contains(&ready) && ready_pid(l).is_some_and(|p| Some(p) != not_pid)
    });
    ready_pid(&line).expect("pid")
}

#[test]
fn a_killed_fake_hand_is_a_fault_within_the_deadline_and_its_restart_is_ok_again() {
    let _serial = serial();
    let deadline_periods = 5;
    let (mut sup, _scratch, prefix) =
        start_loop("bridge_kill", &loop_config(free_ports(), deadline_periods));
    let bridge_pid = ready(&mut sup, "plant-bridge", None);
    let hand_pid = ready(&mut sup, "fake-hand", None);
    ready(&mut sup, "contact-controller", None);
    let transport = Transport::open("bridge-test", &prefix).expect("transport");
    let states = transport.subscriber::<PlantState>().expect("plant/state");
    let commands = transport
        .subscriber::<ControlCommand>()
        .expect("control/command");
    let (mut seen_states, mut seen_commands) = (Vec::new(), Vec::new());
    // The hold.
    wait_until(Duration::from_secs(20), "the controller holds", || {
        drain(&states, &mut seen_states);
        drain(&commands, &mut seen_commands);
        seen_commands
            .iter()
            .rev()
            .take(50)
            .filter(|c| c.phase == TaskPhase::Hold.to_wire())
            .count()
            >= 50
    });
    drain(&states, &mut seen_states);
    let killed_ns = monotonic_now_ns();
    send_signal(hand_pid, libc::SIGKILL);
    let is_fault = |s: &PlantState| s.status == PlantStatus::Fault.to_wire();
    let mut fault = None;
    wait_until(Duration::from_secs(5), "plant/state Fault", || {
        drain(&states, &mut seen_states);
        drain(&commands, &mut seen_commands);
        fault = seen_states
            .iter()
            .position(|s| is_fault(s) && s.header.stamp_ns > killed_ns);
        fault.is_some()
    });
    let fault_at = fault.expect("a fault");
    let fault = seen_states[fault_at];
    let last_ok = seen_states[..fault_at]
        .iter()
        .rev()
        .find(|s| !is_fault(s))
        .copied()
        .unwrap_or_else(|| panic!("no Ok state before the Fault"));
    let silence_ns = fault.header.stamp_ns - last_ok.header.stamp_ns;
    // The deadline, and two periods for the scheduling of a busy test machine (one was
    // passed by 50 us once, with the test suite running beside it).
    assert!(
        silence_ns <= (u64::from(deadline_periods) + 2) * PERIOD_NS,
        "Fault {silence_ns} ns after the last state, deadline {deadline_periods} periods"
    );
    let mut safe = None;
    wait_until(Duration::from_secs(5), "the safe command", || {
        drain(&commands, &mut seen_commands);
        safe = seen_commands
            .iter()
            .find(|c| {
                c.status == CommandStatus::Safe.to_wire()
                    && c.header.stamp_ns >= fault.header.stamp_ns
            })
            .copied();
        safe.is_some()
    });
    let after_ns = safe.expect("safe").header.stamp_ns - fault.header.stamp_ns;
    eprintln!("plant/state Fault {silence_ns} ns after the last state, the safe command {after_ns} ns after it");
    // The supervisor starts the fake hand again; the same bridge says Ok again.
    let again = ready(&mut sup, "fake-hand", Some(hand_pid));
    assert_ne!(again, hand_pid);
    let mut ok_again = false;
    wait_until(Duration::from_secs(10), "plant/state Ok again", || {
        drain(&states, &mut seen_states);
        ok_again = seen_states[fault_at..]
            .iter()
            .any(|s| !is_fault(s) && s.header.stamp_ns > fault.header.stamp_ns);
        ok_again
    });
    assert!(process_alive(bridge_pid), "the bridge was not restarted");
    let bridge_starts = sup
        .seen
        .iter()
        .filter(|l| l.contains("plant-bridge is ready (pid "))
        .count();
    assert_eq!(bridge_starts, 1, "the bridge was not restarted");
    drop((states, commands, transport));
    sup.signal(libc::SIGINT);
    let code = sup.wait_exit(Duration::from_secs(30));
    assert!(code == 0 || code == 1, "exit {code}:\n{}", sup.output());
    let c = counters_after(&sup.output(), BRIDGE_STOP);
    assert!(c["resyncs"] >= 1 && c["deadline_misses"] >= 1, "{c:?}");
    assert!(
        leftovers(&prefix).is_empty(),
        "left {:?}",
        leftovers(&prefix)
    );
    // Checked last, so that the restart above is checked whatever the controller does.
    assert!(
        after_ns <= 3 * PERIOD_NS,
        "the controller's safe command came {after_ns} ns after plant/state Fault (expected \
         within 3 periods: a controller that acts on plant/state's status)"
    );
}

/// A valid state frame numbered `seq` of session 77, stamped `seq` ms.
fn state(seq: u64) -> [u8; STATE_LEN] {
    let mut s = StateFrame {
        header: Header {
            session: 77,
            seq,
            stamp_ns: seq * PERIOD_NS,
        },
        num_fingers: 3,
        status: 1,
        ..StateFrame::default()
    };
    for (i, row) in s.world_from_camera.iter_mut().enumerate() {
        row[i] = 1.0;
    }
    s.encode()
}

#[test]
fn corrupt_stale_and_foreign_datagrams_are_dropped_and_counted_never_published() {
    let _serial = serial();
    let (bridge_port, device_port) = free_ports();
    let config = format!(
        r#"
[pipeline]
name = "bridge-corrupt"
[processes.plant-bridge]
binary = "plant-bridge"
source = true
[processes.plant-bridge.settings]
device_address = "127.0.0.1:{device_port}"
local_address = "127.0.0.1:{bridge_port}"
receive_deadline_periods = 1000
"#
    );
    let (mut sup, _scratch, prefix) = start_loop("bridge_corrupt", &config);
    ready(&mut sup, "plant-bridge", None);
    let transport = Transport::open("bridge-test", &prefix).expect("transport");
    let states = transport.subscriber::<PlantState>().expect("plant/state");
    let device = UdpSocket::bind(("127.0.0.1", device_port)).expect("the device's address");
    let stranger = UdpSocket::bind("127.0.0.1:0").expect("another address");
    let bridge = ("127.0.0.1", bridge_port);
    let mut published = Vec::new();
    let mut send_and_wait = |socket: &UdpSocket, bytes: &[u8], expect_seq: Option<u64>| {
        socket.send_to(bytes, bridge).expect("send");
        if let Some(seq) = expect_seq {
            wait_until(Duration::from_secs(5), "the state published", || {
                drain(&states, &mut published);
                published
                    .iter()
                    .any(|s: &PlantState| s.sim_time_ns == seq * PERIOD_NS)
            });
        }
    };
    for seq in [1, 2, 3, 5] {
        send_and_wait(&device, &state(seq), Some(seq));
    }
    let good = state(6);
    let mut flipped = good;
    flipped[200] ^= 0x04;
    let mut other_version = good;
    other_version[4..6].copy_from_slice(&2u16.to_le_bytes());
    let crc = crc32(&other_version[..STATE_LEN - 4]);
    other_version[STATE_LEN - 4..].copy_from_slice(&crc.to_le_bytes());
    let mut x = 0x9e37_79b9_7f4a_7c15u64;
    let random: Vec<u8> = (0..STATE_LEN)
        .map(|_| {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            (x >> 24) as u8
        })
        .collect();
    assert_ne!(&random[..4], b"DEXP");
    send_and_wait(&device, &flipped, None);
    send_and_wait(&device, &good[..300], None);
    send_and_wait(&device, &other_version, None);
    send_and_wait(&device, &random, None);
    send_and_wait(&stranger, &good, None);
    send_and_wait(&device, &state(5), None); // a duplicate
    send_and_wait(&device, &state(4), None); // reordered: older than 5
                                             // The marker: the next valid frame is published, and nothing between.
    send_and_wait(&device, &good, Some(6));
    let deadline = Instant::now() + Duration::from_millis(200);
    while Instant::now() < deadline {
        drain(&states, &mut published);
        std::thread::sleep(Duration::from_millis(5));
    }
    let times: Vec<u64> = published
        .iter()
        .map(|s| s.sim_time_ns / PERIOD_NS)
        .collect();
    assert_eq!(times, [1, 2, 3, 5, 6], "only the valid, in-order frames");
    assert!(published
        .iter()
        .all(|s| s.status == PlantStatus::Ok.to_wire()));
    drop((states, transport));
    sup.signal(libc::SIGINT);
    let code = sup.wait_exit(Duration::from_secs(30));
    assert_eq!(code, 0, "{}", sup.output());
    let c = counters_after(&sup.output(), BRIDGE_STOP);
    let got: Vec<(&str, u64)> = [
        "accepted",
        "lost",
        "duplicated",
        "reordered",
        "bad_crc",
        "bad_length",
        "bad_version",
        "bad_magic",
        "foreign",
    ]
    .iter()
    .map(|k| (*k, c[*k]))
    .collect();
    assert_eq!(
        got,
        [
            ("accepted", 5),
            ("lost", 0),
            ("duplicated", 1),
            ("reordered", 1),
            ("bad_crc", 1),
            ("bad_length", 1),
            ("bad_version", 1),
            ("bad_magic", 1),
            ("foreign", 1),
        ]
    );
    assert!(
        leftovers(&prefix).is_empty(),
        "left {:?}",
        leftovers(&prefix)
    );
}
