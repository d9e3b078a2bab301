//! The plant-simulator process: the [`Plant`] on `control/command` and `plant/state`.
//!
//! Every control period the node applies the `control/command`s received, in order (one that the
//! subscriber drops as structurally invalid, e.g. a NaN actuator force, or that the plant
//! rejects, e.g. a wrong finger count, is counted in `rejected_commands` and the last valid
//! command stays applied), advances the simulation by one period and publishes `plant/state`.
//!
//! Pacing: with `realtime = true` a [`Waiter`] interval of `period_s / speedup` drives the loop
//! (`speedup = 1` is real time, `speedup = 10` runs simulated time ten times faster). With
//! `realtime = false` the plant runs in lockstep with the controller: it steps as soon as the
//! command answering its last state arrives, and after `period_s` of wall time without one.
//! A period whose work takes longer than its wall-clock budget counts as a cycle overrun.

use std::time::{Duration, Instant};

use ipc_types::child::InvalidSetting;
use ipc_types::{
    ControlCommand, ControlMode, PlantState as PlantStateMsg, ProcessState, Transport,
    TransportError, Waiter, Woken, HEARTBEAT_PERIOD,
};
use serde::Deserialize;

use crate::{
    CameraKeyframe, CameraPath, ContactKind, ContactModel, FingerCommand, FingerConfig, FingerMode,
    GripConfig, NoiseConfig, ObjectKeyframe, ObjectPath, ObjectStatus, Plant, PlantConfig,
    PlantError, PlantState, PlantStatus, SafeRetract, MAX_FINGERS,
};

/// The process name: its node name and its heartbeat service `health/plant-simulator`.
pub const PROCESS_NAME: &str = "plant-simulator";

/// The contact kind, as written in the settings.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ContactKindSetting {
    /// Thesis eq. 4.4 (the surface may pull).
    KelvinVoigt,
    /// The surface cannot pull.
    Unilateral,
}

/// One finger (`[finger]`, or one entry of `fingers`).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FingerSettings {
    /// Moving mass, kg.
    pub mass_kg: f64,
    /// Contact stiffness k_c, N/m.
    pub stiffness_n_per_m: f64,
    /// Contact damping b_c, N s/m.
    pub damping_ns_per_m: f64,
    /// Initial position (surface at 0, penetration > 0), m.
    pub initial_position_m: f64,
    /// Initial velocity, m/s.
    pub initial_velocity_m_per_s: f64,
}

impl Default for FingerSettings {
    /// The thesis's sec. 4.6 example in SI: k_c = 10 N/mm, b_c = 0.3 N s/mm, unit mass in
    /// (N, mm, s) = 1000 kg, x1(0) = -1 mm.
    fn default() -> Self {
        Self {
            mass_kg: 1000.0,
            stiffness_n_per_m: 1e4,
            damping_ns_per_m: 300.0,
            initial_position_m: -1e-3,
            initial_velocity_m_per_s: 0.0,
        }
    }
}

/// Measurement noise (`[noise]`).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NoiseSettings {
    /// Standard deviation on the measured force, N.
    pub force_sigma_n: f64,
    /// Standard deviation on the measured position, m.
    pub position_sigma_m: f64,
    /// Standard deviation on the measured velocity, m/s.
    pub velocity_sigma_m_per_s: f64,
    /// Seed of the noise stream.
    pub seed: u64,
}

impl Default for NoiseSettings {
    fn default() -> Self {
        Self {
            force_sigma_n: 0.0,
            position_sigma_m: 0.0,
            velocity_sigma_m_per_s: 0.0,
            seed: 1,
        }
    }
}

/// One camera keyframe (`[[camera.keyframes]]`).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraKeyframeSettings {
    /// When, s.
    pub time_s: f64,
    /// Camera centre in the world, m.
    pub position_m: [f64; 3],
    /// Rotation about the world z axis, rad.
    #[serde(default)]
    pub yaw_rad: f64,
    /// Tilt of the optical axis from straight down, rad.
    #[serde(default)]
    pub tilt_rad: f64,
}

/// The camera approach (`[camera]`): a straight approach from `start_m` to `end_m` over
/// `approach_s`, unless `keyframes` is given.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CameraSettings {
    /// Start of the straight approach, m.
    pub start_m: [f64; 3],
    /// End of the straight approach (the pre-grasp pose), m.
    pub end_m: [f64; 3],
    /// Duration of the straight approach, s.
    pub approach_s: f64,
    /// A keyframed path instead of the straight approach (non-empty to use).
    pub keyframes: Vec<CameraKeyframeSettings>,
}

impl Default for CameraSettings {
    fn default() -> Self {
        Self {
            start_m: [0.0, 0.0, 0.5],
            end_m: [0.0, 0.0, 0.3],
            approach_s: 1.0,
            keyframes: Vec::new(),
        }
    }
}

/// One object keyframe (`[[object.keyframes]]`).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObjectKeyframeSettings {
    /// When, s.
    pub time_s: f64,
    /// Rotation about the axis, rad.
    pub angle_rad: f64,
}

/// The object's orientation path (`[object]`).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ObjectSettings {
    /// Object position in the world, m.
    pub position_m: [f64; 3],
    /// Rotation axis (non-zero).
    pub axis: [f64; 3],
    /// Orientation keyframes (at least one).
    pub keyframes: Vec<ObjectKeyframeSettings>,
}

impl Default for ObjectSettings {
    fn default() -> Self {
        Self {
            position_m: [0.0; 3],
            axis: [1.0, 0.0, 0.0],
            keyframes: vec![ObjectKeyframeSettings {
                time_s: 0.0,
                angle_rad: 0.0,
            }],
        }
    }
}

/// The held/slipping decision (`[grip]`).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GripSettings {
    /// Coulomb friction coefficient.
    pub friction_coefficient: f64,
    /// Object mass, kg.
    pub object_mass_kg: f64,
    /// Gravity, m/s^2.
    pub gravity_m_per_s2: f64,
    /// Fingers in contact needed to hold.
    pub min_contacts: usize,
}

impl Default for GripSettings {
    fn default() -> Self {
        let g = GripConfig::default();
        Self {
            friction_coefficient: g.friction_coefficient,
            object_mass_kg: g.object_mass_kg,
            gravity_m_per_s2: g.gravity_m_per_s2,
            min_contacts: g.min_contacts,
        }
    }
}

/// The retract servo of safe commands (`[safe_retract]`); unset gains scale with the largest
/// finger mass m: `25 m` N/m and `10 m` N s/m.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct SafeRetractSettings {
    /// Stiffness, N/m.
    pub stiffness_n_per_m: Option<f64>,
    /// Damping, N s/m.
    pub damping_ns_per_m: Option<f64>,
}

/// The settings of the process (`[processes.plant-simulator.settings]`); every key is optional.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlantSettings {
    /// Number of fingers, 1 to 4.
    pub num_fingers: usize,
    /// The finger used for every finger unless `fingers` is given.
    pub finger: FingerSettings,
    /// One entry per finger (`num_fingers` of them) instead of `finger`; empty = not used.
    pub fingers: Vec<FingerSettings>,
    /// Contact model.
    pub contact: ContactKindSetting,
    /// Measurement noise.
    pub noise: NoiseSettings,
    /// Control period, s.
    pub period_s: f64,
    /// Integrator sub-steps per period.
    pub substeps: u32,
    /// Camera approach.
    pub camera: CameraSettings,
    /// Object orientation.
    pub object: ObjectSettings,
    /// Held/slipping decision.
    pub grip: GripSettings,
    /// Retract servo of safe commands.
    pub safe_retract: SafeRetractSettings,
    /// Paced by the wall clock (true) or in lockstep with the controller (false).
    pub realtime: bool,
    /// Simulated seconds per wall-clock second when `realtime` (1 = real time).
    pub speedup: f64,
}

impl Default for PlantSettings {
    fn default() -> Self {
        Self {
            num_fingers: 3,
            finger: FingerSettings::default(),
            fingers: Vec::new(),
            contact: ContactKindSetting::KelvinVoigt,
            noise: NoiseSettings::default(),
            period_s: 1e-3,
            substeps: 10,
            camera: CameraSettings::default(),
            object: ObjectSettings::default(),
            grip: GripSettings::default(),
            safe_retract: SafeRetractSettings::default(),
            realtime: true,
            speedup: 1.0,
        }
    }
}

fn from_plant(e: PlantError) -> InvalidSetting {
    match e {
        PlantError::InvalidConfig { field, reason } => InvalidSetting::new(field, reason),
        other => InvalidSetting::new("settings", other.to_string()),
    }
}

impl PlantSettings {
    /// Checks every key (by building the plant's configuration).
    pub fn validate(&self) -> Result<(), InvalidSetting> {
        let config = self.plant_config()?;
        Plant::new(config).map(|_| ()).map_err(from_plant)
    }

    /// The plant's configuration.
    pub fn plant_config(&self) -> Result<PlantConfig, InvalidSetting> {
        let err = |key: &str, reason: String| Err(InvalidSetting::new(key, reason));
        if !(1..=MAX_FINGERS).contains(&self.num_fingers) {
            return err(
                "num_fingers",
                format!("{} must be between 1 and {MAX_FINGERS}", self.num_fingers),
            );
        }
        if !self.fingers.is_empty() && self.fingers.len() != self.num_fingers {
            return err(
                "fingers",
                format!(
                    "{} entries given for num_fingers = {}",
                    self.fingers.len(),
                    self.num_fingers
                ),
            );
        }
        if !(self.speedup.is_finite() && self.speedup > 0.0 && self.speedup <= 1000.0) {
            return err("speedup", format!("{} must be in (0, 1000]", self.speedup));
        }
        if !(self.period_s.is_finite() && self.period_s >= 1e-5 && self.period_s <= 1.0) {
            return err(
                "period_s",
                format!("{} must be in [1e-5, 1] s", self.period_s),
            );
        }
        if self.period_s / self.speedup < 1e-5 {
            return err(
                "speedup",
                format!(
                    "period_s / speedup = {} s is below the 10 us the timer can pace",
                    self.period_s / self.speedup
                ),
            );
        }
        let kind = match self.contact {
            ContactKindSetting::KelvinVoigt => ContactKind::KelvinVoigt,
            ContactKindSetting::Unilateral => ContactKind::Unilateral,
        };
        let per_finger: Vec<FingerSettings> = if self.fingers.is_empty() {
            vec![self.finger; self.num_fingers]
        } else {
            self.fingers.clone()
        };
        let fingers: Vec<FingerConfig> = per_finger
            .iter()
            .map(|f| FingerConfig {
                mass_kg: f.mass_kg,
                contact: ContactModel {
                    stiffness_n_per_m: f.stiffness_n_per_m,
                    damping_ns_per_m: f.damping_ns_per_m,
                    kind,
                },
                initial_position_m: f.initial_position_m,
                initial_velocity_m_per_s: f.initial_velocity_m_per_s,
            })
            .collect();
        let max_mass = per_finger.iter().map(|f| f.mass_kg).fold(0.0_f64, f64::max);
        let camera_path = if self.camera.keyframes.is_empty() {
            if !(self.camera.approach_s.is_finite() && self.camera.approach_s >= 0.0) {
                return err(
                    "camera.approach_s",
                    format!("{} must be finite and >= 0", self.camera.approach_s),
                );
            }
            CameraPath::straight_approach(
                self.camera.start_m,
                self.camera.end_m,
                self.camera.approach_s,
            )
        } else {
            CameraPath::new(
                self.camera
                    .keyframes
                    .iter()
                    .map(|k| CameraKeyframe {
                        time_s: k.time_s,
                        position_m: k.position_m,
                        yaw_rad: k.yaw_rad,
                        tilt_rad: k.tilt_rad,
                    })
                    .collect(),
            )
        }
        .map_err(from_plant)?;
        let object_path = ObjectPath::new(
            self.object.position_m,
            self.object.axis,
            self.object
                .keyframes
                .iter()
                .map(|k| ObjectKeyframe {
                    time_s: k.time_s,
                    angle_rad: k.angle_rad,
                })
                .collect(),
        )
        .map_err(from_plant)?;
        Ok(PlantConfig {
            fingers,
            period_s: self.period_s,
            substeps: self.substeps,
            noise: NoiseConfig {
                force_sigma_n: self.noise.force_sigma_n,
                position_sigma_m: self.noise.position_sigma_m,
                velocity_sigma_m_per_s: self.noise.velocity_sigma_m_per_s,
                seed: self.noise.seed,
            },
            camera_path,
            object_path,
            grip: GripConfig {
                friction_coefficient: self.grip.friction_coefficient,
                object_mass_kg: self.grip.object_mass_kg,
                gravity_m_per_s2: self.grip.gravity_m_per_s2,
                min_contacts: self.grip.min_contacts,
            },
            safe_retract: SafeRetract {
                stiffness_n_per_m: self
                    .safe_retract
                    .stiffness_n_per_m
                    .unwrap_or(25.0 * max_mass),
                damping_ns_per_m: self
                    .safe_retract
                    .damping_ns_per_m
                    .unwrap_or(10.0 * max_mass),
            },
        })
    }

    /// Wall-clock time between two steps when `realtime`.
    pub fn tick(&self) -> Duration {
        Duration::from_secs_f64(self.period_s / self.speedup)
    }
}

/// The node's logic without the transport: commands in, `plant/state` out.
#[derive(Debug, Clone)]
pub struct PlantNode {
    plant: Plant,
    period_s: f64,
    /// Commands the subscriber dropped as invalid (counted into `rejected_commands`).
    dropped_invalid: u64,
    /// The last command handed in was dropped or rejected and no valid one followed.
    last_rejected: bool,
}

impl PlantNode {
    /// A node with validated `settings`, at simulated time 0.
    pub fn new(settings: &PlantSettings) -> Result<Self, InvalidSetting> {
        let plant = Plant::new(settings.plant_config()?).map_err(from_plant)?;
        Ok(Self {
            plant,
            period_s: settings.period_s,
            dropped_invalid: 0,
            last_rejected: false,
        })
    }

    /// The simulated plant.
    pub fn plant(&self) -> &Plant {
        &self.plant
    }

    /// Counts `count` commands the subscriber dropped as structurally invalid (a NaN, an
    /// unknown mode): they are rejected commands too; the last valid command stays applied.
    pub fn on_invalid_commands(&mut self, count: u64) {
        if count > 0 {
            self.dropped_invalid += count;
            self.last_rejected = true;
        }
    }

    /// Applies a received (structurally valid) command; the plant rejects one that does not
    /// fit it (wrong number of fingers, non-finite numbers) and keeps the last valid one.
    pub fn on_command(&mut self, command: &ControlCommand) -> Result<(), PlantError> {
        let n = (command.num_fingers as usize).min(MAX_FINGERS);
        let mut fingers = [FingerCommand::default(); MAX_FINGERS];
        for (out, f) in fingers.iter_mut().zip(&command.fingers[..n]) {
            *out = FingerCommand {
                actuator_force_n: f.actuator_force_n,
                position_setpoint_m: f.position_setpoint_m,
                mode: match ControlMode::from_wire(f.mode) {
                    Some(ControlMode::Position) => FingerMode::Position,
                    Some(ControlMode::Force) => FingerMode::Force,
                    Some(ControlMode::Off) | None => FingerMode::Off,
                },
            };
        }
        let safe = ipc_types::CommandStatus::from_wire(command.status)
            == Some(ipc_types::CommandStatus::Safe);
        let result = self.plant.apply_command(&fingers[..n], safe);
        self.last_rejected = result.is_err();
        result
    }

    /// Commands rejected so far: dropped by the subscriber plus rejected by the plant.
    pub fn rejected_commands(&self) -> u64 {
        self.dropped_invalid + self.plant.rejected_commands()
    }

    /// Advances one period and returns the state to publish.
    pub fn step(&mut self) -> PlantState {
        // The period was validated, so the step cannot fail.
        if let Err(e) = self.plant.step(self.period_s) {
            log::error!("step failed: {e}");
        }
        let mut state = self.plant.state();
        state.rejected_commands = self.rejected_commands();
        if self.last_rejected {
            state.status = PlantStatus::Fault;
        }
        state
    }

    /// Fills the `plant/state` message.
    pub fn fill(state: &PlantState, msg: &mut PlantStateMsg) {
        msg.sim_time_ns = state.time_ns;
        msg.num_fingers = state.num_fingers as u32;
        msg.object_status = match state.object_status {
            ObjectStatus::Free => ipc_types::ObjectStatus::Free,
            ObjectStatus::Held => ipc_types::ObjectStatus::Held,
            ObjectStatus::Slipping => ipc_types::ObjectStatus::Slipping,
        }
        .to_wire();
        msg.status = match state.status {
            PlantStatus::Ok => ipc_types::PlantStatus::Ok,
            PlantStatus::Fault => ipc_types::PlantStatus::Fault,
        }
        .to_wire();
        msg.rejected_commands = u32::try_from(state.rejected_commands).unwrap_or(u32::MAX);
        msg.approach_complete = u32::from(state.approach_complete);
        for (out, f) in msg
            .fingers
            .iter_mut()
            .zip(&state.fingers[..state.num_fingers])
        {
            out.position_m = f.position_m;
            out.velocity_m_per_s = f.velocity_m_per_s;
            out.force_n = f.force_n;
            out.in_contact = u32::from(f.in_contact);
        }
        msg.world_from_camera = state.world_from_camera;
        msg.world_from_object = state.world_from_object;
    }

    /// The state and status text for the heartbeat.
    pub fn health(&self, commands_seen: bool) -> (ProcessState, String) {
        let text = format!(
            "t = {:.3} s, rejected_commands = {}{}",
            self.plant.time_s(),
            self.rejected_commands(),
            if commands_seen {
                ""
            } else {
                ", no command yet"
            }
        );
        let state = if self.last_rejected {
            ProcessState::Degraded
        } else {
            ProcessState::Running
        };
        (state, text)
    }
}

/// Why the node stopped other than by a signal.
#[derive(Debug, thiserror::Error)]
pub enum NodeError {
    /// The settings are unusable.
    #[error("invalid plant-simulator settings: {0}")]
    Settings(#[from] InvalidSetting),
    /// The transport failed.
    #[error(transparent)]
    Transport(#[from] TransportError),
}

/// The process loop: subscribes `control/command`, publishes `plant/state` and the heartbeat,
/// until SIGINT or SIGTERM.
pub fn run(settings: PlantSettings, transport: &Transport) -> Result<(), NodeError> {
    let mut node = PlantNode::new(&settings)?;
    let commands = transport.subscriber::<ControlCommand>()?;
    let mut states = transport.publisher::<PlantStateMsg>()?;
    let mut heartbeat = transport.heartbeat()?;
    let waiter = Waiter::new()?;
    let wall_period = if settings.realtime {
        settings.tick()
    } else {
        Duration::from_secs_f64(settings.period_s)
    };
    let on_tick = waiter.every(wall_period)?;
    let on_command = waiter.attach(&commands)?;
    let beat = waiter.every(HEARTBEAT_PERIOD)?;
    let mut woken = Woken::default();
    let mut seen_invalid = 0u64;
    let mut commands_seen = false;
    let mut warned_reject = false;
    let (state, text) = node.health(commands_seen);
    heartbeat.set_state(state, &text);
    heartbeat.beat()?;
    let mut last_step = Instant::now();
    while let Ok(()) = waiter.wait(HEARTBEAT_PERIOD, &mut woken)? {
        // Lockstep: the command answering the last state arrived -> step now.
        let mut step_now = woken.fired(&on_tick) && settings.realtime;
        if !settings.realtime {
            step_now = woken.fired(&on_tick) && last_step.elapsed() >= wall_period;
        }
        if woken.fired(&on_command) || step_now {
            // Every command is checked (and a rejected one counted) in arrival order; the
            // last valid one stays applied.
            while let Some(command) = commands.receive() {
                commands_seen = true;
                if !settings.realtime && command.state_seq == states.last_seq() {
                    step_now = true;
                }
                match node.on_command(&command) {
                    Ok(()) => warned_reject = false,
                    Err(e) => {
                        if !warned_reject {
                            log::warn!("command {} rejected: {e}", command.header.seq);
                            warned_reject = true;
                        }
                    }
                }
            }
            let invalid = commands.invalid_count();
            // (The subscriber logs the dropped ones once per burst.)
            node.on_invalid_commands(invalid - seen_invalid);
            seen_invalid = invalid;
        }
        if step_now {
            let started = Instant::now();
            last_step = started;
            let state = node.step();
            states.publish(None, |m| PlantNode::fill(&state, m))?;
            let took = started.elapsed();
            transport
                .counters()
                .set_last_cycle_ns(took.as_nanos() as u64);
            if took > wall_period {
                transport.counters().cycle_overrun();
            }
        }
        if woken.fired(&beat) {
            let (state, text) = node.health(commands_seen);
            heartbeat.set_state(state, &text);
            heartbeat.beat()?;
        }
    }
    heartbeat.last_beat("stopping on a signal");
    Ok(())
}

#[cfg(test)]
mod node_tests {
    use super::*;

    #[test]
    fn defaults_validate_and_unknown_keys_are_refused() {
        let s: PlantSettings = toml::from_str("").expect("empty settings");
        assert_eq!(s, PlantSettings::default());
        s.validate().expect("defaults are valid");
        assert!(toml::from_str::<PlantSettings>("speeedup = 2.0").is_err());
        assert!(toml::from_str::<PlantSettings>("[finger]\nmass = 1.0").is_err());
        let s: PlantSettings =
            toml::from_str("contact = \"unilateral\"\nspeedup = 4.0\n[noise]\nforce_sigma_n = 0.5")
                .expect("settings");
        s.validate().expect("valid");
        assert_eq!(s.tick(), Duration::from_micros(250));
    }

    #[test]
    fn bad_settings_name_their_key() {
        let key = |text: &str| {
            toml::from_str::<PlantSettings>(text)
                .expect("parse")
                .validate()
                .expect_err("invalid")
                .key
        };
        assert_eq!(key("num_fingers = 5"), "num_fingers");
        assert_eq!(key("speedup = 0.0"), "speedup");
        assert_eq!(key("period_s = -1.0"), "period_s");
        assert_eq!(key("[finger]\nmass_kg = -1.0"), "fingers[0].mass_kg");
        assert_eq!(
            key("num_fingers = 2\n[[fingers]]\nmass_kg = 1.0"),
            "fingers"
        );
        assert_eq!(key("[camera]\napproach_s = -1.0"), "camera.approach_s");
    }

    fn command(n: u32, force: f64) -> ControlCommand {
        let mut c = ControlCommand {
            num_fingers: n,
            status: ipc_types::CommandStatus::Ok.to_wire(),
            ..ControlCommand::default()
        };
        for f in &mut c.fingers[..n as usize] {
            f.actuator_force_n = force;
            f.mode = ControlMode::Position.to_wire();
        }
        c
    }

    #[test]
    fn rejected_and_dropped_commands_are_counted_and_the_last_valid_one_kept() {
        let mut node = PlantNode::new(&PlantSettings::default()).expect("node");
        node.on_command(&command(3, 2.0)).expect("valid");
        assert!(node.on_command(&command(2, 2.0)).is_err());
        assert!(node.on_command(&command(3, f64::NAN)).is_err());
        node.on_invalid_commands(4);
        assert_eq!(node.rejected_commands(), 6);
        let state = node.step();
        assert_eq!(state.status, PlantStatus::Fault);
        assert_eq!(state.rejected_commands, 6);
        let (applied, safe) = node.plant().applied_command();
        assert!(!safe);
        assert!(applied.iter().all(|f| f.actuator_force_n == 2.0));
        let mut msg = PlantStateMsg::default();
        PlantNode::fill(&state, &mut msg);
        msg.header.seq = 1;
        msg.header.schema_version = ipc_types::SCHEMA_VERSION;
        msg.validate().expect("a valid message");
        assert_eq!(msg.rejected_commands, 6);
        assert_eq!(msg.num_fingers, 3);
        node.on_command(&command(3, 1.0)).expect("valid");
        assert_eq!(node.step().status, PlantStatus::Ok);
    }
}
