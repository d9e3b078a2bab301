//! Shared memory that only its owner can use (issue 14, item 7). iceoryx2 0.10 creates every
//! shared-memory segment, static storage file, socket and monitoring lock of a node owner-only
//! (read-write for the owner alone; its `dev_permissions` feature, which this workspace does
//! not enable, would make them world-writable): this test checks the modes of every resource
//! of a running publisher and a heartbeat, and, where the machine allows it (run as root with
//! `setpriv`), that a process of another user (`nobody`) can neither read nor write them nor
//! join the run.

use std::os::unix::fs::{MetadataExt, PermissionsExt};
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use dexpipe_runtime::{admin, Transport};
use dexpipe_tests::{binary, leftovers, unique_prefix, Sequence};

const NOBODY: u32 = 65534;

/// `program args` run as the user and group `NOBODY` with no supplementary groups.
fn as_nobody(program: &Path, args: &[&str]) -> Command {
    let mut command = Command::new("setpriv");
    command
        .args([
            format!("--reuid={NOBODY}"),
            format!("--regid={NOBODY}"),
            "--clear-groups".to_string(),
            "--".to_string(),
        ])
        .arg(program)
        .args(args)
        .stdin(Stdio::null());
    command
}

/// Whether this machine can run a process as another user: root, and `setpriv` works.
fn second_user_available() -> bool {
    // SAFETY: geteuid has no preconditions.
    let root = unsafe { libc::geteuid() } == 0;
    root && as_nobody(Path::new("true"), &[])
        .status()
        .is_ok_and(|s| s.success())
}

/// Runs `command` to its end within `timeout`: its exit code, or `None` if it was still
/// running (then it is killed).
fn exit_within(mut command: Command, timeout: Duration) -> Option<i32> {
    let mut child = command
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("spawn");
    let deadline = Instant::now() + timeout;
    loop {
        if let Some(status) = child.try_wait().expect("wait") {
            return Some(status.code().unwrap_or(-1));
        }
        if Instant::now() > deadline {
            let _ = child.kill();
            let _ = child.wait();
            return None;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[test]
fn a_runs_resources_are_its_owners_alone() {
    let prefix = unique_prefix("shm_owner");
    let transport = Transport::open("shm-owner", &prefix).expect("transport");
    let mut states = transport.publisher::<Sequence>().expect("publisher");
    let _heartbeat = transport.heartbeat().expect("heartbeat");
    let _subscriber = transport.subscriber::<Sequence>().expect("subscriber");
    states.publish(None, |_| {}).expect("publish");

    let files = admin::resource_files(&prefix);
    let in_shm = files.iter().filter(|f| f.starts_with("/dev/shm")).count();
    assert!(in_shm >= 3, "the run's shared memory: {files:?}");
    let mut readable = Vec::new();
    for file in &files {
        let meta = std::fs::metadata(file).expect("metadata");
        let mode = meta.permissions().mode() & 0o777;
        // SAFETY: geteuid has no preconditions.
        assert_eq!(meta.uid(), unsafe { libc::geteuid() }, "{}", file.display());
        if mode & 0o077 != 0 {
            readable.push(format!("{} {mode:o}", file.display()));
        }
    }
    assert!(
        readable.is_empty(),
        "resources others can use: {readable:?}"
    );

    if second_user_available() {
        let shm: Vec<_> = files.iter().filter(|f| f.starts_with("/dev/shm")).collect();
        for file in &shm {
            let path = file.to_string_lossy();
            let read = as_nobody(
                Path::new("sh"),
                &["-c", "exec cat \"$0\" > /dev/null", &path],
            )
            .stderr(Stdio::null())
            .status()
            .expect("setpriv");
            assert!(!read.success(), "nobody read {path}");
            let write = as_nobody(Path::new("sh"), &["-c", "exec printf x >> \"$0\"", &path])
                .stderr(Stdio::null())
                .status()
                .expect("setpriv");
            assert!(!write.success(), "nobody wrote {path}");
        }
        // A process of another user cannot join the run: test-sink subscribes to
        // test/sequence and would run until stopped. Where nobody can execute it (its
        // `--check` passes; a target directory in a private home cannot be entered), under
        // the run's prefix it fails at once.
        let sink = binary("test-sink");
        let check = as_nobody(&sink, &["--check"]);
        if exit_within(check, Duration::from_secs(20)) == Some(0) {
            let mut join = as_nobody(&sink, &[]);
            join.env("DEXPIPE_PREFIX", &prefix);
            let code = exit_within(join, Duration::from_secs(20));
            assert!(
                matches!(code, Some(c) if c != 0),
                "nobody's test-sink joined the run (exit {code:?})"
            );
        } else {
            eprintln!(
                "nobody cannot execute {}: the join was not tried",
                sink.display()
            );
        }
        // What it may have created before failing is not the run's to keep.
        for file in admin::resource_files(&prefix) {
            let meta = std::fs::metadata(&file).expect("metadata");
            if meta.uid() == NOBODY {
                let _ = std::fs::remove_file(&file);
            }
        }
        // The owner's run is intact: its subscriber still receives.
        states
            .publish(None, |_| {})
            .expect("publish after the attempt");
        let received = std::iter::from_fn(|| _subscriber.receive()).count();
        assert_eq!(received, 2, "the owner's subscriber");
    } else {
        eprintln!("no second user here (not root, or no setpriv): only the modes were checked");
    }
    drop(states);
    drop(_subscriber);
    drop(_heartbeat);
    drop(transport);
    // The node counter outlives the nodes (iceoryx2 keeps it for the prefix's next node); the
    // supervisor's cleanup removes it at the end of a run, as here.
    admin::remove_stale_resources(&prefix).expect("cleanup");
    assert!(leftovers(&prefix).is_empty(), "{:?}", leftovers(&prefix));
}
