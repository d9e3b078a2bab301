//! One supervised child process: spawning (own process group, parent-death signal, the run's
//! prefix in the environment), its log file and prefixed console output, and signals.

use std::fs::File;
use std::io::{BufRead, BufReader, Write};
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::{Arc, Mutex};

use dexpipe_world::Model;

use crate::config::ProcessSpec;
use crate::console::Console;

/// How a child process ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Ending {
    /// It exited with this code.
    Code(i32),
    /// A signal ended it.
    Signal(i32),
}

impl Ending {
    fn from_status(status: ExitStatus) -> Self {
        use std::os::unix::process::ExitStatusExt;
        match (status.code(), status.signal()) {
            (Some(code), _) => Ending::Code(code),
            (None, Some(signal)) => Ending::Signal(signal),
            (None, None) => Ending::Code(-1),
        }
    }

    /// True for exit code 0.
    pub fn is_success(self) -> bool {
        self == Ending::Code(0)
    }
}

impl core::fmt::Display for Ending {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Ending::Code(code) => write!(f, "exit code {code}"),
            Ending::Signal(signal) => write!(f, "signal {signal} ({})", signal_name(*signal)),
        }
    }
}

fn signal_name(signal: i32) -> &'static str {
    match signal {
        libc::SIGINT => "SIGINT",
        libc::SIGTERM => "SIGTERM",
        libc::SIGKILL => "SIGKILL",
        libc::SIGSEGV => "SIGSEGV",
        libc::SIGABRT => "SIGABRT",
        libc::SIGBUS => "SIGBUS",
        _ => "other",
    }
}

/// A running child.
#[derive(Debug)]
pub struct Running {
    child: Child,
    /// Its process id.
    pub pid: u32,
}

/// What a child is started with besides its configuration.
#[derive(Debug, Clone)]
pub struct LaunchContext {
    /// The run's iceoryx2 prefix.
    pub prefix: String,
    /// The run directory (log files, settings files).
    pub log_dir: PathBuf,
    /// The recording, passed to the recorder process.
    pub record: Option<PathBuf>,
    /// A live viewer's URL, passed to the recorder process beside the recording (`--connect`).
    pub view: Option<String>,
}

/// Writes the child's settings file `<log_dir>/<name>.settings.toml`: the process's own
/// settings table with the run's `[world]` and `[hand]` beside it (see
/// `dexpipe_runtime::child::load_settings`).
pub fn write_settings(
    spec: &ProcessSpec,
    model: &Model,
    log_dir: &Path,
) -> std::io::Result<PathBuf> {
    let mut table = spec.section.settings.clone().unwrap_or_default();
    let model = toml::Table::try_from(model).map_err(std::io::Error::other)?;
    table.extend(model);
    let path = log_dir.join(format!("{}.settings.toml", spec.name));
    let text = toml::to_string(&table).map_err(std::io::Error::other)?;
    std::fs::write(&path, text)?;
    Ok(path)
}

/// Whether a child is started for the first time in the run or restarted.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Start {
    /// Its first start (and its `--check`).
    First,
    /// A restart: a recorder continues the run's recording (`--append`) instead of starting it
    /// over.
    Restart,
}

/// The command line of a child (without spawning it).
pub fn command(
    spec: &ProcessSpec,
    ctx: &LaunchContext,
    settings: Option<&Path>,
    start: Start,
) -> Command {
    let mut cmd = Command::new(&spec.executable);
    cmd.args(&spec.section.args);
    if let Some(settings) = settings {
        cmd.arg("--settings").arg(settings);
    }
    if spec.section.recorder {
        if let Some(record) = &ctx.record {
            cmd.arg("--record").arg(record);
            if start == Start::Restart {
                cmd.arg("--append");
            }
        }
        if let Some(url) = &ctx.view {
            cmd.arg("--connect").arg(url);
        }
    }
    cmd.envs(&spec.section.env)
        .env(dexpipe_runtime::PREFIX_ENV, &ctx.prefix)
        .env(dexpipe_runtime::PROCESS_ENV, &spec.name);
    if std::env::var_os("RUST_LOG").is_none() {
        cmd.env("RUST_LOG", "info");
    }
    cmd
}

/// Checks a child's settings without starting it: runs `<binary> --check [--settings FILE]`.
pub fn check(
    spec: &ProcessSpec,
    ctx: &LaunchContext,
    settings: Option<&Path>,
) -> Result<(), String> {
    let mut cmd = command(spec, ctx, settings, Start::First);
    cmd.arg("--check").stdin(Stdio::null());
    let output = cmd
        .output()
        .map_err(|err| format!("cannot run {}: {err}", spec.executable.display()))?;
    if output.status.success() {
        Ok(())
    } else {
        let stderr = String::from_utf8_lossy(&output.stderr);
        Err(stderr.trim().to_string())
    }
}

/// Starts a child: its own process group (the supervisor decides the shutdown order, a
/// terminal's Ctrl-C does not reach it directly), SIGTERM when the supervisor dies, stdout and
/// stderr into its log file and, prefixed with its name, onto the console.
pub fn spawn(
    spec: &ProcessSpec,
    ctx: &LaunchContext,
    settings: Option<&Path>,
    start: Start,
    console: &Arc<Mutex<Console>>,
) -> std::io::Result<Running> {
    let mut cmd = command(spec, ctx, settings, start);
    cmd.stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    // SAFETY: the closure runs in the forked child before exec and calls only
    // async-signal-safe functions (setpgid, prctl, getppid, sched_setscheduler, _exit).
    let parent = unsafe { libc::getpid() };
    let realtime_priority = spec.section.realtime_priority;
    unsafe {
        cmd.pre_exec(move || {
            libc::setpgid(0, 0);
            libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM);
            if libc::getppid() != parent {
                // The supervisor died between fork and prctl.
                libc::_exit(1);
            }
            // Before exec, so that every thread the child starts inherits it. A refusal is
            // found and reported by the supervisor below (nothing can be logged here).
            if let Some(priority) = realtime_priority {
                let param = libc::sched_param {
                    sched_priority: i32::from(priority),
                };
                libc::sched_setscheduler(0, libc::SCHED_FIFO, &param);
            }
            Ok(())
        });
    }
    let mut child = cmd.spawn()?;
    let pid = child.id();
    if let Some(priority) = realtime_priority {
        // SAFETY: reads the scheduling policy of our own child; no memory is shared.
        let policy = unsafe { libc::sched_getscheduler(pid as libc::pid_t) };
        if policy != libc::SCHED_FIFO {
            log::warn!(
                "{}: realtime_priority {priority} not applied (SCHED_FIFO needs CAP_SYS_NICE or \
                 an RLIMIT_RTPRIO of at least {priority}); it runs under the normal scheduler",
                spec.name
            );
        }
    }
    let log_path = ctx.log_dir.join(format!("{}.log", spec.name));
    let log = Arc::new(Mutex::new(
        std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(&log_path)?,
    ));
    if let Ok(mut log) = log.lock() {
        let _ = writeln!(log, "--- {} started, pid {pid} ---", spec.name);
    }
    if let Some(stdout) = child.stdout.take() {
        pump(stdout, spec.name.clone(), log.clone(), console.clone());
    }
    if let Some(stderr) = child.stderr.take() {
        pump(stderr, spec.name.clone(), log, console.clone());
    }
    Ok(Running { child, pid })
}

fn pump(
    stream: impl std::io::Read + Send + 'static,
    name: String,
    log: Arc<Mutex<File>>,
    console: Arc<Mutex<Console>>,
) {
    let thread_name = format!("log-{name}");
    let spawned = std::thread::Builder::new()
        .name(thread_name.clone())
        .spawn(move || {
            let reader = BufReader::new(stream);
            for line in reader.split(b'\n') {
                let Ok(line) = line else { break };
                let text = String::from_utf8_lossy(&line);
                if let Ok(mut log) = log.lock() {
                    let _ = writeln!(log, "{text}");
                }
                if let Ok(mut console) = console.lock() {
                    console.child_line(&name, &text);
                }
            }
        });
    if let Err(err) = spawned {
        log::warn!("cannot start {thread_name}: {err}");
    }
}

impl Running {
    /// The ending, if the child has exited (non-blocking).
    pub fn try_ending(&mut self) -> Option<Ending> {
        match self.child.try_wait() {
            Ok(Some(status)) => Some(Ending::from_status(status)),
            Ok(None) => None,
            Err(err) => {
                log::warn!("cannot query child {}: {err}", self.pid);
                None
            }
        }
    }

    /// Sends `signal` to the child.
    pub fn signal(&self, signal: i32) {
        // SAFETY: kill has no memory effects; the pid is our own child's, which stays ours
        // (a zombie) until we reap it.
        unsafe {
            libc::kill(self.pid as i32, signal);
        }
    }
}
