//! The typed error of the hand plant: a configuration it refuses, a command it rejects, or the
//! physics' own error.

use crate::grasp::GraspError;

/// Why the hand plant could not be built, commanded or stepped.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlantError {
    /// A configuration value is out of range.
    #[error("invalid plant configuration `{field}`: {reason}")]
    InvalidConfig {
        /// The value, as a path (`noise.position_sigma_m`).
        field: String,
        /// The rule it breaks.
        reason: String,
    },
    /// A command was rejected; the previous valid command stays applied.
    #[error("command rejected at `{field}`: {reason}")]
    RejectedCommand {
        /// The field at fault.
        field: &'static str,
        /// Why.
        reason: &'static str,
    },
    /// A Place or Slide command's pre-shape is not one the finger can reach (off the
    /// boundary, a direction that is not a unit vector into the object); the previous valid
    /// command stays applied.
    #[error("command rejected: finger {finger}'s pre-shape: {source}")]
    RejectedPreShape {
        /// The finger.
        finger: usize,
        /// What the physics says of the pre-shape.
        source: GraspError,
    },
    /// The physical model refused its configuration or failed to step.
    #[error(transparent)]
    Grasp(#[from] GraspError),
}

/// Shorthand for [`PlantError::InvalidConfig`].
pub(crate) fn invalid_config(field: impl Into<String>, reason: impl Into<String>) -> PlantError {
    PlantError::InvalidConfig {
        field: field.into(),
        reason: reason.into(),
    }
}
