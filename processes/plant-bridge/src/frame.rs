//! The two frames of the protocol, byte for byte as PROTOCOL.md lays them out: fixed length,
//! little-endian, a 32-byte header, the body, and a CRC-32 of everything before it.

use crate::crc::crc32;

/// `"DEXP"` in the first four bytes (0x44 0x45 0x58 0x50).
pub const MAGIC: u32 = u32::from_le_bytes(*b"DEXP");
/// The protocol version this code speaks.
pub const VERSION: u16 = 1;
/// Finger slots in every frame (`num_fingers` says how many are valid).
pub const MAX_FINGERS: usize = 4;
/// Bytes of the header.
pub const HEADER_LEN: usize = 32;
/// Bytes of a command frame, CRC included.
pub const COMMAND_LEN: usize = 348;
/// Bytes of a state frame, CRC included.
pub const STATE_LEN: usize = 572;
/// Flag of a state frame: the simulation extension (offsets 344..568) is filled.
pub const FLAG_SIMULATION: u8 = 1;

const FINGER_COMMAND_LEN: usize = 72;
const FINGER_STATE_LEN: usize = 40;
const FINGER_TRUTH_LEN: usize = 16;
const TRANSFORM_LEN: usize = 128;
const _: () = assert!(HEADER_LEN + 24 + MAX_FINGERS * FINGER_COMMAND_LEN + 4 == COMMAND_LEN);
const _: () = assert!(
    HEADER_LEN + 24 + MAX_FINGERS * FINGER_STATE_LEN + TRANSFORM_LEN // device part
        + 8 + MAX_FINGERS * FINGER_TRUTH_LEN + TRANSFORM_LEN + 24 // simulation extension
        + 4
        == STATE_LEN
);

/// A 4x4 homogeneous transform, row major.
pub type Transform = [[f64; 4]; 4];

/// What a frame is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// Bridge to device (`kind = 1`).
    Command = 1,
    /// Device to bridge (`kind = 2`).
    State = 2,
}

impl Kind {
    /// The frame length of this kind, CRC included.
    pub fn frame_len(self) -> usize {
        match self {
            Kind::Command => COMMAND_LEN,
            Kind::State => STATE_LEN,
        }
    }
}

/// The common header (offsets 0..32) less its constant parts.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Header {
    /// The sender's session: a non-zero number chosen anew at each start of the sender.
    pub session: u32,
    /// The sender's sequence number, 1 for its first frame of a session, +1 per frame.
    pub seq: u64,
    /// The sender's clock when it sent the frame, ns (the device's: its own time).
    pub stamp_ns: u64,
}

/// The command of one finger (72 bytes).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct FingerCommand {
    /// Actuator force along the closing axis, N.
    pub actuator_force_n: f64,
    /// Position set-point along the closing axis, m.
    pub position_setpoint_m: f64,
    /// Force set-point, N.
    pub force_setpoint_n: f64,
    /// 0 off, 1 position, 2 force.
    pub mode: u32,
    /// 0 hold, 1 place, 2 slide.
    pub motion: u32,
    /// The pre-shape's id; a new one starts a motion.
    pub preshape_id: u32,
    /// 1 when the finger's contact bears load.
    pub bears_load: u32,
    /// The pre-shape's contact point, object frame, m.
    pub preshape_point_m: [f64; 2],
    /// The pre-shape's closing direction, unit, object frame.
    pub preshape_direction: [f64; 2],
}

/// Bridge to device: the controller's command.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct CommandFrame {
    /// The header.
    pub header: Header,
    /// The `seq` of the last state frame the bridge accepted (0: none yet).
    pub state_seq: u64,
    /// The task phase (ipc `TaskPhase` values: 0 idle .. 7 pre-shape).
    pub phase: u32,
    /// 1 ok, 2 safe (no force, retract), 3 hold (keep the last applied command).
    pub status: u32,
    /// Valid entries of `fingers`.
    pub num_fingers: u32,
    /// Per finger commands.
    pub fingers: [FingerCommand; MAX_FINGERS],
}

/// The measured state of one finger (40 bytes).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct FingerState {
    /// Position along the closing axis, inward positive, m.
    pub position_m: f64,
    /// Velocity, m/s.
    pub velocity_m_per_s: f64,
    /// Contact force along the closing axis, N.
    pub force_n: f64,
    /// 1 when touching.
    pub in_contact: u32,
    /// The last pre-shape id reached.
    pub preshape_id: u32,
    /// 1 while moving to a pre-shape.
    pub moving: u32,
}

/// A simulation's truth of one finger (16 bytes).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct FingerTruth {
    /// 1 when the contact slides at the friction cap.
    pub sliding: u32,
    /// Friction force along the boundary tangent, N.
    pub tangential_force_n: f64,
}

/// What only a simulation knows (offsets 344..568, valid when flag bit 0 is set).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct SimulationExtension {
    /// ipc `ObjectStatus`: 0 free, 1 held, 2 slipping, 3 dropped.
    pub object_status: u32,
    /// Per finger truths.
    pub fingers: [FingerTruth; MAX_FINGERS],
    /// The object's pose in the world.
    pub world_from_object: Transform,
    /// Largest displacement of the object in the hand, m.
    pub max_displacement_m: f64,
    /// Largest rotation of the object in the hand, rad.
    pub max_rotation_rad: f64,
    /// Device time of the first moment the grasp was not held, ns (0: never).
    pub first_slip_ns: u64,
}

/// Device to bridge: the measured state.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct StateFrame {
    /// The header; `stamp_ns` is the device's time of the measurement.
    pub header: Header,
    /// The `seq` of the last command frame the device applied (0: none yet).
    pub command_seq: u64,
    /// Valid entries of `fingers`.
    pub num_fingers: u32,
    /// 1 ok, 2 fault (the device rejects commands or is in its own safe state).
    pub status: u32,
    /// Commands the device rejected so far.
    pub rejected_commands: u32,
    /// 1 when the arm has reached the pre-grasp pose.
    pub approach_complete: u32,
    /// Per finger state.
    pub fingers: [FingerState; MAX_FINGERS],
    /// The camera's pose in the world.
    pub world_from_camera: Transform,
    /// The simulation's truths, from a simulator only.
    pub simulation: Option<SimulationExtension>,
}

/// A decoded frame.
// Plain data on the stack: boxing the larger variant would allocate per datagram.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Frame {
    /// A command frame.
    Command(CommandFrame),
    /// A state frame.
    State(StateFrame),
}

impl Frame {
    /// Its header.
    pub fn header(&self) -> &Header {
        match self {
            Frame::Command(c) => &c.header,
            Frame::State(s) => &s.header,
        }
    }
}

/// Why a datagram is not a frame (each one is a counter of the receiver).
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum FrameError {
    /// Too short for a header, or not the length of its kind (or its length field).
    #[error("length {got} bytes, expected {expected}")]
    Length {
        /// Bytes received.
        got: usize,
        /// Bytes a frame of its kind has.
        expected: usize,
    },
    /// Not this protocol.
    #[error("magic {0:#010x}")]
    Magic(u32),
    /// Another version of the protocol.
    #[error("protocol version {0}, this bridge speaks {VERSION}")]
    Version(u16),
    /// The CRC does not match the bytes.
    #[error("CRC {got:#010x}, computed {computed:#010x}")]
    Crc {
        /// The frame's CRC field.
        got: u32,
        /// The CRC of its bytes.
        computed: u32,
    },
    /// Well framed, but a field is out of range (an unknown kind or enum value, a non-finite
    /// number, too many fingers, a zero session or sequence).
    #[error("invalid field {0}")]
    Field(&'static str),
}

// ---------------------------------------------------------------------------------------------
// Writing
// ---------------------------------------------------------------------------------------------

struct Writer<'b> {
    buf: &'b mut [u8],
    at: usize,
}

impl Writer<'_> {
    fn bytes(&mut self, b: &[u8]) {
        self.buf[self.at..self.at + b.len()].copy_from_slice(b);
        self.at += b.len();
    }
    fn u8(&mut self, v: u8) {
        self.bytes(&[v]);
    }
    fn u16(&mut self, v: u16) {
        self.bytes(&v.to_le_bytes());
    }
    fn u32(&mut self, v: u32) {
        self.bytes(&v.to_le_bytes());
    }
    fn u64(&mut self, v: u64) {
        self.bytes(&v.to_le_bytes());
    }
    fn f64(&mut self, v: f64) {
        self.bytes(&v.to_le_bytes());
    }
    fn transform(&mut self, t: &Transform) {
        for row in t {
            for &v in row {
                self.f64(v);
            }
        }
    }
    fn header(&mut self, kind: Kind, flags: u8, h: &Header) {
        self.u32(MAGIC);
        self.u16(VERSION);
        self.u8(kind as u8);
        self.u8(flags);
        self.u32(kind.frame_len() as u32);
        self.u32(h.session);
        self.u64(h.seq);
        self.u64(h.stamp_ns);
    }
    fn crc(&mut self) {
        let crc = crc32(&self.buf[..self.at]);
        self.u32(crc);
    }
}

impl CommandFrame {
    /// The frame's bytes.
    pub fn encode(&self) -> [u8; COMMAND_LEN] {
        let mut buf = [0u8; COMMAND_LEN];
        let mut w = Writer {
            buf: &mut buf,
            at: 0,
        };
        w.header(Kind::Command, 0, &self.header);
        w.u64(self.state_seq);
        w.u32(self.phase);
        w.u32(self.status);
        w.u32(self.num_fingers);
        w.u32(0);
        for f in &self.fingers {
            w.f64(f.actuator_force_n);
            w.f64(f.position_setpoint_m);
            w.f64(f.force_setpoint_n);
            w.u32(f.mode);
            w.u32(f.motion);
            w.u32(f.preshape_id);
            w.u32(f.bears_load);
            w.f64(f.preshape_point_m[0]);
            w.f64(f.preshape_point_m[1]);
            w.f64(f.preshape_direction[0]);
            w.f64(f.preshape_direction[1]);
        }
        debug_assert_eq!(w.at, COMMAND_LEN - 4);
        w.crc();
        buf
    }
}

impl StateFrame {
    /// The frame's bytes.
    pub fn encode(&self) -> [u8; STATE_LEN] {
        let mut buf = [0u8; STATE_LEN];
        let mut w = Writer {
            buf: &mut buf,
            at: 0,
        };
        let flags = if self.simulation.is_some() {
            FLAG_SIMULATION
        } else {
            0
        };
        w.header(Kind::State, flags, &self.header);
        w.u64(self.command_seq);
        w.u32(self.num_fingers);
        w.u32(self.status);
        w.u32(self.rejected_commands);
        w.u32(self.approach_complete);
        for f in &self.fingers {
            w.f64(f.position_m);
            w.f64(f.velocity_m_per_s);
            w.f64(f.force_n);
            w.u32(f.in_contact);
            w.u32(f.preshape_id);
            w.u32(f.moving);
            w.u32(0);
        }
        w.transform(&self.world_from_camera);
        let sim = self.simulation.unwrap_or_default();
        w.u32(sim.object_status);
        w.u32(0);
        for f in &sim.fingers {
            w.u32(f.sliding);
            w.u32(0);
            w.f64(f.tangential_force_n);
        }
        w.transform(&sim.world_from_object);
        w.f64(sim.max_displacement_m);
        w.f64(sim.max_rotation_rad);
        w.u64(sim.first_slip_ns);
        debug_assert_eq!(w.at, STATE_LEN - 4);
        w.crc();
        buf
    }
}

// ---------------------------------------------------------------------------------------------
// Reading
// ---------------------------------------------------------------------------------------------

struct Reader<'b> {
    buf: &'b [u8],
    at: usize,
}

impl Reader<'_> {
    fn take<const N: usize>(&mut self) -> [u8; N] {
        let mut out = [0u8; N];
        out.copy_from_slice(&self.buf[self.at..self.at + N]);
        self.at += N;
        out
    }
    fn u8(&mut self) -> u8 {
        self.take::<1>()[0]
    }
    fn u16(&mut self) -> u16 {
        u16::from_le_bytes(self.take())
    }
    fn u32(&mut self) -> u32 {
        u32::from_le_bytes(self.take())
    }
    fn u64(&mut self) -> u64 {
        u64::from_le_bytes(self.take())
    }
    fn f64(&mut self, field: &'static str) -> Result<f64, FrameError> {
        let v = f64::from_le_bytes(self.take());
        if v.is_finite() {
            Ok(v)
        } else {
            Err(FrameError::Field(field))
        }
    }
    fn transform(&mut self, field: &'static str) -> Result<Transform, FrameError> {
        let mut t = [[0.0; 4]; 4];
        for row in &mut t {
            for v in row {
                *v = self.f64(field)?;
            }
        }
        Ok(t)
    }
}

fn check(field: &'static str, ok: bool) -> Result<(), FrameError> {
    if ok {
        Ok(())
    } else {
        Err(FrameError::Field(field))
    }
}

fn flag(field: &'static str, v: u32) -> Result<u32, FrameError> {
    check(field, v <= 1).map(|()| v)
}

/// Decodes one datagram. The checks come in this order, and the first that fails is the
/// error: length of a header, magic, version, kind, length of the kind (and the length
/// field), CRC, then the fields.
pub fn decode(bytes: &[u8]) -> Result<Frame, FrameError> {
    if bytes.len() < HEADER_LEN + 4 {
        return Err(FrameError::Length {
            got: bytes.len(),
            expected: HEADER_LEN + 4,
        });
    }
    let mut r = Reader { buf: bytes, at: 0 };
    let magic = r.u32();
    if magic != MAGIC {
        return Err(FrameError::Magic(magic));
    }
    let version = r.u16();
    if version != VERSION {
        return Err(FrameError::Version(version));
    }
    let kind = match r.u8() {
        1 => Kind::Command,
        2 => Kind::State,
        _ => return Err(FrameError::Field("kind")),
    };
    let flags = r.u8();
    let length = r.u32() as usize;
    if bytes.len() != kind.frame_len() || length != kind.frame_len() {
        return Err(FrameError::Length {
            got: bytes.len().min(length),
            expected: kind.frame_len(),
        });
    }
    let body = &bytes[..kind.frame_len() - 4];
    let got = u32::from_le_bytes([
        bytes[kind.frame_len() - 4],
        bytes[kind.frame_len() - 3],
        bytes[kind.frame_len() - 2],
        bytes[kind.frame_len() - 1],
    ]);
    let computed = crc32(body);
    if got != computed {
        return Err(FrameError::Crc { got, computed });
    }
    let header = Header {
        session: r.u32(),
        seq: r.u64(),
        stamp_ns: r.u64(),
    };
    check("session", header.session != 0)?;
    check("seq", header.seq != 0)?;
    match kind {
        Kind::Command => {
            check("flags", flags == 0)?;
            decode_command(header, &mut r).map(Frame::Command)
        }
        Kind::State => {
            check("flags", flags & !FLAG_SIMULATION == 0)?;
            decode_state(header, flags & FLAG_SIMULATION != 0, &mut r).map(Frame::State)
        }
    }
}

fn decode_command(header: Header, r: &mut Reader<'_>) -> Result<CommandFrame, FrameError> {
    let mut c = CommandFrame {
        header,
        state_seq: r.u64(),
        phase: r.u32(),
        status: r.u32(),
        num_fingers: r.u32(),
        ..CommandFrame::default()
    };
    let _reserved = r.u32();
    check("phase", c.phase <= 7)?;
    check("status", (1..=3).contains(&c.status))?;
    check("num_fingers", c.num_fingers as usize <= MAX_FINGERS)?;
    for f in &mut c.fingers {
        *f = FingerCommand {
            actuator_force_n: r.f64("fingers.actuator_force_n")?,
            position_setpoint_m: r.f64("fingers.position_setpoint_m")?,
            force_setpoint_n: r.f64("fingers.force_setpoint_n")?,
            mode: r.u32(),
            motion: r.u32(),
            preshape_id: r.u32(),
            bears_load: flag("fingers.bears_load", r.u32())?,
            preshape_point_m: [
                r.f64("fingers.preshape_point_m")?,
                r.f64("fingers.preshape_point_m")?,
            ],
            preshape_direction: [
                r.f64("fingers.preshape_direction")?,
                r.f64("fingers.preshape_direction")?,
            ],
        };
        check("fingers.mode", f.mode <= 2)?;
        check("fingers.motion", f.motion <= 2)?;
    }
    Ok(c)
}

fn decode_state(
    header: Header,
    simulation: bool,
    r: &mut Reader<'_>,
) -> Result<StateFrame, FrameError> {
    let mut s = StateFrame {
        header,
        command_seq: r.u64(),
        num_fingers: r.u32(),
        status: r.u32(),
        rejected_commands: r.u32(),
        approach_complete: flag("approach_complete", r.u32())?,
        ..StateFrame::default()
    };
    check("status", matches!(s.status, 1 | 2))?;
    check("num_fingers", s.num_fingers as usize <= MAX_FINGERS)?;
    for f in &mut s.fingers {
        *f = FingerState {
            position_m: r.f64("fingers.position_m")?,
            velocity_m_per_s: r.f64("fingers.velocity_m_per_s")?,
            force_n: r.f64("fingers.force_n")?,
            in_contact: flag("fingers.in_contact", r.u32())?,
            preshape_id: r.u32(),
            moving: flag("fingers.moving", r.u32())?,
        };
        let _reserved = r.u32();
    }
    s.world_from_camera = r.transform("world_from_camera")?;
    let mut sim = SimulationExtension {
        object_status: r.u32(),
        ..SimulationExtension::default()
    };
    let _reserved = r.u32();
    for f in &mut sim.fingers {
        f.sliding = flag("simulation.fingers.sliding", r.u32())?;
        let _reserved = r.u32();
        f.tangential_force_n = r.f64("simulation.fingers.tangential_force_n")?;
    }
    sim.world_from_object = r.transform("simulation.world_from_object")?;
    sim.max_displacement_m = r.f64("simulation.max_displacement_m")?;
    sim.max_rotation_rad = r.f64("simulation.max_rotation_rad")?;
    sim.first_slip_ns = r.u64();
    check("simulation.object_status", sim.object_status <= 3)?;
    s.simulation = simulation.then_some(sim);
    Ok(s)
}

#[cfg(test)]
mod tests;
