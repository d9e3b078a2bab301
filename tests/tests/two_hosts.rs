//! The pipeline across two hosts, on one machine: two `dexpipe run`s under prefixes of their
//! own (standing in for two hosts) joined by their zenoh-bridges on loopback TCP
//! (config/two-hosts/). The whole default task succeeds across the bridge; a bridge killed
//! mid-run is restarted by its supervisor and the streams resume; a payload of another schema
//! version or of the wrong length is dropped and counted, nothing published locally; `dexpipe
//! topics` shows which streams are bridged.
//!
//! The tests send their payloads through `zenoh-bridge --inject`, so that this crate does not
//! depend on zenoh (only the bridge does: tests/layering.rs).

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use dexpipe_runtime::{admin, Transport};
use dexpipe_tests::{
    binary, leftovers, ready_pid, run_to_end, send_signal, serial, unique_prefix, NodeRun, Scratch,
    Supervisor,
};
use ipc_types::{Message, MsgHeader, PlantState, PlantStatus, TrackedGrasp, SCHEMA_VERSION};

fn two_hosts(half: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("../config/two-hosts/{half}.toml"))
}

/// A run of one half under `prefix`, logging into `scratch`/`half`.
fn start_half(half: &str, prefix: &str, scratch: &Scratch, record: bool) -> Supervisor {
    let config = two_hosts(half);
    let logs = scratch.path.join(format!("logs-{half}"));
    let rrd = scratch.path.join(format!("{half}.rrd"));
    let mut args = vec![
        "run".to_string(),
        config.to_string_lossy().into_owned(),
        "--prefix".into(),
        prefix.into(),
        "--log-dir".into(),
        logs.to_string_lossy().into_owned(),
    ];
    if record {
        args.push("--record".into());
        args.push(rrd.to_string_lossy().into_owned());
    }
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    Supervisor::start(&args)
}

/// The counts line the bridge logs when it stops.
fn bridge_counts(scratch: &Scratch, half: &str) -> String {
    let log = scratch
        .path
        .join(format!("logs-{half}"))
        .join("zenoh-bridge.log");
    let text = std::fs::read_to_string(&log).unwrap_or_else(|e| panic!("{}: {e}", log.display()));
    text.lines()
        .rfind(|l| l.contains("counts at stop"))
        .unwrap_or_else(|| panic!("no counts in {}:\n{text}", log.display()))
        .to_string()
}

fn count_of(line: &str, name: &str) -> u64 {
    line.split(&format!("{name}: "))
        .nth(1)
        .and_then(|rest| rest.split([',', ' ', '}']).next())
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("no {name} in {line}"))
}

const RUN_TIMEOUT: Duration = Duration::from_secs(120);

#[test]
fn the_default_task_succeeds_across_the_bridge_held_at_the_end() {
    let _serial = serial();
    let scratch = Scratch::new("two_hosts_task");
    let control_prefix = unique_prefix("2h_control");
    let vision_prefix = unique_prefix("2h_vision");
    let mut control = start_half("control", &control_prefix, &scratch, false);
    let mut vision = start_half("vision", &vision_prefix, &scratch, true);
    let control_code = control.wait_exit(RUN_TIMEOUT);
    let vision_code = vision.wait_exit(RUN_TIMEOUT);
    let control_out = control.output();
    assert_eq!(control_code, 0, "control half:\n{control_out}");
    assert_eq!(vision_code, 0, "vision half:\n{}", vision.output());
    // The verdict is the control half's (the plant is there): held at the end.
    assert!(
        control_out.contains("result:   success") && control_out.contains("held"),
        "{control_out}"
    );
    // Each bridge carried its streams both ways.
    for half in ["control", "vision"] {
        let counts = bridge_counts(&scratch, half);
        assert!(count_of(&counts, "exported") > 0, "{half}: {counts}");
        assert!(count_of(&counts, "imported") > 0, "{half}: {counts}");
        assert!(
            counts.contains(
                "DropCounts { wrong_type: 0, wrong_length: 0, schema_version: 0, invalid: 0"
            ),
            "{half}: {counts}"
        );
    }
    for prefix in [&control_prefix, &vision_prefix] {
        assert!(
            leftovers(prefix).is_empty(),
            "{prefix}: {:?}",
            leftovers(prefix)
        );
    }
}

/// The newest heartbeat status of the zenoh-bridge under the probe's prefix.
fn bridge_status(
    health: &dexpipe_runtime::Subscriber<ipc_types::Health>,
    last: &mut String,
) -> String {
    if let Some(h) = health.latest() {
        *last = h.status().to_string();
    }
    last.clone()
}

/// The `lost=` count of a bridge status (0 where the status has none yet).
fn remotes_lost(status: &str) -> u64 {
    status
        .split_whitespace()
        .find_map(|w| w.strip_prefix("lost="))
        .and_then(|n| n.parse().ok())
        .unwrap_or(0)
}

fn wait_status(
    what: &str,
    health: &dexpipe_runtime::Subscriber<ipc_types::Health>,
    timeout: Duration,
    cond: impl Fn(&str) -> bool,
) {
    let deadline = Instant::now() + timeout;
    let mut last = String::new();
    while !cond(&bridge_status(health, &mut last)) {
        assert!(
            Instant::now() < deadline,
            "{what}: the bridge's status is still {last:?} after {timeout:?}"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
}

#[test]
fn a_killed_bridge_is_restarted_and_the_other_half_resumes() {
    let _serial = serial();
    let scratch = Scratch::new("two_hosts_kill");
    let control_prefix = unique_prefix("2h_kill_control");
    let vision_prefix = unique_prefix("2h_kill_vision");
    let mut control = start_half("control", &control_prefix, &scratch, false);
    let mut vision = start_half("vision", &vision_prefix, &scratch, false);
    let line = vision.wait_for_line(RUN_TIMEOUT, |l| l.contains("zenoh-bridge is ready (pid"));
    let pid = ready_pid(&line).expect("pid");
    {
        let probe = Transport::open("test-probe", &control_prefix).expect("probe");
        let health = probe.health_subscriber("zenoh-bridge").expect("health");
        let tracked = probe.subscriber::<TrackedGrasp>().expect("grasp/tracked");
        // The halves are joined and grasp/tracked crosses.
        wait_status("joined", &health, RUN_TIMEOUT, |s| {
            s.starts_with("remotes=1")
        });
        let deadline = Instant::now() + RUN_TIMEOUT;
        while tracked.receive().is_none() {
            assert!(Instant::now() < deadline, "no grasp/tracked crossed");
            std::thread::sleep(Duration::from_millis(5));
        }
        // `dexpipe topics` tells the bridged streams from the local ones.
        let (code, topics, err) =
            run_to_end(&binary("dexpipe"), &["topics", "--prefix", &control_prefix]);
        assert_eq!(code, 0, "{err}");
        let origin = |service: &str| {
            topics
                .lines()
                .find(|l| l.split_whitespace().next() == Some(service))
                .and_then(|l| l.split_whitespace().nth(2))
                .unwrap_or_else(|| panic!("no {service} in:\n{topics}"))
                .to_string()
        };
        for bridged in [
            "vision/contour",
            "grasp/tracked",
            "grasp/plan",
            "plant/state",
        ] {
            assert_eq!(origin(bridged), "bridged", "{bridged}:\n{topics}");
        }
        for local in ["control/command", "force/setpoint"] {
            assert_eq!(origin(local), "local", "{local}:\n{topics}");
        }
        send_signal(pid, libc::SIGKILL);
        // The control half sees its remote gone. The supervisor restarts the killed bridge at
        // once, so the gap may close before the next heartbeat: the count of lost remotes
        // says it happened either way.
        wait_status("remote gone", &health, Duration::from_secs(10), |s| {
            remotes_lost(s) >= 1
        });
        while tracked.receive().is_some() {}
        // The vision half's supervisor restarts its bridge; the halves join again and
        // grasp/tracked resumes.
        vision.wait_for_line(RUN_TIMEOUT, |l| {
            l.contains("zenoh-bridge is ready (pid") && ready_pid(l) != Some(pid)
        });
        wait_status("joined again", &health, Duration::from_secs(20), |s| {
            s.starts_with("remotes=1")
        });
        let deadline = Instant::now() + Duration::from_secs(20);
        while tracked.receive().is_none() {
            assert!(Instant::now() < deadline, "grasp/tracked did not resume");
            std::thread::sleep(Duration::from_millis(5));
        }
    }
    let control_code = control.wait_exit(RUN_TIMEOUT);
    let vision_code = vision.wait_exit(RUN_TIMEOUT);
    assert_eq!(control_code, 0, "control half:\n{}", control.output());
    assert_eq!(vision_code, 0, "vision half:\n{}", vision.output());
    assert!(
        vision.output().contains("restarting"),
        "{}",
        vision.output()
    );
    for prefix in [&control_prefix, &vision_prefix] {
        let _ = admin::remove_stale_resources(prefix);
        assert!(
            leftovers(prefix).is_empty(),
            "{prefix}: {:?}",
            leftovers(prefix)
        );
    }
}

/// A TCP port free on loopback now.
fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .map(|a| a.port())
        .expect("a free port")
}

fn bytes_of<T: Message>(message: &T) -> Vec<u8> {
    // SAFETY: `T: Message` is repr(C) plain data, started from zeros (`Message::zeroed`), so
    // every byte is initialised; the slice borrows `message` for the copy.
    unsafe {
        std::slice::from_raw_parts(
            std::ptr::from_ref(message).cast::<u8>(),
            std::mem::size_of::<T>(),
        )
    }
    .to_vec()
}

/// `zenoh-bridge --inject plant/state --payload FILE` connected to `port`, under `prefix`.
fn inject(scratch: &Scratch, prefix: &str, port: u16, name: &str, payload: &[u8]) {
    let settings = scratch.write(
        &format!("{name}-inject.toml"),
        &format!("listen = []\nconnect = [\"tcp/127.0.0.1:{port}\"]\npipeline = \"drops\"\n"),
    );
    let file = scratch.path.join(format!("{name}.bin"));
    std::fs::write(&file, payload).expect("payload");
    let out = Command::new(binary("zenoh-bridge"))
        .arg("--settings")
        .arg(&settings)
        .args(["--inject", "plant/state", "--payload"])
        .arg(&file)
        .env("DEXPIPE_PREFIX", prefix)
        .output()
        .expect("zenoh-bridge --inject");
    assert!(
        out.status.success(),
        "--inject {name}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn payloads_of_another_schema_or_length_are_dropped_and_counted() {
    let _serial = serial();
    let scratch = Scratch::new("two_hosts_drops");
    let prefix = unique_prefix("2h_drops");
    let port = free_port();
    let bridge = binary("zenoh-bridge");
    let mut run = NodeRun::start(
        bridge.to_str().expect("path"),
        "zenoh-bridge",
        &prefix,
        &format!(
            "pipeline = \"drops\"\nlisten = [\"tcp/127.0.0.1:{port}\"]\nimport = [\"plant/state\"]\n"
        ),
    );
    {
        let probe = Transport::open("test-probe", &prefix).expect("probe");
        let health = probe.health_subscriber("zenoh-bridge").expect("health");
        let states = probe.subscriber::<PlantState>().expect("plant/state");
        run.wait_for("the first heartbeat", || health.latest().map(|_| ()));

        let mut good = PlantState::zeroed();
        good.header = MsgHeader {
            seq: 1,
            stamp_ns: 2,
            origin_stamp_ns: 1,
            schema_version: SCHEMA_VERSION,
            reserved: 0,
        };
        good.status = PlantStatus::Ok.to_wire();
        let mut other_version = good;
        other_version.header.schema_version = SCHEMA_VERSION + 1;
        let good_bytes = bytes_of(&good);
        inject(
            &scratch,
            &prefix,
            port,
            "version",
            &bytes_of(&other_version),
        );
        inject(
            &scratch,
            &prefix,
            port,
            "short",
            &good_bytes[..good_bytes.len() - 8],
        );
        let mut last = String::new();
        run.wait_for("both drops counted", || {
            let s = bridge_status(&health, &mut last);
            s.contains("drop=2 (ver=1 len=1").then_some(())
        });
        assert!(last.contains(" in=0 "), "{last}");
        assert!(
            states.receive().is_none(),
            "a dropped payload was published"
        );

        // The same path carries a valid one: the test can fail.
        inject(&scratch, &prefix, port, "good", &good_bytes);
        let state = run.wait_for("the valid state", || states.receive());
        let header = std::mem::size_of::<MsgHeader>();
        assert_eq!(bytes_of(&*state)[header..], good_bytes[header..]);
        let mut last = String::new();
        run.wait_for("the import counted", || {
            bridge_status(&health, &mut last)
                .contains(" in=1 drop=2")
                .then_some(())
        });
    }
    run.stop_cleanly();
}
