//! The closed loop's timing over IPC at 1 kHz: a plant and the contact-controller node in one
//! process, two threads, each with its own `Transport` and `Waiter`, under a unique prefix.
//!
//! - round trip: the time at which the plant receives a `control/command`, minus the stamp of
//!   the `plant/state` it answers (matched by `state_seq`; the command's `origin_stamp_ns` is
//!   that stamp);
//! - answer-period jitter: `|interval between consecutive answers - 1 ms|`, from the publish
//!   stamps of the commands that answer a new state (the controller steps on each state);
//! - the peer, the plant's own period jitter: the same for its `plant/state` stamps. The
//!   controller answers states, so its period cannot be steadier than the plant's;
//! - commands sent on the controller's own timer, when no new state came in a period (its
//!   watchdog path), are counted, not mixed into the jitter.
//!
//! The controller thread runs the real node loop (`contact_controller_node::run_until`); the
//! plant thread runs the plant-simulator's `PlantNode` on its own 1 kHz interval and records
//! the receive times. `DEXPIPE_BENCH_SECONDS` sets the duration (default 60 s). The cost of
//! `HandController::step` alone is in the `controller_step` bench.

use std::collections::HashSet;
use std::time::{Duration, Instant};

use contact_controller_node::{run_until, ControllerSettings};
use dexpipe_runtime::{monotonic_now_ns, Transport, Waiter, Woken};
use dexpipe_world::{Hand, Model};
use ipc_types::{ControlCommand, PlantState, HEARTBEAT_PERIOD};
use plant_simulator_node::{PlantNode, PlantSettings};

const PERIOD: Duration = Duration::from_millis(1);

struct Samples {
    round_trip_ns: Vec<u64>,
    answer_jitter_ns: Vec<u64>,
    plant_jitter_ns: Vec<u64>,
    commands: u64,
    timer_commands: u64,
    states: u64,
    unanswered_states: u64,
}

fn plant_thread(prefix: String, until: Instant) -> Samples {
    let transport = Transport::open("bench-plant", &prefix).expect("plant transport");
    let mut node = PlantNode::new(&PlantSettings::default(), &Model::default()).expect("plant");
    let commands = transport.subscriber::<ControlCommand>().expect("commands");
    let mut states = transport.publisher::<PlantState>().expect("states");
    let waiter = Waiter::new().expect("waiter");
    let tick = waiter.every(PERIOD).expect("tick");
    let on_command = waiter.attach(&commands).expect("attach");
    let mut woken = Woken::default();
    let mut samples = Samples {
        round_trip_ns: Vec::with_capacity(70_000),
        answer_jitter_ns: Vec::with_capacity(70_000),
        plant_jitter_ns: Vec::with_capacity(70_000),
        commands: 0,
        timer_commands: 0,
        states: 0,
        unanswered_states: 0,
    };
    let mut answered: HashSet<u64> = HashSet::new();
    let mut last_answer_stamp: Option<u64> = None;
    let mut last_state_stamp: Option<u64> = None;
    let period_ns = PERIOD.as_nanos() as u64;
    // Skip the first half second (start-up, page faults).
    let warm_up = Instant::now() + Duration::from_millis(500);
    // The states published after the warm-up: how many, and the seq of the first.
    let (mut measured_states, mut first_measured_seq) = (0u64, None);
    while Instant::now() < until {
        if waiter
            .wait(HEARTBEAT_PERIOD, &mut woken)
            .expect("wait")
            .is_err()
        {
            break;
        }
        if woken.fired(&on_command) || woken.fired(&tick) {
            let mut newest = None;
            while let Some(c) = commands.receive() {
                let now = monotonic_now_ns();
                let measuring = Instant::now() >= warm_up;
                samples.commands += 1;
                let answers_a_new_state = c.state_seq > 0 && answered.insert(c.state_seq);
                if !answers_a_new_state {
                    if measuring {
                        samples.timer_commands += 1;
                    }
                } else {
                    if measuring {
                        samples
                            .round_trip_ns
                            .push(now.saturating_sub(c.header.origin_stamp_ns));
                        if let Some(prev) = last_answer_stamp {
                            let dt = c.header.stamp_ns.saturating_sub(prev);
                            samples.answer_jitter_ns.push(dt.abs_diff(period_ns));
                        }
                    }
                    last_answer_stamp = Some(c.header.stamp_ns);
                }
                newest = Some(*c);
            }
            if let Some(c) = newest {
                let _ = node.on_command(&c);
            }
        }
        if woken.fired(&tick) {
            let state = node.step();
            states
                .publish(None, |m| PlantNode::fill(&state, m))
                .expect("publish");
            // The stamp is taken inside `publish`; this is within a microsecond of it.
            let stamp_ns = monotonic_now_ns();
            samples.states += 1;
            if Instant::now() >= warm_up {
                measured_states += 1;
                first_measured_seq.get_or_insert(states.last_seq());
            }
            if let (Some(prev), true) = (last_state_stamp, Instant::now() >= warm_up) {
                samples
                    .plant_jitter_ns
                    .push(stamp_ns.saturating_sub(prev).abs_diff(period_ns));
            }
            last_state_stamp = Some(stamp_ns);
        }
    }
    // The answer to the last state may still be on its way: collect what comes within a few
    // periods.
    let drain_until = Instant::now() + 5 * PERIOD;
    while Instant::now() < drain_until {
        while let Some(c) = commands.receive() {
            answered.insert(c.state_seq);
        }
        std::thread::sleep(PERIOD / 4);
    }
    // Only the states published after the warm-up, and only their answers, count.
    let first = first_measured_seq.unwrap_or(u64::MAX);
    let answered_measured = answered.iter().filter(|&&seq| seq >= first).count() as u64;
    samples.unanswered_states = measured_states.saturating_sub(answered_measured);
    samples
}

fn percentiles(v: &mut [u64]) -> (f64, f64, f64) {
    v.sort_unstable();
    let n = v.len().max(1);
    let at = |q: usize| v.get((n * q / 100).min(n - 1)).copied().unwrap_or(0) as f64 / 1e3;
    (at(50), at(99), v.last().copied().unwrap_or(0) as f64 / 1e3)
}

fn main() {
    let seconds: f64 = std::env::var("DEXPIPE_BENCH_SECONDS")
        .ok()
        .and_then(|s| s.parse().ok())
        .filter(|s: &f64| s.is_finite() && *s > 1.0)
        .unwrap_or(60.0);
    let prefix = format!("dxb_loop_{}_", std::process::id());
    let start = Instant::now();
    let until = start + Duration::from_secs_f64(seconds);
    let controller = {
        let prefix = prefix.clone();
        std::thread::spawn(move || {
            let transport = Transport::open("bench-controller", &prefix).expect("transport");
            run_until(
                ControllerSettings::default(),
                &Hand::default(),
                &transport,
                Some(until),
            )
            .expect("controller");
        })
    };
    let plant = {
        let prefix = prefix.clone();
        std::thread::spawn(move || plant_thread(prefix, until))
    };
    let mut samples = plant.join().expect("plant thread");
    controller.join().expect("controller thread");
    let (rt50, rt99, rtmax) = percentiles(&mut samples.round_trip_ns);
    let (j50, j99, jmax) = percentiles(&mut samples.answer_jitter_ns);
    let (p50, p99, pmax) = percentiles(&mut samples.plant_jitter_ns);
    println!(
        "closed loop over IPC at 1 kHz for {seconds:.0} s: {} states, {} commands, {} round trips \
         measured, {} states unanswered, {} commands on the controller's own timer (after a 0.5 s \
         warm-up)",
        samples.states,
        samples.commands,
        samples.round_trip_ns.len(),
        samples.unanswered_states,
        samples.timer_commands
    );
    println!();
    println!("| quantity | p50 (us) | p99 (us) | max (us) |");
    println!("|---|---|---|---|");
    println!("| plant/state -> control/command round trip | {rt50:.1} | {rt99:.1} | {rtmax:.1} |");
    println!("| answer-period jitter, abs(interval - 1 ms) | {j50:.1} | {j99:.1} | {jmax:.1} |");
    println!("| plant's own period jitter, abs(interval - 1 ms) (peer) | {p50:.1} | {p99:.1} | {pmax:.1} |");
    println!();
    println!("HandController::step alone: see `cargo bench -p contact-controller --bench controller_step`.");
    // iceoryx2 keeps one node-counter file per prefix; remove it as the supervisor does.
    if let Err(err) = dexpipe_runtime::admin::remove_stale_resources(&prefix) {
        eprintln!("cleanup of {prefix} failed: {err}");
    }
    let left = dexpipe_runtime::admin::resource_files(&prefix);
    if !left.is_empty() {
        eprintln!("warning: resources left under {prefix}: {left:?}");
    }
}
