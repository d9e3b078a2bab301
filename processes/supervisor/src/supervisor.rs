//! The driver of a run: checks every process's settings, performs what the supervision state
//! machine ([`crate::machine`]) asks for (spawning children, reading their heartbeats through
//! ipc-types, signals, waiting on deadlines), watches the task, and writes the summary.

use std::collections::VecDeque;
use std::path::PathBuf;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use dexpipe_runtime::{Subscriber, Transport};
use ipc_types::{ControlCommand, Health, PlantState, ProcessState};

use crate::child::{self, Ending, LaunchContext, Running};
use crate::config::PipelineConfig;
use crate::console::Console;
use crate::machine::{Action, Event, Machine, Observation, Outcome, Signal, Status, Time, Timing};
use crate::task::TaskReport;

/// The supervisor's own node name.
pub const SUPERVISOR_NODE: &str = "dexpipe";
/// How often the children are looked at while the run goes on.
const TICK: Duration = Duration::from_millis(20);
/// How often the children are looked at during the stop.
const STOP_TICK: Duration = Duration::from_millis(5);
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
    /// A live viewer the recorder streams to besides its recording (`--view`): its gRPC URL.
    pub view: Option<String>,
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

impl RunReport {
    /// True when no required process failed for good (and, with `require_held`, the object
    /// was held at the end and never dropped: [`TaskReport::held_verdict`]).
    pub fn succeeded(&self) -> bool {
        self.processes.iter().all(|p| !(p.required && p.failed))
            && (!self.require_held || self.task.held_verdict().is_ok())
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
        view: options.view.clone(),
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
    let duration_s = options.duration_s.or(pipeline.duration_s);
    std::fs::create_dir_all(&log_dir).map_err(|source| RunError::Io {
        path: log_dir.display().to_string(),
        source,
    })?;
    let ctx = LaunchContext {
        prefix: prefix.clone(),
        log_dir: log_dir.clone(),
        record: record.clone(),
        view: options.view.clone(),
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
    let mut slots = Vec::with_capacity(config.processes.len());
    for (spec, settings) in config.processes.iter().zip(settings_files) {
        slots.push(Slot {
            health: transport.health_subscriber(&spec.name)?,
            settings,
            running: None,
            pids: Vec::new(),
            last_health: None,
        });
    }
    say(format!(
        "running {} ({} processes, prefix {prefix:?}, logs in {}{})",
        pipeline.name,
        slots.len(),
        log_dir.display(),
        duration_s.map_or(String::new(), |d| format!(", {d:.1} s"))
    ));

    let mut machine = Machine::new(&config.processes, Timing::new(pipeline, options.duration_s));
    let mut driver = Driver {
        config,
        ctx: &ctx,
        console: &console,
        commands: transport.subscriber::<ControlCommand>()?,
        states: transport.subscriber::<PlantState>()?,
        task: TaskReport::default(),
        slots,
        started: Instant::now(),
        last_status: Instant::now(),
        last_out: vec![(0, Instant::now()); config.processes.len()],
        transport,
    };
    let outcome = driver.drive(&mut machine);
    // Final heartbeats carry the last counters.
    driver.read_heartbeats();
    let elapsed_s = driver.started.elapsed().as_secs_f64();
    let Driver {
        slots,
        task,
        commands,
        states,
        transport,
        ..
    } = driver;
    let processes = config
        .processes
        .iter()
        .zip(slots)
        .zip(&outcome.processes)
        .map(|((spec, slot), outcome)| ProcessReport {
            name: spec.name.clone(),
            pids: slot.pids,
            restarts: outcome.restarts,
            last_ending: outcome.last_ending,
            failed: outcome.failed,
            required: spec.section.required,
            last_health: slot.last_health,
        })
        .collect();
    // Every port (the health subscribers went with the slots), then the node, before the
    // cleanup.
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
        reason: outcome.reason.to_string(),
        elapsed_s,
        stop_order: outcome.stop_order,
        processes,
        record: record.filter(|r| r.exists()),
        leftovers,
        task,
        require_held: pipeline.require_held,
    })
}

/// One process as the driver sees it: its heartbeat subscriber, its child while one runs.
struct Slot {
    settings: Option<PathBuf>,
    health: Subscriber<Health>,
    running: Option<Running>,
    pids: Vec<u32>,
    last_health: Option<Health>,
}

/// Performs the state machine's actions: spawns, signals, checks (heartbeats through
/// ipc-types, exits through `try_wait`), waits on deadlines, and the console.
struct Driver<'a> {
    config: &'a PipelineConfig,
    ctx: &'a LaunchContext,
    console: &'a Arc<Mutex<Console>>,
    // The ports before the node: fields drop in this order.
    commands: Subscriber<ControlCommand>,
    states: Subscriber<PlantState>,
    task: TaskReport,
    slots: Vec<Slot>,
    started: Instant,
    last_status: Instant,
    last_out: Vec<(u64, Instant)>,
    transport: Transport,
}

impl Driver<'_> {
    /// Feeds the machine its events until it finishes.
    fn drive(&mut self, machine: &mut Machine) -> Outcome {
        let mut answers = VecDeque::from([Event::Start]);
        loop {
            // A step always ends in WaitUntil, Check or Finish, so there is an answer; were
            // there none, a tick is the harmless one.
            let event = answers.pop_front().unwrap_or(Event::Tick);
            let now = self.started.elapsed();
            log::trace!("{:.3} s: {event:?}", now.as_secs_f64());
            for action in machine.step(now, event) {
                log::trace!("  {action:?}");
                match action {
                    Action::Spawn(process) => answers.push_back(self.spawn(process)),
                    Action::Signal(process, signal) => self.signal(process, signal),
                    Action::Check => {
                        answers.push_back(Event::Checked(self.check(!machine.stopping())));
                    }
                    Action::WaitUntil(deadline) => {
                        if answers.is_empty() {
                            answers.push_back(self.wait(deadline, machine.stopping()));
                        }
                    }
                    Action::Say(notice) => self.say(&notice.to_string()),
                    Action::Finish(outcome) => return outcome,
                }
            }
            if !machine.stopping() {
                self.show_status(machine);
            }
        }
    }

    fn say(&self, text: &str) {
        if let Ok(mut c) = self.console.lock() {
            c.say(text);
        }
    }

    fn spawn(&mut self, process: usize) -> Event {
        let (Some(spec), Some(slot)) = (
            self.config.processes.get(process),
            self.slots.get_mut(process),
        ) else {
            return Event::SpawnFailed {
                process,
                error: "no such process".into(),
            };
        };
        let start = if slot.pids.is_empty() {
            child::Start::First
        } else {
            child::Start::Restart
        };
        match child::spawn(
            spec,
            self.ctx,
            slot.settings.as_deref(),
            start,
            self.console,
        ) {
            Ok(running) => {
                let pid = running.pid;
                slot.pids.push(pid);
                slot.running = Some(running);
                Event::Spawned { process, pid }
            }
            Err(err) => Event::SpawnFailed {
                process,
                error: err.to_string(),
            },
        }
    }

    /// Signals a child that has not been reaped (a reaped one's pid may be another's now).
    fn signal(&self, process: usize, signal: Signal) {
        if let Some(running) = self.slots.get(process).and_then(|s| s.running.as_ref()) {
            running.signal(signal.number());
        }
    }

    /// Heartbeats, then exits (reaping the children that exited), and while the run goes
    /// on, the task: every command and state waiting (the buffers hold 256 periods).
    fn check(&mut self, read_task: bool) -> Observation {
        let mut observation = Observation {
            heartbeats: self.read_heartbeats(),
            exits: Vec::new(),
        };
        for (process, slot) in self.slots.iter_mut().enumerate() {
            if let Some(ending) = slot.running.as_mut().and_then(Running::try_ending) {
                observation.exits.push((process, ending));
                slot.running = None;
            }
        }
        if read_task {
            while let Some(command) = self.commands.receive() {
                self.task.observe_command(&command);
            }
            while let Some(state) = self.states.receive() {
                self.task.observe_state(&state);
            }
        }
        observation
    }

    /// Every heartbeat waiting, as (process, pid), each pid once per run of beats; the last
    /// one of each process's newest pid is kept for the report.
    fn read_heartbeats(&mut self) -> Vec<(usize, u32)> {
        let mut beats = Vec::new();
        for (process, slot) in self.slots.iter_mut().enumerate() {
            while let Some(beat) = slot.health.receive() {
                if slot.pids.last() == Some(&beat.pid) {
                    slot.last_health = Some(*beat);
                }
                if beats.last() != Some(&(process, beat.pid)) {
                    beats.push((process, beat.pid));
                }
            }
        }
        beats
    }

    /// Sleeps until `deadline`, at most one polling tick; a stop signal cuts it short.
    fn wait(&self, deadline: Option<Time>, stopping: bool) -> Event {
        let tick = if stopping { STOP_TICK } else { TICK };
        let now = self.started.elapsed();
        let nap = deadline.map_or(tick, |d| d.saturating_sub(now).min(tick));
        if nap.is_zero() || self.transport.sleep(nap) {
            Event::Tick
        } else {
            Event::StopRequested
        }
    }

    fn show_status(&mut self, machine: &Machine) {
        if self.last_status.elapsed() < STATUS_PERIOD {
            return;
        }
        self.last_status = Instant::now();
        let text = status_line(
            machine,
            self.config,
            &self.slots,
            self.started,
            &mut self.last_out,
        );
        if let Ok(mut c) = self.console.lock() {
            c.status(text);
        }
    }
}

fn status_line(
    machine: &Machine,
    config: &PipelineConfig,
    slots: &[Slot],
    started: Instant,
    last_out: &mut [(u64, Instant)],
) -> String {
    let mut parts = vec![format!("{:6.1}s", started.elapsed().as_secs_f64())];
    let rows = config.processes.iter().zip(slots).zip(last_out.iter_mut());
    for (process, ((spec, slot), (last, at))) in rows.enumerate() {
        let state = match machine.status(process).unwrap_or(Status::Waiting) {
            Status::Waiting => "wait".to_string(),
            Status::Starting => "start".to_string(),
            Status::Killing => "kill".to_string(),
            Status::Backoff => "backoff".to_string(),
            Status::Failed => "FAILED".to_string(),
            Status::Done => "done".to_string(),
            Status::Stopping => "stop".to_string(),
            Status::Ready => {
                let health = slot.last_health.as_ref();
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
        let restarts = match machine.restarts(process) {
            0 => String::new(),
            n => format!(" r{n}"),
        };
        parts.push(format!("{} {state}{restarts}", spec.name));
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
        let _ = writeln!(out, "            {}", task.object_line());
        if task.completed_steps > 0 {
            let _ = writeln!(
                out,
                "            regrasp steps completed: {}",
                task.completed_steps
            );
        }
        if task.holds > 0 {
            let _ = writeln!(
                out,
                "            the controller held its last command {} time(s) (no fresh plant/state)",
                task.holds
            );
        }
        if task.safe_commands {
            let _ = writeln!(out, "            the controller went to its safe state");
        }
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
    if report.require_held {
        if let Err(why) = task.held_verdict() {
            let _ = writeln!(out, "  {why} (pipeline.require_held)");
        }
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
    use super::*;

    fn process(name: &str, required: bool, failed: bool) -> ProcessReport {
        ProcessReport {
            name: name.into(),
            pids: vec![1],
            restarts: 0,
            last_ending: Some(Ending::Code(1)),
            failed,
            required,
            last_health: None,
        }
    }

    fn report(processes: Vec<ProcessReport>) -> RunReport {
        RunReport {
            reason: "every source finished".into(),
            elapsed_s: 1.0,
            stop_order: Vec::new(),
            processes,
            record: None,
            leftovers: Vec::new(),
            task: TaskReport::default(),
            require_held: false,
        }
    }

    #[test]
    fn only_a_required_process_that_failed_fails_the_run() {
        let optional_failed = report(vec![process("a", true, false), process("b", false, true)]);
        assert!(optional_failed.succeeded());
        assert!(summary(&optional_failed).contains("result:   success"));
        let required_failed = report(vec![process("a", true, true), process("b", false, false)]);
        assert!(!required_failed.succeeded());
        let text = summary(&required_failed);
        assert!(
            text.contains("(FAILED)") && text.contains("result:   FAILURE"),
            "{text}"
        );
    }
}
