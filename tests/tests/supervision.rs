#![allow(clippy::unwrap_used)]
//! Every path of the supervisor with real processes: a silent child (SIGSTOP) restarted, the
//! startup timeout of a child that never beats, a crash loop restarted at once then backed
//! off (doubling, capped) up to `restart_limit`, `restart = "always"` against `"on-failure"`,
//! `required = false`, a `realtime_priority` applied (and refused without CAP_SYS_NICE), a
//! slow but beating planner that is not killed, and the lockstep plant restarted under its
//! controller. Each waits on conditions with deadlines and leaves nothing in /dev/shm.

use std::path::Path;
use std::time::Duration;

use dexpipe_runtime::Transport;
use dexpipe_tests::*;
use ipc_types::{GraspPlan, Health, PlantState};

const LINE_TIMEOUT: Duration = Duration::from_secs(30);
const RUN_TIMEOUT: Duration = Duration::from_secs(90);

/// A `[processes.<name>]` table of a shell stub: it passes `--check` and otherwise runs
/// `body` (it never beats: it opens no transport).
fn stub(name: &str, body: &str, extra: &str) -> String {
    format!(
        "\n[processes.{name}]\nbinary = \"sh\"\n\
         args = ['-c', 'for a in \"$0\" \"$@\"; do [ \"$a\" = --check ] && exit 0; done; {body}']\n\
         {extra}\n"
    )
}

fn start(scratch: &Scratch, prefix: &str, config: &str) -> Supervisor {
    let cfg = scratch.write("run.toml", config);
    let logs = scratch.path.join("logs");
    Supervisor::start(&[
        "run",
        cfg.to_str().unwrap(),
        "--prefix",
        prefix,
        "--duration",
        "120",
        "--log-dir",
        logs.to_str().unwrap(),
    ])
}

fn wait_ready(sup: &mut Supervisor, name: &str, not_pid: Option<u32>) -> u32 {
    let ready = format!("{name} is ready (pid ");
    let line = sup.wait_for_line(LINE_TIMEOUT, |l| {
        l.contains(&ready) && ready_pid(l).is_some_and(|p| Some(p) != not_pid)
    });
    ready_pid(&line).expect("pid")
}

/// SIGINT, a clean exit, nothing left.
fn stop(mut sup: Supervisor, prefix: &str) -> String {
    sup.signal(libc::SIGINT);
    assert_eq!(sup.wait_exit(RUN_TIMEOUT), 0, "{}", sup.output());
    assert!(
        leftovers(prefix).is_empty(),
        "left: {:?}",
        leftovers(prefix)
    );
    sup.output()
}

/// The start times (ns, wall clock) a stub appended to `path`, one line each.
fn starts_ns(path: &Path) -> Vec<u128> {
    std::fs::read_to_string(path)
        .unwrap_or_default()
        .lines()
        .map(|l| l.trim().parse().expect("a time in ns"))
        .collect()
}

#[test]
fn a_stopped_child_goes_silent_and_is_killed_and_restarted() {
    let _serial = serial();
    let scratch = Scratch::new("silent");
    let prefix = unique_prefix("silent");
    let config = "[pipeline]\nname = \"silent\"\nheartbeat_timeout_s = 1.0\n\
                  [processes.test-sink]\nbinary = \"test-sink\"\ncrash_loop_backoff_s = 0.1\n";
    let mut sup = start(&scratch, &prefix, config);
    let pid = wait_ready(&mut sup, "test-sink", None);
    send_signal(pid, libc::SIGSTOP);
    sup.wait_for_line(LINE_TIMEOUT, |l| {
        l.contains(&format!("test-sink (pid {pid}) silent for")) && l.ends_with("killing it")
    });
    sup.wait_for_line(LINE_TIMEOUT, |l| {
        l.contains(&format!(
            "test-sink (pid {pid}) ended: went silent, signal 9 (SIGKILL); restarting"
        ))
    });
    let new_pid = wait_ready(&mut sup, "test-sink", Some(pid));
    assert_ne!(new_pid, pid);
    assert!(!process_alive(pid), "the stopped child {pid} lives on");
    stop(sup, &prefix);
}

#[test]
fn a_child_that_never_beats_is_killed_at_the_startup_timeout_and_the_run_fails() {
    let _serial = serial();
    let scratch = Scratch::new("startup");
    let prefix = unique_prefix("startup");
    let config = format!(
        "[pipeline]\nname = \"startup\"\nstartup_timeout_s = 0.5\n{}",
        stub(
            "mute",
            "exec sleep 1000",
            "restart_limit = 1\ncrash_loop_backoff_s = 0.1"
        )
    );
    let mut sup = start(&scratch, &prefix, &config);
    // Killed twice (the first run and its one restart), then failed for good: it is
    // required, so the run stops and fails.
    sup.wait_for_line(LINE_TIMEOUT, |l| {
        l.contains("mute (pid ")
            && l.contains(
                "failed: no heartbeat at startup, signal 9 (SIGKILL) (restart limit reached)",
            )
    });
    assert_eq!(sup.wait_exit(RUN_TIMEOUT), 1, "{}", sup.output());
    let out = sup.output();
    assert!(
        out.contains("stopping: required process mute failed"),
        "{out}"
    );
    assert_eq!(
        out.matches("sent no heartbeat within 0.5 s: killing it")
            .count(),
        2,
        "{out}"
    );
    assert!(
        out.contains(
            "ended: no heartbeat at startup, signal 9 (SIGKILL); restarting at once (1 of 1)"
        ),
        "{out}"
    );
    assert!(out.contains("result:   FAILURE"), "{out}");
    assert!(leftovers(&prefix).is_empty(), "{:?}", leftovers(&prefix));
}

#[test]
fn a_crash_loop_is_restarted_at_once_then_backed_off_up_to_the_restart_limit() {
    let _serial = serial();
    let scratch = Scratch::new("crashloop");
    let prefix = unique_prefix("crashloop");
    let starts = scratch.path.join("starts.txt");
    const BASE_S: f64 = 0.2;
    const MAX_S: f64 = 0.4;
    const LIMIT: u32 = 4;
    let config = format!(
        "[pipeline]\nname = \"crashloop\"\n{}",
        stub(
            "crasher",
            &format!("date +%s%N >> {}; exit 1", starts.display()),
            &format!(
                "crash_loop_window_s = 30.0\ncrash_loop_backoff_s = {BASE_S}\n\
                 crash_loop_backoff_max_s = {MAX_S}\nrestart_limit = {LIMIT}\nrequired = true"
            ),
        )
    );
    let mut sup = start(&scratch, &prefix, &config);
    assert_eq!(sup.wait_exit(RUN_TIMEOUT), 1, "{}", sup.output());
    let out = sup.output();
    // What the supervisor decided: at once, then BASE_S, 2 BASE_S, capped at MAX_S, then no
    // more.
    let backoffs = [0.0, BASE_S, 2.0 * BASE_S, MAX_S];
    let first = format!("ended: exit code 1; restarting at once (1 of {LIMIT})");
    assert!(out.contains(&first), "no {first:?} in:\n{out}");
    for (attempt, backoff) in (2..=LIMIT).zip(&backoffs[1..]) {
        let line =
            format!("ended: exit code 1; restarting in {backoff:.2} s ({attempt} of {LIMIT})");
        assert!(out.contains(&line), "no {line:?} in:\n{out}");
    }
    assert!(
        out.contains("failed: exit code 1 (restart limit reached)"),
        "{out}"
    );
    // What it did: 1 + LIMIT starts, each restart no sooner than its backoff after the one
    // before (a lower bound: a loaded machine only makes the gaps longer).
    let starts = starts_ns(&starts);
    assert_eq!(starts.len(), 1 + LIMIT as usize, "{starts:?}\n{out}");
    for (k, (pair, backoff)) in starts.windows(2).zip(backoffs).enumerate() {
        let gap_s = (pair[1] - pair[0]) as f64 / 1e9;
        assert!(
            gap_s >= backoff,
            "restart {} came {gap_s:.3} s after the start before it, within its backoff of {backoff} s",
            k + 1
        );
    }
    assert!(leftovers(&prefix).is_empty(), "{:?}", leftovers(&prefix));
}

#[test]
fn restart_always_restarts_a_clean_exit_and_on_failure_does_not() {
    let _serial = serial();
    let scratch = Scratch::new("always");
    let prefix = unique_prefix("always");
    let always = scratch.path.join("always.txt");
    let once = scratch.path.join("once.txt");
    let config = format!(
        "[pipeline]\nname = \"always\"\n\
         [processes.test-sink]\nbinary = \"test-sink\"\n{}{}",
        stub(
            "always",
            &format!("date +%s%N >> {}; exit 0", always.display()),
            "restart = \"always\"\ncrash_loop_backoff_s = 0.05\nrestart_limit = 2",
        ),
        stub(
            "once",
            &format!("date +%s%N >> {}; exit 0", once.display()),
            "restart = \"on-failure\"\ncrash_loop_backoff_s = 0.05",
        )
    );
    let mut sup = start(&scratch, &prefix, &config);
    sup.wait_for_line(LINE_TIMEOUT, |l| {
        l.contains("always (pid ") && l.contains("finished: exit code 0")
    });
    sup.wait_for_line(LINE_TIMEOUT, |l| {
        l.contains("once (pid ") && l.contains("finished: exit code 0")
    });
    let out = stop(sup, &prefix);
    assert!(
        out.contains("ended: exit code 0; restarting at once (1 of 2)")
            && out.contains("ended: exit code 0; restarting in 0.05 s (2 of 2)"),
        "{out}"
    );
    assert_eq!(starts_ns(&always).len(), 3, "{out}");
    assert_eq!(starts_ns(&once).len(), 1, "{out}");
    // Clean exits fail nothing: the run succeeded.
    assert!(out.contains("result:   success"), "{out}");
}

#[test]
fn an_optional_process_that_fails_does_not_fail_the_run_and_a_required_one_does() {
    let _serial = serial();
    for required in [false, true] {
        let scratch = Scratch::new("optional");
        let prefix = unique_prefix("optional");
        let config = format!(
            "[pipeline]\nname = \"optional\"\n\
             [processes.test-sink]\nbinary = \"test-sink\"\n{}",
            stub(
                "flaky",
                "exit 3",
                &format!("restart = \"never\"\nrequired = {required}"),
            )
        );
        let mut sup = start(&scratch, &prefix, &config);
        sup.wait_for_line(LINE_TIMEOUT, |l| {
            l.contains("flaky (pid ") && l.contains("failed: exit code 3")
        });
        if required {
            assert_eq!(sup.wait_exit(RUN_TIMEOUT), 1, "{}", sup.output());
            let out = sup.output();
            assert!(
                out.contains("stopping: required process flaky failed"),
                "{out}"
            );
            assert!(leftovers(&prefix).is_empty(), "{:?}", leftovers(&prefix));
        } else {
            // The run goes on: the sink keeps beating, the run ends by the stop request and
            // succeeds, the optional process reported failed.
            wait_ready(&mut sup, "test-sink", None);
            let out = stop(sup, &prefix);
            assert!(!out.contains("required process flaky failed"), "{out}");
            assert!(out.contains("(FAILED)"), "{out}");
            assert!(out.contains("result:   success"), "{out}");
        }
    }
}

#[test]
fn a_planning_longer_than_the_heartbeat_timeout_is_not_killed_and_publishes_its_plan() {
    let _serial = serial();
    let scratch = Scratch::new("slowplan");
    let prefix = unique_prefix("slowplan");
    const HEARTBEAT_TIMEOUT_S: f64 = 0.5;
    const N: u32 = 200;
    // The optimised planner plans N = 200 in a fraction of the timeout, so every planning is
    // made 1.5 s longer (the planner's debug-build test delay, on its worker). A planner that
    // planned on the thread that beats would be killed as silent.
    const DELAY_MS: u64 = 1500;
    let config = format!(
        "[pipeline]\nname = \"slowplan\"\nheartbeat_timeout_s = {HEARTBEAT_TIMEOUT_S}\n\
         [processes.test-source]\nbinary = \"test-source\"\nsource = true\n\
         [processes.test-source.settings]\nrate_hz = 10.0\nall_streams = false\ncontours = true\n\
         [processes.grasp-planner]\nbinary = \"grasp-planner\"\ndepends_on = [\"test-source\"]\n\
         restart_limit = 0\nenv = {{ {} = \"{DELAY_MS}\" }}\n\
         [processes.grasp-planner.settings]\nboundary_points = {N}\n",
        grasp_planner_node::TEST_PLANNING_DELAY_ENV
    );
    let mut sup = start(&scratch, &prefix, &config);
    let pid = wait_ready(&mut sup, "grasp-planner", None);
    let probe = Transport::open("test-probe", &prefix).expect("probe");
    let health = probe.health_subscriber("grasp-planner").expect("health");
    let plans = probe.subscriber::<GraspPlan>().expect("plans");
    let mut beats: Vec<Health> = Vec::new();
    let mut plan = None;
    wait_until(PLANNING_TIMEOUT, "the planner's plan", || {
        if let Ok(Some(status)) = sup.child.try_wait() {
            panic!("the run ended ({status}) before a plan");
        }
        while let Some(h) = health.receive() {
            beats.push(*h);
        }
        if let Some(p) = plans.receive() {
            plan = Some(*p);
        }
        plan.is_some()
    });
    let plan = plan.unwrap();
    assert_eq!(plan.num_boundary, N);
    // The first heartbeat with a cycle: the planning's duration (recorded before the plan
    // was published).
    let mut after = None;
    wait_until(
        Duration::from_secs(10),
        "a heartbeat after the plan",
        || {
            while let Some(h) = health.receive() {
                beats.push(*h);
                if h.last_cycle_ns > 0 && after.is_none() {
                    after = Some(*h);
                }
            }
            after.is_some()
        },
    );
    let after = after.unwrap();
    assert!(
        beats.iter().all(|h| h.pid == pid),
        "the planner was restarted:\n{}",
        sup.output()
    );
    assert!(
        beats
            .iter()
            .any(|h| h.status().starts_with("planning on contour")),
        "no heartbeat said it was planning"
    );
    // The planning took longer than the heartbeat timeout: a planner that did not beat
    // meanwhile would have been killed.
    let took_s = after.last_cycle_ns as f64 / 1e9;
    assert!(
        took_s > HEARTBEAT_TIMEOUT_S,
        "the planning took {took_s:.3} s, not longer than the heartbeat timeout: no test"
    );
    drop(plans);
    drop(health);
    drop(probe);
    let out = stop(sup, &prefix);
    assert!(!out.contains("grasp-planner (pid"), "{out}");
}

/// How long the planning at N = 200 may take (a debug build is slow at it).
const PLANNING_TIMEOUT: Duration = Duration::from_secs(300);

#[test]
fn the_lockstep_plant_closes_the_loop_again_after_its_controller_is_killed() {
    let _serial = serial();
    let scratch = Scratch::new("lockstep");
    let prefix = unique_prefix("lockstep");
    let config = "[pipeline]\nname = \"lockstep\"\nheartbeat_timeout_s = 1.5\n\
                  [hand]\nfingers = 3\n\
                  [processes.plant-simulator]\nbinary = \"plant-simulator\"\nsource = true\n\
                  [processes.plant-simulator.settings]\nrealtime = false\nlift = false\n\
                  [processes.contact-controller]\nbinary = \"contact-controller\"\n\
                  depends_on = [\"plant-simulator\"]\ncrash_loop_backoff_s = 0.1\n\
                  [processes.contact-controller.settings]\nforce_setpoint_n = 5.0\n";
    let mut sup = start(&scratch, &prefix, config);
    wait_ready(&mut sup, "plant-simulator", None);
    let controller = wait_ready(&mut sup, "contact-controller", None);
    let probe = Transport::open("test-probe", &prefix).expect("probe");
    let states = probe.subscriber::<PlantState>().expect("states");
    let in_contact = |states: &dexpipe_runtime::Subscriber<PlantState>, what: &str| {
        let mut count = 0;
        wait_until(Duration::from_secs(30), what, || {
            while let Some(s) = states.receive() {
                let touching = s.num_fingers == 3
                    && s.fingers[..3]
                        .iter()
                        .all(|f| f.in_contact == 1 && (f.force_n - 5.0).abs() < 0.5);
                count = if touching { count + 1 } else { 0 };
            }
            count >= 200
        });
    };
    in_contact(&states, "every finger pressing at about 5 N in lockstep");
    send_signal(controller, libc::SIGKILL);
    let restarted = wait_ready(&mut sup, "contact-controller", Some(controller));
    assert_ne!(restarted, controller);
    // The plant went on on its own clock meanwhile; the new controller answers its states
    // and the fingers press at the set-point again.
    let health = probe
        .health_subscriber("contact-controller")
        .expect("health");
    wait_until(
        Duration::from_secs(30),
        "the restarted controller to answer",
        || {
            let mut answered = false;
            while let Some(h) = health.receive() {
                answered |= h.pid == restarted && h.msgs_in > 200 && h.msgs_out > 200;
            }
            answered
        },
    );
    in_contact(&states, "the loop closed again by the restarted controller");
    drop(health);
    drop(states);
    drop(probe);
    let out = stop(sup, &prefix);
    assert!(!out.contains("plant-simulator (pid"), "{out}");
}

/// `realtime_priority`: the child runs under SCHED_FIFO at that priority (a stub prints its
/// own policy with `chrt -p`); a supervisor without CAP_SYS_NICE (dropped with `setpriv`)
/// says the priority was not applied, and the child runs under the normal scheduler.
#[test]
fn a_realtime_priority_is_applied_and_a_refusal_is_reported() {
    let _serial = serial();
    let scratch = Scratch::new("realtime");
    let run = |name: &str, wrapper: &[&str]| -> (String, String) {
        let prefix = unique_prefix(name);
        let policy = scratch.path.join(format!("{name}.txt"));
        let config = scratch.write(
            &format!("{name}.toml"),
            &format!(
                "[pipeline]\nname = \"{name}\"\n\
                 [processes.test-sink]\nbinary = \"test-sink\"\n{}",
                stub(
                    "loop",
                    &format!("chrt -p $$ > {}; exit 0", policy.display()),
                    "restart = \"never\"\nrealtime_priority = 7",
                )
            ),
        );
        let logs = scratch.path.join(format!("{name}-logs"));
        let dexpipe = binary("dexpipe");
        let mut args: Vec<&str> = wrapper.to_vec();
        args.extend([
            dexpipe.to_str().unwrap(),
            "run",
            config.to_str().unwrap(),
            "--prefix",
            &prefix,
            "--duration",
            "2",
            "--log-dir",
            logs.to_str().unwrap(),
        ]);
        let (code, stdout, stderr) = run_to_end(Path::new(args[0]), &args[1..]);
        let output = format!("{stdout}{stderr}");
        assert_eq!(code, 0, "{output}");
        assert!(
            leftovers(&prefix).is_empty(),
            "left: {:?}",
            leftovers(&prefix)
        );
        let policy = std::fs::read_to_string(&policy).unwrap_or_default();
        (policy, output)
    };
    let permitted = std::process::Command::new("chrt")
        .args(["-f", "1", "true"])
        .status()
        .is_ok_and(|s| s.success());
    if permitted {
        let (policy, output) = run("realtime_applied", &["env"]);
        assert!(
            policy.contains("SCHED_FIFO") && policy.contains("priority: 7"),
            "{policy}\n{output}"
        );
        assert!(!output.contains("not applied"), "{output}");
    } else {
        eprintln!("this test process may not use SCHED_FIFO itself: only the refusal is tested");
    }
    let (policy, output) = run(
        "realtime_refused",
        &[
            "setpriv",
            "--bounding-set",
            "-sys_nice",
            "--inh-caps",
            "-sys_nice",
        ],
    );
    assert!(policy.contains("SCHED_OTHER"), "{policy}\n{output}");
    assert!(
        output.contains("loop: realtime_priority 7 not applied"),
        "{output}"
    );
}
