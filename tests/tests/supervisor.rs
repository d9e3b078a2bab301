#![allow(clippy::unwrap_used)]
//! The backbone through the supervisor: real binaries, an isolated prefix per test, deadlines
//! instead of sleeps, and nothing left in /dev/shm.

use std::collections::BTreeMap;
use std::path::Path;
use std::process::Command;
use std::time::Duration;

use dexpipe_runtime::Transport;
use dexpipe_tests::*;
use ipc_types::Health;

const RUN_TIMEOUT: Duration = Duration::from_secs(90);

fn parse_result(path: &Path) -> BTreeMap<String, u64> {
    let text = std::fs::read_to_string(path)
        .unwrap_or_else(|err| panic!("no sink result at {}: {err}", path.display()));
    text.lines()
        .filter_map(|l| l.split_once('='))
        .map(|(k, v)| (k.to_string(), v.parse().expect("number")))
        .collect()
}

fn config(name: &str, source_settings: &str, sink_result: &Path, with_tap: bool) -> String {
    let mut text = format!(
        r#"
[pipeline]
name = "{name}"
grace_period_s = 3.0

[processes.test-sink]
binary = "test-sink"
[processes.test-sink.settings]
result = "{result}"

[processes.test-source]
binary = "test-source"
source = true
depends_on = ["test-sink"{tap_dep}]
[processes.test-source.settings]
{source_settings}
"#,
        result = sink_result.display(),
        tap_dep = if with_tap { ", \"rerun-tap\"" } else { "" },
    );
    if with_tap {
        text.push_str(
            r#"
[processes.rerun-tap]
binary = "rerun-tap"
recorder = true
[processes.rerun-tap.settings]
image_rate_hz = 5.0
"#,
        );
    }
    text
}

fn rerun() -> std::path::PathBuf {
    rerun_cli().expect(
        "the rerun CLI is needed to verify recordings: pip install rerun-sdk==0.36.3 (.ci/run installs it)",
    )
}

fn assert_recording_has_every_stream(rrd: &Path) {
    let rerun = rerun();
    let verify = Command::new(&rerun)
        .args(["rrd", "verify"])
        .arg(rrd)
        .output()
        .expect("run rerun rrd verify");
    assert!(
        verify.status.success(),
        "rerun rrd verify failed:\n{}{}",
        String::from_utf8_lossy(&verify.stdout),
        String::from_utf8_lossy(&verify.stderr)
    );
    let print = Command::new(&rerun)
        .args(["rrd", "print", "-v"])
        .arg(rrd)
        .output()
        .expect("run rerun rrd print");
    let contents = String::from_utf8_lossy(&print.stdout).to_string()
        + &String::from_utf8_lossy(&print.stderr);
    // One documented entity per stream (see rerun-tap's crate docs).
    for entity in [
        "/camera/image",
        "/camera/image/contour",
        "/camera/image/grasp",
        "/object/contacts",
        "/object/boundary",
        "/object/regrasp_path",
        "/grasp/grid",
        "/force/norm_n",
        "/control/actuator_force_n",
        "/plant/position_m",
        "/health/test-source/msgs_out",
        "/health/test-sink/msgs_in",
    ] {
        assert!(
            contents.contains(entity),
            "{entity} missing from the recording; rerun rrd print says:\n{}",
            &contents[..contents.len().min(4000)]
        );
    }
}

#[test]
fn stream_at_1khz_for_5s_is_lossless_in_order_and_recorded() {
    let _serial = serial();
    let scratch = Scratch::new("lossless");
    let prefix = unique_prefix("lossless");
    let result = scratch.path.join("sink.txt");
    let rrd = scratch.path.join("run.rrd");
    let cfg = scratch.write(
        "run.toml",
        &config("lossless", "rate_hz = 1000.0\ncount = 5000", &result, true),
    );
    let logs = scratch.path.join("logs");
    let mut sup = Supervisor::start(&[
        "run",
        cfg.to_str().unwrap(),
        "--prefix",
        &prefix,
        "--record",
        rrd.to_str().unwrap(),
        "--log-dir",
        logs.to_str().unwrap(),
    ]);
    let code = sup.wait_exit(RUN_TIMEOUT);
    assert_eq!(code, 0, "the run failed:\n{}", sup.output());
    assert!(sup.output().contains("every source finished"));
    let r = parse_result(&result);
    assert_eq!(r["sequence_received"], 5000, "{r:?}");
    assert_eq!(r["sequence_in_order"], 5000, "{r:?}");
    assert_eq!(r["states_received"], 5000, "{r:?}");
    assert_eq!(r["states_missed"], 0, "{r:?}");
    assert_eq!(r["states_out_of_order"], 0, "{r:?}");
    assert_eq!(r["states_invalid"], 0, "{r:?}");
    assert!(logs.join("test-source.log").exists());
    assert_recording_has_every_stream(&rrd);
    assert!(
        leftovers(&prefix).is_empty(),
        "left: {:?}",
        leftovers(&prefix)
    );
}

#[test]
fn malformed_messages_are_counted_and_dropped_and_the_consumer_keeps_running() {
    let _serial = serial();
    let scratch = Scratch::new("malformed");
    let prefix = unique_prefix("malformed");
    let result = scratch.path.join("sink.txt");
    let cfg = scratch.write(
        "run.toml",
        &config(
            "malformed",
            "rate_hz = 1000.0\ncount = 3000\nall_streams = false\nmalformed_every = 50",
            &result,
            false,
        ),
    );
    let logs = scratch.path.join("logs");
    let mut sup = Supervisor::start(&[
        "run",
        cfg.to_str().unwrap(),
        "--prefix",
        &prefix,
        "--log-dir",
        logs.to_str().unwrap(),
    ]);
    assert_eq!(sup.wait_exit(RUN_TIMEOUT), 0, "{}", sup.output());
    let r = parse_result(&result);
    // Every 50th of 3000 is malformed, alternately NaN and a length over capacity.
    assert_eq!(r["states_invalid"], 60, "{r:?}");
    assert_eq!(r["states_received"], 2940, "{r:?}");
    assert_eq!(r["states_missed"], 0, "{r:?}");
    // The sink consumed to the very end: the last message came after the last malformed one.
    assert_eq!(r["sequence_last"], 3000, "{r:?}");
    let sink_log = std::fs::read_to_string(logs.join("test-sink.log")).unwrap();
    // Logged once per burst (one line a second names the field and how many more followed).
    assert!(
        sink_log.contains("plant/state: dropped an invalid message: field `"),
        "{sink_log}"
    );
    assert!(leftovers(&prefix).is_empty());
}

fn wait_ready(sup: &mut Supervisor, name: &str, not_pid: Option<u32>) -> u32 {
    let ready = format!("{name} is ready (pid ");
    let line = sup.wait_for_line(Duration::from_secs(30), |l| {
        l.contains(&ready) && ready_pid(l).is_some_and(|p| Some(p) != not_pid)
    });
    ready_pid(&line).expect("pid")
}

#[test]
fn sigkilled_child_is_restarted_and_its_stream_resumes_and_nothing_is_left() {
    let _serial = serial();
    let scratch = Scratch::new("restart");
    let prefix = unique_prefix("restart");
    let result = scratch.path.join("sink.txt");
    let cfg = scratch.write(
        "run.toml",
        &config(
            "restart",
            "rate_hz = 500.0\nall_streams = false",
            &result,
            false,
        ),
    );
    let logs = scratch.path.join("logs");
    let mut sup = Supervisor::start(&[
        "run",
        cfg.to_str().unwrap(),
        "--prefix",
        &prefix,
        "--duration",
        "120",
        "--log-dir",
        logs.to_str().unwrap(),
    ]);
    let sink_pid = wait_ready(&mut sup, "test-sink", None);
    let source_pid = wait_ready(&mut sup, "test-source", None);
    send_signal(sink_pid, libc::SIGKILL);
    let new_pid = wait_ready(&mut sup, "test-sink", Some(sink_pid));
    assert_ne!(new_pid, sink_pid);
    assert!(sup.output().contains("signal 9 (SIGKILL); restarting"));
    {
        // The restarted sink's heartbeat shows the stream flowing again.
        let probe = Transport::open("test-probe", &prefix).expect("probe");
        let health = probe.health_subscriber("test-sink").expect("health");
        let mut first: Option<Health> = None;
        wait_until(
            Duration::from_secs(20),
            "the restarted sink to receive",
            || {
                while let Some(h) = health.receive() {
                    if h.pid != new_pid {
                        continue;
                    }
                    match &first {
                        None => first = Some(*h),
                        Some(f) if h.msgs_in > f.msgs_in + 100 => return true,
                        Some(_) => {}
                    }
                }
                false
            },
        );
    }
    // The inspection commands see the running pipeline.
    let dexpipe = |args: &[&str]| {
        let out = Command::new(binary("dexpipe"))
            .args(args)
            .args(["--prefix", &prefix])
            .output()
            .expect("run dexpipe");
        assert!(out.status.success(), "dexpipe {args:?} failed: {out:?}");
        String::from_utf8_lossy(&out.stdout).to_string()
    };
    let topics = dexpipe(&["topics"]);
    for service in [
        "plant/state",
        "test/sequence",
        "health/test-sink",
        "health/test-source",
    ] {
        assert!(
            topics.contains(service),
            "{service} missing from topics:\n{topics}"
        );
    }
    let status = dexpipe(&["status"]);
    assert!(
        status.contains(&format!("test-sink pid {new_pid} running")),
        "{status}"
    );
    let echo = dexpipe(&["echo", "plant/state", "-n", "3"]);
    assert_eq!(
        echo.lines().filter(|l| l.starts_with("seq ")).count(),
        3,
        "{echo}"
    );
    sup.signal(libc::SIGINT);
    assert_eq!(sup.wait_exit(RUN_TIMEOUT), 0, "{}", sup.output());
    for pid in [sink_pid, new_pid, source_pid] {
        assert!(!process_alive(pid), "pid {pid} outlived the supervisor");
    }
    assert!(
        leftovers(&prefix).is_empty(),
        "left: {:?}",
        leftovers(&prefix)
    );
}

#[test]
fn sigint_stops_every_child_within_the_grace_period_and_flushes_the_recording() {
    let _serial = serial();
    let scratch = Scratch::new("sigint");
    let prefix = unique_prefix("sigint");
    let result = scratch.path.join("sink.txt");
    let rrd = scratch.path.join("run.rrd");
    let cfg = scratch.write(
        "run.toml",
        &config("sigint", "rate_hz = 1000.0", &result, true),
    );
    let logs = scratch.path.join("logs");
    let mut sup = Supervisor::start(&[
        "run",
        cfg.to_str().unwrap(),
        "--prefix",
        &prefix,
        "--record",
        rrd.to_str().unwrap(),
        "--duration",
        "120",
        "--log-dir",
        logs.to_str().unwrap(),
    ]);
    let pids = [
        wait_ready(&mut sup, "test-sink", None),
        wait_ready(&mut sup, "rerun-tap", None),
        wait_ready(&mut sup, "test-source", None),
    ];
    // Let every stream publish a few times before stopping.
    let probe = Transport::open("test-probe", &prefix).expect("probe");
    let health = probe.health_subscriber("test-source").expect("health");
    wait_until(Duration::from_secs(20), "the source to publish", || {
        health.latest().is_some_and(|h| h.msgs_out > 500)
    });
    drop(health);
    drop(probe);
    sup.signal(libc::SIGINT);
    assert_eq!(sup.wait_exit(RUN_TIMEOUT), 0, "{}", sup.output());
    let out = sup.output();
    assert!(out.contains("stopping: stop requested (signal)"), "{out}");
    assert!(
        !out.contains("did not stop within the grace period"),
        "a child had to be killed:\n{out}"
    );
    assert!(out.contains("dexpipe run summary"), "{out}");
    for pid in pids {
        assert!(!process_alive(pid), "pid {pid} outlived the supervisor");
    }
    // The sink wrote its result on SIGTERM: it stopped cleanly, not by SIGKILL.
    assert!(parse_result(&result)["states_received"] > 0);
    assert_recording_has_every_stream(&rrd);
    assert!(
        leftovers(&prefix).is_empty(),
        "left: {:?}",
        leftovers(&prefix)
    );
}

#[test]
fn the_embedded_default_pipeline_checks() {
    let _serial = serial();
    let out = Command::new(binary("dexpipe"))
        .args(["run", "--check"])
        .output()
        .expect("run dexpipe");
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{out:?}");
    for process in [
        "rerun-tap",
        "camera-ingest",
        "contour-extraction",
        "grasp-planner",
        "force-allocator",
        "contact-controller",
        "plant-simulator",
    ] {
        assert!(text.contains(process), "{process} missing: {text}");
    }
}

fn run_bad(cfg_text: &str, expect: &[&str]) {
    let scratch = Scratch::new("bad");
    let prefix = unique_prefix("bad");
    let cfg = scratch.write("bad.toml", cfg_text);
    let logs = scratch.path.join("logs");
    let mut sup = Supervisor::start(&[
        "run",
        cfg.to_str().unwrap(),
        "--prefix",
        &prefix,
        "--log-dir",
        logs.to_str().unwrap(),
    ]);
    let code = sup.wait_exit(Duration::from_secs(30));
    let out = sup.output();
    assert_eq!(code, 2, "expected exit code 2:\n{out}");
    assert!(out.contains("bad.toml"), "the error names the file:\n{out}");
    for e in expect {
        assert!(out.contains(e), "expected {e:?} in:\n{out}");
    }
    assert!(!out.contains("is ready"), "something started:\n{out}");
    assert!(!logs.join("test-sink.log").exists(), "a child was started");
    assert!(leftovers(&prefix).is_empty());
}

#[test]
fn bad_configs_fail_clearly_before_anything_starts() {
    let _serial = serial();
    let good = "[pipeline]\nname = \"bad\"\n[processes.test-sink]\nbinary = \"test-sink\"\n";
    // An unknown key.
    run_bad(
        &good.replace("name = \"bad\"", "name = \"bad\"\ngrace_perod_s = 2.0"),
        &["grace_perod_s", "unknown field"],
    );
    // A missing binary.
    run_bad(
        &good.replace(
            "binary = \"test-sink\"",
            "binary = \"no-such-dexpipe-binary\"",
        ),
        &["processes.test-sink.binary", "no-such-dexpipe-binary"],
    );
    // A dependency cycle.
    run_bad(
        &format!(
            "{good}depends_on = [\"b\"]\n[processes.b]\nbinary = \"test-sink\"\ndepends_on = [\"test-sink\"]\n"
        ),
        &["cycle", "b -> test-sink"],
    );
    // A process's own settings with an unknown key, caught by its --check.
    run_bad(
        &format!("{good}[processes.test-sink.settings]\nresullt = \"x\"\n"),
        &["processes.test-sink.settings", "resullt"],
    );
    // A process table repeating the world, which is declared once for every process.
    run_bad(
        &format!("{good}[processes.test-sink.settings.world.object]\nmass_kg = 1.0\n"),
        &["processes.test-sink.settings.world", "declared once"],
    );
    // A value of the world out of range, named from the top of the file.
    run_bad(
        &format!("{good}[world.object]\nmass_kg = -1.0\n"),
        &["world.object.mass_kg"],
    );
}
