"""The service definitions of ipc-types (`ipc-types/src/services.rs`): one per stream, its
name, message type and QoS, which every opener uses so that the services agree."""

from dataclasses import dataclass

from . import messages as m


@dataclass(frozen=True)
class Qos:
    """Quality of service of a publish-subscribe service and its paired event service."""
    history: int
    subscriber_buffer: int
    max_publishers: int
    max_subscribers: int
    max_nodes: int
    safe_overflow: bool


CONTROL_RATE_QOS = Qos(history=1, subscriber_buffer=256, max_publishers=4, max_subscribers=12,
                       max_nodes=24, safe_overflow=True)
EVENT_QOS = Qos(history=1, subscriber_buffer=32, max_publishers=4, max_subscribers=12,
                max_nodes=24, safe_overflow=True)
FRAME_QOS = Qos(history=0, subscriber_buffer=2, max_publishers=2, max_subscribers=4,
                max_nodes=12, safe_overflow=True)


@dataclass(frozen=True)
class ServiceDef:
    """One service: `message` is the payload type, or for `camera/frame` (a slice of bytes)
    the user header's."""
    name: str
    message: type
    qos: Qos
    is_frame: bool = False


CAMERA_FRAME = ServiceDef("camera/frame", m.FrameHeader, FRAME_QOS, is_frame=True)
VISION_CONTOUR = ServiceDef("vision/contour", m.Contour, EVENT_QOS)
GRASP_PLAN = ServiceDef("grasp/plan", m.GraspPlan, EVENT_QOS)
GRASP_TRACKED = ServiceDef("grasp/tracked", m.TrackedGrasp, EVENT_QOS)
FORCE_SETPOINT = ServiceDef("force/setpoint", m.ForceSetpoint, CONTROL_RATE_QOS)
CONTROL_COMMAND = ServiceDef("control/command", m.ControlCommand, CONTROL_RATE_QOS)
PLANT_STATE = ServiceDef("plant/state", m.PlantState, CONTROL_RATE_QOS)
# The heartbeat template: one service `health/<process>` per process.
HEALTH = ServiceDef("health/", m.Health, EVENT_QOS)

HEALTH_PREFIX = HEALTH.name
# Heartbeat period, s: every process publishes its Health at 10 Hz.
HEARTBEAT_PERIOD_S = 0.1

# The fixed streams in DESIGN.md's order (ipc_types::STREAMS).
STREAMS = [CAMERA_FRAME, VISION_CONTOUR, GRASP_PLAN, GRASP_TRACKED, FORCE_SETPOINT,
           CONTROL_COMMAND, PLANT_STATE]

# Every service definition, in the order of `dexpipe layouts`.
SERVICES = STREAMS + [HEALTH]


def health_service_name(process):
    return f"{HEALTH_PREFIX}{process}"


def service(name):
    """The definition of the service `name` (`health/<process>` gives the heartbeat's)."""
    for s in STREAMS:
        if s.name == name:
            return s
    if name.startswith(HEALTH_PREFIX) and len(name) > len(HEALTH_PREFIX):
        return HEALTH
    known = ", ".join(s.name for s in STREAMS)
    raise KeyError(f"unknown service {name!r}; known: {known}, health/<process>")
