//! contact-controller: robust contact detection and force regulation for each finger of the
//! hand (thesis ch. 4), and the task phase sequencing of the grasp.
//!
//! - [`control`]: the position controller kappa_P (eq. 4.5), the force controller kappa_F
//!   (eq. 4.6), their saturated variants (sec. 4.7: `sat(kappa_P) - k x2`, `sat(kappa_F)`),
//!   and the hybrid controller with force hysteresis (sec. 4.4.3: q 0 -> 1 at f >= gamma2,
//!   1 -> 0 at f <= gamma1, 0 < gamma1 < gamma2), one [`FingerController`] per finger; also
//!   the position-switching baseline of sec. 4.3.
//! - [`design`]: Theorem 4.5.1 as a function: from k_c, b_c, m, f_c^d and the free choices
//!   (p1, p2, the wanted margin) to k_p, k_d, k_f, x1^d, gamma1, gamma2, x2* and the achieved
//!   margin, with each constraint (4.8), (4.9), (4.10), (4.15), (4.16), (4.18) checked and a
//!   [`DesignError::Infeasible`] naming the one that fails. With p2/p1 = 1/400 it reproduces
//!   the k_f and x2* columns of Table 4.1 (the row k_c = 10 N/mm is inconsistent in the
//!   thesis; see the tests).
//! - [`sequencer`]: approach, pre-shape onto the planned contacts, close, hold, regrasp
//!   moves (a jump unloads, lifts, is placed on its new axis and re-contacts; a slide moves
//!   its axis along the boundary under force control), release, over plain input structs;
//!   every step advances on the plant's evidence (pre-shapes reached, contacts), not on a
//!   timer.
//! - [`watchdog`]: periods without a fresh plant state -> the last command held, then the
//!   safe command and fault status; resumed when input returns.
//! - [`grip`]: the grip's stiffness, a virtual spring-damper on each loaded finger's
//!   estimate of the object's surface added to its force set-point while the object is held,
//!   so that force-controlled fingers do not let it drift.
//! - [`hand`]: the [`HandController`] that a process steps once per control period.
//!
//! Units are SI. The thesis's ch. 4 examples (N, mm, s, unit mass) convert as
//! 10 N/mm = 1e4 N/m, 0.3 N s/mm = 300 N s/m, unit mass = 1000 kg.
//!
//! # Measurement filtering, and why
//!
//! Only the switching decision is filtered. The hysteresis logic compares the force with
//! gamma1 and gamma2, which the theorem places within a fraction of a newton of zero (for the
//! thesis example gamma2 is about 0.3 N while f_c^d = 5 N); a force sensor with 2 N of noise
//! would otherwise trigger contact in free space. A first-order low-pass
//! ([`control::LowPass`]) whose time constant the design derives from the expected noise
//! (six filtered standard deviations fit between 0 and gamma2 and between gamma1 and
//! f_c^d) removes the spurious switches; the price is a later detection, which the
//! position controller tolerates because it rests at x1^P inside the surface, where the
//! force is above gamma2, until the switch happens. The control laws themselves use the raw
//! measurements: a filter inside the force loop would add phase lag, and the noise they pass
//! on is averaged out by the finger's mass (its effect on the true force is hundredths of
//! a newton). Position noise never reaches the switching logic, which is the point of
//! switching on force: the position-switching baseline chatters under the same noise.

pub mod control;
pub mod design;
pub mod grip;
pub mod hand;
pub mod sequencer;
pub mod watchdog;

pub use control::{
    ContactDetection, FingerController, FingerGoal, FingerMeasurement, FingerOutput, Gains, Mode,
    Switching,
};
pub use design::{design, Design, DesignChoices, DesignError, DesignRequest};
pub use grip::{Grip, GripStiffness};
pub use hand::{
    CommandMode, CommandStatus, HandCommand, HandConfig, HandController, HandFingerCommand,
    PlantSample,
};
pub use sequencer::{
    Awaiting, AxisCommand, FingerMotion, FingerProgress, FingerTask, MoveKind, MoveStage,
    PlanInput, PlanarContact, PlantProgress, RegraspMove, Sequencer, SequencerConfig,
    SequencerInputs, SequencerOutput, TaskPhase, TaskTiming, TrackStatus,
};
pub use watchdog::{InputHealth, StaleInputWatchdog};

/// Most fingers of one hand (the `control/command` capacity).
pub const MAX_FINGERS: usize = 4;

/// Why a control step or the controller's construction failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ControlError {
    /// A measurement or goal holds a non-finite number.
    #[error("`{field}` holds a non-finite number")]
    NonFinite { field: &'static str },
    /// The period is not a positive finite number of seconds.
    #[error("invalid control period dt = {dt_s} s")]
    InvalidStep { dt_s: f64 },
    /// A configuration value is out of range.
    #[error("invalid controller configuration `{field}`: {reason}")]
    InvalidConfig {
        field: &'static str,
        reason: &'static str,
    },
}

#[cfg(test)]
mod tests;
