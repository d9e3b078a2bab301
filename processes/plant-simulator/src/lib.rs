//! plant-simulator: the simulated hand and arm of dexpipe (thesis ch. 4).
//!
//! Each finger is the reduced model of thesis eq. 4.3 with its mass made explicit,
//! `m x'' = u - f_c`, along its closing axis (surface at `x = 0`, penetration `x > 0`), with
//! the Kelvin-Voigt contact of eq. 4.4 (`f_c = k_c x1 + b_c x2` for `x1 >= 0`, else 0) or its
//! unilateral variant where the surface cannot pull ([`ContactKind`]). The state is advanced
//! by a fixed-step integrator (classical Runge-Kutta on sub-steps of the control period; the
//! actuator command is held over the period, zero-order hold, as a real plant sees it).
//! Measurements carry seeded Gaussian noise on force, position and (optionally) velocity
//! ([`NoiseConfig`], [`GaussianNoise`]). The plant also plays the arm: a scripted camera
//! approach ([`CameraPath`]) and a scripted object orientation ([`ObjectPath`]), and it decides
//! whether the object is held or slipping ([`GripConfig`]).
//!
//! Commands are validated: a command with a non-finite number or the wrong number of fingers
//! is rejected, counted, and the last valid command stays applied. A `safe` command (the
//! controller's stale-input state) engages the plant's own retract servo, as real hardware's
//! low-level position hold would.
//!
//! Nothing here reads a clock or sleeps: [`Plant::step`] advances simulated time by the `dt`
//! it is given, so the process decides the pacing (real time, or faster for tests).

mod finger;
pub mod grasp;
mod noise;
mod paths;

pub use finger::{ContactKind, ContactModel, FingerConfig, FingerTruth};
pub use noise::GaussianNoise;
pub use paths::{CameraKeyframe, CameraPath, ObjectKeyframe, ObjectPath, Transform};

use finger::Finger;

/// Most fingers of one hand (the `plant/state` capacity).
pub const MAX_FINGERS: usize = 4;

/// Why the plant could not be built, stepped or commanded.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlantError {
    /// A configuration value is out of range.
    #[error("invalid plant configuration `{field}`: {reason}")]
    InvalidConfig { field: String, reason: &'static str },
    /// The step length is not a positive finite number of seconds (at most 1 s).
    #[error("invalid step dt = {dt_s} s: must be finite, positive and at most 1 s")]
    InvalidStep { dt_s: f64 },
    /// A command was rejected; the previous valid command stays applied.
    #[error("command rejected at `{field}`: {reason}")]
    RejectedCommand {
        field: &'static str,
        reason: &'static str,
    },
}

/// Standard deviations of the measurement noise (0 = exact); also the plant's settings
/// table `[noise]`, whose force noise is `[hand]`'s (`force_sigma_n` is filled from it, never
/// read from the table).
#[derive(Debug, Clone, Copy, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NoiseConfig {
    /// On the measured contact force, N.
    #[serde(skip)]
    pub force_sigma_n: f64,
    /// On the measured position, m.
    pub position_sigma_m: f64,
    /// On the measured velocity, m/s.
    pub velocity_sigma_m_per_s: f64,
    /// Seed of the noise stream.
    pub seed: u64,
}

impl Default for NoiseConfig {
    fn default() -> Self {
        Self {
            force_sigma_n: 0.0,
            position_sigma_m: 0.0,
            velocity_sigma_m_per_s: 0.0,
            seed: 1,
        }
    }
}

/// What decides whether the object is held: Coulomb friction at the finger contacts against
/// the object's weight. A deliberately simple model: the object is held while at least
/// `min_contacts` fingers touch it and the friction they can transmit, mu times the sum of the
/// normal forces, is at least the weight; with some contact but too little force it slips.
/// (The exact friction-cone balance is the force allocator's business, thesis ch. 2.)
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GripConfig {
    /// Coulomb friction coefficient mu.
    pub friction_coefficient: f64,
    /// Object mass, kg.
    pub object_mass_kg: f64,
    /// Gravity, m/s^2.
    pub gravity_m_per_s2: f64,
    /// Fingers in contact needed to hold.
    pub min_contacts: usize,
}

impl Default for GripConfig {
    fn default() -> Self {
        Self {
            friction_coefficient: 0.3,
            object_mass_kg: 0.1,
            gravity_m_per_s2: 9.81,
            min_contacts: 2,
        }
    }
}

/// The plant's own retract servo, engaged by a `safe` command:
/// `u = -k (x - x_set) - d v` with the command's position set-point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SafeRetract {
    /// Stiffness, N/m.
    pub stiffness_n_per_m: f64,
    /// Damping, N s/m.
    pub damping_ns_per_m: f64,
}

/// Everything that defines a simulation run.
#[derive(Debug, Clone, PartialEq)]
pub struct PlantConfig {
    /// One entry per finger (1 to [`MAX_FINGERS`]).
    pub fingers: Vec<FingerConfig>,
    /// Nominal control period, s (1 ms = 1 kHz).
    pub period_s: f64,
    /// Integrator sub-steps per nominal period.
    pub substeps: u32,
    /// Measurement noise.
    pub noise: NoiseConfig,
    /// Scripted camera motion.
    pub camera_path: CameraPath,
    /// Scripted object orientation.
    pub object_path: ObjectPath,
    /// Held/slipping decision.
    pub grip: GripConfig,
    /// Retract servo for safe commands.
    pub safe_retract: SafeRetract,
}

impl PlantConfig {
    /// A single finger with the given contact and mass, 1 kHz, 10 sub-steps, no noise,
    /// a still camera and object.
    pub fn single_finger(finger: FingerConfig) -> Self {
        let m = finger.mass_kg;
        Self {
            fingers: vec![finger],
            period_s: 1e-3,
            substeps: 10,
            noise: NoiseConfig::default(),
            camera_path: CameraPath::still([0.0, 0.0, 0.3]),
            object_path: ObjectPath::fixed(),
            grip: GripConfig::default(),
            // About 5 rad/s per unit of mass, critically damped.
            safe_retract: SafeRetract {
                stiffness_n_per_m: 25.0 * m,
                damping_ns_per_m: 10.0 * m,
            },
        }
    }
}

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

/// The command for one finger.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FingerCommand {
    /// Actuator force u, N.
    pub actuator_force_n: f64,
    /// Position set-point, m (the retract target of a safe command).
    pub position_setpoint_m: f64,
    /// Mode.
    pub mode: FingerMode,
}

/// One measured finger, as published on `plant/state`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FingerMeasurement {
    /// Measured position, m.
    pub position_m: f64,
    /// Measured velocity, m/s.
    pub velocity_m_per_s: f64,
    /// Measured contact force, N.
    pub force_n: f64,
    /// Whether the finger touches the object (true state, not noisy).
    pub in_contact: bool,
}

/// What the plant says of the object.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ObjectStatus {
    /// Not touched by enough fingers.
    Free,
    /// Held.
    Held,
    /// Touched but the friction does not hold the weight.
    Slipping,
}

/// Health of the plant.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PlantStatus {
    /// Normal operation.
    Ok,
    /// The last command was rejected (the one before it is still applied).
    Fault,
}

/// A snapshot of the plant, as published on `plant/state`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlantState {
    /// Simulated time, s.
    pub time_s: f64,
    /// Simulated time, ns.
    pub time_ns: u64,
    /// Valid entries of `fingers` and `truth`.
    pub num_fingers: usize,
    /// Measured fingers (with noise).
    pub fingers: [FingerMeasurement; MAX_FINGERS],
    /// True fingers (for logging and tests; not for the controller).
    pub truth: [FingerTruth; MAX_FINGERS],
    /// Camera pose.
    pub world_from_camera: Transform,
    /// Object pose.
    pub world_from_object: Transform,
    /// The camera has reached the end of its scripted approach (the pre-grasp pose).
    pub approach_complete: bool,
    /// Held, slipping or free.
    pub object_status: ObjectStatus,
    /// Health.
    pub status: PlantStatus,
    /// Commands rejected so far.
    pub rejected_commands: u64,
}

/// The simulated plant.
#[derive(Debug, Clone)]
pub struct Plant {
    config: PlantConfig,
    fingers: Vec<Finger>,
    commands: [FingerCommand; MAX_FINGERS],
    safe: bool,
    time_ns: u64,
    noise: GaussianNoise,
    rejected_commands: u64,
    last_rejected: bool,
}

impl Plant {
    /// Validates `config` and builds the plant at time 0.
    pub fn new(config: PlantConfig) -> Result<Self, PlantError> {
        let bad = |field: &str, reason: &'static str| PlantError::InvalidConfig {
            field: field.to_string(),
            reason,
        };
        if config.fingers.is_empty() || config.fingers.len() > MAX_FINGERS {
            return Err(bad("fingers", "needs 1 to 4 fingers"));
        }
        for (i, f) in config.fingers.iter().enumerate() {
            f.validate(i)?;
        }
        if !(config.period_s.is_finite() && config.period_s > 0.0 && config.period_s <= 1.0) {
            return Err(bad("period_s", "must be in (0, 1] s"));
        }
        if config.substeps == 0 || config.substeps > 10_000 {
            return Err(bad("substeps", "must be in 1..=10000"));
        }
        let n = config.noise;
        for (field, v) in [
            ("noise.force_sigma_n", n.force_sigma_n),
            ("noise.position_sigma_m", n.position_sigma_m),
            ("noise.velocity_sigma_m_per_s", n.velocity_sigma_m_per_s),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(bad(field, "must be finite and non-negative"));
            }
        }
        let g = config.grip;
        if !(g.friction_coefficient.is_finite() && g.friction_coefficient >= 0.0) {
            return Err(bad(
                "grip.friction_coefficient",
                "must be finite and non-negative",
            ));
        }
        if !(g.object_mass_kg.is_finite() && g.object_mass_kg >= 0.0) {
            return Err(bad(
                "grip.object_mass_kg",
                "must be finite and non-negative",
            ));
        }
        if !(g.gravity_m_per_s2.is_finite() && g.gravity_m_per_s2 >= 0.0) {
            return Err(bad(
                "grip.gravity_m_per_s2",
                "must be finite and non-negative",
            ));
        }
        let s = config.safe_retract;
        if !(s.stiffness_n_per_m.is_finite()
            && s.stiffness_n_per_m >= 0.0
            && s.damping_ns_per_m.is_finite()
            && s.damping_ns_per_m >= 0.0)
        {
            return Err(bad("safe_retract", "gains must be finite and non-negative"));
        }
        Ok(Self {
            fingers: config.fingers.iter().copied().map(Finger::new).collect(),
            noise: GaussianNoise::new(config.noise.seed),
            config,
            commands: [FingerCommand::default(); MAX_FINGERS],
            safe: false,
            time_ns: 0,
            rejected_commands: 0,
            last_rejected: false,
        })
    }

    /// Number of fingers.
    pub fn num_fingers(&self) -> usize {
        self.fingers.len()
    }

    /// Simulated time, s.
    pub fn time_s(&self) -> f64 {
        self.time_ns as f64 * 1e-9
    }

    /// Simulated time, ns (each step adds its `dt` rounded to the nanosecond).
    pub fn time_ns(&self) -> u64 {
        self.time_ns
    }

    /// Commands rejected so far.
    pub fn rejected_commands(&self) -> u64 {
        self.rejected_commands
    }

    /// The command applied now (the last valid one).
    pub fn applied_command(&self) -> (&[FingerCommand], bool) {
        (&self.commands[..self.fingers.len()], self.safe)
    }

    /// Applies a command from now on. `fingers` must hold one entry per finger with finite
    /// numbers; otherwise the command is rejected, counted, and the previous one kept.
    /// `safe` engages the retract servo toward each finger's `position_setpoint_m`.
    pub fn apply_command(
        &mut self,
        fingers: &[FingerCommand],
        safe: bool,
    ) -> Result<(), PlantError> {
        let verdict = if fingers.len() != self.fingers.len() {
            Err(PlantError::RejectedCommand {
                field: "fingers",
                reason: "wrong number of fingers",
            })
        } else if !fingers.iter().all(|f| f.actuator_force_n.is_finite()) {
            Err(PlantError::RejectedCommand {
                field: "fingers.actuator_force_n",
                reason: "not a finite number",
            })
        } else if !fingers.iter().all(|f| f.position_setpoint_m.is_finite()) {
            Err(PlantError::RejectedCommand {
                field: "fingers.position_setpoint_m",
                reason: "not a finite number",
            })
        } else {
            Ok(())
        };
        match verdict {
            Ok(()) => {
                self.commands[..fingers.len()].copy_from_slice(fingers);
                self.safe = safe;
                self.last_rejected = false;
                Ok(())
            }
            Err(e) => {
                self.rejected_commands += 1;
                self.last_rejected = true;
                Err(e)
            }
        }
    }

    /// Advances the simulation by `dt_s` with the applied command held constant, in equal
    /// Runge-Kutta sub-steps no longer than `period_s / substeps`.
    pub fn step(&mut self, dt_s: f64) -> Result<(), PlantError> {
        if !(dt_s.is_finite() && dt_s > 0.0 && dt_s <= 1.0) {
            return Err(PlantError::InvalidStep { dt_s });
        }
        let h_max = self.config.period_s / f64::from(self.config.substeps);
        let n = ((dt_s / h_max) - 1e-9).ceil().max(1.0) as u64;
        let h = dt_s / n as f64;
        let retract = self.config.safe_retract;
        for (finger, command) in self.fingers.iter_mut().zip(self.commands.iter()) {
            let command = *command;
            let safe = self.safe;
            let u = move |x: f64, v: f64| {
                if safe {
                    -retract.stiffness_n_per_m * (x - command.position_setpoint_m)
                        - retract.damping_ns_per_m * v
                } else {
                    match command.mode {
                        FingerMode::Off => 0.0,
                        FingerMode::Position | FingerMode::Force => command.actuator_force_n,
                    }
                }
            };
            for _ in 0..n {
                finger.rk4(h, &u);
            }
        }
        self.time_ns += (dt_s * 1e9).round() as u64;
        Ok(())
    }

    /// The plant state now, drawing fresh measurement noise.
    pub fn state(&mut self) -> PlantState {
        let mut fingers = [FingerMeasurement::default(); MAX_FINGERS];
        let mut truth = [FingerTruth {
            position_m: 0.0,
            velocity_m_per_s: 0.0,
            force_n: 0.0,
            in_contact: false,
        }; MAX_FINGERS];
        let noise = self.config.noise;
        for ((finger, m), t) in self
            .fingers
            .iter()
            .zip(fingers.iter_mut())
            .zip(truth.iter_mut())
        {
            *t = finger.truth();
            *m = FingerMeasurement {
                position_m: t.position_m + self.noise.normal(noise.position_sigma_m),
                velocity_m_per_s: t.velocity_m_per_s
                    + self.noise.normal(noise.velocity_sigma_m_per_s),
                force_n: t.force_n + self.noise.normal(noise.force_sigma_n),
                in_contact: t.in_contact,
            };
        }
        let n = self.fingers.len();
        let time_s = self.time_s();
        PlantState {
            time_s,
            time_ns: self.time_ns,
            num_fingers: n,
            fingers,
            truth,
            world_from_camera: self.config.camera_path.world_from_camera(time_s),
            world_from_object: self.config.object_path.world_from_object(time_s),
            approach_complete: time_s >= self.config.camera_path.end_time_s(),
            object_status: grip_status(&self.config.grip, &truth[..n]),
            status: if self.last_rejected {
                PlantStatus::Fault
            } else {
                PlantStatus::Ok
            },
            rejected_commands: self.rejected_commands,
        }
    }

    /// The contact models of the fingers (e.g. for the controller design).
    pub fn contact_model(&self, finger: usize) -> Option<ContactModel> {
        self.fingers.get(finger).map(|f| f.config().contact)
    }
}

/// The held/slipping decision of [`GripConfig`] on the true finger states.
pub fn grip_status(grip: &GripConfig, fingers: &[FingerTruth]) -> ObjectStatus {
    let touching: Vec<&FingerTruth> = fingers
        .iter()
        .filter(|f| f.in_contact && f.force_n > 0.0)
        .collect();
    if touching.is_empty() {
        return ObjectStatus::Free;
    }
    let normal_sum: f64 = touching.iter().map(|f| f.force_n).sum();
    let weight = grip.object_mass_kg * grip.gravity_m_per_s2;
    if touching.len() >= grip.min_contacts && grip.friction_coefficient * normal_sum >= weight {
        ObjectStatus::Held
    } else {
        ObjectStatus::Slipping
    }
}

#[cfg(test)]
mod tests;
