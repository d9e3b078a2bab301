//! Contact control closed over IPC through the supervisor: the plant simulator and the
//! contact controller at 1 kHz in real time (thesis ch. 4 example, 3 fingers, f_c^d = 5 N).

use std::time::{Duration, Instant};

use dexpipe_runtime::Transport;
use dexpipe_tests::*;
use ipc_types::{CommandStatus, ControlCommand, ControlMode, PlantState, PlantStatus};

const RUN_TIMEOUT: Duration = Duration::from_secs(30);
const FORCE_SETPOINT_N: f64 = 5.0;

fn config(name: &str, with_tap: bool) -> String {
    let mut text = format!(
        r#"
[pipeline]
name = "{name}"
grace_period_s = 3.0
heartbeat_timeout_s = 1.5

[hand]
fingers = 3

[processes.plant-simulator]
binary = "plant-simulator"
source = true
restart = "on-failure"
crash_loop_backoff_s = 0.5
{tap_dep}
[processes.plant-simulator.settings]
realtime = true
speedup = 1.0
lift = false
[processes.plant-simulator.settings.camera]
approach_s = 0.2

[processes.contact-controller]
binary = "contact-controller"
depends_on = ["plant-simulator"]
[processes.contact-controller.settings]
force_setpoint_n = {FORCE_SETPOINT_N}
stale_limit_periods = 3
# The thesis's force regulation against a fixed surface: no grip stiffness on top.
grip = {{ stiffness_n_per_m = 0.0, damping_ns_per_m = 0.0 }}
"#,
        tap_dep = if with_tap {
            "depends_on = [\"rerun-tap\"]"
        } else {
            ""
        },
    );
    if with_tap {
        text.push_str(
            "\n[processes.rerun-tap]\nbinary = \"rerun-tap\"\nrecorder = true\n\
             [processes.rerun-tap.settings]\nimage_rate_hz = 0.0\n",
        );
    }
    text
}

fn wait_ready(sup: &mut Supervisor, name: &str, not_pid: Option<u32>) -> u32 {
    let ready = format!("{name} is ready (pid ");
    let line = sup.wait_for_line(Duration::from_secs(20), |l| {
        l.contains(&ready) && ready_pid(l).is_some_and(|p| Some(p) != not_pid)
    });
    ready_pid(&line).expect("pid")
}

fn regulated(state: &PlantState) -> bool {
    state.num_fingers == 3
        && state.fingers[..3].iter().all(|f| {
            f.in_contact == 1 && (f.force_n - FORCE_SETPOINT_N).abs() <= 0.03 * FORCE_SETPOINT_N
        })
}

/// Waits until `window` consecutive plant states have every finger's force within 3 % of the
/// set-point; returns the last of them.
fn wait_regulated(states: &dexpipe_runtime::Subscriber<PlantState>, window: usize) -> PlantState {
    let mut run = 0usize;
    let mut last = None;
    wait_until(
        Duration::from_secs(15),
        "every finger's force to settle at the set-point",
        || {
            while let Some(s) = states.receive() {
                if regulated(&s) {
                    run += 1;
                    last = Some(*s);
                } else {
                    run = 0;
                }
            }
            run >= window
        },
    );
    last.expect("a regulated state")
}

fn start(scratch: &Scratch, prefix: &str, name: &str, with_tap: bool) -> Supervisor {
    start_holding(scratch, prefix, name, with_tap, 0)
}

/// `start` with the controller's `hold_periods`.
fn start_holding(
    scratch: &Scratch,
    prefix: &str,
    name: &str,
    with_tap: bool,
    hold_periods: u32,
) -> Supervisor {
    let text = config(name, with_tap).replace(
        "stale_limit_periods = 3\n",
        &format!("stale_limit_periods = 3\nhold_periods = {hold_periods}\n"),
    );
    let cfg = scratch.write("run.toml", &text);
    let logs = scratch.path.join("logs");
    let rrd = scratch.path.join("run.rrd");
    let mut args = vec![
        "run".to_string(),
        cfg.display().to_string(),
        "--prefix".into(),
        prefix.to_string(),
        "--duration".into(),
        "60".into(),
        "--log-dir".into(),
        logs.display().to_string(),
    ];
    if with_tap {
        args.push("--record".into());
        args.push(rrd.display().to_string());
    }
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    Supervisor::start(&args)
}

fn stop(mut sup: Supervisor, prefix: &str) {
    sup.signal(libc::SIGINT);
    assert_eq!(sup.wait_exit(RUN_TIMEOUT), 0, "{}", sup.output());
    assert!(
        !sup.output()
            .contains("did not stop within the grace period"),
        "{}",
        sup.output()
    );
    assert!(
        leftovers(prefix).is_empty(),
        "left: {:?}",
        leftovers(prefix)
    );
}

#[test]
fn fingers_make_contact_and_regulate_the_force_over_ipc() {
    let _serial = serial();
    let scratch = Scratch::new("contact_reg");
    let prefix = unique_prefix("contact_reg");
    let mut sup = start(&scratch, &prefix, "contact-regulate", false);
    wait_ready(&mut sup, "contact-controller", None);
    {
        let probe = Transport::open("test-probe", &prefix).expect("probe");
        let states = probe.subscriber::<PlantState>().expect("states");
        let commands = probe.subscriber::<ControlCommand>().expect("commands");
        // 500 consecutive states (0.5 s at 1 kHz) within 3 % of 5 N on every finger.
        let last = wait_regulated(&states, 500);
        assert_eq!(last.status, PlantStatus::Ok.to_wire());
        assert_eq!(last.rejected_commands, 0);
        // The controller is in force control (q = 1) on every finger, holding.
        let mut seen = None;
        wait_until(Duration::from_secs(2), "a command", || {
            seen = commands.latest().map(|c| *c);
            seen.is_some()
        });
        let c = seen.expect("command");
        assert_eq!(c.status, CommandStatus::Ok.to_wire());
        assert_eq!(c.phase, ipc_types::TaskPhase::Hold.to_wire(), "{c:?}");
        assert!(
            c.fingers[..3]
                .iter()
                .all(|f| f.mode == ControlMode::Force.to_wire()),
            "{c:?}"
        );
    }
    stop(sup, &prefix);
}

#[test]
fn sigkilled_plant_makes_the_controller_safe_within_3_periods_and_it_resumes() {
    let _serial = serial();
    let scratch = Scratch::new("contact_kill");
    let prefix = unique_prefix("contact_kill");
    let mut sup = start(&scratch, &prefix, "contact-kill", false);
    let plant_pid = wait_ready(&mut sup, "plant-simulator", None);
    wait_ready(&mut sup, "contact-controller", None);
    let probe = Transport::open("test-probe", &prefix).expect("probe");
    let states = probe.subscriber::<PlantState>().expect("states");
    let commands = probe.subscriber::<ControlCommand>().expect("commands");
    let health = probe
        .health_subscriber("contact-controller")
        .expect("health");
    wait_regulated(&states, 200);
    while commands.receive().is_some() {}
    send_signal(plant_pid, libc::SIGKILL);
    // Every command after the kill: find the first safe one and count the commands that
    // answer the same (last) plant state before it.
    let mut after: Vec<ControlCommand> = Vec::new();
    wait_until(Duration::from_secs(3), "a safe command", || {
        while let Some(c) = commands.receive() {
            after.push(*c);
        }
        after
            .iter()
            .any(|c| c.status == CommandStatus::Safe.to_wire())
    });
    let first_safe = after
        .iter()
        .position(|c| c.status == CommandStatus::Safe.to_wire())
        .expect("safe");
    let safe = after[first_safe];
    let last_seq = safe.state_seq;
    let same_state: Vec<&ControlCommand> = after[..first_safe]
        .iter()
        .filter(|c| c.state_seq == last_seq)
        .collect();
    assert!(
        !same_state.is_empty(),
        "the last plant state ({last_seq}) was answered before the kill was seen"
    );
    // The first of them answers the state; the next ones are periods without a state.
    let periods_without_state = same_state.len();
    assert!(
        periods_without_state <= 3,
        "safe only after {periods_without_state} commands on the last state {last_seq}"
    );
    // The bound is in control periods (the controller's own clock), not in wall-clock time,
    // which a loaded machine stretches; the delay is printed for the record.
    let answer = same_state[0];
    let delay_ns = safe.header.stamp_ns - answer.header.origin_stamp_ns;
    eprintln!(
        "safe command {periods_without_state} periods and {:.2} ms after the last plant state",
        delay_ns as f64 / 1e6
    );
    assert!(safe.fingers[..3]
        .iter()
        .all(|f| f.actuator_force_n == 0.0 && f.mode == ControlMode::Off.to_wire()));
    // The controller reports Fault while safe.
    wait_until(
        Duration::from_secs(2),
        "the controller's Fault heartbeat",
        || {
            let mut fault = false;
            while let Some(h) = health.receive() {
                fault |= h.state == ipc_types::ProcessState::Fault.to_wire();
            }
            fault
        },
    );
    // The supervisor restarts the plant; the controller resumes.
    let new_pid = wait_ready(&mut sup, "plant-simulator", Some(plant_pid));
    assert_ne!(new_pid, plant_pid);
    wait_until(Duration::from_secs(5), "an Ok command again", || {
        let mut ok = false;
        while let Some(c) = commands.receive() {
            ok |= c.status == CommandStatus::Ok.to_wire();
        }
        ok
    });
    wait_regulated(&states, 200);
    drop(health);
    drop(commands);
    drop(states);
    drop(probe);
    stop(sup, &prefix);
    assert!(!process_alive(plant_pid));
    assert!(!process_alive(new_pid));
}

/// Regulates with `hold_periods`, then SIGSTOPs the plant until the controller has sent 30
/// commands that are not Ok (holds or safe ones), SIGCONTs it and returns every command from
/// the stop until 300 Ok ones after it.
fn stall_the_plant(test: &str, hold_periods: u32) -> Vec<ControlCommand> {
    let scratch = Scratch::new(test);
    let prefix = unique_prefix(test);
    let mut sup = start_holding(&scratch, &prefix, test, false, hold_periods);
    let plant_pid = wait_ready(&mut sup, "plant-simulator", None);
    wait_ready(&mut sup, "contact-controller", None);
    let probe = Transport::open("test-probe", &prefix).expect("probe");
    let states = probe.subscriber::<PlantState>().expect("states");
    let commands = probe.subscriber::<ControlCommand>().expect("commands");
    wait_regulated(&states, 200);
    while commands.receive().is_some() {}
    send_signal(plant_pid, libc::SIGSTOP);
    let mut seen: Vec<ControlCommand> = Vec::new();
    let not_ok = |c: &ControlCommand| c.status != CommandStatus::Ok.to_wire();
    wait_until(
        Duration::from_secs(5),
        "30 commands without a plant",
        || {
            while let Some(c) = commands.receive() {
                seen.push(*c);
            }
            seen.iter().filter(|c| not_ok(c)).count() >= 30
        },
    );
    send_signal(plant_pid, libc::SIGCONT);
    let stalled = seen.len();
    wait_until(Duration::from_secs(10), "300 Ok commands again", || {
        while let Some(c) = commands.receive() {
            seen.push(*c);
        }
        seen[stalled..]
            .iter()
            .filter(|c| c.status == CommandStatus::Ok.to_wire())
            .count()
            >= 300
    });
    drop((commands, states, probe));
    stop(sup, &prefix);
    seen
}

#[test]
fn a_stalled_plant_is_ridden_out_by_the_hold_and_without_it_the_hand_closes_again() {
    let _serial = serial();
    let has = |seen: &[ControlCommand], status: CommandStatus| {
        seen.iter().any(|c| c.status == status.to_wire())
    };
    let closes = |seen: &[ControlCommand]| {
        seen.iter()
            .any(|c| c.phase == ipc_types::TaskPhase::Close.to_wire())
    };
    // Holding for 2 s (far longer than the stall): the last command again, never the safe
    // one, and the task goes on in Hold, every finger in force mode.
    let held = stall_the_plant("contact_hold", 2000);
    assert!(has(&held, CommandStatus::Hold), "no hold");
    assert!(!has(&held, CommandStatus::Safe), "went safe");
    assert!(!closes(&held), "closed again after a hold");
    let resumed: Vec<&ControlCommand> = held
        .iter()
        .skip_while(|c| c.status == CommandStatus::Ok.to_wire())
        .filter(|c| c.status == CommandStatus::Ok.to_wire())
        .collect();
    assert!(resumed.iter().all(|c| {
        c.phase == ipc_types::TaskPhase::Hold.to_wire()
            && c.fingers[..3]
                .iter()
                .all(|f| f.mode == ControlMode::Force.to_wire())
    }));
    // The flip: no hold. The same stall is the safe state, and the hand closes again.
    let safe = stall_the_plant("contact_no_hold", 0);
    assert!(
        !has(&safe, CommandStatus::Hold),
        "held without hold_periods"
    );
    assert!(has(&safe, CommandStatus::Safe), "no safe command");
    assert!(closes(&safe), "did not close again after the safe state");
}

#[test]
fn nan_commands_are_rejected_counted_and_the_last_valid_one_kept() {
    let _serial = serial();
    let scratch = Scratch::new("contact_nan");
    let prefix = unique_prefix("contact_nan");
    let mut sup = start(&scratch, &prefix, "contact-nan", false);
    wait_ready(&mut sup, "contact-controller", None);
    let probe = Transport::open("test-probe", &prefix).expect("probe");
    let states = probe.subscriber::<PlantState>().expect("states");
    let plant_health = probe.health_subscriber("plant-simulator").expect("health");
    let mut bad = probe.publisher::<ControlCommand>().expect("publisher");
    wait_regulated(&states, 200);
    const NAN_COMMANDS: u32 = 40;
    const WRONG_COUNT: u32 = 10;
    let started = Instant::now();
    for i in 0..NAN_COMMANDS + WRONG_COUNT {
        let nan = i < NAN_COMMANDS;
        bad.publish(None, |m: &mut ControlCommand| {
            m.status = CommandStatus::Ok.to_wire();
            m.phase = ipc_types::TaskPhase::Hold.to_wire();
            // A NaN force (dropped as invalid), or a finite command for 2 of the 3 fingers
            // (valid on the wire, rejected by the plant).
            m.num_fingers = if nan { 3 } else { 2 };
            for f in &mut m.fingers[..m.num_fingers as usize] {
                f.actuator_force_n = if nan { f64::NAN } else { 1e3 };
                f.mode = ControlMode::Force.to_wire();
            }
        })
        .expect("publish");
        // Spread them over a few periods; a burst would be dropped by the 256-deep buffer.
        if i % 5 == 4 {
            std::thread::sleep(Duration::from_millis(1));
        }
    }
    let total = u64::from(NAN_COMMANDS + WRONG_COUNT);
    let mut rejected = 0u64;
    let mut all_regulated = true;
    let mut after = 0usize;
    wait_until(
        Duration::from_secs(5),
        "the plant to count every rejection",
        || {
            while let Some(s) = states.receive() {
                rejected = rejected.max(u64::from(s.rejected_commands));
                // Throughout, the fingers stay regulated: the bad commands never took effect.
                all_regulated &= s.fingers[..3]
                    .iter()
                    .all(|f| (f.force_n - FORCE_SETPOINT_N).abs() <= 0.05 * FORCE_SETPOINT_N);
                if rejected >= total {
                    after += 1;
                }
            }
            after >= 100
        },
    );
    eprintln!("{rejected} rejected within {:?}", started.elapsed());
    assert_eq!(rejected, total);
    assert!(all_regulated, "a rejected command disturbed the force");
    let last = wait_regulated(&states, 100);
    assert_eq!(u64::from(last.rejected_commands), total);
    assert_eq!(last.status, PlantStatus::Ok.to_wire());
    let expect = format!("rejected_commands = {total}");
    wait_until(
        Duration::from_secs(2),
        "the plant's heartbeat to report it",
        || {
            let mut found = false;
            while let Some(h) = plant_health.receive() {
                found |= h.status().contains(&expect) && h.invalid_in == u64::from(NAN_COMMANDS);
            }
            found
        },
    );
    drop(bad);
    drop(plant_health);
    drop(states);
    drop(probe);
    stop(sup, &prefix);
}
