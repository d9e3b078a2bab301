//! The machine's transitions, with no processes: events in, actions out, times made up.
#![allow(clippy::unwrap_used)]

use std::path::Path;

use super::*;
use crate::config::PipelineConfig;

fn s(seconds: f64) -> Time {
    Duration::from_secs_f64(seconds)
}

const CRASH: Ending = Ending::Code(1);
const CLEAN: Ending = Ending::Code(0);
const TERMED: Ending = Ending::Signal(libc::SIGTERM);
const KILLED: Ending = Ending::Signal(libc::SIGKILL);

/// A machine over a configuration, driven by hand.
struct Run {
    machine: Machine,
    names: Vec<String>,
}

/// The actions of one step.
#[derive(Debug)]
struct Step {
    actions: Vec<Action>,
    names: Vec<String>,
}

impl Run {
    fn new(toml: &str) -> Self {
        Self::with_duration(toml, None)
    }

    /// `duration_s` as `--duration` gives it.
    fn with_duration(toml: &str, duration_s: Option<f64>) -> Self {
        let config = PipelineConfig::parse(toml, "t.toml", Some(Path::new("/bin"))).unwrap();
        let timing = Timing::new(&config.pipeline, duration_s);
        Self {
            machine: Machine::new(&config.processes, timing),
            names: config.processes.iter().map(|p| p.name.clone()).collect(),
        }
    }

    fn id(&self, name: &str) -> usize {
        self.names
            .iter()
            .position(|n| n == name)
            .unwrap_or_else(|| panic!("no process {name}"))
    }

    fn step_at(&mut self, now: Time, event: Event) -> Step {
        let actions = self.machine.step(now, event);
        // The protocol: the driver always has something to answer.
        assert!(
            matches!(
                actions.last(),
                Some(Action::WaitUntil(_) | Action::Check | Action::Finish(_))
            ),
            "a step must end with WaitUntil, Check or Finish: {actions:?}"
        );
        Step {
            actions,
            names: self.names.clone(),
        }
    }

    fn step(&mut self, t: f64, event: Event) -> Step {
        self.step_at(s(t), event)
    }

    fn start(&mut self) -> Step {
        self.step(0.0, Event::Start)
    }

    fn tick(&mut self, t: f64) -> Step {
        self.step(t, Event::Tick)
    }

    fn spawned(&mut self, t: f64, name: &str, pid: u32) -> Step {
        let process = self.id(name);
        self.step(t, Event::Spawned { process, pid })
    }

    /// A check that found nothing.
    fn check(&mut self, t: f64) -> Step {
        self.step(t, Event::Checked(Observation::default()))
    }

    fn beat(&mut self, t: f64, name: &str, pid: u32) -> Step {
        let heartbeats = vec![(self.id(name), pid)];
        self.step(
            t,
            Event::Checked(Observation {
                heartbeats,
                exits: Vec::new(),
            }),
        )
    }

    fn exit(&mut self, t: f64, name: &str, ending: Ending) -> Step {
        self.exits(t, &[(name, ending)])
    }

    fn exits(&mut self, t: f64, exits: &[(&str, Ending)]) -> Step {
        let exits = exits.iter().map(|&(n, e)| (self.id(n), e)).collect();
        self.step(
            t,
            Event::Checked(Observation {
                heartbeats: Vec::new(),
                exits,
            }),
        )
    }

    /// Spawned and its first heartbeat at `t`.
    fn ready(&mut self, t: f64, name: &str, pid: u32) -> Step {
        self.spawned(t, name, pid);
        self.beat(t, name, pid)
    }

    fn status(&self, name: &str) -> Status {
        self.machine.status(self.id(name)).unwrap()
    }
}

impl Step {
    fn name(&self, process: usize) -> &str {
        &self.names[process]
    }

    fn spawns(&self) -> Vec<&str> {
        self.actions
            .iter()
            .filter_map(|a| match a {
                Action::Spawn(p) => Some(self.name(*p)),
                _ => None,
            })
            .collect()
    }

    fn signalled(&self, signal: Signal) -> Vec<&str> {
        self.actions
            .iter()
            .filter_map(|a| match a {
                Action::Signal(p, s) if *s == signal => Some(self.name(*p)),
                _ => None,
            })
            .collect()
    }

    fn terms(&self) -> Vec<&str> {
        self.signalled(Signal::Term)
    }

    fn kills(&self) -> Vec<&str> {
        self.signalled(Signal::Kill)
    }

    fn notices(&self) -> Vec<&Notice> {
        self.actions
            .iter()
            .filter_map(|a| match a {
                Action::Say(n) => Some(n),
                _ => None,
            })
            .collect()
    }

    fn texts(&self) -> Vec<String> {
        self.notices().iter().map(|n| n.to_string()).collect()
    }

    fn says(&self, text: &str) -> bool {
        self.texts().iter().any(|t| t.contains(text))
    }

    /// The deadline of the final WaitUntil; panics if the step does not end in one.
    fn wait(&self) -> Option<Time> {
        match self.actions.last() {
            Some(Action::WaitUntil(deadline)) => *deadline,
            other => panic!("expected a WaitUntil, got {other:?} in {:?}", self.actions),
        }
    }

    fn checks(&self) -> bool {
        matches!(self.actions.last(), Some(Action::Check))
    }

    fn outcome(&self) -> Option<&Outcome> {
        match self.actions.last() {
            Some(Action::Finish(outcome)) => Some(outcome),
            _ => None,
        }
    }

    fn stopping(&self) -> Option<&StopReason> {
        self.notices().into_iter().find_map(|n| match n {
            Notice::Stopping(reason) => Some(reason),
            _ => None,
        })
    }
}

// ---- Start order and readiness -------------------------------------------------------------

const CHAIN: &str = r#"
[pipeline]
prefix = "t_"
[processes.a]
binary = "true"
[processes.b]
binary = "true"
depends_on = ["a"]
[processes.c]
binary = "true"
depends_on = ["b", "d"]
[processes.d]
binary = "true"
"#;

#[test]
fn start_follows_depends_on_and_waits_for_each_first_heartbeat() {
    let mut run = Run::new(CHAIN);
    // Nothing depends on nothing: a and d start at once.
    assert_eq!(run.start().spawns(), ["a", "d"]);
    assert_eq!(run.status("b"), Status::Waiting);
    assert!(run.spawned(0.0, "a", 10).spawns().is_empty());
    assert!(run.spawned(0.0, "d", 11).spawns().is_empty());
    // A check before any heartbeat starts nothing.
    assert!(run.check(0.1).spawns().is_empty());
    // a's first heartbeat: a is ready, b may start; c also needs b.
    let step = run.beat(0.2, "a", 10);
    assert!(
        step.says("a is ready (pid 10, 200 ms)"),
        "{:?}",
        step.texts()
    );
    assert_eq!(step.spawns(), ["b"]);
    assert_eq!(run.status("a"), Status::Ready);
    run.spawned(0.2, "b", 12);
    assert!(run.beat(0.3, "d", 11).spawns().is_empty(), "c waits for b");
    assert_eq!(run.beat(0.4, "b", 12).spawns(), ["c"]);
    assert_eq!(run.status("c"), Status::Starting);
}

#[test]
fn only_a_heartbeat_of_the_current_pid_is_readiness() {
    let mut run = Run::new(CHAIN);
    run.start();
    run.spawned(0.0, "a", 10);
    // A heartbeat left over from an earlier pid (or another process's).
    let step = run.beat(0.1, "a", 9);
    assert!(step.spawns().is_empty() && step.notices().is_empty());
    assert_eq!(run.status("a"), Status::Starting);
    assert_eq!(run.beat(0.2, "a", 10).spawns(), ["b"]);
}

#[test]
fn a_dependency_that_finished_cleanly_counts_as_ready_a_failed_one_does_not() {
    let text = r#"
[pipeline]
prefix = "t_"
[processes.setup]
binary = "true"
restart = "never"
required = false
[processes.user]
binary = "true"
depends_on = ["setup"]
"#;
    let mut run = Run::new(text);
    run.start();
    run.spawned(0.0, "setup", 10);
    let step = run.exit(0.1, "setup", CLEAN);
    assert!(
        step.says("setup (pid 10) finished: exit code 0"),
        "{:?}",
        step.texts()
    );
    assert_eq!(step.spawns(), ["user"]);

    let mut run = Run::new(text);
    run.start();
    run.spawned(0.0, "setup", 10);
    let step = run.exit(0.1, "setup", CRASH);
    assert!(
        step.says("setup (pid 10) failed: exit code 1"),
        "{:?}",
        step.texts()
    );
    assert!(step.spawns().is_empty());
    assert!(step.stopping().is_none(), "setup is not required");
    assert_eq!(run.status("setup"), Status::Failed);
    assert_eq!(run.status("user"), Status::Waiting);
}

// ---- Startup timeout and silence -----------------------------------------------------------

const ONE: &str = r#"
[pipeline]
prefix = "t_"
startup_timeout_s = 2.0
heartbeat_timeout_s = 1.5
[processes.a]
binary = "true"
"#;

#[test]
fn no_heartbeat_within_the_startup_timeout_kills_once_then_restarts() {
    let mut run = Run::new(ONE);
    run.start();
    assert_eq!(run.spawned(0.0, "a", 10).wait(), Some(s(2.0)));
    assert!(run.check(1.9).kills().is_empty());
    let step = run.check(2.0);
    assert_eq!(step.kills(), ["a"]);
    assert!(
        step.says("a (pid 10) sent no heartbeat within 2.0 s: killing it"),
        "{:?}",
        step.texts()
    );
    assert_eq!(run.status("a"), Status::Killing);
    // Once per burst: the next checks do not kill (or say) it again.
    let step = run.check(2.02);
    assert!(step.kills().is_empty() && step.notices().is_empty());
    let step = run.exit(2.05, "a", KILLED);
    assert!(
        step.says("a (pid 10) ended: no heartbeat at startup, signal 9 (SIGKILL); restarting at once (1 of 3)"),
        "{:?}",
        step.texts()
    );
    assert_eq!(step.spawns(), ["a"]);
    run.spawned(2.05, "a", 11);
    assert_eq!(run.machine.restarts(run.id("a")), 1);
}

#[test]
fn heartbeat_silence_kills_once_then_restarts() {
    let mut run = Run::new(ONE);
    run.start();
    run.ready(0.1, "a", 10);
    // Each heartbeat moves the silence deadline.
    assert_eq!(run.beat(0.2, "a", 10).wait(), Some(s(1.7)));
    assert!(run.check(1.69).kills().is_empty());
    let step = run.check(1.7);
    assert_eq!(step.kills(), ["a"]);
    assert!(
        step.says("a (pid 10) silent for 1.5 s: killing it"),
        "{:?}",
        step.texts()
    );
    assert!(run.check(1.8).kills().is_empty(), "killed once");
    // A late heartbeat of the killed child does not bring it back.
    assert!(run.beat(1.81, "a", 10).notices().is_empty());
    assert_eq!(run.status("a"), Status::Killing);
    let step = run.exit(1.85, "a", KILLED);
    assert!(
        step.says("a (pid 10) ended: went silent, signal 9 (SIGKILL); restarting at once"),
        "{:?}",
        step.texts()
    );
}

#[test]
fn the_wait_is_until_the_earliest_deadline() {
    let mut run = Run::with_duration(ONE, Some(10.0));
    // Before the child runs: the run's end.
    assert_eq!(run.start().wait(), Some(s(10.0)));
    assert_eq!(run.spawned(0.5, "a", 10).wait(), Some(s(2.5)));
    assert_eq!(run.beat(0.6, "a", 10).wait(), Some(s(2.1)));
    // Killed: no deadline of its own until it exits; the run's end remains.
    run.check(2.1);
    assert_eq!(run.check(2.2).wait(), Some(s(10.0)));
    // The first exit is restarted at once; a second within the crash-loop window backs off,
    // and a backoff is a deadline.
    assert_eq!(run.exit(2.3, "a", KILLED).spawns(), ["a"]);
    run.spawned(2.3, "a", 11);
    assert_eq!(run.exit(2.4, "a", KILLED).wait(), Some(s(2.9)));
}

// ---- Exits, policies, crash loops, limit --------------------------------------------------------

fn policy_run(policy: &str) -> Run {
    Run::new(&format!(
        "[pipeline]\nprefix = \"t_\"\n[processes.a]\nbinary = \"true\"\nrequired = false\nrestart = \"{policy}\"\n[processes.b]\nbinary = \"true\"\n"
    ))
}

#[test]
fn an_exit_is_restarted_by_policy() {
    // (policy, ending, restarted, failed)
    let cases = [
        ("never", CLEAN, false, false),
        ("never", CRASH, false, true),
        ("never", KILLED, false, true),
        ("on-failure", CLEAN, false, false),
        ("on-failure", CRASH, true, false),
        ("on-failure", KILLED, true, false),
        ("always", CLEAN, true, false),
        ("always", CRASH, true, false),
    ];
    for (policy, ending, restarted, failed) in cases {
        let mut run = policy_run(policy);
        run.start();
        run.ready(0.0, "a", 10);
        run.ready(0.0, "b", 20);
        let step = run.exit(1.0, "a", ending);
        let case = format!("{policy} {ending}: {:?}", step.texts());
        // A first exit is restarted at once, and the restart counts.
        assert_eq!(step.says("restarting at once"), restarted, "{case}");
        assert!(step.stopping().is_none(), "{case}");
        assert_eq!(step.spawns() == ["a"], restarted, "{case}");
        if restarted {
            run.spawned(1.0, "a", 11);
            assert_eq!(run.machine.restarts(run.id("a")), 1, "{case}");
        } else {
            let expected = if failed { Status::Failed } else { Status::Done };
            assert_eq!(run.status("a"), expected, "{case}");
        }
    }
}

#[test]
fn a_crash_loop_is_restarted_at_once_then_backed_off_doubling_up_to_the_cap() {
    let mut run = Run::new(
        "[pipeline]\nprefix = \"t_\"\n[processes.a]\nbinary = \"true\"\ncrash_loop_window_s = 5.0\ncrash_loop_backoff_s = 0.25\ncrash_loop_backoff_max_s = 1.0\nrestart_limit = 6\n",
    );
    run.start();
    let mut t = 0.0;
    let mut pid = 10;
    run.spawned(t, "a", pid);
    // Each exit 1 s after its start: within the window of the exit before.
    t += 1.0;
    let step = run.exit(t, "a", CRASH);
    assert!(
        step.says("a (pid 10) ended: exit code 1; restarting at once (1 of 6)"),
        "{:?}",
        step.texts()
    );
    assert_eq!(step.spawns(), ["a"]);
    for (attempt, backoff) in [(2, 0.25), (3, 0.5), (4, 1.0), (5, 1.0)] {
        pid += 1;
        run.spawned(t, "a", pid);
        t += 1.0;
        let step = run.exit(t, "a", CRASH);
        let text = format!("restarting in {backoff:.2} s ({attempt} of 6)");
        assert!(step.says(&text), "{text}: {:?}", step.texts());
        assert_eq!(step.wait(), Some(s(t + backoff)));
        assert!(run.check(t + backoff * 0.9).spawns().is_empty());
        t += backoff;
        assert_eq!(run.check(t).spawns(), ["a"]);
    }
    // An exit after longer than the window without one ends the loop: at once again.
    pid += 1;
    run.spawned(t, "a", pid);
    t += 5.0;
    let step = run.exit(t, "a", CRASH);
    assert!(
        step.says("restarting at once (6 of 6)"),
        "{:?}",
        step.texts()
    );
    assert_eq!(step.spawns(), ["a"]);
    run.spawned(t, "a", pid + 1);
    assert_eq!(run.machine.restarts(run.id("a")), 6);
}

#[test]
fn the_restart_limit_fails_a_required_process_and_stops_the_run() {
    let mut run = Run::new(
        "[pipeline]\nprefix = \"t_\"\n[processes.a]\nbinary = \"true\"\nrestart_limit = 2\ncrash_loop_backoff_s = 0.0\n[processes.b]\nbinary = \"true\"\n",
    );
    run.start();
    run.ready(0.0, "b", 20);
    for pid in [10, 11] {
        run.spawned(0.0, "a", pid);
        assert_eq!(run.exit(0.1, "a", CRASH).spawns(), ["a"], "a zero backoff");
    }
    run.spawned(0.1, "a", 12);
    let step = run.exit(0.2, "a", CRASH);
    assert!(
        step.says("a (pid 12) failed: exit code 1 (restart limit reached)"),
        "{:?}",
        step.texts()
    );
    assert_eq!(
        step.stopping(),
        Some(&StopReason::RequiredFailed("a".into()))
    );
    assert!(step.spawns().is_empty());
    assert_eq!(step.terms(), ["b"]);
    let outcome = run.exit(0.3, "b", TERMED).outcome().cloned().unwrap();
    let a = outcome.processes[run.id("a")];
    assert_eq!(
        (a.restarts, a.failed, a.last_ending),
        (2, true, Some(CRASH))
    );
    assert!(!outcome.processes[run.id("b")].failed);
    assert_eq!(outcome.stop_order, [vec!["b".to_string()]]);
}

#[test]
fn a_restart_limit_of_zero_fails_at_the_first_exit() {
    let mut run = Run::new(
        "[pipeline]\nprefix = \"t_\"\n[processes.a]\nbinary = \"true\"\nrestart_limit = 0\nrequired = false\n[processes.b]\nbinary = \"true\"\n",
    );
    run.start();
    run.spawned(0.0, "a", 10);
    let step = run.exit(0.1, "a", CRASH);
    assert!(step.says("(restart limit reached)"), "{:?}", step.texts());
    assert_eq!(run.status("a"), Status::Failed);
}

#[test]
fn a_process_that_is_not_required_fails_without_failing_the_run() {
    let mut run = policy_run("never");
    run.start();
    run.ready(0.0, "a", 10);
    run.ready(0.0, "b", 20);
    let step = run.exit(1.0, "a", CRASH);
    assert!(step.stopping().is_none());
    assert!(step.wait().is_some());
    // The run goes on until it is stopped; a stays failed, b was not.
    assert!(run.step(2.0, Event::StopRequested).checks());
    assert_eq!(run.check(2.0).terms(), ["b"]);
    let outcome = run.exit(2.1, "b", TERMED).outcome().cloned().unwrap();
    assert_eq!(outcome.reason, StopReason::Signal);
    assert!(outcome.processes[run.id("a")].failed);
    assert!(!outcome.processes[run.id("b")].failed);
}

#[test]
fn a_spawn_failure_stops_the_run() {
    let mut run = Run::new(CHAIN);
    run.start();
    run.spawned(0.0, "a", 10);
    let process = run.id("d");
    let step = run.step(
        0.0,
        Event::SpawnFailed {
            process,
            error: "no such file".into(),
        },
    );
    assert_eq!(
        step.stopping(),
        Some(&StopReason::SpawnFailed {
            process: "d".into(),
            error: "no such file".into()
        })
    );
    assert!(step.says("stopping: cannot start d: no such file"));
    // A fresh look before the first wave.
    assert!(step.checks());
    assert_eq!(run.check(0.0).terms(), ["a"]);
    let outcome = run.exit(0.1, "a", TERMED).outcome().cloned().unwrap();
    assert!(outcome.processes[run.id("d")].failed);
    assert!(!outcome.processes[run.id("b")].failed, "never started");
}

// ---- The end of the run ---------------------------------------------------------------------

#[test]
fn the_run_ends_at_its_duration() {
    let text = "[pipeline]\nprefix = \"t_\"\nduration_s = 5.0\n[processes.a]\nbinary = \"true\"\n";
    let mut run = Run::new(text);
    run.start();
    run.ready(0.0, "a", 10);
    run.beat(3.9, "a", 10);
    assert_eq!(run.beat(4.5, "a", 10).wait(), Some(s(5.0)));
    // The wait ended: the machine looks at the children first.
    assert!(run.tick(5.0).checks());
    let step = run.check(5.0);
    assert_eq!(
        step.stopping(),
        Some(&StopReason::Duration(Duration::from_secs(5)))
    );
    assert!(step.says("stopping: duration of 5.0 s reached"));
    assert_eq!(step.terms(), ["a"]);

    // --duration overrides the file.
    let mut run = Run::with_duration(text, Some(2.0));
    run.start();
    run.ready(0.0, "a", 10);
    run.beat(1.5, "a", 10);
    let step = run.check(2.0);
    assert_eq!(
        step.stopping(),
        Some(&StopReason::Duration(Duration::from_secs(2)))
    );
}

#[test]
fn an_exit_seen_as_the_duration_ends_is_an_exit_at_the_stop_not_a_restart() {
    let mut run = Run::with_duration(ONE, Some(5.0));
    run.start();
    run.ready(0.0, "a", 10);
    run.beat(4.0, "a", 10);
    let step = run.exit(5.0, "a", CRASH);
    assert!(!step.says("restarting"), "{:?}", step.texts());
    assert!(
        step.says("a stopped with exit code 1"),
        "{:?}",
        step.texts()
    );
    let outcome = step.outcome().unwrap();
    assert_eq!(outcome.processes[0].last_ending, Some(CRASH));
    assert!(outcome.stop_order.is_empty(), "nothing was left to stop");
}

const SOURCES: &str = r#"
[pipeline]
prefix = "t_"
heartbeat_timeout_s = 100.0
[processes.camera]
binary = "true"
source = true
[processes.plant]
binary = "true"
source = true
[processes.plant-spare]
binary = "true"
[processes.sink]
binary = "true"
"#;

#[test]
fn the_run_ends_when_every_source_finished() {
    let mut run = Run::new(SOURCES);
    run.start();
    for (name, pid) in [("camera", 1), ("plant", 2), ("plant-spare", 3), ("sink", 4)] {
        run.ready(0.0, name, pid);
    }
    let step = run.exit(1.0, "camera", CLEAN);
    assert!(step.says("camera (pid 1) finished: exit code 0"));
    assert!(step.stopping().is_none(), "the plant still runs");
    let step = run.exit(2.0, "plant", CLEAN);
    assert_eq!(step.stopping(), Some(&StopReason::SourcesFinished));
    assert!(step.says("stopping: every source finished"));
    let mut terms = step.terms();
    terms.sort_unstable();
    assert_eq!(terms, ["plant-spare", "sink"]);
}

#[test]
fn a_source_that_failed_does_not_end_the_run_as_finished() {
    let text = SOURCES.replace(
        "source = true\n[processes.plant]",
        "source = true\nrequired = false\nrestart = \"never\"\n[processes.plant]",
    );
    let mut run = Run::new(&text);
    run.start();
    for (name, pid) in [("camera", 1), ("plant", 2), ("plant-spare", 3), ("sink", 4)] {
        run.ready(0.0, name, pid);
    }
    assert!(run.exit(1.0, "camera", CRASH).stopping().is_none());
    assert!(run.exit(2.0, "plant", CLEAN).stopping().is_none());
}

// ---- The ordered stop -----------------------------------------------------------------------

/// The vision pipeline's shape (the default grace period of 3 s).
use crate::stop_order::tests::PIPELINE;

fn all_ready(run: &mut Run) {
    run.start();
    let names = run.names.clone();
    for (pid, name) in (100..).zip(&names) {
        run.ready(0.0, name, pid);
    }
    for name in &names {
        assert_eq!(run.status(name), Status::Ready, "{name}");
    }
}

fn sorted(mut names: Vec<&str>) -> Vec<&str> {
    names.sort_unstable();
    names
}

#[test]
fn the_stop_goes_sources_first_then_by_stop_after_and_the_recorder_last() {
    let mut run = Run::new(PIPELINE);
    all_ready(&mut run);
    let step = run.step(10.0, Event::StopRequested);
    assert_eq!(step.stopping(), Some(&StopReason::Signal));
    assert!(step.says("stopping: stop requested (signal)"));
    assert!(step.terms().is_empty(), "the first wave waits for a check");
    assert!(step.checks());
    let step = run.check(10.0);
    assert_eq!(sorted(step.terms()), ["camera", "plant"]);
    assert_eq!(run.status("camera"), Status::Stopping);
    // Every other process waits for every source.
    assert!(run.exit(10.1, "camera", TERMED).terms().is_empty());
    let step = run.exit(10.2, "plant", CLEAN);
    assert_eq!(sorted(step.terms()), ["extractor", "logger"]);
    // The tracker waits for the extractor, not for the logger.
    assert!(run.exit(10.3, "logger", TERMED).terms().is_empty());
    assert_eq!(run.exit(10.4, "extractor", TERMED).terms(), ["tracker"]);
    assert_eq!(run.exit(10.5, "tracker", TERMED).terms(), ["tap"]);
    let step = run.exit(10.6, "tap", TERMED);
    assert!(step.notices().is_empty(), "clean exits are not reported");
    let outcome = step.outcome().unwrap();
    let waves: Vec<Vec<&str>> = outcome
        .stop_order
        .iter()
        .map(|w| sorted(w.iter().map(String::as_str).collect()))
        .collect();
    assert_eq!(
        waves,
        [
            vec!["camera", "plant"],
            vec!["extractor", "logger"],
            vec!["tracker"],
            vec!["tap"],
        ]
    );
    assert!(outcome.processes.iter().all(|p| !p.failed));
    // Once finished, the machine stays finished.
    assert_eq!(run.check(11.0).outcome(), Some(outcome));
}

#[test]
fn a_process_that_exited_before_the_stop_is_not_sent_sigterm_nor_holds_up_the_stop() {
    let mut run = Run::new(
        PIPELINE
            .replace(
                "[processes.extractor]\n",
                "[processes.extractor]\nrestart = \"never\"\nrequired = false\n",
            )
            .as_str(),
    );
    all_ready(&mut run);
    run.exit(1.0, "extractor", CRASH);
    run.step(10.0, Event::StopRequested);
    run.check(10.0);
    let step = run.exits(10.1, &[("camera", TERMED), ("plant", TERMED)]);
    assert_eq!(sorted(step.terms()), ["logger", "tracker"]);
}

#[test]
fn the_grace_period_runs_from_each_childs_own_sigterm_then_sigkill() {
    let mut run = Run::new(PIPELINE);
    all_ready(&mut run);
    run.step(10.0, Event::StopRequested);
    let step = run.check(10.0);
    assert_eq!(sorted(step.terms()), ["camera", "plant"]);
    assert_eq!(step.wait(), Some(s(13.0)));
    // The camera leaves; the plant ignores its SIGTERM.
    assert!(run.exit(12.0, "camera", TERMED).terms().is_empty());
    assert!(run.check(12.5).kills().is_empty());
    let step = run.check(13.0);
    assert_eq!(step.kills(), ["plant"]);
    assert!(
        step.says("plant (pid 103) did not stop within the grace period of 3.0 s: SIGKILL"),
        "{:?}",
        step.texts()
    );
    assert_eq!(step.wait(), Some(s(13.0) + REAP_TIMEOUT));
    let step = run.exit(13.25, "plant", KILLED);
    assert!(step.notices().is_empty(), "the SIGKILL was announced");
    assert_eq!(sorted(step.terms()), ["extractor", "logger"]);
    // Their grace runs from their own SIGTERM at 13.25, not from the stop at 10.
    assert_eq!(step.wait(), Some(s(16.25)));
    assert!(run.exit(14.0, "logger", TERMED).terms().is_empty());
    assert!(run.check(16.0).kills().is_empty());
    assert_eq!(run.check(16.25).kills(), ["extractor"]);
}

#[test]
fn an_exit_at_the_stop_other_than_code_0_or_sigterm_is_reported() {
    let mut run = Run::new(PIPELINE);
    all_ready(&mut run);
    run.step(10.0, Event::StopRequested);
    run.check(10.0);
    let step = run.exits(
        10.1,
        &[("camera", Ending::Signal(libc::SIGSEGV)), ("plant", CRASH)],
    );
    assert_eq!(
        step.texts(),
        [
            "camera stopped with signal 11 (SIGSEGV)",
            "plant stopped with exit code 1"
        ]
    );
}

#[test]
fn a_child_not_reaped_after_its_sigkill_is_left_behind() {
    let text =
        "[pipeline]\nprefix = \"t_\"\ngrace_period_s = 1.0\n[processes.a]\nbinary = \"true\"\n";
    let mut run = Run::new(text);
    run.start();
    run.ready(0.0, "a", 10);
    run.step(1.0, Event::StopRequested);
    run.check(1.0);
    let step = run.check(2.0);
    assert_eq!(step.kills(), ["a"]);
    assert_eq!(step.wait(), Some(s(2.0) + REAP_TIMEOUT));
    let step = run.check(4.0);
    assert!(step.says("a (pid 10) was not reaped"), "{:?}", step.texts());
    let outcome = step.outcome().unwrap();
    assert_eq!(outcome.processes[0].last_ending, None);
}

#[test]
fn processes_waiting_or_in_backoff_at_the_stop_are_not_started() {
    let mut run = Run::new(CHAIN);
    run.start();
    run.ready(0.0, "a", 10);
    run.spawned(0.0, "b", 12);
    run.spawned(0.0, "d", 11);
    // b crashes twice: restarted at once, then a backoff; c waits for b and d.
    assert_eq!(run.exit(0.5, "b", CRASH).spawns(), ["b"]);
    run.spawned(0.5, "b", 13);
    let step = run.exit(1.0, "b", CRASH);
    assert_eq!(step.wait(), Some(s(1.5)));
    run.step(1.2, Event::StopRequested);
    let step = run.check(1.2);
    assert_eq!(sorted(step.terms()), ["a", "d"]);
    assert_eq!(run.status("b"), Status::Done);
    assert_eq!(run.status("c"), Status::Done);
    // The backoff's deadline passes: no restart during the stop.
    assert!(run.check(1.6).spawns().is_empty());
    run.exit(1.7, "a", TERMED);
    let outcome = run.exit(1.8, "d", TERMED).outcome().cloned().unwrap();
    assert_eq!(outcome.processes[run.id("b")].last_ending, Some(CRASH));
    assert_eq!(outcome.processes[run.id("c")].last_ending, None);
}

#[test]
fn a_child_spawned_while_the_stop_begins_is_stopped_too() {
    let mut run = Run::new(CHAIN);
    let step = run.start();
    assert_eq!(step.spawns(), ["a", "d"]);
    // A stop request arrives before the answers to the spawns.
    let step = run.step(0.0, Event::StopRequested);
    assert!(step.terms().is_empty());
    assert_eq!(run.spawned(0.0, "a", 10).terms(), ["a"]);
    assert_eq!(run.spawned(0.0, "d", 11).terms(), ["d"]);
    run.exit(0.1, "a", TERMED);
    assert!(run.exit(0.1, "d", TERMED).outcome().is_some());
}

#[test]
fn a_second_stop_request_does_not_restart_the_stop() {
    let mut run = Run::new(PIPELINE);
    all_ready(&mut run);
    run.step(10.0, Event::StopRequested);
    run.check(10.0);
    let step = run.step(11.0, Event::StopRequested);
    assert!(step.stopping().is_none() && step.checks());
    assert!(
        run.check(11.0).terms().is_empty(),
        "the sources got SIGTERM once"
    );
}

#[test]
fn unknown_process_indices_are_ignored() {
    let mut run = Run::new(ONE);
    run.start();
    run.step(
        0.0,
        Event::Checked(Observation {
            heartbeats: vec![(7, 1)],
            exits: vec![(9, CRASH)],
        }),
    );
    run.step(0.0, Event::Spawned { process: 5, pid: 1 });
    assert_eq!(run.status("a"), Status::Starting);
    assert_eq!(run.machine.status(5), None);
}

// ---- Time arithmetic on configurations the supervisor accepts ------------------------------

const HUGE: &str = r#"
[pipeline]
prefix = "t_"
startup_timeout_s = 1e300
heartbeat_timeout_s = 1e300
grace_period_s = 1e300
[processes.a]
binary = "true"
"#;

#[test]
fn a_duration_too_long_to_represent_never_ends_the_run() {
    // `--duration 1e20` passes the command line's check (finite, positive).
    let mut run = Run::with_duration(HUGE, Some(1e20));
    assert_eq!(run.start().wait(), None);
    assert_eq!(
        run.spawned(0.0, "a", 10).wait(),
        None,
        "no startup deadline"
    );
    assert_eq!(run.beat(1.0, "a", 10).wait(), None, "no silence deadline");
    let late = Duration::from_secs(u64::MAX / 2);
    let step = run.step_at(late, Event::Checked(Observation::default()));
    assert!(step.stopping().is_none() && step.kills().is_empty());
    assert_eq!(run.status("a"), Status::Ready);
    // The same in the file.
    let mut run = Run::new(&HUGE.replace("grace_period_s", "duration_s = 1e20\ngrace_period_s"));
    assert_eq!(run.start().wait(), None);
}

#[test]
fn a_grace_period_too_long_to_represent_never_kills() {
    let mut run = Run::new(HUGE);
    run.start();
    run.ready(0.0, "a", 10);
    run.step(1.0, Event::StopRequested);
    assert_eq!(run.check(1.0).wait(), None);
    let late = Duration::from_secs(u64::MAX);
    let step = run.step_at(late, Event::Checked(Observation::default()));
    assert!(step.kills().is_empty());
    assert_eq!(step.wait(), None);
}

#[test]
fn a_backoff_too_long_to_represent_is_never() {
    let mut run = Run::new(&HUGE.replace(
        "binary = \"true\"",
        "binary = \"true\"\ncrash_loop_backoff_s = 1e300\ncrash_loop_backoff_max_s = 1e300",
    ));
    run.start();
    run.spawned(0.0, "a", 9);
    assert_eq!(
        run.exit(0.5, "a", CRASH).spawns(),
        ["a"],
        "the first at once"
    );
    run.spawned(0.5, "a", 10);
    let step = run.exit(1.0, "a", CRASH);
    assert!(
        step.says("a (pid 10) ended: exit code 1; restart 2 of 3 never comes"),
        "{:?}",
        step.texts()
    );
    assert_eq!(step.wait(), None);
    let late = Duration::from_secs(u64::MAX);
    assert!(run
        .step_at(late, Event::Checked(Observation::default()))
        .spawns()
        .is_empty());
    assert_eq!(run.status("a"), Status::Backoff);
}

#[test]
fn a_backoff_past_the_end_of_time_is_never() {
    // The backoff fits in a Duration, but not added to the time of the exit.
    let mut run = Run::new(&HUGE.replace(
        "binary = \"true\"",
        "binary = \"true\"\ncrash_loop_backoff_s = 1e19\ncrash_loop_backoff_max_s = 1e19\ncrash_loop_window_s = 1e300",
    ));
    run.start();
    run.spawned(0.0, "a", 9);
    assert_eq!(
        run.exit(0.0, "a", CRASH).spawns(),
        ["a"],
        "the first at once"
    );
    run.spawned(0.0, "a", 10);
    let exit = Event::Checked(Observation {
        heartbeats: Vec::new(),
        exits: vec![(0, CRASH)],
    });
    let step = run.step_at(Duration::from_secs(u64::MAX - 10), exit);
    assert!(
        step.says("restarting in 10000000000000000000.00 s"),
        "{:?}",
        step.texts()
    );
    assert_eq!(step.wait(), None);
    assert_eq!(run.status("a"), Status::Backoff);
}

#[test]
fn a_backoff_that_doubles_past_representable_is_never() {
    // 1e9 s doubled 34 times fits (1.7e19 s); the 35th doubling does not.
    let mut run = Run::new(&HUGE.replace(
        "binary = \"true\"",
        "binary = \"true\"\ncrash_loop_backoff_s = 1e9\ncrash_loop_backoff_max_s = 1e300\ncrash_loop_window_s = 1e300\nrestart_limit = 100",
    ));
    run.start();
    let exit = || {
        Event::Checked(Observation {
            heartbeats: Vec::new(),
            exits: vec![(0, CRASH)],
        })
    };
    // The first exit of the loop is restarted at once.
    run.step(0.0, Event::Spawned { process: 0, pid: 9 });
    assert_eq!(run.step(0.0, exit()).spawns(), ["a"]);
    // Every child exits at time 0 (nothing in the machine needs time to be monotonic), so
    // that only the doubling can overflow, not the deadline.
    for restarts in 0..35u32 {
        run.step(
            0.0,
            Event::Spawned {
                process: 0,
                pid: 10 + restarts,
            },
        );
        let step = run.step(0.0, exit());
        let deadline = step.wait().unwrap();
        assert_eq!(deadline, Duration::from_secs(1_000_000_000 << restarts));
        // Restart at the deadline.
        assert_eq!(
            run.step_at(deadline, Event::Checked(Observation::default()))
                .spawns(),
            ["a"]
        );
    }
    run.step(
        0.0,
        Event::Spawned {
            process: 0,
            pid: 99,
        },
    );
    let step = run.step(0.0, exit());
    assert!(
        step.says("restart 37 of 100 never comes"),
        "{:?}",
        step.texts()
    );
    assert_eq!(step.wait(), None);
}

#[test]
fn a_zero_backoff_restarts_at_once_after_thousands_of_restarts() {
    // 0 * 2^n is NaN once 2^n overflows (n >= 1024); from_secs_f64(NaN) panics.
    let mut run = Run::new(
        "[pipeline]\nprefix = \"t_\"\n[processes.a]\nbinary = \"true\"\nrestart = \"always\"\ncrash_loop_backoff_s = 0.0\nrestart_limit = 3000\n",
    );
    run.start();
    let mut t = 0.0;
    for pid in 0..2000 {
        run.spawned(t, "a", pid);
        t += 0.001;
        let step = run.exit(t, "a", CLEAN);
        assert_eq!(step.spawns(), ["a"], "restart {pid}");
    }
    run.spawned(t, "a", 5000);
    assert_eq!(run.machine.restarts(0), 2000);
}
