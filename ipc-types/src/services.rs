//! One definition per service: its name, payload type and quality of service. Every opener
//! (publisher, subscriber, tap, `dexpipe echo`) goes through these, so they always agree.

use core::fmt::Debug;

use crate::ZeroCopySend;

use crate::messages::*;

/// Quality of service of one publish-subscribe service and its paired event service.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Qos {
    /// Samples a late-joining subscriber receives from each publisher's history.
    pub history: usize,
    /// Samples a subscriber can hold unread.
    pub subscriber_buffer: usize,
    /// Most publishers (restarts open a new one while the dead one is cleaned).
    pub max_publishers: usize,
    /// Most subscribers.
    pub max_subscribers: usize,
    /// Most nodes attached to the service.
    pub max_nodes: usize,
    /// When true a full subscriber buffer drops its oldest sample (latest wins) and a slow
    /// consumer never stalls the producer; when false the producer waits until the consumer
    /// has made room (no loss).
    pub safe_overflow: bool,
}

/// Streams produced at the control rate: deep buffers so that a consumer that keeps up loses
/// nothing, and latest-wins so that a stalled consumer (e.g. the tap) never stalls the loop.
pub const CONTROL_RATE_QOS: Qos = Qos {
    history: 1,
    subscriber_buffer: 256,
    max_publishers: 4,
    max_subscribers: 12,
    max_nodes: 24,
    safe_overflow: true,
};

/// Streams produced per frame or on change.
pub const EVENT_QOS: Qos = Qos {
    history: 1,
    subscriber_buffer: 32,
    max_publishers: 4,
    max_subscribers: 12,
    max_nodes: 24,
    safe_overflow: true,
};

/// Camera frames: few, large samples; latest wins.
pub const FRAME_QOS: Qos = Qos {
    history: 0,
    subscriber_buffer: 2,
    max_publishers: 2,
    max_subscribers: 4,
    max_nodes: 12,
    safe_overflow: true,
};

/// The definition of one service.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ServiceDef {
    /// Service name, e.g. `plant/state`.
    pub name: &'static str,
    /// Quality of service.
    pub qos: Qos,
}

/// The definition of the `camera/frame` slice service (payload `[u8]`, user header
/// [`FrameHeader`]).
pub const CAMERA_FRAME: ServiceDef = ServiceDef {
    name: "camera/frame",
    qos: FRAME_QOS,
};

/// Prefix of the per-process heartbeat services, `health/<process>`.
pub const HEALTH_PREFIX: &str = "health/";

/// Heartbeat period: every process publishes its [`Health`] at 10 Hz.
pub const HEARTBEAT_PERIOD: core::time::Duration = core::time::Duration::from_millis(100);

/// A fixed-layout message with its service.
///
/// # Safety
///
/// The all-zero bit pattern must be a valid value of the type (no references, no `NonZero`,
/// no Rust enums): publishers zero a loaned shared-memory sample and fill it in place.
pub unsafe trait Message: ZeroCopySend + Copy + Debug + 'static {
    /// The service that carries this message (for [`Health`], a template whose name is the
    /// prefix; use [`health_service_name`]).
    const SERVICE: ServiceDef;
    /// The common header.
    fn header(&self) -> &MsgHeader;
    /// The common header, for the publisher to stamp.
    fn header_mut(&mut self) -> &mut MsgHeader;
    /// Checks finite numbers, lengths within capacity and known enum values.
    fn validate(&self) -> Result<(), InvalidMessage>;

    /// The all-zero message (the start of every message a publisher writes).
    fn zeroed() -> Self
    where
        Self: Sized,
    {
        // SAFETY: the trait's contract: all-zero bytes are a valid value.
        unsafe { core::mem::zeroed() }
    }
}

macro_rules! message {
    ($ty:ty, $name:literal, $qos:expr) => {
        // SAFETY: the type is repr(C) and made of integers, floats and arrays of them.
        unsafe impl Message for $ty {
            const SERVICE: ServiceDef = ServiceDef {
                name: $name,
                qos: $qos,
            };
            fn header(&self) -> &MsgHeader {
                &self.header
            }
            fn header_mut(&mut self) -> &mut MsgHeader {
                &mut self.header
            }
            fn validate(&self) -> Result<(), InvalidMessage> {
                <$ty>::validate(self)
            }
        }
    };
}

message!(Contour, "vision/contour", EVENT_QOS);
message!(GraspPlan, "grasp/plan", EVENT_QOS);
message!(TrackedGrasp, "grasp/tracked", EVENT_QOS);
message!(ForceSetpoint, "force/setpoint", CONTROL_RATE_QOS);
message!(ControlCommand, "control/command", CONTROL_RATE_QOS);
message!(PlantState, "plant/state", CONTROL_RATE_QOS);
message!(Health, "health/", EVENT_QOS);

/// The name of the heartbeat service of `process`.
pub fn health_service_name(process: &str) -> String {
    format!("{HEALTH_PREFIX}{process}")
}

/// The fixed streams of the pipeline, in DESIGN.md's order (the heartbeats are one service per
/// process on top of these).
pub const STREAMS: [&str; 7] = [
    CAMERA_FRAME.name,
    <Contour as Message>::SERVICE.name,
    <GraspPlan as Message>::SERVICE.name,
    <TrackedGrasp as Message>::SERVICE.name,
    <ForceSetpoint as Message>::SERVICE.name,
    <ControlCommand as Message>::SERVICE.name,
    <PlantState as Message>::SERVICE.name,
];
