//! The task phase sequencer of DESIGN.md, executed on the plant's evidence: approach,
//! pre-shape onto the planned contacts, close, hold, the planned regrasp moves, release.
//!
//! A regrasp step of finger `f` is staged:
//! - [`MoveStage::Unload`]: `f` bears no load (the allocator re-allocates for the others)
//!   while its force set-point ramps linearly from its value at the stage start to
//!   `touch_force_n` over `unload_s`;
//! - [`MoveStage::Move`]: a jump commands `Place` onto the target with a new pre-shape id
//!   (goal retract); a slide commands `Slide` with a new id and keeps force control at
//!   `touch_force_n`; a slide is complete when the plant reports the id reached and `f` in
//!   contact;
//! - [`MoveStage::Close`] (a jump only): `f` closes at `touch_force_n` on its new axis; complete
//!   once the hysteresis has detected the contact (force mode) and the plant has said it
//!   touches, without a break, for `contact_settle_s`. While the object is held (hold,
//!   regrasp) every contact goal detects contact at the middle of the hysteresis band
//!   ([`ContactDetection::Yielding`]): the others let the object give way to a closing finger;
//! - [`MoveStage::Acknowledge`]: the step counts as completed; `f` still bears no load until the
//!   plan's `current_step` passes it (the planner re-published the new contacts, so the
//!   allocator solves on the new geometry); then the next step starts.
//!
//! No step advances on a timer: only the unload ramp, the hold and the contact's settling
//! are timed (by the `dt` given). A plan that changes under a step (another plan id, or a
//! step that no longer matches) lets the current stage finish where it must (a motion under
//! way, a re-contact), then the fingers close on their current axes and the sequence follows
//! the new plan's `current_step`.

use std::fmt;

use crate::control::{ContactDetection, FingerGoal, Mode};
use crate::MAX_FINGERS;

/// The stage of one regrasp move.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MoveStage {
    /// The moving finger's force ramps down to the touch force; it bears no load.
    Unload,
    /// Its axis moves to the target (lifted for a jump, in contact for a slide).
    Move,
    /// A jump's finger closes on its new axis.
    Close,
    /// The step is complete; waiting for the plan to acknowledge it.
    Acknowledge,
}

/// The task phase.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TaskPhase {
    /// No plant state seen yet.
    Idle,
    /// The camera approaches; fingers stay open.
    Approach,
    /// The fingers' axes move onto the planned contacts, fingers open.
    PreShape,
    /// Fingers close onto their contacts.
    Close,
    /// The object is held.
    Hold,
    /// Executing regrasp move `step`.
    Regrasp {
        /// Index into the plan's sequence.
        step: usize,
        /// Where the move is.
        stage: MoveStage,
    },
    /// Fingers open.
    Release,
    /// The task ended.
    Done,
}

/// Kind of one regrasp move (thesis ch. 1).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MoveKind {
    /// The finger slides to an adjacent point keeping contact.
    Slide,
    /// The finger lifts, moves and re-contacts while the others hold.
    Jump,
}

impl fmt::Display for MoveKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            MoveKind::Slide => "slide",
            MoveKind::Jump => "jump",
        })
    }
}

/// A contact in the object's plane: the point a finger's closing axis passes through and the
/// closing direction.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PlanarContact {
    /// Contact point, object frame, m.
    pub point_m: [f64; 2],
    /// Inward unit normal (the closing direction), object frame.
    pub normal: [f64; 2],
}

/// One regrasp move.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RegraspMove {
    /// Finger that moves.
    pub finger: usize,
    /// Slide or jump.
    pub kind: MoveKind,
    /// The finger's contact after the move.
    pub target: PlanarContact,
}

/// What `grasp/plan` says, reduced to what the sequencer needs.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct PlanInput {
    /// A force-closure grasp is planned (or no plan is required).
    pub grasp_ready: bool,
    /// Names the plan (a different id is a different plan).
    pub plan_id: u64,
    /// The current contact of each finger (entry i is finger i's); fewer entries than
    /// fingers: no pre-shape, the fingers close on their initial axes.
    pub contacts: Vec<PlanarContact>,
    /// The regrasp sequence (empty if none).
    pub moves: Vec<RegraspMove>,
    /// The planner's current step: the steps before it are acknowledged.
    pub current_step: usize,
}

/// Status of `grasp/tracked`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum TrackStatus {
    /// Nothing tracked yet, or the track was lost.
    #[default]
    Lost,
    /// Synthesised on the current view.
    Synthesised,
    /// Translated from the previous view.
    Translated,
}

/// The latest of the streams other than the plant's, as the sequencer reads them.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct SequencerInputs {
    /// From `grasp/plan`.
    pub plan: PlanInput,
    /// From `grasp/tracked`.
    pub tracked: TrackStatus,
    /// From `force/setpoint`: the normal force of each contact, N (`None` = no valid
    /// set-point, use the default).
    pub normal_forces_n: Option<[f64; MAX_FINGERS]>,
    /// The set-point was allocated for the latest plan (its contacts, after a step the
    /// planner acknowledged), not an earlier one.
    pub allocation_for_plan: bool,
}

/// What the plant reports of one finger's axis and contact.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct FingerProgress {
    /// Id of the last commanded pre-shape whose motion is complete (0 before any).
    pub preshape_id: u32,
    /// The axis moves to a commanded pre-shape.
    pub moving: bool,
    /// The finger touches the object.
    pub in_contact: bool,
}

/// The plant's evidence for the sequencer, from the latest `plant/state`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct PlantProgress {
    /// The camera is at the pre-grasp pose.
    pub approach_complete: bool,
    /// Per finger (first `num_fingers` valid).
    pub fingers: [FingerProgress; MAX_FINGERS],
}

/// How a finger's closing axis moves to its pre-shape.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum FingerMotion {
    /// The axis stays where it is.
    #[default]
    Hold,
    /// Lift clear, move the axis to the pre-shape, arrive retracted.
    Place,
    /// Move the axis along the boundary keeping contact.
    Slide,
}

/// The axis command of one finger: repeated every period; a new `preshape_id` starts a new
/// motion.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct AxisCommand {
    /// How the axis moves (`Hold` once the plant reports the pre-shape reached).
    pub motion: FingerMotion,
    /// The pre-shape's id (0: the initial axis).
    pub preshape_id: u32,
    /// The pre-shape (zero for the initial axis).
    pub preshape: PlanarContact,
}

/// One finger's part of the sequencer's output.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FingerTask {
    /// The controller's goal.
    pub goal: FingerGoal,
    /// The axis command.
    pub axis: AxisCommand,
    /// The allocator's forces are to include this finger's contact.
    pub bears_load: bool,
}

/// What the sequencer waits for now (for the heartbeat's text).
#[derive(Debug, Clone, PartialEq)]
pub enum Awaiting {
    /// The camera's approach, a ready plan and a track (those still missing are true).
    Approach {
        /// The camera is not at the pre-grasp pose yet.
        camera: bool,
        /// No ready plan yet.
        plan: bool,
        /// No track yet.
        track: bool,
    },
    /// The plant to report these fingers' pre-shapes reached.
    PreShapes {
        /// `(finger, id)` still moving.
        pending: Vec<(usize, u32)>,
    },
    /// Contact (force mode) on these fingers.
    Contact {
        /// Fingers not in force mode yet.
        fingers: Vec<usize>,
    },
    /// The hold to last this much longer, s.
    Hold {
        /// Time left, s.
        remaining_s: f64,
    },
    /// The loaded fingers' set-points to reach the allocator's forces (they follow a new
    /// allocation at the bounded rate) before the next move.
    Settle,
    /// The unloading ramp to end, s.
    Unload {
        /// Time left, s.
        remaining_s: f64,
    },
    /// Nothing: the allocator has no forces for the other fingers alone (with the plan's
    /// friction margin), so `finger` does not jump; it stays loaded and the task holds.
    Allocation {
        /// Finger.
        finger: usize,
    },
    /// The plant to report a pre-shape reached.
    PreShape {
        /// Finger.
        finger: usize,
        /// Id.
        id: u32,
    },
    /// A finger to leave contact (force mode) before it closes again.
    Lift {
        /// Finger.
        finger: usize,
    },
    /// A finger's contact (force mode and the plant's contact flag).
    Touch {
        /// Finger.
        finger: usize,
    },
    /// The plan's `current_step` to reach this count.
    Acknowledge {
        /// Completed steps the plan has not acknowledged yet.
        completed_steps: usize,
    },
    /// A step that cannot be executed (its finger is not on this hand).
    Unexecutable {
        /// Step index.
        step: usize,
        /// Its finger.
        finger: usize,
    },
    /// Every finger to open.
    Open,
    /// Nothing: holding for good, or done.
    Nothing,
}

impl fmt::Display for Awaiting {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let list = |v: &[usize]| {
            v.iter()
                .map(|i| i.to_string())
                .collect::<Vec<_>>()
                .join(", ")
        };
        match self {
            Awaiting::Approach {
                camera,
                plan,
                track,
            } => {
                let missing: Vec<&str> = [
                    (*camera, "the camera's approach"),
                    (*plan, "a plan"),
                    (*track, "a track"),
                ]
                .iter()
                .filter(|(m, _)| *m)
                .map(|(_, s)| *s)
                .collect();
                write!(f, "waiting for {}", missing.join(", "))
            }
            Awaiting::PreShapes { pending } => {
                let p: Vec<String> = pending
                    .iter()
                    .map(|(finger, id)| format!("{id} (finger {finger})"))
                    .collect();
                write!(f, "waiting for pre-shapes {}", p.join(", "))
            }
            Awaiting::Contact { fingers } => {
                write!(f, "waiting for contact of fingers {}", list(fingers))
            }
            Awaiting::Hold { remaining_s } => write!(f, "holding, {remaining_s:.2} s left"),
            Awaiting::Settle => write!(
                f,
                "waiting for the loaded fingers' forces to reach the allocation"
            ),
            Awaiting::Unload { remaining_s } => write!(f, "unloading, {remaining_s:.2} s left"),
            Awaiting::PreShape { id, .. } => write!(f, "waiting for pre-shape {id}"),
            Awaiting::Lift { .. } => write!(f, "waiting for the finger to leave contact"),
            Awaiting::Allocation { .. } => write!(
                f,
                "blocked: the other fingers cannot hold the object alone with the plan's \
                 friction margin, so the jump is not made"
            ),
            Awaiting::Touch { .. } => write!(f, "waiting for contact"),
            Awaiting::Acknowledge { completed_steps } => write!(
                f,
                "waiting for the plan to acknowledge {completed_steps} completed steps"
            ),
            Awaiting::Unexecutable { step, finger } => write!(
                f,
                "step {step} moves finger {finger}, which this hand does not have"
            ),
            Awaiting::Open => write!(f, "waiting for every finger to open"),
            Awaiting::Nothing => write!(f, "nothing to do"),
        }
    }
}

/// The task's timing, forces and open position: also the controller's settings table
/// `[processes.contact-controller.settings.task]` (every key optional).
#[derive(Debug, Clone, Copy, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TaskTiming {
    /// Where open fingers wait (the retract point of the safe state), m (negative: outside
    /// the surface). Default -1e-3.
    pub open_position_m: f64,
    /// Time in Hold before the regrasp sequence (or release) starts, s. Default 1.
    pub hold_s: f64,
    /// Duration of a moving finger's unloading ramp, s. Default 0.3.
    pub unload_s: f64,
    /// The force a moving finger keeps while it bears no load (end of the unloading ramp,
    /// a slide, a jump's re-contact), N; above the design's gamma1, where the hysteresis
    /// leaves force mode, so that the finger stays in force control. Small: the allocator
    /// does not count it. Default 0.5.
    pub touch_force_n: f64,
    /// How long a jump's finger must stay in contact in force control at its new point
    /// before the move counts as done and it bears load again, s: a contact made under
    /// position control on the held object can still slide for some tens of milliseconds
    /// while its force settles (it is still being made, so the plant's verdict does not count
    /// it), and loaded at once it would be a loaded contact sliding. Default 0.1.
    pub contact_settle_s: f64,
    /// Release after the hold (and the regrasp sequence); otherwise hold for good. Default
    /// false.
    pub release: bool,
    /// Fastest change of a held finger's force set-point, N/s: a new allocation (the plan's
    /// next grasp, the object turning) is followed by a ramp, not a step, which would jerk
    /// the contacts into sliding. Default 20.
    pub force_rate_n_per_s: f64,
}

impl Default for TaskTiming {
    fn default() -> Self {
        Self {
            open_position_m: -1e-3,
            hold_s: 1.0,
            unload_s: 0.3,
            touch_force_n: 0.5,
            contact_settle_s: 0.1,
            release: false,
            force_rate_n_per_s: 20.0,
        }
    }
}

/// Everything the sequencer is configured by.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SequencerConfig {
    /// Number of fingers (1 to 4).
    pub num_fingers: usize,
    /// Normal force when `force/setpoint` has none, N.
    pub default_force_n: f64,
    /// The timing, forces and the open position.
    pub timing: TaskTiming,
}

/// Phase and per-finger tasks for one period.
#[derive(Debug, Clone, PartialEq)]
pub struct SequencerOutput {
    /// Phase now.
    pub phase: TaskPhase,
    /// Each finger's task (first `num_fingers` valid).
    pub fingers: [FingerTask; MAX_FINGERS],
    /// Regrasp steps of the current plan completed so far.
    pub completed_steps: usize,
    /// The move executed now (in [`TaskPhase::Regrasp`]).
    pub active_move: Option<RegraspMove>,
    /// What the sequencer waits for.
    pub awaiting: Awaiting,
}

/// The move being executed, as it was when it started.
#[derive(Debug, Clone, Copy, PartialEq)]
struct ActiveMove {
    plan_id: u64,
    mv: RegraspMove,
    /// The moving finger's force set-point when unloading started, N.
    unload_from_n: f64,
    /// The pre-shape id of the move (0 until it is commanded).
    preshape_id: u32,
    /// The allocator found no forces for the other fingers alone: the jump is not made, the
    /// finger stays loaded and the task holds.
    blocked: bool,
    /// Since when (phase time, s) the jump's finger has been in contact in force control at
    /// its new point without a break.
    contact_since_s: Option<f64>,
}

/// The phase machine. It reads plain inputs, the plant's evidence and the fingers' modes q;
/// it never touches the transport or a clock (time advances by the `dt` given).
#[derive(Debug, Clone)]
pub struct Sequencer {
    config: SequencerConfig,
    phase: TaskPhase,
    phase_time_s: f64,
    axes: [AxisCommand; MAX_FINGERS],
    last_preshape_id: u32,
    completed_steps: usize,
    /// The plan `completed_steps` counts for.
    steps_plan_id: u64,
    active: Option<ActiveMove>,
    /// Each finger's force set-point in the last output (0 when not in contact), N.
    last_force_n: [f64; MAX_FINGERS],
    /// In the last output the allocation was for the fingers bearing load and each of their
    /// set-points was the allocator's (none was held back by the rate limit).
    settled: bool,
}

impl Sequencer {
    /// A sequencer in [`TaskPhase::Idle`].
    pub fn new(config: SequencerConfig) -> Self {
        let mut config = config;
        config.num_fingers = config.num_fingers.clamp(1, MAX_FINGERS);
        Self {
            config,
            phase: TaskPhase::Idle,
            phase_time_s: 0.0,
            axes: [AxisCommand::default(); MAX_FINGERS],
            last_preshape_id: 0,
            completed_steps: 0,
            steps_plan_id: 0,
            active: None,
            last_force_n: [0.0; MAX_FINGERS],
            settled: true,
        }
    }

    /// The phase now.
    pub fn phase(&self) -> TaskPhase {
        self.phase
    }

    /// Each finger's axis command now (the last commanded pre-shape).
    pub fn axes(&self) -> &[AxisCommand] {
        &self.axes[..self.config.num_fingers]
    }

    /// Regrasp steps of the current plan completed so far.
    pub fn completed_steps(&self) -> usize {
        self.completed_steps
    }

    fn enter(&mut self, phase: TaskPhase) {
        self.phase = phase;
        self.phase_time_s = 0.0;
    }

    /// A new pre-shape of `finger`: a fresh id (never reused, nonzero).
    fn command_axis(&mut self, finger: usize, motion: FingerMotion, to: PlanarContact) -> u32 {
        self.last_preshape_id = self.last_preshape_id.wrapping_add(1).max(1);
        self.axes[finger] = AxisCommand {
            motion,
            preshape_id: self.last_preshape_id,
            preshape: to,
        };
        self.last_preshape_id
    }

    /// Back to closing on the current axes (after the inputs were stale and the fingers
    /// retracted); a sequencer still approaching or pre-shaping stays there.
    pub fn recover(&mut self) {
        if matches!(
            self.phase,
            TaskPhase::Hold | TaskPhase::Regrasp { .. } | TaskPhase::Close
        ) {
            self.active = None;
            self.enter(TaskPhase::Close);
        }
    }

    /// Whether the active move still is the plan's step `step`.
    fn plan_matches(plan: &PlanInput, active: &ActiveMove, step: usize) -> bool {
        plan.plan_id == active.plan_id && plan.moves.get(step) == Some(&active.mv)
    }

    /// One period: the other streams' latest inputs, the plant's evidence and the fingers'
    /// modes now.
    pub fn update(
        &mut self,
        inputs: &SequencerInputs,
        plant: &PlantProgress,
        modes: &[Mode],
        dt_s: f64,
    ) -> SequencerOutput {
        let n = self.config.num_fingers.min(modes.len());
        let timing = self.config.timing;
        let plan = &inputs.plan;
        let reached = |finger: usize, id: u32| {
            let p = plant.fingers[finger];
            p.preshape_id == id && !p.moving
        };
        if dt_s.is_finite() && dt_s > 0.0 {
            self.phase_time_s += dt_s;
        }
        let t = self.phase_time_s;
        let awaiting = match self.phase {
            TaskPhase::Idle => {
                self.enter(TaskPhase::Approach);
                Awaiting::Approach {
                    camera: !plant.approach_complete,
                    plan: !plan.grasp_ready,
                    track: inputs.tracked == TrackStatus::Lost,
                }
            }
            TaskPhase::Approach => {
                let tracked = inputs.tracked != TrackStatus::Lost;
                if plant.approach_complete && plan.grasp_ready && tracked {
                    if plan.contacts.len() >= n {
                        let pending = (0..n)
                            .map(|i| {
                                (
                                    i,
                                    self.command_axis(i, FingerMotion::Place, plan.contacts[i]),
                                )
                            })
                            .collect();
                        self.enter(TaskPhase::PreShape);
                        Awaiting::PreShapes { pending }
                    } else {
                        self.enter(TaskPhase::Close);
                        Awaiting::Contact {
                            fingers: (0..n).collect(),
                        }
                    }
                } else {
                    Awaiting::Approach {
                        camera: !plant.approach_complete,
                        plan: !plan.grasp_ready,
                        track: !tracked,
                    }
                }
            }
            TaskPhase::PreShape => {
                let pending: Vec<(usize, u32)> = (0..n)
                    .map(|i| (i, self.axes[i].preshape_id))
                    .filter(|&(i, id)| !reached(i, id))
                    .collect();
                if pending.is_empty() {
                    self.enter(TaskPhase::Close);
                    Awaiting::Contact {
                        fingers: (0..n).collect(),
                    }
                } else {
                    Awaiting::PreShapes { pending }
                }
            }
            TaskPhase::Close => {
                let fingers: Vec<usize> = (0..n).filter(|&i| modes[i] != Mode::Force).collect();
                if fingers.is_empty() {
                    self.enter(TaskPhase::Hold);
                    Awaiting::Hold {
                        remaining_s: timing.hold_s,
                    }
                } else {
                    Awaiting::Contact { fingers }
                }
            }
            TaskPhase::Hold => self.hold(plan, t),
            TaskPhase::Regrasp { step, stage } => match self.active {
                None => {
                    // Not reachable (a step always starts with its move); close safely.
                    self.enter(TaskPhase::Close);
                    Awaiting::Contact {
                        fingers: (0..n).collect(),
                    }
                }
                Some(active) => {
                    let allocated = inputs.normal_forces_n.is_some();
                    self.regrasp(plan, plant, modes, allocated, step, stage, active)
                }
            },
            TaskPhase::Release => {
                let closed: Vec<usize> = (0..n).filter(|&i| modes[i] != Mode::Position).collect();
                if closed.is_empty() {
                    self.enter(TaskPhase::Done);
                    Awaiting::Nothing
                } else {
                    Awaiting::Open
                }
            }
            TaskPhase::Done => Awaiting::Nothing,
        };
        // Axes whose pre-shape is reached hold where they are.
        for i in 0..n {
            if self.axes[i].preshape_id != 0 && reached(i, self.axes[i].preshape_id) {
                self.axes[i].motion = FingerMotion::Hold;
            }
        }
        let open = FingerGoal::Retract {
            position_m: timing.open_position_m,
        };
        let default_force_n = self.config.default_force_n;
        let allocated = |i: usize| {
            // A loaded finger keeps at least the touch force: one the allocation leaves
            // (almost) unloaded would fall below gamma1, leave force mode and chatter on the
            // surface.
            let f = inputs
                .normal_forces_n
                .and_then(|f| f.get(i).copied())
                .filter(|f| f.is_finite() && *f > 0.0)
                .unwrap_or(default_force_n)
                .max(timing.touch_force_n);
            FingerGoal::contact(f)
        };
        let touch = FingerGoal::contact(timing.touch_force_n);
        let mut fingers = [FingerTask {
            goal: open,
            axis: AxisCommand::default(),
            bears_load: true,
        }; MAX_FINGERS];
        let mut settled = true;
        for (i, task) in fingers.iter_mut().enumerate().take(n) {
            task.axis = self.axes[i];
            task.goal = match self.phase {
                TaskPhase::Idle
                | TaskPhase::Approach
                | TaskPhase::PreShape
                | TaskPhase::Release
                | TaskPhase::Done => open,
                TaskPhase::Close | TaskPhase::Hold => allocated(i),
                TaskPhase::Regrasp { stage, step } => match self.active {
                    // A slide keeps its contact loaded throughout (the grasp stays a
                    // three-contact force-closure grasp); a blocked jump is not made; a
                    // jump's finger bears load again once the plan has acknowledged it.
                    Some(a)
                        if a.mv.finger == i
                            && a.mv.kind == MoveKind::Jump
                            && !a.blocked
                            && !(stage == MoveStage::Acknowledge && plan.current_step > step) =>
                    {
                        task.bears_load = false;
                        match (stage, a.mv.kind) {
                            (MoveStage::Unload, _) => {
                                let share = if timing.unload_s > 0.0 {
                                    (self.phase_time_s / timing.unload_s).clamp(0.0, 1.0)
                                } else {
                                    1.0
                                };
                                FingerGoal::contact(
                                    a.unload_from_n
                                        + (timing.touch_force_n - a.unload_from_n) * share,
                                )
                            }
                            (MoveStage::Move, MoveKind::Jump) => open,
                            _ => touch,
                        }
                    }
                    _ => allocated(i),
                },
            };
            // While the others hold the object, a finger (re-)closing on it pushes it
            // along: contact is detected inside the hysteresis band.
            if let FingerGoal::Contact { detection, .. } = &mut task.goal {
                if matches!(self.phase, TaskPhase::Hold | TaskPhase::Regrasp { .. }) {
                    *detection = ContactDetection::Yielding;
                }
            }
        }
        settled &= self.ramp_set_points(&mut fingers[..n], dt_s);
        for (last, task) in self.last_force_n.iter_mut().zip(&fingers[..n]) {
            *last = match task.goal {
                FingerGoal::Contact {
                    force_setpoint_n, ..
                } => force_setpoint_n,
                FingerGoal::Retract { .. } => 0.0,
            };
        }
        // The allocation is for the fingers bearing load now (the allocator answers a new
        // load mask a few periods later): each of them has a force, the others none.
        if let Some(forces) = inputs.normal_forces_n {
            settled &= inputs.allocation_for_plan;
            settled &= fingers[..n]
                .iter()
                .zip(forces)
                .all(|(task, f)| (f > 0.0) == task.bears_load);
        }
        self.settled = settled;
        SequencerOutput {
            phase: self.phase,
            fingers,
            completed_steps: self.completed_steps,
            active_move: match self.phase {
                TaskPhase::Regrasp { .. } => self.active.map(|a| a.mv),
                _ => None,
            },
            awaiting,
        }
    }

    /// While the object is held, moves the set-points towards the goals' at the bounded rate
    /// (`force_rate_n_per_s`); returns whether every load-bearing finger reached its goal.
    ///
    /// The load-bearing fingers move together, by one share of the way for all (the largest
    /// change at the bounded rate): between two allocations that balance the same wrench, so
    /// does every mix of them, and the contacts' tangential forces stay in their cones on the
    /// way. Each finger clamped on its own would reach its new force at its own time, and the
    /// forces between would balance nothing: the object moves until the tangential forces
    /// make up for it. A finger that does not bear load (unloading, re-contacting) ramps on its
    /// own.
    fn ramp_set_points(&self, fingers: &mut [FingerTask], dt_s: f64) -> bool {
        let held = matches!(self.phase, TaskPhase::Hold | TaskPhase::Regrasp { .. });
        if !(held && dt_s.is_finite() && dt_s > 0.0) {
            return true;
        }
        let step = self.config.timing.force_rate_n_per_s * dt_s;
        let ramped = |i: usize, task: &FingerTask| match task.goal {
            FingerGoal::Contact {
                force_setpoint_n, ..
            } if self.last_force_n[i] > 0.0 => Some(force_setpoint_n),
            _ => None,
        };
        let largest_change = fingers
            .iter()
            .enumerate()
            .filter(|(_, task)| task.bears_load)
            .filter_map(|(i, task)| Some((ramped(i, task)? - self.last_force_n[i]).abs()))
            .fold(0.0, f64::max);
        let share = if largest_change > step {
            step / largest_change
        } else {
            1.0
        };
        let mut settled = true;
        for (i, task) in fingers.iter_mut().enumerate() {
            let Some(wanted) = ramped(i, task) else {
                continue;
            };
            let last = self.last_force_n[i];
            let next = if task.bears_load {
                if share < 1.0 {
                    last + share * (wanted - last)
                } else {
                    wanted
                }
            } else {
                wanted.clamp(last - step, last + step)
            };
            settled &= !task.bears_load || next == wanted;
            if let FingerGoal::Contact {
                force_setpoint_n, ..
            } = &mut task.goal
            {
                *force_setpoint_n = next;
            }
        }
        settled
    }

    /// Hold: after `hold_s`, the plan's next step (once it has acknowledged every completed
    /// one), else release or hold for good.
    fn hold(&mut self, plan: &PlanInput, t: f64) -> Awaiting {
        let timing = self.config.timing;
        if t < timing.hold_s {
            return Awaiting::Hold {
                remaining_s: timing.hold_s - t,
            };
        }
        let unacknowledged =
            plan.plan_id == self.steps_plan_id && plan.current_step < self.completed_steps;
        if unacknowledged && plan.current_step < plan.moves.len() {
            return Awaiting::Acknowledge {
                completed_steps: self.completed_steps,
            };
        }
        let step = plan.current_step;
        match plan.moves.get(step) {
            Some(mv) if mv.finger >= self.config.num_fingers => Awaiting::Unexecutable {
                step,
                finger: mv.finger,
            },
            Some(_) if !self.settled => Awaiting::Settle,
            Some(mv) => {
                self.start_step(plan, step, *mv);
                Awaiting::Unload {
                    remaining_s: timing.unload_s,
                }
            }
            None if timing.release => {
                self.enter(TaskPhase::Release);
                Awaiting::Open
            }
            None => Awaiting::Nothing,
        }
    }

    fn start_step(&mut self, plan: &PlanInput, step: usize, mv: RegraspMove) {
        self.completed_steps = step;
        self.steps_plan_id = plan.plan_id;
        self.active = Some(ActiveMove {
            plan_id: plan.plan_id,
            mv,
            unload_from_n: self.last_force_n[mv.finger],
            preshape_id: 0,
            blocked: false,
            contact_since_s: None,
        });
        self.enter(TaskPhase::Regrasp {
            step,
            stage: MoveStage::Unload,
        });
    }

    /// The plan changed under the move: close on the current axes (then hold and follow the
    /// new plan's `current_step`).
    fn abandon(&mut self) -> Awaiting {
        self.active = None;
        self.enter(TaskPhase::Close);
        Awaiting::Contact {
            fingers: (0..self.config.num_fingers).collect(),
        }
    }

    /// One period of a regrasp move; `allocated`: the allocator has an optimal answer for the
    /// fingers bearing load now.
    #[allow(clippy::too_many_arguments)]
    fn regrasp(
        &mut self,
        plan: &PlanInput,
        plant: &PlantProgress,
        modes: &[Mode],
        allocated: bool,
        step: usize,
        stage: MoveStage,
        active: ActiveMove,
    ) -> Awaiting {
        let timing = self.config.timing;
        let t = self.phase_time_s;
        let f = active.mv.finger;
        let mode = modes.get(f).copied().unwrap_or_default();
        let evidence = plant.fingers[f];
        let reached = evidence.preshape_id == active.preshape_id && !evidence.moving;
        let next = |stage| TaskPhase::Regrasp { step, stage };
        match stage {
            MoveStage::Unload => {
                if !Self::plan_matches(plan, &active, step) {
                    return self.abandon();
                }
                if active.blocked {
                    return Awaiting::Allocation { finger: f };
                }
                // (Until the allocator answers the new load mask, its last answer is the
                // optimum with every finger.)
                if active.mv.kind == MoveKind::Jump && !allocated {
                    self.active = Some(ActiveMove {
                        blocked: true,
                        ..active
                    });
                    return Awaiting::Allocation { finger: f };
                }
                if active.mv.kind == MoveKind::Jump && t < timing.unload_s {
                    return Awaiting::Unload {
                        remaining_s: timing.unload_s - t,
                    };
                }
                // The others carry the load with their new forces before the finger leaves.
                if active.mv.kind == MoveKind::Jump && !self.settled {
                    return Awaiting::Settle;
                }
                let motion = match active.mv.kind {
                    MoveKind::Jump => FingerMotion::Place,
                    MoveKind::Slide => FingerMotion::Slide,
                };
                let id = self.command_axis(f, motion, active.mv.target);
                self.active = Some(ActiveMove {
                    preshape_id: id,
                    ..active
                });
                self.enter(next(MoveStage::Move));
                Awaiting::PreShape { finger: f, id }
            }
            MoveStage::Move => match active.mv.kind {
                MoveKind::Jump if !reached => Awaiting::PreShape {
                    finger: f,
                    id: active.preshape_id,
                },
                MoveKind::Jump if mode == Mode::Force => Awaiting::Lift { finger: f },
                MoveKind::Jump => {
                    self.enter(next(MoveStage::Close));
                    Awaiting::Touch { finger: f }
                }
                MoveKind::Slide if !reached => Awaiting::PreShape {
                    finger: f,
                    id: active.preshape_id,
                },
                MoveKind::Slide if !evidence.in_contact => Awaiting::Touch { finger: f },
                MoveKind::Slide => self.complete(step),
            },
            MoveStage::Close => {
                let contact_since_s = (mode == Mode::Force && evidence.in_contact && reached)
                    .then(|| active.contact_since_s.unwrap_or(t));
                match contact_since_s {
                    Some(since) if t - since >= timing.contact_settle_s => self.complete(step),
                    _ => {
                        self.active = Some(ActiveMove {
                            contact_since_s,
                            ..active
                        });
                        Awaiting::Touch { finger: f }
                    }
                }
            }
            MoveStage::Acknowledge => {
                if !Self::plan_matches(plan, &active, step) {
                    return self.abandon();
                }
                if plan.current_step <= step {
                    return Awaiting::Acknowledge {
                        completed_steps: self.completed_steps,
                    };
                }
                let following = plan.current_step;
                // The next move starts from the allocation for the new grasp.
                if !self.settled && plan.moves.get(following).is_some() {
                    return Awaiting::Settle;
                }
                self.active = None;
                match plan.moves.get(following) {
                    Some(mv) if mv.finger < self.config.num_fingers => {
                        self.start_step(plan, following, *mv);
                        Awaiting::Unload {
                            remaining_s: timing.unload_s,
                        }
                    }
                    Some(mv) => {
                        // Held: Hold reports the step that cannot be executed.
                        let finger = mv.finger;
                        self.enter(TaskPhase::Hold);
                        Awaiting::Unexecutable {
                            step: following,
                            finger,
                        }
                    }
                    None if timing.release => {
                        self.enter(TaskPhase::Release);
                        Awaiting::Open
                    }
                    None => {
                        self.enter(TaskPhase::Hold);
                        Awaiting::Hold {
                            remaining_s: timing.hold_s,
                        }
                    }
                }
            }
        }
    }

    fn complete(&mut self, step: usize) -> Awaiting {
        self.completed_steps = step + 1;
        self.enter(TaskPhase::Regrasp {
            step,
            stage: MoveStage::Acknowledge,
        });
        Awaiting::Acknowledge {
            completed_steps: self.completed_steps,
        }
    }
}
