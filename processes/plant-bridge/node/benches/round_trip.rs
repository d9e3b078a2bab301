//! Command -> state round trip: `control/command` published until the `plant/state` that
//! answers it is received, through `plant-bridge` and `fake-hand` over loopback UDP, side by
//! side with the shared-memory `plant-simulator` in the same run. Both plants answer a command
//! at once (the simulator with `realtime = false`, the fake hand with `lockstep = true`), so
//! that the numbers are the transport's and one simulation step's, not a clock's phase.
//!
//! `cargo build --release -p fake-hand -p plant-simulator-node && cargo bench -p
//! plant-bridge-node --bench round_trip` (the other packages' binaries must be built in the
//! same profile).

use std::net::UdpSocket;
use std::time::{Duration, Instant};

use dexpipe_runtime::{Transport, Waiter, Woken};
use dexpipe_tests::{bin_dir, unique_prefix, NodeRun};
use ipc_types::{CommandStatus, ControlCommand, PlantState, TaskPhase};

const SAMPLES: usize = 5000;
const WARM_UP: usize = 200;

fn binary(name: &str) -> String {
    let path = bin_dir().join(name);
    assert!(
        path.exists(),
        "{} is missing: cargo build --release -p fake-hand -p plant-simulator-node",
        path.display()
    );
    path.to_str().expect("path").to_string()
}

/// `SAMPLES` round trips on `prefix`, in microseconds, sorted.
fn round_trips(prefix: &str) -> Vec<f64> {
    let transport = Transport::open("round-trip-bench", prefix).expect("transport");
    let mut commands = transport
        .publisher::<ControlCommand>()
        .expect("control/command");
    let states = transport.subscriber::<PlantState>().expect("plant/state");
    let waiter = Waiter::new().expect("waiter");
    let on_state = waiter.attach(&states).expect("attach");
    let mut woken = Woken::default();
    let mut last_seq = None;
    let started = Instant::now();
    while last_seq.is_none() {
        assert!(
            started.elapsed() < Duration::from_secs(30),
            "no plant/state"
        );
        waiter
            .wait(Duration::from_millis(100), &mut woken)
            .expect("wait")
            .expect("no signal");
        while let Some(s) = states.receive() {
            last_seq = Some(s.header.seq);
        }
    }
    let mut command = ControlCommand {
        phase: TaskPhase::Idle.to_wire(),
        status: CommandStatus::Ok.to_wire(),
        num_fingers: 3,
        ..ControlCommand::default()
    };
    let mut samples = Vec::with_capacity(SAMPLES);
    for i in 0..SAMPLES + WARM_UP {
        command.state_seq = last_seq.unwrap_or(0);
        let sent = Instant::now();
        commands.publish(None, |c| *c = command).expect("publish");
        let mut answered = false;
        while !answered {
            assert!(sent.elapsed() < Duration::from_secs(5), "no answer");
            waiter
                .wait(Duration::from_millis(100), &mut woken)
                .expect("wait")
                .expect("no signal");
            if woken.fired(&on_state) {
                while let Some(s) = states.receive() {
                    last_seq = Some(s.header.seq);
                    answered = true;
                }
            }
        }
        if i >= WARM_UP {
            samples.push(sent.elapsed().as_secs_f64() * 1e6);
        }
    }
    samples.sort_by(f64::total_cmp);
    samples
}

fn quantile(sorted: &[f64], q: f64) -> f64 {
    sorted[((sorted.len() - 1) as f64 * q).round() as usize]
}

fn main() {
    // Shared memory: the simulator in lockstep.
    let prefix = unique_prefix("bench_shm");
    let plant = NodeRun::start(
        &binary("plant-simulator"),
        "plant-simulator",
        &prefix,
        "realtime = false\n",
    );
    let shm = round_trips(&prefix);
    plant.stop_cleanly();

    // UDP: the bridge and the fake hand in lockstep.
    let port = |s: UdpSocket| s.local_addr().expect("address").port();
    let bridge_port = port(UdpSocket::bind("127.0.0.1:0").expect("bind"));
    let device_port = port(UdpSocket::bind("127.0.0.1:0").expect("bind"));
    let prefix = unique_prefix("bench_udp");
    let bridge = NodeRun::start(
        env!("CARGO_BIN_EXE_plant-bridge"),
        "plant-bridge",
        &prefix,
        &format!(
            "device_address = \"127.0.0.1:{device_port}\"\n\
             local_address = \"127.0.0.1:{bridge_port}\"\n\
             receive_deadline_periods = 100\n"
        ),
    );
    let hand = NodeRun::start(
        &binary("fake-hand"),
        "fake-hand",
        &prefix,
        &format!(
            "local_address = \"127.0.0.1:{device_port}\"\n\
             bridge_address = \"127.0.0.1:{bridge_port}\"\n\
             lockstep = true\n"
        ),
    );
    let udp = round_trips(&prefix);
    // (stop_cleanly checks the prefix is empty: the bridge goes last.)
    dexpipe_tests::send_signal(hand.pid(), libc::SIGTERM);
    dexpipe_tests::wait_until(Duration::from_secs(10), "the fake hand's exit", || {
        !dexpipe_tests::process_alive(hand.pid())
    });
    drop(hand);
    bridge.stop_cleanly();

    println!("command -> state round trip, {SAMPLES} samples each, us");
    println!("| plant | p50 | p90 | p99 | max |");
    println!("|---|---|---|---|---|");
    for (name, s) in [
        ("plant-simulator (shared memory)", &shm),
        ("plant-bridge + fake-hand (loopback UDP)", &udp),
    ] {
        println!(
            "| {name} | {:.1} | {:.1} | {:.1} | {:.1} |",
            quantile(s, 0.5),
            quantile(s, 0.9),
            quantile(s, 0.99),
            s[s.len() - 1]
        );
    }
}
