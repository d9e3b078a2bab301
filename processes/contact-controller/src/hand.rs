//! The hand: one [`FingerController`] per finger, the task [`Sequencer`] and the
//! [`StaleInputWatchdog`], stepped once per control period.

use crate::control::{FingerController, FingerGoal, FingerMeasurement, Gains, Mode, Switching};
use crate::sequencer::{Sequencer, SequencerConfig, SequencerInputs, TaskPhase};
use crate::watchdog::{InputHealth, StaleInputWatchdog};
use crate::{ControlError, MAX_FINGERS};

/// Health of the command stream (`control/command` status).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CommandStatus {
    /// Normal operation.
    Ok,
    /// Inputs are stale: no force, fingers retract.
    Safe,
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
}

/// The hand's command for one period (the `control/command` payload).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HandCommand {
    /// Ok or safe.
    pub status: CommandStatus,
    /// Task phase.
    pub phase: TaskPhase,
    /// Valid entries of `fingers`.
    pub num_fingers: usize,
    /// Per finger commands.
    pub fingers: [HandFingerCommand; MAX_FINGERS],
}

/// A fresh `plant/state`, reduced to what the controller reads.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PlantSample {
    /// The camera is at the pre-grasp pose.
    pub approach_complete: bool,
    /// Valid entries of `fingers`.
    pub num_fingers: usize,
    /// Measured fingers.
    pub fingers: [FingerMeasurement; MAX_FINGERS],
}

/// Configuration of the hand controller.
#[derive(Debug, Clone, PartialEq)]
pub struct HandConfig {
    /// Gains of each finger (from [`crate::design`]); their number is the number of fingers.
    pub fingers: Vec<Gains>,
    /// Hysteresis (the thesis) or the position-switching baseline.
    pub switching: Switching,
    /// Control periods without a fresh plant state before the safe state.
    pub stale_limit_periods: u32,
    /// Task timing.
    pub sequencer: SequencerConfig,
}

/// The whole hand's controller.
#[derive(Debug, Clone)]
pub struct HandController {
    fingers: Vec<FingerController>,
    sequencer: Sequencer,
    watchdog: StaleInputWatchdog,
    last: Option<PlantSample>,
    invalid_inputs: u64,
    open_position_m: f64,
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
        let mut seq = config.sequencer;
        seq.num_fingers = n;
        Ok(Self {
            fingers: config
                .fingers
                .iter()
                .map(|g| FingerController::new(*g, config.switching))
                .collect(),
            sequencer: Sequencer::new(seq),
            watchdog: StaleInputWatchdog::new(config.stale_limit_periods),
            last: None,
            invalid_inputs: 0,
            open_position_m: seq.timing.open_position_m,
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

    /// The phase now.
    pub fn phase(&self) -> TaskPhase {
        self.sequencer.phase()
    }

    /// One control period. `plant` is the plant state received in this period, if any;
    /// `inputs` the latest of the other streams (its `approach_complete` is taken from the
    /// plant sample).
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
        let health = self.watchdog.tick(valid.is_some());
        if let Some(p) = valid {
            self.last = Some(*p);
        }
        let safe = HandFingerCommand {
            actuator_force_n: 0.0,
            position_setpoint_m: self.open_position_m,
            force_setpoint_n: 0.0,
            mode: CommandMode::Off,
        };
        let mut out = HandCommand {
            status: CommandStatus::Safe,
            phase: self.sequencer.phase(),
            num_fingers: n,
            fingers: [safe; MAX_FINGERS],
        };
        let sample = match (health, valid, self.last) {
            (InputHealth::Stale, _, _) => {
                if !was_stale {
                    for f in &mut self.fingers {
                        f.reset();
                    }
                }
                return out;
            }
            (InputHealth::Fresh, Some(p), _) => *p,
            // Fresh within the limit but nothing this period: hold on the last sample.
            (InputHealth::Fresh, None, Some(p)) => p,
            (InputHealth::Fresh, None, None) => return out,
        };
        if was_stale {
            self.sequencer.recover();
        }
        let mut modes = [Mode::Position; MAX_FINGERS];
        for (m, f) in modes.iter_mut().zip(&self.fingers) {
            *m = f.mode();
        }
        let plan = self
            .sequencer
            .update(inputs, sample.approach_complete, &modes[..n], dt_s);
        out.phase = plan.phase;
        out.status = CommandStatus::Ok;
        for (i, finger) in self.fingers.iter_mut().enumerate() {
            let goal: FingerGoal = plan.goals[i];
            out.fingers[i] = match finger.step(&sample.fingers[i], goal, dt_s) {
                Ok(o) => HandFingerCommand {
                    actuator_force_n: o.actuator_force_n,
                    position_setpoint_m: o.position_setpoint_m,
                    force_setpoint_n: o.force_setpoint_n,
                    mode: match o.mode {
                        Mode::Position => CommandMode::Position,
                        Mode::Force => CommandMode::Force,
                    },
                },
                Err(_) => safe,
            };
        }
        out
    }
}
