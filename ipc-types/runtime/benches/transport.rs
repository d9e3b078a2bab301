//! One-way latency and throughput of the transport for payloads of 64 B to 4 MiB: iceoryx2
//! zero-copy (busy-polling and event-driven, through the same `FramePublisher` /
//! `FrameSubscriber` the camera uses) side by side with a copying transport, a Unix domain
//! socket, measured in the same run.
//!
//! The sender writes the whole payload, then takes the stamp and sends; the receiver takes
//! its time once it holds the message (for the socket: once the whole payload has been read
//! out of the kernel), then reads the payload (one byte per 4 KiB page, so every page is
//! touched). Whatever the payload, a message starts every 4 ms (`DEXPIPE_BENCH_PERIOD_US`
//! overrides it). Sender and receiver are two threads with their own iceoryx2 nodes; both
//! stamps come from CLOCK_MONOTONIC. Run: `cargo bench -p dexpipe-runtime --bench transport`.

use std::io::{Read, Write};
use std::os::unix::net::UnixStream;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use dexpipe_runtime::*;
use ipc_types::*;

const SIZES: [(usize, &str); 4] = [
    (64, "64 B"),
    (64 << 10, "64 KiB"),
    (1 << 20, "1 MiB"),
    (4 << 20, "4 MiB"),
];

#[derive(Clone, Copy, PartialEq)]
enum Mode {
    BusyPoll,
    EventDriven,
}

fn header(bytes: usize) -> FrameHeader {
    FrameHeader {
        width_px: bytes as u32,
        height_px: 1,
        stride_bytes: bytes as u32,
        format: PixelFormat::Mono8.to_wire(),
        ..Default::default()
    }
}

fn touch(pixels: &[u8]) -> u64 {
    pixels.iter().step_by(4096).map(|&b| b as u64).sum::<u64>()
        + *pixels.last().unwrap_or(&0) as u64
}

/// Latency samples per payload and transport, and the sender's period between them. The
/// period is the same for every payload: how long the receiver has slept decides how long it
/// takes to wake up (on this machine a 64 B message after 4 ms asleep takes 1.6x as long as
/// after 0.5 ms), so a period that grew with the payload would be measured as a latency that
/// grows with the payload. Writing 4 MiB takes well under 4 ms.
const LATENCY_SAMPLES: usize = 500;
const LATENCY_PERIOD: Duration = Duration::from_millis(4);

/// The latency period: [`LATENCY_PERIOD`], or `DEXPIPE_BENCH_PERIOD_US` microseconds (to see
/// how the receiver's sleep changes its wake-up time).
fn latency_period() -> Duration {
    std::env::var("DEXPIPE_BENCH_PERIOD_US")
        .ok()
        .and_then(|us| us.parse::<u64>().ok())
        .filter(|&us| us > 0)
        .map_or(LATENCY_PERIOD, Duration::from_micros)
}

/// Starts a message every `period`, however long writing it took.
struct Pace {
    period: Duration,
    next: Instant,
}

impl Pace {
    fn new(period: Duration) -> Self {
        Pace {
            period,
            next: Instant::now() + period,
        }
    }

    fn wait(&mut self) {
        std::thread::sleep(self.next.saturating_duration_since(Instant::now()));
        self.next = Instant::now().max(self.next) + self.period;
    }
}

struct Stats {
    p50_us: f64,
    p99_us: f64,
    max_us: f64,
}

fn stats(mut lat_ns: Vec<u64>) -> Stats {
    lat_ns.sort_unstable();
    let at = |q: f64| lat_ns[((lat_ns.len() - 1) as f64 * q) as usize] as f64 / 1e3;
    Stats {
        p50_us: at(0.5),
        p99_us: at(0.99),
        max_us: *lat_ns.last().unwrap_or(&0) as f64 / 1e3,
    }
}

fn iceoryx_latency(prefix: &str, bytes: usize, mode: Mode) -> Stats {
    let (count, period) = (LATENCY_SAMPLES, latency_period());
    let ready = Arc::new(AtomicBool::new(false));
    let receiver = {
        let prefix = prefix.to_string();
        let ready = ready.clone();
        std::thread::spawn(move || {
            let transport = Transport::open("bench-rx", &prefix).expect("node");
            let sub = transport.frame_subscriber().expect("subscriber");
            let waiter = Waiter::new().expect("waiter");
            let on_frame = waiter.attach(&sub).expect("attach");
            let mut woken = Woken::default();
            ready.store(true, Ordering::Release);
            let mut lat = Vec::with_capacity(count);
            let mut sink = 0u64;
            let deadline = Instant::now() + Duration::from_secs(60);
            while lat.len() < count && Instant::now() < deadline {
                if mode == Mode::EventDriven {
                    waiter
                        .wait(Duration::from_millis(100), &mut woken)
                        .expect("wait")
                        .ok();
                    if !woken.fired(&on_frame) {
                        continue;
                    }
                }
                while let Some(frame) = sub.receive() {
                    let now = monotonic_now_ns();
                    lat.push(now - frame.header().header.stamp_ns);
                    sink += touch(frame.pixels());
                }
            }
            std::hint::black_box(sink);
            lat
        })
    };
    let transport = Transport::open("bench-tx", prefix).expect("node");
    let mut publisher = transport.frame_publisher(bytes).expect("publisher");
    while !ready.load(Ordering::Acquire) {
        std::thread::yield_now();
    }
    std::thread::sleep(Duration::from_millis(50));
    let deadline = Instant::now() + Duration::from_secs(60);
    let mut pace = Pace::new(period);
    let mut n = 0u8;
    while !receiver.is_finished() && Instant::now() < deadline {
        n = n.wrapping_add(1);
        publisher
            .publish(header(bytes), None, |pixels| pixels.fill(n))
            .expect("publish");
        pace.wait();
    }
    stats(receiver.join().expect("receiver"))
}

fn socket_latency(bytes: usize) -> Stats {
    let (count, period) = (LATENCY_SAMPLES, latency_period());
    let (mut tx, mut rx) = UnixStream::pair().expect("socketpair");
    let receiver = std::thread::spawn(move || {
        let mut buffer = vec![0u8; 8 + bytes];
        let mut lat = Vec::with_capacity(count);
        let mut sink = 0u64;
        for _ in 0..count {
            rx.read_exact(&mut buffer).expect("read");
            let now = monotonic_now_ns();
            let stamp = u64::from_le_bytes(buffer[..8].try_into().expect("8 bytes"));
            lat.push(now - stamp);
            sink += touch(&buffer[8..]);
        }
        std::hint::black_box(sink);
        lat
    });
    let mut message = vec![0u8; 8 + bytes];
    let mut pace = Pace::new(period);
    for i in 0..count {
        message[8..].fill(i as u8);
        let stamp = monotonic_now_ns();
        message[..8].copy_from_slice(&stamp.to_le_bytes());
        tx.write_all(&message).expect("write");
        pace.wait();
    }
    stats(receiver.join().expect("receiver"))
}

/// Messages per second and GB/s received while the sender sends back to back.
fn iceoryx_throughput(prefix: &str, bytes: usize) -> (f64, f64) {
    let run_for = Duration::from_millis(500);
    let stop = Arc::new(AtomicBool::new(false));
    let ready = Arc::new(AtomicBool::new(false));
    let receiver = {
        let (prefix, stop, ready) = (prefix.to_string(), stop.clone(), ready.clone());
        std::thread::spawn(move || {
            let transport = Transport::open("bench-rx", &prefix).expect("node");
            let sub = transport.frame_subscriber().expect("subscriber");
            ready.store(true, Ordering::Release);
            let (mut n, mut sink) = (0u64, 0u64);
            while !stop.load(Ordering::Acquire) {
                while let Some(frame) = sub.receive() {
                    sink += touch(frame.pixels());
                    n += 1;
                }
            }
            std::hint::black_box(sink);
            n
        })
    };
    let transport = Transport::open("bench-tx", prefix).expect("node");
    let mut publisher = transport.frame_publisher(bytes).expect("publisher");
    while !ready.load(Ordering::Acquire) {
        std::thread::yield_now();
    }
    std::thread::sleep(Duration::from_millis(50));
    let started = Instant::now();
    let mut k = 0u8;
    while started.elapsed() < run_for {
        k = k.wrapping_add(1);
        publisher
            .publish(header(bytes), None, |pixels| pixels.fill(k))
            .expect("publish");
    }
    let elapsed = started.elapsed().as_secs_f64();
    stop.store(true, Ordering::Release);
    let n = receiver.join().expect("receiver") as f64;
    (n / elapsed, n * bytes as f64 / elapsed / 1e9)
}

fn socket_throughput(bytes: usize) -> (f64, f64) {
    let run_for = Duration::from_millis(500);
    let (mut tx, mut rx) = UnixStream::pair().expect("socketpair");
    let receiver = std::thread::spawn(move || {
        let mut buffer = vec![0u8; bytes];
        let (mut n, mut sink) = (0u64, 0u64);
        while rx.read_exact(&mut buffer).is_ok() {
            sink += touch(&buffer);
            n += 1;
        }
        std::hint::black_box(sink);
        n
    });
    let mut message = vec![0u8; bytes];
    let started = Instant::now();
    let mut k = 0u8;
    while started.elapsed() < run_for {
        k = k.wrapping_add(1);
        message.fill(k);
        tx.write_all(&message).expect("write");
    }
    let elapsed = started.elapsed().as_secs_f64();
    drop(tx);
    let n = receiver.join().expect("receiver") as f64;
    (n / elapsed, n * bytes as f64 / elapsed / 1e9)
}

fn main() {
    // `cargo bench` passes `--bench`; a filter argument is not supported.
    let prefix = format!("dxbench_{}_", std::process::id());
    println!(
        "transport one-way latency (us) and throughput, {} cores, a message every {} us",
        std::thread::available_parallelism().map_or(0, |n| n.get()),
        latency_period().as_micros()
    );
    println!();
    println!("| payload | transport | p50 us | p99 us | max us | msgs/s | GB/s |");
    println!("|---|---|---:|---:|---:|---:|---:|");
    let mut summary = Vec::new();
    for (bytes, label) in SIZES {
        let busy = iceoryx_latency(&prefix, bytes, Mode::BusyPoll);
        let event = iceoryx_latency(&prefix, bytes, Mode::EventDriven);
        let socket = socket_latency(bytes);
        let (ice_rate, ice_gbs) = iceoryx_throughput(&prefix, bytes);
        let (uds_rate, uds_gbs) = socket_throughput(bytes);
        for (name, s, rate, gbs) in [
            ("iceoryx2 busy-poll", &busy, ice_rate, ice_gbs),
            ("iceoryx2 event-driven", &event, f64::NAN, f64::NAN),
            ("unix socket (copy)", &socket, uds_rate, uds_gbs),
        ] {
            let (rate, gbs) = if rate.is_nan() {
                ("".to_string(), "".to_string())
            } else {
                (format!("{rate:.0}"), format!("{gbs:.2}"))
            };
            println!(
                "| {label} | {name} | {:.1} | {:.1} | {:.1} | {rate} | {gbs} |",
                s.p50_us, s.p99_us, s.max_us
            );
        }
        summary.push((label, event.p50_us, socket.p50_us));
    }
    println!();
    let first = summary.first().map_or(1.0, |s| s.1);
    for (label, event, socket) in &summary {
        println!(
            "{label}: event-driven p50 {event:.1} us = {:.2}x the 64 B p50; unix socket p50 / event-driven p50 = {:.1}x",
            event / first,
            socket / event
        );
    }
    // iceoryx2 keeps one node-counter segment per prefix; remove it as the supervisor does.
    if let Err(err) = admin::remove_stale_resources(&prefix) {
        eprintln!("cleanup failed: {err}");
    }
    let leftovers = admin::resource_files(&prefix);
    assert!(leftovers.is_empty(), "bench left {leftovers:?}");
}
