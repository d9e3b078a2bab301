//! Coulomb friction at a contact, sticking and sliding, as a regularised law: a tangential
//! spring-damper to an anchor point, capped at `mu f_n`, the anchor moved when capped.
//!
//! When a contact forms, its anchor is the object's material point under the tip. While it
//! lasts, the stretch `u` is the anchor's offset from the contact point along the edge's
//! tangent, and the trial force on the object is `f = -(k_t u + b_t u')`. If `|f| <= mu f_n`
//! the contact sticks and `f` is applied. Otherwise it slides: the applied force is the cap
//! `mu f_n` with the trial's sign, and the anchor is moved so that the spring alone gives the
//! cap (`u = -f / k_t`); the distance it moves is slip.
//!
//! Why this law:
//! - Stable: the force is a continuous, bounded function of the state (no `sign(v)` switching
//!   at zero slip speed, so no chatter and no velocity dead-band to tune), and its stiffness
//!   and damping are of the same order as the normal contact's, so the fixed-step integrator
//!   sized for the normal contact is sized for it too.
//! - Real sticking: a held object reaches a true equilibrium with a small elastic offset
//!   `|f_t| / k_t` (50 um for 0.5 N at 1e4 N/m) and does not creep, unlike a purely
//!   velocity-regularised law (`f = mu f_n tanh(v / v0)`), which needs slip to make any force
//!   and so lets every held object slide down slowly.
//! - Exact cap: `|f_t| <= mu f_n` holds at every evaluation and sliding starts exactly when the
//!   load reaches the Coulomb limit, which the slip-threshold test checks against
//!   `m g / (2 mu)`.
//!
//! It is the "bristle" or elasto-plastic idea of Dahl-type models reduced to one spring: no
//! pre-sliding hysteresis, no Stribeck effect (static and kinetic coefficients are equal).

use super::error::{non_negative, positive, GraspError};

/// The tangential spring-damper of a contact.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TangentialModel {
    /// Stiffness k_t, N/m (> 0).
    pub stiffness_n_per_m: f64,
    /// Damping b_t, N s/m (>= 0).
    pub damping_ns_per_m: f64,
}

impl TangentialModel {
    pub(crate) fn validate(&self, field: &str) -> Result<(), GraspError> {
        positive(
            &format!("{field}.stiffness_n_per_m"),
            self.stiffness_n_per_m,
        )?;
        non_negative(&format!("{field}.damping_ns_per_m"), self.damping_ns_per_m)
    }
}

/// The friction force of one evaluation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct FrictionForce {
    /// Force on the object along the contact tangent, N.
    pub(crate) force_n: f64,
    /// Whether the cap was reached (the contact slides).
    pub(crate) sliding: bool,
    /// The stretch after the anchor moved (equal to the input when sticking), m.
    pub(crate) stretch_m: f64,
}

/// The regularised Coulomb law: the tangential force for a stretch `stretch_m` (anchor minus
/// contact point, along the tangent) changing at `stretch_rate_m_per_s`, under the normal
/// force `normal_force_n` (a negative one, a pulling Kelvin-Voigt contact, allows no friction).
pub(crate) fn regularised_coulomb(
    model: &TangentialModel,
    friction_coefficient: f64,
    normal_force_n: f64,
    stretch_m: f64,
    stretch_rate_m_per_s: f64,
) -> FrictionForce {
    let cap = friction_coefficient * normal_force_n.max(0.0);
    let trial =
        -(model.stiffness_n_per_m * stretch_m + model.damping_ns_per_m * stretch_rate_m_per_s);
    if trial.abs() <= cap {
        FrictionForce {
            force_n: trial,
            sliding: false,
            stretch_m,
        }
    } else {
        let force_n = cap.copysign(trial);
        FrictionForce {
            force_n,
            sliding: true,
            stretch_m: -force_n / model.stiffness_n_per_m,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MODEL: TangentialModel = TangentialModel {
        stiffness_n_per_m: 1e4,
        damping_ns_per_m: 300.0,
    };

    #[test]
    fn sticks_below_the_cap_with_the_spring_damper_force() {
        let f = regularised_coulomb(&MODEL, 0.5, 2.0, 5e-5, 1e-3);
        assert!(!f.sliding);
        assert!((f.force_n + (0.5 + 0.3)).abs() < 1e-12, "{f:?}");
        assert_eq!(f.stretch_m, 5e-5);
    }

    #[test]
    fn slides_at_the_cap_and_moves_the_anchor() {
        let f = regularised_coulomb(&MODEL, 0.5, 2.0, -2e-4, 0.0);
        assert!(f.sliding);
        assert_eq!(f.force_n, 1.0, "exactly mu f_n");
        // The moved anchor gives the cap with the spring alone.
        assert!((MODEL.stiffness_n_per_m * f.stretch_m + f.force_n).abs() < 1e-12);
        // Pulling contacts have no friction.
        let g = regularised_coulomb(&MODEL, 0.5, -1.0, 1e-5, 0.0);
        assert!(g.sliding && g.force_n == 0.0 && g.stretch_m == 0.0);
    }
}
