//! What the controller asks of the hand each control period: per finger an actuator force
//! (or the plant's own retract servo when the command is safe) and how its closing axis moves
//! (a pre-shape named by an id; a new id starts a new motion), plus whether the task holds
//! the object (the arm lifts it off its support the first time it does).

use crate::grasp::PreShape;

/// The mode a command asks of one finger.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum FingerMode {
    /// No actuation (u = 0).
    #[default]
    Off,
    /// Position control (thesis q = 0): apply `actuator_force_n`.
    Position,
    /// Force control (thesis q = 1): apply `actuator_force_n`.
    Force,
}

/// How a finger's closing axis reaches a newly commanded pre-shape.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum FingerMotion {
    /// The axis stays where it is (a new id is reached at once).
    #[default]
    Hold,
    /// Lift clear of the object, move the axis at bounded speed, arrive retracted
    /// ([`crate::grasp::GraspPlant::preshape`]).
    Place,
    /// Move the axis along the boundary keeping contact
    /// ([`crate::grasp::GraspPlant::slide`]).
    Slide,
}

/// The command for one finger.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FingerCommand {
    /// Actuator force u along the closing axis, inward positive, N.
    pub actuator_force_n: f64,
    /// Position set-point along the closing axis, m (the retract target of a safe command).
    pub position_setpoint_m: f64,
    /// Mode.
    pub mode: FingerMode,
    /// How the axis reaches `preshape` when `preshape_id` is new.
    pub motion: FingerMotion,
    /// Names `preshape`; a value other than the last commanded one starts `motion`.
    pub preshape_id: u32,
    /// The planned contact point and closing direction, object frame.
    pub preshape: PreShape,
    /// Whether the finger's contact is meant to carry load; false while the task lets go of
    /// it (unloading, moving, re-contacting in a regrasp jump): its sliding is then no slip
    /// of the object ([`crate::grasp::GraspPlant::let_go`]).
    pub bears_load: bool,
}

impl Default for FingerCommand {
    /// Off, holding the initial axis (pre-shape id 0).
    fn default() -> Self {
        Self {
            actuator_force_n: 0.0,
            position_setpoint_m: 0.0,
            mode: FingerMode::Off,
            motion: FingerMotion::Hold,
            preshape_id: 0,
            preshape: PreShape {
                point_m: [0.0; 2],
                inward_direction: [0.0; 2],
            },
            bears_load: true,
        }
    }
}

/// What the task says of the grasp, as far as the arm is concerned.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum HandPhase {
    /// The object is not (yet) in the hand: idle, approach, pre-shape, close, release, done.
    #[default]
    NotHolding,
    /// The hand holds the object (hold, regrasp): the arm lifts it off its support.
    Holding,
}
