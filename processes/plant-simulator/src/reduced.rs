//! The reduced model of one finger against a fixed surface (thesis eq. 4.3-4.4),
//! `m x'' = u - f_c(x, x')` with the surface at `x = 0` (penetration `x > 0`), integrated by
//! classical Runge-Kutta. The thesis's own ch. 4 setting, kept for reproducing its figures
//! (`dexpipe-tool simulate-contact`); the pipeline's plant is the physical grasp
//! ([`crate::HandPlant`]), whose fingers press on a movable object instead.

use crate::{ContactModel, PlantError};

/// One finger of the reduced model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReducedFinger {
    /// Moving mass, kg.
    mass_kg: f64,
    /// The contact with the surface.
    contact: ContactModel,
    /// Position, m (surface at 0, penetration > 0).
    position_m: f64,
    /// Velocity, m/s.
    velocity_m_per_s: f64,
}

/// The true state of a [`ReducedFinger`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReducedTruth {
    /// Position, m (surface at 0, penetration > 0).
    pub position_m: f64,
    /// Velocity, m/s.
    pub velocity_m_per_s: f64,
    /// Contact force f_c, N.
    pub force_n: f64,
    /// The finger is inside the surface (x >= 0).
    pub in_contact: bool,
}

impl ReducedFinger {
    /// A finger of `mass_kg` on `contact`, at `position_m` with `velocity_m_per_s`.
    pub fn new(
        mass_kg: f64,
        contact: ContactModel,
        position_m: f64,
        velocity_m_per_s: f64,
    ) -> Result<Self, PlantError> {
        let bad = |field: &str, reason: &'static str| PlantError::InvalidConfig {
            field: field.to_string(),
            reason: reason.to_string(),
        };
        if !(mass_kg.is_finite() && mass_kg > 0.0) {
            return Err(bad("mass_kg", "must be finite and positive"));
        }
        if !(contact.stiffness_n_per_m.is_finite() && contact.stiffness_n_per_m > 0.0) {
            return Err(bad("kc_n_per_m", "must be finite and positive"));
        }
        if !(contact.damping_ns_per_m.is_finite() && contact.damping_ns_per_m >= 0.0) {
            return Err(bad("bc_ns_per_m", "must be finite and non-negative"));
        }
        if !(position_m.is_finite() && velocity_m_per_s.is_finite()) {
            return Err(bad("x0_m", "position and velocity must be finite"));
        }
        Ok(Self {
            mass_kg,
            contact,
            position_m,
            velocity_m_per_s,
        })
    }

    /// The true state now.
    pub fn truth(&self) -> ReducedTruth {
        ReducedTruth {
            position_m: self.position_m,
            velocity_m_per_s: self.velocity_m_per_s,
            force_n: self.contact.force_n(self.position_m, self.velocity_m_per_s),
            in_contact: self.position_m >= 0.0,
        }
    }

    fn acceleration(&self, x: f64, v: f64, u: f64) -> f64 {
        (u - self.contact.force_n(x, v)) / self.mass_kg
    }

    /// Advances `period_s` under the actuator force `actuator_force_n` (held over the period)
    /// in `substeps` equal Runge-Kutta steps.
    pub fn step(&mut self, actuator_force_n: f64, period_s: f64, substeps: u32) {
        let h = period_s / f64::from(substeps.max(1));
        let u = actuator_force_n;
        for _ in 0..substeps.max(1) {
            let (x, v) = (self.position_m, self.velocity_m_per_s);
            let a1 = self.acceleration(x, v, u);
            let (x2, v2) = (x + 0.5 * h * v, v + 0.5 * h * a1);
            let a2 = self.acceleration(x2, v2, u);
            let (x3, v3) = (x + 0.5 * h * v2, v + 0.5 * h * a2);
            let a3 = self.acceleration(x3, v3, u);
            let (x4, v4) = (x + h * v3, v + h * a3);
            let a4 = self.acceleration(x4, v4, u);
            self.position_m = x + h / 6.0 * (v + 2.0 * v2 + 2.0 * v3 + v4);
            self.velocity_m_per_s = v + h / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ContactKind;

    #[test]
    fn a_constant_push_settles_at_the_static_penetration() {
        let contact = ContactModel {
            stiffness_n_per_m: 1e4,
            damping_ns_per_m: 300.0,
            kind: ContactKind::KelvinVoigt,
        };
        let mut f = ReducedFinger::new(1.0, contact, -1e-3, 0.0).expect("finger");
        for _ in 0..20_000 {
            f.step(5.0, 1e-3, 10);
        }
        let t = f.truth();
        assert!(t.in_contact);
        assert!((t.position_m - 5e-4).abs() < 1e-6, "{t:?}");
        assert!((t.force_n - 5.0).abs() < 1e-3, "{t:?}");
        assert!(ReducedFinger::new(0.0, contact, 0.0, 0.0).is_err());
    }
}
