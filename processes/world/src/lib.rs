//! dexpipe-world: the physical facts of a run, declared once in a pipeline file and read by
//! every process that models them.
//!
//! - [`World`] (`[world]`): gravity and the object: its [`Shape`], pose, mass and friction
//!   coefficient. The renderer draws this shape, the planner and the allocator plan for this
//!   mass and friction, the plant simulates it.
//! - [`Hand`] (`[hand]`): the number of fingers, each finger's moving mass, the contact's
//!   stiffness, damping and [`ContactKind`], the force sensor's noise and the control period.
//!   The controller's design and the plant use the same hand.
//! - [`Model`]: the two together, as a process receives them.
//! - [`InvalidSetting`]: the one "key and why" error of every settings check, here because the
//!   algorithm libraries check their own configurations and know nothing of IPC.
//! - [`geometry`]: the one geometry vocabulary ([`geometry::Homography`],
//!   [`geometry::Transform`], the 2-D point helpers), here because every algorithm library
//!   builds or applies the maps that the wire carries as rows.
//!
//! This crate is not a process: it lives beside them because each process reads it. It has
//! no IO and depends on serde and thiserror alone.

pub mod geometry;
mod hand;
mod invalid;
mod shape;
mod world;

pub use hand::{ContactKind, Hand, MAX_FINGERS};
pub use invalid::InvalidSetting;
pub use shape::{Polygon, Shape, ShapeError, CURVE_SEGMENTS};
pub use world::{World, WorldObject};

/// The physical model a process is handed: the pipeline file's `[world]` and `[hand]`.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Model {
    /// `[world]`.
    pub world: World,
    /// `[hand]`.
    pub hand: Hand,
}

impl Model {
    /// The tables of the model in a pipeline file (and in a child's settings file).
    pub const TABLES: [&'static str; 2] = ["world", "hand"];

    /// Checks both tables; a key is named from the top of the pipeline file (`world.object.mass_kg`).
    pub fn validate(&self) -> Result<(), InvalidSetting> {
        self.world.validate()?;
        self.hand.validate()
    }
}
