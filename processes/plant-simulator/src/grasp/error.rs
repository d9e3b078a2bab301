//! The typed error of the physical grasp model: which input was refused, and why.

/// Why a grasp model could not be built, commanded or simulated.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GraspError {
    /// The object's polygon is unusable (too few vertices, a non-finite coordinate, no area).
    #[error("invalid polygon: {reason}")]
    InvalidPolygon {
        /// What is wrong with it.
        reason: &'static str,
    },
    /// A parameter is out of range (a mass or friction coefficient that is not positive, a
    /// non-finite number, a period that is not a positive number of seconds, ...).
    #[error("invalid parameter `{field}`: {reason}")]
    InvalidParameter {
        /// The parameter, as a path (`fingers[1].mass_kg`).
        field: String,
        /// The rule it breaks.
        reason: &'static str,
    },
    /// A contact point lies farther from the object's boundary than allowed.
    #[error(
        "contact {contact}: point is {distance_m} m off the object's boundary (at most {limit_m} m)"
    )]
    PointOffBoundary {
        /// Index of the contact.
        contact: usize,
        /// Its distance to the boundary, m.
        distance_m: f64,
        /// The largest distance allowed, m.
        limit_m: f64,
    },
    /// A contact normal (or closing direction) is not a unit vector.
    #[error("contact {contact}: normal has length {norm}, not 1")]
    NormalNotUnit {
        /// Index of the contact.
        contact: usize,
        /// Its length.
        norm: f64,
    },
    /// A contact normal (or closing direction) does not point into the object.
    #[error("contact {contact}: normal does not point into the object")]
    NormalNotInward {
        /// Index of the contact.
        contact: usize,
    },
    /// A contact's normal force is negative (or not a number).
    #[error("contact {contact}: normal force {force_n} N is negative or not finite")]
    NegativeForce {
        /// Index of the contact.
        contact: usize,
        /// The force asked for, N.
        force_n: f64,
    },
    /// A grasp with no contact at all.
    #[error("no contacts: a grasp needs at least one")]
    NoContacts,
    /// More fingers than the hand has.
    #[error("{count} fingers given, at most {max}")]
    TooManyFingers {
        /// Fingers given.
        count: usize,
        /// The capacity.
        max: usize,
    },
    /// A closing axis never meets the object.
    #[error("finger {finger}: its closing axis misses the object")]
    AxisMissesObject {
        /// Index of the finger.
        finger: usize,
    },
    /// The simulation produced a non-finite state (it should not: report it).
    #[error("the simulation diverged at t = {time_s} s")]
    Diverged {
        /// Simulated time, s.
        time_s: f64,
    },
    /// A command was refused; nothing was applied.
    #[error("command rejected: {reason}")]
    RejectedCommand {
        /// Why.
        reason: &'static str,
    },
}

/// Shorthand for [`GraspError::InvalidParameter`].
pub(crate) fn invalid(field: impl Into<String>, reason: &'static str) -> GraspError {
    GraspError::InvalidParameter {
        field: field.into(),
        reason,
    }
}

/// `Ok` if `value` is finite and positive, else [`GraspError::InvalidParameter`] for `field`.
pub(crate) fn positive(field: &str, value: f64) -> Result<(), GraspError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(invalid(field, "must be finite and positive"))
    }
}

/// `Ok` if `value` is finite and not negative, else [`GraspError::InvalidParameter`].
pub(crate) fn non_negative(field: &str, value: f64) -> Result<(), GraspError> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(invalid(field, "must be finite and non-negative"))
    }
}
