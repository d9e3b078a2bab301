//! What the task did, as the supervisor sees it on `control/command` and `plant/state`, and
//! the verdict of `pipeline.require_held`: the object must be held at the end of the run and
//! never dropped. A failed verdict says when and why ("object slipped at t = 7.310 s: contact
//! 2 sliding").
//!
//! The plant's own record in `plant/state` (its first slip time, its largest displacement in
//! the hand) is exact even if the supervisor's subscriber missed some states; the reason is
//! taken from the first state the supervisor saw in that condition.

use ipc_types::{CommandStatus, ControlCommand, ObjectStatus, PlantState, TaskPhase};

/// A moment the grasp was not held, and why.
#[derive(Debug, Clone, PartialEq)]
pub struct Incident {
    /// Simulated (or hardware) time, s.
    pub time_s: f64,
    /// What the plant state showed then, e.g. "contact 2 sliding".
    pub reason: String,
}

/// The task as the supervisor saw it.
#[derive(Debug, Clone, Default)]
pub struct TaskReport {
    /// Task phases reached, in order of first appearance.
    pub phases: Vec<TaskPhase>,
    /// The plant reported the object held at least once.
    pub held: bool,
    /// The object's status in the last plant state seen.
    pub final_status: Option<ObjectStatus>,
    /// The first time the grasp was not held after it was made (slipping or dropped).
    pub first_slip: Option<Incident>,
    /// The first time the object was dropped.
    pub dropped: Option<Incident>,
    /// Largest displacement (m) and rotation (rad) of the object in the hand, the plant's
    /// record.
    pub max_displacement: (f64, f64),
    /// Regrasp steps the controller reported completed (its last command).
    pub completed_steps: u32,
    /// The controller's command was in its safe state at least once.
    pub safe_commands: bool,
    /// Times the controller's command went to Hold (its inputs went stale for a moment).
    pub holds: u32,
    /// The status of the controller's last command.
    last_status: u32,
    /// Last end-to-end latency plant/state -> control/command seen, ns.
    pub last_command_latency_ns: Option<u64>,
}

/// Why the reported grasp is not held in `state`, from what the plant says of its contacts
/// and of the object's motion in the hand.
fn reason(state: &PlantState, status: ObjectStatus) -> String {
    let n = (state.num_fingers as usize).min(state.fingers.len());
    let sliding: Vec<String> = (0..n)
        .filter(|&i| state.fingers[i].sliding == 1)
        .map(|i| i.to_string())
        .collect();
    let loaded = state.fingers[..n]
        .iter()
        .filter(|f| f.in_contact == 1)
        .count();
    let moved = format!(
        "moved {:.2} mm and turned {:.2} deg in the hand",
        state.max_displacement_m * 1e3,
        state.max_rotation_rad.to_degrees()
    );
    match (status, sliding.len()) {
        (ObjectStatus::Dropped, _) if loaded == 0 => format!("no finger touches it ({moved})"),
        (_, 0) => moved,
        (_, 1) => format!("contact {} sliding ({moved})", sliding[0]),
        _ => format!("contacts {} sliding ({moved})", sliding.join(", ")),
    }
}

impl TaskReport {
    pub(crate) fn observe_command(&mut self, command: &ControlCommand) {
        if let Some(phase) = TaskPhase::from_wire(command.phase) {
            if !self.phases.contains(&phase) {
                self.phases.push(phase);
            }
        }
        if command.status == CommandStatus::Safe.to_wire() {
            self.safe_commands = true;
        }
        if command.status == CommandStatus::Hold.to_wire() && self.last_status != command.status {
            self.holds += 1;
        }
        self.last_status = command.status;
        self.completed_steps = command.completed_steps;
        self.last_command_latency_ns = Some(
            command
                .header
                .stamp_ns
                .saturating_sub(command.header.origin_stamp_ns),
        );
    }

    pub(crate) fn observe_state(&mut self, state: &PlantState) {
        let Some(status) = ObjectStatus::from_wire(state.object_status) else {
            return;
        };
        self.final_status = Some(status);
        self.max_displacement = (state.max_displacement_m, state.max_rotation_rad);
        let now_s = state.sim_time_ns as f64 * 1e-9;
        match status {
            ObjectStatus::Held => self.held = true,
            ObjectStatus::Free => {}
            ObjectStatus::Slipping | ObjectStatus::Dropped => {
                if self.first_slip.is_none() {
                    let time_s = if state.first_slip_ns > 0 {
                        state.first_slip_ns as f64 * 1e-9
                    } else {
                        now_s
                    };
                    self.first_slip = Some(Incident {
                        time_s,
                        reason: reason(state, status),
                    });
                }
                if status == ObjectStatus::Dropped && self.dropped.is_none() {
                    self.dropped = Some(Incident {
                        time_s: now_s,
                        reason: reason(state, status),
                    });
                }
            }
        }
    }

    /// `require_held`'s verdict: `Ok` when the object was held at the end and never dropped,
    /// else what went wrong.
    pub fn held_verdict(&self) -> Result<(), String> {
        if let Some(d) = &self.dropped {
            return Err(format!(
                "object dropped at t = {:.3} s: {}",
                d.time_s, d.reason
            ));
        }
        match self.final_status {
            Some(ObjectStatus::Held) => Ok(()),
            Some(ObjectStatus::Slipping) => Err(match &self.first_slip {
                Some(s) => format!(
                    "object slipping at the end; it slipped at t = {:.3} s: {}",
                    s.time_s, s.reason
                ),
                None => "object slipping at the end".into(),
            }),
            Some(ObjectStatus::Free) if !self.held => {
                Err("the object was never grasped (still on its support at the end)".into())
            }
            Some(_) => Err("the object was not held at the end".into()),
            None => Err("no plant/state seen: the object was never held".into()),
        }
    }

    /// The summary's lines on the object.
    pub(crate) fn object_line(&self) -> String {
        let (d_m, r_rad) = self.max_displacement;
        let end = match self.final_status {
            Some(s) => s.name(),
            None => "unknown",
        };
        let mut line = format!(
            "object {end} at the end; largest motion in the hand {:.2} mm, {:.2} deg",
            d_m * 1e3,
            r_rad.to_degrees()
        );
        if let Some(s) = &self.first_slip {
            line += &format!("; first not held at t = {:.3} s: {}", s.time_s, s.reason);
        }
        line
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn state(t_s: f64, status: ObjectStatus, sliding: &[usize]) -> PlantState {
        let mut s = PlantState {
            sim_time_ns: (t_s * 1e9) as u64,
            num_fingers: 3,
            object_status: status.to_wire(),
            max_displacement_m: 2e-4,
            ..PlantState::default()
        };
        for (i, f) in s.fingers[..3].iter_mut().enumerate() {
            f.in_contact = 1;
            f.sliding = u32::from(sliding.contains(&i));
        }
        s
    }

    #[test]
    fn held_at_the_end_and_never_dropped_passes_and_each_failure_says_when_and_why() {
        let mut task = TaskReport::default();
        assert!(task.held_verdict().is_err(), "nothing seen");
        task.observe_state(&state(1.0, ObjectStatus::Free, &[]));
        let never = task.held_verdict().expect_err("never grasped");
        assert!(never.contains("never grasped"), "{never}");
        task.observe_state(&state(2.0, ObjectStatus::Held, &[]));
        assert_eq!(task.held_verdict(), Ok(()));
        // A slip that recovers: held at the end passes, and the summary names the slip.
        let mut slip = state(7.31, ObjectStatus::Slipping, &[2]);
        slip.first_slip_ns = 7_310_000_000;
        task.observe_state(&slip);
        let why = task.held_verdict().expect_err("slipping");
        assert!(
            why.contains("t = 7.310 s") && why.contains("contact 2 sliding"),
            "{why}"
        );
        task.observe_state(&state(8.0, ObjectStatus::Held, &[]));
        assert_eq!(task.held_verdict(), Ok(()));
        assert!(task.object_line().contains("contact 2 sliding"));
        // Dropped is final for the verdict, even if a later state said held.
        let mut gone = state(9.0, ObjectStatus::Dropped, &[]);
        for f in &mut gone.fingers {
            f.in_contact = 0;
        }
        task.observe_state(&gone);
        task.observe_state(&state(9.5, ObjectStatus::Held, &[]));
        let dropped = task.held_verdict().expect_err("dropped");
        assert!(
            dropped.contains("dropped at t = 9.000 s") && dropped.contains("no finger touches"),
            "{dropped}"
        );
    }

    #[test]
    fn each_run_of_hold_commands_counts_once_and_a_safe_one_is_seen() {
        let mut task = TaskReport::default();
        for status in [
            CommandStatus::Ok,
            CommandStatus::Hold,
            CommandStatus::Hold,
            CommandStatus::Ok,
            CommandStatus::Hold,
        ] {
            task.observe_command(&ControlCommand {
                status: status.to_wire(),
                ..ControlCommand::default()
            });
        }
        assert_eq!(task.holds, 2);
        assert!(!task.safe_commands);
        task.observe_command(&ControlCommand {
            status: CommandStatus::Safe.to_wire(),
            ..ControlCommand::default()
        });
        assert_eq!(task.holds, 2);
        assert!(task.safe_commands);
    }
}
