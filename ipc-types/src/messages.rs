//! The message types of every stream, their wire enums and their validation.
//!
//! Every type is `#[repr(C)]`, [`ZeroCopySend`], `Copy`, holds no pointers and is valid when
//! all its bytes are zero, so a publisher can zero a loaned sample in shared memory and fill it
//! in place. Variable-length data is a fixed-capacity array plus a length. Enumerations travel
//! as `u32` and are decoded with `from_wire`, which rejects unknown values.

use crate::ZeroCopySend;

/// Version of the message layouts in this file. Bump it whenever a layout changes; a consumer
/// drops messages whose header carries another version.
pub const SCHEMA_VERSION: u32 = 2;

/// Most points in one contour (`vision/contour`).
pub const MAX_CONTOUR_POINTS: usize = 4096;
/// Most contacts in one grasp (`grasp/plan`, `force/setpoint`, `grasp/tracked`).
pub const MAX_CONTACTS: usize = 4;
/// Most fingers of the hand (`control/command`, `plant/state`).
pub const MAX_FINGERS: usize = 4;
/// Most moves of a regrasp sequence carried in `grasp/plan`.
pub const MAX_REGRASP_STEPS: usize = 64;
/// Most boundary points carried in `grasp/plan` (the planner resamples to at most 200).
pub const MAX_BOUNDARY_POINTS: usize = 256;
/// Bytes of the force-closure grid bitmap of `grasp/plan` (one bit per (i, j) pair).
pub const GRID_BYTES: usize = MAX_BOUNDARY_POINTS * MAX_BOUNDARY_POINTS / 8;
/// Bytes of a process name in a heartbeat.
pub const PROCESS_NAME_LEN: usize = 32;
/// Bytes of the free-text status line of a heartbeat.
pub const STATUS_TEXT_LEN: usize = 96;

/// Why a received message was rejected. Holds no heap data so it can be produced in a hot
/// loop; `field` names the offending field.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct InvalidMessage {
    /// The offending field, e.g. `fingers.position_m`.
    pub field: &'static str,
    /// What is wrong with it.
    pub reason: &'static str,
}

impl core::fmt::Display for InvalidMessage {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "field `{}`: {}", self.field, self.reason)
    }
}

impl std::error::Error for InvalidMessage {}

fn invalid(field: &'static str, reason: &'static str) -> InvalidMessage {
    InvalidMessage { field, reason }
}

fn finite(field: &'static str, values: &[f64]) -> Result<(), InvalidMessage> {
    if values.iter().all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(invalid(field, "not a finite number"))
    }
}

fn finite_f32(field: &'static str, values: &[f32]) -> Result<(), InvalidMessage> {
    if values.iter().all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(invalid(field, "not a finite number"))
    }
}

fn within(field: &'static str, len: u32, capacity: usize) -> Result<usize, InvalidMessage> {
    let len = len as usize;
    if len <= capacity {
        Ok(len)
    } else {
        Err(invalid(field, "length over capacity"))
    }
}

fn flag(field: &'static str, value: u32) -> Result<bool, InvalidMessage> {
    match value {
        0 => Ok(false),
        1 => Ok(true),
        _ => Err(invalid(field, "flag is neither 0 nor 1")),
    }
}

/// Declares a `u32`-backed wire enumeration with `from_wire`, `to_wire` and `name`.
macro_rules! wire_enum {
    ($(#[$meta:meta])* pub enum $name:ident { $($(#[$vmeta:meta])* $variant:ident = $value:literal => $text:literal,)+ }) => {
        $(#[$meta])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
        pub enum $name { $($(#[$vmeta])* $variant = $value,)+ }

        impl $name {
            /// Decodes the wire value; `None` for a value this schema does not know.
            pub fn from_wire(value: u32) -> Option<Self> {
                match value { $($value => Some(Self::$variant),)+ _ => None }
            }
            /// The value that travels.
            pub fn to_wire(self) -> u32 { self as u32 }
            /// A short lower-case name for logs and recordings.
            pub fn name(self) -> &'static str { match self { $(Self::$variant => $text,)+ } }
        }

        impl core::fmt::Display for $name {
            fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result { f.write_str(self.name()) }
        }
    };
}

fn known<T>(field: &'static str, decoded: Option<T>) -> Result<T, InvalidMessage> {
    decoded.ok_or_else(|| invalid(field, "unknown enum value"))
}

/// The header every message starts with.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
pub struct MsgHeader {
    /// Per-publisher sequence number, starting at 1 and increasing by one per message.
    pub seq: u64,
    /// `CLOCK_MONOTONIC` time at which the message was published, ns.
    pub stamp_ns: u64,
    /// Stamp of the camera frame or plant state this message was derived from, ns; equal to
    /// `stamp_ns` for a source. `stamp_ns - origin_stamp_ns` is the end-to-end latency.
    pub origin_stamp_ns: u64,
    /// [`SCHEMA_VERSION`] of the publisher.
    pub schema_version: u32,
    /// Zero.
    pub reserved: u32,
}

impl MsgHeader {
    fn validate(&self) -> Result<(), InvalidMessage> {
        if self.schema_version != SCHEMA_VERSION {
            return Err(invalid("header.schema_version", "unknown schema version"));
        }
        if self.seq == 0 {
            return Err(invalid("header.seq", "sequence numbers start at 1"));
        }
        if self.origin_stamp_ns > self.stamp_ns {
            return Err(invalid(
                "header.origin_stamp_ns",
                "origin is later than the stamp",
            ));
        }
        Ok(())
    }
}

/// A 4x4 homogeneous rigid transform, row-major (`m[row][col]`), metres.
pub type Transform = [[f64; 4]; 4];
/// A 3x3 projective map, row-major.
pub type Matrix3 = [[f64; 3]; 3];

/// The identity [`Transform`].
pub const IDENTITY_TRANSFORM: Transform = [
    [1.0, 0.0, 0.0, 0.0],
    [0.0, 1.0, 0.0, 0.0],
    [0.0, 0.0, 1.0, 0.0],
    [0.0, 0.0, 0.0, 1.0],
];

fn finite_rows<const N: usize>(
    field: &'static str,
    rows: &[[f64; N]],
) -> Result<(), InvalidMessage> {
    rows.iter().try_for_each(|row| finite(field, row))
}

// ---------------------------------------------------------------------------------------------
// camera/frame
// ---------------------------------------------------------------------------------------------

wire_enum! {
    /// Pixel layout of a camera frame.
    pub enum PixelFormat {
        /// 8-bit grey, one byte per pixel.
        Mono8 = 1 => "mono8",
    }
}

/// Pinhole intrinsics, pixels.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
pub struct Intrinsics {
    /// Focal length along x, px.
    pub fx_px: f64,
    /// Focal length along y, px.
    pub fy_px: f64,
    /// Principal point x, px.
    pub cx_px: f64,
    /// Principal point y, px.
    pub cy_px: f64,
}

/// The user header of a `camera/frame` sample; the payload is the `[u8]` pixel slice of
/// `stride * height` bytes.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
pub struct FrameHeader {
    /// Common header.
    pub header: MsgHeader,
    /// Width, px.
    pub width_px: u32,
    /// Height, px.
    pub height_px: u32,
    /// Bytes per row, at least `width_px` for mono8.
    pub stride_bytes: u32,
    /// A [`PixelFormat`].
    pub format: u32,
    /// Intrinsics of the camera that took the frame.
    pub intrinsics: Intrinsics,
    /// 1 when `world_from_camera` is known.
    pub has_world_from_camera: u32,
    /// 1 when `image_from_plane` is known.
    pub has_image_from_plane: u32,
    /// Pose of the camera in the world (camera: x right, y down, z forward).
    pub world_from_camera: Transform,
    /// Homography from object-plane coordinates (m, z = 0) to pixels.
    pub image_from_plane: Matrix3,
}

impl FrameHeader {
    /// Bytes the pixel payload must hold.
    pub fn payload_len(&self) -> usize {
        self.stride_bytes as usize * self.height_px as usize
    }

    /// Checks the header and that `payload_len` bytes arrived.
    pub fn validate(&self, payload_len: usize) -> Result<(), InvalidMessage> {
        self.header.validate()?;
        let format = known("format", PixelFormat::from_wire(self.format))?;
        let PixelFormat::Mono8 = format;
        if self.width_px == 0 || self.height_px == 0 {
            return Err(invalid("width_px", "empty frame"));
        }
        if self.stride_bytes < self.width_px {
            return Err(invalid("stride_bytes", "stride shorter than a row"));
        }
        if payload_len < self.payload_len() {
            return Err(invalid("payload", "fewer bytes than stride * height"));
        }
        let i = &self.intrinsics;
        finite("intrinsics", &[i.fx_px, i.fy_px, i.cx_px, i.cy_px])?;
        if flag("has_world_from_camera", self.has_world_from_camera)? {
            finite_rows("world_from_camera", &self.world_from_camera)?;
        }
        if flag("has_image_from_plane", self.has_image_from_plane)? {
            finite_rows("image_from_plane", &self.image_from_plane)?;
        }
        Ok(())
    }
}

// ---------------------------------------------------------------------------------------------
// vision/contour
// ---------------------------------------------------------------------------------------------

wire_enum! {
    /// Outcome of contour extraction on one frame.
    pub enum ContourStatus {
        /// An object was found; the contour fields are set.
        Found = 1 => "found",
        /// The frame holds no object; the contour is empty.
        NoObject = 2 => "no object",
    }
}

/// The selected object's outer contour in one frame.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
pub struct Contour {
    /// Common header; `origin_stamp_ns` is the frame's stamp.
    pub header: MsgHeader,
    /// `seq` of the camera frame this contour was extracted from.
    pub source_frame_seq: u64,
    /// A [`ContourStatus`].
    pub status: u32,
    /// Number of valid entries in `points_px`.
    pub len: u32,
    /// Frame width, px.
    pub image_width_px: u32,
    /// Frame height, px.
    pub image_height_px: u32,
    /// Threshold used, grey level.
    pub threshold: u32,
    /// 1 when `image_from_plane` is known (copied from the frame).
    pub has_image_from_plane: u32,
    /// Homography from object-plane coordinates (m) to pixels, from the frame.
    pub image_from_plane: Matrix3,
    /// Area, px^2.
    pub area_px2: f64,
    /// Centroid (x right, y down), px.
    pub centroid_px: [f64; 2],
    /// Second-order central moments mu20, mu11, mu02, px^4.
    pub central_moments_px4: [f64; 3],
    /// Angle of the principal axis from the image x axis, rad.
    pub principal_axis_rad: f64,
    /// Outer border pixels in border-following order (x right, y down), px.
    pub points_px: [[f32; 2]; MAX_CONTOUR_POINTS],
}

impl Contour {
    /// The valid points.
    pub fn points(&self) -> &[[f32; 2]] {
        &self.points_px[..(self.len as usize).min(MAX_CONTOUR_POINTS)]
    }

    /// Checks every field.
    pub fn validate(&self) -> Result<(), InvalidMessage> {
        self.header.validate()?;
        let status = known("status", ContourStatus::from_wire(self.status))?;
        let len = within("len", self.len, MAX_CONTOUR_POINTS)?;
        if status == ContourStatus::NoObject && len != 0 {
            return Err(invalid("len", "a no-object contour has points"));
        }
        self.points_px[..len]
            .iter()
            .try_for_each(|p| finite_f32("points_px", p))?;
        finite("area_px2", &[self.area_px2, self.principal_axis_rad])?;
        finite("centroid_px", &self.centroid_px)?;
        finite("central_moments_px4", &self.central_moments_px4)?;
        if flag("has_image_from_plane", self.has_image_from_plane)? {
            finite_rows("image_from_plane", &self.image_from_plane)?;
        }
        Ok(())
    }
}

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
}

/// The planner's grasp and regrasp sequence.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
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

/// The tracked grasp on one contour.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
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
    /// Zero.
    pub reserved: u32,
    /// Time spent translating and analysing, ns.
    pub compute_ns: u64,
}

impl TrackedGrasp {
    /// Checks every field.
    pub fn validate(&self) -> Result<(), InvalidMessage> {
        self.header.validate()?;
        known("method", TrackMethod::from_wire(self.method))?;
        known("status", TrackStatus::from_wire(self.status))?;
        let n = within("num_points", self.num_points, MAX_CONTACTS)?;
        finite_rows("image_points_px", &self.image_points_px[..n])?;
        if flag("has_plane_points", self.has_plane_points)? {
            finite_rows("plane_points_m", &self.plane_points_m[..n])?;
        }
        Ok(())
    }
}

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
    }
}

/// The command for one finger.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
pub struct FingerCommand {
    /// Actuator force u, N.
    pub actuator_force_n: f64,
    /// Position set-point, m.
    pub position_setpoint_m: f64,
    /// Force set-point, N.
    pub force_setpoint_n: f64,
    /// A [`ControlMode`].
    pub mode: u32,
    /// Zero.
    pub reserved: u32,
}

/// The controller's command to the plant.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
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
        }
        Ok(())
    }
}

// ---------------------------------------------------------------------------------------------
// plant/state
// ---------------------------------------------------------------------------------------------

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

// ---------------------------------------------------------------------------------------------
// health/<process>
// ---------------------------------------------------------------------------------------------

wire_enum! {
    /// A process's own view of its health.
    pub enum ProcessState {
        /// Initialising.
        Starting = 1 => "starting",
        /// Working normally.
        Running = 2 => "running",
        /// Working, but inputs are stale or invalid.
        Degraded = 3 => "degraded",
        /// In a fault state (e.g. safe command, hardware lost).
        Fault = 4 => "fault",
        /// Shutting down.
        Stopping = 5 => "stopping",
    }
}

/// A heartbeat, published by every process at 10 Hz.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
pub struct Health {
    /// Common header.
    pub header: MsgHeader,
    /// Process id.
    pub pid: u32,
    /// A [`ProcessState`].
    pub state: u32,
    /// Messages received and accepted.
    pub msgs_in: u64,
    /// Messages published.
    pub msgs_out: u64,
    /// Messages received and dropped as invalid.
    pub invalid_in: u64,
    /// Messages missed (sequence gaps seen by subscribers).
    pub missed_in: u64,
    /// Cycles that overran their period.
    pub cycle_overruns: u64,
    /// Last end-to-end latency seen (`stamp_ns - origin_stamp_ns` of an input), ns.
    pub last_latency_ns: u64,
    /// Duration of the last work cycle (e.g. per-frame compute), ns.
    pub last_cycle_ns: u64,
    /// The process name, NUL padded UTF-8.
    pub process: [u8; PROCESS_NAME_LEN],
    /// A short free-text status, NUL padded UTF-8.
    pub status_text: [u8; STATUS_TEXT_LEN],
}

impl Health {
    /// The process name.
    pub fn process_name(&self) -> &str {
        text_from(&self.process)
    }

    /// The status text.
    pub fn status(&self) -> &str {
        text_from(&self.status_text)
    }

    /// Checks every field.
    pub fn validate(&self) -> Result<(), InvalidMessage> {
        self.header.validate()?;
        known("state", ProcessState::from_wire(self.state))?;
        if core::str::from_utf8(trim_nul(&self.process)).is_err() {
            return Err(invalid("process", "not UTF-8"));
        }
        if core::str::from_utf8(trim_nul(&self.status_text)).is_err() {
            return Err(invalid("status_text", "not UTF-8"));
        }
        Ok(())
    }
}

fn trim_nul(bytes: &[u8]) -> &[u8] {
    let end = bytes.iter().position(|&b| b == 0).unwrap_or(bytes.len());
    &bytes[..end]
}

fn text_from(bytes: &[u8]) -> &str {
    core::str::from_utf8(trim_nul(bytes)).unwrap_or("<invalid utf-8>")
}

/// Copies `text` into a NUL-padded fixed buffer, cutting at a character boundary.
pub fn write_text(buffer: &mut [u8], text: &str) {
    let mut end = text.len().min(buffer.len());
    while !text.is_char_boundary(end) {
        end -= 1;
    }
    buffer.fill(0);
    buffer[..end].copy_from_slice(&text.as_bytes()[..end]);
}

// Compile-time layout assertions: a change here is a change of the wire format and needs a
// new SCHEMA_VERSION.
macro_rules! assert_layout {
    ($($ty:ty => ($size:expr, $align:expr)),+ $(,)?) => {
        $(const _: () = {
            assert!(core::mem::size_of::<$ty>() == $size, concat!("size of ", stringify!($ty), " changed"));
            assert!(core::mem::align_of::<$ty>() == $align, concat!("alignment of ", stringify!($ty), " changed"));
        };)+
    };
}

assert_layout! {
    MsgHeader => (32, 8),
    Intrinsics => (32, 8),
    FrameHeader => (288, 8),
    Contour => (32_960, 8),
    PlanContact => (56, 8),
    RegraspStep => (20, 4),
    GraspPlan => (11_848, 8),
    TrackedGrasp => (200, 8),
    FingerCommand => (32, 8),
    ControlCommand => (184, 8),
    FingerState => (32, 8),
    PlantState => (448, 8),
    Health => (224, 8),
}
