//! One finger: m x'' = u - f_c along its closing axis, with the Kelvin-Voigt contact of
//! thesis eq. 4.4, integrated with a fixed step.

use crate::PlantError;

pub use dexpipe_world::ContactKind;

/// The viscoelastic contact of one finger.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactModel {
    /// Elastic coefficient k_c, N/m.
    pub stiffness_n_per_m: f64,
    /// Viscous coefficient b_c, N s/m.
    pub damping_ns_per_m: f64,
    /// Thesis model or unilateral.
    pub kind: ContactKind,
}

impl ContactModel {
    /// The contact force for penetration `penetration_m` (> 0 inside the surface) and
    /// velocity `velocity_m_per_s`, N.
    pub fn force_n(&self, penetration_m: f64, velocity_m_per_s: f64) -> f64 {
        if penetration_m < 0.0 {
            return 0.0;
        }
        let f = self.stiffness_n_per_m * penetration_m + self.damping_ns_per_m * velocity_m_per_s;
        match self.kind {
            ContactKind::KelvinVoigt => f,
            ContactKind::Unilateral => f.max(0.0),
        }
    }
}

/// Parameters of one finger.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FingerConfig {
    /// Moving mass along the closing axis (the reduced model of thesis eq. 4.3), kg.
    pub mass_kg: f64,
    /// Contact with the object.
    pub contact: ContactModel,
    /// Initial position (surface at 0, penetration > 0), m.
    pub initial_position_m: f64,
    /// Initial velocity, m/s.
    pub initial_velocity_m_per_s: f64,
}

impl FingerConfig {
    pub(crate) fn validate(&self, index: usize) -> Result<(), PlantError> {
        let bad = |field: &'static str, reason: &'static str| PlantError::InvalidConfig {
            field: format!("fingers[{index}].{field}"),
            reason,
        };
        if !(self.mass_kg.is_finite() && self.mass_kg > 0.0) {
            return Err(bad("mass_kg", "must be finite and positive"));
        }
        if !(self.contact.stiffness_n_per_m.is_finite() && self.contact.stiffness_n_per_m > 0.0) {
            return Err(bad(
                "contact.stiffness_n_per_m",
                "must be finite and positive",
            ));
        }
        if !(self.contact.damping_ns_per_m.is_finite() && self.contact.damping_ns_per_m >= 0.0) {
            return Err(bad(
                "contact.damping_ns_per_m",
                "must be finite and non-negative",
            ));
        }
        if !self.initial_position_m.is_finite() {
            return Err(bad("initial_position_m", "must be finite"));
        }
        if !self.initial_velocity_m_per_s.is_finite() {
            return Err(bad("initial_velocity_m_per_s", "must be finite"));
        }
        Ok(())
    }
}

/// The true (noise-free) state of one finger.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FingerTruth {
    /// Position, m (surface at 0, penetration > 0).
    pub position_m: f64,
    /// Velocity, m/s.
    pub velocity_m_per_s: f64,
    /// Contact force f_c, N.
    pub force_n: f64,
    /// Whether the finger is inside the surface (x1 >= 0).
    pub in_contact: bool,
}

/// The dynamics of one finger.
#[derive(Debug, Clone)]
pub struct Finger {
    config: FingerConfig,
    position_m: f64,
    velocity_m_per_s: f64,
}

impl Finger {
    pub(crate) fn new(config: FingerConfig) -> Self {
        Self {
            config,
            position_m: config.initial_position_m,
            velocity_m_per_s: config.initial_velocity_m_per_s,
        }
    }

    pub(crate) fn config(&self) -> &FingerConfig {
        &self.config
    }

    /// The true state now.
    pub fn truth(&self) -> FingerTruth {
        FingerTruth {
            position_m: self.position_m,
            velocity_m_per_s: self.velocity_m_per_s,
            force_n: self
                .config
                .contact
                .force_n(self.position_m, self.velocity_m_per_s),
            in_contact: self.position_m >= 0.0,
        }
    }

    fn acceleration(&self, x: f64, v: f64, u: &dyn Fn(f64, f64) -> f64) -> f64 {
        (u(x, v) - self.config.contact.force_n(x, v)) / self.config.mass_kg
    }

    /// Advances by `h` seconds with one classical Runge-Kutta step; `u(x, v)` is the actuator
    /// force (constant for a commanded force, a state feedback for the safe retract servo).
    pub(crate) fn rk4(&mut self, h: f64, u: &dyn Fn(f64, f64) -> f64) {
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
