"""The message types of ipc-types (`ipc-types/src/messages`) as ctypes structures.

Each structure has the layout of its `#[repr(C)]` Rust type (`dexpipe layouts` prints the
Rust side; `python -m dexpipe.layouts` compares them), and a payload type carries the type
name iceoryx2 compares when a service is opened (`type_name()`, the name the Rust types pin
with `#[type_name]`). `validate(message)` applies the rules of the Rust `validate` and raises
`InvalidMessage` naming the offending field.
"""

import ctypes
import enum
import math

# Version of the message layouts (ipc_types::SCHEMA_VERSION); a consumer drops messages whose
# header carries another.
SCHEMA_VERSION = 3

MAX_CONTOUR_POINTS = 4096
MAX_CONTACTS = 4
MAX_FINGERS = 4
MAX_REGRASP_STEPS = 64
MAX_BOUNDARY_POINTS = 256
GRID_BYTES = MAX_BOUNDARY_POINTS * MAX_BOUNDARY_POINTS // 8
PROCESS_NAME_LEN = 32
STATUS_TEXT_LEN = 96

u8 = ctypes.c_uint8
u32 = ctypes.c_uint32
u64 = ctypes.c_uint64
f32 = ctypes.c_float
f64 = ctypes.c_double

# A 4x4 homogeneous rigid transform, row-major, metres.
Transform = (f64 * 4) * 4
# A 3x3 projective map, row-major.
Matrix3 = (f64 * 3) * 3

IDENTITY_TRANSFORM = ((1.0, 0.0, 0.0, 0.0), (0.0, 1.0, 0.0, 0.0), (0.0, 0.0, 1.0, 0.0),
                      (0.0, 0.0, 0.0, 1.0))


class InvalidMessage(ValueError):
    """A received (or about to be sent) message that breaks the schema's rules."""

    def __init__(self, field, reason):
        super().__init__(f"field `{field}`: {reason}")
        self.field = field
        self.reason = reason


class Payload(ctypes.Structure):
    """A payload type: its iceoryx2 type name is `ipc_types::messages::<class name>`."""

    @classmethod
    def type_name(cls):
        return f"ipc_types::messages::{cls.__name__}"


# --- wire enums -------------------------------------------------------------------------------

class PixelFormat(enum.IntEnum):
    MONO8 = 1


class ContourStatus(enum.IntEnum):
    FOUND = 1
    NO_OBJECT = 2


class PlanStatus(enum.IntEnum):
    PLANNED = 1
    NO_FORCE_CLOSURE = 2
    UNREACHABLE = 3
    DONE = 4


class MoveKind(enum.IntEnum):
    SLIDE = 1
    JUMP = 2


class TrackMethod(enum.IntEnum):
    RELATIVE = 1
    HOMOGRAPHY = 2
    RRP = 3


class TrackStatus(enum.IntEnum):
    SYNTHESISED = 1
    TRANSLATED = 2
    LOST = 3


class GraspType(enum.IntEnum):
    SQUEEZING = 0
    EXPANSION = 1


class AllocationStatus(enum.IntEnum):
    OPTIMAL = 1
    INFEASIBLE = 2
    RANK_DEFICIENT = 3
    NO_CONTACTS = 4


class ControlMode(enum.IntEnum):
    OFF = 0
    POSITION = 1
    FORCE = 2


class TaskPhase(enum.IntEnum):
    IDLE = 0
    APPROACH = 1
    CLOSE = 2
    HOLD = 3
    REGRASP = 4
    RELEASE = 5
    DONE = 6
    PRE_SHAPE = 7


class CommandStatus(enum.IntEnum):
    OK = 1
    SAFE = 2
    HOLD = 3


class FingerMotion(enum.IntEnum):
    HOLD = 0
    PLACE = 1
    SLIDE = 2


class ObjectStatus(enum.IntEnum):
    FREE = 0
    HELD = 1
    SLIPPING = 2
    DROPPED = 3


class PlantStatus(enum.IntEnum):
    OK = 1
    FAULT = 2


class ProcessState(enum.IntEnum):
    STARTING = 1
    RUNNING = 2
    DEGRADED = 3
    FAULT = 4
    STOPPING = 5


# --- structures -------------------------------------------------------------------------------

class MsgHeader(ctypes.Structure):
    _fields_ = [
        ("seq", u64),
        ("stamp_ns", u64),
        ("origin_stamp_ns", u64),
        ("schema_version", u32),
        ("reserved", u32),
    ]


class Intrinsics(ctypes.Structure):
    _fields_ = [("fx_px", f64), ("fy_px", f64), ("cx_px", f64), ("cy_px", f64)]


class FrameHeader(Payload):
    """The user header of a `camera/frame` sample; the payload is `stride * height` bytes."""
    _fields_ = [
        ("header", MsgHeader),
        ("width_px", u32),
        ("height_px", u32),
        ("stride_bytes", u32),
        ("format", u32),
        ("intrinsics", Intrinsics),
        ("has_world_from_camera", u32),
        ("has_image_from_plane", u32),
        ("world_from_camera", Transform),
        ("image_from_plane", Matrix3),
    ]

    def payload_len(self):
        return self.stride_bytes * self.height_px


class Contour(Payload):
    _fields_ = [
        ("header", MsgHeader),
        ("source_frame_seq", u64),
        ("status", u32),
        ("len", u32),
        ("image_width_px", u32),
        ("image_height_px", u32),
        ("threshold", u32),
        ("has_image_from_plane", u32),
        ("image_from_plane", Matrix3),
        ("area_px2", f64),
        ("centroid_px", f64 * 2),
        ("central_moments_px4", f64 * 3),
        ("principal_axis_rad", f64),
        ("points_px", (f32 * 2) * MAX_CONTOUR_POINTS),
    ]


class PlanContact(ctypes.Structure):
    _fields_ = [
        ("boundary_index", u32),
        ("finger", u32),
        ("position_m", f64 * 3),
        ("normal", f64 * 3),
    ]


class RegraspStep(ctypes.Structure):
    _fields_ = [
        ("contacts", u32 * 3),
        ("finger", u32),
        ("kind", u32),
        ("reserved", u32),
        ("point_m", f64 * 2),
        ("normal", f64 * 2),
    ]


class GraspPlan(Payload):
    _fields_ = [
        ("header", MsgHeader),
        ("contour_seq", u64),
        ("status", u32),
        ("num_contacts", u32),
        ("contacts", PlanContact * MAX_CONTACTS),
        ("force_closure", u32),
        ("num_steps", u32),
        ("current_step", u32),
        ("mu", f64),
        ("quality", f64),
        ("steps", RegraspStep * MAX_REGRASP_STEPS),
        ("start", u32 * 3),
        ("grid_contact", u32),
        ("num_boundary", u32),
        ("reserved", u32),
        ("boundary_m", (f32 * 2) * MAX_BOUNDARY_POINTS),
        ("grid_bits", u8 * GRID_BYTES),
    ]


class TrackedGrasp(Payload):
    _fields_ = [
        ("header", MsgHeader),
        ("contour_seq", u64),
        ("method", u32),
        ("status", u32),
        ("num_points", u32),
        ("failed_criteria", u32),
        ("image_points_px", (f64 * 2) * MAX_CONTACTS),
        ("plane_points_m", (f64 * 2) * MAX_CONTACTS),
        ("has_plane_points", u32),
        ("grasp_type", u32),
        ("compute_ns", u64),
    ]


class ForceSetpoint(Payload):
    _fields_ = [
        ("header", MsgHeader),
        ("plan_seq", u64),
        ("status", u32),
        ("num_contacts", u32),
        ("forces_n", (f64 * 3) * MAX_CONTACTS),
        ("wrench", f64 * 6),
        ("norm_n", f64),
        ("iterations", u32),
        ("reserved", u32),
        ("solve_ns", u64),
    ]


class FingerCommand(ctypes.Structure):
    _fields_ = [
        ("actuator_force_n", f64),
        ("position_setpoint_m", f64),
        ("force_setpoint_n", f64),
        ("mode", u32),
        ("motion", u32),
        ("preshape_id", u32),
        ("bears_load", u32),
        ("preshape_point_m", f64 * 2),
        ("preshape_direction", f64 * 2),
    ]


class ControlCommand(Payload):
    _fields_ = [
        ("header", MsgHeader),
        ("state_seq", u64),
        ("phase", u32),
        ("status", u32),
        ("num_fingers", u32),
        ("completed_steps", u32),
        ("fingers", FingerCommand * MAX_FINGERS),
    ]


class FingerState(ctypes.Structure):
    _fields_ = [
        ("position_m", f64),
        ("velocity_m_per_s", f64),
        ("force_n", f64),
        ("in_contact", u32),
        ("preshape_id", u32),
        ("moving", u32),
        ("sliding", u32),
        ("tangential_force_n", f64),
    ]


class PlantState(Payload):
    _fields_ = [
        ("header", MsgHeader),
        ("sim_time_ns", u64),
        ("num_fingers", u32),
        ("object_status", u32),
        ("status", u32),
        ("rejected_commands", u32),
        ("approach_complete", u32),
        ("reserved", u32),
        ("fingers", FingerState * MAX_FINGERS),
        ("world_from_camera", Transform),
        ("world_from_object", Transform),
        ("max_displacement_m", f64),
        ("max_rotation_rad", f64),
        ("first_slip_ns", u64),
    ]


class Health(Payload):
    _fields_ = [
        ("header", MsgHeader),
        ("pid", u32),
        ("state", u32),
        ("msgs_in", u64),
        ("msgs_out", u64),
        ("invalid_in", u64),
        ("missed_in", u64),
        ("cycle_overruns", u64),
        ("last_latency_ns", u64),
        ("last_cycle_ns", u64),
        ("process", u8 * PROCESS_NAME_LEN),
        ("status_text", u8 * STATUS_TEXT_LEN),
    ]

    def process_name(self):
        return text_from(self.process)

    def status(self):
        return text_from(self.status_text)


# Every structure, nested ones first (the order of `dexpipe layouts`).
STRUCTURES = [
    MsgHeader, Intrinsics, FrameHeader, Contour, PlanContact, RegraspStep, GraspPlan,
    TrackedGrasp, ForceSetpoint, FingerCommand, ControlCommand, FingerState, PlantState, Health,
]


def text_from(buffer):
    """The NUL-padded UTF-8 text of a fixed buffer."""
    raw = bytes(buffer).split(b"\0", 1)[0]
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError:
        return "<invalid utf-8>"


def write_text(buffer, text):
    """Copies `text` into a NUL-padded fixed buffer, cut at a character boundary."""
    raw = text.encode("utf-8")[:len(buffer)]
    while raw:
        try:
            raw.decode("utf-8")
            break
        except UnicodeDecodeError:
            raw = raw[:-1]
    ctypes.memset(ctypes.addressof(buffer), 0, len(buffer))
    ctypes.memmove(ctypes.addressof(buffer), raw, len(raw))


# --- validation (the rules of ipc-types' `validate`) ------------------------------------------

def _finite(field, values):
    if not all(math.isfinite(v) for v in values):
        raise InvalidMessage(field, "not a finite number")


def _finite_rows(field, rows):
    for row in rows:
        _finite(field, row)


def _within(field, length, capacity):
    if length > capacity:
        raise InvalidMessage(field, "length over capacity")
    return length


def _flag(field, value):
    if value not in (0, 1):
        raise InvalidMessage(field, "flag is neither 0 nor 1")
    return value == 1


def _known(field, enum_type, value):
    try:
        return enum_type(value)
    except ValueError:
        raise InvalidMessage(field, "unknown enum value") from None


def validate_header(header):
    if header.schema_version != SCHEMA_VERSION:
        raise InvalidMessage("header.schema_version", "unknown schema version")
    if header.seq == 0:
        raise InvalidMessage("header.seq", "sequence numbers start at 1")
    if header.origin_stamp_ns > header.stamp_ns:
        raise InvalidMessage("header.origin_stamp_ns", "origin is later than the stamp")


def validate_frame(header, payload_len):
    """A `camera/frame` sample: its header and that `payload_len` bytes arrived."""
    validate_header(header.header)
    _known("format", PixelFormat, header.format)
    if header.width_px == 0 or header.height_px == 0:
        raise InvalidMessage("width_px", "empty frame")
    if header.stride_bytes < header.width_px:
        raise InvalidMessage("stride_bytes", "stride shorter than a row")
    if payload_len < header.payload_len():
        raise InvalidMessage("payload", "fewer bytes than stride * height")
    i = header.intrinsics
    _finite("intrinsics", (i.fx_px, i.fy_px, i.cx_px, i.cy_px))
    if _flag("has_world_from_camera", header.has_world_from_camera):
        _finite_rows("world_from_camera", header.world_from_camera)
    if _flag("has_image_from_plane", header.has_image_from_plane):
        _finite_rows("image_from_plane", header.image_from_plane)


def _validate_contour(m):
    validate_header(m.header)
    status = _known("status", ContourStatus, m.status)
    n = _within("len", m.len, MAX_CONTOUR_POINTS)
    if status == ContourStatus.NO_OBJECT and n != 0:
        raise InvalidMessage("len", "a no-object contour has points")
    _finite_rows("points_px", m.points_px[:n])
    _finite("area_px2", (m.area_px2, m.principal_axis_rad))
    _finite("centroid_px", m.centroid_px)
    _finite("central_moments_px4", m.central_moments_px4)
    if _flag("has_image_from_plane", m.has_image_from_plane):
        _finite_rows("image_from_plane", m.image_from_plane)


def _validate_plan(m):
    validate_header(m.header)
    _known("status", PlanStatus, m.status)
    n = _within("num_contacts", m.num_contacts, MAX_CONTACTS)
    for c in m.contacts[:n]:
        _finite("contacts.position_m", c.position_m)
        _finite("contacts.normal", c.normal)
    _flag("force_closure", m.force_closure)
    steps = _within("num_steps", m.num_steps, MAX_REGRASP_STEPS)
    if m.current_step > steps:
        raise InvalidMessage("current_step", "past the end of the sequence")
    for s in m.steps[:steps]:
        _known("steps.kind", MoveKind, s.kind)
        _finite("steps.point_m", s.point_m)
        _finite("steps.normal", s.normal)
    _finite("quality", (m.quality, m.mu))
    nb = _within("num_boundary", m.num_boundary, MAX_BOUNDARY_POINTS)
    if nb > 0:
        _finite_rows("boundary_m", m.boundary_m[:nb])
        if m.grid_contact >= nb:
            raise InvalidMessage("grid_contact", "not a boundary index")
        indices = [c.boundary_index for c in m.contacts[:n]] + list(m.start)
        for s in m.steps[:steps]:
            indices.extend(s.contacts)
        if any(i >= nb for i in indices):
            raise InvalidMessage("contacts", "boundary index past num_boundary")


def _validate_tracked(m):
    validate_header(m.header)
    _known("method", TrackMethod, m.method)
    _known("status", TrackStatus, m.status)
    _known("grasp_type", GraspType, m.grasp_type)
    n = _within("num_points", m.num_points, MAX_CONTACTS)
    _finite_rows("image_points_px", m.image_points_px[:n])
    if _flag("has_plane_points", m.has_plane_points):
        _finite_rows("plane_points_m", m.plane_points_m[:n])


def _validate_setpoint(m):
    validate_header(m.header)
    _known("status", AllocationStatus, m.status)
    n = _within("num_contacts", m.num_contacts, MAX_CONTACTS)
    _finite_rows("forces_n", m.forces_n[:n])
    _finite("wrench", m.wrench)
    _finite("norm_n", (m.norm_n,))


def _validate_command(m):
    validate_header(m.header)
    _known("phase", TaskPhase, m.phase)
    _known("status", CommandStatus, m.status)
    n = _within("num_fingers", m.num_fingers, MAX_FINGERS)
    for f in m.fingers[:n]:
        _finite("fingers", (f.actuator_force_n, f.position_setpoint_m, f.force_setpoint_n))
        _known("fingers.mode", ControlMode, f.mode)
        _known("fingers.motion", FingerMotion, f.motion)
        _flag("fingers.bears_load", f.bears_load)
        _finite("fingers.preshape_point_m", f.preshape_point_m)
        _finite("fingers.preshape_direction", f.preshape_direction)


def _validate_state(m):
    validate_header(m.header)
    _known("object_status", ObjectStatus, m.object_status)
    _known("status", PlantStatus, m.status)
    n = _within("num_fingers", m.num_fingers, MAX_FINGERS)
    for f in m.fingers[:n]:
        _finite("fingers", (f.position_m, f.velocity_m_per_s, f.force_n))
        _finite("fingers.tangential_force_n", (f.tangential_force_n,))
        _flag("fingers.in_contact", f.in_contact)
        _flag("fingers.moving", f.moving)
        _flag("fingers.sliding", f.sliding)
    _flag("approach_complete", m.approach_complete)
    _finite_rows("world_from_camera", m.world_from_camera)
    _finite_rows("world_from_object", m.world_from_object)
    _finite("max_displacement_m", (m.max_displacement_m, m.max_rotation_rad))


def _utf8(field, buffer):
    try:
        bytes(buffer).split(b"\0", 1)[0].decode("utf-8")
    except UnicodeDecodeError:
        raise InvalidMessage(field, "not UTF-8") from None


def _validate_health(m):
    validate_header(m.header)
    _known("state", ProcessState, m.state)
    _utf8("process", m.process)
    _utf8("status_text", m.status_text)


_VALIDATORS = {
    Contour: _validate_contour,
    GraspPlan: _validate_plan,
    TrackedGrasp: _validate_tracked,
    ForceSetpoint: _validate_setpoint,
    ControlCommand: _validate_command,
    PlantState: _validate_state,
    Health: _validate_health,
}


def validate(message):
    """Checks a message like its Rust `validate`; raises `InvalidMessage`."""
    try:
        check = _VALIDATORS[type(message)]
    except KeyError:
        raise TypeError(f"{type(message).__name__} is not a dexpipe message") from None
    check(message)
