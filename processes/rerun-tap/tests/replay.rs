//! `dexpipe-recording replay` on recordings written here with the tap's own raw format: a good
//! one is published message for message, a file that is not a recording, a truncated one and
//! one of another schema version are refused with exit 2 and a clear error.

use std::path::Path;
use std::time::Duration;

use dexpipe_runtime::{admin, Transport};
use ipc_types::*;
use re_sdk::log::ChunkBatcherConfig;
use re_sdk_types::{components, AnyValues};
use rerun_tap::raw;

const EXE: &str = env!("CARGO_BIN_EXE_dexpipe-recording");

fn plant_state(seq: u64, force_n: f64) -> PlantState {
    plant_state_at(seq, 1_000_000 * seq, force_n)
}

fn plant_state_at(seq: u64, stamp_ns: u64, force_n: f64) -> PlantState {
    let mut state = PlantState::zeroed();
    state.header.seq = seq;
    state.header.stamp_ns = stamp_ns;
    state.header.origin_stamp_ns = state.header.stamp_ns;
    state.header.schema_version = SCHEMA_VERSION;
    state.status = PlantStatus::Ok.to_wire();
    state.world_from_camera = IDENTITY_TRANSFORM;
    state.world_from_object = IDENTITY_TRANSFORM;
    state.num_fingers = 3;
    state.fingers[0].force_n = force_n;
    state
}

/// Writes a recording of `states` as the tap does, its `raw` schema version `version`.
fn write_recording(path: &Path, version: u32, states: &[PlantState]) {
    write_recording_closed(path, version, states, true);
}

/// [`write_recording`], with the tap's end marker only where `closed` (a recorder killed
/// before it closed the file leaves none).
fn write_recording_closed(path: &Path, version: u32, states: &[PlantState], closed: bool) {
    let file = rerun_tap::file::RecordingFile::create(path, ChunkBatcherConfig::DEFAULT, 0)
        .expect("create recording");
    let rec = re_sdk::RecordingStreamBuilder::new("dexpipe-test")
        .buffered()
        .expect("open recording");
    rec.set_sink(Box::new(file));
    rec.log_static(
        raw::RAW_ROOT,
        &AnyValues::default()
            .with_component::<components::Scalar>(raw::SCHEMA_VERSION_FIELD, [f64::from(version)]),
    )
    .expect("log version");
    for state in states {
        rec.set_time("stamp", Duration::from_nanos(state.header.stamp_ns));
        raw::log_message(&rec, PlantState::SERVICE.name, state).expect("log state");
    }
    if closed {
        raw::log_end(&rec, states.len() as u64).expect("log end");
    }
    rec.flush_blocking().expect("flush");
    drop(rec);
}

fn replay(path: &Path, prefix: &str) -> (i32, String) {
    let (code, _, stderr) = dexpipe_tests::run_to_end(
        Path::new(EXE),
        &[
            "replay",
            path.to_str().expect("path"),
            "--prefix",
            prefix,
            "--speed",
            "10",
        ],
    );
    (code, stderr)
}

#[test]
fn a_recording_is_published_message_for_message() {
    let _serial = dexpipe_tests::serial();
    let scratch = dexpipe_tests::Scratch::new("replay_good");
    let rrd = scratch.path.join("good.rrd");
    let states: Vec<PlantState> = (1..=5).map(|i| plant_state(i, 0.5 * i as f64)).collect();
    write_recording(&rrd, SCHEMA_VERSION, &states);
    let prefix = dexpipe_tests::unique_prefix("replay_good");
    let transport = Transport::open("replay-test", &prefix).expect("transport");
    let sub = transport.subscriber::<PlantState>().expect("subscriber");
    // Received while the replay runs: iceoryx2 takes the samples no subscriber has taken
    // yet with their publisher when it goes.
    let replaying = {
        let (rrd, prefix) = (rrd.clone(), prefix.clone());
        std::thread::spawn(move || replay(&rrd, &prefix))
    };
    let mut received = Vec::new();
    dexpipe_tests::wait_until(Duration::from_secs(10), "the replayed states", || {
        while let Some(state) = sub.receive() {
            received.push(*state);
        }
        received.len() >= states.len()
    });
    let (code, stderr) = replaying.join().expect("the replay thread");
    assert_eq!(code, 0, "{stderr}");
    assert!(stderr.contains("replayed 5 messages"), "{stderr}");
    assert_eq!(received.len(), states.len());
    for (got, sent) in received.iter().zip(&states) {
        // Byte for byte but the header, which the replay's publisher stamps anew.
        let (mut got, mut sent) = (*got, *sent);
        got.header = MsgHeader::default();
        sent.header = MsgHeader::default();
        assert_eq!(raw::message_bytes(&got), raw::message_bytes(&sent));
    }
    drop(sub);
    drop(transport);
    admin::remove_unused_node_counter(&prefix);
    assert!(
        dexpipe_tests::leftovers(&prefix).is_empty(),
        "{:?}",
        dexpipe_tests::leftovers(&prefix)
    );
}

#[test]
fn a_replay_at_twice_the_speed_keeps_the_recorded_timing_halved() {
    // Alone (every test of this file is serial): timing is what this test measures, and a
    // loaded machine wakes a sleeper late.
    let _serial = dexpipe_tests::serial();
    let scratch = dexpipe_tests::Scratch::new("replay_2x");
    let rrd = scratch.path.join("timed.rrd");
    // 600 states over about 1.1 s, at irregular gaps of 0.3 to 3.3 ms (a fixed pattern).
    let mut stamp_ns = 5_000_000_000u64;
    let states: Vec<PlantState> = (1..=600u64)
        .map(|i| {
            stamp_ns += 300_000 + (i * 7919 % 11) * 300_000;
            plant_state_at(i, stamp_ns, 0.001 * i as f64)
        })
        .collect();
    write_recording(&rrd, SCHEMA_VERSION, &states);
    let prefix = dexpipe_tests::unique_prefix("replay_2x");
    let transport = Transport::open("replay-2x-test", &prefix).expect("transport");
    let sub = transport.subscriber::<PlantState>().expect("subscriber");
    let replaying = {
        let (rrd, prefix) = (rrd.clone(), prefix.clone());
        std::thread::spawn(move || {
            dexpipe_tests::run_to_end(
                Path::new(EXE),
                &[
                    "replay",
                    rrd.to_str().expect("path"),
                    "--prefix",
                    &prefix,
                    "--speed",
                    "2",
                ],
            )
        })
    };
    let mut received = Vec::new();
    dexpipe_tests::wait_until(Duration::from_secs(20), "the replayed states", || {
        while let Some(state) = sub.receive() {
            received.push(*state);
        }
        received.len() >= states.len()
    });
    let (code, _, stderr) = replaying.join().expect("the replay thread");
    assert_eq!(code, 0, "{stderr}");
    // Every message, in order.
    assert_eq!(received.len(), states.len(), "{stderr}");
    for (got, sent) in received.iter().zip(&states) {
        assert_eq!(got.fingers[0].force_n, sent.fingers[0].force_n);
    }
    // Each one published (its new stamp) at its recorded offset from the first, halved.
    let mut errors_ns: Vec<u64> = received
        .iter()
        .zip(&states)
        .map(|(got, sent)| {
            let replayed = got.header.stamp_ns - received[0].header.stamp_ns;
            let recorded = (sent.header.stamp_ns - states[0].header.stamp_ns) / 2;
            replayed.abs_diff(recorded)
        })
        .collect();
    let p99_ns = p99(&mut errors_ns);
    // The peer, measured right after on the same machine: a thread sleeping to the same
    // schedule, how late it wakes. The replay cannot beat the machine's own wake-up latency
    // (a loaded machine wakes a sleeper milliseconds late): on a quiet machine (wake-ups
    // late by under 0.5 ms at p99) the 1 ms holds as is, on a busy one 1 ms beyond
    // the peer's lateness.
    let mut late_ns: Vec<u64> = {
        let start = std::time::Instant::now();
        states
            .iter()
            .map(|sent| {
                let offset =
                    Duration::from_nanos((sent.header.stamp_ns - states[0].header.stamp_ns) / 2);
                let due = start + offset;
                std::thread::sleep(due.saturating_duration_since(std::time::Instant::now()));
                std::time::Instant::now().duration_since(due).as_nanos() as u64
            })
            .collect()
    };
    let peer_p99_ns = p99(&mut late_ns);
    let bound_ns = if peer_p99_ns < 500_000 {
        1_000_000
    } else {
        1_000_000 + peer_p99_ns
    };
    assert!(
        p99_ns < bound_ns,
        "relative timing off by {:.3} ms at p99 (max {:.3} ms); a sleeping thread wakes {:.3} ms \
         late at p99 here",
        p99_ns as f64 / 1e6,
        errors_ns[errors_ns.len() - 1] as f64 / 1e6,
        peer_p99_ns as f64 / 1e6,
    );
    eprintln!(
        "replay at 2x: p99 {:.3} ms off; a sleeping thread: p99 {:.3} ms late",
        p99_ns as f64 / 1e6,
        peer_p99_ns as f64 / 1e6
    );
    drop(sub);
    drop(transport);
    admin::remove_unused_node_counter(&prefix);
    assert!(
        dexpipe_tests::leftovers(&prefix).is_empty(),
        "{:?}",
        dexpipe_tests::leftovers(&prefix)
    );
}

/// The 99th percentile of `values` (sorts them).
fn p99(values: &mut [u64]) -> u64 {
    values.sort_unstable();
    values[values.len() * 99 / 100]
}

#[test]
fn pacing_options_that_cannot_work_are_refused() {
    let _serial = dexpipe_tests::serial();
    let scratch = dexpipe_tests::Scratch::new("replay_pace_options");
    let rrd = scratch.path.join("states.rrd");
    write_recording(&rrd, SCHEMA_VERSION, &[plant_state(1, 1.0)]);
    let prefix = dexpipe_tests::unique_prefix("replay_pace_options");
    let path = rrd.to_str().expect("path");
    for (args, says) in [
        (
            vec!["--as-fast-as-consumed", "--pace-on", "camera/frame"],
            "--pace-on camera/frame: not one of the replayed streams",
        ),
        (vec!["--speed", "0"], "--speed: expected a positive number"),
        (
            vec!["--as-fast-as-consumed", "--consume-timeout", "0"],
            "--consume-timeout: expected a positive number",
        ),
    ] {
        let mut all = vec!["replay", path, "--prefix", &prefix];
        all.extend(&args);
        let (code, _, stderr) = dexpipe_tests::run_to_end(Path::new(EXE), &all);
        assert_eq!(code, 2, "{args:?}: {stderr}");
        assert!(stderr.contains(says), "{args:?}: {stderr}");
        // `--check` refuses them the same way, as a supervisor's check before a run does.
        all.push("--check");
        let (code, _, stderr) = dexpipe_tests::run_to_end(Path::new(EXE), &all);
        assert_eq!(code, 2, "{args:?} --check: {stderr}");
    }
    assert!(dexpipe_tests::leftovers(&prefix).is_empty());
}

#[test]
fn a_file_that_is_not_a_recording_is_refused() {
    let _serial = dexpipe_tests::serial();
    let scratch = dexpipe_tests::Scratch::new("replay_not_rrd");
    let path = scratch.write("notes.rrd", "these are not the bytes of a recording\n");
    let (code, stderr) = replay(&path, &dexpipe_tests::unique_prefix("replay_not_rrd"));
    assert_eq!(code, 2, "{stderr}");
    assert!(stderr.contains("not a rerun recording"), "{stderr}");
    // `dexpipe replay` runs this binary and exits with its code.
    let (code, _, stderr) = dexpipe_tests::run_to_end(
        &dexpipe_tests::binary("dexpipe"),
        &[
            "replay",
            path.to_str().expect("path"),
            "--prefix",
            &dexpipe_tests::unique_prefix("replay_not_rrd"),
        ],
    );
    assert_eq!(code, 2, "{stderr}");
    assert!(stderr.contains("not a rerun recording"), "{stderr}");
}

#[test]
fn a_truncated_recording_is_refused() {
    let _serial = dexpipe_tests::serial();
    let scratch = dexpipe_tests::Scratch::new("replay_truncated");
    let rrd = scratch.path.join("whole.rrd");
    let states: Vec<PlantState> = (1..=50).map(|i| plant_state(i, 1.0)).collect();
    write_recording(&rrd, SCHEMA_VERSION, &states);
    let bytes = std::fs::read(&rrd).expect("read");
    // The whole file replays (the check below can fail) ...
    let prefix = dexpipe_tests::unique_prefix("replay_truncated");
    let (code, stderr) = replay(&rrd, &prefix);
    assert_eq!(code, 0, "{stderr}");
    // ... one its recorder did not close (whole messages, no end marker) is refused ...
    let unclosed = scratch.path.join("unclosed.rrd");
    write_recording_closed(&unclosed, SCHEMA_VERSION, &states, false);
    let (code, stderr) = replay(&unclosed, &prefix);
    assert_eq!(code, 2, "unclosed: {stderr}");
    assert!(stderr.contains("did not close it"), "unclosed: {stderr}");
    // ... and cut anywhere it is refused.
    for cut in [bytes.len() / 2, bytes.len() - 1] {
        let short = scratch.path.join(format!("cut-{cut}.rrd"));
        std::fs::write(&short, &bytes[..cut]).expect("write");
        let (code, stderr) = replay(&short, &prefix);
        assert_eq!(code, 2, "cut at {cut}: {stderr}");
        assert!(stderr.contains("truncated"), "cut at {cut}: {stderr}");
    }
    assert!(dexpipe_tests::leftovers(&prefix).is_empty());
}

#[test]
fn a_recording_of_another_schema_version_is_refused() {
    let _serial = dexpipe_tests::serial();
    let scratch = dexpipe_tests::Scratch::new("replay_version");
    let rrd = scratch.path.join("other.rrd");
    write_recording(&rrd, SCHEMA_VERSION + 1, &[plant_state(1, 1.0)]);
    let (code, stderr) = replay(&rrd, &dexpipe_tests::unique_prefix("replay_version"));
    assert_eq!(code, 2, "{stderr}");
    assert!(
        stderr.contains(&format!("schema version {}", SCHEMA_VERSION + 1)),
        "{stderr}"
    );
}
