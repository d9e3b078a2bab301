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

/// One line per service under `prefix`.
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
    let _ = writeln!(out, "{:<28} {:>6}  payload", "service", "nodes");
    for s in pubsub {
        let _ = writeln!(out, "{:<28} {:>6}  {}", s.name, s.nodes, s.payload_type);
    }
    Ok(out)
}

fn inspector(prefix: &str) -> Result<Transport, TransportError> {
    Transport::open(&format!("dexpipe-inspect-{}", std::process::id()), prefix)
}

/// Prints one line per message of `service` until `count` messages (or a signal).
pub fn echo(prefix: &str, service: &str, count: Option<u64>) -> Result<(), InspectError> {
    let transport = inspector(prefix)?;
    let mut seen = 0u64;
    let mut print = |line: String| {
        println!("{line}");
        seen += 1;
        count.is_some_and(|c| seen >= c)
    };
    macro_rules! echo_typed {
        ($sub:expr, $describe:expr) => {{
            let sub = $sub;
            while transport.sleep(Duration::from_millis(5)) {
                let mut done = false;
                while let Some(m) = sub.receive() {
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
            while transport.sleep(Duration::from_millis(5)) {
                if let Some(frame) = sub.receive() {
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
                "seq {} contour {} {} {} points {:?}",
                m.header.seq,
                m.contour_seq,
                TrackMethod::from_wire(m.method).map_or("?", |s| s.name()),
                TrackStatus::from_wire(m.status).map_or("?", |s| s.name()),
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
    let transport = inspector(prefix)?;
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
