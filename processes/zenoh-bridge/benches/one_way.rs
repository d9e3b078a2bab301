//! One-way latency across two "hosts" on this machine: a message published on shared memory
//! under prefix A, exported by a `zenoh-bridge`, carried over Zenoh on loopback TCP to a second
//! `zenoh-bridge` that publishes it under prefix B, received there; side by side with the plain
//! shared-memory hop (a subscriber under prefix A receiving the same message) in the same run.
//! Latency is "received" less the message's origin stamp (the bridges carry it as it is; one
//! host, one `CLOCK_MONOTONIC`). Receivers wait on a `Waiter` (event-driven, as every process
//! does). Payloads: `force/setpoint` (216 B) and a 640x480 mono8 `camera/frame`,
//! one message every 4 ms.
//!
//! `cargo bench -p zenoh-bridge --bench one_way` (the bridge binary is built for it), or
//! `cargo test --workspace --bench one_way` to reuse the test build (unoptimised crates).

use std::time::{Duration, Instant};

use dexpipe_runtime::{monotonic_now_ns, Transport, Waiter, Woken};
use dexpipe_tests::{unique_prefix, NodeRun};
use ipc_types::{AllocationStatus, ForceSetpoint, FrameHeader, PixelFormat};

const SAMPLES: usize = 2000;
const WARM_UP: usize = 100;
const PERIOD: Duration = Duration::from_millis(4);
const WIDTH: u32 = 640;
const HEIGHT: u32 = 480;

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .map(|a| a.port())
        .expect("a free port")
}

fn percentile(sorted: &[f64], p: f64) -> f64 {
    let i = ((sorted.len() as f64 - 1.0) * p).round() as usize;
    sorted[i.min(sorted.len() - 1)]
}

/// (local, bridged) one-way latencies in us, sorted, for `SAMPLES` messages published by
/// `publish` (returns nothing; the receivers see it) and received by the two `receive`s
/// (each returns the origin stamp of a message received, if any).
fn measure(
    name: &str,
    waiter: &Waiter,
    publish: &mut dyn FnMut(),
    receive_local: &dyn Fn() -> Option<u64>,
    receive_bridged: &dyn Fn() -> Option<u64>,
) -> (Vec<f64>, Vec<f64>) {
    let mut woken = Woken::default();
    // Until the bridges carry it (the sessions join, the subscriptions propagate).
    let started = Instant::now();
    loop {
        publish();
        std::thread::sleep(Duration::from_millis(20));
        while receive_local().is_some() {}
        if receive_bridged().is_some() {
            break;
        }
        assert!(
            started.elapsed() < Duration::from_secs(30),
            "{name}: nothing crossed the bridge in 30 s"
        );
    }
    while receive_bridged().is_some() {}
    let (mut local, mut bridged) = (Vec::new(), Vec::new());
    let mut lost = 0;
    for i in 0..SAMPLES + WARM_UP {
        let due = Instant::now() + PERIOD;
        publish();
        let (mut got_local, mut got_bridged) = (false, false);
        let deadline = Instant::now() + Duration::from_millis(500);
        while !(got_local && got_bridged) && Instant::now() < deadline {
            let _ = waiter
                .wait(Duration::from_millis(50), &mut woken)
                .expect("wait");
            let now = monotonic_now_ns();
            while let Some(origin) = receive_local() {
                got_local = true;
                if i >= WARM_UP {
                    local.push(now.saturating_sub(origin) as f64 / 1e3);
                }
            }
            let now = monotonic_now_ns();
            while let Some(origin) = receive_bridged() {
                got_bridged = true;
                if i >= WARM_UP {
                    bridged.push(now.saturating_sub(origin) as f64 / 1e3);
                }
            }
        }
        if !got_bridged {
            lost += 1;
        }
        std::thread::sleep(due.saturating_duration_since(Instant::now()));
    }
    if lost > 0 {
        eprintln!("{name}: {lost} messages did not cross within 500 ms");
    }
    local.sort_by(f64::total_cmp);
    bridged.sort_by(f64::total_cmp);
    (local, bridged)
}

fn row(payload: &str, hop: &str, v: &[f64]) {
    println!(
        "| {payload} | {hop} | {:.1} | {:.1} | {:.1} | {} |",
        percentile(v, 0.5),
        percentile(v, 0.99),
        v.last().copied().unwrap_or(f64::NAN),
        v.len()
    );
}

fn main() {
    let exe = env!("CARGO_BIN_EXE_zenoh-bridge");
    let (a, b) = (
        unique_prefix("bench_zenoh_a"),
        unique_prefix("bench_zenoh_b"),
    );
    let port = free_port();
    let streams = "[\"force/setpoint\", \"camera/frame\"]";
    let exporter = NodeRun::start(
        exe,
        "zenoh-bridge",
        &a,
        &format!("pipeline = \"bench\"\nlisten = [\"tcp/127.0.0.1:{port}\"]\nexport = {streams}\n"),
    );
    let importer = NodeRun::start(
        exe,
        "zenoh-bridge",
        &b,
        &format!(
            "pipeline = \"bench\"\nlisten = []\nconnect = [\"tcp/127.0.0.1:{port}\"]\nimport = {streams}\nmax_frame_bytes = {}\n",
            WIDTH * HEIGHT
        ),
    );
    {
        let sender = Transport::open("bench-sender", &a).expect("transport A");
        let local = Transport::open("bench-local", &a).expect("transport A");
        let remote = Transport::open("bench-remote", &b).expect("transport B");
        let mut setpoints = sender.publisher::<ForceSetpoint>().expect("publisher");
        let mut frames = sender
            .frame_publisher((WIDTH * HEIGHT) as usize)
            .expect("frame publisher");
        let local_setpoints = local.subscriber::<ForceSetpoint>().expect("subscriber");
        let remote_setpoints = remote.subscriber::<ForceSetpoint>().expect("subscriber");
        let local_frames = local.frame_subscriber().expect("frames");
        let remote_frames = remote.frame_subscriber().expect("frames");

        let waiter = Waiter::new().expect("waiter");
        let _l = waiter.attach(&local_setpoints).expect("attach");
        let _r = waiter.attach(&remote_setpoints).expect("attach");
        let small = measure(
            "force/setpoint",
            &waiter,
            &mut || {
                setpoints
                    .publish(None, |m| m.status = AllocationStatus::NoContacts.to_wire())
                    .expect("publish");
            },
            &|| local_setpoints.receive().map(|m| m.header.origin_stamp_ns),
            &|| remote_setpoints.receive().map(|m| m.header.origin_stamp_ns),
        );
        drop((_l, _r));

        let waiter = Waiter::new().expect("waiter");
        let _l = waiter.attach(&local_frames).expect("attach");
        let _r = waiter.attach(&remote_frames).expect("attach");
        let header = FrameHeader {
            width_px: WIDTH,
            height_px: HEIGHT,
            stride_bytes: WIDTH,
            format: PixelFormat::Mono8.to_wire(),
            ..FrameHeader::default()
        };
        let mut grey = 0u8;
        let large = measure(
            "camera/frame",
            &waiter,
            &mut || {
                grey = grey.wrapping_add(1);
                frames
                    .publish(header, None, |px| px.fill(grey))
                    .expect("publish");
            },
            &|| {
                local_frames
                    .receive()
                    .map(|f| f.header().header.origin_stamp_ns)
            },
            &|| {
                remote_frames
                    .receive()
                    .map(|f| f.header().header.origin_stamp_ns)
            },
        );

        println!(
            "one-way latency (us), a message every {} us, {SAMPLES} messages each",
            PERIOD.as_micros()
        );
        println!();
        println!("| payload | hop | p50 us | p99 us | max us | n |");
        println!("|---|---|---:|---:|---:|---:|");
        let setpoint = format!(
            "force/setpoint ({} B)",
            std::mem::size_of::<ForceSetpoint>()
        );
        let frame = format!("camera/frame 640x480 ({} B)", WIDTH * HEIGHT);
        row(&setpoint, "shm", &small.0);
        row(
            &setpoint,
            "shm -> bridge -> zenoh tcp -> bridge -> shm",
            &small.1,
        );
        row(&frame, "shm", &large.0);
        row(
            &frame,
            "shm -> bridge -> zenoh tcp -> bridge -> shm",
            &large.1,
        );
    }
    exporter.stop_cleanly();
    importer.stop_cleanly();
}
