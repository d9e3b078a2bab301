//! `plant/state`: what the plant (simulator or hardware) measures.

use super::*;
use crate::ZeroCopySend;

wire_enum! {
    /// What the plant says of the object.
    pub enum ObjectStatus {
        /// Not grasped yet (on its support).
        Free = 0 => "free",
        /// Held: its pose in the hand stays within the hold tolerance and no contact slides.
        Held = 1 => "held",
        /// Slipping: it moved past the hold tolerance in the hand, or a contact slides.
        Slipping = 2 => "slipping",
        /// Dropped: nothing holds it any more, or it moved past the drop limit (final).
        Dropped = 3 => "dropped",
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
    /// Tip position along the finger's closing axis from the axis origin (the planned contact
    /// point), inward positive, m.
    pub position_m: f64,
    /// Velocity, m/s.
    pub velocity_m_per_s: f64,
    /// Measured contact force along the closing axis, N.
    pub force_n: f64,
    /// 1 when the finger touches the object.
    pub in_contact: u32,
    /// The `preshape_id` of the last commanded pre-shape the finger's axis has reached (its
    /// motion is complete); 0 before any.
    pub preshape_id: u32,
    /// 1 while the axis moves to a commanded pre-shape.
    pub moving: u32,
    /// 1 when the contact slides at the friction cap (a simulation's truth; hardware that
    /// cannot tell sends 0).
    pub sliding: u32,
    /// Friction force on the object along the boundary tangent, N (a simulation's truth).
    pub tangential_force_n: f64,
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
    /// Largest displacement of the object in the hand since the grasp was made, m.
    pub max_displacement_m: f64,
    /// Largest rotation of the object in the hand since the grasp was made, rad.
    pub max_rotation_rad: f64,
    /// Simulated time of the first moment the grasp was not held, ns (0: never).
    pub first_slip_ns: u64,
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
            finite("fingers.tangential_force_n", &[f.tangential_force_n])?;
            flag("fingers.in_contact", f.in_contact)?;
            flag("fingers.moving", f.moving)?;
            flag("fingers.sliding", f.sliding)?;
        }
        flag("approach_complete", self.approach_complete)?;
        finite_rows("world_from_camera", &self.world_from_camera)?;
        finite_rows("world_from_object", &self.world_from_object)?;
        finite(
            "max_displacement_m",
            &[self.max_displacement_m, self.max_rotation_rad],
        )?;
        Ok(())
    }
}
