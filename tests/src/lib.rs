//! Multi-process integration tests of dexpipe, their fixture processes (`test-source`,
//! `test-sink`: small test-only processes, not product stubs) and the harness the tests share:
//! unique iceoryx2 prefixes, a supervisor handle that watches its console, deadlines instead
//! of sleeps, and the check that nothing is left in /dev/shm.

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc::{channel, Receiver, RecvTimeoutError};
use std::time::{Duration, Instant};

use dexpipe_runtime::*;
use ipc_types::*;

/// A test-only message on the `test/sequence` service, with overflow off: the publisher
/// waits for a slow subscriber, so nothing is lost.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
pub struct Sequence {
    /// Common header.
    pub header: MsgHeader,
    /// The value, equal to `header.seq` when sent by `test-source`.
    pub value: u64,
    /// A NaN here marks a malformed message.
    pub payload: f64,
}

// SAFETY: repr(C), integers and floats only.
unsafe impl Message for Sequence {
    const SERVICE: ServiceDef = ServiceDef {
        name: "test/sequence",
        qos: Qos {
            history: 0,
            subscriber_buffer: 64,
            max_publishers: 2,
            max_subscribers: 4,
            max_nodes: 8,
            safe_overflow: false,
        },
    };
    fn header(&self) -> &MsgHeader {
        &self.header
    }
    fn header_mut(&mut self) -> &mut MsgHeader {
        &mut self.header
    }
    fn validate(&self) -> Result<(), InvalidMessage> {
        if !self.payload.is_finite() {
            return Err(InvalidMessage {
                field: "payload",
                reason: "not a finite number",
            });
        }
        Ok(())
    }
}

/// Serialises the multi-process tests of one test binary: each starts several processes with
/// 1 kHz streams, and on a 2-core machine running them side by side would only measure the
/// scheduler. Hold the guard for the whole test.
pub fn serial() -> std::sync::MutexGuard<'static, ()> {
    static SERIAL: std::sync::Mutex<()> = std::sync::Mutex::new(());
    SERIAL
        .lock()
        .unwrap_or_else(|poisoned| poisoned.into_inner())
}

/// A prefix no other test or run uses.
pub fn unique_prefix(test: &str) -> String {
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.subsec_nanos())
        .unwrap_or(0);
    format!("dxt_{test}_{}_{nanos}_", std::process::id())
}

/// The directory holding the workspace binaries (`target/<profile>`).
pub fn bin_dir() -> PathBuf {
    let exe = std::env::current_exe().expect("test executable path");
    // target/<profile>/deps/<test-binary>
    exe.parent()
        .and_then(Path::parent)
        .map(Path::to_path_buf)
        .expect("target directory")
}

/// The path of a workspace binary; panics with the command that builds it when missing.
///
/// Cargo builds a package's binaries only for that package's own integration tests, so every
/// package with a binary has a `tests/cli.rs` (see [`assert_child_contract`]): that is what
/// makes `cargo test --workspace` on a clean clone build every binary these tests start.
pub fn binary(name: &str) -> PathBuf {
    let path = bin_dir().join(name);
    assert!(
        path.exists(),
        "{} is missing: run the tests with `cargo test --workspace`, which builds every binary \
         of a package with a tests/cli.rs",
        path.display()
    );
    path
}

/// Runs `exe` with `args` to its end: (exit code, stdout, stderr).
pub fn run_to_end(exe: &Path, args: &[&str]) -> (i32, String, String) {
    let out = Command::new(exe)
        .args(args)
        .stdin(Stdio::null())
        .output()
        .unwrap_or_else(|err| panic!("cannot run {}: {err}", exe.display()));
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// Checks the child-process contract of `dexpipe_runtime::child` on the process binary `exe`
/// (`env!("CARGO_BIN_EXE_<name>")`): `--help` exits 0 and documents the standard arguments,
/// `--check` passes on the defaults, and a settings file with an unknown key, or one that
/// does not exist, exits 2 with a message naming the process and the key or the file.
/// `extra` are arguments of the process's own that every call needs.
pub fn assert_child_contract(exe: &str, process: &str, extra: &[&str]) {
    let exe = Path::new(exe);
    fn with<'a>(args: &[&'a str], extra: &[&'a str]) -> Vec<&'a str> {
        args.iter().chain(extra).copied().collect()
    }
    let (code, help, _) = run_to_end(exe, &["--help"]);
    assert_eq!(code, 0, "{process} --help");
    for arg in ["--settings", "--prefix", "--check"] {
        assert!(help.contains(arg), "{process} --help lacks {arg}:\n{help}");
    }

    let (code, _, err) = run_to_end(exe, &with(&["--check"], extra));
    assert_eq!(code, 0, "{process} --check on the defaults: {err}");

    let scratch = Scratch::new(&format!("contract_{process}"));
    let bad = scratch.write("bad.toml", "no_such_key_anywhere = 1\n");
    let bad = bad.to_string_lossy();
    let (code, _, err) = run_to_end(exe, &with(&["--check", "--settings", &bad], extra));
    assert_eq!(code, 2, "{process} with an unknown key: {err}");
    assert!(
        err.contains(process) && err.contains("no_such_key_anywhere") && err.contains(&*bad),
        "{process}: the error names neither the process, the key nor the file:\n{err}"
    );

    let missing = scratch.path.join("missing.toml");
    let missing = missing.to_string_lossy();
    let (code, _, err) = run_to_end(exe, &with(&["--check", "--settings", &missing], extra));
    assert_eq!(code, 2, "{process} with a missing settings file: {err}");
    assert!(err.contains(&*missing), "{process}: {err}");
}

/// Checks that `--check` of the process binary `exe` rejects each `(settings, key)` for its
/// value: exit code 2 and a message naming the key (not an unknown-key error). `extra` as in [`assert_child_contract`].
pub fn assert_check_rejects(exe: &str, process: &str, extra: &[&str], cases: &[(&str, &str)]) {
    let scratch = Scratch::new(&format!("rejects_{process}"));
    for (settings, key) in cases {
        let path = scratch.write("bad.toml", settings);
        let path = path.to_string_lossy();
        let args: Vec<&str> = ["--check", "--settings", &path]
            .into_iter()
            .chain(extra.iter().copied())
            .collect();
        let (code, _, err) = run_to_end(Path::new(exe), &args);
        assert_eq!(code, 2, "{process} accepted {settings:?}: {err}");
        // A misspelt key would be rejected too, for the wrong reason.
        assert!(
            !err.contains("unknown field"),
            "{process}: {settings:?} is not a settings key: {err}"
        );
        assert!(
            err.contains(key),
            "{process}: {settings:?}: no `{key}` in: {err}"
        );
    }
}

/// The files of `prefix` left in /dev/shm and the iceoryx2 root directory.
pub fn leftovers(prefix: &str) -> Vec<PathBuf> {
    admin::resource_files(prefix)
}

/// A scratch directory removed on drop.
pub struct Scratch {
    /// Its path.
    pub path: PathBuf,
}

impl Scratch {
    /// A new empty directory under the system temp dir.
    pub fn new(test: &str) -> Self {
        let path = std::env::temp_dir().join(unique_prefix(test));
        std::fs::create_dir_all(&path).expect("scratch dir");
        Self { path }
    }

    /// Writes `text` to `name` inside and returns the path.
    pub fn write(&self, name: &str, text: &str) -> PathBuf {
        let path = self.path.join(name);
        std::fs::write(&path, text).expect("write scratch file");
        path
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.path);
    }
}

/// One process binary started by a test on its own, without a supervisor: its settings are
/// written to a file, `--check` must accept them, then it runs under `prefix`. Waits have a
/// deadline and fail when the process dies early. Dropped before the process exited (a failed
/// test), it kills the process; it always removes the settings file, and the prefix's
/// resources when the test failed.
pub struct NodeRun {
    child: Option<Child>,
    name: String,
    prefix: String,
    settings: PathBuf,
}

impl NodeRun {
    /// How long [`NodeRun::wait_for`] and [`NodeRun::stop_cleanly`] wait.
    pub const DEADLINE: Duration = Duration::from_secs(30);

    /// Starts `exe` (`env!("CARGO_BIN_EXE_<name>")`), the process `name`, on `prefix` with
    /// `settings` (the TOML of its `[processes.<name>.settings]` table).
    pub fn start(exe: &str, name: &str, prefix: &str, settings: &str) -> Self {
        let path = std::env::temp_dir().join(format!("{prefix}{name}.toml"));
        std::fs::write(&path, settings).expect("write the settings");
        let mut run = NodeRun {
            child: None,
            name: name.to_string(),
            prefix: prefix.to_string(),
            settings: path,
        };
        let check = Command::new(exe)
            .arg("--check")
            .arg("--settings")
            .arg(&run.settings)
            .env("DEXPIPE_PREFIX", prefix)
            .status()
            .unwrap_or_else(|err| panic!("cannot run {exe} --check: {err}"));
        assert!(check.success(), "{name} --check: {check}");
        let child = Command::new(exe)
            .arg("--settings")
            .arg(&run.settings)
            .env("DEXPIPE_PREFIX", prefix)
            .env("RUST_LOG", "info")
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .spawn()
            .unwrap_or_else(|err| panic!("cannot start {exe}: {err}"));
        run.child = Some(child);
        run
    }

    /// The process id.
    pub fn pid(&self) -> u32 {
        self.child.as_ref().map_or(0, Child::id)
    }

    /// Polls `condition` until it returns `Some`, failing after [`NodeRun::DEADLINE`] or
    /// when the process has exited.
    pub fn wait_for<T>(&mut self, what: &str, mut condition: impl FnMut() -> Option<T>) -> T {
        let started = Instant::now();
        loop {
            if let Some(value) = condition() {
                return value;
            }
            if let Some(child) = &mut self.child {
                if let Some(status) = child.try_wait().expect("try_wait") {
                    panic!("{} exited early ({status}) waiting for {what}", self.name);
                }
            }
            assert!(
                started.elapsed() < Self::DEADLINE,
                "timed out waiting for {what}"
            );
            std::thread::sleep(Duration::from_millis(5));
        }
    }

    /// Sends SIGTERM and checks the clean stop: exit code 0 within the deadline, no node of
    /// the prefix left, and of its files only the one iceoryx2 0.10 keeps on purpose, the
    /// per-prefix persistent node counter (`<prefix>…_node.<version>.global_mgmt`, owned by
    /// no node): everything the process opened (node, services, ports, events) went with
    /// it. Then removes the counter as a run's owner does, and checks nothing is left.
    pub fn stop_cleanly(mut self) {
        let mut child = self.child.take().expect("the process runs");
        send_signal(child.id(), libc::SIGTERM);
        let started = Instant::now();
        let status = loop {
            if let Some(status) = child.try_wait().expect("try_wait") {
                break status;
            }
            if started.elapsed() > Self::DEADLINE {
                let _ = child.kill();
                panic!("{} did not exit on SIGTERM", self.name);
            }
            std::thread::sleep(Duration::from_millis(5));
        };
        assert_eq!(status.code(), Some(0), "{} exit status {status}", self.name);
        let nodes = admin::list_nodes(&self.prefix).expect("list nodes");
        assert!(nodes.is_empty(), "nodes left: {nodes:?}");
        let is_node_counter = |path: &Path| {
            path.file_name()
                .and_then(|n| n.to_str())
                .is_some_and(|n| n.contains("_node.") && n.ends_with(".global_mgmt"))
        };
        let left: Vec<_> = admin::resource_files(&self.prefix)
            .into_iter()
            .filter(|p| !is_node_counter(p))
            .collect();
        assert!(left.is_empty(), "{} left behind: {left:?}", self.name);
        admin::remove_stale_resources(&self.prefix).expect("cleanup of the run's prefix");
        let left = admin::resource_files(&self.prefix);
        assert!(left.is_empty(), "left behind: {left:?}");
    }
}

impl Drop for NodeRun {
    fn drop(&mut self) {
        if let Some(child) = &mut self.child {
            let _ = child.kill();
            let _ = child.wait();
        }
        let _ = std::fs::remove_file(&self.settings);
        if std::thread::panicking() {
            let _ = admin::remove_stale_resources(&self.prefix);
        }
    }
}

/// A `dexpipe` supervisor started by a test, with its console lines collected.
pub struct Supervisor {
    /// The process.
    pub child: Child,
    lines: Receiver<String>,
    /// Every console line seen so far.
    pub seen: Vec<String>,
}

impl Supervisor {
    /// Starts `dexpipe` with `args`.
    pub fn start(args: &[&str]) -> Self {
        Self::start_in(Path::new("."), args)
    }

    /// Starts `dexpipe` with `args` in the directory `cwd` (where relative paths of its
    /// pipeline file's `args` are found, as in a user's shell).
    pub fn start_in(cwd: &Path, args: &[&str]) -> Self {
        let mut child = Command::new(binary("dexpipe"))
            .args(args)
            .current_dir(cwd)
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("start dexpipe");
        let (tx, lines) = channel();
        for stream in [
            child
                .stderr
                .take()
                .map(|s| Box::new(s) as Box<dyn std::io::Read + Send>),
            child
                .stdout
                .take()
                .map(|s| Box::new(s) as Box<dyn std::io::Read + Send>),
        ]
        .into_iter()
        .flatten()
        {
            let tx = tx.clone();
            std::thread::spawn(move || {
                for line in BufReader::new(stream).lines().map_while(Result::ok) {
                    if tx.send(line).is_err() {
                        break;
                    }
                }
            });
        }
        Self {
            child,
            lines,
            seen: Vec::new(),
        }
    }

    /// Waits until a console line satisfies `pred` (returns it) or `timeout` passes (panics
    /// with everything seen).
    pub fn wait_for_line(&mut self, timeout: Duration, pred: impl Fn(&str) -> bool) -> String {
        let deadline = Instant::now() + timeout;
        if let Some(line) = self.seen.iter().find(|l| pred(l)) {
            return line.clone();
        }
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            match self.lines.recv_timeout(left) {
                Ok(line) => {
                    eprintln!("  | {line}");
                    self.seen.push(line.clone());
                    if pred(&line) {
                        return line;
                    }
                }
                Err(RecvTimeoutError::Timeout) | Err(RecvTimeoutError::Disconnected) => {
                    panic!(
                        "no matching supervisor line within {timeout:?}; seen:\n{}",
                        self.seen.join("\n")
                    )
                }
            }
        }
    }

    /// Collects the remaining lines and the exit code, waiting at most `timeout`.
    pub fn wait_exit(&mut self, timeout: Duration) -> i32 {
        let deadline = Instant::now() + timeout;
        loop {
            while let Ok(line) = self.lines.try_recv() {
                eprintln!("  | {line}");
                self.seen.push(line);
            }
            if let Some(status) = self.child.try_wait().expect("wait dexpipe") {
                // Drain what the reader threads still hold.
                while let Ok(line) = self.lines.recv_timeout(Duration::from_millis(200)) {
                    eprintln!("  | {line}");
                    self.seen.push(line);
                }
                return status.code().unwrap_or(-1);
            }
            if Instant::now() > deadline {
                let _ = self.child.kill();
                panic!(
                    "dexpipe did not exit within {timeout:?}; seen:\n{}",
                    self.seen.join("\n")
                );
            }
            std::thread::sleep(Duration::from_millis(10));
        }
    }

    /// Sends `signal` to the supervisor.
    pub fn signal(&self, signal: i32) {
        send_signal(self.child.id(), signal);
    }

    /// All console output so far, one string.
    pub fn output(&self) -> String {
        self.seen.join("\n")
    }
}

impl Drop for Supervisor {
    fn drop(&mut self) {
        if let Ok(None) = self.child.try_wait() {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}

/// A finished `dexpipe run`: how it ended and where it wrote.
pub struct FinishedRun {
    /// Its exit code.
    pub code: i32,
    /// Everything it printed.
    pub output: String,
    /// Its log directory (`<process>.log` each).
    pub logs: PathBuf,
    /// Its recording.
    pub rrd: PathBuf,
}

/// A `dexpipe run` started by [`start_config`], still running.
pub struct StartedRun {
    /// The supervisor, its console lines read as they come.
    pub sup: Supervisor,
    /// Its iceoryx2 prefix.
    pub prefix: String,
    /// Its log directory (`<process>.log` each).
    pub logs: PathBuf,
    /// Its recording.
    pub rrd: PathBuf,
    config: PathBuf,
}

/// Starts `dexpipe run config` as a user does, under a prefix of its own, in `scratch` (its
/// working directory), logging and recording there.
pub fn start_config(config: &Path, scratch: &Scratch, name: &str) -> StartedRun {
    let prefix = unique_prefix(name);
    let logs = scratch.path.join("logs");
    let rrd = scratch.path.join(format!("{name}.rrd"));
    let config = std::path::absolute(config).expect("the config's absolute path");
    let sup = Supervisor::start_in(
        &scratch.path,
        &[
            "run",
            config.to_str().expect("path"),
            "--prefix",
            &prefix,
            "--log-dir",
            logs.to_str().expect("path"),
            "--record",
            rrd.to_str().expect("path"),
        ],
    );
    StartedRun {
        sup,
        prefix,
        logs,
        rrd,
        config,
    }
}

impl StartedRun {
    /// Waits for the run's end (at most `timeout`) and checks it left nothing in shared
    /// memory.
    pub fn finish(mut self, timeout: Duration) -> FinishedRun {
        let code = self.sup.wait_exit(timeout);
        let output = self.sup.output();
        assert!(
            leftovers(&self.prefix).is_empty(),
            "{}: left {:?}",
            self.config.display(),
            leftovers(&self.prefix)
        );
        FinishedRun {
            code,
            output,
            logs: self.logs,
            rrd: self.rrd,
        }
    }
}

/// Runs `dexpipe run config` as a user does, to its end (at most `timeout`), under a prefix of
/// its own, in `scratch` (its working directory), logging and recording there; checks it left
/// nothing in shared memory.
pub fn run_config(config: &Path, scratch: &Scratch, name: &str, timeout: Duration) -> FinishedRun {
    start_config(config, scratch, name).finish(timeout)
}

/// Sends `signal` to `pid`.
pub fn send_signal(pid: u32, signal: i32) {
    // SAFETY: kill has no memory effects.
    unsafe {
        libc::kill(pid as i32, signal);
    }
}

/// True while a process with `pid` exists (and is not a zombie of ours).
pub fn process_alive(pid: u32) -> bool {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat"));
    match stat {
        Ok(stat) => !stat
            .rsplit(')')
            .next()
            .is_some_and(|rest| rest.trim_start().starts_with('Z')),
        Err(_) => false,
    }
}

/// Extracts the pid from a supervisor line `"<name> is ready (pid N, ...)"`.
pub fn ready_pid(line: &str) -> Option<u32> {
    let rest = line.split("(pid ").nth(1)?;
    rest.split([',', ')']).next()?.trim().parse().ok()
}

/// Polls `cond` every 10 ms until it holds or `timeout` passes.
pub fn wait_until(timeout: Duration, what: &str, mut cond: impl FnMut() -> bool) {
    let deadline = Instant::now() + timeout;
    while !cond() {
        assert!(
            Instant::now() < deadline,
            "timed out after {timeout:?} waiting for {what}"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// The `rerun` command-line tool, if installed.
pub fn rerun_cli() -> Option<PathBuf> {
    let ok = |p: &Path| {
        Command::new(p)
            .arg("--version")
            .output()
            .is_ok_and(|o| o.status.success())
    };
    std::env::var_os("PATH")
        .into_iter()
        .flat_map(|p| std::env::split_paths(&p).collect::<Vec<_>>())
        .map(|d| d.join("rerun"))
        .find(|p| ok(p))
}
