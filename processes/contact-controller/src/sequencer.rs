//! The task phase sequencer of DESIGN.md: approach, close, hold, regrasp steps, release.

use crate::control::{FingerGoal, Mode};
use crate::MAX_FINGERS;

/// The task phase.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TaskPhase {
    /// No plant state seen yet.
    Idle,
    /// The camera approaches; fingers stay open.
    Approach,
    /// Fingers close onto their contacts.
    Close,
    /// The object is held.
    Hold,
    /// Executing regrasp move `step`.
    Regrasp {
        /// Index into the plan's sequence.
        step: usize,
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

/// One regrasp move.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RegraspMove {
    /// Finger that moves.
    pub finger: usize,
    /// Slide or jump.
    pub kind: MoveKind,
}

/// What `grasp/plan` says, reduced to what the sequencer needs.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct PlanInput {
    /// A force-closure grasp is planned.
    pub grasp_ready: bool,
    /// The regrasp sequence (empty if none).
    pub moves: Vec<RegraspMove>,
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

/// Everything the sequencer reads in one period.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct SequencerInputs {
    /// From `plant/state`: the camera is at the pre-grasp pose.
    pub approach_complete: bool,
    /// From `grasp/plan`.
    pub plan: PlanInput,
    /// From `grasp/tracked`.
    pub tracked: TrackStatus,
    /// From `force/setpoint`: the normal force of each contact, N (`None` = no valid
    /// set-point, use the default).
    pub normal_forces_n: Option<[f64; MAX_FINGERS]>,
}

/// The task's timing and the open position: also the controller's settings table
/// `[processes.contact-controller.settings.task]` (every key optional).
#[derive(Debug, Clone, Copy, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TaskTiming {
    /// Where open fingers wait (the retract point of the safe state), m (negative: outside
    /// the surface).
    pub open_position_m: f64,
    /// Time in Hold before the regrasp sequence (or release) starts, s.
    pub hold_s: f64,
    /// Duration of a slide, s.
    pub slide_s: f64,
    /// Time a jumping finger stays off the object, s.
    pub jump_off_s: f64,
    /// Release after the hold (and the regrasp sequence); otherwise hold forever.
    pub release: bool,
}

impl Default for TaskTiming {
    fn default() -> Self {
        Self {
            open_position_m: -1e-3,
            hold_s: 1.0,
            slide_s: 0.5,
            jump_off_s: 0.5,
            release: false,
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
    /// The timing and the open position.
    pub timing: TaskTiming,
}

/// Phase and per-finger goals for one period.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SequencerOutput {
    /// Phase now.
    pub phase: TaskPhase,
    /// Goal of each finger (first `num_fingers` valid).
    pub goals: [FingerGoal; MAX_FINGERS],
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum JumpStage {
    Lift,
    Off,
    Place,
}

/// The phase machine. It reads plain inputs and the fingers' modes q; it never touches the
/// transport or a clock (time advances by the `dt` given).
#[derive(Debug, Clone)]
pub struct Sequencer {
    config: SequencerConfig,
    phase: TaskPhase,
    phase_time_s: f64,
    jump: JumpStage,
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
            jump: JumpStage::Lift,
        }
    }

    /// The phase now.
    pub fn phase(&self) -> TaskPhase {
        self.phase
    }

    fn enter(&mut self, phase: TaskPhase) {
        self.phase = phase;
        self.phase_time_s = 0.0;
        self.jump = JumpStage::Lift;
    }

    /// Back to closing (after the inputs were stale and the fingers retracted); a sequencer
    /// still approaching stays there.
    pub fn recover(&mut self) {
        if matches!(
            self.phase,
            TaskPhase::Hold | TaskPhase::Regrasp { .. } | TaskPhase::Close
        ) {
            self.enter(TaskPhase::Close);
        }
    }

    /// One period: the inputs, whether the camera is at the pre-grasp pose (the plant state's
    /// flag; `inputs.approach_complete` is not read here) and the fingers' modes now.
    pub fn update(
        &mut self,
        inputs: &SequencerInputs,
        approach_complete: bool,
        modes: &[Mode],
        dt_s: f64,
    ) -> SequencerOutput {
        let n = self.config.num_fingers.min(modes.len());
        let all_force = n > 0 && modes[..n].iter().all(|&q| q == Mode::Force);
        let all_position = modes[..n].iter().all(|&q| q == Mode::Position);
        let open = FingerGoal::Retract {
            position_m: self.config.timing.open_position_m,
        };
        let default_force_n = self.config.default_force_n;
        let force = move |i: usize| {
            let f = inputs
                .normal_forces_n
                .and_then(|f| f.get(i).copied())
                .filter(|f| f.is_finite() && *f > 0.0)
                .unwrap_or(default_force_n);
            FingerGoal::Contact {
                force_setpoint_n: f,
            }
        };
        if dt_s.is_finite() && dt_s > 0.0 {
            self.phase_time_s += dt_s;
        }
        let t = self.phase_time_s;
        match self.phase {
            TaskPhase::Idle => self.enter(TaskPhase::Approach),
            TaskPhase::Approach => {
                if approach_complete
                    && inputs.plan.grasp_ready
                    && inputs.tracked != TrackStatus::Lost
                {
                    self.enter(TaskPhase::Close);
                }
            }
            TaskPhase::Close => {
                if all_force {
                    self.enter(TaskPhase::Hold);
                }
            }
            TaskPhase::Hold => {
                if t >= self.config.timing.hold_s {
                    if !inputs.plan.moves.is_empty() {
                        self.enter(TaskPhase::Regrasp { step: 0 });
                    } else if self.config.timing.release {
                        self.enter(TaskPhase::Release);
                    }
                }
            }
            TaskPhase::Regrasp { step } => {
                let finished = match inputs.plan.moves.get(step) {
                    None => true,
                    Some(mv) if mv.finger >= n => true,
                    Some(RegraspMove {
                        kind: MoveKind::Slide,
                        ..
                    }) => t >= self.config.timing.slide_s,
                    Some(RegraspMove {
                        finger,
                        kind: MoveKind::Jump,
                    }) => {
                        let q = modes[*finger];
                        match self.jump {
                            JumpStage::Lift if q == Mode::Position => {
                                self.jump = JumpStage::Off;
                                self.phase_time_s = 0.0;
                                false
                            }
                            JumpStage::Off if t >= self.config.timing.jump_off_s => {
                                self.jump = JumpStage::Place;
                                false
                            }
                            JumpStage::Place => q == Mode::Force,
                            _ => false,
                        }
                    }
                };
                if finished {
                    if step + 1 < inputs.plan.moves.len() {
                        self.enter(TaskPhase::Regrasp { step: step + 1 });
                    } else if self.config.timing.release {
                        self.enter(TaskPhase::Release);
                    } else {
                        self.enter(TaskPhase::Hold);
                        // Do not restart the sequence: stay in Hold for good.
                        self.phase_time_s = f64::NEG_INFINITY;
                    }
                }
            }
            TaskPhase::Release => {
                if all_position {
                    self.enter(TaskPhase::Done);
                }
            }
            TaskPhase::Done => {}
        }
        let mut goals = [open; MAX_FINGERS];
        for (i, goal) in goals.iter_mut().enumerate().take(n) {
            *goal = match self.phase {
                TaskPhase::Idle | TaskPhase::Approach | TaskPhase::Release | TaskPhase::Done => {
                    open
                }
                TaskPhase::Close | TaskPhase::Hold => force(i),
                TaskPhase::Regrasp { step } => match inputs.plan.moves.get(step) {
                    Some(RegraspMove {
                        finger,
                        kind: MoveKind::Jump,
                    }) if *finger == i && self.jump != JumpStage::Place => open,
                    _ => force(i),
                },
            };
        }
        SequencerOutput {
            phase: self.phase,
            goals,
        }
    }
}
