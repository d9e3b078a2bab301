//! The supervision logic as a pure state machine: [`Machine::step`] takes the time and one
//! [`Event`] and returns the [`Action`]s to perform. There are no clocks, processes or IPC in
//! here; the driver (`supervisor::run`) performs the actions and reports what comes of them.
//!
//! The protocol, from the driver's side:
//! - the first event is [`Event::Start`];
//! - [`Action::Spawn`] is answered with [`Event::Spawned`] or [`Event::SpawnFailed`], and
//!   [`Action::Check`] with [`Event::Checked`] (the heartbeats and exits seen since the last
//!   check);
//! - [`Action::WaitUntil`] asks for a wait until the deadline (never longer than the driver's
//!   polling tick) unless an answer is still to be given; it is answered with [`Event::Tick`],
//!   or [`Event::StopRequested`] when SIGINT/SIGTERM came meanwhile;
//! - every step ends with one of `WaitUntil`, `Check` or `Finish`, so the driver always has
//!   something to answer, and [`Action::Finish`] ends the run.
//!
//! What it decides: start in dependency order, a dependant only once its dependencies sent
//! their first heartbeat (or finished cleanly); kill a child that sends no first heartbeat
//! within the startup timeout or goes silent for the heartbeat timeout; restart an exited
//! child by its policy, at once the first time, after a backoff doubled per further exit of a
//! crash loop (each exit within `crash_loop_window_s` of the one before) up to
//! `crash_loop_backoff_max_s`, up to its restart limit; end the run at
//! its duration, when every source finished, when a required process failed for good, or on
//! a stop request; then stop in data-flow order (`stop_order`), each child getting SIGKILL a
//! grace period after its own SIGTERM.
//!
//! Time is the time since the run started. A span or deadline too long to represent is
//! `None`, never (see `deadline`), so no accepted configuration can make the arithmetic
//! overflow.

use std::time::Duration;

use crate::child::Ending;
use crate::config::{PipelineSection, ProcessSpec, RestartPolicy};
use crate::deadline::{self, after, earliest, reached};
pub use crate::notice::{Exit, KillCause, Notice, StopReason};
use crate::stop_order::stoppable;

/// Time since the run started: the machine's only clock, given with every event.
pub type Time = Duration;

/// How long a child sent SIGKILL at the end of its grace period may take to be reaped before
/// the stop goes on without it.
pub const REAP_TIMEOUT: Duration = Duration::from_secs(2);

/// The time limits of a run; `None` is never (not configured, or too long to represent).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Timing {
    /// Run length.
    pub duration: Option<Duration>,
    /// Time a child gets to send its first heartbeat.
    pub startup_timeout: Option<Duration>,
    /// Heartbeat silence after which a running child counts as hung.
    pub heartbeat_timeout: Option<Duration>,
    /// Time a child gets to exit after its SIGTERM.
    pub grace_period: Option<Duration>,
}

impl Timing {
    /// The limits of `pipeline`, with the run length overridden by `duration_s`.
    pub fn new(pipeline: &PipelineSection, duration_s: Option<f64>) -> Self {
        Self {
            duration: duration_s.or(pipeline.duration_s).and_then(deadline::secs),
            startup_timeout: deadline::secs(pipeline.startup_timeout_s),
            heartbeat_timeout: deadline::secs(pipeline.heartbeat_timeout_s),
            grace_period: deadline::secs(pipeline.grace_period_s),
        }
    }
}

/// What happened, as the driver reports it. `process` is an index into the processes the
/// machine was made with (the configuration's start order).
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Event {
    /// The run begins.
    Start,
    /// A wait asked for by [`Action::WaitUntil`] ended.
    Tick,
    /// SIGINT or SIGTERM reached the supervisor.
    StopRequested,
    /// The answer to [`Action::Spawn`]: the child runs as `pid`.
    Spawned {
        /// The process.
        process: usize,
        /// Its pid.
        pid: u32,
    },
    /// The answer to [`Action::Spawn`]: the child could not be started.
    SpawnFailed {
        /// The process.
        process: usize,
        /// Why.
        error: String,
    },
    /// The answer to [`Action::Check`].
    Checked(Observation),
}

/// What a check of the children found.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Observation {
    /// Heartbeats received, in order, as (process, the pid in the heartbeat).
    pub heartbeats: Vec<(usize, u32)>,
    /// Children that exited (and were reaped), as (process, how).
    pub exits: Vec<(usize, Ending)>,
}

/// A signal the machine sends to a child.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Signal {
    /// SIGTERM: exit cleanly.
    Term,
    /// SIGKILL.
    Kill,
}

impl Signal {
    /// The signal number.
    pub fn number(self) -> i32 {
        match self {
            Signal::Term => libc::SIGTERM,
            Signal::Kill => libc::SIGKILL,
        }
    }
}

/// What the driver is to do.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Action {
    /// Start the process; answer with [`Event::Spawned`] or [`Event::SpawnFailed`].
    Spawn(usize),
    /// Send the signal to the process's child, unless it has been reaped.
    Signal(usize, Signal),
    /// Look at every child (heartbeats, exits); answer with [`Event::Checked`].
    Check,
    /// Nothing is due before this time (`None`: no deadline) unless something happens: wait
    /// (at most the driver's polling tick) and answer with [`Event::Tick`], or with
    /// [`Event::StopRequested`] when a stop signal came. Skipped while an answer is pending.
    WaitUntil(Option<Time>),
    /// Tell the user.
    Say(Notice),
    /// The run is over.
    Finish(Outcome),
}

/// How a run ended.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Outcome {
    /// Why.
    pub reason: StopReason,
    /// The processes sent SIGTERM at the stop, wave by wave.
    pub stop_order: Vec<Vec<String>>,
    /// Per process, in start order.
    pub processes: Vec<ProcessOutcome>,
}

/// What became of one process.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ProcessOutcome {
    /// Restarts performed.
    pub restarts: u32,
    /// Its last ending (None while it ran until the stop, or was never reaped).
    pub last_ending: Option<Ending>,
    /// True when it failed for good.
    pub failed: bool,
}

/// A process's state, for the status line.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Status {
    /// Waiting for its dependencies.
    Waiting,
    /// Started, no heartbeat yet.
    Starting,
    /// Heartbeat seen.
    Ready,
    /// Killed by the supervisor, not yet exited.
    Killing,
    /// Waiting to be restarted.
    Backoff,
    /// Exited and not restarted, cleanly.
    Done,
    /// Exited and not restarted: failed.
    Failed,
    /// Sent SIGTERM (or SIGKILL) at the stop, not yet exited.
    Stopping,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Phase {
    /// Waiting for its dependencies.
    Waiting,
    /// Spawn asked for, no answer yet.
    Spawning { restart: bool },
    /// Running, no heartbeat yet.
    Starting { pid: u32, since: Time },
    /// Running, heartbeat seen.
    Ready { pid: u32, last_beat: Time },
    /// Running, sent SIGKILL for `cause`.
    Killing { pid: u32, cause: KillCause },
    /// Waiting to be restarted (`None`: never).
    Backoff { until: Option<Time> },
    /// Not running and not to be started again.
    Ended,
    /// Sent SIGTERM at the stop.
    Terminating { pid: u32, since: Time },
    /// Sent SIGKILL at the end of its grace period.
    Reaping { pid: u32, until: Option<Time> },
}

impl Phase {
    /// The pid of its child while one runs (exited children are reaped by the driver).
    fn pid(self) -> Option<u32> {
        match self {
            Phase::Starting { pid, .. }
            | Phase::Ready { pid, .. }
            | Phase::Killing { pid, .. }
            | Phase::Terminating { pid, .. }
            | Phase::Reaping { pid, .. } => Some(pid),
            Phase::Waiting | Phase::Spawning { .. } | Phase::Backoff { .. } | Phase::Ended => None,
        }
    }
}

#[derive(Debug)]
struct Process {
    spec: ProcessSpec,
    phase: Phase,
    restarts: u32,
    failed: bool,
    last_ending: Option<Ending>,
    /// When it last exited (to be restarted), and how many exits of a crash loop that made
    /// (0: that exit began none).
    last_exit: Option<(Time, u32)>,
}

impl Process {
    /// Its dependants may start: it sent a heartbeat (and was not killed before that), or it
    /// finished cleanly.
    fn is_up(&self) -> bool {
        match self.phase {
            Phase::Ready { .. }
            | Phase::Killing {
                cause: KillCause::Silent,
                ..
            } => true,
            Phase::Ended => !self.failed,
            _ => false,
        }
    }

    fn outcome(&self) -> ProcessOutcome {
        ProcessOutcome {
            restarts: self.restarts,
            last_ending: self.last_ending,
            failed: self.failed,
        }
    }
}

#[derive(Debug)]
enum Stage {
    Running,
    Stopping(StopReason),
    Done(Outcome),
}

/// The supervisor's state: every process's phase, restarts and ending, and the stage of the
/// run.
#[derive(Debug)]
pub struct Machine {
    processes: Vec<Process>,
    timing: Timing,
    stage: Stage,
    stop_order: Vec<Vec<String>>,
}

impl Machine {
    /// A run of `specs` (in start order, every process after its dependencies) with `timing`.
    pub fn new(specs: &[ProcessSpec], timing: Timing) -> Self {
        Self {
            processes: specs
                .iter()
                .map(|spec| Process {
                    spec: spec.clone(),
                    phase: Phase::Waiting,
                    restarts: 0,
                    failed: false,
                    last_ending: None,
                    last_exit: None,
                })
                .collect(),
            timing,
            stage: Stage::Running,
            stop_order: Vec::new(),
        }
    }

    /// True once the run has begun to stop.
    pub fn stopping(&self) -> bool {
        !matches!(self.stage, Stage::Running)
    }

    /// The state of `process`, for the status line.
    pub fn status(&self, process: usize) -> Option<Status> {
        let p = self.processes.get(process)?;
        Some(match p.phase {
            Phase::Waiting => Status::Waiting,
            Phase::Spawning { .. } | Phase::Starting { .. } => Status::Starting,
            Phase::Ready { .. } => Status::Ready,
            Phase::Killing { .. } => Status::Killing,
            Phase::Backoff { .. } => Status::Backoff,
            Phase::Ended if p.failed => Status::Failed,
            Phase::Ended => Status::Done,
            Phase::Terminating { .. } | Phase::Reaping { .. } => Status::Stopping,
        })
    }

    /// Restarts of `process` so far.
    pub fn restarts(&self, process: usize) -> u32 {
        self.processes.get(process).map_or(0, |p| p.restarts)
    }

    /// Takes `event` at time `now` and returns what to do.
    pub fn step(&mut self, now: Time, event: Event) -> Vec<Action> {
        let mut out = Vec::new();
        if let Stage::Done(outcome) = &self.stage {
            out.push(Action::Finish(outcome.clone()));
            return out;
        }
        match event {
            Event::Start | Event::Tick => self.check_or_observe(now, &mut out),
            Event::StopRequested => {
                if !self.stopping() {
                    self.begin_stop(StopReason::Signal, &mut out);
                }
                // The first wave waits for a fresh look at who has exited already.
                self.check_or_observe(now, &mut out);
            }
            Event::Spawned { process, pid } => {
                if let Some(p) = self.processes.get_mut(process) {
                    if let Phase::Spawning { restart } = p.phase {
                        if restart {
                            p.restarts += 1;
                        }
                        p.phase = Phase::Starting { pid, since: now };
                    }
                }
                self.carry_on(now, &mut out);
            }
            Event::SpawnFailed { process, error } => {
                let mut stop = None;
                if let Some(p) = self.processes.get_mut(process) {
                    if let Phase::Spawning { .. } = p.phase {
                        p.phase = Phase::Ended;
                        p.failed = true;
                        let process = p.spec.name.clone();
                        stop = Some(StopReason::SpawnFailed { process, error });
                    }
                }
                match stop {
                    Some(reason) if !self.stopping() => {
                        self.begin_stop(reason, &mut out);
                        self.check_or_observe(now, &mut out);
                    }
                    _ => self.carry_on(now, &mut out),
                }
            }
            Event::Checked(observation) => self.observe(now, observation, &mut out),
        }
        out
    }

    /// Asks for a check when a child runs (there is something to look at); otherwise goes on
    /// as if one found nothing.
    fn check_or_observe(&mut self, now: Time, out: &mut Vec<Action>) {
        if self.processes.iter().any(|p| p.phase.pid().is_some()) {
            out.push(Action::Check);
        } else {
            self.observe(now, Observation::default(), out);
        }
    }

    /// After an answer to a spawn: wait, or go on with the stop.
    fn carry_on(&mut self, now: Time, out: &mut Vec<Action>) {
        match self.stage {
            Stage::Running => out.push(Action::WaitUntil(self.next_deadline())),
            Stage::Stopping(_) => self.progress_stop(now, out),
            Stage::Done(_) => {}
        }
    }

    fn observe(&mut self, now: Time, observation: Observation, out: &mut Vec<Action>) {
        if let (Stage::Running, Some(duration)) = (&self.stage, self.timing.duration) {
            if now >= duration {
                self.begin_stop(StopReason::Duration(duration), out);
            }
        }
        if self.stopping() {
            for (process, ending) in observation.exits {
                self.exited_at_stop(process, ending, out);
            }
            self.progress_stop(now, out);
            return;
        }
        for (process, pid) in observation.heartbeats {
            self.heartbeat(now, process, pid, out);
        }
        let mut fatal = None;
        for (process, ending) in observation.exits {
            if let Some(failed) = self.exited(now, process, ending, out) {
                fatal.get_or_insert(failed);
            }
        }
        self.timeouts(now, out);
        if let Some(failed) = fatal {
            self.begin_stop(StopReason::RequiredFailed(failed), out);
            self.progress_stop(now, out);
            return;
        }
        self.start_due(now, out);
        if self.sources_finished() {
            self.begin_stop(StopReason::SourcesFinished, out);
            self.progress_stop(now, out);
            return;
        }
        out.push(Action::WaitUntil(self.next_deadline()));
    }

    fn heartbeat(&mut self, now: Time, process: usize, beat_pid: u32, out: &mut Vec<Action>) {
        let Some(p) = self.processes.get_mut(process) else {
            return;
        };
        match p.phase {
            Phase::Starting { pid, since } if pid == beat_pid => {
                out.push(Action::Say(Notice::Ready {
                    process: p.spec.name.clone(),
                    pid,
                    after: now.saturating_sub(since),
                }));
                p.phase = Phase::Ready {
                    pid,
                    last_beat: now,
                };
            }
            Phase::Ready { pid, .. } if pid == beat_pid => {
                p.phase = Phase::Ready {
                    pid,
                    last_beat: now,
                };
            }
            _ => {}
        }
    }

    /// A child exited while the run goes on: restart it by its policy, or end it. Returns
    /// its name when it was required and failed for good.
    fn exited(
        &mut self,
        now: Time,
        process: usize,
        ending: Ending,
        out: &mut Vec<Action>,
    ) -> Option<String> {
        let p = self.processes.get_mut(process)?;
        let (pid, killed) = match p.phase {
            Phase::Starting { pid, .. } | Phase::Ready { pid, .. } => (pid, None),
            Phase::Killing { pid, cause } => (pid, Some(cause)),
            _ => return None,
        };
        p.last_ending = Some(ending);
        let exit = Exit { ending, killed };
        let failure = killed.is_some() || !ending.is_success();
        let section = &p.spec.section;
        let restart = match section.restart {
            RestartPolicy::Never => false,
            RestartPolicy::OnFailure => failure,
            RestartPolicy::Always => true,
        };
        let name = p.spec.name.clone();
        if restart && p.restarts < section.restart_limit {
            // A crash loop: each exit within the window of the one before. Its first exit is
            // restarted at once; only a repeat backs off, so a loop cannot spin.
            let window = deadline::secs(section.crash_loop_window_s);
            let loop_exits = match p.last_exit {
                Some((at, exits)) if !reached(now, after(at, window)) => exits.saturating_add(1),
                _ => 0,
            };
            p.last_exit = Some((now, loop_exits));
            let backoff = deadline::crash_loop_backoff(
                section.crash_loop_backoff_s,
                section.crash_loop_backoff_max_s,
                loop_exits,
            );
            out.push(Action::Say(Notice::Restarting {
                process: name,
                pid,
                exit,
                backoff,
                attempt: p.restarts + 1,
                limit: section.restart_limit,
            }));
            p.phase = Phase::Backoff {
                until: after(now, backoff),
            };
            return None;
        }
        p.phase = Phase::Ended;
        p.failed = failure;
        if !failure {
            out.push(Action::Say(Notice::Finished {
                process: name,
                pid,
                exit,
            }));
            return None;
        }
        let required = section.required;
        out.push(Action::Say(Notice::Failed {
            process: name.clone(),
            pid,
            exit,
            limit_reached: restart,
        }));
        required.then_some(name)
    }

    /// Kills, once, a child that sent no first heartbeat in time or went silent.
    fn timeouts(&mut self, now: Time, out: &mut Vec<Action>) {
        let timing = self.timing;
        for (index, p) in self.processes.iter_mut().enumerate() {
            let (pid, cause, notice) = match p.phase {
                Phase::Starting { pid, since } => match timing.startup_timeout {
                    Some(within) if reached(now, after(since, Some(within))) => (
                        pid,
                        KillCause::NoStartupHeartbeat,
                        Notice::NoHeartbeat {
                            process: p.spec.name.clone(),
                            pid,
                            within,
                        },
                    ),
                    _ => continue,
                },
                Phase::Ready { pid, last_beat }
                    if reached(now, after(last_beat, timing.heartbeat_timeout)) =>
                {
                    (
                        pid,
                        KillCause::Silent,
                        Notice::Silent {
                            process: p.spec.name.clone(),
                            pid,
                            silent_for: now.saturating_sub(last_beat),
                        },
                    )
                }
                _ => continue,
            };
            out.push(Action::Say(notice));
            out.push(Action::Signal(index, Signal::Kill));
            p.phase = Phase::Killing { pid, cause };
        }
    }

    /// Spawns the waiting processes whose dependencies are up, and the restarts that are due.
    fn start_due(&mut self, now: Time, out: &mut Vec<Action>) {
        let up: Vec<bool> = self.processes.iter().map(Process::is_up).collect();
        let is_up = |name: &String| {
            self.processes
                .iter()
                .zip(&up)
                .any(|(p, &up)| up && p.spec.name == *name)
        };
        let due: Vec<(usize, bool)> = self
            .processes
            .iter()
            .enumerate()
            .filter_map(|(index, p)| match p.phase {
                Phase::Waiting if p.spec.section.depends_on.iter().all(is_up) => {
                    Some((index, false))
                }
                Phase::Backoff { until } if reached(now, until) => Some((index, true)),
                _ => None,
            })
            .collect();
        for (index, restart) in due {
            if let Some(p) = self.processes.get_mut(index) {
                p.phase = Phase::Spawning { restart };
                out.push(Action::Spawn(index));
            }
        }
    }

    /// Every source has exited cleanly (and there is one).
    fn sources_finished(&self) -> bool {
        let mut sources = self
            .processes
            .iter()
            .filter(|p| p.spec.section.source)
            .peekable();
        sources.peek().is_some() && sources.all(|p| p.phase == Phase::Ended && !p.failed)
    }

    /// The earliest time something is due while the run goes on.
    fn next_deadline(&self) -> Option<Time> {
        self.processes
            .iter()
            .map(|p| match p.phase {
                Phase::Starting { since, .. } => after(since, self.timing.startup_timeout),
                Phase::Ready { last_beat, .. } => after(last_beat, self.timing.heartbeat_timeout),
                Phase::Backoff { until } => until,
                _ => None,
            })
            .fold(self.timing.duration, earliest)
    }

    fn begin_stop(&mut self, reason: StopReason, out: &mut Vec<Action>) {
        out.push(Action::Say(Notice::Stopping(reason.clone())));
        for p in &mut self.processes {
            if matches!(p.phase, Phase::Waiting | Phase::Backoff { .. }) {
                p.phase = Phase::Ended;
            }
        }
        self.stage = Stage::Stopping(reason);
    }

    fn exited_at_stop(&mut self, process: usize, ending: Ending, out: &mut Vec<Action>) {
        let Some(p) = self.processes.get_mut(process) else {
            return;
        };
        let was = p.phase;
        if was.pid().is_none() {
            return;
        }
        p.last_ending = Some(ending);
        p.phase = Phase::Ended;
        // The SIGKILL at the end of the grace period was announced already.
        let expected = matches!(ending, Ending::Code(0) | Ending::Signal(libc::SIGTERM))
            || matches!(was, Phase::Reaping { .. });
        if !expected {
            out.push(Action::Say(Notice::StoppedWith {
                process: p.spec.name.clone(),
                ending,
            }));
        }
    }

    /// The stop: SIGKILL where a grace period is over, SIGTERM to the processes the stop
    /// order now allows, and the end once every process has exited.
    fn progress_stop(&mut self, now: Time, out: &mut Vec<Action>) {
        let grace = self.timing.grace_period;
        for (index, p) in self.processes.iter_mut().enumerate() {
            match p.phase {
                Phase::Terminating { pid, since } => match grace {
                    Some(grace) if reached(now, after(since, Some(grace))) => {
                        out.push(Action::Say(Notice::GraceOver {
                            process: p.spec.name.clone(),
                            pid,
                            grace,
                        }));
                        out.push(Action::Signal(index, Signal::Kill));
                        p.phase = Phase::Reaping {
                            pid,
                            until: after(now, Some(REAP_TIMEOUT)),
                        };
                    }
                    _ => {}
                },
                Phase::Reaping { pid, until } if reached(now, until) => {
                    out.push(Action::Say(Notice::NotReaped {
                        process: p.spec.name.clone(),
                        pid,
                    }));
                    p.phase = Phase::Ended;
                    p.last_ending = None;
                }
                _ => {}
            }
        }
        let ended: Vec<bool> = self
            .processes
            .iter()
            .map(|p| p.phase == Phase::Ended)
            .collect();
        if ended.iter().all(|&e| e) {
            self.finish(out);
            return;
        }
        let specs: Vec<&ProcessSpec> = self.processes.iter().map(|p| &p.spec).collect();
        let may_stop = stoppable(&specs, &ended);
        let mut wave = Vec::new();
        for ((index, p), may_stop) in self.processes.iter_mut().enumerate().zip(may_stop) {
            match p.phase {
                Phase::Starting { pid, .. }
                | Phase::Ready { pid, .. }
                | Phase::Killing { pid, .. }
                    if may_stop =>
                {
                    out.push(Action::Signal(index, Signal::Term));
                    p.phase = Phase::Terminating { pid, since: now };
                    wave.push(p.spec.name.clone());
                }
                _ => {}
            }
        }
        if !wave.is_empty() {
            self.stop_order.push(wave);
        }
        let next = self
            .processes
            .iter()
            .map(|p| match p.phase {
                Phase::Terminating { since, .. } => after(since, grace),
                Phase::Reaping { until, .. } => until,
                _ => None,
            })
            .fold(None, earliest);
        out.push(Action::WaitUntil(next));
    }

    fn finish(&mut self, out: &mut Vec<Action>) {
        let reason = match &self.stage {
            Stage::Stopping(reason) => reason.clone(),
            // Only a stopping run finishes.
            Stage::Running | Stage::Done(_) => StopReason::Signal,
        };
        let outcome = Outcome {
            reason,
            stop_order: std::mem::take(&mut self.stop_order),
            processes: self.processes.iter().map(Process::outcome).collect(),
        };
        out.push(Action::Finish(outcome.clone()));
        self.stage = Stage::Done(outcome);
    }
}

#[cfg(test)]
mod tests;
