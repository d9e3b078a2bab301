//! Everything that defines a hand plant: the object and the fingers (from `[world]` and
//! `[hand]`, [`HandPlantConfig::from_model`]), the measurement noise, the camera's path, the
//! safe retract servo, and the physics' pre-shape motion, verdict and external wrench.

use dexpipe_world::Model;

use crate::contact::ContactModel;
use crate::error::{invalid_config, PlantError};
use crate::grasp::{
    FingerParams, ObjectSpec, Pose2, PreShapeMotion, TangentialModel, Twist2, Vec2, VerdictConfig,
    WrenchSchedule,
};
use crate::paths::CameraPath;
use crate::MAX_FINGERS;

/// Standard deviations of the measurement noise (0 = exact); also the plant's settings
/// table `[noise]`, whose force noise is `[hand]`'s (`force_sigma_n` is filled from it, never
/// read from the table).
#[derive(Debug, Clone, Copy, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NoiseConfig {
    /// On the measured axial force, N.
    #[serde(skip)]
    pub force_sigma_n: f64,
    /// On the measured position, m (default 0).
    pub position_sigma_m: f64,
    /// On the measured velocity, m/s (default 0).
    pub velocity_sigma_m_per_s: f64,
    /// Seed of the noise stream (default 1).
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

/// The plant's own retract servo, engaged by a `safe` command:
/// `u = -k (s - s_set) - d v` with the command's position set-point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SafeRetract {
    /// Stiffness, N/m.
    pub stiffness_n_per_m: f64,
    /// Damping, N s/m.
    pub damping_ns_per_m: f64,
}

impl SafeRetract {
    /// About 5 rad/s, critically damped, for a finger of mass `finger_mass_kg`: `25 m` N/m
    /// and `10 m` N s/m.
    pub fn for_finger_mass(finger_mass_kg: f64) -> Self {
        Self {
            stiffness_n_per_m: 25.0 * finger_mass_kg,
            damping_ns_per_m: 10.0 * finger_mass_kg,
        }
    }
}

/// Everything that defines a hand plant.
#[derive(Debug, Clone, PartialEq)]
pub struct HandPlantConfig {
    /// The object (polygon, mass, initial pose in the world; it starts at rest, supported).
    pub object: ObjectSpec,
    /// Coulomb friction coefficient at every contact (>= 0).
    pub friction_coefficient: f64,
    /// Gravity in the object's plane, world, m/s^2.
    pub gravity_m_per_s2: Vec2,
    /// Number of fingers (1 to [`MAX_FINGERS`]).
    pub fingers: usize,
    /// Every finger's physical parameters.
    pub finger: FingerParams,
    /// Control period, s: one [`crate::HandPlant::step`].
    pub period_s: f64,
    /// Fewest integrator sub-steps per period (the stability bound may take more).
    pub min_substeps: u32,
    /// Every finger's initial tip position along its initial axis, m (negative: outside).
    pub initial_position_m: f64,
    /// Every finger's initial tip velocity, m/s.
    pub initial_velocity_m_per_s: f64,
    /// Measurement noise.
    pub noise: NoiseConfig,
    /// The camera's scripted approach.
    pub camera_path: CameraPath,
    /// The retract servo of safe commands.
    pub safe_retract: SafeRetract,
    /// How fingers reach pre-shapes and slide.
    pub preshape_motion: PreShapeMotion,
    /// The verdict's thresholds.
    pub verdict: VerdictConfig,
    /// External wrench on the object, world frame.
    pub external_wrench: WrenchSchedule,
    /// The arm lifts the object off its support once the hand holds it; `false`: it stays
    /// on its support, a fixed object to regulate contact forces against (thesis ch. 4).
    pub lift: bool,
}

impl HandPlantConfig {
    /// `model`'s object (its shape as a polygon, mass, friction, pose and gravity) and hand
    /// (fingers, their mass and contact, the sensor's force noise, the control period; the
    /// friction's tangential spring-damper has the normal contact's stiffness and damping),
    /// with at least 10 sub-steps, fingers starting 1 mm outside at rest, a still camera 0.3 m
    /// above the object, the retract servo of [`SafeRetract::for_finger_mass`], default
    /// pre-shape motion and verdict, no external wrench, lifted once held. A mask shape has no
    /// polygon: refused.
    pub fn from_model(model: &Model) -> Result<Self, PlantError> {
        let (world, hand) = (&model.world, &model.hand);
        let polygon = match world.object.shape.polygon() {
            Some(Ok(polygon)) => polygon,
            Some(Err(e)) => return Err(invalid_config("world.object.shape", e.to_string())),
            None => {
                return Err(invalid_config(
                    "world.object.shape",
                    "a mask has no polygon to simulate: give an ellipse, l_bracket or polygon",
                ))
            }
        };
        if !(1..=MAX_FINGERS).contains(&hand.fingers) {
            return Err(invalid_config(
                "hand.fingers",
                format!("must be in 1..={MAX_FINGERS}, got {}", hand.fingers),
            ));
        }
        let [x_m, y_m] = world.object.position_m;
        let [gx, gy, _] = world.gravity_m_per_s2;
        Ok(Self {
            object: ObjectSpec {
                vertices_m: polygon.vertices_m().to_vec(),
                mass_kg: world.object.mass_kg,
                world_from_object: Pose2::new(x_m, y_m, world.object.yaw_rad),
                twist: Twist2::default(),
            },
            friction_coefficient: world.object.friction_coefficient,
            gravity_m_per_s2: [gx, gy],
            fingers: hand.fingers,
            finger: FingerParams {
                mass_kg: hand.finger_mass_kg,
                contact: ContactModel {
                    stiffness_n_per_m: hand.contact_stiffness_n_per_m,
                    damping_ns_per_m: hand.contact_damping_ns_per_m,
                    kind: hand.contact,
                },
                tangential: TangentialModel {
                    stiffness_n_per_m: hand.contact_stiffness_n_per_m,
                    damping_ns_per_m: hand.contact_damping_ns_per_m,
                },
            },
            period_s: hand.control_period_s,
            min_substeps: 10,
            initial_position_m: -1e-3,
            initial_velocity_m_per_s: 0.0,
            noise: NoiseConfig {
                force_sigma_n: hand.force_noise_sigma_n,
                ..NoiseConfig::default()
            },
            camera_path: CameraPath::still([x_m, y_m, 0.3]),
            safe_retract: SafeRetract::for_finger_mass(hand.finger_mass_kg),
            preshape_motion: PreShapeMotion::default(),
            verdict: VerdictConfig::default(),
            external_wrench: WrenchSchedule::none(),
            lift: true,
        })
    }

    /// Checks what the physics does not: the finger count, the noise, the retract gains and
    /// the initial state.
    pub(crate) fn validate(&self) -> Result<(), PlantError> {
        if !(1..=MAX_FINGERS).contains(&self.fingers) {
            return Err(invalid_config(
                "fingers",
                format!("must be in 1..={MAX_FINGERS}, got {}", self.fingers),
            ));
        }
        let n = &self.noise;
        let s = &self.safe_retract;
        for (field, v) in [
            ("noise.force_sigma_n", n.force_sigma_n),
            ("noise.position_sigma_m", n.position_sigma_m),
            ("noise.velocity_sigma_m_per_s", n.velocity_sigma_m_per_s),
            ("safe_retract.stiffness_n_per_m", s.stiffness_n_per_m),
            ("safe_retract.damping_ns_per_m", s.damping_ns_per_m),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(invalid_config(
                    field,
                    format!("must be finite and >= 0, got {v}"),
                ));
            }
        }
        for (field, v) in [
            ("initial.position_m", self.initial_position_m),
            ("initial.velocity_m_per_s", self.initial_velocity_m_per_s),
        ] {
            if !v.is_finite() {
                return Err(invalid_config(field, format!("must be finite, got {v}")));
            }
        }
        Ok(())
    }
}
