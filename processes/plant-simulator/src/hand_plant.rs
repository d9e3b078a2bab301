//! The simulated hand and arm, per control period: the physical grasp ([`GraspPlant`]) with
//! the fingers' commands applied, the measurements it publishes (with seeded noise), the
//! camera's scripted approach and the support the object starts on.
//!
//! - Start: finger `i` of `n` closes along the ray from the object's centroid at
//!   `90 deg + i 360 deg / n` (world frame; finger 0 above the object): its axis origin is
//!   where that ray leaves the boundary, its direction points back toward the centroid, and
//!   its tip starts at `initial_position_m` (outside when negative), at rest. That axis is
//!   pre-shape 0, reached. The object rests on its support (kinematic: the fingers press on
//!   it, it does not move, the verdict is Free).
//! - Commands ([`HandPlant::apply_command`]) are validated whole: the finger count, finite
//!   numbers, and the pre-shape of every Place or Slide finger (within 1 mm of the boundary,
//!   a unit direction into the object). A rejected command is counted and the previous one
//!   stays applied. A finger whose `preshape_id` differs from the last one commanded starts
//!   its motion (Place: [`GraspPlant::preshape`], Slide: [`GraspPlant::slide`], Hold: the id
//!   counts as reached at once); the id is reported reached once the motion is complete. The
//!   first Ok command whose phase holds the object releases the support, unless `lift` is
//!   off (a fixed object for contact regulation; the verdict then stays Free) (the arm lifts the
//!   object once the hand holds it), and the grasp is established then.
//! - A safe command (the controller's stale-input state) engages the plant's own retract
//!   servo on every finger, `u = -k (s - s_set) - d v` toward the command's position
//!   set-point, as real hardware's low-level position hold would; it starts no motion and
//!   releases nothing. A hold command (the controller's inputs went stale a moment ago) is
//!   not applied at all: the node keeps the last applied command, as real hardware would.
//! - [`HandPlant::step`] advances one control period with each finger's actuator force held
//!   over it (zero-order hold); [`HandPlant::state`] reads the fingers with Gaussian noise on
//!   position, velocity and force, and reports the verdict, the object's pose and every
//!   contact's truth.
//!
//! Nothing reads a clock or sleeps: the process decides the pacing.

use crate::command::{FingerCommand, FingerMode, FingerMotion, HandPhase};
use crate::config::{HandPlantConfig, NoiseConfig, SafeRetract};
use crate::error::{invalid_config, PlantError};
use crate::grasp::body::RigidObject;
use crate::grasp::{
    ClosingAxis, FingerSpec, GraspPlant, GraspPlantConfig, GraspTruth, Pose2, Verdict,
};
use crate::noise::GaussianNoise;
use crate::paths::{CameraPath, Transform};
use crate::MAX_FINGERS;

/// One measured finger, as published on `plant/state`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FingerMeasurement {
    /// Tip position along the closing axis from its origin (the planned contact point),
    /// inward positive, with noise, m.
    pub position_m: f64,
    /// Tip velocity along the axis, with noise, m/s.
    pub velocity_m_per_s: f64,
    /// The contact force along the axis (the finger's force sensor), with noise, N.
    pub force_n: f64,
    /// The tip touches the object (true state).
    pub in_contact: bool,
    /// The id of the last commanded pre-shape whose motion is complete (0: the initial axis).
    pub preshape_id: u32,
    /// A Place or Slide motion runs.
    pub moving: bool,
    /// The contact is at the friction cap (true state).
    pub sliding: bool,
    /// Friction force on the object along the boundary tangent (true state), N.
    pub tangential_force_n: f64,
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
    /// Valid entries of `fingers`.
    pub num_fingers: usize,
    /// Measured fingers.
    pub fingers: [FingerMeasurement; MAX_FINGERS],
    /// The physics' truth: the object and every contact (for tests and logging, not for the
    /// controller).
    pub truth: GraspTruth,
    /// Camera pose.
    pub world_from_camera: Transform,
    /// Object pose: a rotation about the world z axis and a translation in the plane z = 0.
    pub world_from_object: Transform,
    /// The camera has reached the end of its scripted approach (the pre-grasp pose).
    pub approach_complete: bool,
    /// Free (never grasped), Held, Slipping or Dropped.
    pub verdict: Verdict,
    /// Largest displacement of the object since the grasp was established, m.
    pub max_displacement_m: f64,
    /// Largest rotation of the object since the grasp was established, rad.
    pub max_rotation_rad: f64,
    /// First time the grasp was not held, ns.
    pub first_slip_ns: Option<u64>,
    /// Health.
    pub status: PlantStatus,
    /// Commands rejected so far.
    pub rejected_commands: u64,
}

/// The simulated hand plant.
#[derive(Debug, Clone)]
pub struct HandPlant {
    grasp: GraspPlant,
    camera_path: CameraPath,
    noise_config: NoiseConfig,
    safe_retract: SafeRetract,
    noise: GaussianNoise,
    commands: [FingerCommand; MAX_FINGERS],
    safe: bool,
    /// The last pre-shape id commanded, per finger.
    commanded_preshape: [u32; MAX_FINGERS],
    /// The last pre-shape id whose motion is complete, per finger.
    reached_preshape: [u32; MAX_FINGERS],
    rejected_commands: u64,
    last_rejected: bool,
    /// Whether the support is released once the hand holds the object.
    lift: bool,
}

/// Nanoseconds of `time_s` (simulated time is never negative).
fn nanoseconds(time_s: f64) -> u64 {
    (time_s * 1e9).round() as u64
}

/// `pose` as a 4x4 row-major transform: a rotation about z and a translation in z = 0.
fn planar_transform(pose: &Pose2) -> Transform {
    let (s, c) = pose.theta_rad.sin_cos();
    [
        [c, -s, 0.0, pose.x_m],
        [s, c, 0.0, pose.y_m],
        [0.0, 0.0, 1.0, 0.0],
        [0.0, 0.0, 0.0, 1.0],
    ]
}

/// The initial closing axes of the module doc.
fn initial_axes(config: &HandPlantConfig) -> Result<Vec<ClosingAxis>, PlantError> {
    let object = RigidObject::new(&config.object)?;
    let n = config.fingers as f64;
    (0..config.fingers)
        .map(|i| {
            let angle = std::f64::consts::FRAC_PI_2 + std::f64::consts::TAU * i as f64 / n;
            let u = [angle.cos(), angle.sin()];
            let origin_world_m = object.ray_exit_world_m(u).ok_or_else(|| {
                invalid_config("object", format!("finger {i}'s ray misses the boundary"))
            })?;
            Ok(ClosingAxis {
                origin_world_m,
                direction_world: [-u[0], -u[1]],
            })
        })
        .collect()
}

impl HandPlant {
    /// Validates `config` and builds the plant at time 0, the object on its support.
    pub fn new(config: HandPlantConfig) -> Result<Self, PlantError> {
        config.validate()?;
        let fingers = initial_axes(&config)?
            .into_iter()
            .map(|axis| FingerSpec {
                params: config.finger,
                axis,
                position_m: config.initial_position_m,
                velocity_m_per_s: config.initial_velocity_m_per_s,
            })
            .collect();
        let mut grasp_config = GraspPlantConfig::new(config.object, fingers);
        grasp_config.friction_coefficient = config.friction_coefficient;
        grasp_config.gravity_m_per_s2 = config.gravity_m_per_s2;
        grasp_config.period_s = config.period_s;
        grasp_config.min_substeps = config.min_substeps;
        grasp_config.preshape_motion = config.preshape_motion;
        grasp_config.external_wrench = config.external_wrench;
        grasp_config.verdict = config.verdict;
        grasp_config.establish_min_contacts = 0;
        grasp_config.supported = true;
        Ok(Self {
            grasp: GraspPlant::new(grasp_config)?,
            camera_path: config.camera_path,
            noise_config: config.noise,
            safe_retract: config.safe_retract,
            noise: GaussianNoise::new(config.noise.seed),
            commands: [FingerCommand::default(); MAX_FINGERS],
            safe: false,
            commanded_preshape: [0; MAX_FINGERS],
            reached_preshape: [0; MAX_FINGERS],
            rejected_commands: 0,
            last_rejected: false,
            lift: config.lift,
        })
    }

    /// Number of fingers.
    pub fn num_fingers(&self) -> usize {
        self.grasp.num_fingers()
    }

    /// Simulated time, s.
    pub fn time_s(&self) -> f64 {
        self.grasp.time_s()
    }

    /// Simulated time, ns.
    pub fn time_ns(&self) -> u64 {
        nanoseconds(self.grasp.time_s())
    }

    /// The physics.
    pub fn grasp(&self) -> &GraspPlant {
        &self.grasp
    }

    /// Commands rejected so far.
    pub fn rejected_commands(&self) -> u64 {
        self.rejected_commands
    }

    /// The command applied now (the last valid one) and whether it is safe.
    pub fn applied_command(&self) -> (&[FingerCommand], bool) {
        (&self.commands[..self.num_fingers()], self.safe)
    }

    /// Applies a command from now on (module doc): `fingers` holds one entry per finger with
    /// finite numbers and reachable Place/Slide pre-shapes, else the command is rejected,
    /// counted, and the previous one kept. `phase` says whether the task holds the object;
    /// `safe` engages the retract servo.
    pub fn apply_command(
        &mut self,
        fingers: &[FingerCommand],
        phase: HandPhase,
        safe: bool,
    ) -> Result<(), PlantError> {
        if let Err(e) = self.check_command(fingers) {
            self.rejected_commands += 1;
            self.last_rejected = true;
            return Err(e);
        }
        self.commands[..fingers.len()].copy_from_slice(fingers);
        self.safe = safe;
        self.last_rejected = false;
        if safe {
            return Ok(());
        }
        for (i, c) in fingers.iter().enumerate() {
            self.grasp.let_go(i, !c.bears_load);
            if c.preshape_id == self.commanded_preshape[i] {
                continue;
            }
            match c.motion {
                FingerMotion::Hold => {}
                FingerMotion::Place => self.grasp.preshape(i, &c.preshape)?,
                FingerMotion::Slide => self.grasp.slide(i, &c.preshape)?,
            }
            self.commanded_preshape[i] = c.preshape_id;
        }
        self.update_reached();
        if phase == HandPhase::Holding && self.lift {
            self.grasp.release_support();
        }
        Ok(())
    }

    fn check_command(&self, fingers: &[FingerCommand]) -> Result<(), PlantError> {
        let reject = |field, reason| Err(PlantError::RejectedCommand { field, reason });
        if fingers.len() != self.num_fingers() {
            return reject("fingers", "wrong number of fingers");
        }
        for (i, f) in fingers.iter().enumerate() {
            if !f.actuator_force_n.is_finite() {
                return reject("fingers.actuator_force_n", "not a finite number");
            }
            if !f.position_setpoint_m.is_finite() {
                return reject("fingers.position_setpoint_m", "not a finite number");
            }
            if f.motion != FingerMotion::Hold {
                self.grasp
                    .check_preshape(i, &f.preshape)
                    .map_err(|source| PlantError::RejectedPreShape { finger: i, source })?;
            }
        }
        Ok(())
    }

    /// A finger whose motion is complete has reached the pre-shape last commanded.
    fn update_reached(&mut self) {
        for i in 0..self.num_fingers() {
            if !self.grasp.is_moving(i) {
                self.reached_preshape[i] = self.commanded_preshape[i];
            }
        }
    }

    /// Advances one control period with the applied command held over it.
    pub fn step(&mut self) -> Result<(), PlantError> {
        let n = self.num_fingers();
        let mut u = [0.0; MAX_FINGERS];
        for (i, (u, c)) in u.iter_mut().zip(&self.commands[..n]).enumerate() {
            *u = if self.safe {
                let (s, v) = self.grasp.contact(i).map_or((0.0, 0.0), |t| {
                    (t.finger_position_m, t.finger_velocity_m_per_s)
                });
                let r = &self.safe_retract;
                -r.stiffness_n_per_m * (s - c.position_setpoint_m) - r.damping_ns_per_m * v
            } else {
                match c.mode {
                    FingerMode::Off => 0.0,
                    FingerMode::Position | FingerMode::Force => c.actuator_force_n,
                }
            };
        }
        self.grasp.step(&u[..n])?;
        self.update_reached();
        Ok(())
    }

    /// The plant state now, drawing fresh measurement noise.
    pub fn state(&mut self) -> PlantState {
        let truth = self.grasp.truth();
        let sigma = self.noise_config;
        let mut fingers = [FingerMeasurement::default(); MAX_FINGERS];
        for (i, (m, c)) in fingers.iter_mut().zip(&truth.contacts).enumerate() {
            let Some(c) = c else { continue };
            *m = FingerMeasurement {
                position_m: c.finger_position_m + self.noise.normal(sigma.position_sigma_m),
                velocity_m_per_s: c.finger_velocity_m_per_s
                    + self.noise.normal(sigma.velocity_sigma_m_per_s),
                force_n: c.axial_force_n + self.noise.normal(sigma.force_sigma_n),
                in_contact: c.in_contact,
                preshape_id: self.reached_preshape[i],
                moving: c.moving,
                sliding: c.sliding,
                tangential_force_n: c.tangential_force_n,
            };
        }
        let time_s = truth.time_s;
        PlantState {
            time_s,
            time_ns: nanoseconds(time_s),
            num_fingers: truth.num_fingers,
            fingers,
            truth,
            world_from_camera: self.camera_path.world_from_camera(time_s),
            world_from_object: planar_transform(&truth.world_from_object),
            approach_complete: time_s >= self.camera_path.end_time_s(),
            verdict: truth.verdict,
            max_displacement_m: truth.max_displacement_m,
            max_rotation_rad: truth.max_rotation_rad,
            first_slip_ns: truth.first_slip_s.map(nanoseconds),
            status: if self.last_rejected {
                PlantStatus::Fault
            } else {
                PlantStatus::Ok
            },
            rejected_commands: self.rejected_commands,
        }
    }
}

#[cfg(test)]
mod tests;
