//! The run loop: start in dependency order, readiness on the first heartbeat, restarts with
//! backoff and a limit, restart of silent children, orderly shutdown, and the summary.

use std::path::PathBuf;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use dexpipe_runtime::{Subscriber, Transport};
use ipc_types::{
    CommandStatus, ControlCommand, Health, ObjectStatus, PlantState, ProcessState, TaskPhase,
};

use crate::child::{self, Ending, LaunchContext, Running};
use crate::config::{PipelineConfig, ProcessSpec, RestartPolicy};
use crate::console::Console;

/// The supervisor's own node name.
pub const SUPERVISOR_NODE: &str = "dexpipe";
const TICK: Duration = Duration::from_millis(20);
const STATUS_PERIOD: Duration = Duration::from_millis(250);

/// Overrides from the command line.
#[derive(Debug, Clone, Default)]
pub struct RunOptions {
    /// Run length, s (overrides `pipeline.duration_s`).
    pub duration_s: Option<f64>,
    /// Recording (overrides `pipeline.record`).
    pub record: Option<PathBuf>,
    /// iceoryx2 prefix (overrides `pipeline.prefix`).
    pub prefix: Option<String>,
    /// Log directory (overrides `pipeline.log_dir`).
    pub log_dir: Option<PathBuf>,
}

/// Why a run could not be carried out (before or while starting).
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// A process's settings were rejected by its own `--check`.
    #[error("{file}: {process} refused its settings: {message}")]
    Settings {
        file: String,
        process: String,
        message: String,
    },
    /// Files of the run could not be written.
    #[error("cannot prepare {path}: {source}")]
    Io {
        path: String,
        #[source]
        source: std::io::Error,
    },
    /// The transport failed.
    #[error(transparent)]
    Transport(#[from] dexpipe_runtime::TransportError),
}

/// What became of one process.
#[derive(Debug, Clone)]
pub struct ProcessReport {
    /// Its name.
    pub name: String,
    /// Every pid it ran as.
    pub pids: Vec<u32>,
    /// Restarts performed.
    pub restarts: u32,
    /// Its last ending (None while it ran until the stop request).
    pub last_ending: Option<Ending>,
    /// True when it failed for good (restart limit reached, or policy never).
    pub failed: bool,
    /// True when it is required for a successful run.
    pub required: bool,
    /// Its last heartbeat.
    pub last_health: Option<Health>,
}

/// The outcome of a run.
#[derive(Debug, Clone)]
pub struct RunReport {
    /// Why the run ended.
    pub reason: String,
    /// Run time, s.
    pub elapsed_s: f64,
    /// The processes sent SIGTERM at shutdown, in waves: each wave was sent once the
    /// processes it waited for had exited (one that had exited by itself is not listed).
    pub stop_order: Vec<Vec<String>>,
    /// Per process, in start order.
    pub processes: Vec<ProcessReport>,
    /// The recording, when one was written.
    pub record: Option<PathBuf>,
    /// Resources of the prefix left after the cleanup (should be none).
    pub leftovers: Vec<PathBuf>,
    /// What the task did, from `control/command` and `plant/state`.
    pub task: TaskReport,
    /// The run must see the object held to succeed (`pipeline.require_held`).
    pub require_held: bool,
}

/// The task as the supervisor saw it on `control/command` and `plant/state`.
#[derive(Debug, Clone, Default)]
pub struct TaskReport {
    /// Task phases reached, in order of first appearance.
    pub phases: Vec<TaskPhase>,
    /// The plant reported the object held at least once.
    pub held: bool,
    /// The plant reported the object slipping at least once.
    pub slipped: bool,
    /// The controller's command was in its safe state at least once.
    pub safe_commands: bool,
    /// Last end-to-end latency plant/state -> control/command seen, ns.
    pub last_command_latency_ns: Option<u64>,
}

impl TaskReport {
    fn observe_command(&mut self, command: &ControlCommand) {
        if let Some(phase) = TaskPhase::from_wire(command.phase) {
            if !self.phases.contains(&phase) {
                self.phases.push(phase);
            }
        }
        if command.status == CommandStatus::Safe.to_wire() {
            self.safe_commands = true;
        }
        self.last_command_latency_ns = Some(
            command
                .header
                .stamp_ns
                .saturating_sub(command.header.origin_stamp_ns),
        );
    }

    fn observe_state(&mut self, state: &PlantState) {
        match ObjectStatus::from_wire(state.object_status) {
            Some(ObjectStatus::Held) => self.held = true,
            Some(ObjectStatus::Slipping) => self.slipped = true,
            _ => {}
        }
    }
}

impl RunReport {
    /// True when no required process failed for good (and, with `require_held`, the object
    /// was held).
    pub fn succeeded(&self) -> bool {
        self.processes.iter().all(|p| !(p.required && p.failed))
            && (!self.require_held || self.task.held)
    }
}

#[derive(Debug)]
enum Phase {
    /// Waiting for its dependencies.
    Waiting,
    /// Started, no heartbeat yet.
    Starting { since: Instant },
    /// Heartbeat seen.
    Ready,
    /// Waiting to be restarted.
    Backoff { until: Instant },
    /// Exited and not restarted (finished or failed).
    Ended,
}

struct Slot {
    spec: ProcessSpec,
    settings: Option<PathBuf>,
    health: Subscriber<Health>,
    phase: Phase,
    running: Option<Running>,
    last_beat: Instant,
    report: ProcessReport,
    kill_reason: Option<&'static str>,
}

impl Slot {
    fn is_ready(&self) -> bool {
        matches!(self.phase, Phase::Ready)
    }
}

/// Writes every process's settings file and runs `<binary> --check` on it; the first
/// rejection is the error. Returns the settings files in start order.
fn check_settings(
    config: &PipelineConfig,
    ctx: &LaunchContext,
) -> Result<Vec<Option<PathBuf>>, RunError> {
    let mut settings_files = Vec::with_capacity(config.processes.len());
    for spec in &config.processes {
        let settings = child::write_settings(spec, &config.model, &ctx.log_dir)
            .map(Some)
            .map_err(|source| RunError::Io {
                path: ctx.log_dir.display().to_string(),
                source,
            })?;
        child::check(spec, ctx, settings.as_deref()).map_err(|message| RunError::Settings {
            file: config.source_name.clone(),
            process: spec.name.clone(),
            message,
        })?;
        settings_files.push(settings);
    }
    Ok(settings_files)
}

/// Checks a pipeline without starting it: the configuration was checked when it was loaded;
/// this runs every process's own `--check` on its settings.
pub fn check(config: &PipelineConfig, options: &RunOptions) -> Result<(), RunError> {
    let scratch = std::env::temp_dir().join(format!("dexpipe-check-{}", std::process::id()));
    std::fs::create_dir_all(&scratch).map_err(|source| RunError::Io {
        path: scratch.display().to_string(),
        source,
    })?;
    let ctx = LaunchContext {
        prefix: options
            .prefix
            .clone()
            .unwrap_or_else(|| config.pipeline.prefix.clone()),
        log_dir: scratch.clone(),
        record: options
            .record
            .clone()
            .or_else(|| config.pipeline.record.clone()),
    };
    let result = check_settings(config, &ctx).map(|_| ());
    let _ = std::fs::remove_dir_all(&scratch);
    result
}

/// Runs a checked pipeline until its duration passes, a signal arrives, every source
/// finishes, or a required process fails for good.
pub fn run(config: &PipelineConfig, options: &RunOptions) -> Result<RunReport, RunError> {
    let console = Arc::new(Mutex::new(Console::new()));
    let say = |text: String| {
        if let Ok(mut c) = console.lock() {
            c.say(&text);
        }
    };
    if let Ok(mut c) = console.lock() {
        c.fit_names(config.processes.iter().map(|p| p.name.as_str()));
    }
    let pipeline = &config.pipeline;
    let prefix = options
        .prefix
        .clone()
        .unwrap_or_else(|| pipeline.prefix.clone());
    let log_dir = options
        .log_dir
        .clone()
        .unwrap_or_else(|| pipeline.log_dir.clone());
    let record = options.record.clone().or_else(|| pipeline.record.clone());
    let duration = options
        .duration_s
        .or(pipeline.duration_s)
        .map(Duration::from_secs_f64);
    std::fs::create_dir_all(&log_dir).map_err(|source| RunError::Io {
        path: log_dir.display().to_string(),
        source,
    })?;
    let ctx = LaunchContext {
        prefix: prefix.clone(),
        log_dir: log_dir.clone(),
        record: record.clone(),
    };

    // Check every process's settings before anything starts.
    let settings_files = check_settings(config, &ctx)?;

    let cleaned = dexpipe_runtime::admin::remove_stale_resources(&prefix)?;
    if cleaned.dead_nodes > 0 || !cleaned.files.is_empty() {
        say(format!(
            "removed stale resources of prefix {prefix:?}: {} dead nodes, {} files",
            cleaned.dead_nodes,
            cleaned.files.len()
        ));
    }
    for spec in &config.processes {
        let _ = std::fs::remove_file(log_dir.join(format!("{}.log", spec.name)));
    }

    let transport = Transport::open(SUPERVISOR_NODE, &prefix)?;
    let commands = transport.subscriber::<ControlCommand>()?;
    let states = transport.subscriber::<PlantState>()?;
    let mut task = TaskReport::default();
    let mut slots = Vec::with_capacity(config.processes.len());
    for (spec, settings) in config.processes.iter().zip(settings_files) {
        slots.push(Slot {
            health: transport.health_subscriber(&spec.name)?,
            settings,
            phase: Phase::Waiting,
            running: None,
            last_beat: Instant::now(),
            report: ProcessReport {
                name: spec.name.clone(),
                pids: Vec::new(),
                restarts: 0,
                last_ending: None,
                failed: false,
                required: spec.section.required,
                last_health: None,
            },
            kill_reason: None,
            spec: spec.clone(),
        });
    }
    say(format!(
        "running {} ({} processes, prefix {prefix:?}, logs in {}{})",
        pipeline.name,
        slots.len(),
        log_dir.display(),
        duration.map_or(String::new(), |d| format!(", {:.1} s", d.as_secs_f64()))
    ));

    let started = Instant::now();
    let startup_timeout = Duration::from_secs_f64(pipeline.startup_timeout_s);
    let silence_timeout = Duration::from_secs_f64(pipeline.heartbeat_timeout_s);
    let mut last_status = Instant::now();
    let mut last_out: Vec<(u64, Instant)> = vec![(0, Instant::now()); slots.len()];
    let reason;
    loop {
        if !transport.sleep(TICK) {
            reason = "stop requested (signal)".to_string();
            break;
        }
        let now = Instant::now();
        if let Some(d) = duration {
            if now.duration_since(started) >= d {
                reason = format!("duration of {:.1} s reached", d.as_secs_f64());
                break;
            }
        }
        // Heartbeats.
        for slot in &mut slots {
            while let Some(beat) = slot.health.receive() {
                let pid_matches = slot.running.as_ref().is_some_and(|r| r.pid == beat.pid);
                if !pid_matches {
                    continue;
                }
                slot.last_beat = now;
                slot.report.last_health = Some(*beat);
                if let Phase::Starting { since } = slot.phase {
                    say(format!(
                        "{} is ready (pid {}, {:.0} ms)",
                        slot.spec.name,
                        beat.pid,
                        now.duration_since(since).as_secs_f64() * 1e3
                    ));
                    slot.phase = Phase::Ready;
                }
            }
        }
        // The task: every command and state waiting (the buffers hold 256 periods).
        while let Some(command) = commands.receive() {
            task.observe_command(&command);
        }
        while let Some(state) = states.receive() {
            task.observe_state(&state);
        }
        // Exits, silence, startup timeouts, backoff expiry.
        let mut fatal: Option<String> = None;
        for slot in &mut slots {
            if let Some(running) = &mut slot.running {
                if let Some(ending) = running.try_ending() {
                    let pid = running.pid;
                    slot.running = None;
                    slot.report.last_ending = Some(ending);
                    let cause = slot.kill_reason.take();
                    let failure = cause.is_some() || !ending.is_success();
                    let policy = slot.spec.section.restart;
                    let restart = match policy {
                        RestartPolicy::Never => false,
                        RestartPolicy::OnFailure => failure,
                        RestartPolicy::Always => true,
                    };
                    let what = cause.map_or(ending.to_string(), |c| format!("{c}, {ending}"));
                    if restart && slot.report.restarts < slot.spec.section.restart_limit {
                        let backoff = slot.spec.section.restart_backoff_s
                            * 2f64.powi(slot.report.restarts as i32);
                        say(format!(
                            "{} (pid {pid}) ended: {what}; restarting in {backoff:.2} s ({} of {})",
                            slot.spec.name,
                            slot.report.restarts + 1,
                            slot.spec.section.restart_limit
                        ));
                        slot.phase = Phase::Backoff {
                            until: now + Duration::from_secs_f64(backoff),
                        };
                    } else {
                        slot.phase = Phase::Ended;
                        if failure || policy == RestartPolicy::Always {
                            slot.report.failed = failure;
                        }
                        if failure {
                            let limit = if restart {
                                " (restart limit reached)"
                            } else {
                                ""
                            };
                            say(format!(
                                "{} (pid {pid}) failed: {what}{limit}",
                                slot.spec.name
                            ));
                            if slot.spec.section.required {
                                fatal = Some(format!("required process {} failed", slot.spec.name));
                            }
                        } else {
                            say(format!("{} (pid {pid}) finished: {what}", slot.spec.name));
                        }
                    }
                    continue;
                }
                match slot.phase {
                    Phase::Ready if now.duration_since(slot.last_beat) > silence_timeout => {
                        say(format!(
                            "{} (pid {}) silent for {:.1} s: killing it",
                            slot.spec.name,
                            running.pid,
                            now.duration_since(slot.last_beat).as_secs_f64()
                        ));
                        slot.kill_reason = Some("went silent");
                        running.signal(libc::SIGKILL);
                    }
                    Phase::Starting { since } if now.duration_since(since) > startup_timeout => {
                        say(format!(
                            "{} (pid {}) sent no heartbeat within {:.1} s: killing it",
                            slot.spec.name,
                            running.pid,
                            startup_timeout.as_secs_f64()
                        ));
                        slot.kill_reason = Some("no heartbeat at startup");
                        running.signal(libc::SIGKILL);
                    }
                    _ => {}
                }
            }
        }
        if let Some(fatal) = fatal {
            reason = fatal;
            break;
        }
        // Starts: a waiting process whose dependencies are ready, or a backoff that expired.
        let ready: Vec<String> = slots
            .iter()
            .filter(|s| s.is_ready() || matches!(s.phase, Phase::Ended) && !s.report.failed)
            .map(|s| s.spec.name.clone())
            .collect();
        let mut spawn_failure = None;
        for slot in &mut slots {
            let due = match slot.phase {
                Phase::Waiting => slot
                    .spec
                    .section
                    .depends_on
                    .iter()
                    .all(|d| ready.contains(d)),
                Phase::Backoff { until } => now >= until,
                _ => false,
            };
            if !due {
                continue;
            }
            let restart = matches!(slot.phase, Phase::Backoff { .. });
            let console_ref = &console;
            match child::spawn(&slot.spec, &ctx, slot.settings.as_deref(), console_ref) {
                Ok(running) => {
                    if restart {
                        slot.report.restarts += 1;
                    }
                    slot.report.pids.push(running.pid);
                    slot.running = Some(running);
                    slot.phase = Phase::Starting { since: now };
                    slot.last_beat = now;
                }
                Err(err) => {
                    slot.phase = Phase::Ended;
                    slot.report.failed = true;
                    spawn_failure = Some(format!("cannot start {}: {err}", slot.spec.name));
                }
            }
        }
        if let Some(failure) = spawn_failure {
            reason = failure;
            break;
        }
        // The task ends when every source has finished.
        let sources: Vec<&Slot> = slots.iter().filter(|s| s.spec.section.source).collect();
        if !sources.is_empty()
            && sources
                .iter()
                .all(|s| matches!(s.phase, Phase::Ended) && !s.report.failed)
        {
            reason = "every source finished".to_string();
            break;
        }
        if now.duration_since(last_status) >= STATUS_PERIOD {
            let text = status_line(&slots, started, &mut last_out);
            if let Ok(mut c) = console.lock() {
                c.status(text);
            }
            last_status = now;
        }
    }

    say(format!("stopping: {reason}"));
    let stop_order = shutdown(
        &mut slots,
        Duration::from_secs_f64(pipeline.grace_period_s),
        &say,
    );
    // Final heartbeats carry the last counters.
    for slot in &mut slots {
        while let Some(beat) = slot.health.receive() {
            if slot.report.pids.last() == Some(&beat.pid) {
                slot.report.last_health = Some(*beat);
            }
        }
    }
    let elapsed_s = started.elapsed().as_secs_f64();
    let processes = slots.into_iter().map(|s| s.report).collect();
    drop(commands);
    drop(states);
    drop(transport);
    if let Err(err) = dexpipe_runtime::admin::remove_stale_resources(&prefix) {
        say(format!("cleanup of prefix {prefix:?} failed: {err}"));
    }
    let leftovers = dexpipe_runtime::admin::resource_files(&prefix);
    if let Ok(mut c) = console.lock() {
        c.finish();
    }
    Ok(RunReport {
        reason,
        elapsed_s,
        stop_order,
        processes,
        record: record.filter(|r| r.exists()),
        leftovers,
        task,
        require_held: pipeline.require_held,
    })
}

/// Which processes may be sent SIGTERM now that those marked in `ended` have exited: the
/// sources first; every other process once the sources and everything in its `stop_after`
/// have exited; the recorder once every other process has, so that it records everything.
fn stoppable(specs: &[&ProcessSpec], ended: &[bool]) -> Vec<bool> {
    let all_ended = |wanted: &dyn Fn(&ProcessSpec) -> bool| {
        specs
            .iter()
            .zip(ended)
            .all(|(spec, &ended)| ended || !wanted(spec))
    };
    let sources_ended = all_ended(&|s| s.section.source);
    let others_ended = all_ended(&|s| !s.section.recorder);
    specs
        .iter()
        .map(|spec| {
            let upstream_ended = spec.section.stop_after.iter().all(|name| {
                specs
                    .iter()
                    .zip(ended)
                    .all(|(other, &ended)| ended || other.name != *name)
            });
            if spec.section.recorder {
                others_ended
            } else {
                upstream_ended && (spec.section.source || sources_ended)
            }
        })
        .collect()
}

/// Stops the children in data-flow order ([`stoppable`]): each gets SIGTERM once what it
/// waits for has exited, and SIGKILL when it has not exited a grace period after its
/// SIGTERM. Returns the names sent SIGTERM, wave by wave.
fn shutdown(slots: &mut [Slot], grace: Duration, say: &impl Fn(String)) -> Vec<Vec<String>> {
    let mut terminated_at: Vec<Option<Instant>> = vec![None; slots.len()];
    let mut order = Vec::with_capacity(slots.len());
    loop {
        for slot in slots.iter_mut() {
            if let Some(running) = &mut slot.running {
                if let Some(ending) = running.try_ending() {
                    slot.report.last_ending = Some(ending);
                    if !matches!(ending, Ending::Code(0) | Ending::Signal(libc::SIGTERM)) {
                        say(format!("{} stopped with {ending}", slot.spec.name));
                    }
                    slot.running = None;
                }
            }
            if slot.running.is_none() {
                slot.phase = Phase::Ended;
            }
        }
        let ended: Vec<bool> = slots.iter().map(|s| s.running.is_none()).collect();
        if ended.iter().all(|&e| e) {
            break;
        }
        let specs: Vec<&ProcessSpec> = slots.iter().map(|s| &s.spec).collect();
        let may_stop = stoppable(&specs, &ended);
        let now = Instant::now();
        let mut wave = Vec::new();
        for ((slot, at), may_stop) in slots.iter_mut().zip(&mut terminated_at).zip(may_stop) {
            let Some(running) = &mut slot.running else {
                continue;
            };
            match *at {
                None if may_stop => {
                    running.signal(libc::SIGTERM);
                    *at = Some(now);
                    wave.push(slot.spec.name.clone());
                }
                Some(sent) if now.duration_since(sent) >= grace => {
                    say(format!(
                        "{} (pid {}) did not stop within the grace period of {:.1} s: SIGKILL",
                        slot.spec.name,
                        running.pid,
                        grace.as_secs_f64()
                    ));
                    running.signal(libc::SIGKILL);
                    let reap_deadline = Instant::now() + Duration::from_secs(2);
                    let mut ending = running.try_ending();
                    while ending.is_none() && Instant::now() < reap_deadline {
                        std::thread::sleep(Duration::from_millis(5));
                        ending = running.try_ending();
                    }
                    slot.report.last_ending = ending;
                    slot.running = None;
                }
                _ => {}
            }
        }
        if !wave.is_empty() {
            order.push(wave);
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    order
}

fn status_line(slots: &[Slot], started: Instant, last_out: &mut [(u64, Instant)]) -> String {
    let mut parts = vec![format!("{:6.1}s", started.elapsed().as_secs_f64())];
    for (slot, (last, at)) in slots.iter().zip(last_out.iter_mut()) {
        let state = match slot.phase {
            Phase::Waiting => "wait".to_string(),
            Phase::Starting { .. } => "start".to_string(),
            Phase::Backoff { .. } => "backoff".to_string(),
            Phase::Ended => if slot.report.failed { "FAILED" } else { "done" }.to_string(),
            Phase::Ready => {
                let health = slot.report.last_health.as_ref();
                let state = health
                    .and_then(|h| ProcessState::from_wire(h.state))
                    .map_or("up", |s| match s {
                        ProcessState::Running => "up",
                        ProcessState::Degraded => "DEGRADED",
                        ProcessState::Fault => "FAULT",
                        ProcessState::Starting => "init",
                        ProcessState::Stopping => "stop",
                    });
                let out = health.map_or(0, |h| h.msgs_out);
                let dt = at.elapsed().as_secs_f64().max(1e-3);
                let rate = out.saturating_sub(*last) as f64 / dt;
                *last = out;
                *at = Instant::now();
                format!("{state} {rate:.0}/s")
            }
        };
        let restarts = if slot.report.restarts > 0 {
            format!(" r{}", slot.report.restarts)
        } else {
            String::new()
        };
        parts.push(format!("{} {state}{restarts}", slot.spec.name));
    }
    parts.join(" | ")
}

/// The summary printed at the end of a run.
pub fn summary(report: &RunReport) -> String {
    use std::fmt::Write as _;
    let mut out = String::new();
    let _ = writeln!(out, "dexpipe run summary");
    let _ = writeln!(
        out,
        "  ended:    {} after {:.1} s",
        report.reason, report.elapsed_s
    );
    if !report.stop_order.is_empty() {
        let waves: Vec<String> = report.stop_order.iter().map(|w| w.join(", ")).collect();
        let _ = writeln!(out, "  stopped:  {}", waves.join(" -> "));
    }
    let _ = writeln!(
        out,
        "  {:<20} {:>8} {:>9} {:>10} {:>10} {:>8} {:>7} {:>12}  last ending",
        "process", "pid", "restarts", "in", "out", "invalid", "missed", "latency_us"
    );
    for p in &report.processes {
        let h = p.last_health.as_ref();
        let _ = writeln!(
            out,
            "  {:<20} {:>8} {:>9} {:>10} {:>10} {:>8} {:>7} {:>12}  {}{}",
            p.name,
            p.pids.last().map_or("-".into(), |pid| pid.to_string()),
            p.restarts,
            h.map_or(0, |h| h.msgs_in),
            h.map_or(0, |h| h.msgs_out),
            h.map_or(0, |h| h.invalid_in),
            h.map_or(0, |h| h.missed_in),
            h.map_or("-".into(), |h| format!(
                "{:.1}",
                h.last_latency_ns as f64 / 1e3
            )),
            p.last_ending.map_or("stopped".into(), |e| e.to_string()),
            if p.failed { " (FAILED)" } else { "" },
        );
    }
    let task = &report.task;
    if !task.phases.is_empty() {
        let phases: Vec<&str> = task.phases.iter().map(|p| p.name()).collect();
        let _ = writeln!(out, "  task:     phases {}", phases.join(" -> "));
        let _ = writeln!(
            out,
            "            object {}{}{}",
            if task.held { "held" } else { "never held" },
            if task.slipped {
                ", slipped at times"
            } else {
                ""
            },
            if task.safe_commands {
                "; the controller went to its safe state"
            } else {
                ""
            },
        );
        if let Some(ns) = task.last_command_latency_ns {
            let _ = writeln!(
                out,
                "            plant/state -> control/command {:.1} us (last)",
                ns as f64 / 1e3
            );
        }
    } else if report.require_held {
        let _ = writeln!(out, "  task:     no control/command seen");
    }
    if report.require_held && !task.held {
        let _ = writeln!(out, "  the object was never held (pipeline.require_held)");
    }
    if let Some(record) = &report.record {
        let size = std::fs::metadata(record).map(|m| m.len()).unwrap_or(0);
        let _ = writeln!(
            out,
            "  recording: {} ({:.1} MiB)",
            record.display(),
            size as f64 / 1048576.0
        );
    }
    if !report.leftovers.is_empty() {
        let _ = writeln!(out, "  WARNING: resources left: {:?}", report.leftovers);
    }
    let _ = writeln!(
        out,
        "  result:   {}",
        if report.succeeded() {
            "success"
        } else {
            "FAILURE"
        }
    );
    out
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use std::path::Path;

    use super::*;

    /// The vision pipeline's shape: camera -> extractor -> tracker, a plant source beside,
    /// and the tap recording everything.
    const PIPELINE: &str = r#"
[pipeline]
prefix = "t_"
[processes.tap]
binary = "true"
recorder = true
[processes.camera]
binary = "true"
source = true
[processes.plant]
binary = "true"
source = true
[processes.extractor]
binary = "true"
stop_after = ["camera"]
[processes.tracker]
binary = "true"
stop_after = ["extractor"]
[processes.logger]
binary = "true"
"#;

    /// Runs the shutdown rule to the end, everything signalled exiting at once: the waves.
    fn waves(text: &str) -> Vec<Vec<String>> {
        let config = PipelineConfig::parse(text, "t.toml", Some(Path::new("/bin"))).unwrap();
        let specs: Vec<&ProcessSpec> = config.processes.iter().collect();
        let mut ended = vec![false; specs.len()];
        let mut waves = Vec::new();
        while ended.iter().any(|e| !e) {
            let may = stoppable(&specs, &ended);
            let wave: Vec<usize> = (0..specs.len()).filter(|&i| may[i] && !ended[i]).collect();
            assert!(!wave.is_empty(), "shutdown stuck with {ended:?}");
            let mut names: Vec<String> = wave.iter().map(|&i| specs[i].name.clone()).collect();
            names.sort();
            for i in wave {
                ended[i] = true;
            }
            waves.push(names);
        }
        waves
    }

    #[test]
    fn shutdown_follows_sources_then_stop_after_then_the_recorder() {
        assert_eq!(
            waves(PIPELINE),
            [
                vec!["camera", "plant"],
                vec!["extractor", "logger"],
                vec!["tracker"],
                vec!["tap"],
            ]
        );
    }

    #[test]
    fn a_process_that_ended_early_does_not_hold_up_the_ones_after_it() {
        let config = PipelineConfig::parse(PIPELINE, "t.toml", Some(Path::new("/bin"))).unwrap();
        let specs: Vec<&ProcessSpec> = config.processes.iter().collect();
        let index = |name: &str| specs.iter().position(|s| s.name == name).unwrap();
        // The extractor crashed before the stop: once the sources are gone, the tracker goes.
        let mut ended = vec![false; specs.len()];
        ended[index("extractor")] = true;
        assert!(!stoppable(&specs, &ended)[index("tracker")]);
        ended[index("camera")] = true;
        ended[index("plant")] = true;
        let may = stoppable(&specs, &ended);
        assert!(may[index("tracker")] && may[index("logger")]);
        assert!(
            !may[index("tap")],
            "the recorder waits for the tracker and the logger"
        );
    }
}
