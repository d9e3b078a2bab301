//! The physical grasp: a planar rigid object in the vertical plane, held (or not) by fingers
//! fixed in the world through Kelvin-Voigt normal contacts and Coulomb friction. A pure
//! library: no clock, no IO, no global state, no noise; time advances only by
//! [`GraspPlant::step`], one control period per call.
//!
//! - [`mass`]: area, centroid and polar moment of inertia of a polygon.
//! - [`body`]: the object, `m a = F + m g`, `I alpha = tau`, integrated by semi-implicit Euler
//!   in the freely falling frame (exact free fall).
//! - `polygon` (internal): where a finger's closing axis enters the object at its current
//!   pose; the contact moves when the object moves.
//! - [`finger`]: the chapter 4 actuator along its closing axis (thesis eq. 4.3-4.4), placed by
//!   a pre-shape reached at bounded speed.
//! - [`friction`]: regularised Coulomb friction (a capped tangential spring-damper to a
//!   moving anchor): true sticking, exact cap.
//! - [`wrench`]: an optional external wrench from keyframes.
//! - [`verdict`]: Held, Slipping, Dropped or Free, from the object's motion in the hand.
//! - [`plant`]: the sub-stepped fixed-step integrator that ties them together, with the
//!   sub-step count taken from a stability bound.
//! - [`simulate`]: the force-controlled "simulate grasp" entry point.
//!
//! Units are SI (m, N, s, rad, kg); names carry frames and units.

pub mod body;
pub mod error;
pub mod finger;
pub mod friction;
pub mod mass;
pub mod plant;
mod polygon;
pub mod pose;
pub mod simulate;
pub mod verdict;
pub mod wrench;

pub use body::ObjectSpec;
pub use error::GraspError;
pub use finger::{
    ClosingAxis, FingerParams, PreShape, PreShapeMotion, BOUNDARY_TOLERANCE_M,
    PRESHAPE_TOLERANCE_M, UNIT_TOLERANCE,
};
pub use friction::TangentialModel;
pub use mass::{polygon_mass_properties, MassProperties};
pub use plant::{ContactTruth, FingerSpec, GraspPlant, GraspPlantConfig, GraspTruth, MAX_SUBSTEPS};
pub use pose::{Pose2, Twist2, Vec2};
pub use simulate::{
    force_control_command, grasp_plant, simulate_grasp, simulate_grasp_observed, ContactSpec,
    GraspOutcome, GraspScenario,
};
pub use verdict::{GraspMonitor, MotionSample, Verdict, VerdictConfig};
pub use wrench::{WrenchKeyframe, WrenchSchedule};

#[cfg(test)]
mod tests;
