//! `plant/state`: what the plant (simulator or hardware) measures.

use super::*;
use crate::ZeroCopySend;

wire_enum! {
    /// What the plant says of the object.
    pub enum ObjectStatus {
        /// Not in the hand.
        Free = 0 => "free",
        /// Held: the contact forces balance the load inside the friction cones.
        Held = 1 => "held",
        /// Slipping: the contact forces do not hold the load.
        Slipping = 2 => "slipping",
    }
}

wire_enum! {
    /// Health of the plant.
    pub enum PlantStatus {
        /// Normal operation.
        Ok = 1 => "ok",
        /// The plant rejected commands or lost its hardware link.
        Fault = 2 => "fault",
    }
}

/// The measured state of one finger.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
pub struct FingerState {
    /// Position along the finger's closing axis (contact surface at 0, penetration > 0), m.
    pub position_m: f64,
    /// Velocity, m/s.
    pub velocity_m_per_s: f64,
    /// Measured contact force, N.
    pub force_n: f64,
    /// 1 when the finger touches the object.
    pub in_contact: u32,
    /// Zero.
    pub reserved: u32,
}

/// The plant's state, published at the control rate.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("ipc_types::messages::PlantState")]
pub struct PlantState {
    /// Common header (a source: `origin_stamp_ns == stamp_ns`).
    pub header: MsgHeader,
    /// Simulated (or hardware) time, ns.
    pub sim_time_ns: u64,
    /// Number of valid entries in `fingers`.
    pub num_fingers: u32,
    /// An [`ObjectStatus`].
    pub object_status: u32,
    /// A [`PlantStatus`].
    pub status: u32,
    /// Commands rejected as invalid so far.
    pub rejected_commands: u32,
    /// 1 when the camera has reached the end of its scripted approach (the pre-grasp pose).
    pub approach_complete: u32,
    /// Zero.
    pub reserved: u32,
    /// Per finger state.
    pub fingers: [FingerState; MAX_FINGERS],
    /// Pose of the (eye-in-hand) camera in the world.
    pub world_from_camera: Transform,
    /// Pose of the object in the world.
    pub world_from_object: Transform,
}

impl PlantState {
    /// Checks every field.
    pub fn validate(&self) -> Result<(), InvalidMessage> {
        self.header.validate()?;
        known("object_status", ObjectStatus::from_wire(self.object_status))?;
        known("status", PlantStatus::from_wire(self.status))?;
        let n = within("num_fingers", self.num_fingers, MAX_FINGERS)?;
        for f in &self.fingers[..n] {
            finite("fingers", &[f.position_m, f.velocity_m_per_s, f.force_n])?;
            flag("fingers.in_contact", f.in_contact)?;
        }
        flag("approach_complete", self.approach_complete)?;
        finite_rows("world_from_camera", &self.world_from_camera)?;
        finite_rows("world_from_object", &self.world_from_object)?;
        Ok(())
    }
}
