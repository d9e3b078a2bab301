#![allow(clippy::unwrap_used)]
//! What runs and commands leave: a run's cleanup touches exactly its own prefix's resources,
//! not those of a run whose prefix starts with it (or that it starts with); every command
//! (`run`, `echo`, `topics`, `status`) removes what it created however it is stopped; `echo`
//! says what it waits for.

use std::path::PathBuf;
use std::time::Duration;

use dexpipe_runtime::admin;
use dexpipe_tests::*;

const LINE_TIMEOUT: Duration = Duration::from_secs(30);
const RUN_TIMEOUT: Duration = Duration::from_secs(90);

/// A sink and a source at 200 Hz, without a duration.
const PIPELINE: &str = "[pipeline]\nname = \"cleanup\"\n\
    [processes.test-sink]\nbinary = \"test-sink\"\n\
    [processes.test-source]\nbinary = \"test-source\"\nsource = true\n\
    depends_on = [\"test-sink\"]\n\
    [processes.test-source.settings]\nrate_hz = 200.0\nall_streams = false\n";

fn start_run(scratch: &Scratch, prefix: &str, config: &str) -> Supervisor {
    let cfg = scratch.write(&format!("{prefix}.toml"), config);
    let logs = scratch.path.join(format!("logs-{prefix}"));
    Supervisor::start(&[
        "run",
        cfg.to_str().unwrap(),
        "--prefix",
        prefix,
        "--log-dir",
        logs.to_str().unwrap(),
    ])
}

fn wait_ready(sup: &mut Supervisor, name: &str) {
    sup.wait_for_line(LINE_TIMEOUT, |l| {
        l.contains(&format!("{name} is ready (pid "))
    });
}

fn stop(mut sup: Supervisor, signal: i32, prefix: &str) {
    sup.signal(signal);
    assert_eq!(sup.wait_exit(RUN_TIMEOUT), 0, "{}", sup.output());
    assert!(
        leftovers(prefix).is_empty(),
        "left: {:?}",
        leftovers(prefix)
    );
}

/// Every file in /dev/shm and the iceoryx2 root whose name starts with `prefix` but not with
/// `unless` (a plain string match, independent of the cleanup's own parsing).
fn files_starting_with(prefix: &str, unless: Option<&str>) -> Vec<PathBuf> {
    fn walk(dir: &std::path::Path, out: &mut Vec<PathBuf>) {
        for entry in std::fs::read_dir(dir).into_iter().flatten().flatten() {
            let path = entry.path();
            if path.is_dir() {
                walk(&path, out);
            } else {
                out.push(path);
            }
        }
    }
    let mut all = Vec::new();
    walk(std::path::Path::new("/dev/shm"), &mut all);
    walk(&admin::root_dir(), &mut all);
    all.retain(|p| {
        p.file_name().and_then(|n| n.to_str()).is_some_and(|n| {
            n.starts_with(prefix) && !unless.is_some_and(|other| n.starts_with(other))
        })
    });
    all.sort();
    all
}

/// `dexpipe echo service -n count --prefix prefix` to its end within a deadline: its stdout.
fn echo(prefix: &str, service: &str, count: u32) -> String {
    let mut run = Supervisor::start(&[
        "echo",
        service,
        "-n",
        &count.to_string(),
        "--prefix",
        prefix,
    ]);
    let code = run.wait_exit(LINE_TIMEOUT);
    assert_eq!(code, 0, "{}", run.output());
    run.output()
}

#[test]
fn a_run_stopped_and_restarted_beside_one_with_a_nested_prefix_leaves_that_one_whole() {
    let _serial = serial();
    let scratch = Scratch::new("nested");
    // `short` is a string prefix of `long`, as `dexpipe_` is of `dexpipe_contact_`.
    let short = unique_prefix("nested");
    let long = format!("{short}x_");
    let mut runs = [
        (short.clone(), Some(start_run(&scratch, &short, PIPELINE))),
        (long.clone(), Some(start_run(&scratch, &long, PIPELINE))),
    ];
    for (_, sup) in &mut runs {
        wait_ready(sup.as_mut().unwrap(), "test-source");
    }
    // Each in turn is stopped, started again and stopped again while the other runs on.
    for stopped in [0, 1] {
        let survivor = 1 - stopped;
        let (survivor_prefix, stopped_prefix) = (runs[survivor].0.clone(), runs[stopped].0.clone());
        // The survivor's files: for the short prefix, less those of the long one.
        let unless = (survivor == 0).then_some(long.as_str());
        let before = files_starting_with(&survivor_prefix, unless);
        assert!(
            before.iter().any(|p| p.starts_with("/dev/shm")),
            "no shared memory of {survivor_prefix}: {before:?}"
        );
        assert_eq!(
            before,
            leftovers(&survivor_prefix),
            "its own files, exactly"
        );
        let check_survivor = |when: &str| {
            let missing: Vec<_> = before.iter().filter(|p| !p.exists()).collect();
            assert!(
                missing.is_empty(),
                "{when}, the run under {survivor_prefix} lost {missing:?}"
            );
        };
        stop(
            runs[stopped].1.take().unwrap(),
            libc::SIGINT,
            &stopped_prefix,
        );
        check_survivor("after the other's stop");
        let mut again = start_run(&scratch, &stopped_prefix, PIPELINE);
        wait_ready(&mut again, "test-source");
        check_survivor("after the other's start");
        stop(again, libc::SIGINT, &stopped_prefix);
        check_survivor("after the other's second stop");
        // New messages still reach a new node of the survivor.
        let out = echo(&survivor_prefix, "plant/state", 3);
        assert_eq!(
            out.lines().filter(|l| l.starts_with("seq ")).count(),
            3,
            "{out}"
        );
        runs[stopped].1 = Some(start_run(&scratch, &stopped_prefix, PIPELINE));
        wait_ready(runs[stopped].1.as_mut().unwrap(), "test-source");
    }
    for (prefix, sup) in runs {
        stop(sup.unwrap(), libc::SIGINT, &prefix);
    }
}

#[test]
fn echo_says_what_it_waits_for_and_leaves_nothing_on_sigterm_or_sigint() {
    let _serial = serial();
    for signal in [libc::SIGTERM, libc::SIGINT] {
        let prefix = unique_prefix("echo_empty");
        let mut echo = Supervisor::start(&["echo", "plant/state", "--prefix", &prefix]);
        let line = echo.wait_for_line(LINE_TIMEOUT, |l| l.starts_with("dexpipe echo: waiting"));
        assert!(
            line.contains("waiting for plant/state") && line.contains("no other stream exists"),
            "{line}"
        );
        echo.signal(signal);
        assert_eq!(echo.wait_exit(LINE_TIMEOUT), 0, "{}", echo.output());
        assert!(
            leftovers(&prefix).is_empty(),
            "echo stopped by signal {signal} left {:?}",
            leftovers(&prefix)
        );
    }
}

#[test]
fn echo_on_a_stream_nobody_publishes_lists_the_streams_and_leaves_the_run_clean() {
    let _serial = serial();
    let scratch = Scratch::new("echo_run");
    let prefix = unique_prefix("echo_run");
    let mut sup = start_run(&scratch, &prefix, PIPELINE);
    wait_ready(&mut sup, "test-source");
    let mut echo = Supervisor::start(&["echo", "grasp/plan", "--prefix", &prefix]);
    let line = echo.wait_for_line(LINE_TIMEOUT, |l| l.starts_with("dexpipe echo: waiting"));
    for stream in ["plant/state", "test/sequence", "health/test-sink"] {
        assert!(line.contains(stream), "{stream} not listed: {line}");
    }
    echo.signal(libc::SIGTERM);
    assert_eq!(echo.wait_exit(LINE_TIMEOUT), 0, "{}", echo.output());
    let inspectors = admin::list_nodes(&prefix)
        .unwrap()
        .into_iter()
        .filter(|n| n.name.starts_with("dexpipe-inspect-"))
        .count();
    assert_eq!(inspectors, 0, "echo's node outlived it");
    stop(sup, libc::SIGINT, &prefix);
}

#[test]
fn topics_and_status_leave_nothing_with_or_without_a_run_and_status_on_sigterm() {
    let _serial = serial();
    let scratch = Scratch::new("inspect");
    let prefix = unique_prefix("inspect");
    for args in [["topics"], ["status"]] {
        let (code, out, err) = run_to_end(&binary("dexpipe"), &[args[0], "--prefix", &prefix]);
        assert_eq!(code, 0, "{out}{err}");
        assert!(out.contains("no "), "{args:?} on no run: {out}");
        assert!(
            leftovers(&prefix).is_empty(),
            "{args:?} left {:?}",
            leftovers(&prefix)
        );
    }
    // A process that never beats keeps `status` waiting for its heartbeat, long enough to
    // stop it with SIGTERM while its node exists.
    let config = format!(
        "{PIPELINE}\n[processes.mute]\nbinary = \"sh\"\n\
         args = ['-c', 'for a in \"$0\" \"$@\"; do [ \"$a\" = --check ] && exit 0; done; exec sleep 1000']\n"
    );
    let mut sup = start_run(&scratch, &prefix, &config);
    wait_ready(&mut sup, "test-source");
    let (code, out, _) = run_to_end(&binary("dexpipe"), &["topics", "--prefix", &prefix]);
    assert_eq!(code, 0);
    assert!(out.contains("plant/state"), "{out}");
    let mut status = Supervisor::start(&["status", "--prefix", &prefix]);
    wait_until(LINE_TIMEOUT, "status's node", || {
        admin::list_nodes(&prefix)
            .unwrap()
            .iter()
            .any(|n| n.name.starts_with("dexpipe-inspect-") && n.alive)
    });
    status.signal(libc::SIGTERM);
    assert_eq!(status.wait_exit(LINE_TIMEOUT), 0, "{}", status.output());
    assert!(
        !admin::list_nodes(&prefix)
            .unwrap()
            .iter()
            .any(|n| n.name.starts_with("dexpipe-inspect-")),
        "status's node outlived it"
    );
    stop(sup, libc::SIGINT, &prefix);
}

#[test]
fn a_run_stopped_by_sigterm_early_or_late_leaves_nothing() {
    let _serial = serial();
    let scratch = Scratch::new("sigterm");
    // Late: everything ready.
    let prefix = unique_prefix("sigterm_late");
    let mut sup = start_run(&scratch, &prefix, PIPELINE);
    wait_ready(&mut sup, "test-source");
    stop(sup, libc::SIGTERM, &prefix);
    // Early: as soon as the run says it runs, while its children start.
    let prefix = unique_prefix("sigterm_early");
    let mut sup = start_run(&scratch, &prefix, PIPELINE);
    sup.wait_for_line(LINE_TIMEOUT, |l| l.contains("running cleanup ("));
    stop(sup, libc::SIGTERM, &prefix);
}
