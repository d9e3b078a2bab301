//! plant-simulator: the simulated hand and arm of dexpipe (thesis ch. 4).
//!
//! - [`grasp`]: the physics: a planar rigid object under gravity held (or not) by fingers
//!   that close along axes placed by pre-shapes, through Kelvin-Voigt normal contacts and
//!   regularised Coulomb friction, and the verdict from the object's motion.
//! - [`HandPlant`] (module `hand_plant`): the plant per control period: commands in
//!   ([`FingerCommand`], [`HandPhase`]), noisy measurements and the truth out
//!   ([`PlantState`]); the object starts on its support until the hand holds it.
//! - [`HandPlantConfig`] (module `config`): its configuration, from `[world]` and `[hand]`.
//! - [`ContactModel`], [`GaussianNoise`], [`CameraPath`]: the normal contact law, the seeded
//!   measurement noise and the camera's scripted approach.
//! - [`ReducedFinger`] (module `reduced`): the thesis's ch. 4 reduced model, one finger on a
//!   fixed surface, for reproducing its figures.
//!
//! A pure library: no clock, no IO, no global state; randomness is seeded.

mod command;
mod config;
mod contact;
mod error;
pub mod grasp;
mod hand_plant;
mod noise;
mod paths;
mod reduced;

pub use command::{FingerCommand, FingerMode, FingerMotion, HandPhase};
pub use config::{HandPlantConfig, NoiseConfig, SafeRetract};
pub use contact::{ContactKind, ContactModel};
pub use error::PlantError;
pub use hand_plant::{FingerMeasurement, HandPlant, PlantState, PlantStatus};
pub use noise::GaussianNoise;
pub use paths::{CameraKeyframe, CameraPath, Transform};
pub use reduced::{ReducedFinger, ReducedTruth};

/// Most fingers of one hand (the `plant/state` capacity).
pub const MAX_FINGERS: usize = 4;
