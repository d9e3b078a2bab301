//! `force/setpoint` (the allocator's contact forces) and `control/command`.

use super::*;
use crate::ZeroCopySend;

// ---------------------------------------------------------------------------------------------
// force/setpoint
// ---------------------------------------------------------------------------------------------

wire_enum! {
    /// Outcome of the force allocation.
    pub enum AllocationStatus {
        /// Optimal forces inside the friction cones.
        Optimal = 1 => "optimal",
        /// No forces inside the cones balance the wrench.
        Infeasible = 2 => "infeasible",
        /// The grasp map is rank deficient.
        RankDeficient = 3 => "rank deficient",
        /// No grasp to allocate forces for yet.
        NoContacts = 4 => "no contacts",
    }
}

/// Contact forces balancing the external wrench.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("ipc_types::messages::ForceSetpoint")]
pub struct ForceSetpoint {
    /// Common header; `origin_stamp_ns` is the plant state's stamp.
    pub header: MsgHeader,
    /// `seq` of the grasp plan the contacts came from.
    pub plan_seq: u64,
    /// An [`AllocationStatus`].
    pub status: u32,
    /// Number of valid entries in `forces_n`.
    pub num_contacts: u32,
    /// Per contact force in its contact frame (normal, t1, t2), N.
    pub forces_n: [[f64; 3]; MAX_CONTACTS],
    /// The external wrench balanced (force N, torque N m) in the object frame.
    pub wrench: [f64; 6],
    /// Euclidean norm of all force components, N.
    pub norm_n: f64,
    /// Iterations of the solver.
    pub iterations: u32,
    /// Zero.
    pub reserved: u32,
    /// Solve time, ns.
    pub solve_ns: u64,
}

impl ForceSetpoint {
    /// Checks every field.
    pub fn validate(&self) -> Result<(), InvalidMessage> {
        self.header.validate()?;
        known("status", AllocationStatus::from_wire(self.status))?;
        let n = within("num_contacts", self.num_contacts, MAX_CONTACTS)?;
        finite_rows("forces_n", &self.forces_n[..n])?;
        finite("wrench", &self.wrench)?;
        finite("norm_n", &[self.norm_n])?;
        Ok(())
    }
}

// ---------------------------------------------------------------------------------------------
// control/command
// ---------------------------------------------------------------------------------------------

wire_enum! {
    /// The controller's mode for one finger (thesis ch. 4, q).
    pub enum ControlMode {
        /// No actuation.
        Off = 0 => "off",
        /// Position control (q = 0).
        Position = 1 => "position",
        /// Force control (q = 1).
        Force = 2 => "force",
    }
}

wire_enum! {
    /// The task phase (DESIGN.md, the default run).
    pub enum TaskPhase {
        /// Waiting for inputs.
        Idle = 0 => "idle",
        /// The camera approaches the object.
        Approach = 1 => "approach",
        /// Fingers close onto their contacts.
        Close = 2 => "close",
        /// Fingers move their axes onto the planned contacts (before closing).
        PreShape = 7 => "pre-shape",
        /// The object is held.
        Hold = 3 => "hold",
        /// A regrasp sequence is executed.
        Regrasp = 4 => "regrasp",
        /// Fingers open.
        Release = 5 => "release",
        /// The task ended.
        Done = 6 => "done",
    }
}

wire_enum! {
    /// Health of the command stream.
    pub enum CommandStatus {
        /// Normal operation.
        Ok = 1 => "ok",
        /// Inputs are stale: no force, fingers retract.
        Safe = 2 => "safe",
        /// Inputs went stale a short while ago: the plant keeps applying the last command it
        /// applied (the fields repeat the controller's last Ok command); nothing new starts.
        Hold = 3 => "hold",
    }
}

wire_enum! {
    /// How a finger's closing axis moves (the pre-shape of thesis ch. 1's regrasp moves).
    pub enum FingerMotion {
        /// The axis stays where it is.
        Hold = 0 => "hold",
        /// Lift clear of the object, move the axis to the pre-shape at bounded speed and
        /// arrive retracted (an approach's pre-shape, a jump's re-placement).
        Place = 1 => "place",
        /// Move the axis along the boundary to the pre-shape keeping contact (a slide).
        Slide = 2 => "slide",
    }
}

/// The command for one finger.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
pub struct FingerCommand {
    /// Actuator force u along the closing axis, N.
    pub actuator_force_n: f64,
    /// Position set-point along the closing axis, m.
    pub position_setpoint_m: f64,
    /// Force set-point, N.
    pub force_setpoint_n: f64,
    /// A [`ControlMode`].
    pub mode: u32,
    /// A [`FingerMotion`]: how the axis reaches `preshape_*`.
    pub motion: u32,
    /// Names the pre-shape below: a new id starts a new motion (the plant reports the id it
    /// has reached in `plant/state`); 0 before the first pre-shape.
    pub preshape_id: u32,
    /// 1 when the allocator's forces are to include this finger's contact (0 while it
    /// unloads, moves or re-contacts in a regrasp move).
    pub bears_load: u32,
    /// The planned contact point the axis passes through, object frame, m.
    pub preshape_point_m: [f64; 2],
    /// The closing direction, a unit vector into the object, object frame.
    pub preshape_direction: [f64; 2],
}

/// The controller's command to the plant.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("ipc_types::messages::ControlCommand")]
pub struct ControlCommand {
    /// Common header; `origin_stamp_ns` is the plant state's stamp.
    pub header: MsgHeader,
    /// `seq` of the plant state this command answers.
    pub state_seq: u64,
    /// A [`TaskPhase`].
    pub phase: u32,
    /// A [`CommandStatus`].
    pub status: u32,
    /// Number of valid entries in `fingers`.
    pub num_fingers: u32,
    /// Regrasp steps of the current plan completed so far (the planner advances on it).
    pub completed_steps: u32,
    /// Per finger commands.
    pub fingers: [FingerCommand; MAX_FINGERS],
}

impl ControlCommand {
    /// Checks every field.
    pub fn validate(&self) -> Result<(), InvalidMessage> {
        self.header.validate()?;
        known("phase", TaskPhase::from_wire(self.phase))?;
        known("status", CommandStatus::from_wire(self.status))?;
        let n = within("num_fingers", self.num_fingers, MAX_FINGERS)?;
        for f in &self.fingers[..n] {
            finite(
                "fingers",
                &[
                    f.actuator_force_n,
                    f.position_setpoint_m,
                    f.force_setpoint_n,
                ],
            )?;
            known("fingers.mode", ControlMode::from_wire(f.mode))?;
            known("fingers.motion", FingerMotion::from_wire(f.motion))?;
            flag("fingers.bears_load", f.bears_load)?;
            finite("fingers.preshape_point_m", &f.preshape_point_m)?;
            finite("fingers.preshape_direction", &f.preshape_direction)?;
        }
        Ok(())
    }
}
