//! The hand: one [`FingerController`] per finger, the task [`Sequencer`] and the
//! [`StaleInputWatchdog`], stepped once per control period.

use crate::control::{FingerController, FingerGoal, FingerMeasurement, Gains, Mode, Switching};
use crate::grip::{Grip, GripStiffness};
use crate::sequencer::{
    Awaiting, AxisCommand, FingerMotion, PlantProgress, RegraspMove, Sequencer, SequencerConfig,
    SequencerInputs, TaskPhase,
};
use crate::watchdog::{InputHealth, StaleInputWatchdog};
use crate::{ControlError, MAX_FINGERS};

/// Health of the command stream (`control/command` status).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CommandStatus {
    /// Normal operation.
    Ok,
    /// Inputs are stale: no force, fingers retract.
    Safe,
    /// Inputs went stale a short while ago (`hold_periods`): the last Ok command again, its
    /// axes at rest; the plant keeps applying what it applied.
    Hold,
}

/// The mode of one finger's command.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CommandMode {
    /// No actuation (the safe state).
    Off,
    /// q = 0.
    Position,
    /// q = 1.
    Force,
}

/// One finger's command to the plant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HandFingerCommand {
    /// Actuator force u, N.
    pub actuator_force_n: f64,
    /// Position set-point (the retract point in the safe state), m.
    pub position_setpoint_m: f64,
    /// Force set-point, N.
    pub force_setpoint_n: f64,
    /// Mode.
    pub mode: CommandMode,
    /// The closing axis's pre-shape and how it moves there.
    pub axis: AxisCommand,
    /// The allocator's forces are to include this finger's contact.
    pub bears_load: bool,
}

/// The hand's command for one period (the `control/command` payload).
#[derive(Debug, Clone, PartialEq)]
pub struct HandCommand {
    /// Ok or safe.
    pub status: CommandStatus,
    /// Task phase.
    pub phase: TaskPhase,
    /// Valid entries of `fingers`.
    pub num_fingers: usize,
    /// Per finger commands.
    pub fingers: [HandFingerCommand; MAX_FINGERS],
    /// Regrasp steps of the current plan completed so far.
    pub completed_steps: usize,
    /// The regrasp move executed now.
    pub active_move: Option<RegraspMove>,
    /// What the sequencer waits for (`Nothing` in the safe state and while holding).
    pub awaiting: Awaiting,
}

/// A fresh `plant/state`, reduced to what the controller reads.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PlantSample {
    /// Valid entries of `fingers`.
    pub num_fingers: usize,
    /// Measured fingers.
    pub fingers: [FingerMeasurement; MAX_FINGERS],
    /// The approach, the pre-shapes reached and the contacts (the sequencer's evidence).
    pub progress: PlantProgress,
    /// The plant reports a fault (e.g. a bridge whose device stopped answering): the sample
    /// counts as no fresh input, so the hand holds its last command once the fault has lasted
    /// `stale_limit_periods` (and goes to its safe state `hold_periods` later), and resumes
    /// with the first sample without it.
    pub fault: bool,
    /// The plant's own clock (simulated or the device's), s. A sample whose clock is behind
    /// the last one's comes from a new plant (a restarted simulator or device): the hand
    /// closes again, as after stale inputs.
    pub time_s: f64,
}

/// Configuration of the hand controller.
#[derive(Debug, Clone, PartialEq)]
pub struct HandConfig {
    /// Gains of each finger (from [`crate::design`]); their number is the number of fingers.
    pub fingers: Vec<Gains>,
    /// Hysteresis (the thesis) or the position-switching baseline.
    pub switching: Switching,
    /// Control periods without a fresh plant state before the last command is held.
    pub stale_limit_periods: u32,
    /// Control periods of holding before the safe state (0: the safe state at once). Fresh
    /// input within them resumes the task where it was; after the safe state the hand closes
    /// again.
    pub hold_periods: u32,
    /// Task timing.
    pub sequencer: SequencerConfig,
    /// The grip's stiffness while the object is held.
    pub grip: GripStiffness,
    /// The contact's stiffness k_c (the hand's), N/m: what the grip takes off a finger's
    /// position to find the object's surface.
    pub contact_stiffness_n_per_m: f64,
}

/// The whole hand's controller.
#[derive(Debug, Clone)]
pub struct HandController {
    fingers: Vec<FingerController>,
    sequencer: Sequencer,
    watchdog: StaleInputWatchdog,
    last: Option<PlantSample>,
    /// The last Ok command: what a hold repeats.
    last_ok: Option<HandCommand>,
    plant_restarts: u64,
    invalid_inputs: u64,
    open_position_m: f64,
    grip: Grip,
}

impl HandController {
    /// Builds the hand; 1 to [`MAX_FINGERS`] fingers.
    pub fn new(config: HandConfig) -> Result<Self, ControlError> {
        let n = config.fingers.len();
        if n == 0 || n > MAX_FINGERS {
            return Err(ControlError::InvalidConfig {
                field: "fingers",
                reason: "needs 1 to 4 fingers",
            });
        }
        if !config.sequencer.timing.open_position_m.is_finite() {
            return Err(ControlError::InvalidConfig {
                field: "sequencer.open_position_m",
                reason: "must be finite",
            });
        }
        let timing = config.sequencer.timing;
        for (field, s) in [
            ("sequencer.unload_s", timing.unload_s),
            ("sequencer.contact_settle_s", timing.contact_settle_s),
        ] {
            if !(s.is_finite() && s >= 0.0) {
                return Err(ControlError::InvalidConfig {
                    field,
                    reason: "must be finite and >= 0",
                });
            }
        }
        if !config
            .fingers
            .iter()
            .all(|g| timing.touch_force_n.is_finite() && timing.touch_force_n > g.gamma1_n)
        {
            return Err(ControlError::InvalidConfig {
                field: "sequencer.touch_force_n",
                reason:
                    "must be finite and above every finger's gamma1 (force mode is left at gamma1)",
            });
        }
        let grip = config.grip;
        if !(grip.stiffness_n_per_m.is_finite()
            && grip.stiffness_n_per_m >= 0.0
            && grip.damping_ns_per_m.is_finite()
            && grip.damping_ns_per_m >= 0.0)
        {
            return Err(ControlError::InvalidConfig {
                field: "grip",
                reason: "stiffness and damping must be finite and >= 0",
            });
        }
        if !(config.contact_stiffness_n_per_m.is_finite() && config.contact_stiffness_n_per_m > 0.0)
        {
            return Err(ControlError::InvalidConfig {
                field: "contact_stiffness_n_per_m",
                reason: "must be finite and > 0",
            });
        }
        let mut seq = config.sequencer;
        seq.num_fingers = n;
        Ok(Self {
            fingers: config
                .fingers
                .iter()
                .map(|g| FingerController::new(*g, config.switching))
                .collect(),
            sequencer: Sequencer::new(seq),
            watchdog: StaleInputWatchdog::new(config.stale_limit_periods, config.hold_periods),
            last: None,
            last_ok: None,
            plant_restarts: 0,
            invalid_inputs: 0,
            open_position_m: seq.timing.open_position_m,
            grip: Grip::new(grip, config.contact_stiffness_n_per_m, timing.touch_force_n),
        })
    }

    /// The per-finger controllers.
    pub fn fingers(&self) -> &[FingerController] {
        &self.fingers
    }

    /// The watchdog.
    pub fn watchdog(&self) -> &StaleInputWatchdog {
        &self.watchdog
    }

    /// Plant states rejected as invalid (wrong finger count, non-finite values).
    pub fn invalid_inputs(&self) -> u64 {
        self.invalid_inputs
    }

    /// How often the plant's clock went back (a new plant or device took over).
    pub fn plant_restarts(&self) -> u64 {
        self.plant_restarts
    }

    /// The phase now.
    pub fn phase(&self) -> TaskPhase {
        self.sequencer.phase()
    }

    /// One control period. `plant` is the plant state received in this period, if any;
    /// `inputs` the latest of the other streams.
    pub fn step(
        &mut self,
        plant: Option<&PlantSample>,
        inputs: &SequencerInputs,
        dt_s: f64,
    ) -> HandCommand {
        let n = self.fingers.len();
        let valid = plant.filter(|p| {
            let ok = p.num_fingers == n && p.fingers[..n].iter().all(FingerMeasurement::is_finite);
            if !ok {
                self.invalid_inputs += 1;
            }
            ok
        });
        let was_stale = self.watchdog.health() == InputHealth::Stale;
        // A sample whose plant reports a fault (a bridge that lost its device, a command it
        // rejected) is no fresh input: the last command held after `stale_limit_periods` of
        // them or of silence in a row, the safe state `hold_periods` later. Fresh input during
        // the hold resumes the task where it was (a stalled host, a late device); after the
        // safe state, or from a new plant, the hand closes again. One faulted sample (a
        // command another publisher sent in the last period that the plant rejected) is
        // ridden out on the last good one, as one late sample is; a lasting fault is not.
        let fresh = valid.filter(|p| !p.fault);
        let health = self.watchdog.tick(fresh.is_some());
        let valid = fresh;
        let new_plant =
            matches!((valid, self.last), (Some(p), Some(last)) if p.time_s < last.time_s);
        if new_plant {
            self.plant_restarts += 1;
        }
        if let Some(p) = valid {
            self.last = Some(*p);
        }
        // Safe: no force, open, each axis where it was commanded (no new motion).
        let open_position_m = self.open_position_m;
        let safe = move |axis: AxisCommand| HandFingerCommand {
            actuator_force_n: 0.0,
            position_setpoint_m: open_position_m,
            force_setpoint_n: 0.0,
            mode: CommandMode::Off,
            axis: AxisCommand {
                motion: FingerMotion::Hold,
                ..axis
            },
            bears_load: true,
        };
        let mut fingers = [safe(AxisCommand::default()); MAX_FINGERS];
        for (f, axis) in fingers.iter_mut().zip(self.sequencer.axes()) {
            *f = safe(*axis);
        }
        let mut out = HandCommand {
            status: CommandStatus::Safe,
            phase: self.sequencer.phase(),
            num_fingers: n,
            fingers,
            completed_steps: self.sequencer.completed_steps(),
            active_move: None,
            awaiting: Awaiting::Nothing,
        };
        let sample = match (health, valid, self.last) {
            // Hold: the last Ok command again (safe if there was none).
            (InputHealth::Holding, _, _) => {
                return self.last_ok.as_ref().map_or(out, HandCommand::held);
            }
            (InputHealth::Stale, _, _) => {
                if !was_stale {
                    for f in &mut self.fingers {
                        f.reset();
                    }
                    self.grip.reset();
                }
                return out;
            }
            (InputHealth::Fresh, Some(p), _) => *p,
            // Fresh within the limit but nothing this period: hold on the last sample.
            (InputHealth::Fresh, None, Some(p)) => p,
            (InputHealth::Fresh, None, None) => return out,
        };
        if new_plant {
            // Its object and fingers start over: what the fingers and the grip knew is void.
            for f in &mut self.fingers {
                f.reset();
            }
            self.grip.reset();
        }
        if was_stale || new_plant {
            self.sequencer.recover();
        }
        let mut modes = [Mode::Position; MAX_FINGERS];
        for (m, f) in modes.iter_mut().zip(&self.fingers) {
            *m = f.mode();
        }
        let plan = self
            .sequencer
            .update(inputs, &sample.progress, &modes[..n], dt_s);
        out.phase = plan.phase;
        out.status = CommandStatus::Ok;
        out.completed_steps = plan.completed_steps;
        out.active_move = plan.active_move;
        for (i, finger) in self.fingers.iter_mut().enumerate() {
            let task = plan.fingers[i];
            let measured = &sample.fingers[i];
            // While the object is held, each loaded finger in force mode on an axis at rest
            // keeps the object where it was (the grip's stiffness).
            let holding = matches!(plan.phase, TaskPhase::Hold | TaskPhase::Regrasp { .. })
                && task.bears_load
                && finger.mode() == Mode::Force
                && !sample.progress.fingers[i].moving;
            let goal = match task.goal {
                FingerGoal::Contact {
                    force_setpoint_n,
                    detection,
                } if holding => FingerGoal::Contact {
                    force_setpoint_n: self.grip.hold(i, measured, force_setpoint_n),
                    detection,
                },
                goal => {
                    self.grip.release(i);
                    goal
                }
            };
            out.fingers[i] = match finger.step(measured, goal, dt_s) {
                Ok(o) => HandFingerCommand {
                    actuator_force_n: o.actuator_force_n,
                    position_setpoint_m: o.position_setpoint_m,
                    force_setpoint_n: o.force_setpoint_n,
                    mode: match o.mode {
                        Mode::Position => CommandMode::Position,
                        Mode::Force => CommandMode::Force,
                    },
                    axis: task.axis,
                    bears_load: task.bears_load,
                },
                Err(_) => safe(task.axis),
            };
        }
        out.awaiting = plan.awaiting;
        self.last_ok = Some(out.clone());
        out
    }
}

impl HandCommand {
    /// This command held: status Hold, every axis at rest where it was commanded.
    fn held(&self) -> Self {
        let mut held = self.clone();
        held.status = CommandStatus::Hold;
        held.awaiting = Awaiting::Nothing;
        for f in &mut held.fingers {
            f.axis.motion = FingerMotion::Hold;
        }
        held
    }
}
