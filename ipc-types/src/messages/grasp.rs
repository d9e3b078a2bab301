//! `grasp/plan` (the planner's grasp and regrasp sequence) and `grasp/tracked`.

use super::*;
use crate::ZeroCopySend;

// ---------------------------------------------------------------------------------------------
// grasp/plan
// ---------------------------------------------------------------------------------------------

wire_enum! {
    /// State of the grasp planner's answer.
    pub enum PlanStatus {
        /// A grasp (and, when a goal is configured, a regrasp sequence) is planned.
        Planned = 1 => "planned",
        /// No force-closure grasp was found on the boundary.
        NoForceClosure = 2 => "no force closure",
        /// The configured goal cannot be reached from the start grasp.
        Unreachable = 3 => "unreachable",
        /// The sequence has been executed to its end.
        Done = 4 => "done",
    }
}

wire_enum! {
    /// Kind of one regrasp move (thesis ch. 1).
    pub enum MoveKind {
        /// One finger moves to an adjacent boundary point keeping contact.
        Slide = 1 => "slide",
        /// One finger lifts and is placed elsewhere while the other two hold.
        Jump = 2 => "jump",
    }
}

/// One contact of a planned grasp, in the object frame.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
pub struct PlanContact {
    /// Index of the boundary point.
    pub boundary_index: u32,
    /// Finger that makes this contact.
    pub finger: u32,
    /// Position in the object frame, m.
    pub position_m: [f64; 3],
    /// Inward unit normal in the object frame.
    pub normal: [f64; 3],
}

/// One move of a regrasp sequence: the configuration reached and how.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
pub struct RegraspStep {
    /// Boundary indices of the three contacts after the move.
    pub contacts: [u32; 3],
    /// The finger that moves.
    pub finger: u32,
    /// A [`MoveKind`].
    pub kind: u32,
    /// Zero.
    pub reserved: u32,
    /// The moving finger's contact after the move, object frame, m.
    pub point_m: [f64; 2],
    /// Its inward unit normal, object frame.
    pub normal: [f64; 2],
}

/// The planner's grasp and regrasp sequence.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("ipc_types::messages::GraspPlan")]
pub struct GraspPlan {
    /// Common header; `origin_stamp_ns` is the contour's frame stamp.
    pub header: MsgHeader,
    /// `seq` of the contour the plan was made on.
    pub contour_seq: u64,
    /// A [`PlanStatus`].
    pub status: u32,
    /// Number of valid entries in `contacts`.
    pub num_contacts: u32,
    /// The current grasp's contacts.
    pub contacts: [PlanContact; MAX_CONTACTS],
    /// 1 when the current grasp is force closure.
    pub force_closure: u32,
    /// Number of valid entries in `steps`.
    pub num_steps: u32,
    /// Index of the step being executed (`num_steps` when done).
    pub current_step: u32,
    /// Friction coefficient the plan assumes.
    pub mu: f64,
    /// Grasp quality of the current grasp (e.g. the Ferrari-Canny epsilon).
    pub quality: f64,
    /// The regrasp sequence.
    pub steps: [RegraspStep; MAX_REGRASP_STEPS],
    /// Boundary indices of the start grasp (before the first step).
    pub start: [u32; 3],
    /// The fixed contact k of `grid_bits`.
    pub grid_contact: u32,
    /// Number of valid entries in `boundary_m` (0: no boundary carried).
    pub num_boundary: u32,
    /// Zero.
    pub reserved: u32,
    /// The discretised boundary in the object frame, m; contact indices refer to it.
    pub boundary_m: [[f32; 2]; MAX_BOUNDARY_POINTS],
    /// The force-closure grid I_k for k = `grid_contact` (thesis Fig. 1.4b): bit
    /// `i * num_boundary + j` (LSB first) is set when contacts (i, j, k) are force closure.
    pub grid_bits: [u8; GRID_BYTES],
}

impl GraspPlan {
    /// Whether (i, j, `grid_contact`) is force closure according to `grid_bits`.
    pub fn grid_bit(&self, i: usize, j: usize) -> bool {
        let nb = self.num_boundary as usize;
        let bit = i * nb + j;
        i < nb && j < nb && bit / 8 < GRID_BYTES && self.grid_bits[bit / 8] & (1 << (bit % 8)) != 0
    }

    /// Sets the bit of (i, j) in `grid_bits` (`num_boundary` must be set first).
    pub fn set_grid_bit(&mut self, i: usize, j: usize) {
        let nb = self.num_boundary as usize;
        let bit = i * nb + j;
        if i < nb && j < nb && bit / 8 < GRID_BYTES {
            self.grid_bits[bit / 8] |= 1 << (bit % 8);
        }
    }

    /// Checks every field.
    pub fn validate(&self) -> Result<(), InvalidMessage> {
        self.header.validate()?;
        known("status", PlanStatus::from_wire(self.status))?;
        let n = within("num_contacts", self.num_contacts, MAX_CONTACTS)?;
        for c in &self.contacts[..n] {
            finite("contacts.position_m", &c.position_m)?;
            finite("contacts.normal", &c.normal)?;
        }
        flag("force_closure", self.force_closure)?;
        let steps = within("num_steps", self.num_steps, MAX_REGRASP_STEPS)?;
        if self.current_step as usize > steps {
            return Err(invalid("current_step", "past the end of the sequence"));
        }
        for s in &self.steps[..steps] {
            known("steps.kind", MoveKind::from_wire(s.kind))?;
            finite("steps.point_m", &s.point_m)?;
            finite("steps.normal", &s.normal)?;
        }
        finite("quality", &[self.quality, self.mu])?;
        let nb = within("num_boundary", self.num_boundary, MAX_BOUNDARY_POINTS)?;
        if nb > 0 {
            self.boundary_m[..nb]
                .iter()
                .try_for_each(|p| finite_f32("boundary_m", p))?;
            if self.grid_contact as usize >= nb {
                return Err(invalid("grid_contact", "not a boundary index"));
            }
            let known_index = |i: u32| (i as usize) < nb;
            if !self.contacts[..n]
                .iter()
                .all(|c| known_index(c.boundary_index))
                || !self.start.iter().all(|&i| known_index(i))
                || !self.steps[..steps]
                    .iter()
                    .all(|s| s.contacts.iter().all(|&i| known_index(i)))
            {
                return Err(invalid("contacts", "boundary index past num_boundary"));
            }
        }
        Ok(())
    }
}

// ---------------------------------------------------------------------------------------------
// grasp/tracked
// ---------------------------------------------------------------------------------------------

wire_enum! {
    /// Grasp translation method (thesis sec. 3.4).
    pub enum TrackMethod {
        /// Relative coordinates from moments (4 DoF).
        Relative = 1 => "relative",
        /// Homography from curvature peaks.
        Homography = 2 => "homography",
        /// RRP on a tracked B-spline active contour.
        Rrp = 3 => "rrp",
    }
}

wire_enum! {
    /// State of a tracked grasp.
    pub enum TrackStatus {
        /// Synthesised on this contour.
        Synthesised = 1 => "synthesised",
        /// Translated from the previous view.
        Translated = 2 => "translated",
        /// Lost: discarded by the analysis, no grasp on this contour.
        Lost = 3 => "lost",
    }
}

wire_enum! {
    /// How a tracked grasp is executed (thesis sec. 3.3.1). 0, so that the value of the field's
    /// earlier `reserved` zero (every grasp then was squeezing) keeps its meaning.
    pub enum GraspType {
        /// By closing the fingers around the object.
        Squeezing = 0 => "squeezing",
        /// By opening the fingers inside a slot of the object.
        Expansion = 1 => "expansion",
    }
}

/// The tracked grasp on one contour.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("ipc_types::messages::TrackedGrasp")]
pub struct TrackedGrasp {
    /// Common header; `origin_stamp_ns` is the contour's frame stamp.
    pub header: MsgHeader,
    /// `seq` of the contour.
    pub contour_seq: u64,
    /// A [`TrackMethod`].
    pub method: u32,
    /// A [`TrackStatus`].
    pub status: u32,
    /// Number of valid grasp points.
    pub num_points: u32,
    /// Bit i set when analysis criterion i failed on this view.
    pub failed_criteria: u32,
    /// Grasp points in the image (x right, y down), px.
    pub image_points_px: [[f64; 2]; MAX_CONTACTS],
    /// Grasp points on the object plane, m (when the frame had `image_from_plane`).
    pub plane_points_m: [[f64; 2]; MAX_CONTACTS],
    /// 1 when `plane_points_m` is set.
    pub has_plane_points: u32,
    /// A [`GraspType`] (0, squeezing, without points).
    pub grasp_type: u32,
    /// Time spent translating and analysing, ns.
    pub compute_ns: u64,
}

impl TrackedGrasp {
    /// Checks every field.
    pub fn validate(&self) -> Result<(), InvalidMessage> {
        self.header.validate()?;
        known("method", TrackMethod::from_wire(self.method))?;
        known("status", TrackStatus::from_wire(self.status))?;
        known("grasp_type", GraspType::from_wire(self.grasp_type))?;
        let n = within("num_points", self.num_points, MAX_CONTACTS)?;
        finite_rows("image_points_px", &self.image_points_px[..n])?;
        if flag("has_plane_points", self.has_plane_points)? {
            finite_rows("plane_points_m", &self.plane_points_m[..n])?;
        }
        Ok(())
    }
}
