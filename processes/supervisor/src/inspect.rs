//! `dexpipe topics`, `dexpipe echo` and `dexpipe status`: looking into a running pipeline.

use std::time::{Duration, Instant};

use dexpipe_runtime::*;
use ipc_types::*;

/// Why an inspection failed.
#[derive(Debug, thiserror::Error)]
pub enum InspectError {
    /// The transport failed.
    #[error(transparent)]
    Transport(#[from] TransportError),
    /// The service is not one this build knows.
    #[error("unknown service {0:?}; known: camera/frame, vision/contour, grasp/plan, grasp/tracked, force/setpoint, control/command, plant/state, health/<process>")]
    UnknownService(String),
}

/// One line per service under `prefix`: its nodes, whether it is `local` or `bridged` (a
/// zenoh-bridge exports or imports it), its payload type.
pub fn topics(prefix: &str) -> Result<String, InspectError> {
    use std::fmt::Write as _;
    let services = admin::list_services(prefix)?;
    let mut out = String::new();
    let pubsub: Vec<_> = services
        .iter()
        .filter(|s| s.pattern == "publish-subscribe")
        .collect();
    if pubsub.is_empty() {
        let _ = writeln!(
            out,
            "no services under prefix {prefix:?} (is a pipeline running with this prefix?)"
        );
        return Ok(out);
    }
    let _ = writeln!(
        out,
        "{:<28} {:>6}  {:<7} payload",
        "service", "nodes", "where"
    );
    for s in pubsub {
        let _ = writeln!(
            out,
            "{:<28} {:>6}  {:<7} {}",
            s.name,
            s.nodes,
            origin(s),
            s.payload_type
        );
    }
    Ok(out)
}

/// The node name of the process that bridges streams to other hosts (`zenoh-bridge`).
pub const BRIDGE_NODE: &str = "zenoh-bridge";

/// Where a service's messages come from or go to, as `topics` shows it: `bridged` when a
/// zenoh-bridge has it open (it exports or imports it, `dexpipe/<pipeline>/<stream>` on
/// Zenoh), `local` otherwise.
pub fn origin(service: &admin::ServiceInfo) -> &'static str {
    if service.node_names.iter().any(|n| n == BRIDGE_NODE) {
        "bridged"
    } else {
        "local"
    }
}

/// Runs `inspect` on a node of its own under `prefix` and removes what that left: the node
/// goes when `inspect` returns (a signal ends every wait of an inspection, so SIGINT and
/// SIGTERM come here too), and the prefix's node counter, which iceoryx2 creates with the
/// first node of a prefix and keeps, is removed when this inspection created it and no live
/// node is left under the prefix.
fn with_inspector<T>(
    prefix: &str,
    inspect: impl FnOnce(&Transport) -> Result<T, InspectError>,
) -> Result<T, InspectError> {
    let had_counter = !admin::node_counter_files(prefix).is_empty();
    let transport = Transport::open(&format!("dexpipe-inspect-{}", std::process::id()), prefix)?;
    let result = inspect(&transport);
    drop(transport);
    if !had_counter {
        admin::remove_unused_node_counter(prefix);
    }
    result
}

/// How long `echo` waits for its first message before it says what it waits for.
pub const ECHO_QUIET: Duration = Duration::from_secs(1);

/// What `echo` says on stderr when nothing arrived for [`ECHO_QUIET`]: the service it waits
/// for, how many other nodes have it open (echo's own subscriber has), and which other
/// streams the prefix has.
pub fn waiting_for(prefix: &str, service: &str) -> String {
    let services: Vec<admin::ServiceInfo> = admin::list_services(prefix)
        .unwrap_or_default()
        .into_iter()
        .filter(|s| s.pattern == "publish-subscribe")
        .collect();
    let others_on_it = services
        .iter()
        .find(|s| s.name == service)
        .map_or(0, |s| s.nodes.saturating_sub(1));
    let opened = match others_on_it {
        0 => "no other node has it open".to_string(),
        n => format!("{n} other node(s) have it open, no message yet"),
    };
    let streams: Vec<&str> = services
        .iter()
        .map(|s| s.name.as_str())
        .filter(|s| *s != service)
        .collect();
    let existing = if streams.is_empty() {
        format!(
            "no other stream exists under prefix {prefix:?} (is a pipeline running with this prefix?)"
        )
    } else {
        format!("streams under prefix {prefix:?}: {}", streams.join(", "))
    };
    format!("dexpipe echo: waiting for {service} ({opened}); {existing}")
}

/// Prints one line per message of `service` until `count` messages (or a signal). When nothing
/// arrives for [`ECHO_QUIET`], says on stderr what it waits for ([`waiting_for`]).
pub fn echo(prefix: &str, service: &str, count: Option<u64>) -> Result<(), InspectError> {
    with_inspector(prefix, |transport| {
        echo_on(transport, prefix, service, count)
    })
}

fn echo_on(
    transport: &Transport,
    prefix: &str,
    service: &str,
    count: Option<u64>,
) -> Result<(), InspectError> {
    let mut seen = 0u64;
    let mut print = |line: String| {
        println!("{line}");
        seen += 1;
        count.is_some_and(|c| seen >= c)
    };
    let started = Instant::now();
    let mut told = false;
    // Once, when nothing came for ECHO_QUIET.
    let mut tell_if_quiet = |received: bool| {
        if !received && !told && started.elapsed() >= ECHO_QUIET {
            told = true;
            eprintln!("{}", waiting_for(prefix, service));
        }
    };
    macro_rules! echo_typed {
        ($sub:expr, $describe:expr) => {{
            let sub = $sub;
            let mut received = false;
            while transport.sleep(Duration::from_millis(5)) {
                tell_if_quiet(received);
                let mut done = false;
                while let Some(m) = sub.receive() {
                    received = true;
                    if print($describe(&*m)) {
                        done = true;
                        break;
                    }
                }
                if done {
                    break;
                }
            }
        }};
    }
    match service {
        "camera/frame" => {
            let sub = transport.frame_subscriber()?;
            let mut received = false;
            while transport.sleep(Duration::from_millis(5)) {
                tell_if_quiet(received);
                if let Some(frame) = sub.receive() {
                    received = true;
                    let h = frame.header();
                    let mean = frame.pixels().iter().map(|&p| p as u64).sum::<u64>() as f64
                        / frame.pixels().len().max(1) as f64;
                    if print(format!(
                        "seq {} stamp {} {}x{} stride {} mean grey {:.1}",
                        h.header.seq,
                        h.header.stamp_ns,
                        h.width_px,
                        h.height_px,
                        h.stride_bytes,
                        mean
                    )) {
                        break;
                    }
                }
            }
        }
        "vision/contour" => echo_typed!(transport.subscriber::<Contour>()?, |m: &Contour| format!(
            "seq {} frame {} {} points {} area {:.0} px2 centroid ({:.1}, {:.1})",
            m.header.seq,
            m.source_frame_seq,
            ContourStatus::from_wire(m.status).map_or("?", |s| s.name()),
            m.len,
            m.area_px2,
            m.centroid_px[0],
            m.centroid_px[1]
        )),
        "grasp/plan" => echo_typed!(
            transport.subscriber::<GraspPlan>()?,
            |m: &GraspPlan| format!(
                "seq {} {} contacts {:?} step {}/{} quality {:.4}",
                m.header.seq,
                PlanStatus::from_wire(m.status).map_or("?", |s| s.name()),
                m.contacts[..(m.num_contacts as usize).min(MAX_CONTACTS)]
                    .iter()
                    .map(|c| c.boundary_index)
                    .collect::<Vec<_>>(),
                m.current_step,
                m.num_steps,
                m.quality
            )
        ),
        "grasp/tracked" => echo_typed!(
            transport.subscriber::<TrackedGrasp>()?,
            |m: &TrackedGrasp| format!(
                "seq {} contour {} {} {} {} points {:?}",
                m.header.seq,
                m.contour_seq,
                TrackMethod::from_wire(m.method).map_or("?", |s| s.name()),
                TrackStatus::from_wire(m.status).map_or("?", |s| s.name()),
                GraspType::from_wire(m.grasp_type).map_or("?", |s| s.name()),
                &m.image_points_px[..(m.num_points as usize).min(MAX_CONTACTS)]
            )
        ),
        "force/setpoint" => echo_typed!(
            transport.subscriber::<ForceSetpoint>()?,
            |m: &ForceSetpoint| format!(
                "seq {} {} norm {:.3} N forces {:?} iterations {} solve {} ns",
                m.header.seq,
                AllocationStatus::from_wire(m.status).map_or("?", |s| s.name()),
                m.norm_n,
                &m.forces_n[..(m.num_contacts as usize).min(MAX_CONTACTS)],
                m.iterations,
                m.solve_ns
            )
        ),
        "control/command" => echo_typed!(
            transport.subscriber::<ControlCommand>()?,
            |m: &ControlCommand| format!(
                "seq {} state {} {} {} u_n {:?}",
                m.header.seq,
                m.state_seq,
                TaskPhase::from_wire(m.phase).map_or("?", |s| s.name()),
                CommandStatus::from_wire(m.status).map_or("?", |s| s.name()),
                m.fingers[..(m.num_fingers as usize).min(MAX_FINGERS)]
                    .iter()
                    .map(|f| f.actuator_force_n)
                    .collect::<Vec<_>>()
            )
        ),
        "plant/state" => echo_typed!(
            transport.subscriber::<PlantState>()?,
            |m: &PlantState| format!(
                "seq {} t {:.3} s {} {} x_m {:?} f_n {:?}",
                m.header.seq,
                m.sim_time_ns as f64 / 1e9,
                ObjectStatus::from_wire(m.object_status).map_or("?", |s| s.name()),
                PlantStatus::from_wire(m.status).map_or("?", |s| s.name()),
                m.fingers[..(m.num_fingers as usize).min(MAX_FINGERS)]
                    .iter()
                    .map(|f| f.position_m)
                    .collect::<Vec<_>>(),
                m.fingers[..(m.num_fingers as usize).min(MAX_FINGERS)]
                    .iter()
                    .map(|f| f.force_n)
                    .collect::<Vec<_>>()
            )
        ),
        other => match other.strip_prefix(HEALTH_PREFIX) {
            Some(process) if !process.is_empty() => {
                echo_typed!(transport.health_subscriber(process)?, |m: &Health| {
                    describe_health(m)
                })
            }
            _ => return Err(InspectError::UnknownService(other.to_string())),
        },
    }
    Ok(())
}

fn describe_health(h: &Health) -> String {
    format!(
        "{} pid {} {} in {} out {} invalid {} missed {} overruns {} latency {:.1} us cycle {:.1} us {}",
        h.process_name(),
        h.pid,
        ProcessState::from_wire(h.state).map_or("?", |s| s.name()),
        h.msgs_in,
        h.msgs_out,
        h.invalid_in,
        h.missed_in,
        h.cycle_overruns,
        h.last_latency_ns as f64 / 1e3,
        h.last_cycle_ns as f64 / 1e3,
        h.status()
    )
}

/// The latest heartbeat of every process under `prefix`, waiting up to `wait` for them.
pub fn status(prefix: &str, wait: Duration) -> Result<String, InspectError> {
    let services = admin::list_services(prefix)?;
    let processes: Vec<String> = services
        .iter()
        .filter(|s| s.pattern == "publish-subscribe")
        .filter_map(|s| s.name.strip_prefix(HEALTH_PREFIX).map(str::to_string))
        .collect();
    if processes.is_empty() {
        return Ok(format!(
            "no pipeline is running under prefix {prefix:?} (no health services)\n"
        ));
    }
    with_inspector(prefix, |transport| heartbeats(transport, &processes, wait))
}

fn heartbeats(
    transport: &Transport,
    processes: &[String],
    wait: Duration,
) -> Result<String, InspectError> {
    let subs = processes
        .iter()
        .map(|p| transport.health_subscriber(p))
        .collect::<Result<Vec<_>, _>>()?;
    let mut latest: Vec<Option<Health>> = vec![None; subs.len()];
    let deadline = Instant::now() + wait;
    while Instant::now() < deadline && latest.iter().any(Option::is_none) {
        if !transport.sleep(Duration::from_millis(10)) {
            break;
        }
        for (sub, slot) in subs.iter().zip(latest.iter_mut()) {
            if let Some(h) = sub.latest() {
                *slot = Some(*h);
            }
        }
    }
    let mut out = String::new();
    for (process, health) in processes.iter().zip(latest) {
        match health {
            Some(h) => out.push_str(&describe_health(&h)),
            None => out.push_str(&format!(
                "{process}: no heartbeat within {:.1} s",
                wait.as_secs_f64()
            )),
        }
        out.push('\n');
    }
    Ok(out)
}
