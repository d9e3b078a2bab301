//! "Simulate grasp": fingers start in contact at given object-frame points along the given
//! inward normals, each regulated to its normal force by the thesis's force controller, and
//! the plant says whether the object stays held. Used by the tests and meant for a
//! `dexpipe-tool simulate-grasp` command.
//!
//! The controller is thesis eq. 4.6, `u = f + k_f (f_d - f)`, on the force each finger's
//! sensor reads (the contact force along its axis), computed once per control period and held
//! over it. Each finger's axis is the contact's inward normal; it starts at rest with the
//! penetration that gives its force set-point (`f_d / k_c`), so there is no closing
//! transient, and the grasp is established at t = 0.

use super::body::{ObjectSpec, RigidObject};
use super::error::{invalid, positive, GraspError};
use super::finger::{ClosingAxis, FingerParams, PreShape};
use super::plant::{FingerSpec, GraspPlant, GraspPlantConfig, GraspTruth};
use super::pose::{sub, Rot2, Vec2};
use super::verdict::{Verdict, VerdictConfig};
use super::wrench::WrenchSchedule;
use crate::MAX_FINGERS;

/// One finger of a simulated grasp.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactSpec {
    /// Contact point on (within 1 mm of) the boundary, object frame, m.
    pub point_m: Vec2,
    /// Inward unit normal (the closing direction), object frame.
    pub inward_normal: Vec2,
    /// Normal force set-point, N (>= 0).
    pub normal_force_n: f64,
}

/// A force-controlled grasp to simulate.
#[derive(Debug, Clone, PartialEq)]
pub struct GraspScenario {
    /// The object and its initial pose (and velocity).
    pub object: ObjectSpec,
    /// Coulomb friction coefficient (> 0).
    pub friction_coefficient: f64,
    /// Gravity, world, m/s^2.
    pub gravity_m_per_s2: Vec2,
    /// The fingers' physical parameters (all alike).
    pub finger: FingerParams,
    /// The contacts, 1 to [`MAX_FINGERS`].
    pub contacts: Vec<ContactSpec>,
    /// Force controller gain k_f of thesis eq. 4.6 (> 0).
    pub force_gain: f64,
    /// Simulated time, s (> 0).
    pub duration_s: f64,
    /// Control period, s.
    pub period_s: f64,
    /// Fewest sub-steps per period.
    pub min_substeps: u32,
    /// External wrench on the object.
    pub external_wrench: WrenchSchedule,
    /// Verdict thresholds.
    pub verdict: VerdictConfig,
}

impl GraspScenario {
    /// `object` in `contacts` with mu = 0.3, gravity 9.81 m/s^2 along -y, the thesis's
    /// finger ([`FingerParams::thesis_default`]) and its force gain for 10 N/mm (k_f = 16,
    /// Table 4.1), 2 s at 1 kHz, no external wrench, default verdict thresholds.
    pub fn new(object: ObjectSpec, contacts: Vec<ContactSpec>) -> Self {
        Self {
            object,
            friction_coefficient: 0.3,
            gravity_m_per_s2: [0.0, -9.81],
            finger: FingerParams::thesis_default(),
            contacts,
            force_gain: 16.0,
            duration_s: 2.0,
            period_s: 1e-3,
            min_substeps: 10,
            external_wrench: WrenchSchedule::none(),
            verdict: VerdictConfig::default(),
        }
    }
}

/// What became of a simulated grasp.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GraspOutcome {
    /// The verdict at the end.
    pub verdict: Verdict,
    /// Largest centroid displacement from the pose at t = 0, m.
    pub max_displacement_m: f64,
    /// Largest rotation from the pose at t = 0, rad.
    pub max_rotation_rad: f64,
    /// First time the verdict was not Held, s.
    pub first_slip_s: Option<f64>,
}

/// Thesis eq. 4.6: the actuator force that regulates the measured contact force
/// `measured_force_n` to `desired_force_n` with gain `force_gain`.
pub fn force_control_command(measured_force_n: f64, desired_force_n: f64, force_gain: f64) -> f64 {
    measured_force_n + force_gain * (desired_force_n - measured_force_n)
}

/// Validates `scenario` and builds its plant at t = 0, grasp established.
pub fn grasp_plant(scenario: &GraspScenario) -> Result<GraspPlant, GraspError> {
    let s = scenario;
    if s.contacts.is_empty() {
        return Err(GraspError::NoContacts);
    }
    if s.contacts.len() > MAX_FINGERS {
        return Err(GraspError::TooManyFingers {
            count: s.contacts.len(),
            max: MAX_FINGERS,
        });
    }
    positive("friction_coefficient", s.friction_coefficient)?;
    positive("force_gain", s.force_gain)?;
    positive("duration_s", s.duration_s)?;
    s.finger.validate("finger")?;
    let object = RigidObject::new(&s.object)?;
    let world_from_object = s.object.world_from_object;
    let rot = Rot2::new(object.theta_rad);
    let mut fingers = Vec::with_capacity(s.contacts.len());
    for (i, c) in s.contacts.iter().enumerate() {
        if !(c.normal_force_n.is_finite() && c.normal_force_n >= 0.0) {
            return Err(GraspError::NegativeForce {
                contact: i,
                force_n: c.normal_force_n,
            });
        }
        let preshape = PreShape {
            point_m: c.point_m,
            inward_direction: c.inward_normal,
        };
        preshape.validate(&object, i, super::finger::BOUNDARY_TOLERANCE_M)?;
        let axis = ClosingAxis::from_preshape(&world_from_object, &preshape);
        let entry = object
            .polygon
            .nearest_entry(
                rot.apply_inverse(sub(axis.origin_world_m, object.centroid_world_m)),
                rot.apply_inverse(axis.direction_world),
                0.0,
            )
            .ok_or(GraspError::AxisMissesObject { finger: i })?;
        fingers.push(FingerSpec {
            params: s.finger,
            axis,
            position_m: entry.lambda_m + c.normal_force_n / s.finger.contact.stiffness_n_per_m,
            velocity_m_per_s: 0.0,
        });
    }
    let mut config = GraspPlantConfig::new(s.object.clone(), fingers);
    config.friction_coefficient = s.friction_coefficient;
    config.gravity_m_per_s2 = s.gravity_m_per_s2;
    config.period_s = s.period_s;
    config.min_substeps = s.min_substeps;
    config.external_wrench = s.external_wrench.clone();
    config.verdict = s.verdict;
    config.establish_min_contacts = 0;
    let mut plant = GraspPlant::new(config)?;
    plant.establish_grasp();
    Ok(plant)
}

/// Runs `scenario` and returns the outcome.
pub fn simulate_grasp(scenario: &GraspScenario) -> Result<GraspOutcome, GraspError> {
    simulate_grasp_observed(scenario, |_| {})
}

/// Runs `scenario`, handing `observe` the plant's truth after every control period.
pub fn simulate_grasp_observed(
    scenario: &GraspScenario,
    mut observe: impl FnMut(&GraspTruth),
) -> Result<GraspOutcome, GraspError> {
    let mut plant = grasp_plant(scenario)?;
    let periods = (scenario.duration_s / plant.period_s()).round().max(1.0);
    if periods > 1e9 {
        return Err(invalid("duration_s", "more than 1e9 control periods"));
    }
    let n = scenario.contacts.len();
    let mut u = [0.0; MAX_FINGERS];
    for _ in 0..periods as u64 {
        for (i, c) in scenario.contacts.iter().enumerate() {
            let measured = plant.contact(i).map_or(0.0, |t| t.axial_force_n);
            u[i] = force_control_command(measured, c.normal_force_n, scenario.force_gain);
        }
        plant.step(&u[..n])?;
        observe(&plant.truth());
    }
    let m = plant.monitor();
    Ok(GraspOutcome {
        verdict: m.verdict(),
        max_displacement_m: m.max_displacement_m(),
        max_rotation_rad: m.max_rotation_rad(),
        first_slip_s: m.first_slip_s(),
    })
}
